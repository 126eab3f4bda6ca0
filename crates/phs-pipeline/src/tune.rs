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
//! # The search: a parallel grid-and-refine
//!
//! Each parameter is mapped to `u ∈ [0, 1]` (uniform in `log(value)` for `scale = "log"`, the
//! default). Round 0 evaluates a grid of `g` points per axis, `u_k = k/(g−1)` (`g` = 9, 5, 3 for
//! one, two, three or more parameters), with spacing `h = 1/(g−1)`. Each later round takes the
//! best point `u_b` so far and evaluates the stencil `u_b + (j₁, …, j_d)·h/(m+1)`,
//! `j_i ∈ {−m, …, m}` not all zero, inside the box (`m = 2` for one parameter: four points per
//! round; `m = 1` for several: `3^d − 1` points), then `h ← h/(m+1)`. The new points interleave
//! the old ones (they never coincide), so the search brackets the optimum ever more finely. It
//! stops when the budget is used (the last round is cut in the stencil's fixed order), when the
//! spacing falls below [`TOLERANCE`], or when a round has no new point.
//!
//! Why not a crate's one-dimensional (argmin's Brent, golden-section) or simplex (Nelder–Mead)
//! method: they propose one point at a time, so only one of the `--jobs` would work, and they
//! need a value at every point, while here whole regions are infeasible and the settling time is
//! piecewise smooth with jumps (when a peak of the response leaves the band). A round of
//! independent points keeps every job busy and a grid is indifferent to jumps and holes.
//!
//! # Determinism and resuming
//!
//! A round's points depend only on the results of earlier rounds, each evaluation runs sequential
//! kernels, and ties are broken by evaluation index: the evaluations and the best point are the
//! same for any number of jobs. The evaluations are stored by [`crate::sweep::run_plan`] in the
//! sweep's JSON-lines format, keyed by a description of the search ([`TuneSpec::key`]): a killed
//! tune run again replays the same rounds, takes the finished evaluations from the file, and
//! computes only the missing ones.

use std::collections::BTreeMap;
use std::path::Path;
use std::str::FromStr;
use std::sync::Mutex;

use phs_lmi::design::DesignOptions;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::config::{TuneConfig, TuneObjective, TuneScale};
use crate::design::DesignSet;
use crate::error::PipelineError;
use crate::limits::{Limit, Limits};
use crate::load::with_param;
use crate::loaded::LoadedConfig;
use crate::point::{PointResult, StudyBase};
use crate::setup::Setup;
use crate::simulation::SimOutcome;
use crate::sweep::{points_space, read_finished_plan, run_plan, SweepPlan, SweepRecord};

/// Refinement stops when the grid spacing in `u ∈ [0, 1]` falls below this.
pub const TOLERANCE: f64 = 1e-4;

/// Errors of a tune.
#[derive(Debug, Clone, Error)]
pub enum TuneError {
    /// The search itself is ill-posed (range, scale, budget, constraint).
    #[error("{0}")]
    Spec(String),
    /// Reading or writing the evaluations failed.
    #[error("{0}")]
    Store(Box<PipelineError>),
    /// No evaluation of the first round gave a certified, simulated closed loop.
    #[error("all {evaluations} evaluations failed, so there is nothing to refine (no certified closed loop in the range); reasons:\n{}", list_reasons(.reasons))]
    AllFailed {
        /// Evaluations made.
        evaluations: usize,
        /// Distinct reasons: (reason, how many evaluations, the first point that gave it).
        reasons: Vec<(String, usize, Vec<f64>)>,
    },
    /// Certified loops were found, but none satisfies the constraints.
    #[error("none of {evaluations} evaluations satisfies the constraints; the closest, {point:?}, violates: {violation}")]
    NoAdmissible {
        /// Evaluations made.
        evaluations: usize,
        /// The least violating point.
        point: Vec<f64>,
        /// Its violated constraints.
        violation: String,
    },
}

fn list_reasons(reasons: &[(String, usize, Vec<f64>)]) -> String {
    reasons
        .iter()
        .map(|(r, n, p)| format!("  - {n} × (first at {p:?}): {r}"))
        .collect::<Vec<_>>()
        .join("\n")
}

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

/// A quantity of the closed loop that constraints can bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// Settling time \[s\] (the penalty `T·(1 + d)` if not settled).
    SettlingTime,
    /// Overshoot relative to the initial deviation.
    Overshoot,
    /// `∫|e| dt / |e(0)|` \[s\].
    Iae,
    /// `∫e² dt / e(0)²` \[s\].
    Ise,
    /// Certified Hurwitz margin of the closed loop `[[A_D, −BK], [LC, (J_c−R_c)Q_c]]` [1/s].
    ClosedLoopMargin,
    /// Certified Hurwitz margin of the error dynamics `A_D − LC` [1/s].
    ErrorDynamicsMargin,
    /// Smallest relative margin of the certified bounds (Γ₁ ⪯ R_c ⪯ Γ₂, Δ₁ ⪯ Q_c ⪯ Δ₂).
    MinRelativeBound,
}

impl Metric {
    /// All metrics with their names in constraints.
    pub const ALL: [(Metric, &'static str); 7] = [
        (Metric::SettlingTime, "settling_time"),
        (Metric::Overshoot, "overshoot"),
        (Metric::Iae, "iae"),
        (Metric::Ise, "ise"),
        (Metric::ClosedLoopMargin, "closed_loop_margin"),
        (Metric::ErrorDynamicsMargin, "error_dynamics_margin"),
        (Metric::MinRelativeBound, "min_relative_bound"),
    ];

    /// The name used in constraints and tables.
    pub fn name(self) -> &'static str {
        Metric::ALL
            .iter()
            .find(|(m, _)| *m == self)
            .map_or("?", |(_, n)| n)
    }
}

impl From<TuneObjective> for Metric {
    fn from(o: TuneObjective) -> Self {
        match o {
            TuneObjective::SettlingTime => Metric::SettlingTime,
            TuneObjective::Overshoot => Metric::Overshoot,
            TuneObjective::Iae => Metric::Iae,
            TuneObjective::Ise => Metric::Ise,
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

/// What one evaluation measured (stored under `"tune"` in its JSON-lines record; a non-finite
/// number, written as `null`, reads back as NaN).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Measured {
    /// Settling time \[s\], if the loop settled within the horizon.
    pub settling_time: Option<f64>,
    /// `|s(T) − target| / |s(0) − target|`.
    #[serde(deserialize_with = "crate::json::number_or_nan")]
    pub final_deviation_rel: f64,
    /// Overshoot relative to the initial deviation (0 if none).
    #[serde(deserialize_with = "crate::json::number_or_nan")]
    pub overshoot: f64,
    /// `∫|e| dt / |e(0)|` \[s\].
    #[serde(deserialize_with = "crate::json::number_or_nan")]
    pub iae: f64,
    /// `∫e² dt / e(0)²` \[s\].
    #[serde(deserialize_with = "crate::json::number_or_nan")]
    pub ise: f64,
    /// Horizon \[s\].
    #[serde(deserialize_with = "crate::json::number_or_nan")]
    pub horizon: f64,
    /// Certified closed-loop Hurwitz margin (OBSF scenarios).
    pub closed_loop_margin: Option<f64>,
    /// Certified margin of the error dynamics.
    pub error_dynamics_margin: Option<f64>,
    /// Smallest relative margin of the certified bounds (OBSF scenarios).
    pub min_relative_bound: Option<f64>,
}

impl Measured {
    /// The value of a metric (`None` if the scenario does not have it, e.g. no closed-loop
    /// margin without an OBSF design).
    pub fn metric(&self, m: Metric) -> Option<f64> {
        match m {
            Metric::SettlingTime => Some(
                self.settling_time
                    .unwrap_or(self.horizon * (1.0 + self.final_deviation_rel)),
            ),
            Metric::Overshoot => Some(self.overshoot),
            Metric::Iae => Some(self.iae),
            Metric::Ise => Some(self.ise),
            Metric::ClosedLoopMargin => self.closed_loop_margin,
            Metric::ErrorDynamicsMargin => self.error_dynamics_margin,
            Metric::MinRelativeBound => self.min_relative_bound,
        }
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
    /// What is minimized.
    pub objective: TuneObjective,
    /// Constraints.
    pub constraints: Vec<Constraint>,
    /// Maximum number of evaluations.
    pub budget: usize,
    /// Anything else the evaluations depend on (e.g. a fingerprint of the config), part of the
    /// resume key.
    pub context: String,
}

/// Grid points per axis of round 0 for `d` parameters.
pub fn grid_points(d: usize) -> usize {
    match d {
        1 => 9,
        2 => 5,
        _ => 3,
    }
}

/// Stencil half-width `m` of the refinement rounds for `d` parameters.
fn stencil_half_width(d: usize) -> usize {
    if d == 1 {
        2
    } else {
        1
    }
}

/// The default budget: 30 for one parameter (the grid and five refinements), the grid and three
/// refinements for several (49 for two); `None` when that number does not fit in a `usize`.
pub fn default_budget(d: usize) -> Option<usize> {
    if d == 1 {
        return Some(30);
    }
    let d32 = u32::try_from(d).ok()?;
    let grid = grid_points(d).checked_pow(d32)?;
    let refinements = 3usize.checked_pow(d32)?.checked_sub(1)?.checked_mul(3)?;
    grid.checked_add(refinements)
}

impl TuneSpec {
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
        let spec = TuneSpec {
            scenario: t.scenario.clone(),
            params,
            objective: t.objective,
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
            "tune scenario={}; {}; {}",
            self.scenario,
            ps.join("; "),
            self.context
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

    /// The standing of a stored record.
    pub fn standing(&self, rec: &SweepRecord) -> Standing {
        if let Some(e) = &rec.error {
            return Standing::Failed { reason: e.clone() };
        }
        let Some(m) = rec.result.as_ref().and_then(|r| r.tune.as_ref()) else {
            return Standing::Failed {
                reason: "the record has no tune measurements".into(),
            };
        };
        self.standing_of(m)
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

/// One evaluation of a tune.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// Evaluation index (the record's index).
    pub index: usize,
    /// The round that proposed it (0: the grid).
    pub round: usize,
    /// Unit coordinates `u ∈ [0, 1]^d`.
    pub unit: Vec<f64>,
    /// Parameter values.
    pub point: Vec<f64>,
    /// Its standing.
    pub standing: Standing,
    /// The stored record (result JSON, error, wall time).
    pub record: SweepRecord,
}

/// Why a search stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The budget is used.
    Budget,
    /// The grid spacing fell below [`TOLERANCE`].
    Resolution,
    /// A round had no new point inside the box.
    NoNewPoints,
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StopReason::Budget => "budget used",
            StopReason::Resolution => "grid spacing below the tolerance",
            StopReason::NoNewPoints => "no new point to evaluate",
        })
    }
}

/// The result of a search.
#[derive(Debug, Clone)]
pub struct TuneOutcome {
    /// Every evaluation, in index order.
    pub evaluations: Vec<Evaluation>,
    /// Index of the best admissible evaluation.
    pub best: usize,
    /// Rounds run (including the grid).
    pub rounds: usize,
    /// Evaluations taken from the JSON-lines file instead of recomputed.
    pub resumed: usize,
    /// Why the search stopped.
    pub stop: StopReason,
    /// Final grid spacing in unit coordinates.
    pub spacing: f64,
}

impl TuneOutcome {
    /// The best evaluation.
    pub fn best(&self) -> &Evaluation {
        &self.evaluations[self.best]
    }
}

/// What the progress callback is told.
#[derive(Debug, Clone)]
pub enum TuneProgress<'a> {
    /// Evaluations of a round taken from the file instead of recomputed.
    Resumed {
        /// The round (0: the grid).
        round: usize,
        /// How many.
        count: usize,
    },
    /// An evaluation finished.
    Finished {
        /// Evaluations done so far (resumed ones included).
        done: usize,
        /// The budget.
        budget: usize,
        /// The parameter values.
        point: &'a [f64],
        /// Its standing.
        standing: &'a Standing,
        /// The best admissible (values, objective) so far.
        best: Option<(Vec<f64>, f64)>,
    },
}

/// Runs the search. `eval(values)` designs and simulates one point and returns its record's
/// result, which must hold a [`Measured`] in `tune` (see [`evaluate_point`]); an `Err` is a
/// failed point. Evaluations are stored in (and resumed from) `jsonl`.
pub fn search<F>(
    spec: &TuneSpec,
    jobs: usize,
    jsonl: &Path,
    eval: F,
    progress: &(dyn Fn(TuneProgress<'_>) + Sync),
) -> Result<TuneOutcome, TuneError>
where
    F: Fn(&[f64]) -> Result<PointResult, PipelineError> + Sync,
{
    spec.validate()?;
    let d = spec.params.len();
    let g = grid_points(d);
    let m = stencil_half_width(d);
    let key = spec.key();
    let mut evals: Vec<Evaluation> = Vec::new();
    let mut spacing = 1.0 / (g - 1) as f64;
    let mut batch: Box<dyn Iterator<Item = Vec<f64>>> = Box::new(grid(d, g));
    let mut round = 0;
    let mut resumed = 0;
    let best_so_far: Mutex<Option<(usize, f64)>> = Mutex::new(None);
    let stop = loop {
        let fresh = new_points(&evals, batch, spec.budget - evals.len());
        if fresh.is_empty() {
            break StopReason::NoNewPoints;
        }
        let start = evals.len();
        run_round(
            spec,
            &key,
            jobs,
            jsonl,
            &eval,
            progress,
            &fresh,
            round,
            &mut evals,
            &best_so_far,
            &mut resumed,
        )?;
        debug_assert_eq!(evals.len(), start + fresh.len());
        if round == 0 {
            check_some_certified(&evals)?;
        }
        round += 1;
        if evals.len() >= spec.budget {
            break StopReason::Budget;
        }
        let next = spacing / (m + 1) as f64;
        if next < TOLERANCE {
            break StopReason::Resolution;
        }
        let centre = ranked_first(&evals).unit.clone();
        batch = stencil(&centre, next, m);
        spacing = next;
    };
    let best = ranked_first(&evals);
    if let Standing::Violating { what, .. } = &best.standing {
        return Err(TuneError::NoAdmissible {
            evaluations: evals.len(),
            point: best.point.clone(),
            violation: what.clone(),
        });
    }
    let best = best.index;
    Ok(TuneOutcome {
        evaluations: evals,
        best,
        rounds: round,
        resumed,
        stop,
        spacing,
    })
}

/// Evaluates one round's points (appending to the store) and adds them to `evals`.
#[allow(clippy::too_many_arguments)]
fn run_round<F>(
    spec: &TuneSpec,
    key: &str,
    jobs: usize,
    jsonl: &Path,
    eval: &F,
    progress: &(dyn Fn(TuneProgress<'_>) + Sync),
    fresh: &[Vec<f64>],
    round: usize,
    evals: &mut Vec<Evaluation>,
    best_so_far: &Mutex<Option<(usize, f64)>>,
    resumed: &mut usize,
) -> Result<(), TuneError>
where
    F: Fn(&[f64]) -> Result<PointResult, PipelineError> + Sync,
{
    let start = evals.len();
    let mut points: Vec<Vec<f64>> = evals.iter().map(|e| e.point.clone()).collect();
    points.extend(fresh.iter().map(|u| spec.values(u)));
    let note = |done: usize, _total: usize, rec: Option<&SweepRecord>| match rec {
        None => {
            if done > start {
                progress(TuneProgress::Resumed {
                    round,
                    count: done - start,
                });
            }
        }
        Some(rec) => {
            let standing = spec.standing(rec);
            let best = note_best(best_so_far, rec.index, &standing);
            let point = rec.coordinates();
            progress(TuneProgress::Finished {
                done,
                budget: spec.budget,
                point: &point,
                standing: &standing,
                best: best.map(|(i, o)| (points[i].clone(), o)),
            });
        }
    };
    // Evaluations of this round already in the file count for the best so far at once.
    let store = |e: PipelineError| TuneError::Store(Box::new(e));
    let params: Vec<String> = spec.params.iter().map(|p| p.path.clone()).collect();
    let space = points_space(&params, &points).map_err(store)?;
    let plan = SweepPlan::all(&space, key.to_string());
    for rec in read_finished_plan(jsonl, &plan).map_err(store)?.values() {
        note_best(best_so_far, rec.index, &spec.standing(rec));
    }
    let outcome = run_plan(&plan, jobs, jsonl, |_, p| eval(p), &note).map_err(store)?;
    *resumed += outcome.resumed.saturating_sub(start);
    for (rec, u) in outcome.records[start..].iter().zip(fresh) {
        let standing = spec.standing(rec);
        evals.push(Evaluation {
            index: rec.index,
            round,
            unit: u.clone(),
            point: rec.coordinates(),
            standing,
            record: rec.clone(),
        });
    }
    Ok(())
}

/// Records an evaluation in the best-so-far of the progress lines (smallest objective, then
/// index) and returns the best.
fn note_best(
    best: &Mutex<Option<(usize, f64)>>,
    index: usize,
    standing: &Standing,
) -> Option<(usize, f64)> {
    let mut b = best.lock().unwrap_or_else(|p| p.into_inner());
    if let Standing::Admissible { objective } = *standing {
        if b.is_none_or(|(i, o)| (objective, index) < (o, i)) {
            *b = Some((index, objective));
        }
    }
    *b
}

/// The evaluation ranked first: smallest (class, value), then smallest index.
fn ranked_first(evals: &[Evaluation]) -> &Evaluation {
    evals
        .iter()
        .min_by(|a, b| {
            let (ka, kb) = (a.standing.key(), b.standing.key());
            ka.0.cmp(&kb.0)
                .then(ka.1.total_cmp(&kb.1))
                .then(a.index.cmp(&b.index))
        })
        .expect("a round evaluates at least one point")
}

fn check_some_certified(evals: &[Evaluation]) -> Result<(), TuneError> {
    if evals
        .iter()
        .any(|e| !matches!(e.standing, Standing::Failed { .. }))
    {
        return Ok(());
    }
    let mut reasons: Vec<(String, usize, Vec<f64>)> = Vec::new();
    let mut shapes: Vec<String> = Vec::new();
    for e in evals {
        if let Standing::Failed { reason } = &e.standing {
            let shape = without_numbers(reason);
            match shapes.iter().position(|s| *s == shape) {
                Some(k) => reasons[k].1 += 1,
                None => {
                    shapes.push(shape);
                    reasons.push((reason.clone(), 1, e.point.clone()));
                }
            }
        }
    }
    Err(TuneError::AllFailed {
        evaluations: evals.len(),
        reasons,
    })
}

/// A message with its numbers replaced by `#`, so that failures differing only in measured
/// values count as one reason.
fn without_numbers(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut in_num = false;
    for c in s.chars() {
        let numeric = c.is_ascii_digit() || (in_num && matches!(c, '.' | 'e' | 'E' | '+' | '-'));
        if numeric {
            if !in_num {
                out.push('#');
            }
        } else {
            out.push(c);
        }
        in_num = numeric;
    }
    out
}

/// The round-0 grid: `g` points per axis, the first axis fastest. Generated one point at a
/// time (an odometer over the digits), so a round cut by the budget builds only what it runs.
fn grid(d: usize, g: usize) -> impl Iterator<Item = Vec<f64>> {
    let axis: Vec<f64> = (0..g).map(|j| j as f64 / (g - 1) as f64).collect();
    Odometer::new(vec![axis; d], false)
}

/// The refinement stencil around `centre` with step `h`: offsets `j·h`, `j ∈ {−m, …, m}^d \ {0}`,
/// nearest first (by max |j|, then lexicographically), without the points outside the box.
/// For several parameters (`m = 1`) every offset has max |j| = 1, so the order is the
/// lexicographic one, generated lazily over the offsets that stay inside the box per axis.
fn stencil(centre: &[f64], h: f64, m: usize) -> Box<dyn Iterator<Item = Vec<f64>>> {
    let inside = |x: f64| (-BOX_EPS..=1.0 + BOX_EPS).contains(&x);
    if m == 1 {
        let axes: Vec<Vec<f64>> = centre
            .iter()
            .map(|&c| {
                [-1.0, 0.0, 1.0]
                    .iter()
                    .map(|j| c + j * h)
                    .filter(|&x| inside(x))
                    .collect()
            })
            .collect();
        let centre = centre.to_vec();
        return Box::new(
            Odometer::new(axes, true).filter(move |p| p.iter().zip(&centre).any(|(a, b)| a != b)),
        );
    }
    let d = centre.len();
    let w = 2 * m + 1;
    let mut offsets: Vec<Vec<i64>> = (0..w.pow(d as u32))
        .map(|mut k| {
            (0..d)
                .map(|_| {
                    let j = (k % w) as i64 - m as i64;
                    k /= w;
                    j
                })
                .collect::<Vec<i64>>()
        })
        .filter(|o: &Vec<i64>| o.iter().any(|&j| j != 0))
        .collect();
    offsets.sort_by_key(|o| (o.iter().map(|j| j.abs()).max(), o.clone()));
    let points: Vec<Vec<f64>> = offsets
        .iter()
        .map(|o| {
            centre
                .iter()
                .zip(o)
                .map(|(&c, &j)| c + j as f64 * h)
                .collect::<Vec<f64>>()
        })
        .filter(|p| p.iter().all(|&x| inside(x)))
        .collect();
    Box::new(points.into_iter())
}

/// Tolerance of the box `[0, 1]^d` for grid and stencil points.
const BOX_EPS: f64 = 1e-12;

/// The points of the cartesian product of `axes`, the first axis fastest (or the last, with
/// `last_fastest`), one at a time.
struct Odometer {
    axes: Vec<Vec<f64>>,
    digits: Option<Vec<usize>>,
    last_fastest: bool,
}

impl Odometer {
    fn new(axes: Vec<Vec<f64>>, last_fastest: bool) -> Self {
        let digits = axes
            .iter()
            .all(|a| !a.is_empty())
            .then(|| vec![0; axes.len()]);
        Odometer {
            axes,
            digits,
            last_fastest,
        }
    }
}

impl Iterator for Odometer {
    type Item = Vec<f64>;

    fn next(&mut self) -> Option<Vec<f64>> {
        let digits = self.digits.as_mut()?;
        let point = digits.iter().zip(&self.axes).map(|(&k, a)| a[k]).collect();
        let order: Box<dyn Iterator<Item = usize>> = if self.last_fastest {
            Box::new((0..digits.len()).rev())
        } else {
            Box::new(0..digits.len())
        };
        let mut carried = true;
        for i in order {
            digits[i] += 1;
            if digits[i] < self.axes[i].len() {
                carried = false;
                break;
            }
            digits[i] = 0;
        }
        if carried {
            self.digits = None;
        }
        Some(point)
    }
}

/// The points of `batch` inside the box and not yet evaluated, at most `room` of them (the
/// batch is read only as far as needed).
fn new_points(
    evals: &[Evaluation],
    batch: impl Iterator<Item = Vec<f64>>,
    room: usize,
) -> Vec<Vec<f64>> {
    let mut out: Vec<Vec<f64>> = Vec::new();
    for u in batch {
        if out.len() == room {
            break;
        }
        if u.iter().any(|&x| !(-BOX_EPS..=1.0 + BOX_EPS).contains(&x)) {
            continue;
        }
        let u: Vec<f64> = u.iter().map(|x| x.clamp(0.0, 1.0)).collect();
        let same = |v: &Vec<f64>| v.iter().zip(&u).all(|(a, b)| (a - b).abs() <= 1e-9);
        if evals.iter().any(|e| same(&e.unit)) || out.iter().any(same) {
            continue;
        }
        out.push(u);
    }
    out
}

/// `∫|e| dt / |e(0)|` and `∫e² dt / e(0)²` of samples `s` at times `t`, `e = s − target`, by the
/// trapezoidal rule (both 0 if `e(0) = 0`).
pub fn error_integrals(t: &[f64], s: &[f64], target: f64) -> (f64, f64) {
    let e0 = s.first().map_or(0.0, |s0| s0 - target);
    if e0 == 0.0 {
        return (0.0, 0.0);
    }
    let (mut iae, mut ise) = (0.0, 0.0);
    for k in 1..t.len().min(s.len()) {
        let (a, b) = ((s[k - 1] - target) / e0, (s[k] - target) / e0);
        let dt = t[k] - t[k - 1];
        iae += 0.5 * dt * (a.abs() + b.abs());
        ise += 0.5 * dt * (a * a + b * b);
    }
    (iae, ise)
}

/// What a tune measures on one simulated point.
pub fn measure(sim: &SimOutcome, margins: &BTreeMap<String, f64>) -> Measured {
    let m = &sim.metrics;
    let signal = sim.trajectory.signal(&m.signal).unwrap_or(&[]);
    let (iae, ise) = error_integrals(&sim.trajectory.t, signal, m.spec.target);
    let dev0 = (m.initial - m.spec.target).abs();
    let final_deviation_rel = if dev0 > 0.0 {
        (m.final_value - m.spec.target).abs() / dev0
    } else {
        0.0
    };
    let closed_loop_margin = margins
        .iter()
        .find(|(k, _)| k.starts_with("margin.hurwitz.closed_loop"))
        .map(|(_, v)| *v);
    Measured {
        settling_time: m.settling.time(),
        final_deviation_rel,
        overshoot: m.overshoot_fraction.unwrap_or(0.0),
        iae,
        ise,
        horizon: sim.horizon,
        closed_loop_margin,
        error_dynamics_margin: margins.get("margin.error_dynamics").copied(),
        min_relative_bound: margins.get("margin.min_relative_bound").copied(),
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
/// the sweeps, tunes, figures and regression settings), for the resume key. Hand-written because
/// `std`'s hasher is not guaranteed stable across releases and eight lines do not justify a crate.
pub fn config_fingerprint(loaded: &LoadedConfig) -> String {
    let mut c = loaded.config.clone();
    c.sweep.clear();
    c.tune.clear();
    c.figures.clear();
    c.regress = None;
    let text = serde_json::to_string(&c).unwrap_or_default();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("config={h:016x}")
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

    fn measured(objective: f64) -> Measured {
        Measured {
            settling_time: Some(objective),
            final_deviation_rel: 0.0,
            overshoot: 0.0,
            iae: objective,
            ise: objective,
            horizon: 100.0,
            closed_loop_margin: Some(1.0),
            error_dynamics_margin: Some(1.0),
            min_relative_bound: Some(1.0),
        }
    }

    /// A point result holding only tune measurements.
    fn tuned(m: Measured) -> PointResult {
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
        assert_eq!(out.evaluations.len(), 30);
        assert_eq!(out.stop, StopReason::Budget);
        let best = out.best().point[0];
        // 5 decades, grid spacing 5/8 decade, refined by 3 five times: 0.0026 decade.
        assert!((best / 3e-4).log10().abs() < 0.003, "best {best:e}");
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
    fn error_integrals_of_an_exponential() {
        // e(t) = e^{-t}: ∫|e| = 1, ∫e² = 1/2 (on [0, 20], trapezoid with dt = 1e-3).
        let t: Vec<f64> = (0..20_001).map(|k| k as f64 * 1e-3).collect();
        let s: Vec<f64> = t.iter().map(|t| 2.0 + 3.0 * (-t).exp()).collect();
        let (iae, ise) = error_integrals(&t, &s, 2.0);
        assert!((iae - 1.0).abs() < 1e-6, "{iae}");
        assert!((ise - 0.5).abs() < 1e-6, "{ise}");
    }

    #[test]
    fn grid_and_stencil_shapes() {
        assert_eq!(grid(1, 9).count(), 9);
        assert_eq!(grid(2, 5).count(), 25);
        let g: Vec<Vec<f64>> = grid(2, 3).take(4).collect();
        assert_eq!(g[1], vec![0.5, 0.0], "first axis fastest");
        assert_eq!(g[3], vec![0.0, 0.5]);
        let s: Vec<Vec<f64>> = stencil(&[0.5], 0.1, 2).collect();
        let v: Vec<f64> = s.iter().map(|p| p[0]).collect();
        let want = [0.4, 0.6, 0.3, 0.7];
        assert!(
            v.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12),
            "{v:?}"
        );
        assert_eq!(stencil(&[0.5, 0.5], 0.1, 1).count(), 8);
        let s: Vec<Vec<f64>> = stencil(&[0.5, 0.5], 0.1, 1).collect();
        assert_eq!(s[0], vec![0.4, 0.4]);
        assert_eq!(s[3], vec![0.5, 0.4], "lexicographic");
        assert_eq!(s[4], vec![0.5, 0.6], "the centre left out");
        // At a corner only the offsets into the box remain.
        assert_eq!(stencil(&[0.0, 1.0], 0.1, 1).count(), 3);
    }

    #[test]
    fn many_parameters_build_only_what_the_budget_runs() {
        // 3^40 grid points, 3^40 − 1 stencil points: counted lazily, never built.
        let first: Vec<Vec<f64>> = grid(40, 3).take(3).collect();
        assert_eq!(first[2][0], 1.0);
        let u = new_points(&[], stencil(&[0.0; 40], 0.25, 1), 5);
        assert_eq!(u.len(), 5);
        assert!(u
            .iter()
            .all(|p| p.iter().all(|&x| (0.0..=0.25).contains(&x))));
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
