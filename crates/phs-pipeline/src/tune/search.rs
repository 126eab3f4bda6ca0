//! The search of a tune: a parallel grid-and-refine with restarts from the first round's local
//! minima and steps scaled per parameter by measured sensitivity.
//!
//! # The loop
//!
//! [`Search`] is a state and a loop of named steps ([`Search::run`]):
//!
//! 1. **propose** — the round's points: the grid of round 0, then a stencil around each live
//!    centre (at most the budget left, nothing evaluated twice);
//! 2. **evaluate** — the round's points by a [`RoundRunner`] (on `--jobs` threads into the
//!    JSON-lines store, or one shard of them), each by the [`Evaluator`];
//! 3. **record** — the records as [`Evaluation`]s with their standings;
//! 4. **seed** (round 0) — the centres: the best [`RESTARTS`] local minima of the grid, not only
//!    the global best; or **adapt** (later rounds) — each centre moves to the best point of its
//!    stencil, measures how much each parameter changed the objective there, and keeps half of
//!    the centres (the better ones) until one is left;
//! 5. **check** — the status ([`SearchStatus`]); the callback is told the round's summary.
//!
//! # Steps per parameter
//!
//! Each parameter is mapped to `u ∈ [0, 1]` (uniform in `log(value)` for `scale = "log"`).
//! Round 0 evaluates `g` points per axis (`g` = 9, 5, 3 for one, two, three or more parameters),
//! spacing `h = 1/(g−1)`. A centre `c` keeps one step `h_i` per parameter. A round evaluates the
//! stencil `c + Σ j_i·h_i/(m+1)·e_i` over the centre's *active* parameters, `j_i ∈ {−m, …, m}` not
//! all zero (`m = 2` with one active parameter: four points; `m = 1` with several: `3^a − 1`),
//! and divides their steps by `m + 1`. After the round, a parameter whose neighbours at the new
//! step (`c ± h_i·e_i`) changed the objective by at most [`FLAT`] (relative) stops being refined
//! at that centre: a parameter that changes nothing costs no more evaluations, and the stencil of
//! the remaining ones is the one of fewer parameters. A parameter also stops when its step falls
//! below [`TOLERANCE`] — a fraction of its range (of `log(hi/lo)` for a log scale). A centre with
//! no active parameter is done; the search stops when every centre is done, when the budget is
//! used (the last round cut in the stencil's fixed order), or when a round has no new point.
//!
//! Why not a crate's one-dimensional (argmin's Brent, golden-section) or simplex (Nelder–Mead)
//! method: they propose one point at a time, so only one of the `--jobs` would work, and they
//! need a value at every point, while here whole regions are infeasible and the settling time is
//! piecewise smooth with jumps (when a peak of the response leaves the band). A round of
//! independent points keeps every job busy and a grid is indifferent to jumps and holes.
//!
//! # Determinism and resuming
//!
//! A round's points depend only on the records of earlier rounds, in index order; ties are
//! broken by evaluation index: the evaluations and the best point are the same for any number of
//! jobs or shards. A killed search run again replays the same rounds and takes the finished
//! evaluations from the store.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use super::{Standing, TuneSpec};
use crate::error::invalid;
use crate::error::PipelineError;
use crate::error::TuneError;
use crate::point::PointResult;
use crate::sweep::{
    points_space, read_finished_plan, read_plan_records, run_plan, SweepPlan, SweepRecord,
};

/// A parameter stops being refined when its step in `u ∈ [0, 1]` (a fraction of its range)
/// falls below this.
pub const TOLERANCE: f64 = 1e-4;

/// A parameter whose two neighbours at the current step change the objective by at most this
/// fraction of the centre's objective changes nothing there: it stops being refined.
pub const FLAT: f64 = 1e-3;

/// Local minima of the first round the refinement restarts from.
pub const RESTARTS: usize = 2;

/// Designs and simulates one point: its values, one per parameter; an `Err` is a failed point.
/// The result must hold a [`crate::measure::Measured`] in `tune` (see [`super::evaluate_point`]).
pub trait Evaluator: Sync {
    /// Evaluates the point `values`.
    fn evaluate(&self, values: &[f64]) -> Result<PointResult, PipelineError>;
}

impl<F> Evaluator for F
where
    F: Fn(&[f64]) -> Result<PointResult, PipelineError> + Sync,
{
    fn evaluate(&self, values: &[f64]) -> Result<PointResult, PipelineError> {
        self(values)
    }
}

/// The progress of one evaluation: `(done, total, record)` as [`run_plan`] reports it.
pub type PlanNote<'a> = dyn Fn(usize, usize, Option<&SweepRecord>) + Sync + 'a;

/// How a round's points become records.
pub trait RoundRunner {
    /// Evaluates the points of `plan` (every point of the search so far, the round's new points
    /// last, from index `first` on) that are not stored yet, reporting each through `note`, and returns the records of
    /// all of them in index order with the number taken from the store; `None` when this runner
    /// does not have the whole round (a shard that evaluated its share): the search then stops
    /// with [`SearchStatus::Paused`].
    fn run(
        &mut self,
        plan: &SweepPlan<'_>,
        round: usize,
        first: usize,
        eval: &dyn Evaluator,
        note: &PlanNote<'_>,
    ) -> Result<Option<(Vec<SweepRecord>, usize)>, PipelineError>;

    /// The records of `plan` already stored (they count for the best so far at once).
    fn stored(&self, plan: &SweepPlan<'_>) -> Result<Vec<SweepRecord>, PipelineError>;
}

/// Every round on this machine: `jobs` threads, one JSON-lines store.
pub struct LocalRounds<'a> {
    /// Worker threads.
    pub jobs: usize,
    /// The store (created, appended to, resumed from).
    pub jsonl: &'a Path,
}

impl RoundRunner for LocalRounds<'_> {
    fn run(
        &mut self,
        plan: &SweepPlan<'_>,
        _round: usize,
        _first: usize,
        eval: &dyn Evaluator,
        note: &PlanNote<'_>,
    ) -> Result<Option<(Vec<SweepRecord>, usize)>, PipelineError> {
        let o = run_plan(plan, self.jobs, self.jsonl, |_, p| eval.evaluate(p), note)?;
        Ok(Some((o.records, o.resumed)))
    }

    fn stored(&self, plan: &SweepPlan<'_>) -> Result<Vec<SweepRecord>, PipelineError> {
        Ok(read_finished_plan(self.jsonl, plan)?
            .into_values()
            .collect())
    }
}

/// The rounds of a search run as shards on several machines: shard `k` of `n` of round `r`
/// (its new points `i` with `(i − first) mod n = k`, `first` the round's first index) is stored
/// in `file(r, k)`. Earlier rounds are read from their shard files without writing to them.
pub struct ShardedRounds<F: Fn(usize, usize) -> PathBuf> {
    /// The shard file of (round, shard).
    pub file: F,
    /// Shards per round.
    pub shards: usize,
    /// What this process does.
    pub role: ShardRole,
}

/// The part of a sharded search a process plays.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShardRole {
    /// Evaluate shard `shard` of round `round` on `jobs` threads (every earlier round must be
    /// complete in its files); the search pauses after it.
    Task {
        /// The round.
        round: usize,
        /// The shard (0 ≤ shard < shards).
        shard: usize,
        /// Worker threads.
        jobs: usize,
    },
    /// Read every round from its files (the merge): the search runs to its end without
    /// evaluating anything.
    Merge,
}

impl<F: Fn(usize, usize) -> PathBuf> ShardedRounds<F> {
    /// The records of `plan` in the shard files of rounds `0..=upto`.
    fn read(
        &self,
        plan: &SweepPlan<'_>,
        upto: usize,
    ) -> Result<BTreeMap<usize, SweepRecord>, PipelineError> {
        let mut found = BTreeMap::new();
        for r in 0..=upto {
            for k in 0..self.shards {
                found.extend(read_plan_records(&(self.file)(r, k), plan)?);
            }
        }
        Ok(found)
    }

    /// The records of every point of `plan`, or an error naming the first missing ones.
    fn complete(
        &self,
        plan: &SweepPlan<'_>,
        round: usize,
    ) -> Result<Vec<SweepRecord>, PipelineError> {
        let mut found = self.read(plan, round)?;
        let missing: Vec<usize> = plan
            .indices
            .iter()
            .copied()
            .filter(|i| !found.contains_key(i))
            .collect();
        if let Some(&first) = missing.first() {
            return Err(invalid(format!(
                "round {round} is not complete: {} evaluation(s) missing (the first: index {first}, \
                 {}) in its shard files such as {}; run (or resubmit) that round's tasks first",
                missing.len(),
                plan.space.describe(first),
                (self.file)(round, 0).display()
            )));
        }
        Ok(plan
            .indices
            .iter()
            .filter_map(|i| found.remove(i))
            .collect())
    }
}

impl<F: Fn(usize, usize) -> PathBuf> RoundRunner for ShardedRounds<F> {
    fn run(
        &mut self,
        plan: &SweepPlan<'_>,
        round: usize,
        first: usize,
        eval: &dyn Evaluator,
        note: &PlanNote<'_>,
    ) -> Result<Option<(Vec<SweepRecord>, usize)>, PipelineError> {
        let (task_round, shard, jobs) = match self.role {
            ShardRole::Task {
                round: r,
                shard,
                jobs,
            } if r == round => (r, shard, jobs),
            _ => {
                let records = self.complete(plan, round)?;
                let n = records.len();
                return Ok(Some((records, n)));
            }
        };
        if shard >= self.shards {
            return Err(invalid(format!(
                "shard {shard} of {} does not exist",
                self.shards
            )));
        }
        let mine = SweepPlan {
            space: plan.space,
            indices: plan.indices[first..]
                .iter()
                .copied()
                .filter(|i| (i - first) % self.shards == shard)
                .collect(),
            config_hash: plan.config_hash.clone(),
            exclusive: true,
        };
        run_plan(
            &mine,
            jobs,
            &(self.file)(task_round, shard),
            |_, p| eval.evaluate(p),
            note,
        )?;
        Ok(None)
    }

    fn stored(&self, plan: &SweepPlan<'_>) -> Result<Vec<SweepRecord>, PipelineError> {
        let upto = match self.role {
            ShardRole::Task { round, .. } => round,
            ShardRole::Merge => return Ok(Vec::new()),
        };
        Ok(self.read(plan, upto)?.into_values().collect())
    }
}

/// An upper bound of the rounds of a search of `d` parameters (the grid included): every
/// refinement round divides each refined step by at least 2 and a step stops above
/// [`TOLERANCE`].
pub fn max_rounds(d: usize) -> usize {
    let h0 = 1.0 / (grid_points(d) - 1) as f64;
    1 + (h0 / TOLERANCE).log2().floor() as usize
}

/// Runs the search on this machine (`jobs` threads), stored in and resumed from `jsonl`;
/// `eval(values)` designs and simulates one point (an [`Evaluator`]).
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
    let mut rounds = LocalRounds { jobs, jsonl };
    Search::new(spec)?.run(&mut rounds, &eval, progress)
}

/// Where the search is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SearchStatus {
    /// More rounds to run.
    Running,
    /// The runner did not have every record of this round (a shard evaluated its share).
    Paused {
        /// The round.
        round: usize,
    },
    /// Finished.
    Stopped(StopReason),
}

/// A point the refinement restarts from, with one step per parameter.
#[derive(Debug, Clone)]
struct Centre {
    /// Its best evaluation (position in the evaluations).
    best: usize,
    /// The step `h_i` of each parameter in `u`.
    steps: Vec<f64>,
    /// The parameters still refined here.
    active: Vec<bool>,
    /// The stencil of the round being evaluated: its centre's position and half-width `m`.
    pending: Option<(usize, usize)>,
}

/// A search in progress: its evaluations, centres and status.
pub struct Search<'s> {
    spec: &'s TuneSpec,
    key: String,
    evals: Vec<Evaluation>,
    centres: Vec<Centre>,
    round: usize,
    resumed: usize,
    status: SearchStatus,
    best_so_far: Mutex<Option<(usize, f64)>>,
}

impl<'s> Search<'s> {
    /// A search of `spec` before its first round.
    pub fn new(spec: &'s TuneSpec) -> Result<Self, TuneError> {
        spec.validate()?;
        Ok(Search {
            spec,
            key: spec.key(),
            evals: Vec::new(),
            centres: Vec::new(),
            round: 0,
            resumed: 0,
            status: SearchStatus::Running,
            best_so_far: Mutex::new(None),
        })
    }

    /// The status.
    pub fn status(&self) -> SearchStatus {
        self.status
    }

    /// The evaluations so far, in index order.
    pub fn evaluations(&self) -> &[Evaluation] {
        &self.evals
    }

    /// Runs rounds until the search stops or pauses; returns its outcome (an error when it
    /// paused: see [`Search::outcome`]).
    pub fn run(
        &mut self,
        rounds: &mut dyn RoundRunner,
        eval: &dyn Evaluator,
        progress: &(dyn Fn(TuneProgress<'_>) + Sync),
    ) -> Result<TuneOutcome, TuneError> {
        while self.status == SearchStatus::Running {
            self.step(rounds, eval, progress)?;
        }
        self.outcome()
    }

    /// One round: propose, evaluate, record, seed or adapt, check.
    pub fn step(
        &mut self,
        rounds: &mut dyn RoundRunner,
        eval: &dyn Evaluator,
        progress: &(dyn Fn(TuneProgress<'_>) + Sync),
    ) -> Result<SearchStatus, TuneError> {
        let fresh = self.propose();
        if fresh.is_empty() {
            self.status = SearchStatus::Stopped(StopReason::NoNewPoints);
            return Ok(self.status);
        }
        let Some((records, resumed)) = self.evaluate(rounds, eval, progress, &fresh)? else {
            self.status = SearchStatus::Paused { round: self.round };
            return Ok(self.status);
        };
        self.record(&records, &fresh, resumed);
        if self.round == 0 {
            check_some_certified(&self.evals)?;
            self.seed();
        } else {
            self.adapt();
        }
        self.round += 1;
        self.status = self.check();
        progress(TuneProgress::Round {
            round: self.round - 1,
            evaluations: self.evals.len(),
            centres: self.centres.len(),
            refined: self
                .centres
                .first()
                .map(|c| c.active.iter().filter(|&&a| a).count())
                .unwrap_or(0),
            status: self.status,
        });
        Ok(self.status)
    }

    /// Step 1: the round's new points in `u`: the grid, or a stencil around each centre.
    fn propose(&mut self) -> Vec<Vec<f64>> {
        let room = self.spec.budget.saturating_sub(self.evals.len());
        let d = self.spec.params.len();
        if self.round == 0 {
            return new_points(&self.evals, &[], grid(d, grid_points(d)), room);
        }
        let mut fresh: Vec<Vec<f64>> = Vec::new();
        for k in 0..self.centres.len() {
            let c = &mut self.centres[k];
            let m = narrow_to_tolerance(c);
            if m == 0 {
                c.pending = None;
                continue;
            }
            c.pending = Some((c.best, m));
            for (i, a) in c.active.iter().enumerate() {
                if *a {
                    c.steps[i] /= (m + 1) as f64;
                }
            }
            let steps: Vec<Option<f64>> = c
                .steps
                .iter()
                .zip(&c.active)
                .map(|(&h, &a)| a.then_some(h))
                .collect();
            let centre = &self.evals[c.best].unit;
            let batch = stencil(centre, &steps, m);
            let more = new_points(&self.evals, &fresh, batch, room - fresh.len());
            fresh.extend(more);
            if fresh.len() == room {
                break;
            }
        }
        fresh
    }

    /// Step 2: the round's points by the runner (every earlier point listed first, so that the
    /// store holds one plan whose indices grow with the rounds).
    fn evaluate(
        &self,
        rounds: &mut dyn RoundRunner,
        eval: &dyn Evaluator,
        progress: &(dyn Fn(TuneProgress<'_>) + Sync),
        fresh: &[Vec<f64>],
    ) -> Result<Option<(Vec<SweepRecord>, usize)>, TuneError> {
        let spec = self.spec;
        let start = self.evals.len();
        let round = self.round;
        let mut points: Vec<Vec<f64>> = self.evals.iter().map(|e| e.point.clone()).collect();
        points.extend(fresh.iter().map(|u| spec.values(u)));
        let store = |e: PipelineError| TuneError::Store(Box::new(e));
        let params: Vec<String> = spec.params.iter().map(|p| p.path.clone()).collect();
        let space = points_space(&params, &points).map_err(store)?;
        let plan = SweepPlan::all(&space, self.key.clone());
        // Evaluations of this round already stored count for the best so far at once.
        for rec in rounds.stored(&plan).map_err(store)? {
            note_best(&self.best_so_far, rec.index, &spec.standing(&rec));
        }
        let note = |done: usize, _total: usize, rec: Option<&SweepRecord>| match rec {
            None if done > start => progress(TuneProgress::Resumed {
                round,
                count: done - start,
            }),
            None => {}
            Some(rec) => {
                let standing = spec.standing(rec);
                let best = note_best(&self.best_so_far, rec.index, &standing);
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
        let out = rounds
            .run(&plan, round, start, eval, &note)
            .map_err(store)?;
        Ok(out.map(|(records, resumed)| (records, resumed.saturating_sub(start))))
    }

    /// Step 3: the round's records as evaluations.
    fn record(&mut self, records: &[SweepRecord], fresh: &[Vec<f64>], resumed: usize) {
        let start = self.evals.len();
        debug_assert_eq!(records.len(), start + fresh.len());
        self.resumed += resumed;
        for (rec, u) in records[start..].iter().zip(fresh) {
            self.evals.push(Evaluation {
                index: rec.index,
                round: self.round,
                unit: u.clone(),
                point: rec.coordinates(),
                standing: self.spec.standing(rec),
                nominal: self.spec.nominal_standing(rec),
                record: rec.clone(),
            });
        }
    }

    /// Step 4 after round 0: the centres are the best [`RESTARTS`] local minima of the grid (no
    /// grid neighbour ranks before them; failed points never), each with the grid's step and
    /// the parameters that changed something between grid neighbours.
    fn seed(&mut self) {
        let d = self.spec.params.len();
        let h = 1.0 / (grid_points(d) - 1) as f64;
        let near = |a: &Evaluation, b: &Evaluation| {
            a.unit
                .iter()
                .zip(&b.unit)
                .all(|(x, y)| (x - y).abs() <= h + 1e-9)
        };
        let mut minima: Vec<usize> = (0..self.evals.len())
            .filter(|&k| {
                let e = &self.evals[k];
                !matches!(e.standing, Standing::Failed { .. })
                    && !self
                        .evals
                        .iter()
                        .any(|o| o.index != e.index && near(o, e) && ranks_before(o, e))
            })
            .collect();
        minima.sort_by(|&a, &b| rank_order(&self.evals[a], &self.evals[b]));
        minima.truncate(RESTARTS);
        self.centres = minima
            .into_iter()
            .map(|best| {
                let steps = vec![h; d];
                let active = (0..d)
                    .map(|i| changes_something(&self.evals, best, i, h))
                    .collect();
                Centre {
                    best,
                    steps,
                    active,
                    pending: None,
                }
            })
            .collect();
    }

    /// Step 4 after a refinement round: each centre moves to the best point of its stencil and
    /// keeps refining only the parameters that changed the objective at the new step; then the
    /// better half of the centres stays (one centre per point).
    fn adapt(&mut self) {
        for c in &mut self.centres {
            let Some((old, m)) = c.pending.take() else {
                continue;
            };
            let centre = &self.evals[old].unit;
            let inside = |e: &Evaluation| {
                e.unit.iter().zip(centre).enumerate().all(|(i, (x, y))| {
                    let reach = if c.active[i] {
                        m as f64 * c.steps[i]
                    } else {
                        0.0
                    };
                    (x - y).abs() <= reach + 1e-9
                })
            };
            c.best = (0..self.evals.len())
                .filter(|&k| inside(&self.evals[k]))
                .min_by(|&a, &b| rank_order(&self.evals[a], &self.evals[b]))
                .unwrap_or(old);
            for i in 0..c.active.len() {
                if c.active[i] {
                    c.active[i] = changes_something(&self.evals, old, i, c.steps[i]);
                }
            }
        }
        let mut kept: Vec<Centre> = Vec::new();
        for c in std::mem::take(&mut self.centres) {
            if !kept.iter().any(|k| k.best == c.best) {
                kept.push(c);
            }
        }
        kept.sort_by(|a, b| rank_order(&self.evals[a.best], &self.evals[b.best]));
        kept.truncate(kept.len().div_ceil(2));
        self.centres = kept;
    }

    /// Step 5: the status after a round.
    fn check(&self) -> SearchStatus {
        if self.evals.len() >= self.spec.budget {
            return SearchStatus::Stopped(StopReason::Budget);
        }
        let mut probe = self.centres.clone();
        if probe.iter_mut().all(|c| narrow_to_tolerance(c) == 0) {
            return SearchStatus::Stopped(StopReason::Resolution);
        }
        SearchStatus::Running
    }

    /// The finished search: its evaluations and best point (an error when no point satisfies
    /// the constraints).
    pub fn outcome(&self) -> Result<TuneOutcome, TuneError> {
        let SearchStatus::Stopped(stop) = self.status else {
            return Err(TuneError::Spec(format!(
                "the search is not finished ({:?} after {} round(s))",
                self.status, self.round
            )));
        };
        let best = ranked_first(&self.evals);
        if let Standing::Violating { what, .. } = &best.standing {
            return Err(TuneError::NoAdmissible {
                evaluations: self.evals.len(),
                point: best.point.clone(),
                violation: what.clone(),
            });
        }
        let lead = self.centres.first();
        Ok(TuneOutcome {
            evaluations: self.evals.clone(),
            best: best.index,
            rounds: self.round,
            resumed: self.resumed,
            stop,
            steps: lead.map(|c| c.steps.clone()).unwrap_or_default(),
            refined: lead.map(|c| c.active.clone()).unwrap_or_default(),
        })
    }
}

/// Drops the parameters of `c` whose next step would fall below [`TOLERANCE`]; returns the
/// stencil half-width `m` of the rest (2 for one parameter, 1 for several, 0 for none).
fn narrow_to_tolerance(c: &mut Centre) -> usize {
    loop {
        let m = stencil_half_width(c.active.iter().filter(|&&a| a).count());
        if m == 0 {
            return 0;
        }
        let mut changed = false;
        for (a, h) in c.active.iter_mut().zip(&c.steps) {
            if *a && h / ((m + 1) as f64) < TOLERANCE {
                *a = false;
                changed = true;
            }
        }
        if !changed {
            return m;
        }
    }
}

/// Whether parameter `i` changes the standing of evaluation `at` by more than [`FLAT`] at step
/// `h`: a neighbour `u ± h·e_i` of another class (admissible, violating, failed) or with a value
/// more than `FLAT·|value|` away. With no neighbour evaluated it counts as changing.
fn changes_something(evals: &[Evaluation], at: usize, i: usize, h: f64) -> bool {
    let c = &evals[at];
    let (class, value) = c.standing.key();
    let mut found = false;
    for e in evals {
        let along = e.unit.iter().zip(&c.unit).enumerate().all(|(j, (x, y))| {
            let want = if j == i { h } else { 0.0 };
            ((x - y).abs() - want).abs() <= 1e-9
        });
        if !along {
            continue;
        }
        found = true;
        let (k, v) = e.standing.key();
        if k != class || (v - value).abs() > FLAT * value.abs().max(f64::MIN_POSITIVE) {
            return true;
        }
    }
    !found
}

/// Orders evaluations: smallest (class, value), then smallest index.
fn rank_order(a: &Evaluation, b: &Evaluation) -> std::cmp::Ordering {
    let (ka, kb) = (a.standing.key(), b.standing.key());
    ka.0.cmp(&kb.0)
        .then(ka.1.total_cmp(&kb.1))
        .then(a.index.cmp(&b.index))
}

fn ranks_before(a: &Evaluation, b: &Evaluation) -> bool {
    rank_order(a, b) == std::cmp::Ordering::Less
}

/// Why a search stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The budget is used.
    Budget,
    /// Every parameter of every centre stopped: its step fell below [`TOLERANCE`] or it changed
    /// the objective by at most [`FLAT`].
    Resolution,
    /// A round had no new point inside the box.
    NoNewPoints,
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StopReason::Budget => "budget used",
            StopReason::Resolution => "every parameter's step below the tolerance or flat",
            StopReason::NoNewPoints => "no new point to evaluate",
        })
    }
}

/// The refinement stencil around `centre`: offsets `Σ j_i·h_i·e_i` over the axes with a step
/// (`None`: the parameter stays at the centre), `j_i ∈ {−m, …, m}` not all zero, nearest first
/// (by max |j|, then lexicographically), without the points outside the box. `m > 1` is used
/// with one active parameter only (`2m` points); for `m = 1` every offset has max |j| = 1, so
/// the order is the lexicographic one, generated lazily over the offsets that stay inside the
/// box per axis.
fn stencil(centre: &[f64], steps: &[Option<f64>], m: usize) -> Box<dyn Iterator<Item = Vec<f64>>> {
    let inside = |x: f64| (-BOX_EPS..=1.0 + BOX_EPS).contains(&x);
    let mi = m as i64;
    let centre = centre.to_vec();
    if m > 1 {
        let Some((i, h)) = steps
            .iter()
            .enumerate()
            .find_map(|(i, h)| h.map(|h| (i, h)))
        else {
            return Box::new(std::iter::empty());
        };
        let mut js: Vec<i64> = (-mi..=mi).filter(|&j| j != 0).collect();
        js.sort_by_key(|&j| (j.abs(), j));
        return Box::new(
            js.into_iter()
                .map(move |j| {
                    let mut p = centre.clone();
                    p[i] += j as f64 * h;
                    p
                })
                .filter(move |p| inside(p[i])),
        );
    }
    let axes: Vec<Vec<f64>> = centre
        .iter()
        .zip(steps)
        .map(|(&c, h)| match h {
            None => vec![c],
            Some(h) => [-1.0, 0.0, 1.0]
                .iter()
                .map(|j| c + j * h)
                .filter(|&x| inside(x))
                .collect(),
        })
        .collect();
    Box::new(Odometer::new(axes, true).filter(move |p| p.iter().zip(&centre).any(|(a, b)| a != b)))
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
    /// Its standing (its score over the variants of a robust tune).
    pub standing: Standing,
    /// The standing of its nominal loop (the same as `standing` without a robustness set).
    pub nominal: Standing,
    /// The stored record (result JSON, error, wall time).
    pub record: SweepRecord,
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
    /// The final step in `u` of each parameter at the leading centre.
    pub steps: Vec<f64>,
    /// The parameters still refined there when the search stopped.
    pub refined: Vec<bool>,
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
    /// A round finished.
    Round {
        /// The round (0: the grid).
        round: usize,
        /// Evaluations so far.
        evaluations: usize,
        /// Centres the refinement goes on from.
        centres: usize,
        /// Parameters still refined at the leading centre.
        refined: usize,
        /// The status after the round.
        status: SearchStatus,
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

/// The points of `batch` inside the box, not yet evaluated and not in `taken`, at most `room`
/// of them (the batch is read only as far as needed).
fn new_points(
    evals: &[Evaluation],
    taken: &[Vec<f64>],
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
        if evals.iter().any(|e| same(&e.unit)) || taken.iter().any(same) || out.iter().any(same) {
            continue;
        }
        out.push(u);
    }
    out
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
    match d {
        0 => 0,
        1 => 2,
        _ => 1,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{TuneObjective, TuneScale};
    use crate::tune::tests::{measured, tuned};
    use crate::tune::{ParamSpec, Robustness};

    fn tmp(tag: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("phs-search-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn scored(objective: f64) -> Result<PointResult, PipelineError> {
        Ok(tuned(measured(objective)))
    }

    /// Linear parameters on [0, 1] (u is the value).
    fn unit_spec(d: usize, budget: usize) -> TuneSpec {
        TuneSpec {
            scenario: "s".into(),
            params: (0..d)
                .map(|i| ParamSpec {
                    path: format!("p{i}"),
                    label: format!("p{i}"),
                    lo: 0.0,
                    hi: 1.0,
                    scale: TuneScale::Linear,
                })
                .collect(),
            objective: TuneObjective::SettlingTime,
            second: None,
            robust: Robustness::none(),
            constraints: vec![],
            budget,
            context: "test".into(),
        }
    }

    /// Two basins: a wide one at 0.25 (1.0, on a grid point) and a narrow, deeper one at 0.82
    /// (0.5) whose best grid point (0.875, 1.105) ranks second.
    fn two_basins(u: f64) -> f64 {
        let wide = 1.0 + 0.5 * ((u - 0.25) / 0.2).powi(2);
        let narrow = 0.5 + 200.0 * (u - 0.82).powi(2);
        wide.min(narrow)
    }

    #[test]
    fn restarts_from_the_second_local_minimum_of_the_grid() {
        let dir = tmp("basins");
        let spec = unit_spec(1, 30);
        let out = search(
            &spec,
            2,
            &dir.join("t.jsonl"),
            |p| scored(two_basins(p[0])),
            &|_| {},
        )
        .unwrap();
        let best = out.best();
        // Refining only the grid's best (0.25, already the bottom of its basin) ends at 1.0.
        assert!(
            best.standing.objective().unwrap() < 0.5 * (1.0 + FLAT),
            "{:?} at {:?}",
            best.standing,
            best.point
        );
        assert!((best.point[0] - 0.82).abs() < 0.01, "{:?}", best.point);
        // Round 1 refined both minima: points on both sides of 0.25 and of 0.875.
        let round1: Vec<f64> = out
            .evaluations
            .iter()
            .filter(|e| e.round == 1)
            .map(|e| e.point[0])
            .collect();
        assert!(round1.iter().any(|&u| (u - 0.25).abs() < 0.1), "{round1:?}");
        assert!(
            round1.iter().any(|&u| (u - 0.875).abs() < 0.1),
            "{round1:?}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_parameter_that_changes_nothing_stops_being_refined() {
        let dir = tmp("flat");
        let spec = unit_spec(2, 60);
        // p1 changes nothing; p0 has its minimum at 0.3.
        let f = |p: &[f64]| scored(1.0 + (p[0] - 0.3).powi(2));
        let seen = Mutex::new(Vec::new());
        let out = search(&spec, 2, &dir.join("t.jsonl"), f, &|p| {
            if let TuneProgress::Round { refined, .. } = p {
                seen.lock().unwrap().push(refined);
            }
        })
        .unwrap();
        assert_eq!(out.refined.get(1), Some(&false), "{:?}", out.refined);
        // After the grid only p0 is refined: every later point keeps the grid's p1.
        let p1 = out.best().point[1];
        assert!(out
            .evaluations
            .iter()
            .filter(|e| e.round > 0)
            .all(|e| e.point[1] == p1));
        // One parameter refined: four points a round (the one-parameter stencil), not eight.
        let round1 = out.evaluations.iter().filter(|e| e.round == 1).count();
        assert!(round1 <= 4 * RESTARTS, "{round1}");
        assert_eq!(seen.lock().unwrap()[0], 1);
        assert!(
            (out.best().point[0] - 0.3).abs() < 0.04,
            "{:?}",
            out.best().point
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn stops_at_the_tolerance_of_each_range() {
        let dir = tmp("tolerance");
        // A kink at 1/3 (never on the grid): every step changes the objective, so only the
        // tolerance stops the refinement.
        let spec = unit_spec(1, 10_000);
        let f = |p: &[f64]| scored(1.0 + 1e3 * (p[0] - 1.0 / 3.0).abs());
        let out = search(&spec, 1, &dir.join("t.jsonl"), f, &|_| {}).unwrap();
        assert_eq!(out.stop, StopReason::Resolution);
        assert!(
            out.steps[0] >= TOLERANCE && out.steps[0] < 3.0 * TOLERANCE,
            "{:?}",
            out.steps
        );
        assert!((out.best().point[0] - 1.0 / 3.0).abs() < 2.0 * TOLERANCE);
        assert!(out.evaluations.len() < 100, "{}", out.evaluations.len());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn sharded_rounds_merge_to_the_local_search() {
        let dir = tmp("sharded");
        let spec = unit_spec(1, 30);
        let f = |p: &[f64]| scored(two_basins(p[0]));
        let local = search(&spec, 1, &dir.join("local.jsonl"), f, &|_| {}).unwrap();
        assert!(local.rounds <= max_rounds(1));
        let file = |r: usize, k: usize| dir.join(format!("t.round-{r}.shard-{k}-of-3.jsonl"));
        // One process per (round, shard), in the order of a chain of job arrays; a task past
        // the end of the search finds it stopped.
        for round in 0..max_rounds(1) {
            for shard in 0..3 {
                let mut rounds = ShardedRounds {
                    file,
                    shards: 3,
                    role: ShardRole::Task {
                        round,
                        shard,
                        jobs: 2,
                    },
                };
                let mut s = Search::new(&spec).unwrap();
                while s.status() == SearchStatus::Running {
                    s.step(&mut rounds, &f, &|_| {}).unwrap();
                }
                let want = if round < local.rounds {
                    SearchStatus::Paused { round }
                } else {
                    SearchStatus::Stopped(local.stop)
                };
                assert_eq!(s.status(), want);
            }
        }
        // A merge with a shard file of round 2 missing names the round.
        let lost = |r: usize, k: usize| {
            if (r, k) == (2, 1) {
                dir.join("lost.jsonl")
            } else {
                file(r, k)
            }
        };
        let mut partial = ShardedRounds {
            file: lost,
            shards: 3,
            role: ShardRole::Merge,
        };
        let e = Search::new(&spec)
            .unwrap()
            .run(&mut partial, &f, &|_| {})
            .map(|o| o.evaluations.len())
            .unwrap_err()
            .to_string();
        assert!(e.contains("round 2 is not complete"), "{e}");
        let mut merge = ShardedRounds {
            file,
            shards: 3,
            role: ShardRole::Merge,
        };
        let calls = std::sync::atomic::AtomicUsize::new(0);
        let counted = |p: &[f64]| {
            calls.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            f(p)
        };
        let merged = Search::new(&spec)
            .unwrap()
            .run(&mut merge, &counted, &|_| {})
            .unwrap();
        assert_eq!(calls.load(std::sync::atomic::Ordering::SeqCst), 0);
        let pts = |o: &TuneOutcome| -> Vec<(usize, Vec<f64>, Standing)> {
            o.evaluations
                .iter()
                .map(|e| (e.index, e.point.clone(), e.standing.clone()))
                .collect()
        };
        assert_eq!(pts(&merged), pts(&local));
        assert_eq!(
            (merged.best, merged.rounds, merged.stop),
            (local.best, local.rounds, local.stop)
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_shard_runner_pauses_the_search() {
        struct Half;
        impl RoundRunner for Half {
            fn run(
                &mut self,
                _: &SweepPlan<'_>,
                _: usize,
                _: usize,
                _: &dyn Evaluator,
                _: &PlanNote<'_>,
            ) -> Result<Option<(Vec<SweepRecord>, usize)>, PipelineError> {
                Ok(None)
            }
            fn stored(&self, _: &SweepPlan<'_>) -> Result<Vec<SweepRecord>, PipelineError> {
                Ok(Vec::new())
            }
        }
        let spec = unit_spec(1, 30);
        let mut s = Search::new(&spec).unwrap();
        let eval = |p: &[f64]| scored(p[0]);
        let status = s.step(&mut Half, &eval, &|_| {}).unwrap();
        assert_eq!(status, SearchStatus::Paused { round: 0 });
        assert!(s.evaluations().is_empty());
        assert!(s.outcome().is_err());
    }

    #[test]
    fn a_stencil_leaves_stopped_parameters_at_the_centre() {
        let s: Vec<Vec<f64>> =
            stencil(&[0.5, 0.5, 0.5], &[Some(0.1), None, Some(0.1)], 1).collect();
        assert_eq!(s.len(), 8);
        assert!(s.iter().all(|p| p[1] == 0.5));
        let s: Vec<Vec<f64>> = stencil(&[0.5, 0.5], &[None, Some(0.1)], 2).collect();
        let v: Vec<f64> = s.iter().map(|p| p[1]).collect();
        let want = [0.4, 0.6, 0.3, 0.7];
        assert!(
            v.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12),
            "{v:?}"
        );
        assert!(s.iter().all(|p| p[0] == 0.5));
    }

    #[test]
    fn many_parameters_build_only_what_the_budget_runs() {
        // 3^40 grid points, 3^40 − 1 stencil points: counted lazily, never built.
        let first: Vec<Vec<f64>> = grid(40, 3).take(3).collect();
        assert_eq!(first[2][0], 1.0);
        let u = new_points(&[], &[], stencil(&[0.0; 40], &[Some(0.25); 40], 1), 5);
        assert_eq!(u.len(), 5);
        assert!(u
            .iter()
            .all(|p| p.iter().all(|&x| (0.0..=0.25).contains(&x))));
    }

    #[test]
    fn grid_and_stencil_shapes() {
        assert_eq!(grid(1, 9).count(), 9);
        assert_eq!(grid(2, 5).count(), 25);
        let g: Vec<Vec<f64>> = grid(2, 3).take(4).collect();
        assert_eq!(g[1], vec![0.5, 0.0], "first axis fastest");
        assert_eq!(g[3], vec![0.0, 0.5]);
        let s: Vec<Vec<f64>> = stencil(&[0.5], &[Some(0.1)], 2).collect();
        let v: Vec<f64> = s.iter().map(|p| p[0]).collect();
        let want = [0.4, 0.6, 0.3, 0.7];
        assert!(
            v.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12),
            "{v:?}"
        );
        assert_eq!(stencil(&[0.5, 0.5], &[Some(0.1); 2], 1).count(), 8);
        let s: Vec<Vec<f64>> = stencil(&[0.5, 0.5], &[Some(0.1); 2], 1).collect();
        assert_eq!(s[0], vec![0.4, 0.4]);
        assert_eq!(s[3], vec![0.5, 0.4], "lexicographic");
        assert_eq!(s[4], vec![0.5, 0.6], "the centre left out");
        // At a corner only the offsets into the box remain.
        assert_eq!(stencil(&[0.0, 1.0], &[Some(0.1); 2], 1).count(), 3);
    }
}
