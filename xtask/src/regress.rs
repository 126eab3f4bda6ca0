//! `regress`: the `[regress]` designs and closed loops against the committed baselines.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use phs_examples::config::{load_config, LoadedConfig};
use phs_examples::io::write_atomic;
use phs_examples::pipeline::Setup;
use phs_examples::regress::{format_drifts, Baselines, Tolerance};
use phs_examples::runner::regress_measure;
use phs_lmi::design::DesignOptions;

use crate::{embedded, root};

fn default_tolerances() -> BTreeMap<String, Tolerance> {
    [
        (
            "default",
            Tolerance {
                rel: 1e-3,
                abs: 1e-12,
            },
        ),
        (
            "settling_time",
            Tolerance {
                rel: 0.02,
                abs: 0.0,
            },
        ),
        (
            "overshoot",
            Tolerance {
                rel: 0.05,
                abs: 1e-3,
            },
        ),
        (
            "final_deviation_rel",
            Tolerance {
                rel: 0.05,
                abs: 1e-4,
            },
        ),
        (
            "margin.",
            Tolerance {
                rel: 0.05,
                abs: 1e-12,
            },
        ),
        (
            "matching_residual",
            Tolerance {
                rel: 0.0,
                abs: 1e-8,
            },
        ),
        (
            "norm_",
            Tolerance {
                rel: 0.02,
                abs: 0.0,
            },
        ),
        (
            "relax.",
            Tolerance {
                rel: 0.02,
                abs: 0.0,
            },
        ),
    ]
    .into_iter()
    .map(|(k, t)| (k.to_string(), t))
    .collect()
}

pub(crate) fn cmd_regress(
    bless: bool,
    baseline: &Path,
    configs: &[PathBuf],
) -> Result<ExitCode, String> {
    let baseline = if baseline.is_relative() && !baseline.exists() {
        root().join(baseline)
    } else {
        baseline.to_path_buf()
    };
    let loaded: Vec<LoadedConfig> = if configs.is_empty() {
        embedded()?
    } else {
        configs
            .iter()
            .map(|c| load_config(c).map_err(|e| e.to_string()))
            .collect::<Result<_, _>>()?
    };
    let t0 = Instant::now();
    let mut measured = BTreeMap::new();
    for l in loaded {
        let name = l.file.display().to_string();
        let setup = Setup::new(l)?;
        let m = regress_measure(&setup, &DesignOptions::default())
            .map_err(|e| format!("{name}: {e}"))?;
        measured.extend(m);
    }
    println!(
        "regress: measured {} config(s) in {:.2} s",
        measured.len(),
        t0.elapsed().as_secs_f64()
    );
    if bless {
        let tolerances = Baselines::load(&baseline)
            .map(|b| b.tolerances)
            .unwrap_or_else(|_| default_tolerances());
        let b = Baselines {
            tolerances,
            metrics: measured,
        };
        write_atomic(&baseline, b.to_toml()?.as_bytes())?;
        println!("blessed {}", baseline.display());
        return Ok(ExitCode::SUCCESS);
    }
    let b = Baselines::load(&baseline)?;
    let drifts = b.compare(&measured);
    if drifts.is_empty() {
        let n: usize = measured
            .values()
            .flat_map(|s| s.values())
            .map(|m| m.len())
            .sum();
        println!(
            "regress: {n} metrics within tolerance of {}",
            baseline.display()
        );
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "regress: {} metric(s) drifted from {}:\n{}",
            drifts.len(),
            baseline.display(),
            format_drifts(&drifts)
        );
        eprintln!("(run `cargo xtask regress --bless` to accept the new values)");
        Ok(ExitCode::FAILURE)
    }
}
