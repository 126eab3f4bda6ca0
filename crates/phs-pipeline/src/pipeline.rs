//! Config → design model ([`crate::model`]) → designs and certificates ([`crate::design`]) →
//! simulations ([`crate::simulation`]) → metrics and records ([`crate::records`]).
//!
//! [`Setup`] is a config made ready (its design model and `D_c`); every stage is a method of it
//! or a function of it, and every error names the config file, the key path and the reason.

use std::collections::BTreeMap;

use faer::Mat;

use crate::config::LoadedConfig;
use crate::error::PipelineError;
use crate::nonlinear_plant::NonlinearPlant;

use crate::design::{eval_param, Def};
pub use crate::design::{
    natural_annihilator, DesignOutcome, DesignParams, DesignSet, ObserverOutcome, RelaxInfo,
    RELAX_BACKOFF,
};
use crate::model::build_design_model;
pub use crate::model::{discretize_model, resolutions, DesignModel};
pub use crate::records::{
    controller_from_record, design_metrics, designs_from_json, matching_residual, slug,
    DesignEntry, DesignsFile,
};
pub use crate::simulation::{PlantModel, SimOutcome, TimeSettings};

/// A config made ready: the design model, D_c and (for nonlinear models) the nonlinear plant.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The config.
    pub loaded: LoadedConfig,
    /// The design model.
    pub design: DesignModel,
    /// `D_c`.
    pub dc: Mat<f64>,
    /// The nonlinear plant at its operating point (MEMS, expression models).
    pub nonlinear: Option<NonlinearPlant>,
}

pub(crate) fn err(loaded: &LoadedConfig, path: &str, msg: impl Into<String>) -> PipelineError {
    PipelineError::Config(loaded.error(path, msg))
}

/// `e` if it is already located in the config's file, else `e` located at `path`.
pub(crate) fn located(
    loaded: &LoadedConfig,
    path: &str,
    e: impl Into<PipelineError>,
) -> PipelineError {
    e.into().at(loaded, path)
}

impl Setup {
    /// Builds the design model and D_c of a config, validating every model field.
    pub fn new(loaded: LoadedConfig) -> Result<Self, PipelineError> {
        let (design, nonlinear) = build_design_model(&loaded)?;
        let m = design.phs.m();
        let dc = eval_param(
            &loaded,
            &design,
            "Dc",
            &loaded.config.dc,
            m,
            false,
            Some(Def::Pd),
        )?;
        let setup = Setup {
            loaded,
            design,
            dc,
            nonlinear,
        };
        setup.check_settle_signal()?;
        Ok(setup)
    }
}

/// The entry `name` of `map` (the `what`s of the config, or the designs made of them), or an
/// error located at `key`: "no WHAT `NAME`; defined: `a`, `b`" (or "(none)").
pub fn named<'a, T>(
    loaded: &LoadedConfig,
    map: &'a BTreeMap<String, T>,
    name: &str,
    key: &str,
    what: &str,
) -> Result<&'a T, PipelineError> {
    map.get(name).ok_or_else(|| {
        err(
            loaded,
            key,
            format!("no {what} `{name}`; defined: {}", keys(map)),
        )
    })
}

/// The names of `m`, each in backticks, comma-separated; "(none)" for none.
fn keys<V>(m: &BTreeMap<String, V>) -> String {
    if m.is_empty() {
        return "(none)".into();
    }
    m.keys()
        .map(|k| format!("`{k}`"))
        .collect::<Vec<_>>()
        .join(", ")
}
