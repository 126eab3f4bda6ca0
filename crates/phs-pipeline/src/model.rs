//! Stage 1 — the design model of a config: the linear PHS designed on (a BC-PHS discretized
//! at its design resolution, a linear model from matrices, or a nonlinear model linearized at
//! its operating point) with its named output rows; and the parameter matrices of the config
//! evaluated against it.

use std::collections::BTreeMap;

use faer::Mat;
use phs_core::dense::sym_eigenvalues;
use phs_core::LinearPhs;
use phs_discretize::{Discretized, PointQuantity};

use crate::config::{ModelConfig, OutputRowConfig};
use crate::error::{invalid, PipelineError};
use crate::loaded::{err, LoadedConfig};
use crate::matexpr::{MatContext, MatExpr};
use crate::nonlinear_plant::NonlinearPlant;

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

/// The design model of a config and, for a nonlinear model, its nonlinear plant.
pub(crate) fn build_design_model(
    loaded: &LoadedConfig,
) -> Result<(DesignModel, Option<NonlinearPlant>), PipelineError> {
    if let Some((nd, _)) = resolutions(loaded) {
        let d = discretize_model(loaded, nd)?.ok_or_else(|| invalid("not a BC-PHS model"))?;
        return Ok((discretized_phs(loaded, &d)?, None));
    }
    match &loaded.config.model {
        ModelConfig::Mems(c) => linearized(loaded, NonlinearPlant::from_mems(loaded, c)?),
        ModelConfig::Nonlinear(c) => linearized(loaded, NonlinearPlant::from_config(loaded, c)?),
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

/// The design model of a nonlinear plant (its linearization), with the plant.
fn linearized(
    loaded: &LoadedConfig,
    plant: NonlinearPlant,
) -> Result<(DesignModel, Option<NonlinearPlant>), PipelineError> {
    let lin = plant.linearization(loaded)?;
    let model = DesignModel {
        phs: lin.phs,
        outputs: lin.outputs,
        discretized: None,
    };
    Ok((model, Some(plant)))
}

/// Required definiteness of a parameter matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Def {
    /// Positive definite.
    Pd,
    /// Positive semidefinite.
    Psd,
}

/// The parameter matrix `e` at `path` evaluated against the design model (`dim`×`dim`; its
/// `CᵀC` and named-output terms are those of the state space when `state`), checked symmetric
/// and, with `def`, definite.
pub(crate) fn eval_param(
    loaded: &LoadedConfig,
    design: &DesignModel,
    path: &str,
    e: &MatExpr,
    dim: usize,
    state: bool,
    def: Option<Def>,
) -> Result<Mat<f64>, PipelineError> {
    let c = design.phs.c();
    let ctx = MatContext {
        dim,
        c: state.then_some(&c),
        outputs: state.then_some(&design.outputs),
        base_dir: &loaded.base_dir,
    };
    let m = e.eval(&ctx).map_err(|r| err(loaded, path, r.to_string()))?;
    let asym = (&m - m.transpose()).norm_max();
    if asym > 1e-12 * m.norm_max().max(1e-300) {
        return Err(err(
            loaded,
            path,
            format!("not symmetric (max |M − Mᵀ| = {asym:.3e})"),
        ));
    }
    if let Some(def) = def {
        let ev = sym_eigenvalues(path, m.as_ref()).map_err(|e| err(loaded, path, e.to_string()))?;
        let lmin = ev.iter().copied().fold(f64::INFINITY, f64::min);
        let lmax = ev.iter().copied().fold(0.0f64, |a, b| a.max(b.abs()));
        match def {
            Def::Pd if lmin <= 1e-14 * lmax || lmin.is_nan() || dim == 0 => {
                return Err(err(
                    loaded,
                    path,
                    format!("not positive definite (eigenvalue {lmin:.4e})"),
                ))
            }
            Def::Psd if lmin < -1e-12 * lmax => {
                return Err(err(
                    loaded,
                    path,
                    format!("not positive semidefinite (eigenvalue {lmin:.4e})"),
                ))
            }
            _ => {}
        }
    }
    Ok(m)
}
