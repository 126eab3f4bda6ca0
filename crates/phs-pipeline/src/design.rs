//! Stage 2 — designs: every observer (Corollary 1, LQE, pole placement) and every OBSF design
//! (Corollary 2, the constructive design, relax mode) of a config, each certified; the
//! parameter matrices are evaluated against the design model with their definiteness checked.

use std::collections::BTreeMap;
use std::time::Instant;

use faer::Mat;
use phs_core::PhController;
use phs_lmi::design::{Centering, DesignOptions, DesignRecord, NewtonPath, Solver};
use phs_lmi::feedback::{AlphaChoice, Corollary2Params, FeedbackDesign};
use phs_lmi::observer::{BPerp, Corollary1Params, LqeParams, ObserverGain};
use phs_lmi::observer_structure::ObserverStructure;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::{
    BPerpChoice, BPerpNamed, CenteringChoice, FeedbackConfig, FeedbackMethod, Law, NewtonChoice,
    ObserverConfig, ObserverMethod, SolverChoice,
};
use crate::error::{invalid, PipelineError};
use crate::loaded::{err, named};
use crate::matexpr::MatExpr;
use crate::model::{eval_param, Def};
use crate::setup::Setup;

/// Back-off factor of the `relax` mode: the design uses `0.9·t_c·Δ₁`, `t_c` the largest
/// certified scaling (or `Δ₁` itself when it is feasible).
pub const RELAX_BACKOFF: f64 = 0.9;

/// Relax-mode summary (see `phs_lmi::feedback::feedback_relax`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RelaxInfo {
    /// The largest certified scaling `t_c ≤ 1` of Δ₁, to the bisection's relative resolution.
    pub t_certified: f64,
    /// The smallest scaling tried that was not certified (`None` when `t = 1` is).
    pub t_upper: Option<f64>,
    /// Scaling used: `1`, or `0.9·t_c`.
    pub t_used: f64,
    /// Whether the configured Δ₁ (t = 1) was feasible.
    pub original_feasible: bool,
}

/// The config entries a design was made from and its relax details (`params` of a design
/// file record).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignParams {
    /// Name of the `[observer.NAME]` table.
    pub observer: String,
    /// Name of the `[feedback.NAME]` table.
    pub feedback: String,
    /// The observer table as configured.
    pub observer_params: ObserverConfig,
    /// The feedback table as configured.
    pub feedback_params: FeedbackConfig,
    /// Relax details, if `relax = true`.
    pub relax: Option<RelaxInfo>,
    /// The design's `note`.
    pub note: String,
    /// The operating point the design model was linearized at (nonlinear models only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub operating_point: Option<OperatingPoint>,
}

/// The equilibrium `(x*, u*, y*)` of a nonlinear model, recorded in design files so that the
/// linearization a design was made for can be re-checked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OperatingPoint {
    /// State names, in the order of `x_star`.
    pub states: Vec<String>,
    /// `x*`.
    pub x_star: Vec<f64>,
    /// `u*`.
    pub u_star: Vec<f64>,
    /// `y* = g(x*)ᵀ∇H(x*)`.
    pub y_star: Vec<f64>,
}

impl OperatingPoint {
    /// The operating point of a nonlinear plant.
    pub fn of(p: &crate::nonlinear_plant::NonlinearPlant) -> Self {
        OperatingPoint {
            states: p.states.clone(),
            x_star: p.x.clone(),
            u_star: p.u.clone(),
            y_star: p.y.clone(),
        }
    }
}

/// A certified OBSF design.
#[derive(Debug, Clone)]
pub struct DesignOutcome {
    /// The serializable record.
    pub record: DesignRecord,
    /// What the design was made from.
    pub params: DesignParams,
    /// The controller.
    pub controller: PhController,
    /// Wall time of the feedback stage \[s\].
    pub seconds: f64,
}

/// A certified observer gain with its wall time.
#[derive(Debug, Clone)]
pub struct ObserverOutcome {
    /// The gain and its certificate.
    pub gain: ObserverGain,
    /// The weights of an LQE observer (recorded in design files beside `P`).
    pub lqe_weights: Option<LqeParams>,
    /// Wall time \[s\].
    pub seconds: f64,
}

/// All designs of a config (failures kept with their messages).
#[derive(Debug, Clone, Default)]
pub struct DesignSet {
    /// Observers by name.
    pub observers: BTreeMap<String, Result<ObserverOutcome, PipelineError>>,
    /// OBSF designs by name.
    pub designs: BTreeMap<String, Result<DesignOutcome, PipelineError>>,
}

/// The design layer's [`Centering`] of a config choice (the value must be in (0, 1)).
fn centering_of(c: CenteringChoice) -> Result<Centering, PipelineError> {
    let (name, v) = match c {
        CenteringChoice::MaxMargin(v) => ("max_margin", v),
        CenteringChoice::Feasibility(v) => ("feasibility", v),
        CenteringChoice::Analytic => return Ok(Centering::Analytic),
    };
    if !(v > 0.0 && v < 1.0) {
        return Err(invalid(format!(
            "{name} = {v}: must be a relative margin in (0, 1)"
        )));
    }
    Ok(match c {
        CenteringChoice::MaxMargin(cap) => Centering::MaxMargin { cap },
        CenteringChoice::Feasibility(margin) => Centering::Feasibility { margin },
        CenteringChoice::Analytic => Centering::Analytic,
    })
}

impl Setup {
    /// Evaluates the parameter matrix `e` at `path` (dim×dim, of the state space when `state`)
    /// and checks its definiteness.
    fn param(
        &self,
        path: &str,
        e: &MatExpr,
        (dim, state): (usize, bool),
        def: Def,
    ) -> Result<Mat<f64>, PipelineError> {
        eval_param(&self.loaded, &self.design, path, e, dim, state, Some(def))
    }

    /// `base` with the `solver`, `centering` and `newton` of the table at `path`, where it
    /// gives them.
    fn options(
        &self,
        base: &DesignOptions,
        solver: Option<SolverChoice>,
        centering: Option<CenteringChoice>,
        newton: Option<NewtonChoice>,
        path: &str,
    ) -> Result<DesignOptions, PipelineError> {
        let mut opts = base.clone();
        if let Some(n) = newton {
            opts.newton = match n {
                NewtonChoice::Auto => NewtonPath::Auto,
                NewtonChoice::Dense => NewtonPath::Dense,
                NewtonChoice::MatrixFree => NewtonPath::MatrixFree,
            };
        }
        if let Some(s) = solver {
            opts.solver = solver_of(s);
        }
        if let Some(c) = centering {
            opts.centering = centering_of(c)
                .map_err(|m| err(&self.loaded, &format!("{path}.centering"), m.to_string()))?;
        }
        Ok(opts)
    }

    /// The Corollary 1 / LQE / pole-placement observer called `name`.
    pub fn design_observer(
        &self,
        name: &str,
        base: &DesignOptions,
    ) -> Result<ObserverOutcome, PipelineError> {
        let cfg = &self.loaded.config;
        let o = named(&self.loaded, &cfg.observer, name, "observer", "observer")?;
        let path = format!("observer.{name}");
        let opts = self.options(base, o.solver, o.centering, o.newton, &path)?;
        let t0 = Instant::now();
        let mut lqe_weights = None;
        let gain = match o.method {
            ObserverMethod::Lmi => {
                let params = self.corollary1_params(o, &path)?;
                phs_lmi::observer::observer_lmi(&self.design.phs, self.dc.as_ref(), &params, &opts)
                    .map_err(|e| err(&self.loaded, &path, e.to_string()))?
            }
            ObserverMethod::Lqe => {
                let params = self.lqe_params(o, &path)?;
                let gain = phs_lmi::observer::observer_lqe(
                    &self.design.phs,
                    self.dc.as_ref(),
                    &params,
                    &opts,
                )
                .map_err(|e| err(&self.loaded, &path, e.to_string()))?;
                lqe_weights = Some(params);
                gain
            }
            ObserverMethod::Place => self.design_observer_place(o, &path, &opts)?,
        };
        Ok(ObserverOutcome {
            gain,
            lqe_weights,
            seconds: t0.elapsed().as_secs_f64(),
        })
    }

    /// The parameters of Corollary 1 (`method = "lmi"`) at `path`, evaluated and checked.
    fn corollary1_params(
        &self,
        o: &ObserverConfig,
        path: &str,
    ) -> Result<Corollary1Params, PipelineError> {
        let (n, m) = (self.design.phs.n(), self.design.phs.m());
        self.forbid(o, path)?;
        let eval = |field: &str, v: &Option<MatExpr>, dim, state, def| {
            let e = self.required(o, path, field, v)?;
            self.param(&format!("{path}.{field}"), &e, (dim, state), def)
        };
        let lambda1 = eval("Lambda1", &o.lambda1, n, true, Def::Pd)?;
        let lambda2 = eval("Lambda2", &o.lambda2, n, true, Def::Pd)?;
        let xi1 = eval("Xi1", &o.xi1, n - m, false, Def::Psd)?;
        let xi2 = eval("Xi2", &o.xi2, n - m, false, Def::Pd)?;
        let gamma = o.gamma.ok_or_else(|| {
            err(
                &self.loaded,
                path,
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
        Ok(Corollary1Params {
            lambda1,
            lambda2,
            xi1,
            xi2,
            gamma,
            b_perp: self.b_perp(o, path)?,
        })
    }

    /// The annihilator `B⊥` of `Cᵀ` chosen at `path.B_perp` (orthonormal by default).
    fn b_perp(&self, o: &ObserverConfig, path: &str) -> Result<BPerp, PipelineError> {
        let (n, m) = (self.design.phs.n(), self.design.phs.m());
        let at = format!("{path}.B_perp");
        Ok(match &o.b_perp {
            None | Some(BPerpChoice::Named(BPerpNamed::Orthonormal)) => BPerp::Orthonormal,
            Some(BPerpChoice::Named(BPerpNamed::Natural)) => BPerp::Given(
                natural_annihilator(&self.design.phs.c())
                    .map_err(|e| err(&self.loaded, &at, e.to_string()))?,
            ),
            Some(BPerpChoice::Matrix(src)) => {
                let bp = src
                    .load(&self.loaded.base_dir)
                    .map_err(|e| err(&self.loaded, &at, e.to_string()))?;
                if (bp.nrows(), bp.ncols()) != (n - m, n) {
                    return Err(err(
                        &self.loaded,
                        &at,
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
        })
    }

    /// The parameters of the LQE observer (`method = "lqe"`) at `path`, evaluated and checked.
    fn lqe_params(&self, o: &ObserverConfig, path: &str) -> Result<LqeParams, PipelineError> {
        let (n, m) = (self.design.phs.n(), self.design.phs.m());
        self.forbid(o, path)?;
        let qbar = self.required(o, path, "Qbar", &o.qbar)?;
        let q_bar = self.param(&format!("{path}.Qbar"), &qbar, (n, true), Def::Psd)?;
        let rbar = self.required(o, path, "Rbar", &o.rbar)?;
        let r_bar = self.param(&format!("{path}.Rbar"), &rbar, (m, false), Def::Pd)?;
        if let Some(nb) = o.nbar {
            if nb != 0.0 {
                return Err(err(
                    &self.loaded,
                    &format!("{path}.Nbar"),
                    format!("only Nbar = 0 is supported, got {nb}"),
                ));
            }
        }
        Ok(LqeParams {
            q_bar,
            r_bar,
            n_bar: None,
        })
    }

    /// The expression of a field the observer's method requires.
    fn required(
        &self,
        o: &ObserverConfig,
        path: &str,
        field: &str,
        v: &Option<MatExpr>,
    ) -> Result<MatExpr, PipelineError> {
        v.clone().ok_or_else(|| {
            err(
                &self.loaded,
                path,
                format!("`{field}` is required for method = \"{:?}\"", o.method).to_lowercase(),
            )
        })
    }

    /// An error at the first field of [`method_fields`] that is given although the observer's
    /// method does not use it.
    fn forbid(&self, o: &ObserverConfig, path: &str) -> Result<(), PipelineError> {
        let unused = method_fields(o)
            .into_iter()
            .find(|(_, given, users)| *given && !users.contains(&o.method));
        match unused {
            Some((f, ..)) => Err(err(
                &self.loaded,
                &format!("{path}.{f}"),
                format!("not used by method = \"{}\"", method_name(o.method)),
            )),
            None => Ok(()),
        }
    }

    /// The pole-placement branch of [`Self::design_observer`]: only `poles` may be given.
    fn design_observer_place(
        &self,
        o: &ObserverConfig,
        path: &str,
        opts: &DesignOptions,
    ) -> Result<ObserverGain, PipelineError> {
        self.forbid(o, path)?;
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
        phs_lmi::observer::observer_place(&self.design.phs, self.dc.as_ref(), &params, opts)
            .map_err(|e| err(&self.loaded, &format!("{path}.poles"), e.to_string()))
    }

    /// The Corollary 2 design `design_name` on an already designed observer.
    pub fn design_feedback(
        &self,
        design_name: &str,
        observer: &ObserverOutcome,
        base: &DesignOptions,
    ) -> Result<DesignOutcome, PipelineError> {
        let cfg = &self.loaded.config;
        let d = named(&self.loaded, &cfg.designs, design_name, "designs", "design")?;
        let fpath = format!("feedback.{}", d.feedback);
        let f = named(
            &self.loaded,
            &cfg.feedback,
            &d.feedback,
            &format!("designs.{design_name}.feedback"),
            "feedback",
        )?;
        let opts = self.options(base, f.solver, f.centering, f.newton, &fpath)?;
        let params = self.corollary2_params(f, &fpath)?;
        let t0 = Instant::now();
        let (design, relax, certified) =
            self.solve_feedback(f, &fpath, observer, &params, &opts)?;
        let seconds = t0.elapsed().as_secs_f64();
        let params = DesignParams {
            observer: d.observer.clone(),
            feedback: d.feedback.clone(),
            observer_params: cfg.observer[&d.observer].clone(),
            feedback_params: f.clone(),
            relax,
            note: d.note.clone(),
            operating_point: self.nonlinear.as_ref().map(OperatingPoint::of),
        };
        let record = self.record(observer, &design, &certified, &opts)?;
        Ok(DesignOutcome {
            record,
            params,
            controller: design.controller,
            seconds,
        })
    }

    /// The record of a certified design, with what its certificate was computed from:
    /// `certified` (the parameters its certificate checked), the balancing of `opts`, and the
    /// weights of an LQE observer.
    fn record(
        &self,
        observer: &ObserverOutcome,
        design: &FeedbackDesign,
        certified: &Corollary2Params,
        opts: &DesignOptions,
    ) -> Result<DesignRecord, PipelineError> {
        let phs = &self.design.phs;
        let a_d = phs_lmi::observer::damped_matrix(phs, self.dc.as_ref())
            .map_err(|e| invalid(e.to_string()))?;
        let balancing =
            phs_lmi::scaling::resolve(&opts.scaling, a_d.as_ref(), phs.b(), phs.c().as_ref())
                .map_err(|e| invalid(e.to_string()))?;
        let mut record = DesignRecord::certified(
            phs,
            self.dc.as_ref(),
            &observer.gain,
            design,
            certified,
            balancing,
        );
        if let Some(ObserverStructure::Lqe { weights, .. }) = &mut record.observer_structure {
            weights.clone_from(&observer.lqe_weights);
        }
        Ok(record)
    }

    /// The parameters of Corollary 2 at `fpath`, evaluated and checked.
    fn corollary2_params(
        &self,
        f: &FeedbackConfig,
        fpath: &str,
    ) -> Result<Corollary2Params, PipelineError> {
        let n = self.design.phs.n();
        let eval = |field: &str, e: &MatExpr, def| {
            self.param(&format!("{fpath}.{field}"), e, (n, true), def)
        };
        Ok(Corollary2Params {
            gamma1: eval("Gamma1", &f.gamma1, Def::Psd)?,
            gamma2: eval("Gamma2", &f.gamma2, Def::Pd)?,
            delta1: eval("Delta1", &f.delta1, Def::Pd)?,
            delta2: eval("Delta2", &f.delta2, Def::Pd)?,
        })
    }

    /// The feedback design of `f`'s method on the observer's gain: Corollary 2 (with the
    /// relax mode's details when `relax = true`) or the constructive design; with the
    /// parameters its certificate checked (`params`, or with the relaxed `Δ₁`).
    fn solve_feedback(
        &self,
        f: &FeedbackConfig,
        fpath: &str,
        observer: &ObserverOutcome,
        params: &Corollary2Params,
        opts: &DesignOptions,
    ) -> Result<(FeedbackDesign, Option<RelaxInfo>, Corollary2Params), PipelineError> {
        let (phs, dc) = (&self.design.phs, self.dc.as_ref());
        let l = observer.gain.l.as_ref();
        let at = |e: phs_lmi::LmiError| err(&self.loaded, fpath, e.to_string());
        match (f.method, f.relax) {
            (FeedbackMethod::Lmi, false) => Ok((
                phs_lmi::feedback::feedback_lmi(phs, dc, l, params, opts).map_err(at)?,
                None,
                params.clone(),
            )),
            (FeedbackMethod::Lmi, true) => {
                let r = phs_lmi::feedback::feedback_relax(phs, dc, l, params, RELAX_BACKOFF, opts)
                    .map_err(at)?;
                let info = RelaxInfo {
                    t_certified: r.t_certified,
                    t_upper: r.t_upper,
                    t_used: r.t_used,
                    original_feasible: r.original_feasible,
                };
                let certified = Corollary2Params {
                    delta1: r.delta1_used,
                    ..params.clone()
                };
                Ok((r.design, Some(info), certified))
            }
            (FeedbackMethod::Constructive, true) => Err(err(
                &self.loaded,
                &format!("{fpath}.relax"),
                "`relax` needs method = \"lmi\"",
            )),
            (FeedbackMethod::Constructive, false) => Ok((
                phs_lmi::feedback::feedback_constructive(
                    phs,
                    dc,
                    l,
                    params,
                    AlphaChoice::default(),
                    opts,
                )
                .map_err(at)?,
                None,
                params.clone(),
            )),
        }
    }

    /// Every observer and every design of the config (in parallel on the current rayon pool;
    /// results are independent of the number of threads).
    pub fn design_all(&self, opts: &DesignOptions) -> DesignSet {
        let cfg = &self.loaded.config;
        let obs_names: Vec<&String> = cfg.observer.keys().collect();
        let observers: BTreeMap<String, Result<ObserverOutcome, PipelineError>> = obs_names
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
        observers: &BTreeMap<String, Result<ObserverOutcome, PipelineError>>,
        names: &[String],
        opts: &DesignOptions,
    ) -> BTreeMap<String, Result<DesignOutcome, PipelineError>> {
        let cfg = &self.loaded.config;
        names
            .par_iter()
            .map(|name| {
                let r = (|| {
                    let d = named(&self.loaded, &cfg.designs, name, "designs", "design")?;
                    let obs = named(
                        &self.loaded,
                        observers,
                        &d.observer,
                        &format!("designs.{name}.observer"),
                        "observer",
                    )?;
                    let obs = obs.as_ref().map_err(|e| PipelineError::Upstream {
                        stage: "observer",
                        name: d.observer.clone(),
                        source: Box::new(e.clone()),
                    })?;
                    self.design_feedback(name, obs, opts)
                })();
                (name.clone(), r)
            })
            .collect()
    }
}

impl Setup {
    /// The observer and design a scenario needs (`(observer, Some(design))` for OBSF).
    pub fn scenario_needs(
        &self,
        scenario: &str,
    ) -> Result<(String, Option<String>), PipelineError> {
        let loaded = &self.loaded;
        let sim = self.simulation()?;
        let sc = named(
            loaded,
            &sim.scenarios,
            scenario,
            "simulation.scenarios",
            "scenario",
        )?;
        let path = format!("simulation.scenarios.{scenario}");
        match sc.law {
            Law::Feedthrough => {
                let o = sc.observer.clone().ok_or_else(|| {
                    PipelineError::from(
                        loaded.error(&path, "law = \"feedthrough\" needs `observer`"),
                    )
                })?;
                Ok((o, None))
            }
            Law::Obsf => {
                let d = sc.design.clone().ok_or_else(|| {
                    PipelineError::from(loaded.error(&path, "law = \"obsf\" needs `design`"))
                })?;
                let dc = named(
                    loaded,
                    &loaded.config.designs,
                    &d,
                    &format!("{path}.design"),
                    "design",
                )?;
                Ok((dc.observer.clone(), Some(d)))
            }
        }
    }

    /// Designs only what the given scenarios need (each observer once, in parallel).
    pub fn design_for(
        &self,
        scenarios: &[String],
        opts: &DesignOptions,
    ) -> Result<DesignSet, PipelineError> {
        let mut obs = Vec::new();
        let mut des = Vec::new();
        for s in scenarios {
            let (o, d) = self.scenario_needs(s)?;
            if !obs.contains(&o) {
                obs.push(o);
            }
            if let Some(d) = d {
                if !des.contains(&d) {
                    des.push(d);
                }
            }
        }
        let observers: BTreeMap<String, Result<ObserverOutcome, PipelineError>> = obs
            .par_iter()
            .map(|n| (n.clone(), self.design_observer(n, opts)))
            .collect();
        let designs = self.design_some(&observers, &des, opts);
        Ok(DesignSet { observers, designs })
    }
}

fn solver_of(s: SolverChoice) -> Solver {
    match s {
        SolverChoice::Clarabel => Solver::Clarabel,
        SolverChoice::Structured => Solver::Structured,
    }
}

/// The method-specific fields of an observer table in the order they are checked: the name,
/// whether it is given, the methods that use it.
fn method_fields(o: &ObserverConfig) -> [(&'static str, bool, &'static [ObserverMethod]); 13] {
    use ObserverMethod::{Lmi, Lqe, Place};
    [
        ("Lambda1", o.lambda1.is_some(), &[Lmi]),
        ("Lambda2", o.lambda2.is_some(), &[Lmi]),
        ("Xi1", o.xi1.is_some(), &[Lmi]),
        ("Xi2", o.xi2.is_some(), &[Lmi]),
        ("gamma", o.gamma.is_some(), &[Lmi]),
        ("B_perp", o.b_perp.is_some(), &[Lmi]),
        ("Qbar", o.qbar.is_some(), &[Lqe]),
        ("Rbar", o.rbar.is_some(), &[Lqe]),
        ("Nbar", o.nbar.is_some(), &[Lqe]),
        ("centering", o.centering.is_some(), &[Lmi]),
        ("solver", o.solver.is_some(), &[Lmi]),
        ("newton", o.newton.is_some(), &[Lmi]),
        ("poles", o.poles.is_some(), &[Place]),
    ]
}

fn method_name(m: ObserverMethod) -> &'static str {
    match m {
        ObserverMethod::Lmi => "lmi",
        ObserverMethod::Lqe => "lqe",
        ObserverMethod::Place => "place",
    }
}

/// The "natural" annihilator of `Cᵀ` for a single output `C = [c₁ … c_n]`: rows `eⱼᵀ` for the
/// zero entries of C, then `c_k eᵢᵀ − cᵢ e_kᵀ` for consecutive non-zero entries `i < k`. For the
/// MEMS (`C = [c₁ 0 c₃]`) this is `[0 1 0; c₃ 0 −c₁]`.
pub fn natural_annihilator(c: &Mat<f64>) -> Result<Mat<f64>, PipelineError> {
    if c.nrows() != 1 {
        return Err(invalid(format!(
            "\"natural\" needs a single output (m = 1), the model has m = {}",
            c.nrows()
        )));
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
        return Err(invalid("C is zero"));
    }
    Ok(Mat::from_fn(n - 1, n, |i, j| rows[i][j]))
}
