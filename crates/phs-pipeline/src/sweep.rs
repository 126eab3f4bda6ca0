//! The sweep engine: points evaluated in parallel on a rayon pool of a chosen size, each
//! finished point appended at once to a JSON-lines file, so an interrupted sweep resumes without
//! recomputing. A failed (or panicking) point is recorded with its error; the others continue.
//!
//! A run covers a share of the points of a [`SweepSpace`] (all of them, or one shard's, see
//! [`crate::shard`]). Each record carries the point's global index and identity, the config
//! hash, the host and the CPU features of the kernels. Each record is one `write` of a whole
//! line followed by `fsync`; a torn last line (a killed run) is dropped when the file is
//! resumed. The file is locked (`flock`) while a run appends to it, so two processes never
//! write the same file.
//!
//! Determinism: each point is evaluated independently with sequential kernels, and the records
//! are returned sorted by index, so the numbers do not depend on the number of jobs or shards.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, Write};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{invalid, PipelineError};
use crate::grid::{config_hash, SweepSpace};
use crate::point::{PointResult, StudyBase};

/// One finished point, as stored on one line of the JSON-lines file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SweepRecord {
    /// Global index of the point (its position in the sweep's order).
    pub index: usize,
    /// The swept parameter path (the first one of a grid or points file).
    pub param: String,
    /// The value of `param` at this point.
    pub value: f64,
    /// The result (if the point succeeded), stored with its keys in sorted order.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        serialize_with = "crate::json::serialize_sorted"
    )]
    pub result: Option<PointResult>,
    /// The error (if it failed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Wall time of the point \[s\] (not part of the numbers compared across runs).
    pub seconds: f64,
    /// The point's identity: (parameter path, value) for every coordinate.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub point: Vec<(String, f64)>,
    /// Hash of the inputs ([`config_hash`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config_hash: Option<String>,
    /// The machine that computed the point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub host: Option<String>,
    /// The CPU features its kernels used ([`phs_sim::cpu::kernel_features`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu: Option<String>,
}

impl SweepRecord {
    /// Whether the point succeeded.
    pub fn ok(&self) -> bool {
        self.error.is_none()
    }

    /// The point's coordinates, one value per parameter (`[value]` for a record without an
    /// identity).
    pub fn coordinates(&self) -> Vec<f64> {
        if self.point.is_empty() {
            vec![self.value]
        } else {
            self.point.iter().map(|(_, v)| *v).collect()
        }
    }
}

/// What a sweep run did.
#[derive(Debug, Clone)]
pub struct SweepOutcome {
    /// All records of the run's share (resumed and new), sorted by index.
    pub records: Vec<SweepRecord>,
    /// How many points were taken from the file instead of recomputed.
    pub resumed: usize,
}

/// The points one run evaluates.
#[derive(Debug, Clone)]
pub struct SweepPlan<'a> {
    /// All points of the sweep.
    pub space: &'a SweepSpace,
    /// The global indices this run covers (ascending).
    pub indices: Vec<usize>,
    /// The inputs' hash, stored in every record; records of other hashes are never resumed.
    pub config_hash: String,
    /// Refuse a file holding records of another config or of points outside `indices` (shard
    /// files, which must merge cleanly) instead of ignoring those records.
    pub exclusive: bool,
}

impl<'a> SweepPlan<'a> {
    /// Every point of `space`.
    pub fn all(space: &'a SweepSpace, config_hash: String) -> Self {
        Self {
            space,
            indices: (0..space.len()).collect(),
            config_hash,
            exclusive: false,
        }
    }
}

/// Where a run happens: the host and the CPU features of the kernels.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Provenance {
    /// Host name (`/proc/sys/kernel/hostname`, else `$HOSTNAME`, else `unknown`).
    pub host: String,
    /// [`phs_sim::cpu::kernel_features`].
    pub cpu: String,
}

impl Provenance {
    /// This machine.
    pub fn detect() -> Self {
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .ok()
            .map(|h| h.trim().to_string())
            .filter(|h| !h.is_empty())
            .or_else(|| std::env::var("HOSTNAME").ok())
            .unwrap_or_else(|| "unknown".into());
        Self {
            host,
            cpu: phs_sim::cpu::kernel_features(),
        }
    }
}

/// Reads the finished points of a JSON-lines file that belong to this sweep (same parameter, same
/// value at the same index). A trailing partial line (an interrupted write) is dropped and the
/// file is truncated to its last complete line so that appending continues cleanly.
pub fn read_finished(
    jsonl: &Path,
    param: &str,
    values: &[f64],
) -> Result<BTreeMap<usize, SweepRecord>, PipelineError> {
    let space = SweepSpace::single(param, values)?;
    let hash = config_hash("", "", &space);
    read_finished_plan(jsonl, &SweepPlan::all(&space, hash))
}

/// The finished points of `plan` in `jsonl` (see [`read_finished`]). A record matches when its
/// index is in the plan, its identity is that point's (records without one: same parameter and
/// value) and its config hash (when it has one) is the plan's.
pub fn read_finished_plan(
    jsonl: &Path,
    plan: &SweepPlan,
) -> Result<BTreeMap<usize, SweepRecord>, PipelineError> {
    if !jsonl.exists() {
        return Ok(BTreeMap::new());
    }
    let bytes = std::fs::read(jsonl).map_err(|e| PipelineError::io("read", jsonl, e))?;
    let complete = complete_len(&bytes);
    if complete < bytes.len() {
        let f = OpenOptions::new()
            .write(true)
            .open(jsonl)
            .map_err(|e| PipelineError::io("open", jsonl, e))?;
        f.set_len(complete as u64)
            .map_err(|e| PipelineError::io("truncate", jsonl, e))?;
    }
    plan_records(jsonl, &bytes[..complete], plan)
}

/// The finished points of `plan` in `jsonl` without writing to it: a torn last line (a line
/// being written by another process) is ignored, not truncated. For files other processes may
/// be appending to.
pub fn read_plan_records(
    jsonl: &Path,
    plan: &SweepPlan,
) -> Result<BTreeMap<usize, SweepRecord>, PipelineError> {
    if !jsonl.exists() {
        return Ok(BTreeMap::new());
    }
    let bytes = std::fs::read(jsonl).map_err(|e| PipelineError::io("read", jsonl, e))?;
    plan_records(jsonl, &bytes[..complete_len(&bytes)], plan)
}

/// The records of `plan` among the complete lines `bytes` of `jsonl`.
fn plan_records(
    jsonl: &Path,
    bytes: &[u8],
    plan: &SweepPlan,
) -> Result<BTreeMap<usize, SweepRecord>, PipelineError> {
    let mut done = BTreeMap::new();
    let share: std::collections::BTreeSet<usize> = plan.indices.iter().copied().collect();
    for (n, line) in bytes.lines().enumerate() {
        let line = line.map_err(|e| PipelineError::file(jsonl, e))?;
        if line.trim().is_empty() {
            continue;
        }
        let Ok(rec) = serde_json::from_str::<SweepRecord>(&line) else {
            continue;
        };
        let same_config = rec
            .config_hash
            .as_ref()
            .is_none_or(|h| *h == plan.config_hash);
        let matches = share.contains(&rec.index) && same_config && same_point(plan.space, &rec);
        if !matches && plan.exclusive {
            return Err(invalid(foreign_record(jsonl, n + 1, &rec, plan)));
        }
        if matches {
            done.insert(rec.index, rec);
        }
    }
    Ok(done)
}

/// Length of the complete lines of a JSON-lines file (a torn last line excluded).
pub fn complete_len(bytes: &[u8]) -> usize {
    match bytes.iter().rposition(|&b| b == b'\n') {
        Some(p) => p + 1,
        None => 0,
    }
}

fn same_point(space: &SweepSpace, rec: &SweepRecord) -> bool {
    if rec.point.is_empty() {
        space.params.len() == 1
            && rec.param == space.params[0]
            && space
                .point(rec.index)
                .is_some_and(|p| p[0].to_bits() == rec.value.to_bits())
    } else {
        space.is_point(rec.index, &rec.point)
    }
}

fn foreign_record(jsonl: &Path, line: usize, rec: &SweepRecord, plan: &SweepPlan) -> String {
    let why = match &rec.config_hash {
        Some(h) if *h != plan.config_hash => format!(
            "was computed from another config (hash {h}; this run: {})",
            plan.config_hash
        ),
        _ if !plan.indices.contains(&rec.index) => {
            format!("is point {}, which is not in this run's share", rec.index)
        }
        _ => format!(
            "is not point {} of this sweep ({})",
            rec.index,
            plan.space.describe(rec.index)
        ),
    };
    format!(
        "{}:{line}: this record {why}; remove the file (or use another --out) to start this \
         share afresh",
        jsonl.display()
    )
}

/// Runs the points not yet in `jsonl` on a pool of `jobs` threads. `eval(index, value)` computes
/// one point; `progress(done, total)` is called after every finished point.
pub fn run_sweep<F>(
    param: &str,
    values: &[f64],
    jobs: usize,
    jsonl: &Path,
    eval: F,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<SweepOutcome, PipelineError>
where
    F: Fn(usize, f64) -> Result<PointResult, PipelineError> + Sync,
{
    if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(invalid(format!(
            "value {i} of the sweep is not finite: {v}"
        )));
    }
    let space = SweepSpace::single(param, values)?;
    let hash = config_hash("", "", &space);
    run_plan(
        &SweepPlan::all(&space, hash),
        jobs,
        jsonl,
        |i, p| eval(i, p[0]),
        &|done, total, _| progress(done, total),
    )
}

/// The space of points given one by one (a tune's, whose rounds add points): the parameters
/// `params`, one finite value each per point, in the order the points were proposed. Under the
/// same key, a store's records of the points so far are resumed by [`run_plan`].
pub fn points_space(params: &[String], points: &[Vec<f64>]) -> Result<SweepSpace, PipelineError> {
    Ok(SweepSpace::from_points(params.to_vec(), points.to_vec())?)
}

/// Runs the points of `plan` not yet in `jsonl` on a pool of `jobs` threads. `eval(index,
/// point)` computes one point (one value per parameter of the space); `progress(done, total,
/// record)` is called once before the first new point (with `None`, `done` counting the resumed
/// points) and after every newly finished point of the plan, with its record.
pub fn run_plan<F>(
    plan: &SweepPlan,
    jobs: usize,
    jsonl: &Path,
    eval: F,
    progress: &(dyn Fn(usize, usize, Option<&SweepRecord>) + Sync),
) -> Result<SweepOutcome, PipelineError>
where
    F: Fn(usize, &[f64]) -> Result<PointResult, PipelineError> + Sync,
{
    if jobs == 0 {
        return Err(invalid("--jobs must be at least 1"));
    }
    let file = open_locked(jsonl)?;
    let finished = read_finished_plan(jsonl, plan)?;
    let resumed = finished.len();
    let todo: Vec<usize> = plan
        .indices
        .iter()
        .copied()
        .filter(|i| !finished.contains_key(i))
        .collect();
    let sink = Mutex::new(file);
    let counter = Mutex::new(resumed);
    let total = plan.indices.len();
    let here = Provenance::detect();
    progress(resumed, total, None);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| invalid(format!("cannot build a pool of {jobs} threads: {e}")))?;
    let new: Vec<Result<SweepRecord, PipelineError>> = pool.install(|| {
        todo.par_iter()
            .map(|&index| {
                let rec = evaluate(plan, index, &here, &eval);
                append_record(&sink, jsonl, &rec)?;
                let mut c = counter.lock().unwrap_or_else(|p| p.into_inner());
                *c += 1;
                progress(*c, total, Some(&rec));
                Ok(rec)
            })
            .collect()
    });
    let mut records: Vec<SweepRecord> = finished.into_values().collect();
    for r in new {
        records.push(r?);
    }
    records.sort_by_key(|r| r.index);
    Ok(SweepOutcome { records, resumed })
}

/// Runs the points of `plan` not yet in `jsonl` on a pool of `jobs` threads, each point the
/// scenario of `base` at the point's parameters ([`StudyBase::point`]); `progress(done, total,
/// record)` as for [`run_plan`].
pub fn run(
    base: &StudyBase,
    plan: &SweepPlan,
    jobs: usize,
    jsonl: &Path,
    progress: &(dyn Fn(usize, usize, Option<&SweepRecord>) + Sync),
) -> Result<SweepOutcome, PipelineError> {
    let space = plan.space;
    run_plan(
        plan,
        jobs,
        jsonl,
        |i, _| base.point(&space.identity(i)),
        progress,
    )
}

/// Opens `jsonl` for appending (creating its directory) and takes an exclusive lock on it.
fn open_locked(jsonl: &Path) -> Result<File, PipelineError> {
    if let Some(dir) = jsonl.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir)
                .map_err(|e| PipelineError::io("create directory", dir, e))?;
        }
    }
    let file = OpenOptions::new()
        .create(true)
        .append(true)
        .open(jsonl)
        .map_err(|e| PipelineError::io("open", jsonl, e))?;
    match lock_exclusive(&file) {
        Err(true) => Err(invalid(format!(
            "{} is being written by another process (another run of the same sweep or shard?)",
            jsonl.display()
        ))),
        _ => Ok(file),
    }
}

/// A non-blocking exclusive `flock` on `file`, held until it is closed. `Err(true)`: another
/// process holds it; `Err(false)`: the file system has no locks (the run goes on unlocked).
#[cfg(unix)]
fn lock_exclusive(file: &File) -> Result<(), bool> {
    use std::os::unix::io::AsRawFd;
    // SAFETY: flock on a file descriptor owned by `file`, which outlives the call.
    let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    if rc == 0 {
        return Ok(());
    }
    Err(std::io::Error::last_os_error().raw_os_error() == Some(libc::EWOULDBLOCK))
}

#[cfg(not(unix))]
fn lock_exclusive(_: &File) -> Result<(), bool> {
    Ok(())
}

/// Evaluates point `index`, catching a panic as a failure.
fn evaluate<F>(plan: &SweepPlan, index: usize, here: &Provenance, eval: &F) -> SweepRecord
where
    F: Fn(usize, &[f64]) -> Result<PointResult, PipelineError> + Sync,
{
    let point = plan.space.point(index).unwrap_or_default();
    let t0 = Instant::now();
    let outcome = catch_unwind(AssertUnwindSafe(|| eval(index, &point)))
        .unwrap_or_else(|p| Err(invalid(format!("panicked: {}", panic_message(&p)))));
    let (result, error) = match outcome {
        Ok(v) => (Some(v), None),
        Err(e) => (None, Some(e.to_string())),
    };
    SweepRecord {
        index,
        param: plan.space.params[0].clone(),
        value: point.first().copied().unwrap_or(f64::NAN),
        result,
        error,
        seconds: t0.elapsed().as_secs_f64(),
        point: plan.space.identity(index),
        config_hash: Some(plan.config_hash.clone()),
        host: Some(here.host.clone()),
        cpu: Some(here.cpu.clone()),
    }
}

/// Appends one record as a single write of a whole line, then syncs it to disk.
fn append_record(sink: &Mutex<File>, jsonl: &Path, rec: &SweepRecord) -> Result<(), PipelineError> {
    let mut line = serde_json::to_string(rec)
        .map_err(|e| invalid(format!("cannot serialize point {}: {e}", rec.index)))?;
    line.push('\n');
    let mut f = sink.lock().unwrap_or_else(|p| p.into_inner());
    f.write_all(line.as_bytes())
        .and_then(|_| f.sync_data())
        .map_err(|e| PipelineError::io("append to", jsonl, e))
}

fn panic_message(p: &Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".into()
    }
}

/// Parses `v1,v2,…` (the `--values` argument).
pub fn parse_values(s: &str) -> Result<Vec<f64>, PipelineError> {
    let vals: Result<Vec<f64>, PipelineError> = s
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| {
            t.parse::<f64>()
                .map_err(|e| invalid(format!("`{t}` is not a number ({e})")))
                .and_then(|v| {
                    if v.is_finite() {
                        Ok(v)
                    } else {
                        Err(invalid(format!("`{t}` is not a finite number")))
                    }
                })
        })
        .collect();
    let vals = vals?;
    if vals.is_empty() {
        return Err(invalid("no values given (expected v1,v2,…)"));
    }
    Ok(vals)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    fn f(i: usize, v: f64) -> Result<PointResult, PipelineError> {
        if v < 0.0 {
            return Err(invalid(format!("negative value at {i}")));
        }
        // A point whose result depends only on its value (a few Newton steps for √v).
        let mut x = 1.0f64.max(v);
        for _ in 0..60 {
            x = 0.5 * (x + v / x);
        }
        Ok(PointResult {
            s: vec![x],
            ..PointResult::default()
        })
    }

    #[test]
    fn resumes_records_failures_and_is_job_count_independent() {
        let dir = std::env::temp_dir().join(format!("phs-sweep-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let values = [1.0, 4.0, -1.0, 9.0, 16.0, 25.0];
        let p1 = dir.join("one.jsonl");
        let p2 = dir.join("two.jsonl");
        let _ = std::fs::remove_file(&p1);
        let _ = std::fs::remove_file(&p2);
        let a = run_sweep("x", &values, 1, &p1, f, &|_, _| {}).unwrap();
        let b = run_sweep("x", &values, 2, &p2, f, &|_, _| {}).unwrap();
        let strip = |r: &[SweepRecord]| -> Vec<_> {
            r.iter()
                .map(|r| (r.index, r.value, r.result.clone(), r.error.clone()))
                .collect()
        };
        assert_eq!(strip(&a.records), strip(&b.records));
        assert!(a.records[2].error.as_deref().unwrap().contains("negative"));
        assert_eq!(a.records[3].result.as_ref().unwrap().s, [3.0]);

        // Simulate a kill: keep three lines and a half-written fourth.
        let text = std::fs::read_to_string(&p1).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let partial = format!(
            "{}\n{}\n{}\n{}",
            lines[0],
            lines[1],
            lines[2],
            &lines[3][..10]
        );
        std::fs::write(&p1, partial).unwrap();
        let calls = AtomicUsize::new(0);
        let c = run_sweep(
            "x",
            &values,
            2,
            &p1,
            |i, v| {
                calls.fetch_add(1, Ordering::SeqCst);
                f(i, v)
            },
            &|_, _| {},
        )
        .unwrap();
        assert_eq!(c.resumed, 3);
        assert_eq!(calls.load(Ordering::SeqCst), 3);
        assert_eq!(strip(&c.records), strip(&a.records));
        let n_lines = std::fs::read_to_string(&p1).unwrap().lines().count();
        assert_eq!(n_lines, 6);
        // A different parameter or value list does not reuse the points.
        let d = run_sweep("y", &values, 1, &p1, f, &|_, _| {}).unwrap();
        assert_eq!(d.resumed, 0);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn panicking_point_is_recorded() {
        let dir = std::env::temp_dir().join(format!("phs-sweep-panic-{}", std::process::id()));
        let p = dir.join("s.jsonl");
        let out = run_sweep(
            "x",
            &[1.0, 2.0],
            2,
            &p,
            |i, _| {
                if i == 1 {
                    panic!("boom")
                } else {
                    Ok(PointResult::default())
                }
            },
            &|_, _| {},
        )
        .unwrap();
        assert!(out.records[1].error.as_deref().unwrap().contains("boom"));
        assert!(out.records[0].ok());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_file_being_written_is_refused() {
        let dir = std::env::temp_dir().join(format!("phs-sweep-lock-{}", std::process::id()));
        let p = dir.join("s.jsonl");
        let held = open_locked(&p).unwrap();
        let e = run_sweep("x", &[1.0], 1, &p, f, &|_, _| {})
            .unwrap_err()
            .to_string();
        assert!(e.contains("being written by another process"), "{e}");
        drop(held);
        assert!(run_sweep("x", &[1.0], 1, &p, f, &|_, _| {}).is_ok());
        std::fs::remove_dir_all(&dir).ok();
    }

    /// Non-finite numbers are stored as `null` and resumed as NaN: the point is not run again.
    #[test]
    fn non_finite_numbers_are_resumed() {
        use crate::metrics::MetricValue;
        let dir = std::env::temp_dir().join(format!("phs-sweep-nan-{}", std::process::id()));
        let p = dir.join("s.jsonl");
        let nan_point = |_: usize, _: &[f64]| -> Result<PointResult, PipelineError> {
            let mut r = PointResult {
                t: vec![0.0, 1.0],
                s: vec![1.0, f64::NAN],
                ..PointResult::default()
            };
            r.design.insert("margin".into(), f64::INFINITY);
            r.metrics
                .insert("iae".into(), MetricValue::Number(f64::NEG_INFINITY));
            Ok(r)
        };
        let space = SweepSpace::single("x", &[1.0]).unwrap();
        let plan = SweepPlan::all(&space, "k".into());
        run_plan(&plan, 1, &p, nan_point, &|_, _, _| {}).unwrap();
        assert!(std::fs::read_to_string(&p).unwrap().contains("null"));
        let calls = AtomicUsize::new(0);
        let again = run_plan(
            &plan,
            1,
            &p,
            |i, v| {
                calls.fetch_add(1, Ordering::SeqCst);
                nan_point(i, v)
            },
            &|_, _, _| {},
        )
        .unwrap();
        assert_eq!((again.resumed, calls.into_inner()), (1, 0));
        let r = again.records[0].result.as_ref().unwrap();
        assert!(r.s[1].is_nan() && r.design["margin"].is_nan());
        assert!(r.metrics["iae"].as_f64().unwrap().is_nan());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn parses_value_lists() {
        assert_eq!(parse_values("1e-3, 2,3").unwrap(), vec![1e-3, 2.0, 3.0]);
        assert!(parse_values("1,x").unwrap_err().to_string().contains("`x`"));
        assert!(parse_values("").is_err());
    }
}
