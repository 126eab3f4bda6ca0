//! The files of a two-objective tune: its Pareto front as CSV and as a scatter of every
//! admissible evaluation with the front drawn, and on request one design file per front point.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use phs_pipeline::io::write_atomic;
use phs_pipeline::setup::Setup;
use phs_pipeline::tune::{Standing, TuneOutcome, TuneSpec};

use super::{group, objective_name, write_design, ADMISSIBLE, BEST};
use crate::error::CliError;
use crate::plot::{self, Figure, Shape};

/// Writes `tune_NAME_front.csv`, `tune_NAME_front.svg` and (with `designs`)
/// `tune_NAME_front_K_design.json`; returns the files written.
pub(super) fn write(
    setup: &Setup,
    spec: &TuneSpec,
    o: &TuneOutcome,
    front: &[(usize, f64, f64)],
    name: &str,
    dir: &Path,
    designs: bool,
) -> Result<Vec<PathBuf>, CliError> {
    let Some(second) = spec.second else {
        return Ok(Vec::new());
    };
    let mut csv = String::from("front_point,index");
    for p in &spec.params {
        let _ = write!(csv, ",{}", p.path);
    }
    let (a, b) = (
        phs_pipeline::measure::Metric::from(spec.objective).name(),
        phs_pipeline::measure::Metric::from(second).name(),
    );
    let _ = writeln!(csv, ",{a},{b}");
    for (k, &(i, fa, fb)) in front.iter().enumerate() {
        let e = &o.evaluations[i];
        let _ = write!(csv, "{k},{}", e.index);
        for v in &e.point {
            let _ = write!(csv, ",{v:e}");
        }
        let _ = writeln!(csv, ",{fa:.9e},{fb:.9e}");
    }
    let csv_path = dir.join(format!("tune_{name}_front.csv"));
    write_atomic(&csv_path, csv.as_bytes())?;
    let mut files = vec![csv_path];
    let all: Vec<(f64, f64)> = o
        .evaluations
        .iter()
        .filter(|e| matches!(e.standing, Standing::Admissible { .. }))
        .filter_map(|e| spec.objective_values(&e.record).map(|v| (v[0], v[1])))
        .collect();
    let line: Vec<(f64, f64)> = front.iter().map(|&(_, a, b)| (a, b)).collect();
    let mut drawn = group(
        format!("Pareto front ({} points)", line.len()),
        line,
        BEST,
        Shape::Ring,
    );
    drawn.line = true;
    let title = format!(
        "{}: tune `{name}`, Pareto front of {} evaluations",
        setup.loaded.config.name,
        o.evaluations.len()
    );
    let fig = Figure {
        title: &title,
        x_label: objective_name(spec.objective),
        y_label: objective_name(second),
        log_x: false,
        log_y: false,
        series: vec![
            group("admissible evaluations".into(), all, ADMISSIBLE, Shape::Dot),
            drawn,
        ],
    };
    let svg = dir.join(format!("tune_{name}_front.svg"));
    plot::write(&fig, &svg)?;
    files.push(svg);
    if designs {
        for (k, &(i, _, _)) in front.iter().enumerate() {
            let file = dir.join(format!("tune_{name}_front_{k}_design.json"));
            files.extend(write_design(setup, spec, &o.evaluations[i].point, &file)?.1);
        }
    }
    Ok(files)
}
