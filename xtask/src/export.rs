//! `export`: the design model or the simulation plant as JSON.

use std::path::Path;
use std::process::ExitCode;

use phs_pipeline::config::load_config;
use phs_pipeline::io::write_json;
use phs_pipeline::pipeline::{discretize_model, resolutions, Setup};

use crate::error::{usage, CliError};
use crate::ModelChoice;

pub(crate) fn cmd_export(
    config: &Path,
    model: ModelChoice,
    out: &Path,
) -> Result<ExitCode, CliError> {
    let loaded = load_config(config)?;
    let v = match resolutions(&loaded) {
        Some((dn, pn)) => {
            let n_d = match model {
                ModelChoice::Design => dn,
                ModelChoice::Plant => pn,
            };
            let d = discretize_model(&loaded, n_d)?.ok_or_else(|| usage("not a BC-PHS model"))?;
            phs_discretize::export_json(&d)
        }
        None => {
            if matches!(model, ModelChoice::Plant)
                && matches!(
                    loaded.config.model,
                    phs_pipeline::config::ModelConfig::Mems(_)
                        | phs_pipeline::config::ModelConfig::Nonlinear(_)
                )
            {
                let key = match loaded.config.model {
                    phs_pipeline::config::ModelConfig::Mems(_) => "model.mems: the MEMS plant is nonlinear (eq. (15)); only --model design (its linearization, eq. (16)) can be exported",
                    _ => "model.nonlinear: the plant is nonlinear; only --model design (its linearization at the operating point) can be exported",
                };
                return Err(usage(format!("{}: {key}", config.display())));
            }
            let setup = Setup::new(loaded)?;
            let p = &setup.design.phs;
            let rows = |m: faer::MatRef<'_, f64>| phs_core::dense::to_rows(m);
            let mut v = serde_json::json!({
                "J": rows(p.j()), "R": rows(p.r()), "Q": rows(p.q()), "B": rows(p.b()),
                "A": rows(p.a().as_ref()), "C": rows(p.c().as_ref()),
            });
            for (k, m) in &setup.design.outputs {
                v[k] = serde_json::to_value(rows(m.as_ref())).unwrap_or_default();
            }
            if let Some(p) = &setup.nonlinear {
                v["equilibrium"] = serde_json::json!({
                    "states": p.states, "x": p.x, "u": p.u, "y": p.y,
                });
            }
            v
        }
    };
    write_json(out, &v)?;
    println!("wrote {}", out.display());
    Ok(ExitCode::SUCCESS)
}
