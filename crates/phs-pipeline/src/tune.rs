//! The tuning step of the paper's design procedure (end of Section III: "tune the matrices Γ₁,
//! Γ₂, Δ₁ and Δ₂ for the design of K") as a search: numeric config parameters, each in a range,
//! are searched for the best certified closed loop of one scenario.
//!
//! # Evaluations
//!
//! Every evaluation is a full design (certified, as everywhere in the pipeline) and a simulation of
//! the scenario ([`evaluate_point`]). It ends in one of three standings ([`Standing`]):
//!
//! * **admissible** — certified, simulated, every constraint holds: its objective value counts;
//! * **violating** — certified and simulated, but a constraint fails: ranked by the relative
//!   violation `Σ max(0, v − limit)/|limit|` (or `limit − v` for `>=`), after every admissible
//!   point;
//! * **failed** — infeasible LMI, failed certificate or failed simulation: recorded with its
//!   reason, ranked last.
//!
//! The settling-time objective of a loop that does not settle within the horizon `T` is the finite
//! penalty `T·(1 + d)`, `d` the final deviation relative to the initial one: it exceeds every
//! settled time and orders unsettled loops by how far they are from settling.
//!
//! # The search
//!
//! A parallel grid-and-refine with restarts from the first round's best local minima and steps
//! scaled per parameter by measured sensitivity: see [`mod@search`] (the module), which takes the
//! evaluation of a point as an [`Evaluator`] and the evaluation of a round as a [`RoundRunner`].
//!
//! # Determinism and resuming
//!
//! A round's points depend only on the results of earlier rounds, each evaluation runs sequential
//! kernels, and ties are broken by evaluation index: the evaluations and the best point are the
//! same for any number of jobs. The evaluations are stored by [`crate::sweep::run_plan`] in the
//! sweep's JSON-lines format, keyed by a description of the search ([`TuneSpec::key`]): a killed
//! tune run again replays the same rounds, takes the finished evaluations from the file, and
//! computes only the missing ones.

use std::str::FromStr;

use phs_lmi::design::DesignOptions;

use crate::config::{TuneConfig, TuneObjective, TuneScale};
use crate::design::DesignSet;
use crate::error::PipelineError;
pub use crate::error::TuneError;
use crate::hash::StableHash;
use crate::limits::{Limit, Limits};
use crate::load::with_param;
use crate::loaded::LoadedConfig;
use crate::measure::{measure, Measured, Metric, VariantResult};
use crate::point::{PointResult, StudyBase};
use crate::setup::Setup;
use crate::sweep::SweepRecord;

pub mod pareto;
mod robust;
pub mod search;

pub use robust::{
    fragile, neighbour, sensitivity, variant_plant, RobustContext, Robustness, SensitivityRow,
    Variant, FRAGILE, SENSITIVITY_FACTORS,
};
pub use search::{
    default_budget, grid_points, max_rounds, search, Evaluation, Evaluator, LocalRounds,
    RoundRunner, Search, SearchStatus, ShardRole, ShardedRounds, StopReason, TuneOutcome,
    TuneProgress, FLAT, RESTARTS, TOLERANCE,
};

/// One searched parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSpec {
    /// Dotted config path.
    pub path: String,
    /// Label in tables and plots.
    pub label: String,
    /// Lower end of the range.
    pub lo: f64,
    /// Upper end of the range.
    pub hi: f64,
    /// How the range is searched.
    pub scale: TuneScale,
}

impl ParamSpec {
    /// Checks the range against the scale.
    pub fn validate(&self) -> Result<(), TuneError> {
        let bad = |why: &str| {
            Err(TuneError::Spec(format!(
                "parameter `{}`: range [{:e}, {:e}] {why}",
                self.path, self.lo, self.hi
            )))
        };
        if !(self.lo.is_finite() && self.hi.is_finite()) {
            return bad("is not finite");
        }
        if self.lo >= self.hi {
            return bad("is empty (need lo < hi)");
        }
        if self.scale == TuneScale::Log && self.lo <= 0.0 {
            return bad("must be positive on a log scale (set scale = \"linear\")");
        }
        Ok(())
    }

    /// The value at `u ∈ [0, 1]` (the ends exactly).
    pub fn value(&self, u: f64) -> f64 {
        if u <= 0.0 {
            return self.lo;
        }
        if u >= 1.0 {
            return self.hi;
        }
        match self.scale {
            TuneScale::Log => (self.lo.ln() + u * (self.hi.ln() - self.lo.ln())).exp(),
            TuneScale::Linear => self.lo + u * (self.hi - self.lo),
        }
    }
}

/// `metric <= limit` or `metric >= limit`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Constraint {
    /// The bounded quantity.
    pub metric: Metric,
    /// `true` for `>=`, `false` for `<=`.
    pub at_least: bool,
    /// The bound.
    pub limit: f64,
}

impl FromStr for Constraint {
    type Err = TuneError;

    /// Parses `"overshoot <= 0.1"`, `"closed_loop_margin >= 0.05"`, ….
    fn from_str(s: &str) -> Result<Self, TuneError> {
        let names = || {
            Metric::ALL
                .iter()
                .map(|(_, n)| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let (lhs, rhs, at_least) = if let Some((l, r)) = s.split_once("<=") {
            (l, r, false)
        } else if let Some((l, r)) = s.split_once(">=") {
            (l, r, true)
        } else {
            return Err(TuneError::Spec(format!(
                "constraint `{s}`: expected `METRIC <= LIMIT` or `METRIC >= LIMIT`, METRIC one of {}",
                names()
            )));
        };
        let metric = Metric::ALL
            .iter()
            .find(|(_, n)| *n == lhs.trim())
            .map(|(m, _)| *m)
            .ok_or_else(|| {
                TuneError::Spec(format!(
                    "constraint `{s}`: unknown metric `{}`; known: {}",
                    lhs.trim(),
                    names()
                ))
            })?;
        let limit: f64 = rhs.trim().parse().map_err(|e| {
            TuneError::Spec(format!(
                "constraint `{s}`: `{}` is not a number ({e})",
                rhs.trim()
            ))
        })?;
        if !limit.is_finite() {
            return Err(TuneError::Spec(format!(
                "constraint `{s}`: the limit is not finite"
            )));
        }
        Ok(Constraint {
            metric,
            at_least,
            limit,
        })
    }
}

impl std::fmt::Display for Constraint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let op = if self.at_least { ">=" } else { "<=" };
        write!(f, "{} {op} {}", self.metric.name(), self.limit)
    }
}

/// Where an evaluation stands in the ranking.
#[derive(Debug, Clone, PartialEq)]
pub enum Standing {
    /// Certified, simulated, constraints hold.
    Admissible {
        /// The objective value.
        objective: f64,
    },
    /// Certified and simulated, a constraint fails.
    Violating {
        /// Sum of relative violations (∞ if a bounded metric does not exist for the scenario).
        violation: f64,
        /// The violated constraints with the measured values.
        what: String,
        /// The objective value (for plots).
        objective: f64,
    },
    /// No certified design or no simulation.
    Failed {
        /// Why.
        reason: String,
    },
}

impl Standing {
    /// Ranking key: (class, value); smaller is better.
    fn key(&self) -> (u8, f64) {
        match self {
            Standing::Admissible { objective } => (0, *objective),
            Standing::Violating { violation, .. } => (1, *violation),
            Standing::Failed { .. } => (2, 0.0),
        }
    }

    /// The objective value, if the loop was simulated.
    pub fn objective(&self) -> Option<f64> {
        match self {
            Standing::Admissible { objective } | Standing::Violating { objective, .. } => {
                Some(*objective)
            }
            Standing::Failed { .. } => None,
        }
    }
}

/// A search: what is varied, what is minimized, under which constraints, with how many
/// evaluations.
#[derive(Debug, Clone, PartialEq)]
pub struct TuneSpec {
    /// The scenario (part of the resume key).
    pub scenario: String,
    /// The parameters.
    pub params: Vec<ParamSpec>,
    /// What is minimized (the first of two objectives).
    pub objective: TuneObjective,
    /// The second objective of a Pareto tune.
    pub second: Option<TuneObjective>,
    /// The variants each candidate is also evaluated on, and its score over them.
    pub robust: Robustness,
    /// Constraints.
    pub constraints: Vec<Constraint>,
    /// Maximum number of evaluations.
    pub budget: usize,
    /// Anything else the evaluations depend on (e.g. a fingerprint of the config), part of the
    /// resume key.
    pub context: String,
}

fn objectives_of(t: &TuneConfig) -> Result<(TuneObjective, Option<TuneObjective>), TuneError> {
    let key = |message: String| TuneError::Key {
        key: "objectives".into(),
        message,
    };
    match t.objectives.as_slice() {
        [] => Ok((t.objective, None)),
        [a, b] if a == b => Err(key(format!(
            "the two objectives are the same (`{}`)",
            Metric::from(*a).name()
        ))),
        [a, b] if t.objective == TuneObjective::default() || t.objective == *a => {
            Ok((*a, Some(*b)))
        }
        [_, _] => Err(key(
            "give either `objective` or `objectives`, not both".into()
        )),
        o => Err(key(format!(
            "{} objective(s) given; a Pareto tune takes exactly two (e.g. \
             [\"settling_time\", \"peak_u\"])",
            o.len()
        ))),
    }
}

impl TuneSpec {
    /// The search of `[tune.NAME]` `tc` (with a command's flags applied), checked against the
    /// config of `setup`: a wrong key, parameter path, plant-variant path or scenario fails once,
    /// before any evaluation, naming the file, line and key.
    pub fn resolve(setup: &Setup, name: &str, tc: &TuneConfig) -> Result<Self, PipelineError> {
        let loaded = &setup.loaded;
        let at = format!("tune.{name}");
        let spec = Self::from_config(tc, config_fingerprint(loaded)).map_err(|e| match e {
            TuneError::Key { key, message } => loaded.error(&format!("{at}.{key}"), message),
            e => loaded.error(&at, e.to_string()),
        })?;
        let paths: Vec<String> = spec.params.iter().map(|p| p.path.clone()).collect();
        apply_params(loaded, &paths, &spec.values(&vec![0.0; paths.len()]))?;
        for (k, plant) in spec.robust.plants.iter().enumerate() {
            let (vp, vv): (Vec<String>, Vec<f64>) = plant.iter().cloned().unzip();
            apply_params(loaded, &vp, &vv).map_err(|e| {
                loaded.error(&format!("{at}.plants"), format!("plant variant {k}: {e}"))
            })?;
        }
        setup.scenario_needs(&spec.scenario)?;
        Ok(spec)
    }

    /// Builds a search from a `[tune.NAME]` table (constraints parsed, ranges checked).
    pub fn from_config(t: &TuneConfig, context: String) -> Result<Self, TuneError> {
        let params: Vec<ParamSpec> = t
            .params
            .iter()
            .map(|p| ParamSpec {
                path: p.path.clone(),
                label: p.label.clone().unwrap_or_else(|| p.path.clone()),
                lo: p.range[0],
                hi: p.range[1],
                scale: p.scale,
            })
            .collect();
        let constraints = t
            .constraints
            .iter()
            .map(|c| c.parse())
            .collect::<Result<Vec<Constraint>, _>>()?;
        let d = params.len();
        let budget = match t.budget {
            Some(b) => b,
            None => default_budget(d).ok_or_else(|| {
                TuneError::Spec(format!(
                    "the default budget of {d} parameters ({g}^{d} grid points and three \
                     refinements of 3^{d} − 1) is too large to count; give `budget` (--budget)",
                    g = grid_points(d)
                ))
            })?,
        };
        let (objective, second) = objectives_of(t)?;
        let robust =
            Robustness::from_config(t.neighbourhood.map(|n| n.relative), &t.plants, t.quantile)?;
        let spec = TuneSpec {
            scenario: t.scenario.clone(),
            params,
            objective,
            second,
            robust,
            constraints,
            budget,
            context,
        };
        spec.validate()?;
        Ok(spec)
    }

    /// Checks parameters, ranges and budget.
    pub fn validate(&self) -> Result<(), TuneError> {
        if self.params.is_empty() {
            return Err(TuneError::Spec("no parameter to tune".into()));
        }
        for (i, p) in self.params.iter().enumerate() {
            p.validate()?;
            if self.params[..i].iter().any(|q| q.path == p.path) {
                return Err(TuneError::Spec(format!(
                    "parameter `{}` is given twice",
                    p.path
                )));
            }
        }
        let limits = Limits::from_env().map_err(|e| TuneError::Spec(e.to_string()))?;
        limits
            .check(
                Limit::SweepParams,
                self.params.len() as f64,
                "the tune's parameters",
            )
            .map_err(|e| TuneError::Spec(e.to_string()))?;
        limits
            .check(
                Limit::SweepPoints,
                self.budget as f64,
                "the tune's budget (`budget` or --budget; by default the first grid and three \
                 refinements)",
            )
            .map_err(|e| TuneError::Spec(e.to_string()))?;
        if self.budget < 2 {
            return Err(TuneError::Spec(format!(
                "budget {} is too small (at least 2 evaluations)",
                self.budget
            )));
        }
        Ok(())
    }

    /// The resume key stored as the records' `param`: scenario, parameters with ranges and
    /// scales, and the context. Objective, constraints and budget are not part of it: they
    /// steer which points are evaluated, not what an evaluation gives.
    pub fn key(&self) -> String {
        let ps: Vec<String> = self
            .params
            .iter()
            .map(|p| format!("{} in [{:e}, {:e}] {:?}", p.path, p.lo, p.hi, p.scale))
            .collect();
        format!(
            "tune scenario={}; {}; {}; measures=tracked{}",
            self.scenario,
            ps.join("; "),
            self.context,
            self.robust.key()
        )
    }

    /// The parameter values at `u`.
    pub fn values(&self, u: &[f64]) -> Vec<f64> {
        self.params
            .iter()
            .zip(u)
            .map(|(p, &u)| p.value(u))
            .collect()
    }

    /// The standing of a stored record: its score over the nominal loop and the variants (the
    /// nominal loop's standing without a robustness set).
    pub fn standing(&self, rec: &SweepRecord) -> Standing {
        let all = self.variant_standings(rec);
        if self.robust.is_empty() {
            return all.into_iter().next().unwrap_or(Standing::Failed {
                reason: "no measurement".into(),
            });
        }
        self.robust.score(all)
    }

    /// The standing of the nominal loop of a stored record.
    pub fn nominal_standing(&self, rec: &SweepRecord) -> Standing {
        match self.measured_of(rec) {
            Ok(m) => self.standing_of(m),
            Err(failed) => failed,
        }
    }

    /// The measurements of a stored record, or the failed standing saying why there are none.
    fn measured_of<'r>(&self, rec: &'r SweepRecord) -> Result<&'r Measured, Standing> {
        let failed = |reason: String| Standing::Failed { reason };
        if let Some(e) = &rec.error {
            return Err(failed(e.clone()));
        }
        rec.result
            .as_ref()
            .and_then(|r| r.tune.as_ref())
            .ok_or_else(|| failed("the record has no tune measurements".into()))
    }

    /// The standings of the nominal loop and of each variant of the robustness set, in variant
    /// order (a variant missing from the record, or failed, is a failed standing naming it).
    pub fn variant_standings(&self, rec: &SweepRecord) -> Vec<Standing> {
        let nominal = self.nominal_standing(rec);
        if matches!(nominal, Standing::Failed { .. }) || self.robust.is_empty() {
            return vec![nominal];
        }
        let stored: &[VariantResult] = rec.result.as_ref().map_or(&[], |r| &r.variants);
        let mut out = vec![nominal];
        for (k, v) in self
            .robust
            .variants(self.params.len())
            .into_iter()
            .enumerate()
        {
            let name = self.robust.name(v, &self.params);
            let standing = match stored.get(k) {
                Some(r) if r.name == name => match (&r.tune, &r.error) {
                    (Some(m), _) => self.standing_of(m),
                    (None, e) => Standing::Failed {
                        reason: format!(
                            "variant {name}: {}",
                            e.as_deref().unwrap_or("no measurement")
                        ),
                    },
                },
                _ => Standing::Failed {
                    reason: format!("the record has no result of variant {name}"),
                },
            };
            out.push(standing);
        }
        out
    }

    /// The objective values of a stored record, scored over its variants: `[first]`, or
    /// `[first, second]` for a Pareto tune (`None` unless every one is finite).
    pub fn objective_values(&self, rec: &SweepRecord) -> Option<Vec<f64>> {
        let mut objs = vec![self.objective];
        objs.extend(self.second);
        let mut measured: Vec<&Measured> = vec![self.measured_of(rec).ok()?];
        if let Some(r) = &rec.result {
            measured.extend(r.variants.iter().filter_map(|v| v.tune.as_ref()));
        }
        let out: Vec<f64> = objs
            .iter()
            .map(|&o| {
                let vals: Vec<f64> = measured
                    .iter()
                    .map(|m| m.metric(o.into()).unwrap_or(f64::INFINITY))
                    .collect();
                self.robust.score_values(vals)
            })
            .collect();
        out.iter().all(|v| v.is_finite()).then_some(out)
    }

    /// The standing of a measured closed loop.
    pub fn standing_of(&self, m: &Measured) -> Standing {
        let objective = m.metric(self.objective.into()).unwrap_or(f64::INFINITY);
        let mut violation = 0.0;
        let mut what = Vec::new();
        for c in &self.constraints {
            match m.metric(c.metric) {
                None => {
                    violation = f64::INFINITY;
                    what.push(format!("{c} (the scenario has no {})", c.metric.name()));
                }
                Some(v) => {
                    let excess = if c.at_least { c.limit - v } else { v - c.limit };
                    if excess > 0.0 {
                        violation += excess / c.limit.abs().max(f64::MIN_POSITIVE);
                        what.push(format!("{c} (measured {v:.4e})"));
                    }
                }
            }
        }
        if what.is_empty() {
            Standing::Admissible { objective }
        } else {
            Standing::Violating {
                violation,
                what: what.join(", "),
                objective,
            }
        }
    }
}

/// Sets every parameter of `paths` to its value of `point`.
pub fn apply_params(
    loaded: &LoadedConfig,
    paths: &[String],
    point: &[f64],
) -> Result<LoadedConfig, PipelineError> {
    let mut l = loaded.clone();
    for (p, &v) in paths.iter().zip(point) {
        l = with_param(&l, p, v)?;
    }
    Ok(l)
}

/// One tune evaluation on a config: sets the parameters, designs what the scenario of `base`
/// needs (certified), simulates it, and returns the sweep's record result with its [`Measured`]
/// in `tune`.
pub fn evaluate_point(
    base: &StudyBase,
    paths: &[String],
    point: &[f64],
) -> Result<PointResult, PipelineError> {
    let loaded = apply_params(&base.setup.loaded, paths, point)?;
    let run = base.run(loaded)?;
    Ok(PointResult {
        tune: Some(measure(&run.sim, &run.margins())),
        ..run.result()
    })
}

/// The designs of the scenario at `point` (for the best point: `cargo xtask simulate --design`
/// accepts the [`crate::records::DesignsFile`] of it). Designs are deterministic, so this is the
/// design the search evaluated.
pub fn design_at(
    base: &Setup,
    scenario: &str,
    paths: &[String],
    point: &[f64],
    opts: &DesignOptions,
) -> Result<DesignSet, PipelineError> {
    let setup = Setup::new(apply_params(&base.loaded, paths, point)?)?;
    setup.scenario_needs(scenario)?;
    setup.design_for(&[scenario.to_string()], opts)
}

/// A stable fingerprint (FNV-1a, 64 bit) of the config's parts an evaluation depends on (all but
/// the sweeps, tunes, figures and regression settings), for the resume key: the [`StableHash`]
/// of the JSON form of that config.
pub fn config_fingerprint(loaded: &LoadedConfig) -> String {
    let mut c = loaded.config.clone();
    c.sweep.clear();
    c.tune.clear();
    c.figures.clear();
    c.regress = None;
    let text = serde_json::to_string(&c).unwrap_or_default();
    let mut h = StableHash::default();
    h.bytes(text.as_bytes());
    format!("config={}", h.hex())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::invalid;
    use std::sync::atomic::{AtomicUsize, Ordering};

    fn tmp(tag: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("phs-tune-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    pub(super) fn measured(objective: f64) -> Measured {
        Measured {
            settling_time: Some(objective),
            final_deviation_rel: 0.0,
            overshoot: 0.0,
            iae: objective,
            ise: objective,
            itae: objective,
            peak_u: Some(objective),
            horizon: 100.0,
            closed_loop_margin: Some(1.0),
            error_dynamics_margin: Some(1.0),
            min_relative_bound: Some(1.0),
        }
    }

    /// A point result holding only tune measurements.
    pub(super) fn tuned(m: Measured) -> PointResult {
        PointResult {
            tune: Some(m),
            ..PointResult::default()
        }
    }

    fn one_param(lo: f64, hi: f64, budget: usize) -> TuneSpec {
        TuneSpec {
            scenario: "s".into(),
            params: vec![ParamSpec {
                path: "x".into(),
                label: "x".into(),
                lo,
                hi,
                scale: TuneScale::Log,
            }],
            objective: TuneObjective::SettlingTime,
            second: None,
            robust: Robustness::none(),
            constraints: vec![],
            budget,
            context: "test".into(),
        }
    }

    /// A unimodal objective in log x with its minimum at x* = 3e-4, infeasible above 2e-2.
    fn bowl(p: &[f64]) -> Result<PointResult, PipelineError> {
        if p[0] > 2e-2 {
            return Err(invalid(format!("infeasible: x = {:e} above 2e-2", p[0])));
        }
        let l = (p[0] / 3e-4).log10();
        Ok(tuned(measured(1.0 + l * l)))
    }

    #[test]
    fn finds_a_known_minimum_within_the_grid_resolution() {
        let dir = tmp("bowl");
        let spec = one_param(1e-6, 1e-1, 30);
        let out = search(&spec, 2, &dir.join("t.jsonl"), bowl, &|_| {}).unwrap();
        // The bowl's bottom is flat to 0.1 % within 0.03 decade of x*: the search stops there,
        // inside the budget, with the objective within 0.1 % of the minimum.
        assert_eq!(out.stop, StopReason::Resolution);
        assert!(out.evaluations.len() < 30, "{}", out.evaluations.len());
        let best = out.best().point[0];
        assert!((best / 3e-4).log10().abs() < 0.035, "best {best:e}");
        assert!(out.best().standing.objective().unwrap() < 1.0 + FLAT);
        // The infeasible points are recorded, not fatal.
        assert!(out.evaluations.iter().any(
            |e| matches!(&e.standing, Standing::Failed { reason } if reason.contains("above"))
        ));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn all_infeasible_names_the_reasons() {
        let dir = tmp("infeasible");
        let spec = one_param(1.0, 10.0, 30);
        let e = search(&spec, 2, &dir.join("t.jsonl"), bowl, &|_| {}).unwrap_err();
        let s = e.to_string();
        assert!(
            matches!(e, TuneError::AllFailed { evaluations: 9, .. }),
            "{s}"
        );
        assert!(
            s.contains("all 9 evaluations failed") && s.contains("above 2e-2"),
            "{s}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn job_count_and_kill_resume_do_not_change_the_search() {
        let dir = tmp("resume");
        let spec = one_param(1e-6, 1e-1, 21);
        let a = search(&spec, 1, &dir.join("a.jsonl"), bowl, &|_| {}).unwrap();
        let b = search(&spec, 2, &dir.join("b.jsonl"), bowl, &|_| {}).unwrap();
        let pts = |o: &TuneOutcome| -> Vec<(Vec<f64>, Standing)> {
            o.evaluations
                .iter()
                .map(|e| (e.point.clone(), e.standing.clone()))
                .collect()
        };
        assert_eq!(pts(&a), pts(&b));
        assert_eq!(a.best, b.best);
        // Kill after 12 evaluations (mid round 1) with a half-written 13th line.
        let p = dir.join("a.jsonl");
        let text = std::fs::read_to_string(&p).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let mut cut = lines[..12].join("\n");
        cut.push('\n');
        cut.push_str(&lines[12][..20]);
        std::fs::write(&p, cut).unwrap();
        let calls = AtomicUsize::new(0);
        let c = search(
            &spec,
            2,
            &p,
            |x| {
                calls.fetch_add(1, Ordering::SeqCst);
                bowl(x)
            },
            &|_| {},
        )
        .unwrap();
        assert_eq!(c.resumed, 12);
        assert_eq!(calls.load(Ordering::SeqCst), 21 - 12);
        assert_eq!(pts(&c), pts(&a));
        assert_eq!(std::fs::read_to_string(&p).unwrap().lines().count(), 21);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn two_parameters_refine_towards_the_minimum() {
        let dir = tmp("two");
        let mut spec = one_param(1e-6, 1e-1, 49);
        spec.params.push(ParamSpec {
            path: "y".into(),
            label: "y".into(),
            lo: -1.0,
            hi: 1.0,
            scale: TuneScale::Linear,
        });
        let f = |p: &[f64]| -> Result<PointResult, PipelineError> {
            let l = (p[0] / 3e-4).log10();
            let y = p[1] - 0.3;
            Ok(tuned(measured(l * l + 4.0 * y * y)))
        };
        let out = search(&spec, 2, &dir.join("t.jsonl"), f, &|_| {}).unwrap();
        assert_eq!(out.evaluations.len(), 49);
        let b = &out.best().point;
        // Grid spacing (5/4 decade, 0.5) halved three times.
        assert!((b[0] / 3e-4).log10().abs() < 0.16, "{b:?}");
        assert!((b[1] - 0.3).abs() < 0.07, "{b:?}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn constraints_rank_and_parse() {
        let c: Constraint = "overshoot <= 0.1".parse().unwrap();
        assert_eq!(c.metric, Metric::Overshoot);
        assert!(!c.at_least);
        let c: Constraint = " closed_loop_margin>=0.5".parse().unwrap();
        assert!(c.at_least && c.limit == 0.5);
        let e = "overshot <= 1"
            .parse::<Constraint>()
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("unknown metric `overshot`") && e.contains("`overshoot`"),
            "{e}"
        );
        assert!("overshoot < 1".parse::<Constraint>().is_err());

        let mut spec = one_param(1.0, 2.0, 10);
        spec.constraints = vec!["overshoot <= 0.1".parse().unwrap()];
        let mut m = measured(5.0);
        assert_eq!(
            spec.standing_of(&m),
            Standing::Admissible { objective: 5.0 }
        );
        m.overshoot = 0.3;
        match spec.standing_of(&m) {
            Standing::Violating { violation, .. } => assert!((violation - 2.0).abs() < 1e-12),
            s => panic!("{s:?}"),
        }
        // An unsettled loop scores a finite penalty above the horizon, ordered by its deviation.
        m.settling_time = None;
        m.final_deviation_rel = 0.5;
        assert_eq!(m.metric(Metric::SettlingTime), Some(150.0));
        m.final_deviation_rel = 0.25;
        assert_eq!(m.metric(Metric::SettlingTime), Some(125.0));
    }

    #[test]
    fn unsatisfiable_constraint_is_an_error_naming_it() {
        let dir = tmp("unsat");
        let mut spec = one_param(1e-6, 1e-3, 13);
        spec.constraints = vec!["settling_time <= 0.5".parse().unwrap()];
        let e = search(&spec, 1, &dir.join("t.jsonl"), bowl, &|_| {}).unwrap_err();
        let s = e.to_string();
        assert!(matches!(e, TuneError::NoAdmissible { .. }), "{s}");
        assert!(s.contains("settling_time <= 0.5"), "{s}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn many_parameters_build_only_what_the_budget_runs() {
        assert_eq!(default_budget(2), Some(49));
        assert_eq!(default_budget(60), None);
        let mut spec = one_param(1e-3, 1.0, 10);
        spec.params = (0..22)
            .map(|i| ParamSpec {
                path: format!("p{i}"),
                ..spec.params[0].clone()
            })
            .collect();
        spec.budget = 10;
        spec.validate().unwrap();
        spec.budget = 10_000_000;
        let e = spec.validate().unwrap_err().to_string();
        assert!(
            e.contains("budget")
                && e.contains("10000000")
                && e.contains("PHS_OBSF_MAX_SWEEP_POINTS"),
            "{e}"
        );
    }
}
