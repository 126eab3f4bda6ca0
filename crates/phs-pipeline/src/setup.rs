//! [`Setup`]: a config made ready — its design model, `D_c` and (for nonlinear models) the
//! nonlinear plant. The stages above it are methods of it ([`crate::design`],
//! [`crate::simulation`]) or functions of it.

use faer::Mat;

use crate::config::SimulationConfig;
use crate::error::PipelineError;
use crate::loaded::{err, LoadedConfig};
use crate::model::{build_design_model, eval_param, Def, DesignModel};
use crate::nonlinear_plant::NonlinearPlant;
use crate::signals::{check_settle_signal, trackable_signals};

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

impl Setup {
    /// Builds the design model and D_c of a config, validating every model field and the
    /// settle signal.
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
        check_settle_signal(&loaded, &design, nonlinear.as_ref())?;
        Ok(Setup {
            loaded,
            design,
            dc,
            nonlinear,
        })
    }

    /// The config's `[simulation]` table, or an error located at `simulation`.
    pub fn simulation(&self) -> Result<&SimulationConfig, PipelineError> {
        self.loaded.config.simulation.as_ref().ok_or_else(|| {
            err(
                &self.loaded,
                "simulation",
                "the config has no [simulation] table",
            )
        })
    }

    /// The names of the signals a simulation of this config records and can track (see
    /// [`crate::signals`]).
    pub fn trackable_signals(&self) -> Vec<String> {
        trackable_signals(&self.design, self.nonlinear.as_ref())
    }
}
