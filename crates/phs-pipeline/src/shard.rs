//! Sweeps split across machines: shard `K/N` evaluates the points whose global index `i` has
//! `i mod N = K` (round robin, so that points whose cost grows along a parameter spread evenly)
//! into its own `STEM.shard-K-of-N.jsonl`, next to a manifest `STEM.shard-K-of-N.json`
//! describing the whole sweep. [`merge_dir`] collects the shards of a directory and checks that
//! every point is present exactly once and that every record and manifest has the same config
//! hash, naming the points that are missing or duplicated and the files that disagree.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{invalid, PipelineError, ShardError};
use crate::grid::{describe_point, SweepSpace};
use crate::quote::{capped, shown};
use crate::sweep::{complete_len, SweepRecord};

/// One share of a sweep: `k` of `n` (0-based `k`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard (0 ≤ k < n).
    pub k: usize,
    /// Number of shards.
    pub n: usize,
}

impl Shard {
    /// The whole sweep as a single shard.
    pub const ALL: Shard = Shard { k: 0, n: 1 };

    /// Parses `K/N`.
    pub fn parse(spec: &str) -> Result<Self, ShardError> {
        let bad = |reason: &str| ShardError::Spec {
            spec: spec.to_string(),
            reason: reason.to_string(),
        };
        let (k, n) = spec
            .split_once('/')
            .ok_or_else(|| bad("expected K/N, e.g. 0/4 (K from 0 to N−1)"))?;
        let k: usize = k
            .trim()
            .parse()
            .map_err(|_| bad("K is not a whole number"))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| bad("N is not a whole number"))?;
        Self::new(k, n).map_err(|reason| bad(&reason.to_string()))
    }

    /// Shard `k` of `n`, checked.
    pub fn new(k: usize, n: usize) -> Result<Self, PipelineError> {
        if n == 0 {
            return Err(invalid("N must be at least 1"));
        }
        if k >= n {
            return Err(invalid(format!(
                "K = {k} is not below N = {n} (K counts from 0)"
            )));
        }
        Ok(Self { k, n })
    }

    /// The shard of a Slurm job array task, from `SLURM_ARRAY_TASK_ID` and
    /// `SLURM_ARRAY_TASK_COUNT` (`K = (ID − MIN) / STEP` with `SLURM_ARRAY_TASK_MIN` and
    /// `SLURM_ARRAY_TASK_STEP`, so `--array=1-8` and `--array=0-14:2` work too). `None` when
    /// the variables are not set. `var` looks a variable up (`std::env::var(..).ok()`).
    pub fn from_slurm(var: impl Fn(&str) -> Option<String>) -> Option<Result<Self, ShardError>> {
        let id = var("SLURM_ARRAY_TASK_ID")?;
        let count = var("SLURM_ARRAY_TASK_COUNT")?;
        let spec = format!("SLURM_ARRAY_TASK_ID={id}, SLURM_ARRAY_TASK_COUNT={count}");
        let num = |name: &str, default: usize| -> Result<usize, ShardError> {
            match var(name) {
                None => Ok(default),
                Some(v) => v.trim().parse().map_err(|_| ShardError::Spec {
                    spec: spec.clone(),
                    reason: format!("{name}={v} is not a whole number"),
                }),
            }
        };
        Some((|| {
            let id = num("SLURM_ARRAY_TASK_ID", 0)?;
            let n = num("SLURM_ARRAY_TASK_COUNT", 0)?;
            let min = num("SLURM_ARRAY_TASK_MIN", 0)?;
            let step = num("SLURM_ARRAY_TASK_STEP", 1)?.max(1);
            let off = id.checked_sub(min).ok_or_else(|| ShardError::Spec {
                spec: spec.clone(),
                reason: "the task id is below SLURM_ARRAY_TASK_MIN".into(),
            })?;
            Self::new(off / step, n).map_err(|reason| ShardError::Spec {
                spec: spec.clone(),
                reason: reason.to_string(),
            })
        })())
    }

    /// The global indices of this shard among `len` points.
    pub fn indices(&self, len: usize) -> Vec<usize> {
        (self.k..len).step_by(self.n).collect()
    }

    /// `shard-K-of-N`.
    pub fn tag(&self) -> String {
        format!("shard-{}-of-{}", self.k, self.n)
    }
}

/// Everything needed to merge and report a sweep without its config, written by every shard.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardManifest {
    /// The sweep's slug: output files are `sweep_SLUG.*`.
    pub slug: String,
    /// Config name.
    pub config_name: String,
    /// The config hash ([`crate::grid::config_hash`]).
    pub config_hash: String,
    /// The scenario of every point.
    pub scenario: String,
    /// The parameter label of plots.
    pub label: String,
    /// The settling signal.
    pub signal: String,
    /// All points of the sweep.
    pub space: SweepSpace,
    /// This shard (`k`).
    pub shard_k: usize,
    /// Number of shards (`n`).
    pub shard_n: usize,
}

impl ShardManifest {
    /// `sweep_SLUG`, the stem of the sweep's files.
    pub fn stem(&self) -> String {
        format!("sweep_{}", self.slug)
    }

    /// The shard's records file, relative to the manifest's directory.
    pub fn jsonl_name(&self) -> String {
        format!(
            "{}.shard-{}-of-{}.jsonl",
            self.stem(),
            self.shard_k,
            self.shard_n
        )
    }

    /// The manifest's file name.
    pub fn file_name(&self) -> String {
        format!(
            "{}.shard-{}-of-{}.json",
            self.stem(),
            self.shard_k,
            self.shard_n
        )
    }

    /// The manifest with the per-shard fields cleared (equal for all shards of one sweep).
    fn common(&self) -> ShardManifest {
        ShardManifest {
            shard_k: 0,
            shard_n: 0,
            ..self.clone()
        }
    }
}

/// The merged sweep: the manifest (per-shard fields cleared) and every record, by index.
#[derive(Debug, Clone)]
pub struct Merged {
    /// The sweep's description.
    pub manifest: ShardManifest,
    /// One record per point, sorted by index.
    pub records: Vec<SweepRecord>,
    /// The shard files read.
    pub files: Vec<PathBuf>,
}

/// At most this many points are named in a message.
const NAMED: usize = 20;

/// Reads the shards of `dir` (of the sweep `slug` when given) and checks them.
pub fn merge_dir(dir: &Path, slug: Option<&str>) -> Result<Merged, ShardError> {
    let manifests = read_manifests(dir, slug)?;
    let first = &manifests[0].1;
    check_same_config(&manifests)?;
    let mut by_index: BTreeMap<usize, Vec<(String, SweepRecord)>> = BTreeMap::new();
    let mut mixed = Vec::new();
    let mut torn = Vec::new();
    let mut files = Vec::new();
    for (_, m) in &manifests {
        let file = dir.join(m.jsonl_name());
        let (records, torn_line) = read_records(&file)?;
        if let Some(line) = torn_line {
            torn.push(format!(
                "  {}:{line}: an incomplete last record (a shard still running, or killed)",
                file.display()
            ));
        }
        for (line, rec) in records {
            let at = format!("{}:{line}", file.display());
            match foreign(first, m, &rec) {
                Some(why) => mixed.push(format!("  {at}: {why}")),
                None => by_index.entry(rec.index).or_default().push((at, rec)),
            }
        }
        files.push(file);
    }
    if !mixed.is_empty() {
        return Err(ShardError::MixedConfigs(limit(mixed)));
    }
    let records = check_complete(&first.space, by_index, &torn)?;
    Ok(Merged {
        manifest: first.common(),
        records,
        files,
    })
}

/// Why `rec`, read from the records file of shard manifest `m`, is not a record of the sweep
/// `first` describes: another config hash, a point that is not its index's, an index outside
/// the shard, a `param`/`value` that disagree with the point, no outcome or two.
fn foreign(first: &ShardManifest, m: &ShardManifest, rec: &SweepRecord) -> Option<String> {
    let space = &first.space;
    if rec.config_hash.as_deref() != Some(first.config_hash.as_str()) {
        return Some(format!(
            "point {} has config hash {} (the manifests: {})",
            rec.index,
            rec.config_hash.as_deref().map_or("(none)".into(), shown),
            first.config_hash
        ));
    }
    if rec.index >= space.len() {
        return Some(format!(
            "record {} is past the last point of the sweep ({} points)",
            rec.index,
            space.len()
        ));
    }
    if !space.is_point(rec.index, &rec.point) {
        return Some(format!(
            "record {} ({}) is not point {} of the sweep ({})",
            rec.index,
            shown(&describe_point(&rec.point)),
            rec.index,
            space.describe(rec.index)
        ));
    }
    let v0 = space.point(rec.index).and_then(|p| p.first().copied());
    if rec.param != space.params[0] || v0.map(f64::to_bits) != Some(rec.value.to_bits()) {
        return Some(format!(
            "record {} says {} = {}, but its point is {}",
            rec.index,
            shown(&rec.param),
            crate::matexpr::fmt_num(rec.value),
            space.describe(rec.index)
        ));
    }
    if m.shard_n > 0 && rec.index % m.shard_n != m.shard_k {
        return Some(format!(
            "point {} does not belong to shard {}/{} (its points have index mod {} = {})",
            rec.index, m.shard_k, m.shard_n, m.shard_n, m.shard_k
        ));
    }
    match (&rec.result, &rec.error) {
        (None, None) => Some(format!(
            "record {} has neither a result nor an error (truncated?)",
            rec.index
        )),
        (Some(_), Some(_)) => Some(format!(
            "record {} has both a result and an error",
            rec.index
        )),
        _ => None,
    }
}

/// The manifests of `dir` (sorted by file name), of one sweep.
fn read_manifests(
    dir: &Path,
    slug: Option<&str>,
) -> Result<Vec<(PathBuf, ShardManifest)>, ShardError> {
    let entries = std::fs::read_dir(dir)
        .map_err(|e| ShardError::Io(format!("cannot read directory {}: {e}", dir.display())))?;
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| is_manifest_name(p))
        .collect();
    paths.sort();
    let mut out = Vec::new();
    for p in paths {
        let text = std::fs::read_to_string(&p)
            .map_err(|e| ShardError::Io(format!("cannot read {}: {e}", p.display())))?;
        let m: ShardManifest = serde_json::from_str(&text).map_err(|e| {
            ShardError::Io(format!(
                "{}: not a shard manifest: {}",
                p.display(),
                shown(&e.to_string())
            ))
        })?;
        check_manifest_name(&p, &m)?;
        if slug.is_none_or(|s| s == m.slug || s == m.stem()) {
            out.push((p, m));
        }
    }
    let what = slug.map(|s| format!("of `{s}`")).unwrap_or_default();
    if out.is_empty() {
        return Err(ShardError::NoShards {
            dir: dir.to_path_buf(),
            what,
        });
    }
    let stems: std::collections::BTreeSet<&str> =
        out.iter().map(|(_, m)| m.slug.as_str()).collect();
    if stems.len() > 1 {
        return Err(ShardError::SeveralSweeps {
            dir: dir.to_path_buf(),
            stems: stems.into_iter().collect::<Vec<_>>().join(", "),
        });
    }
    Ok(out)
}

/// A manifest describes the shard its file is named after (`K < N`), so that no records file is
/// read twice or under another shard's name.
fn check_manifest_name(p: &Path, m: &ShardManifest) -> Result<(), ShardError> {
    let name = p.file_name().and_then(|n| n.to_str()).unwrap_or_default();
    if let Some(why) = crate::names::name_problem(&m.config_name) {
        return Err(ShardError::Io(format!(
            "{}: config_name `{}` {why}",
            p.display(),
            shown(&m.config_name)
        )));
    }
    if m.shard_n == 0 || m.shard_k >= m.shard_n || name != m.file_name() {
        return Err(ShardError::Io(format!(
            "{}: the manifest describes shard {}/{} of `{}` (file {}), not this file",
            p.display(),
            m.shard_k,
            m.shard_n,
            shown(&m.slug),
            shown(&m.file_name())
        )));
    }
    Ok(())
}

/// `….shard-K-of-N.json`.
fn is_manifest_name(p: &Path) -> bool {
    let Some(name) = p.file_name().and_then(|n| n.to_str()) else {
        return false;
    };
    let Some(base) = name.strip_suffix(".json") else {
        return false;
    };
    let Some((_, tag)) = base.rsplit_once(".shard-") else {
        return false;
    };
    let Some((k, n)) = tag.split_once("-of-") else {
        return false;
    };
    k.parse::<usize>().is_ok() && n.parse::<usize>().is_ok()
}

fn check_same_config(manifests: &[(PathBuf, ShardManifest)]) -> Result<(), ShardError> {
    let (p0, m0) = &manifests[0];
    let differing: Vec<String> = manifests
        .iter()
        .filter(|(_, m)| m.common() != m0.common())
        .map(|(p, m)| {
            format!(
                "  {} (config hash {}) differs from {} (config hash {})",
                p.display(),
                shown(&m.config_hash),
                p0.display(),
                shown(&m0.config_hash)
            )
        })
        .collect();
    if differing.is_empty() {
        Ok(())
    } else {
        Err(ShardError::MixedConfigs(limit(differing)))
    }
}

/// The complete records of a shard file with their 1-based line numbers, and the line of a
/// torn last record (a shard still running or killed mid-write), which is left out.
type Records = (Vec<(usize, SweepRecord)>, Option<usize>);

fn read_records(file: &Path) -> Result<Records, ShardError> {
    let bytes = match std::fs::read(file) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((Vec::new(), None)),
        Err(e) => {
            return Err(ShardError::Io(format!(
                "cannot read {}: {e}",
                file.display()
            )))
        }
    };
    let complete = complete_len(&bytes);
    let mut out = Vec::new();
    let mut lines = 0;
    for (i, line) in bytes[..complete].split(|&b| b == b'\n').enumerate() {
        lines = i;
        let at =
            |what: String| ShardError::Io(capped(&format!("{}:{}: {what}", file.display(), i + 1)));
        let line = std::str::from_utf8(line).map_err(|_| at("not UTF-8 text".into()))?;
        if line.trim().is_empty() {
            continue;
        }
        let rec: SweepRecord = serde_json::from_str(line)
            .map_err(|e| at(format!("not a sweep record: {}", shown(&e.to_string()))))?;
        out.push((i + 1, rec));
    }
    let torn = (complete < bytes.len() && !bytes[complete..].iter().all(u8::is_ascii_whitespace))
        .then_some(lines + 1);
    Ok((out, torn))
}

/// One record per point, or the missing and duplicated points.
fn check_complete(
    space: &SweepSpace,
    mut by_index: BTreeMap<usize, Vec<(String, SweepRecord)>>,
    torn: &[String],
) -> Result<Vec<SweepRecord>, ShardError> {
    let missing: Vec<usize> = (0..space.len())
        .filter(|i| !by_index.contains_key(i))
        .collect();
    let dups: Vec<String> = by_index
        .iter()
        .filter(|(_, v)| v.len() > 1)
        .map(|(i, v)| {
            let at: Vec<&str> = v.iter().map(|(a, _)| a.as_str()).collect();
            format!(
                "  point {i} ({}) appears {} times: {}",
                space.describe(*i),
                v.len(),
                at.join(", ")
            )
        })
        .collect();
    if missing.is_empty() && dups.is_empty() {
        return Ok((0..space.len())
            .filter_map(|i| {
                by_index
                    .remove(&i)
                    .and_then(|mut v| v.pop())
                    .map(|(_, r)| r)
            })
            .collect());
    }
    let mut msg = Vec::new();
    if !missing.is_empty() {
        msg.push(format!(
            "  {} of {} point(s) missing:",
            missing.len(),
            space.len()
        ));
        msg.extend(
            missing
                .iter()
                .take(NAMED)
                .map(|&i| format!("    point {i} ({})", space.describe(i))),
        );
        if missing.len() > NAMED {
            msg.push(format!("    … and {} more", missing.len() - NAMED));
        }
        msg.extend(torn.iter().cloned());
        msg.push(
            "  (rerun the shards that hold them: a rerun resumes and computes only what is missing)"
                .into(),
        );
    }
    msg.extend(dups);
    Err(ShardError::Incomplete(limit(msg)))
}

fn limit(mut lines: Vec<String>) -> String {
    let max = 3 * NAMED;
    if lines.len() > max {
        let more = lines.len() - max;
        lines.truncate(max);
        lines.push(format!("  … and {more} more"));
    }
    lines.join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::config_hash;
    use crate::point::PointResult;
    use crate::sweep::{run_plan, SweepPlan};
    use std::sync::atomic::{AtomicUsize, Ordering};

    fn space() -> SweepSpace {
        let mut g = BTreeMap::new();
        g.insert("a".to_string(), vec![1.0, 2.0, 3.0]);
        g.insert("b".to_string(), vec![10.0, 20.0, 30.0]);
        SweepSpace::grid(&g).unwrap()
    }

    fn eval(_: usize, p: &[f64]) -> Result<PointResult, PipelineError> {
        if p[0] == 2.0 && p[1] == 30.0 {
            return Err(invalid("infeasible"));
        }
        Ok(PointResult {
            s: vec![p[0] * p[1]],
            ..PointResult::default()
        })
    }

    /// Runs shard `k` of `n` of `space` into `dir` with the config text `cfg`.
    fn run_shard(dir: &Path, space: &SweepSpace, cfg: &str, s: Shard, calls: &AtomicUsize) {
        let m = ShardManifest {
            slug: "ab".into(),
            config_name: "t".into(),
            config_hash: config_hash(cfg, "sc", space),
            scenario: "sc".into(),
            label: "a, b".into(),
            signal: "y".into(),
            space: space.clone(),
            shard_k: s.k,
            shard_n: s.n,
        };
        let text = serde_json::to_string(&m).unwrap();
        std::fs::write(dir.join(m.file_name()), text).unwrap();
        let plan = SweepPlan {
            space,
            indices: s.indices(space.len()),
            config_hash: m.config_hash.clone(),
            exclusive: true,
        };
        let f = |i: usize, p: &[f64]| {
            calls.fetch_add(1, Ordering::SeqCst);
            eval(i, p)
        };
        run_plan(&plan, 2, &dir.join(m.jsonl_name()), f, &|_, _, _| {}).unwrap();
    }

    fn tmp(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("phs-shard-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn parses_shards_and_slurm_variables() {
        assert_eq!(Shard::parse("1/4").unwrap(), Shard { k: 1, n: 4 });
        assert!(Shard::parse("4/4")
            .unwrap_err()
            .to_string()
            .contains("not below"));
        assert!(Shard::parse("1").is_err());
        assert!(Shard::parse("0/0").is_err());
        assert_eq!(Shard { k: 1, n: 3 }.indices(8), vec![1, 4, 7]);
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |k: &str| {
                pairs
                    .iter()
                    .find(|(n, _)| *n == k)
                    .map(|(_, v)| v.to_string())
            }
        };
        assert!(Shard::from_slurm(env(&[])).is_none());
        let s = Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]));
        assert_eq!(s.unwrap().unwrap(), Shard { k: 3, n: 4 });
        // --array=1-4 and --array=0-6:2 map to shards 0…3 too.
        let s = Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
        ]));
        assert_eq!(s.unwrap().unwrap(), Shard { k: 3, n: 4 });
        let s = Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "6"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_STEP", "2"),
        ]));
        assert_eq!(s.unwrap().unwrap(), Shard { k: 3, n: 4 });
        let s = Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "x"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]));
        assert!(s.unwrap().is_err());
    }

    #[test]
    fn merges_complete_shards_and_matches_one_run() {
        let dir = tmp("ok");
        let sp = space();
        let calls = AtomicUsize::new(0);
        for k in 0..3 {
            run_shard(&dir, &sp, "cfg", Shard { k, n: 3 }, &calls);
        }
        assert_eq!(calls.load(Ordering::SeqCst), 9);
        let m = merge_dir(&dir, None).unwrap();
        assert_eq!(m.records.len(), 9);
        assert_eq!(m.files.len(), 3);
        let one = run_plan(
            &SweepPlan::all(&sp, config_hash("cfg", "sc", &sp)),
            1,
            &dir.join("one/all.jsonl"),
            eval,
            &|_, _, _| {},
        )
        .unwrap();
        let strip = |r: &[SweepRecord]| -> Vec<_> {
            r.iter()
                .map(|r| {
                    (
                        r.index,
                        r.point.clone(),
                        r.result.clone(),
                        r.error.clone(),
                        r.config_hash.clone(),
                    )
                })
                .collect()
        };
        assert_eq!(strip(&m.records), strip(&one.records));
        assert_eq!(m.records[5].error.as_deref(), Some("infeasible"));
        assert_eq!(
            m.records[7].point,
            vec![("a".into(), 3.0), ("b".into(), 20.0)]
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn killed_shard_rerun_completes_its_share_once() {
        let dir = tmp("kill");
        let sp = space();
        let calls = AtomicUsize::new(0);
        let s = Shard { k: 1, n: 2 };
        run_shard(&dir, &sp, "cfg", s, &calls);
        let file = dir.join("sweep_ab.shard-1-of-2.jsonl");
        // A kill: one complete line and a torn second one.
        let text = std::fs::read_to_string(&file).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 4);
        std::fs::write(&file, format!("{}\n{}", lines[0], &lines[1][..7])).unwrap();
        run_shard(&dir, &sp, "cfg", Shard { k: 0, n: 2 }, &calls);
        // Merge refuses while shard 1 is incomplete, naming the missing points.
        let e = merge_dir(&dir, None).unwrap_err().to_string();
        assert!(e.contains("3 of 9 point(s) missing"), "{e}");
        calls.store(0, Ordering::SeqCst);
        run_shard(&dir, &sp, "cfg", s, &calls);
        assert_eq!(calls.load(Ordering::SeqCst), 3);
        let text = std::fs::read_to_string(&file).unwrap();
        let mut idx: Vec<usize> = text
            .lines()
            .map(|l| serde_json::from_str::<SweepRecord>(l).unwrap().index)
            .collect();
        idx.sort();
        assert_eq!(idx, vec![1, 3, 5, 7]);
        assert_eq!(merge_dir(&dir, Some("ab")).unwrap().records.len(), 9);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn refuses_missing_duplicated_and_mixed_shards() {
        let dir = tmp("bad");
        let sp = space();
        let calls = AtomicUsize::new(0);
        run_shard(&dir, &sp, "cfg", Shard { k: 0, n: 2 }, &calls);
        let e = merge_dir(&dir, None).unwrap_err().to_string();
        assert!(e.contains("4 of 9 point(s) missing"), "{e}");
        assert!(e.contains("point 3 (a = 2, b = 10)"), "{e}");
        // Shard 1 of 2 computed from another config: mixed.
        run_shard(&dir, &sp, "other cfg", Shard { k: 1, n: 2 }, &calls);
        let e = merge_dir(&dir, None).unwrap_err().to_string();
        assert!(
            e.contains("different configs") && e.contains("config hash"),
            "{e}"
        );
        // Rerunning a shard on another config refuses the file instead of mixing it.
        let plan = SweepPlan {
            space: &sp,
            indices: Shard { k: 1, n: 2 }.indices(9),
            config_hash: config_hash("cfg", "sc", &sp),
            exclusive: true,
        };
        let e = run_plan(
            &plan,
            1,
            &dir.join("sweep_ab.shard-1-of-2.jsonl"),
            eval,
            &|_, _, _| {},
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("another config"), "{e}");
        // Replace it with a correct shard, plus one of 3 that overlaps: duplicates.
        std::fs::remove_file(dir.join("sweep_ab.shard-1-of-2.jsonl")).unwrap();
        run_shard(&dir, &sp, "cfg", Shard { k: 1, n: 2 }, &calls);
        assert!(merge_dir(&dir, None).is_ok());
        run_shard(&dir, &sp, "cfg", Shard { k: 2, n: 3 }, &calls);
        let e = merge_dir(&dir, None).unwrap_err().to_string();
        assert!(e.contains("point 2 (a = 1, b = 30) appears 2 times"), "{e}");
        assert!(!e.contains("missing"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
