//! Stage 1 — the design model of a config: the linear PHS designed on (a BC-PHS discretized
//! at its design resolution, a linear model from matrices, or the MEMS linearized at its
//! equilibrium) with its named output rows.

use std::collections::BTreeMap;

use crate::nonlinear_plant::NonlinearPlant;
use faer::Mat;
use phs_core::LinearPhs;
use phs_discretize::{Discretized, PointQuantity};

use crate::config::{LoadedConfig, ModelConfig, OutputRowConfig};
use crate::error::{invalid, PipelineError};
use crate::pipeline::err;

/// The design model with its named output rows.
#[derive(Debug, Clone)]
pub struct DesignModel {
    /// The linear PHS designed on.
    pub phs: LinearPhs,
    /// Named output rows (k×n each).
    pub outputs: BTreeMap<String, Mat<f64>>,
    /// The discretization, for BC-PHS models.
    pub discretized: Option<Discretized>,
}

fn discretized_phs(loaded: &LoadedConfig, d: &Discretized) -> Result<DesignModel, PipelineError> {
    let phs = d
        .to_linear_phs()
        .map_err(|e| err(loaded, "model", e.to_string()))?;
    let outputs = d
        .outputs()
        .iter()
        .map(|(k, row)| (k.clone(), Mat::from_fn(1, row.len(), |_, j| row[j])))
        .collect();
    Ok(DesignModel {
        phs,
        outputs,
        discretized: Some(d.clone()),
    })
}

/// Discretizes the BC-PHS model of a config with `n_d` elements (None for non-BC-PHS models).
pub fn discretize_model(
    loaded: &LoadedConfig,
    n_d: usize,
) -> Result<Option<Discretized>, PipelineError> {
    let d = match &loaded.config.model {
        ModelConfig::Timoshenko(t) => {
            let p = phs_examples::TimoshenkoParams {
                t: t.t.clone(),
                rho: t.rho.clone(),
                ei: t.ei.clone(),
                i_rho: t.i_rho.clone(),
                domain: [t.a, t.b],
                n_d,
                left_actuated: false,
                damping_w: None,
                damping_phi: None,
            };
            p.discretize()
                .map_err(|e| err(loaded, "model.timoshenko", e.to_string()))?
        }
        ModelConfig::String(s) => {
            let p = phs_examples::StringParams {
                t: s.t.clone(),
                rho: s.rho.clone(),
                domain: [s.a, s.b],
                n_d,
                fixed_end: phs_discretize::End::Left,
                fixed_end_actuated: false,
                damping: None,
            };
            p.discretize()
                .map_err(|e| err(loaded, "model.string", e.to_string()))?
        }
        ModelConfig::Bcphs(b) => {
            let mut spec = b.spec.clone();
            spec.n_d = n_d;
            let mut d = phs_discretize::discretize(&spec)
                .map_err(|e| err(loaded, "model.bcphs.spec", e.to_string()))?;
            for (name, o) in &b.outputs {
                let path = format!("model.bcphs.outputs.{name}");
                let row = match o {
                    OutputRowConfig::Point {
                        variable,
                        at,
                        co_energy,
                    } => {
                        let q = if *co_energy {
                            PointQuantity::CoEnergy
                        } else {
                            PointQuantity::State
                        };
                        d.point_row(variable, *at, q)
                    }
                    OutputRowConfig::Integral { variable, weight } => {
                        let w = weight
                            .clone()
                            .unwrap_or(phs_discretize::Coefficient::Constant(1.0));
                        d.integral_row(variable, &|z| w.eval(z))
                    }
                }
                .map_err(|e| err(loaded, &path, e.to_string()))?;
                d.insert_output(name, row)
                    .map_err(|e| err(loaded, &path, e.to_string()))?;
            }
            d
        }
        _ => return Ok(None),
    };
    Ok(Some(d))
}

/// The design/plant resolutions of a BC-PHS config.
pub fn resolutions(loaded: &LoadedConfig) -> Option<(usize, usize)> {
    match &loaded.config.model {
        ModelConfig::Timoshenko(t) => Some((t.design_n_d, t.plant_n_d)),
        ModelConfig::String(s) => Some((s.design_n_d, s.plant_n_d)),
        ModelConfig::Bcphs(b) => Some((b.spec.n_d, b.plant_n_d)),
        _ => None,
    }
}

pub(crate) fn build_design_model(
    loaded: &LoadedConfig,
) -> Result<(DesignModel, Option<NonlinearPlant>), PipelineError> {
    if let Some((nd, _)) = resolutions(loaded) {
        let d = discretize_model(loaded, nd)?.ok_or_else(|| invalid("not a BC-PHS model"))?;
        return Ok((discretized_phs(loaded, &d)?, None));
    }
    match &loaded.config.model {
        ModelConfig::Mems(c) => {
            let plant = NonlinearPlant::from_mems(loaded, c)?;
            Ok((plant.design_model(loaded)?, Some(plant)))
        }
        ModelConfig::Nonlinear(c) => {
            let plant = NonlinearPlant::from_config(loaded, c)?;
            Ok((plant.design_model(loaded)?, Some(plant)))
        }
        ModelConfig::Linear(c) => {
            let ld = |name: &str, s: &crate::sources::MatrixSource| {
                s.load(&loaded.base_dir)
                    .map_err(|e| err(loaded, &format!("model.linear.{name}"), e.to_string()))
            };
            let (j, r, q, b) = (
                ld("J", &c.j)?,
                ld("R", &c.r)?,
                ld("Q", &c.q)?,
                ld("B", &c.b)?,
            );
            let phs = LinearPhs::new(j, r, q, b)
                .map_err(|e| err(loaded, "model.linear", e.to_string()))?;
            let mut outputs = BTreeMap::new();
            for (name, s) in &c.outputs {
                let m = ld(&format!("outputs.{name}"), s)?;
                if m.ncols() != phs.n() {
                    return Err(err(
                        loaded,
                        &format!("model.linear.outputs.{name}"),
                        format!("has {} columns, the state has n = {}", m.ncols(), phs.n()),
                    ));
                }
                outputs.insert(name.clone(), m);
            }
            Ok((
                DesignModel {
                    phs,
                    outputs,
                    discretized: None,
                },
                None,
            ))
        }
        _ => Err(err(loaded, "model", "unsupported model")),
    }
}
