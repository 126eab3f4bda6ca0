//! `tune`: the search of design parameters for the best certified closed loop of a scenario
//! (phs-pipeline's `tune` engine), its files (evaluations, best design, summary, figure) and the
//! progress lines.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use phs_lmi::design::DesignOptions;
use phs_pipeline::config::{TuneConfig, TuneObjective, TuneParamConfig, TuneScale};
use phs_pipeline::design::ObserverOutcome;
use phs_pipeline::io::{write_atomic, write_json};
use phs_pipeline::loaded::named;
use phs_pipeline::point::StudyBase;
use phs_pipeline::records::DesignsFile;
use phs_pipeline::setup::Setup;
use phs_pipeline::tune::{
    apply_params, config_fingerprint, design_at, evaluate_point, search, Evaluation, Measured,
    Standing, TuneOutcome, TuneProgress, TuneSpec,
};
use plotters::style::RGBColor;

use crate::common::load;
use crate::error::{usage, CliError};
use crate::plot::{self, Figure, Group, Shape};
use phs_pipeline::PipelineError;
use serde::de::IntoDeserializer;
use serde::Deserialize;

// The command-line form of a tune (each given flag overrides the `[tune.NAME]` table); a
// comment, not a doc comment, which clap would take for the `tune` command's description.
#[derive(clap::Args)]
pub(crate) struct TuneArgs {
    /// A `[tune.NAME]` of the config (default: its only one); flags override its keys.
    #[arg(long)]
    pub name: Option<String>,
    /// Dotted path of a parameter (repeatable, one --range each).
    #[arg(long)]
    pub param: Vec<String>,
    /// Range `lo,hi[,log|linear]` of the --param at the same position (log by default); `lo`
    /// may be negative (`--range -0.05,0.05,linear`).
    #[arg(long, allow_hyphen_values = true)]
    pub range: Vec<String>,
    /// Scenario designed and simulated at each evaluation.
    #[arg(long)]
    pub scenario: Option<String>,
    /// settling_time (default), overshoot, iae or ise.
    #[arg(long)]
    pub objective: Option<String>,
    /// Constraint such as "overshoot <= 0.1" or "closed_loop_margin >= 0.05" (repeatable).
    #[arg(long)]
    pub constraint: Vec<String>,
    /// Maximum number of evaluations (default 30 for one parameter, 49 for two).
    #[arg(long)]
    pub budget: Option<usize>,
}

/// A finished tune and the files it wrote.
pub(crate) struct TuneReport {
    /// The tune's name.
    pub name: String,
    /// Its definition.
    pub config: TuneConfig,
    /// The search.
    pub outcome: TuneOutcome,
    /// The best point's certificate margins (recomputed design).
    pub margins: BTreeMap<String, f64>,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Wall time [s].
    pub wall: f64,
    /// Jobs used.
    pub jobs: usize,
}

pub(crate) fn cmd_tune(
    config: &Path,
    args: TuneArgs,
    jobs: usize,
    out: &Path,
) -> Result<ExitCode, CliError> {
    let setup = load(config)?;
    let (name, tc) = resolve(&setup, args)?;
    let (obs, _) = setup.scenario_needs(&tc.scenario)?;
    let opts = DesignOptions::default();
    let observers: BTreeMap<_, _> = [(obs.clone(), setup.design_observer(&obs, &opts))]
        .into_iter()
        .collect();
    let svg = out.join(format!("tune_{name}.svg"));
    let log = |l: &str| eprintln!("{l}");
    let report = tune_into(&setup, &observers, &name, &tc, jobs, out, &svg, &log)?;
    println!("{}", summary_markdown(&setup, &report));
    println!("wall time {:.1} s on {} job(s)", report.wall, report.jobs);
    Ok(ExitCode::SUCCESS)
}

/// The tune to run: the config's `[tune.NAME]` (or its only one) with the flags applied.
fn resolve(setup: &Setup, a: TuneArgs) -> Result<(String, TuneConfig), CliError> {
    let cfg = &setup.loaded.config;
    let table = match &a.name {
        Some(n) => Some(named(&setup.loaded, &cfg.tune, n, "tune", "tune")?),
        None if a.param.is_empty() && cfg.tune.len() == 1 => cfg.tune.values().next(),
        None => None,
    };
    let params = if a.param.is_empty() {
        table.map(|t| t.params.clone()).ok_or_else(|| usage("--param and --range are required (the config has no single [tune.NAME]; give --name)"))?
    } else {
        flag_params(&a.param, &a.range)?
    };
    let scenario = a
        .scenario
        .or_else(|| table.map(|t| t.scenario.clone()))
        .ok_or_else(|| usage("--scenario is required (no [tune.NAME] given)"))?;
    let objective = match a.objective {
        Some(o) => parse_objective(&o)?,
        None => table.map(|t| t.objective).unwrap_or_default(),
    };
    let constraints = if a.constraint.is_empty() {
        table.map(|t| t.constraints.clone()).unwrap_or_default()
    } else {
        a.constraint
    };
    let budget = a.budget.or_else(|| table.and_then(|t| t.budget));
    let name = a
        .name
        .clone()
        .unwrap_or_else(|| match cfg.tune.iter().next() {
            Some((n, _)) if table.is_some() => n.clone(),
            _ => flag_name(&params),
        });
    Ok((
        name,
        TuneConfig {
            scenario,
            params,
            objective,
            constraints,
            budget,
        },
    ))
}

/// The name of a tune given by flags: the parameters' last path components other than
/// `identity` (`feedback.lmi.Delta1.identity` → `Delta1`), joined by `_`.
fn flag_name(params: &[TuneParamConfig]) -> String {
    let parts: Vec<&str> = params
        .iter()
        .map(|p| {
            p.path
                .rsplit('.')
                .find(|c| *c != "identity")
                .unwrap_or(p.path.as_str())
        })
        .collect();
    phs_pipeline::names::slug(&parts.join("_"))
}

/// `--param P --range lo,hi[,log|linear]`, paired in order.
fn flag_params(paths: &[String], ranges: &[String]) -> Result<Vec<TuneParamConfig>, CliError> {
    if paths.len() != ranges.len() {
        return Err(usage(format!(
            "{} --param but {} --range: give one `--range lo,hi[,log|linear]` per --param",
            paths.len(),
            ranges.len()
        )));
    }
    paths
        .iter()
        .zip(ranges)
        .map(|(p, r)| {
            let parts: Vec<&str> = r.split(',').map(str::trim).collect();
            let num = |s: &str| {
                s.parse::<f64>()
                    .map_err(|e| usage(format!("--range {r}: `{s}` is not a number ({e})")))
            };
            let scale = match parts.get(2) {
                None | Some(&"log") => TuneScale::Log,
                Some(&"linear") => TuneScale::Linear,
                Some(s) => {
                    return Err(usage(format!(
                        "--range {r}: scale `{s}` is neither `log` nor `linear`"
                    )))
                }
            };
            if !(2..=3).contains(&parts.len()) {
                return Err(usage(format!("--range {r}: expected lo,hi[,log|linear]")));
            }
            Ok(TuneParamConfig {
                path: p.clone(),
                range: [num(parts[0])?, num(parts[1])?],
                scale,
                label: None,
            })
        })
        .collect()
}

fn parse_objective(s: &str) -> Result<TuneObjective, CliError> {
    TuneObjective::deserialize(s.into_deserializer()).map_err(|_: serde::de::value::Error| {
        usage(format!(
            "--objective `{s}`: expected one of settling_time, overshoot, iae, ise"
        ))
    })
}

/// Runs a tune into `dir`: `tune_NAME.jsonl` (evaluations, resumable), `tune_NAME.csv`,
/// `tune_NAME_design.json` (the best design), `tune_NAME.md`, and the figure `svg`. `log`
/// receives one progress line per finished evaluation.
#[allow(clippy::too_many_arguments)]
pub(crate) fn tune_into(
    setup: &Setup,
    observers: &BTreeMap<String, Result<ObserverOutcome, PipelineError>>,
    name: &str,
    tc: &TuneConfig,
    jobs: usize,
    dir: &Path,
    svg: &Path,
    log: &(dyn Fn(&str) + Sync),
) -> Result<TuneReport, CliError> {
    let t0 = Instant::now();
    let loaded = &setup.loaded;
    let at = format!("tune.{name}");
    let spec = TuneSpec::from_config(tc, config_fingerprint(loaded))
        .map_err(|e| loaded.error(&at, e.to_string()))?;
    let paths: Vec<String> = spec.params.iter().map(|p| p.path.clone()).collect();
    // A wrong path or scenario fails once, before any evaluation.
    apply_params(loaded, &paths, &spec.values(&vec![0.0; paths.len()]))?;
    setup.scenario_needs(&spec.scenario)?;
    let opts = DesignOptions::default();
    let base = StudyBase::with_observers(setup, observers.clone(), &spec.scenario, opts.clone());
    let jsonl = dir.join(format!("tune_{name}.jsonl"));
    let labels: Vec<String> = spec.params.iter().map(|p| p.label.clone()).collect();
    let progress = |p: TuneProgress<'_>| log(&progress_line(name, &labels, spec.objective, p));
    let outcome = search(
        &spec,
        jobs,
        &jsonl,
        |x| evaluate_point(&base, &paths, x),
        &progress,
    )
    .map_err(|e| PipelineError::file(&loaded.file, format!("{at}: {e}")))?;
    let best = outcome.best();
    let set = design_at(setup, &spec.scenario, &paths, &best.point, &opts)?;
    let design_name = setup.scenario_needs(&spec.scenario)?.1;
    let margins = match design_name.as_ref().and_then(|d| set.designs.get(d)) {
        Some(Ok(d)) => phs_pipeline::metrics::design_metrics(d),
        Some(Err(e)) => {
            return Err(usage(format!(
                "the best point's design failed when redone: {e}"
            )))
        }
        None => BTreeMap::new(),
    };
    let mut files = vec![jsonl.clone()];
    if design_name.is_some() {
        let p = dir.join(format!("tune_{name}_design.json"));
        write_json(&p, &DesignsFile::of(&set))?;
        files.push(p);
    }
    let csv = dir.join(format!("tune_{name}.csv"));
    write_atomic(&csv, evaluations_csv(&spec, &outcome).as_bytes())?;
    files.push(csv);
    let title = format!(
        "{}: tune `{name}` ({} evaluations)",
        loaded.config.name,
        outcome.evaluations.len()
    );
    let obj = objective_name(spec.objective);
    plot::write(&figure(&title, &spec, &outcome, obj), svg)?;
    files.push(svg.to_path_buf());
    let mut report = TuneReport {
        name: name.to_string(),
        config: tc.clone(),
        outcome,
        margins,
        files,
        wall: 0.0,
        jobs,
    };
    report.wall = t0.elapsed().as_secs_f64();
    let md = dir.join(format!("tune_{name}.md"));
    report.files.push(md.clone());
    write_atomic(&md, summary_markdown(setup, &report).as_bytes())?;
    Ok(report)
}

/// The progress line of a finished evaluation (plain text: readable in a batch log).
fn progress_line(name: &str, labels: &[String], obj: TuneObjective, p: TuneProgress<'_>) -> String {
    match p {
        TuneProgress::Resumed { round, count } => {
            format!(
                "tune {name}: round {round}: {count} finished evaluation(s) taken from the file"
            )
        }
        TuneProgress::Finished {
            done,
            budget,
            point,
            standing,
            best,
        } => {
            let what = match standing {
                Standing::Admissible { objective } => {
                    format!("{} {}", objective_name(obj), num(*objective))
                }
                Standing::Violating {
                    what, objective, ..
                } => format!(
                    "{} {}, violates {what}",
                    objective_name(obj),
                    num(*objective)
                ),
                Standing::Failed { reason } => format!("failed: {}", first_line(reason, 120)),
            };
            let best = match best {
                Some((p, o)) => format!("{} at {}", num(o), point_text(labels, &p)),
                None => "none yet".into(),
            };
            format!(
                "tune {name} [{done}/{budget}, {} left] {}: {what} | best {best}",
                budget.saturating_sub(done),
                point_text(labels, point)
            )
        }
    }
}

fn objective_name(o: TuneObjective) -> &'static str {
    match o {
        TuneObjective::SettlingTime => "settling time [s]",
        TuneObjective::Overshoot => "overshoot",
        TuneObjective::Iae => "∫|e|dt/|e(0)| [s]",
        TuneObjective::Ise => "∫e²dt/e(0)² [s]",
    }
}

fn num(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if (1e-2..1e4).contains(&v.abs()) {
        format!("{v:.4}")
    } else {
        format!("{v:.4e}")
    }
}

fn point_text(labels: &[String], p: &[f64]) -> String {
    labels
        .iter()
        .zip(p)
        .map(|(l, v)| format!("{l} = {v:.4e}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn first_line(s: &str, n: usize) -> String {
    let l = s.lines().next().unwrap_or("").replace('|', "/");
    if l.chars().count() > n {
        format!("{}…", l.chars().take(n).collect::<String>())
    } else {
        l
    }
}

fn measured(e: &Evaluation) -> Option<&Measured> {
    e.record.result.as_ref()?.tune.as_ref()
}

fn evaluations_csv(spec: &TuneSpec, o: &TuneOutcome) -> String {
    let mut s = String::from("index,round");
    for p in &spec.params {
        let _ = write!(s, ",{}", p.path);
    }
    s.push_str(",standing,objective,settled,settling_time,overshoot,final_deviation_rel,iae,ise,closed_loop_margin,seconds,reason\n");
    for e in &o.evaluations {
        let _ = write!(s, "{},{}", e.index, e.round);
        for v in &e.point {
            let _ = write!(s, ",{v:e}");
        }
        let m = measured(e);
        let f = |v: Option<f64>| v.map(|v| format!("{v:.9e}")).unwrap_or_default();
        let (kind, reason) = match &e.standing {
            Standing::Admissible { .. } => ("admissible", String::new()),
            Standing::Violating { what, .. } => ("violating", what.clone()),
            Standing::Failed { reason } => ("failed", reason.clone()),
        };
        let _ = writeln!(
            s,
            ",{kind},{},{},{},{},{},{},{},{},{:.3},\"{}\"",
            f(e.standing.objective()),
            m.map(|m| m.settling_time.is_some().to_string())
                .unwrap_or_default(),
            f(m.and_then(|m| m.settling_time)),
            f(m.map(|m| m.overshoot)),
            f(m.map(|m| m.final_deviation_rel)),
            f(m.map(|m| m.iae)),
            f(m.map(|m| m.ise)),
            f(m.and_then(|m| m.closed_loop_margin)),
            e.record.seconds,
            reason.replace(['"', '\n'], "'")
        );
    }
    s
}

const ADMISSIBLE: RGBColor = RGBColor(31, 119, 180);
const VIOLATING: RGBColor = RGBColor(230, 171, 2);
const FAILED: RGBColor = RGBColor(214, 39, 40);
const BEST: RGBColor = RGBColor(44, 160, 44);
/// Light to dark: objective quartiles of the two-parameter map.
const BANDS: [RGBColor; 4] = [
    RGBColor(253, 231, 37),
    RGBColor(94, 201, 98),
    RGBColor(33, 145, 140),
    RGBColor(59, 82, 139),
];

/// Objective against the parameter (one parameter), or the map of the evaluations (two or more:
/// the first two parameters), with the best point ringed and the failed points crossed.
fn figure<'a>(
    title: &'a str,
    spec: &'a TuneSpec,
    o: &TuneOutcome,
    obj: &'a str,
) -> Figure<'a, Group> {
    if spec.params.len() == 1 {
        objective_curve(title, spec, o, obj)
    } else {
        evaluation_map(title, spec, o, obj)
    }
}

fn group(label: String, points: Vec<(f64, f64)>, color: RGBColor, shape: Shape) -> Group {
    Group {
        label,
        points,
        color,
        shape,
        line: false,
    }
}

/// The evaluations of one kind: admissible, violating, or failed.
fn of_kind(o: &TuneOutcome, kind: u8) -> Vec<&Evaluation> {
    o.evaluations
        .iter()
        .filter(|e| {
            kind == match e.standing {
                Standing::Admissible { .. } => 0,
                Standing::Violating { .. } => 1,
                Standing::Failed { .. } => 2,
            }
        })
        .collect()
}

fn objective_curve<'a>(
    title: &'a str,
    spec: &'a TuneSpec,
    o: &TuneOutcome,
    obj: &'a str,
) -> Figure<'a, Group> {
    let p0 = &spec.params[0];
    let xy = |es: &[&Evaluation]| -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = es
            .iter()
            .filter_map(|e| Some((e.point[0], e.standing.objective()?)))
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    let top = o
        .evaluations
        .iter()
        .filter_map(|e| e.standing.objective())
        .fold(f64::NEG_INFINITY, f64::max);
    let best = o.best();
    let bo = best.standing.objective().unwrap_or(top);
    let mut admissible = group(
        "admissible".into(),
        xy(&of_kind(o, 0)),
        ADMISSIBLE,
        Shape::Dot,
    );
    admissible.line = true;
    let groups = vec![
        admissible,
        group(
            "violates a constraint".into(),
            xy(&of_kind(o, 1)),
            VIOLATING,
            Shape::Dot,
        ),
        group(
            "no certified design / failed (drawn at the top)".into(),
            of_kind(o, 2).iter().map(|e| (e.point[0], top)).collect(),
            FAILED,
            Shape::Cross,
        ),
        group(
            format!("best: {}", num(bo)),
            vec![(best.point[0], bo)],
            BEST,
            Shape::Ring,
        ),
    ];
    Figure {
        title,
        x_label: &p0.label,
        y_label: obj,
        log_x: p0.scale == TuneScale::Log,
        log_y: false,
        series: groups,
    }
}

fn evaluation_map<'a>(
    title: &'a str,
    spec: &'a TuneSpec,
    o: &TuneOutcome,
    obj: &'a str,
) -> Figure<'a, Group> {
    let (p0, p1) = (&spec.params[0], &spec.params[1]);
    let at = |es: &[&Evaluation]| -> Vec<(f64, f64)> {
        es.iter().map(|e| (e.point[0], e.point[1])).collect()
    };
    let adm = of_kind(o, 0);
    let mut vals: Vec<f64> = adm.iter().filter_map(|e| e.standing.objective()).collect();
    vals.sort_by(f64::total_cmp);
    let q = |f: f64| {
        vals.get(((vals.len().saturating_sub(1)) as f64 * f) as usize)
            .copied()
            .unwrap_or(0.0)
    };
    let cuts = [q(0.25), q(0.5), q(0.75), f64::INFINITY];
    let mut groups = Vec::new();
    let mut lo = f64::NEG_INFINITY;
    for (k, &hi) in cuts.iter().enumerate() {
        let band: Vec<&Evaluation> = adm
            .iter()
            .copied()
            .filter(|e| e.standing.objective().is_some_and(|v| v > lo && v <= hi))
            .collect();
        let label = if hi.is_finite() {
            format!("quartile {}: objective ≤ {hi:.6e}", k + 1)
        } else {
            format!("quartile 4: objective > {lo:.6e}")
        };
        groups.push(group(label, at(&band), BANDS[k], Shape::Dot));
        lo = hi;
    }
    let best = o.best();
    let bo = best.standing.objective().unwrap_or(f64::NAN);
    groups.push(group(
        "violates a constraint".into(),
        at(&of_kind(o, 1)),
        VIOLATING,
        Shape::Dot,
    ));
    groups.push(group(
        "no certified design / failed".into(),
        at(&of_kind(o, 2)),
        FAILED,
        Shape::Cross,
    ));
    groups.push(group(
        format!("best: {obj} = {}", num(bo)),
        vec![(best.point[0], best.point[1])],
        BEST,
        Shape::Ring,
    ));
    Figure {
        title,
        x_label: &p0.label,
        y_label: &p1.label,
        log_x: p0.scale == TuneScale::Log,
        log_y: p1.scale == TuneScale::Log,
        series: groups,
    }
}

/// The summary: best point, objective, certificate margins, evaluations used.
pub(crate) fn summary_markdown(setup: &Setup, r: &TuneReport) -> String {
    let o = &r.outcome;
    let best = o.best();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "### Tune `{}` ({}, scenario `{}`)\n",
        r.name,
        setup.loaded.file.display(),
        r.config.scenario
    );
    let params: Vec<String> = r
        .config
        .params
        .iter()
        .map(|p| {
            format!(
                "`{}` in [{:e}, {:e}] ({})",
                p.path,
                p.range[0],
                p.range[1],
                if p.scale == TuneScale::Log {
                    "log"
                } else {
                    "linear"
                }
            )
        })
        .collect();
    let _ = writeln!(
        s,
        "Parameters: {}; objective: {}{}.\n",
        params.join(", "),
        objective_name(r.config.objective),
        if r.config.constraints.is_empty() {
            String::new()
        } else {
            format!(
                "; constraints: {}",
                r.config
                    .constraints
                    .iter()
                    .map(|c| format!("`{c}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    );
    let failed = o
        .evaluations
        .iter()
        .filter(|e| matches!(e.standing, Standing::Failed { .. }))
        .count();
    let violating = o
        .evaluations
        .iter()
        .filter(|e| matches!(e.standing, Standing::Violating { .. }))
        .count();
    let _ = writeln!(s, "| best point | {} | certified | closed-loop margin | error-dynamics margin | min relative bound margin | evaluations (failed, violating) | rounds | stopped |", objective_name(r.config.objective));
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    let m = |k: &str| {
        r.margins
            .iter()
            .find(|(n, _)| n.starts_with(k))
            .map(|(_, v)| num(*v))
            .unwrap_or_else(|| "—".into())
    };
    let labels: Vec<String> = r
        .config
        .params
        .iter()
        .map(|p| p.label.clone().unwrap_or_else(|| p.path.clone()))
        .collect();
    let _ = writeln!(
        s,
        "| {} | {} | {} | {} | {} | {} | {} ({failed}, {violating}) | {} | {} |",
        point_text(&labels, &best.point),
        best.standing.objective().map(num).unwrap_or_default(),
        if r.margins.is_empty() {
            "observer only (feedthrough)"
        } else {
            "pass"
        },
        m("margin.hurwitz.closed_loop"),
        m("margin.error_dynamics"),
        m("margin.min_relative_bound"),
        o.evaluations.len(),
        o.rounds,
        o.stop,
    );
    if o.resumed > 0 {
        let _ = writeln!(
            s,
            "\n{} evaluation(s) resumed from the JSON-lines file.",
            o.resumed
        );
    }
    let files: Vec<String> = r
        .files
        .iter()
        .map(|f| format!("`{}`", f.display()))
        .collect();
    let _ = writeln!(s, "\nFiles: {}", files.join(", "));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_the_files_and_the_best_design_replays() {
        let root = crate::root();
        let setup = load(&root.join("tests/data/small.toml")).unwrap();
        let dir = std::env::temp_dir().join(format!("phs-xtask-tune-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let tc = TuneConfig {
            scenario: "obsf_lmi".into(),
            params: flag_params(&["feedback.lmi.Delta1".into()], &["1e-3,3e-2".into()]).unwrap(),
            objective: TuneObjective::SettlingTime,
            constraints: vec![],
            budget: Some(13),
        };
        let lines = std::sync::Mutex::new(Vec::new());
        let log = |l: &str| lines.lock().unwrap().push(l.to_string());
        let svg = dir.join("t.svg");
        let r = tune_into(&setup, &BTreeMap::new(), "d1", &tc, 2, &dir, &svg, &log).unwrap();
        assert_eq!(r.outcome.evaluations.len(), 13);
        // One progress line per evaluation, with the best so far and the evaluations left.
        let lines = lines.into_inner().unwrap();
        assert_eq!(lines.iter().filter(|l| l.contains("left]")).count(), 13);
        assert!(lines
            .iter()
            .any(|l| l.contains("[13/13, 0 left]") && l.contains("| best")));
        for f in [
            "tune_d1.jsonl",
            "tune_d1.csv",
            "tune_d1.md",
            "tune_d1_design.json",
            "t.svg",
        ] {
            assert!(dir.join(f).exists(), "{f}");
        }
        let csv = std::fs::read_to_string(dir.join("tune_d1.csv")).unwrap();
        assert_eq!(csv.lines().count(), 14);
        // `simulate --design` reads the best design and reproduces the best closed loop.
        let set = crate::simulate::set_from_file(&setup, &dir.join("tune_d1_design.json")).unwrap();
        let plant = setup.plant(None).unwrap();
        let sim = setup.run_scenario(&plant, &set, "obsf_lmi", None).unwrap();
        let best = r.outcome.best().standing.objective().unwrap();
        assert_eq!(sim.metrics.settling.time(), Some(best));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn flag_ranges_and_names() {
        let p = flag_params(&["a.b.identity".into()], &["1,2,linear".into()]).unwrap();
        assert_eq!(p[0].scale, TuneScale::Linear);
        assert_eq!(flag_name(&p), "b");
        assert!(flag_params(&["a".into()], &[])
            .unwrap_err()
            .to_string()
            .contains("--range"));
        assert!(flag_params(&["a".into()], &["1,x".into()])
            .unwrap_err()
            .to_string()
            .contains("`x`"));
        assert!(flag_params(&["a".into()], &["1,2,cubic".into()])
            .unwrap_err()
            .to_string()
            .contains("cubic"));
        assert!(parse_objective("ise").is_ok() && parse_objective("fast").is_err());
    }
}
