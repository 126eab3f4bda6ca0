//! `export`: the design model or the simulation plant as JSON.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::ExitCode;

use phs_discretize::ExportedModel;
use serde::Serialize;

use phs_pipeline::io::write_json;
use phs_pipeline::load::load_config;
use phs_pipeline::model::{discretize_model, resolutions};
use phs_pipeline::setup::Setup;

use crate::error::{usage, CliError};

pub(crate) fn cmd_export(
    config: &Path,
    model: ModelChoice,
    out: &Path,
) -> Result<ExitCode, CliError> {
    let loaded = load_config(config)?;
    match resolutions(&loaded) {
        Some((dn, pn)) => {
            let n_d = match model {
                ModelChoice::Design => dn,
                ModelChoice::Plant => pn,
            };
            let d = discretize_model(&loaded, n_d)?.ok_or_else(|| usage("not a BC-PHS model"))?;
            write_json(out, &ExportedModel::new(&d))?;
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
            write_json(out, &MatrixModel::new(&setup))?;
        }
    }
    println!("wrote {}", out.display());
    Ok(ExitCode::SUCCESS)
}

/// A design model without a grid (linear, MEMS, nonlinear), as `export` writes it.
#[derive(Serialize)]
struct MatrixModel {
    #[serde(rename = "J")]
    j: Vec<Vec<f64>>,
    #[serde(rename = "R")]
    r: Vec<Vec<f64>>,
    #[serde(rename = "Q")]
    q: Vec<Vec<f64>>,
    #[serde(rename = "B")]
    b: Vec<Vec<f64>>,
    /// `A = (J − R)Q`.
    #[serde(rename = "A")]
    a: Vec<Vec<f64>>,
    /// `C = BᵀQ`.
    #[serde(rename = "C")]
    c: Vec<Vec<f64>>,
    /// Named output rows.
    #[serde(flatten)]
    outputs: BTreeMap<String, Vec<Vec<f64>>>,
    /// The operating point of a model designed on its linearization.
    #[serde(skip_serializing_if = "Option::is_none")]
    equilibrium: Option<Equilibrium>,
}

/// `x*`, `u*`, `y*` with the state names.
#[derive(Serialize)]
struct Equilibrium {
    states: Vec<String>,
    x: Vec<f64>,
    u: Vec<f64>,
    y: Vec<f64>,
}

impl MatrixModel {
    fn new(setup: &Setup) -> Self {
        let p = &setup.design.phs;
        let rows = |m: faer::MatRef<'_, f64>| phs_core::dense::to_rows(m);
        MatrixModel {
            j: rows(p.j()),
            r: rows(p.r()),
            q: rows(p.q()),
            b: rows(p.b()),
            a: rows(p.a().as_ref()),
            c: rows(p.c().as_ref()),
            outputs: setup
                .design
                .outputs
                .iter()
                .map(|(k, m)| (k.clone(), rows(m.as_ref())))
                .collect(),
            equilibrium: setup.nonlinear.as_ref().map(|p| Equilibrium {
                states: p.states.clone(),
                x: p.x.clone(),
                u: p.u.clone(),
                y: p.y.clone(),
            }),
        }
    }
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub(crate) enum ModelChoice {
    /// The model the controller is designed on.
    Design,
    /// The (finer) simulation plant.
    Plant,
}
