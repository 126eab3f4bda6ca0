//! Property tests of the two files a sweep reads besides its config: points files (random bytes,
//! random tables of cells) and shard sets (random byte edits of valid records and manifests).
//! Neither may panic; a points file is either read with exactly its rows' finite numbers or
//! refused at `FILE:LINE:`, and a shard set either merges into records that are the sweep's
//! points (index, identity, value, config hash) or is refused naming a file and line or the
//! points that are missing or repeated.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use phs_pipeline::error::GridError;
use phs_pipeline::grid::{config_hash, SweepSpace};
use phs_pipeline::point::PointResult;
use phs_pipeline::shard::{merge_dir, Shard, ShardManifest};
use phs_pipeline::sweep::{run_plan, SweepPlan};
use phs_pipeline::PipelineError;
use proptest::prelude::*;

fn tmp(tag: &str) -> PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "phs-fuzz-{tag}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Reads `bytes` as a points file; checks the outcome against the text.
fn check_points(bytes: &[u8]) -> Result<(), TestCaseError> {
    let dir = tmp("pts");
    let f = dir.join("p.csv");
    std::fs::write(&f, bytes).unwrap();
    let r = catch_unwind(AssertUnwindSafe(|| SweepSpace::from_csv(&f)));
    std::fs::remove_dir_all(&dir).ok();
    let r = r.map_err(|_| TestCaseError::fail("from_csv panicked"))?;
    let lines = bytes.split(|&b| b == b'\n').count();
    match r {
        Ok(s) => {
            let text = std::str::from_utf8(bytes).unwrap();
            let rows: Vec<&str> = text
                .trim_start_matches('\u{FEFF}')
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty() && !l.starts_with('#'))
                .collect();
            prop_assert_eq!(s.len() + 1, rows.len());
            for (i, row) in rows[1..].iter().enumerate() {
                let want: Vec<f64> = row.split(',').map(|c| c.trim().parse().unwrap()).collect();
                let got = s.point(i).unwrap();
                prop_assert!(got.iter().all(|v| v.is_finite()));
                prop_assert_eq!(got, want);
            }
        }
        Err(GridError::PointsFile {
            file,
            line,
            message,
        }) => {
            prop_assert_eq!(file, f);
            prop_assert!(
                line >= 1 && line <= lines.max(1),
                "line {} of {}",
                line,
                lines
            );
            prop_assert!(!message.is_empty() && message.len() < 5000);
            let invisible = message.contains('\u{FEFF}') || message.contains('\0');
            prop_assert!(!invisible, "an invisible character in {:?}", message);
        }
        Err(e) => return Err(TestCaseError::fail(format!("unexpected error {e}"))),
    }
    Ok(())
}

/// A cell: a number, a near-number, or junk.
fn cell() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|v| v.to_string()),
        (-1e3f64..1e3).prop_map(|v| format!("{v:e}")),
        Just(String::new()),
        Just("nan".to_string()),
        Just("1e999".to_string()),
        "[ -~]{0,6}",
        "\\PC{0,4}",
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn random_bytes_as_points_files(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
        check_points(&bytes)?;
    }

    #[test]
    fn random_tables_as_points_files(
        bom in any::<bool>(),
        header in prop::collection::vec("[a-c]{1,2}(\\.[a-c]{1,2})?", 1..5),
        rows in prop::collection::vec(prop::collection::vec(cell(), 0..5), 0..6),
        crlf in any::<bool>(),
    ) {
        let nl = if crlf { "\r\n" } else { "\n" };
        let mut text = String::new();
        if bom {
            text.push('\u{FEFF}');
        }
        text.push_str(&header.join(","));
        for r in &rows {
            text.push_str(nl);
            text.push_str(&r.join(","));
        }
        text.push_str(nl);
        check_points(text.as_bytes())?;
    }
}

/// Files of a shard set: (name, bytes), and the grid they belong to.
type ShardSet = (Vec<(String, Vec<u8>)>, SweepSpace);

/// The files of a valid two-shard set of a 3 × 3 grid (name, bytes), and the grid.
fn shard_set() -> &'static ShardSet {
    static SET: OnceLock<ShardSet> = OnceLock::new();
    SET.get_or_init(|| {
        let dir = tmp("set");
        let g = [
            ("a".to_string(), vec![0.001, 0.01, 0.1]),
            ("b".to_string(), vec![10.0, 20.0, 30.0]),
        ]
        .into_iter()
        .collect();
        let space = SweepSpace::grid(&g).unwrap();
        for k in 0..2 {
            let m = ShardManifest {
                slug: "ab".into(),
                config_name: "t".into(),
                config_hash: config_hash("cfg", "sc", &space),
                scenario: "sc".into(),
                label: "a, b".into(),
                signal: "y".into(),
                space: space.clone(),
                shard_k: k,
                shard_n: 2,
            };
            std::fs::write(dir.join(m.file_name()), serde_json::to_string(&m).unwrap()).unwrap();
            let plan = SweepPlan {
                space: &space,
                indices: Shard { k, n: 2 }.indices(space.len()),
                config_hash: m.config_hash.clone(),
                exclusive: true,
            };
            run_plan(
                &plan,
                1,
                &dir.join(m.jsonl_name()),
                |i, p| {
                    if i == 4 {
                        return Err(PipelineError::invalid("infeasible"));
                    }
                    Ok(PointResult {
                        s: vec![p[0] * p[1]],
                        ..PointResult::default()
                    })
                },
                &|_, _, _| {},
            )
            .unwrap();
        }
        let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| {
                let p = e.unwrap().path();
                let name = p.file_name().unwrap().to_string_lossy().into_owned();
                (name, std::fs::read(&p).unwrap())
            })
            .collect();
        files.sort();
        std::fs::remove_dir_all(&dir).ok();
        (files, space)
    })
}

/// One random edit of one file: replace, insert or delete bytes at a position.
#[derive(Debug, Clone)]
enum Edit {
    Replace(usize, Vec<u8>),
    Insert(usize, Vec<u8>),
    Delete(usize, usize),
}

fn edit() -> impl Strategy<Value = (usize, Edit)> {
    let bytes = prop_oneof![
        prop::collection::vec(any::<u8>(), 1..4),
        prop::collection::vec(
            prop::sample::select(b"0123456789.,:\"{}[]\n e-".to_vec()),
            1..4
        ),
    ];
    (
        0usize..4,
        prop_oneof![
            (any::<usize>(), bytes.clone()).prop_map(|(p, b)| Edit::Replace(p, b)),
            (any::<usize>(), bytes).prop_map(|(p, b)| Edit::Insert(p, b)),
            (any::<usize>(), 1usize..40).prop_map(|(p, n)| Edit::Delete(p, n)),
        ],
    )
}

fn apply(b: &mut Vec<u8>, e: &Edit) {
    let at = |p: usize, len: usize| if len == 0 { 0 } else { p % (len + 1) };
    match e {
        Edit::Replace(p, new) => {
            let i = at(*p, b.len());
            let end = (i + new.len()).min(b.len());
            b.splice(i..end, new.iter().copied());
        }
        Edit::Insert(p, new) => {
            let i = at(*p, b.len());
            b.splice(i..i, new.iter().copied());
        }
        Edit::Delete(p, n) => {
            let i = at(*p, b.len());
            let end = (i + n).min(b.len());
            b.drain(i..end);
        }
    }
}

fn check_merge(dir: &Path, space: &SweepSpace) -> Result<(), TestCaseError> {
    let r = catch_unwind(AssertUnwindSafe(|| merge_dir(dir, None)))
        .map_err(|_| TestCaseError::fail("merge panicked"))?;
    match r {
        Ok(m) => {
            let hash = config_hash("cfg", "sc", space);
            prop_assert_eq!(m.records.len(), space.len());
            prop_assert_eq!(&m.manifest.space, space);
            for (i, rec) in m.records.iter().enumerate() {
                prop_assert_eq!(rec.index, i);
                prop_assert!(space.is_point(i, &rec.point));
                prop_assert_eq!(
                    Some(rec.value.to_bits()),
                    space.point(i).map(|p| p[0].to_bits())
                );
                prop_assert_eq!(rec.config_hash.as_deref(), Some(hash.as_str()));
                prop_assert!(rec.result.is_some() != rec.error.is_some());
            }
        }
        Err(e) => {
            let e = e.to_string();
            let names_a_file = e.contains(&dir.display().to_string());
            let names_points = e.contains("point(s) missing")
                || e.contains("appears")
                || e.contains("no shard files")
                || e.contains("several sweeps");
            prop_assert!(names_a_file || names_points, "{}", e);
            prop_assert!(e.len() < 20_000);
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn edited_shard_sets_merge_correctly_or_are_refused(
        edits in prop::collection::vec(edit(), 1..4),
    ) {
        let (files, space) = shard_set();
        let dir = tmp("merge");
        let mut contents: Vec<(String, Vec<u8>)> = files.clone();
        let n = contents.len();
        for (f, e) in &edits {
            apply(&mut contents[*f % n].1, e);
        }
        for (name, bytes) in &contents {
            std::fs::write(dir.join(name), bytes).unwrap();
        }
        let r = check_merge(&dir, space);
        std::fs::remove_dir_all(&dir).ok();
        r?;
    }
}

#[test]
fn the_unedited_shard_set_merges() {
    let (files, space) = shard_set();
    let dir = tmp("clean");
    for (name, bytes) in files {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
    assert_eq!(merge_dir(&dir, None).unwrap().records.len(), space.len());
    std::fs::remove_dir_all(&dir).ok();
}
