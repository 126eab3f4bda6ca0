//! `regress`: the `[regress]` designs and closed loops against the committed baselines.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use crate::common::{design_options, embedded, BASELINES};
use crate::error::{usage, CliError};
use phs_pipeline::io::write_atomic;
use phs_pipeline::load::load_config;
use phs_pipeline::loaded::LoadedConfig;
use phs_pipeline::regress::{self, format_drifts, Baselines, Tolerance};
use phs_pipeline::setup::Setup;
use phs_pipeline::PipelineError;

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

/// Where the baseline is: the `--baseline` file (relative to the current directory), else
/// `baselines.toml` next to the first `--config`, else the copy embedded with the configs —
/// which `--bless` cannot rewrite, so it writes `configs/baselines.toml` of the current
/// directory (a checkout's root) and refuses when there is none.
enum BaselineSource {
    File(PathBuf),
    Embedded,
}

fn baseline_source(
    bless: bool,
    baseline: Option<&Path>,
    configs: &[PathBuf],
) -> Result<BaselineSource, CliError> {
    if let Some(b) = baseline {
        return Ok(BaselineSource::File(b.to_path_buf()));
    }
    if let Some(c) = configs.first() {
        let dir = c.parent().unwrap_or(Path::new(""));
        return Ok(BaselineSource::File(dir.join("baselines.toml")));
    }
    if !bless {
        return Ok(BaselineSource::Embedded);
    }
    let checkout = PathBuf::from(BASELINES.0);
    if checkout.is_file() {
        Ok(BaselineSource::File(checkout))
    } else {
        Err(usage(format!(
            "regress --bless: the embedded baseline cannot be rewritten and there is no {} \
             in the current directory; give the file to write with --baseline FILE",
            BASELINES.0
        )))
    }
}

fn load_baselines(src: &BaselineSource) -> Result<Baselines, CliError> {
    let b = match src {
        BaselineSource::File(p) => Baselines::load(p)?,
        BaselineSource::Embedded => Baselines::parse(
            BASELINES.1,
            Path::new(&format!("{} (embedded)", BASELINES.0)),
        )?,
    };
    Ok(b)
}

pub(crate) fn cmd_regress(
    bless: bool,
    baseline: Option<&Path>,
    configs: &[PathBuf],
) -> Result<ExitCode, CliError> {
    let src = baseline_source(bless, baseline, configs)?;
    let shown = match &src {
        BaselineSource::File(p) => p.display().to_string(),
        BaselineSource::Embedded => format!("{} (embedded)", BASELINES.0),
    };
    let loaded: Vec<LoadedConfig> = if configs.is_empty() {
        embedded()?
    } else {
        configs
            .iter()
            .map(|c| load_config(c).map_err(CliError::from))
            .collect::<Result<_, _>>()?
    };
    let t0 = Instant::now();
    let mut measured = BTreeMap::new();
    for l in loaded {
        let name = l.file.display().to_string();
        let setup = Setup::new(l)?;
        let failed = |what: &str, e: &PipelineError| eprintln!("regress: {what} failed: {e}");
        let m = regress::measure(&setup, &design_options(None), &failed).map_err(|source| {
            CliError::InConfig {
                name: name.clone(),
                source: Box::new(source),
            }
        })?;
        measured.extend(m);
    }
    println!(
        "regress: measured {} config(s) in {:.2} s",
        measured.len(),
        t0.elapsed().as_secs_f64()
    );
    if bless {
        let BaselineSource::File(path) = &src else {
            return Err(usage("regress --bless needs a baseline file"));
        };
        let tolerances = Baselines::load(path)
            .map(|b| b.tolerances)
            .unwrap_or_else(|_| default_tolerances());
        let b = Baselines {
            tolerances,
            metrics: measured,
        };
        write_atomic(path, b.to_toml()?.as_bytes())?;
        println!("blessed {}", path.display());
        return Ok(ExitCode::SUCCESS);
    }
    let b = load_baselines(&src)?;
    let drifts = b.compare(&measured);
    if drifts.is_empty() {
        let n: usize = measured
            .values()
            .flat_map(|s| s.values())
            .map(|m| m.len())
            .sum();
        println!("regress: {n} metrics within tolerance of {shown}");
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "regress: {} metric(s) drifted from {shown}:\n{}",
            drifts.len(),
            format_drifts(&drifts)
        );
        eprintln!("(run `cargo xtask regress --bless` to accept the new values)");
        Ok(ExitCode::FAILURE)
    }
}
