//! Config → design model → designs (observer + feedback for every named design) →
//! certificates → simulations (fine plant / nonlinear plant) → metrics.
//!
//! Every error is a message naming the config file, the field path and the reason.

use std::collections::BTreeMap;
use std::time::Instant;

use faer::Mat;
use phs_core::dense::{matmul, sym_eigenvalues};
use phs_core::{LinearPhs, PhController};
use phs_discretize::{Discretized, PointQuantity};
use phs_lmi::design::{Centering, DesignOptions, DesignRecord, Solver};
use phs_lmi::feedback::{AlphaChoice, Corollary2Params, FeedbackDesign};
use phs_lmi::observer::{BPerp, Corollary1Params, LqeParams, ObserverGain};
use phs_sim::{
    Band, ControlLaw, Metrics, Observer, Probe, ProbeKind, Recording, Reference, SettlingSpec,
    SparseLinearPlant, Trajectory,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::{
    BPerpChoice, BPerpNamed, CenteringChoice, FeedbackMethod, InitialState, Law, LoadedConfig,
    ModelConfig, ObserverMethod, OutputRowConfig, SolverChoice,
};
use crate::matexpr::{MatContext, MatExpr};
use crate::nonlinear_plant::NonlinearPlant;

/// Back-off factor of the `relax` mode: the design uses `min(0.9·t*, 1)·Δ₁`.
pub const RELAX_BACKOFF: f64 = 0.9;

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

/// The simulation plant.
pub enum PlantModel {
    /// A (sparse) linear PHS with named output rows and its initial state.
    Linear {
        /// The plant.
        plant: Box<SparseLinearPlant>,
        /// Output rows (k×n flattened row by row: one Vec per row).
        outputs: BTreeMap<String, Vec<Vec<f64>>>,
        /// `x(0)`.
        x0: Vec<f64>,
        /// State dimension.
        n: usize,
    },
    /// A nonlinear plant around its equilibrium.
    Nonlinear {
        /// The model at its operating point.
        plant: NonlinearPlant,
        /// `x(0)` (absolute).
        x0: Vec<f64>,
    },
}

impl PlantModel {
    /// State dimension.
    pub fn n(&self) -> usize {
        match self {
            PlantModel::Linear { n, .. } => *n,
            PlantModel::Nonlinear { plant, .. } => plant.states.len(),
        }
    }
}

/// Relax-mode summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RelaxInfo {
    /// Largest feasible scaling t* of Δ₁.
    pub t_max: f64,
    /// Scaling used.
    pub t_used: f64,
    /// Whether the configured Δ₁ (t = 1) was feasible.
    pub original_feasible: bool,
}

/// A certified OBSF design.
#[derive(Debug, Clone)]
pub struct DesignOutcome {
    /// The serializable record.
    pub record: DesignRecord,
    /// The controller.
    pub controller: PhController,
    /// Relax details, if `relax = true`.
    pub relax: Option<RelaxInfo>,
    /// Wall time of the feedback stage [s].
    pub seconds: f64,
}

/// A certified observer gain with its wall time.
#[derive(Debug, Clone)]
pub struct ObserverOutcome {
    /// The gain and its certificate.
    pub gain: ObserverGain,
    /// Wall time [s].
    pub seconds: f64,
}

/// All designs of a config (failures kept with their messages).
#[derive(Debug, Clone, Default)]
pub struct DesignSet {
    /// Observers by name.
    pub observers: BTreeMap<String, Result<ObserverOutcome, String>>,
    /// OBSF designs by name.
    pub designs: BTreeMap<String, Result<DesignOutcome, String>>,
}

/// One simulated scenario.
#[derive(Debug, Clone)]
pub struct SimOutcome {
    /// The recorded signals.
    pub trajectory: Trajectory,
    /// Metrics of the settling signal.
    pub metrics: Metrics,
    /// Horizon used [s].
    pub horizon: f64,
    /// Step used [s].
    pub dt: f64,
    /// Wall time [s].
    pub seconds: f64,
}

/// Time settings of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeSettings {
    /// Horizon [s].
    pub horizon: f64,
    /// Step [s].
    pub dt: f64,
    /// Decimation of the recording.
    pub record_every: usize,
}

/// `time` with step `dt` and the same recording interval `time.dt · time.record_every`.
fn with_step(time: TimeSettings, dt: f64) -> Result<TimeSettings, String> {
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(format!("{dt} is not a positive finite step"));
    }
    let interval = time.dt * time.record_every as f64;
    let every_f = interval / dt;
    let every = every_f.round();
    if every < 1.0 || (every_f - every).abs() > 1e-6 * every_f {
        return Err(format!(
            "the recording interval dt·record_every = {interval:e} s of [simulation] is not a \
             whole multiple of {dt:e} s"
        ));
    }
    Ok(TimeSettings {
        dt,
        record_every: every as usize,
        ..time
    })
}

/// The design layer's [`Centering`] of a config choice (the value must be in (0, 1)).
fn centering_of(c: CenteringChoice) -> Result<Centering, String> {
    let (name, v) = match c {
        CenteringChoice::MaxMargin(v) => ("max_margin", v),
        CenteringChoice::Feasibility(v) => ("feasibility", v),
        CenteringChoice::Analytic => return Ok(Centering::Analytic),
    };
    if !(v > 0.0 && v < 1.0) {
        return Err(format!("{name} = {v}: must be a relative margin in (0, 1)"));
    }
    Ok(match c {
        CenteringChoice::MaxMargin(cap) => Centering::MaxMargin { cap },
        CenteringChoice::Feasibility(margin) => Centering::Feasibility { margin },
        CenteringChoice::Analytic => Centering::Analytic,
    })
}

fn err(loaded: &LoadedConfig, path: &str, msg: impl Into<String>) -> String {
    loaded.error(path, msg).to_string()
}

/// `e` if it is already located in the config's file, else `e` located at `path`.
fn located(loaded: &LoadedConfig, path: &str, e: impl ToString) -> String {
    let e = e.to_string();
    if e.starts_with(&loaded.file.display().to_string()) {
        e
    } else {
        err(loaded, path, e)
    }
}

/// Required definiteness of a parameter matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Def {
    Pd,
    Psd,
}

impl Setup {
    /// Builds the design model and D_c of a config, validating every model field.
    pub fn new(loaded: LoadedConfig) -> Result<Self, String> {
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
        Ok(Setup {
            loaded,
            design,
            dc,
            nonlinear,
        })
    }

    /// Evaluates a parameter matrix at `path` of dimension `dim`.
    fn param(
        &self,
        path: &str,
        e: &MatExpr,
        dim: usize,
        state: bool,
        def: Option<Def>,
    ) -> Result<Mat<f64>, String> {
        eval_param(
            &self.loaded,
            &self.design,
            path,
            e,
            dim,
            state,
            def.map(Some).unwrap_or(None),
        )
    }

    /// The Corollary 1 / LQE observer called `name`.
    pub fn design_observer(
        &self,
        name: &str,
        base: &DesignOptions,
    ) -> Result<ObserverOutcome, String> {
        let cfg = &self.loaded.config;
        let o = cfg.observer.get(name).ok_or_else(|| {
            err(
                &self.loaded,
                "observer",
                format!("no observer `{name}`; defined: {}", keys(&cfg.observer)),
            )
        })?;
        let path = format!("observer.{name}");
        let (n, m) = (self.design.phs.n(), self.design.phs.m());
        let mut opts = base.clone();
        if let Some(s) = o.solver {
            opts.solver = solver_of(s);
        }
        if let Some(c) = o.centering {
            opts.centering =
                centering_of(c).map_err(|m| err(&self.loaded, &format!("{path}.centering"), m))?;
        }
        let req = |field: &str, v: &Option<MatExpr>| -> Result<MatExpr, String> {
            v.clone().ok_or_else(|| {
                err(
                    &self.loaded,
                    &path,
                    format!("`{field}` is required for method = \"{:?}\"", o.method).to_lowercase(),
                )
            })
        };
        let forbid = |fields: &[(&str, bool)]| -> Result<(), String> {
            for (f, present) in fields {
                if *present {
                    return Err(err(
                        &self.loaded,
                        &format!("{path}.{f}"),
                        format!("not used by method = \"{}\"", method_name(o.method)),
                    ));
                }
            }
            Ok(())
        };
        let t0 = Instant::now();
        let gain = match o.method {
            ObserverMethod::Lmi => {
                forbid(&[
                    ("Qbar", o.qbar.is_some()),
                    ("Rbar", o.rbar.is_some()),
                    ("Nbar", o.nbar.is_some()),
                    ("poles", o.poles.is_some()),
                ])?;
                let l1 = self.param(
                    &format!("{path}.Lambda1"),
                    &req("Lambda1", &o.lambda1)?,
                    n,
                    true,
                    Some(Def::Pd),
                )?;
                let l2 = self.param(
                    &format!("{path}.Lambda2"),
                    &req("Lambda2", &o.lambda2)?,
                    n,
                    true,
                    Some(Def::Pd),
                )?;
                let x1 = self.param(
                    &format!("{path}.Xi1"),
                    &req("Xi1", &o.xi1)?,
                    n - m,
                    false,
                    Some(Def::Psd),
                )?;
                let x2 = self.param(
                    &format!("{path}.Xi2"),
                    &req("Xi2", &o.xi2)?,
                    n - m,
                    false,
                    Some(Def::Pd),
                )?;
                let gamma = o.gamma.ok_or_else(|| {
                    err(
                        &self.loaded,
                        &path,
                        "`gamma` is required for method = \"lmi\"",
                    )
                })?;
                if !(gamma > 0.0 && gamma.is_finite()) {
                    return Err(err(
                        &self.loaded,
                        &format!("{path}.gamma"),
                        format!("must be > 0, got {gamma}"),
                    ));
                }
                let b_perp = match &o.b_perp {
                    None | Some(BPerpChoice::Named(BPerpNamed::Orthonormal)) => BPerp::Orthonormal,
                    Some(BPerpChoice::Named(BPerpNamed::Natural)) => BPerp::Given(
                        natural_annihilator(&self.design.phs.c())
                            .map_err(|e| err(&self.loaded, &format!("{path}.B_perp"), e))?,
                    ),
                    Some(BPerpChoice::Matrix(src)) => {
                        let bp = src
                            .load(&self.loaded.base_dir)
                            .map_err(|e| err(&self.loaded, &format!("{path}.B_perp"), e))?;
                        if (bp.nrows(), bp.ncols()) != (n - m, n) {
                            return Err(err(
                                &self.loaded,
                                &format!("{path}.B_perp"),
                                format!(
                                    "has shape {}×{}, the annihilator of C needs (n − m)×n = {}×{n}",
                                    bp.nrows(),
                                    bp.ncols(),
                                    n - m
                                ),
                            ));
                        }
                        BPerp::Given(bp)
                    }
                };
                let params = Corollary1Params {
                    lambda1: l1,
                    lambda2: l2,
                    xi1: x1,
                    xi2: x2,
                    gamma,
                    b_perp,
                };
                phs_lmi::observer::observer_lmi(&self.design.phs, self.dc.as_ref(), &params, &opts)
                    .map_err(|e| err(&self.loaded, &path, e.to_string()))?
            }
            ObserverMethod::Lqe => {
                forbid(&[
                    ("Lambda1", o.lambda1.is_some()),
                    ("Lambda2", o.lambda2.is_some()),
                    ("Xi1", o.xi1.is_some()),
                    ("Xi2", o.xi2.is_some()),
                    ("gamma", o.gamma.is_some()),
                    ("B_perp", o.b_perp.is_some()),
                    ("poles", o.poles.is_some()),
                ])?;
                let qbar = self.param(
                    &format!("{path}.Qbar"),
                    &req("Qbar", &o.qbar)?,
                    n,
                    true,
                    Some(Def::Psd),
                )?;
                let rbar = self.param(
                    &format!("{path}.Rbar"),
                    &req("Rbar", &o.rbar)?,
                    m,
                    false,
                    Some(Def::Pd),
                )?;
                if let Some(nb) = o.nbar {
                    if nb != 0.0 {
                        return Err(err(
                            &self.loaded,
                            &format!("{path}.Nbar"),
                            format!("only Nbar = 0 is supported, got {nb}"),
                        ));
                    }
                }
                let params = LqeParams {
                    q_bar: qbar,
                    r_bar: rbar,
                    n_bar: None,
                };
                phs_lmi::observer::observer_lqe(&self.design.phs, self.dc.as_ref(), &params, &opts)
                    .map_err(|e| err(&self.loaded, &path, e.to_string()))?
            }
            ObserverMethod::Place => self.design_observer_place(o, &path, &opts)?,
        };
        Ok(ObserverOutcome {
            gain,
            seconds: t0.elapsed().as_secs_f64(),
        })
    }

    /// The pole-placement branch of [`Self::design_observer`]: only `poles` may be given.
    fn design_observer_place(
        &self,
        o: &crate::config::ObserverConfig,
        path: &str,
        opts: &DesignOptions,
    ) -> Result<ObserverGain, String> {
        for (f, present) in [
            ("Lambda1", o.lambda1.is_some()),
            ("Lambda2", o.lambda2.is_some()),
            ("Xi1", o.xi1.is_some()),
            ("Xi2", o.xi2.is_some()),
            ("gamma", o.gamma.is_some()),
            ("B_perp", o.b_perp.is_some()),
            ("Qbar", o.qbar.is_some()),
            ("Rbar", o.rbar.is_some()),
            ("Nbar", o.nbar.is_some()),
            ("centering", o.centering.is_some()),
            ("solver", o.solver.is_some()),
        ] {
            if present {
                return Err(err(
                    &self.loaded,
                    &format!("{path}.{f}"),
                    "not used by method = \"place\"",
                ));
            }
        }
        let poles: Vec<(f64, f64)> = o
            .poles
            .as_ref()
            .ok_or_else(|| {
                err(
                    &self.loaded,
                    path,
                    "`poles` is required for method = \"place\"",
                )
            })?
            .iter()
            .map(|p| p.parts())
            .collect();
        let params = phs_lmi::placement::PlaceParams::new(poles);
        phs_lmi::placement::observer_place(&self.design.phs, self.dc.as_ref(), &params, opts)
            .map_err(|e| err(&self.loaded, &format!("{path}.poles"), e.to_string()))
    }

    /// The Corollary 2 design `design_name` on an already designed observer.
    pub fn design_feedback(
        &self,
        design_name: &str,
        observer: &ObserverOutcome,
        base: &DesignOptions,
    ) -> Result<DesignOutcome, String> {
        let cfg = &self.loaded.config;
        let d = cfg.designs.get(design_name).ok_or_else(|| {
            err(
                &self.loaded,
                "designs",
                format!("no design `{design_name}`; defined: {}", keys(&cfg.designs)),
            )
        })?;
        let fpath = format!("feedback.{}", d.feedback);
        let f = cfg.feedback.get(&d.feedback).ok_or_else(|| {
            err(
                &self.loaded,
                &format!("designs.{design_name}.feedback"),
                format!(
                    "no feedback `{}`; defined: {}",
                    d.feedback,
                    keys(&cfg.feedback)
                ),
            )
        })?;
        let n = self.design.phs.n();
        let mut opts = base.clone();
        if let Some(s) = f.solver {
            opts.solver = solver_of(s);
        }
        if let Some(c) = f.centering {
            opts.centering =
                centering_of(c).map_err(|m| err(&self.loaded, &format!("{fpath}.centering"), m))?;
        }
        let params = Corollary2Params {
            gamma1: self.param(
                &format!("{fpath}.Gamma1"),
                &f.gamma1,
                n,
                true,
                Some(Def::Psd),
            )?,
            gamma2: self.param(
                &format!("{fpath}.Gamma2"),
                &f.gamma2,
                n,
                true,
                Some(Def::Pd),
            )?,
            delta1: self.param(
                &format!("{fpath}.Delta1"),
                &f.delta1,
                n,
                true,
                Some(Def::Pd),
            )?,
            delta2: self.param(
                &format!("{fpath}.Delta2"),
                &f.delta2,
                n,
                true,
                Some(Def::Pd),
            )?,
        };
        let t0 = Instant::now();
        let l = observer.gain.l.as_ref();
        let (design, relax): (FeedbackDesign, Option<RelaxInfo>) = match (f.method, f.relax) {
            (FeedbackMethod::Lmi, false) => (
                phs_lmi::feedback::feedback_lmi(
                    &self.design.phs,
                    self.dc.as_ref(),
                    l,
                    &params,
                    &opts,
                )
                .map_err(|e| err(&self.loaded, &fpath, e.to_string()))?,
                None,
            ),
            (FeedbackMethod::Lmi, true) => {
                let r = phs_lmi::feedback::feedback_relax(
                    &self.design.phs,
                    self.dc.as_ref(),
                    l,
                    &params,
                    RELAX_BACKOFF,
                    &opts,
                )
                .map_err(|e| err(&self.loaded, &fpath, e.to_string()))?;
                let info = RelaxInfo {
                    t_max: r.t_max,
                    t_used: r.t_used,
                    original_feasible: r.original_feasible,
                };
                (r.design, Some(info))
            }
            (FeedbackMethod::Constructive, relax) => {
                if relax {
                    return Err(err(
                        &self.loaded,
                        &format!("{fpath}.relax"),
                        "`relax` needs method = \"lmi\"",
                    ));
                }
                (
                    phs_lmi::feedback::feedback_constructive(
                        &self.design.phs,
                        self.dc.as_ref(),
                        l,
                        &params,
                        AlphaChoice::default(),
                        &opts,
                    )
                    .map_err(|e| err(&self.loaded, &fpath, e.to_string()))?,
                    None,
                )
            }
        };
        let seconds = t0.elapsed().as_secs_f64();
        let params_json = serde_json::json!({
            "observer": d.observer,
            "feedback": d.feedback,
            "observer_params": serde_json::to_value(&cfg.observer[&d.observer]).unwrap_or_default(),
            "feedback_params": serde_json::to_value(f).unwrap_or_default(),
            "relax": relax,
            "note": d.note,
        });
        let record = DesignRecord::new(
            &self.design.phs,
            self.dc.as_ref(),
            &observer.gain,
            &design,
            params_json,
        );
        Ok(DesignOutcome {
            record,
            controller: design.controller,
            relax,
            seconds,
        })
    }

    /// Every observer and every design of the config (in parallel on the current rayon pool;
    /// results are independent of the number of threads).
    pub fn design_all(&self, opts: &DesignOptions) -> DesignSet {
        let cfg = &self.loaded.config;
        let obs_names: Vec<&String> = cfg.observer.keys().collect();
        let observers: BTreeMap<String, Result<ObserverOutcome, String>> = obs_names
            .par_iter()
            .map(|n| ((*n).clone(), self.design_observer(n, opts)))
            .collect();
        let designs = self.design_some(
            &observers,
            &cfg.designs.keys().cloned().collect::<Vec<_>>(),
            opts,
        );
        DesignSet { observers, designs }
    }

    /// The named designs, given the observers.
    pub fn design_some(
        &self,
        observers: &BTreeMap<String, Result<ObserverOutcome, String>>,
        names: &[String],
        opts: &DesignOptions,
    ) -> BTreeMap<String, Result<DesignOutcome, String>> {
        let cfg = &self.loaded.config;
        names
            .par_iter()
            .map(|name| {
                let r = (|| {
                    let d = cfg.designs.get(name).ok_or_else(|| {
                        err(
                            &self.loaded,
                            "designs",
                            format!("no design `{name}`; defined: {}", keys(&cfg.designs)),
                        )
                    })?;
                    let obs = observers.get(&d.observer).ok_or_else(|| {
                        err(
                            &self.loaded,
                            &format!("designs.{name}.observer"),
                            format!(
                                "no observer `{}`; defined: {}",
                                d.observer,
                                keys(&cfg.observer)
                            ),
                        )
                    })?;
                    let obs = obs
                        .as_ref()
                        .map_err(|e| format!("observer `{}` failed: {e}", d.observer))?;
                    self.design_feedback(name, obs, opts)
                })();
                (name.clone(), r)
            })
            .collect()
    }

    /// The simulation plant (`plant_n_d` overrides the config's resolution for BC-PHS models).
    pub fn plant(&self, plant_n_d: Option<usize>) -> Result<PlantModel, String> {
        build_plant(self, plant_n_d)
    }

    /// Time settings of the config's `[simulation]`, with an optional horizon override.
    pub fn time_settings(&self, horizon: Option<f64>) -> Result<TimeSettings, String> {
        let sim = self.loaded.config.simulation.as_ref().ok_or_else(|| {
            err(
                &self.loaded,
                "simulation",
                "the config has no [simulation] table",
            )
        })?;
        Ok(TimeSettings {
            horizon: horizon.unwrap_or(sim.horizon),
            dt: sim.dt,
            record_every: sim.record_every,
        })
    }

    /// Runs scenario `name` of `[simulation.scenarios]` with the given designs.
    pub fn run_scenario(
        &self,
        plant: &PlantModel,
        set: &DesignSet,
        name: &str,
        time: Option<TimeSettings>,
    ) -> Result<SimOutcome, String> {
        let sim = self.loaded.config.simulation.as_ref().ok_or_else(|| {
            err(
                &self.loaded,
                "simulation",
                "the config has no [simulation] table",
            )
        })?;
        let sc = sim.scenarios.get(name).ok_or_else(|| {
            err(
                &self.loaded,
                "simulation.scenarios",
                format!("no scenario `{name}`; defined: {}", keys(&sim.scenarios)),
            )
        })?;
        let path = format!("simulation.scenarios.{name}");
        let time = match time {
            Some(t) => t,
            None => self.time_settings(sc.horizon)?,
        };
        let time = match sc.dt {
            None => time,
            Some(dt) => {
                with_step(time, dt).map_err(|m| err(&self.loaded, &format!("{path}.dt"), m))?
            }
        };
        let started;
        let plant = match &sc.initial_state {
            None => plant,
            Some(init) => {
                started = crate::nonlinear_plant::started_at(&self.loaded, plant, init, &path)?;
                &started
            }
        };
        match sc.law {
            Law::Feedthrough => {
                let o = sc.observer.as_ref().ok_or_else(|| {
                    err(
                        &self.loaded,
                        &path,
                        "law = \"feedthrough\" needs `observer = \"NAME\"`",
                    )
                })?;
                let obs = set.observers.get(o).ok_or_else(|| {
                    err(
                        &self.loaded,
                        &format!("{path}.observer"),
                        format!("no observer `{o}`; defined: {}", keys(&set.observers)),
                    )
                })?;
                let obs = obs
                    .as_ref()
                    .map_err(|e| err(&self.loaded, &path, format!("observer `{o}` failed: {e}")))?;
                let observer =
                    Observer::luenberger(&self.design.phs, obs.gain.l.as_ref(), self.dc.as_ref())
                        .map_err(|e| located(&self.loaded, &path, e))?;
                let law = ControlLaw::FeedthroughOnly {
                    dc: self.dc.clone(),
                };
                self.simulate(plant, observer, &law, time)
                    .map_err(|e| located(&self.loaded, &path, e))
            }
            Law::Obsf => {
                let dn = sc.design.as_ref().ok_or_else(|| {
                    err(
                        &self.loaded,
                        &path,
                        "law = \"obsf\" needs `design = \"NAME\"`",
                    )
                })?;
                let d = set.designs.get(dn).ok_or_else(|| {
                    err(
                        &self.loaded,
                        &format!("{path}.design"),
                        format!("no design `{dn}`; defined: {}", keys(&set.designs)),
                    )
                })?;
                let d = d
                    .as_ref()
                    .map_err(|e| err(&self.loaded, &path, format!("design `{dn}` failed: {e}")))?;
                let observer = Observer::from_controller(&d.controller, self.design.phs.b())
                    .map_err(|e| located(&self.loaded, &path, e))?;
                let law = ControlLaw::obsf(&d.controller);
                self.simulate(plant, observer, &law, time)
                    .map_err(|e| located(&self.loaded, &path, e))
            }
        }
    }

    /// Simulates the plant with an observer and a law; records every named output and its
    /// estimate, the inputs, outputs and the plant energy; computes the settling metrics.
    pub fn simulate(
        &self,
        plant: &PlantModel,
        observer: Observer,
        law: &ControlLaw,
        time: TimeSettings,
    ) -> Result<SimOutcome, String> {
        let sim = self
            .loaded
            .config
            .simulation
            .as_ref()
            .ok_or("the config has no [simulation] table")?;
        let TimeSettings {
            horizon,
            dt,
            record_every,
        } = time;
        if !(dt > 0.0 && dt.is_finite() && horizon > 0.0 && horizon.is_finite()) {
            return Err(err(
                &self.loaded,
                "simulation",
                format!("needs horizon > 0 and dt > 0, got {horizon:e}, {dt:e}"),
            ));
        }
        let steps_f = horizon / dt;
        let n_steps = steps_f.round() as usize;
        if n_steps == 0 || (steps_f - n_steps as f64).abs() > 1e-6 * steps_f {
            return Err(err(
                &self.loaded,
                "simulation.dt",
                format!("horizon {horizon:e} s is not a whole number of steps of {dt:e} s"),
            ));
        }
        let limits = crate::limits::Limits::from_env().map_err(|e| e.to_string())?;
        limits
            .check(
                crate::limits::Limit::Steps,
                n_steps as f64,
                format!("horizon / dt = {horizon:e} s / {dt:e} s"),
            )
            .map_err(|e| err(&self.loaded, "simulation.horizon", e.to_string()))?;
        if record_every == 0 {
            return Err(err(&self.loaded, "simulation.record_every", "must be ≥ 1"));
        }
        let nd = self.design.phs.n();
        let mut rec = Recording::new(record_every);
        let t0 = Instant::now();
        let limits_rec = (limits, n_steps / record_every + 1);
        let (traj, target) = match plant {
            PlantModel::Linear {
                plant, outputs, x0, ..
            } => {
                for (name, rows) in outputs {
                    let drows = self.design.outputs.get(name);
                    for (i, row) in rows.iter().enumerate() {
                        let nm = if rows.len() == 1 {
                            name.clone()
                        } else {
                            format!("{name}_{i}")
                        };
                        rec = rec.with(Probe::plant(nm.clone(), row.clone()));
                        if let Some(dr) = drows {
                            let drow: Vec<f64> = (0..nd).map(|j| dr[(i, j)]).collect();
                            rec = rec.with(Probe::observer(format!("{nm}_hat"), drow, 0.0));
                        }
                    }
                }
                rec = add_io_probes(rec, self.design.phs.m());
                let xh0 = vec![0.0; nd];
                let lp = phs_sim::LinearClosedLoop::new(plant, observer, law, dt)
                    .map_err(|e| e.to_string())?;
                check_recording(&self.loaded, limits_rec, &rec)?;
                let tr = lp
                    .simulate(x0, &xh0, n_steps, &Reference::Zero, &rec)
                    .map_err(|e| e.to_string())?;
                (tr, sim.settle_target.unwrap_or(0.0))
            }
            PlantModel::Nonlinear { plant, x0 } => {
                let rec = plant.recording(record_every, add_io_probes);
                let dxh0 = plant.observer_initial(sim.observer_initial);
                check_recording(&self.loaded, limits_rec, &rec)?;
                let tr = plant.simulate(observer, law, dt, x0, &dxh0, n_steps, &rec)?;
                let target = plant
                    .settle_target(&sim.settle_signal, sim.settle_target)
                    .map_err(|e| err(&self.loaded, "simulation.settle_signal", e))?;
                (tr, target)
            }
        };
        let seconds = t0.elapsed().as_secs_f64();
        let s = traj.signal(&sim.settle_signal).ok_or_else(|| {
            let names: Vec<_> = traj.signals.iter().map(|(n, _)| format!("`{n}`")).collect();
            err(
                &self.loaded,
                "simulation.settle_signal",
                format!(
                    "no recorded signal `{}`; recorded: {}",
                    sim.settle_signal,
                    names.join(", ")
                ),
            )
        })?;
        let spec = SettlingSpec {
            target,
            band: Band::RelativeToInitial(sim.settle_band),
        };
        let metrics =
            Metrics::compute(&sim.settle_signal, &traj.t, s, spec).map_err(|e| e.to_string())?;
        Ok(SimOutcome {
            trajectory: traj,
            metrics,
            horizon,
            dt,
            seconds,
        })
    }
}

/// The recorded values (samples × (signals + time)) against the limit, before the run.
fn check_recording(
    loaded: &LoadedConfig,
    (limits, samples): (crate::limits::Limits, usize),
    rec: &Recording,
) -> Result<(), String> {
    let signals = rec.probes.len() + 1;
    limits
        .check(
            crate::limits::Limit::Recorded,
            samples as f64 * signals as f64,
            format!("{samples} samples × {signals} signals"),
        )
        .map_err(|e| err(loaded, "simulation.record_every", e.to_string()))
}

fn add_io_probes(mut rec: Recording, m: usize) -> Recording {
    for j in 0..m {
        let sfx = if m == 1 { String::new() } else { j.to_string() };
        rec = rec.with(Probe::new(format!("u{sfx}"), ProbeKind::Input(j)));
        rec = rec.with(Probe::new(format!("y{sfx}"), ProbeKind::Output(j)));
    }
    rec.with(Probe::new("H", ProbeKind::PlantEnergy))
}

fn solver_of(s: SolverChoice) -> Solver {
    match s {
        SolverChoice::Clarabel => Solver::Clarabel,
        SolverChoice::Structured => Solver::Structured,
    }
}

fn method_name(m: ObserverMethod) -> &'static str {
    match m {
        ObserverMethod::Lmi => "lmi",
        ObserverMethod::Lqe => "lqe",
        ObserverMethod::Place => "place",
    }
}

fn keys<V>(m: &BTreeMap<String, V>) -> String {
    if m.is_empty() {
        return "(none)".into();
    }
    m.keys()
        .map(|k| format!("`{k}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn eval_param(
    loaded: &LoadedConfig,
    design: &DesignModel,
    path: &str,
    e: &MatExpr,
    dim: usize,
    state: bool,
    def: Option<Def>,
) -> Result<Mat<f64>, String> {
    let c = design.phs.c();
    let ctx = MatContext {
        dim,
        c: state.then_some(&c),
        outputs: state.then_some(&design.outputs),
        base_dir: &loaded.base_dir,
    };
    let m = e.eval(&ctx).map_err(|r| err(loaded, path, r))?;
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

/// The "natural" annihilator of `Cᵀ` for a single output `C = [c₁ … c_n]`: rows `eⱼᵀ` for the
/// zero entries of C, then `c_k eᵢᵀ − cᵢ e_kᵀ` for consecutive non-zero entries `i < k`. For the
/// MEMS (`C = [c₁ 0 c₃]`) this is `[0 1 0; c₃ 0 −c₁]`.
pub fn natural_annihilator(c: &Mat<f64>) -> Result<Mat<f64>, String> {
    if c.nrows() != 1 {
        return Err(format!(
            "\"natural\" needs a single output (m = 1), the model has m = {}",
            c.nrows()
        ));
    }
    let n = c.ncols();
    let scale = c.norm_max();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let nz: Vec<usize> = (0..n)
        .filter(|&j| c[(0, j)].abs() > 1e-14 * scale)
        .collect();
    for j in (0..n).filter(|j| !nz.contains(j)) {
        let mut r = vec![0.0; n];
        r[j] = 1.0;
        rows.push(r);
    }
    for w in nz.windows(2) {
        let (i, k) = (w[0], w[1]);
        let mut r = vec![0.0; n];
        r[i] = c[(0, k)];
        r[k] = -c[(0, i)];
        rows.push(r);
    }
    if rows.len() != n - 1 {
        return Err("C is zero".into());
    }
    Ok(Mat::from_fn(n - 1, n, |i, j| rows[i][j]))
}

fn discretized_phs(loaded: &LoadedConfig, d: &Discretized) -> Result<DesignModel, String> {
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
pub fn discretize_model(loaded: &LoadedConfig, n_d: usize) -> Result<Option<Discretized>, String> {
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

fn build_design_model(
    loaded: &LoadedConfig,
) -> Result<(DesignModel, Option<NonlinearPlant>), String> {
    if let Some((nd, _)) = resolutions(loaded) {
        let d = discretize_model(loaded, nd)?.ok_or("not a BC-PHS model")?;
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
                    .map_err(|e| err(loaded, &format!("model.linear.{name}"), e))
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

fn build_plant(s: &Setup, plant_n_d: Option<usize>) -> Result<PlantModel, String> {
    let loaded = &s.loaded;
    let sim = loaded
        .config
        .simulation
        .as_ref()
        .ok_or_else(|| err(loaded, "simulation", "the config has no [simulation] table"))?;
    let ipath = "simulation.initial_state";
    if let Some((_, pnd)) = resolutions(loaded) {
        let d = discretize_model(loaded, plant_n_d.unwrap_or(pnd))?.ok_or("not a BC-PHS model")?;
        let plant = SparseLinearPlant::new(d.j(), d.r(), &d.q(), d.b())
            .map_err(|e| err(loaded, "model", e.to_string()))?;
        let x0 = match &sim.initial_state {
            InitialState::Profile(p) => {
                let vars = d.variables();
                if p.len() != vars.len() {
                    return Err(err(
                        loaded,
                        ipath,
                        format!(
                            "profile has {} entries, the model has {} variables ({})",
                            p.len(),
                            vars.len(),
                            vars.iter()
                                .map(|v| v.name.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    ));
                }
                let map = vars
                    .iter()
                    .zip(p)
                    .map(|(v, c)| (v.name.clone(), c.clone()))
                    .collect();
                d.sample_profiles(&map)
                    .map_err(|e| err(loaded, ipath, e.to_string()))?
            }
            InitialState::Values(v) if v.len() == d.n() => v.clone(),
            _ => {
                return Err(err(
                    loaded,
                    ipath,
                    format!(
                        "a BC-PHS model needs `profile = [...]` (or `values` with {} entries)",
                        d.n()
                    ),
                ))
            }
        };
        let outputs = d
            .outputs()
            .iter()
            .map(|(k, r)| (k.clone(), vec![r.clone()]))
            .collect();
        return Ok(PlantModel::Linear {
            plant: Box::new(plant),
            outputs,
            x0,
            n: d.n(),
        });
    }
    if let Some(plant) = &s.nonlinear {
        let x0 = plant.initial_state(loaded, sim)?;
        return Ok(PlantModel::Nonlinear {
            plant: plant.clone(),
            x0,
        });
    }
    let phs = &s.design.phs;
    let n = phs.n();
    let x0 = match &sim.initial_state {
        InitialState::Values(v) if v.len() == n => v.clone(),
        _ => {
            return Err(err(
                loaded,
                ipath,
                format!("a linear model needs `values = [...]` with {n} entries"),
            ))
        }
    };
    let outputs = s
        .design
        .outputs
        .iter()
        .map(|(k, m)| {
            (
                k.clone(),
                (0..m.nrows())
                    .map(|i| (0..n).map(|j| m[(i, j)]).collect())
                    .collect(),
            )
        })
        .collect();
    Ok(PlantModel::Linear {
        plant: Box::new(SparseLinearPlant::from_dense(phs)),
        outputs,
        x0,
        n,
    })
}

/// Rebuilds a controller from a saved design record.
pub fn controller_from_record(rec: &DesignRecord) -> Result<PhController, String> {
    PhController::new(
        rec.jc.clone(),
        rec.rc.clone(),
        rec.qc.clone(),
        rec.bc.clone(),
        rec.dc.clone(),
    )
    .map_err(|e| e.to_string())
}

/// Flat metrics of a design (certificate margins), for summaries and baselines.
pub fn design_metrics(d: &DesignOutcome) -> BTreeMap<String, f64> {
    let mut m = BTreeMap::new();
    let c = &d.record.certificate;
    m.insert(
        "margin.error_dynamics".into(),
        c.observer.error_dynamics.margin,
    );
    for h in &c.feedback.hurwitz {
        m.insert(format!("margin.hurwitz.{}", slug(&h.name)), h.margin);
    }
    let min_rel = c
        .feedback
        .bounds
        .iter()
        .map(|b| b.relative_margin)
        .fold(f64::INFINITY, f64::min);
    m.insert("margin.min_relative_bound".into(), min_rel);
    m.insert("matching_residual".into(), c.feedback.matching_residual);
    if let Some(r) = d.relax {
        m.insert("relax.t_used".into(), r.t_used);
    }
    let k = &d.record.k;
    m.insert("norm_K".into(), k.norm_l2());
    m.insert("norm_L".into(), d.record.l.norm_l2());
    m
}

/// A compact ASCII identifier (`closed loop (A_D − BK, …)` → `closed_loop_A_D_BK`): runs of
/// other characters become one `_`, trimmed at both ends.
pub fn slug(s: &str) -> String {
    let mut out = String::new();
    for c in s.chars() {
        if c.is_ascii_alphanumeric() || c == '.' {
            out.push(c);
        } else if !out.ends_with('_') {
            out.push('_');
        }
    }
    out.trim_matches('_').to_string()
}

/// Sanity helper for tests: `‖A_D − LC − BK − (J_c − R_c)Q_c‖ / ‖A_D‖` recomputed here.
pub fn matching_residual(s: &Setup, d: &DesignOutcome) -> f64 {
    let phs = &s.design.phs;
    let a = phs.a();
    let b = phs.b();
    let c = phs.c();
    let ad = &a - &matmul(matmul(b, s.dc.as_ref()).as_ref(), c.as_ref());
    let lhs = &(&ad - &matmul(d.record.l.as_ref(), c.as_ref())) - &matmul(b, d.record.k.as_ref());
    let rhs = d.controller.a();
    (&lhs - &rhs).norm_l2() / ad.norm_l2()
}

/// The JSON written by `cargo xtask design`: `{"designs": {NAME: record}, "failed": {NAME: msg}}`.
pub fn designs_to_json(set: &DesignSet) -> serde_json::Value {
    let mut designs = serde_json::Map::new();
    let mut failed = serde_json::Map::new();
    for (k, d) in &set.designs {
        match d {
            Ok(d) => {
                designs.insert(
                    k.clone(),
                    serde_json::to_value(&d.record).unwrap_or_default(),
                );
            }
            Err(e) => {
                failed.insert(k.clone(), serde_json::Value::String(e.clone()));
            }
        }
    }
    let mut v = serde_json::json!({ "designs": designs });
    if !failed.is_empty() {
        v["failed"] = serde_json::Value::Object(failed);
    }
    v
}

/// Rebuilds a design set from the JSON of [`designs_to_json`] (each record's controller is
/// re-validated; the observer gains are taken from the records, keyed by their observer name).
pub fn designs_from_json(text: &str, file: &str) -> Result<DesignSet, String> {
    #[derive(Deserialize)]
    struct File {
        designs: BTreeMap<String, DesignRecord>,
    }
    let f: File = serde_json::from_str(text).map_err(|e| format!("{file}: {e}"))?;
    let mut set = DesignSet::default();
    for (name, rec) in f.designs {
        let controller =
            controller_from_record(&rec).map_err(|e| format!("{file}: designs.{name}: {e}"))?;
        if let Some(obs) = rec.params.get("observer").and_then(|v| v.as_str()) {
            let gain = ObserverGain {
                l: rec.l.clone(),
                method: rec.certificate.observer.method.clone(),
                dual: None,
                p: None,
                certificate: rec.certificate.observer.clone(),
                solver: None,
            };
            set.observers
                .entry(obs.to_string())
                .or_insert(Ok(ObserverOutcome { gain, seconds: 0.0 }));
        }
        let relax = rec
            .params
            .get("relax")
            .and_then(|v| serde_json::from_value(v.clone()).ok())
            .flatten();
        set.designs.insert(
            name,
            Ok(DesignOutcome {
                record: rec,
                controller,
                relax,
                seconds: 0.0,
            }),
        );
    }
    Ok(set)
}
