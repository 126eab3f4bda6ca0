//! The sweep engine: points evaluated in parallel on a rayon pool of a chosen size, each
//! finished point appended at once to a JSON-lines file, so an interrupted sweep resumes without
//! recomputing. A failed (or panicking) point is recorded with its error; the others continue.
//!
//! Determinism: each point is evaluated independently with sequential kernels, and the records
//! are returned sorted by index, so the numbers do not depend on the number of jobs.

use std::collections::BTreeMap;
use std::fs::OpenOptions;
use std::io::{BufRead, Write};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// One finished point, as stored on one line of the JSON-lines file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRecord {
    /// Position in the value list.
    pub index: usize,
    /// The swept parameter path.
    pub param: String,
    /// The value (the first coordinate of a point of several parameters).
    pub value: f64,
    /// All coordinates of a point of several parameters (a tune); empty for a sweep.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub point: Vec<f64>,
    /// The result (if the point succeeded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub result: Option<serde_json::Value>,
    /// The error (if it failed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Wall time of the point [s] (not part of the numbers compared across runs).
    pub seconds: f64,
}

impl SweepRecord {
    /// Whether the point succeeded.
    pub fn ok(&self) -> bool {
        self.error.is_none()
    }
}

/// What a sweep run did.
#[derive(Debug, Clone)]
pub struct SweepOutcome {
    /// All records (resumed and new), sorted by index.
    pub records: Vec<SweepRecord>,
    /// How many points were taken from the file instead of recomputed.
    pub resumed: usize,
}

/// Reads the finished points of a JSON-lines file that belong to this sweep (same parameter, same
/// value at the same index). A trailing partial line (an interrupted write) is dropped and the
/// file is truncated to its last complete line so that appending continues cleanly.
pub fn read_finished(
    jsonl: &Path,
    param: &str,
    values: &[f64],
) -> Result<BTreeMap<usize, SweepRecord>, String> {
    read_finished_points(jsonl, param, &as_points(values))
}

fn as_points(values: &[f64]) -> Vec<Vec<f64>> {
    values.iter().map(|&v| vec![v]).collect()
}

/// [`read_finished`] for points of several coordinates (same index, same coordinates bit for bit).
pub fn read_finished_points(
    jsonl: &Path,
    param: &str,
    points: &[Vec<f64>],
) -> Result<BTreeMap<usize, SweepRecord>, String> {
    let mut done = BTreeMap::new();
    if !jsonl.exists() {
        return Ok(done);
    }
    let bytes =
        std::fs::read(jsonl).map_err(|e| format!("cannot read {}: {e}", jsonl.display()))?;
    let complete = match bytes.iter().rposition(|&b| b == b'\n') {
        Some(p) => p + 1,
        None => 0,
    };
    if complete < bytes.len() {
        let f = OpenOptions::new()
            .write(true)
            .open(jsonl)
            .map_err(|e| format!("cannot open {}: {e}", jsonl.display()))?;
        f.set_len(complete as u64)
            .map_err(|e| format!("cannot truncate {}: {e}", jsonl.display()))?;
    }
    for line in bytes[..complete].lines() {
        let line = line.map_err(|e| format!("{}: {e}", jsonl.display()))?;
        if line.trim().is_empty() {
            continue;
        }
        let Ok(rec) = serde_json::from_str::<SweepRecord>(&line) else {
            continue;
        };
        if rec.param == param
            && points
                .get(rec.index)
                .is_some_and(|p| same_bits(&rec.coordinates(), p))
        {
            done.insert(rec.index, rec);
        }
    }
    Ok(done)
}

impl SweepRecord {
    /// The point's coordinates (`[value]` for a sweep).
    pub fn coordinates(&self) -> Vec<f64> {
        if self.point.is_empty() {
            vec![self.value]
        } else {
            self.point.clone()
        }
    }
}

fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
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
) -> Result<SweepOutcome, String>
where
    F: Fn(usize, f64) -> Result<serde_json::Value, String> + Sync,
{
    run_points(
        param,
        &as_points(values),
        jobs,
        jsonl,
        |i, p| eval(i, p[0]),
        &|done, total, _| progress(done, total),
    )
}

/// [`run_sweep`] for points of one or several coordinates (a point of one coordinate is stored
/// exactly as a sweep's value). `progress(done, total, record)` is called once before the first
/// new point (with `None`, `done` counting the resumed points) and after every newly finished
/// point with its record.
pub fn run_points<F>(
    param: &str,
    points: &[Vec<f64>],
    jobs: usize,
    jsonl: &Path,
    eval: F,
    progress: &(dyn Fn(usize, usize, Option<&SweepRecord>) + Sync),
) -> Result<SweepOutcome, String>
where
    F: Fn(usize, &[f64]) -> Result<serde_json::Value, String> + Sync,
{
    if jobs == 0 {
        return Err("--jobs must be at least 1".into());
    }
    if let Some((i, p)) = points
        .iter()
        .enumerate()
        .find(|(_, p)| p.is_empty() || p.iter().any(|v| !v.is_finite()))
    {
        return Err(format!(
            "point {i} of the sweep is empty or not finite: {p:?}"
        ));
    }
    if let Some(dir) = jsonl.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir)
                .map_err(|e| format!("cannot create directory {}: {e}", dir.display()))?;
        }
    }
    let finished = read_finished_points(jsonl, param, points)?;
    let resumed = finished.len();
    let todo: Vec<(usize, &[f64])> = points
        .iter()
        .map(Vec::as_slice)
        .enumerate()
        .filter(|(i, _)| !finished.contains_key(i))
        .collect();
    let file = OpenOptions::new()
        .create(true)
        .append(true)
        .open(jsonl)
        .map_err(|e| format!("cannot open {}: {e}", jsonl.display()))?;
    let sink = Mutex::new(file);
    let counter = Mutex::new(resumed);
    let total = points.len();
    progress(resumed, total, None);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| format!("cannot build a pool of {jobs} threads: {e}"))?;
    let new: Vec<Result<SweepRecord, String>> = pool.install(|| {
        todo.par_iter()
            .map(|&(index, point)| {
                let t0 = Instant::now();
                let outcome = catch_unwind(AssertUnwindSafe(|| eval(index, point)))
                    .unwrap_or_else(|p| Err(format!("panicked: {}", panic_message(&p))));
                let (result, error) = match outcome {
                    Ok(v) => (Some(v), None),
                    Err(e) => (None, Some(e)),
                };
                let rec = SweepRecord {
                    index,
                    param: param.to_string(),
                    value: point[0],
                    point: if point.len() > 1 {
                        point.to_vec()
                    } else {
                        Vec::new()
                    },
                    result,
                    error,
                    seconds: t0.elapsed().as_secs_f64(),
                };
                let mut line = serde_json::to_string(&rec)
                    .map_err(|e| format!("cannot serialize point {index}: {e}"))?;
                line.push('\n');
                {
                    let mut f = sink.lock().unwrap_or_else(|p| p.into_inner());
                    f.write_all(line.as_bytes())
                        .and_then(|_| f.flush())
                        .map_err(|e| format!("cannot append to {}: {e}", jsonl.display()))?;
                }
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
pub fn parse_values(s: &str) -> Result<Vec<f64>, String> {
    let vals: Result<Vec<f64>, String> = s
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| {
            t.parse::<f64>()
                .map_err(|e| format!("`{t}` is not a number ({e})"))
                .and_then(|v| {
                    if v.is_finite() {
                        Ok(v)
                    } else {
                        Err(format!("`{t}` is not a finite number"))
                    }
                })
        })
        .collect();
    let vals = vals?;
    if vals.is_empty() {
        return Err("no values given (expected v1,v2,…)".into());
    }
    Ok(vals)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    fn f(i: usize, v: f64) -> Result<serde_json::Value, String> {
        if v < 0.0 {
            return Err(format!("negative value at {i}"));
        }
        // A point whose result depends only on its value (a few Newton steps for √v).
        let mut x = 1.0f64.max(v);
        for _ in 0..60 {
            x = 0.5 * (x + v / x);
        }
        Ok(serde_json::json!({ "sqrt": x }))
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
        assert_eq!(a.records[3].result.as_ref().unwrap()["sqrt"], 3.0);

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
                    Ok(serde_json::json!(1))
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
    fn parses_value_lists() {
        assert_eq!(parse_values("1e-3, 2,3").unwrap(), vec![1e-3, 2.0, 3.0]);
        assert!(parse_values("1,x").unwrap_err().contains("`x`"));
        assert!(parse_values("").is_err());
    }
}
