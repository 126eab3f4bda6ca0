//! Hostile or careless sweep, tune, points-file and shard inputs: each case is a bad input and
//! the substring its error must contain (and, for files, the `FILE:LINE:` it must start with or
//! name). Sizes that once exhausted the memory (a 7 × 40 grid, a tune over 22 parameters) and a
//! header that once hung (500 000 columns) are among them; each must fail fast, before anything
//! of that size is built.

use std::path::{Path, PathBuf};
use std::time::Instant;

use phs_integration_tests::small;
use phs_pipeline::config::{TuneConfig, TuneParamConfig, TuneScale};
use phs_pipeline::grid::{config_hash, SweepRequest, SweepSpace};
use phs_pipeline::load::parse_config;
use phs_pipeline::loaded::LoadedConfig;
use phs_pipeline::point::PointResult;
use phs_pipeline::setup::Setup;
use phs_pipeline::shard::{merge_dir, Shard, ShardManifest};
use phs_pipeline::sweep::{run_plan, SweepPlan};
use phs_pipeline::tune::{search, TuneSpec};
use phs_pipeline::PipelineError;

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phs-corpus-{tag}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `small.toml` edited: `(from, to)` replaced once, then `extra` appended.
fn edited(replace: Option<(&str, &str)>, extra: &str) -> String {
    let base = small();
    let mut text = base.source.clone();
    if let Some((from, to)) = replace {
        assert!(text.contains(from), "{from}");
        text = text.replacen(from, to, 1);
    }
    text.push('\n');
    text.push_str(extra);
    text
}

/// The first error of a config text: parsing, the sweeps' points, the observers' designs.
fn config_error(text: &str, dir: &Path) -> String {
    let file = dir.join("case.toml");
    std::fs::write(&file, text).unwrap();
    let loaded = match parse_config(text, &file) {
        Ok(l) => l,
        Err(e) => return e.to_string(),
    };
    for name in loaded.config.sweep.keys() {
        if let Err(e) = SweepSpace::of_config(&loaded, name) {
            return e.to_string();
        }
    }
    let setup = match Setup::new(loaded) {
        Ok(s) => s,
        Err(e) => return e.to_string(),
    };
    let opts = phs_lmi::design::DesignOptions::default();
    for name in setup.loaded.config.observer.keys() {
        if let Err(e) = setup.design_observer(name, &opts) {
            return e.to_string();
        }
    }
    "accepted".into()
}

fn grid_of(n: usize, values: usize) -> String {
    let keys = [
        "Dc",
        "feedback.lmi.Delta1",
        "feedback.lmi.Delta2",
        "feedback.lmi.Gamma1",
        "feedback.lmi.Gamma2",
        "simulation.dt",
        "simulation.horizon",
    ];
    let vals: Vec<String> = (0..values).map(|i| format!("{}.0", i + 1)).collect();
    let entries: Vec<String> = (0..n)
        .map(|i| {
            let k = keys
                .get(i)
                .map_or_else(|| format!("p.k{i}"), |k| k.to_string());
            format!("\"{k}\" = [{}]", vals.join(", "))
        })
        .collect();
    format!(
        "[sweep.big]\ngrid = {{ {} }}\nscenario = \"obsf_lmi\"\n",
        entries.join(", ")
    )
}

#[test]
fn config_cases_name_the_key_and_reason() {
    let dir = tmp("config");
    let huge = "x".repeat(10_000_000);
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "grid 7 × 40",
            edited(None, &grid_of(7, 40)),
            "sweep.big.grid: a grid of 7 parameter(s) with 40 × 40 × 40 × 40 × 40 × 40 × 40 values = 163840000000 points, over the limit of 1000000 (set PHS_OBSF_MAX_SWEEP_POINTS",
        ),
        (
            "grid 2 × 1001 × 1000",
            edited(
                None,
                "[sweep.big]\ngrid = { \"a.x\" = [1.0], \"b.y\" = [1.0] }\nscenario = \"obsf_lmi\"\n",
            )
            .replace("[1.0], \"b.y\" = [1.0]", &format!("[{}], \"b.y\" = [{}]", vec!["1.0"; 1001].join(","), vec!["2.0"; 1000].join(","))),
            "with 1001 × 1000 values = 1001000 points, over the limit of 1000000",
        ),
        (
            "grid of 70 parameters",
            edited(None, &grid_of(70, 1)),
            "the sweep's parameters = 70 parameters, over the limit of 64 (set PHS_OBSF_MAX_SWEEP_PARAMS",
        ),
        (
            "grid with an empty axis",
            edited(None, "[sweep.e]\ngrid = { \"Dc\" = [] }\nscenario = \"obsf_lmi\"\n"),
            "sweep.e.grid: `Dc` has no values",
        ),
        (
            "grid and param",
            edited(None, "[sweep.e]\nparam = \"Dc\"\nvalues = [1.0]\ngrid = { \"Dc\" = [1.0] }\nscenario = \"obsf_lmi\"\n"),
            "exactly one of",
        ),
        (
            "range of three numbers",
            edited(None, "[tune.t]\nscenario = \"obsf_lmi\"\nparams = [{ path = \"feedback.lmi.Delta1\", range = [1e-4, 5e-3, 1e-2] }]\n"),
            "`range = [lo, hi]` takes 2 numbers, got 3",
        ),
        (
            "range of one number",
            edited(None, "[tune.t]\nscenario = \"obsf_lmi\"\nparams = [{ path = \"feedback.lmi.Delta1\", range = [1e-4] }]\n"),
            "takes 2 numbers, got 1",
        ),
        (
            "empty range",
            edited(None, "[tune.t]\nscenario = \"obsf_lmi\"\nparams = [{ path = \"feedback.lmi.Delta1\", range = [] }]\n"),
            "takes 2 numbers, got 0",
        ),
        (
            "range with a string",
            edited(None, "[tune.t]\nscenario = \"obsf_lmi\"\nparams = [{ path = \"feedback.lmi.Delta1\", range = [1e-4, \"big\"] }]\n"),
            "expected a number",
        ),
        (
            "range as a string",
            edited(None, "[tune.t]\nscenario = \"obsf_lmi\"\nparams = [{ path = \"feedback.lmi.Delta1\", range = \"1e-4,1e-2\" }]\n"),
            "`range = [lo, hi]`, two numbers",
        ),
        (
            "centering on an LQE observer",
            edited(Some(("method = \"lqe\"", "method = \"lqe\"\ncentering = \"analytic\"")), ""),
            "observer.lqe.centering: not used by method = \"lqe\"",
        ),
        (
            "solver on an LQE observer",
            edited(Some(("method = \"lqe\"", "method = \"lqe\"\nsolver = \"structured\"")), ""),
            "observer.lqe.solver: not used by method = \"lqe\"",
        ),
        (
            "centering with two kinds",
            edited(Some(("method = \"lmi\"", "method = \"lmi\"\ncentering = { feasibility = 1e-6, max_margin = 0.1 }")), ""),
            "observer.lmi.centering: needs exactly one of `max_margin = CAP` or `feasibility = MARGIN` (or the string \"analytic\"); found 2: `feasibility`, `max_margin`",
        ),
        (
            "centering with no kind",
            edited(Some(("method = \"lmi\"", "method = \"lmi\"\ncentering = {}")), ""),
            "needs exactly one of `max_margin = CAP`",
        ),
        (
            "feedback centering with two kinds",
            edited(Some(("Delta1 = 0.01", "Delta1 = 0.01\ncentering = { feasibility = 1e-6, max_margin = 0.1 }")), ""),
            "feedback.lmi.centering: needs exactly one of",
        ),
        (
            "pole with three numbers",
            edited(None, "[observer.pl]\nmethod = \"place\"\npoles = [[-1.0, 2.0, 3.0], -2.0]\n"),
            "a complex pole `[re, im]` takes 2 numbers, got 3",
        ),
        (
            "pole with one number",
            edited(None, "[observer.pl]\nmethod = \"place\"\npoles = [[-1.0], -2.0]\n"),
            "takes 2 numbers, got 1",
        ),
        (
            "pole as a string",
            edited(None, "[observer.pl]\nmethod = \"place\"\npoles = [\"-1\"]\n"),
            "expected a pole: a real number (`-2.0`) or a pair `[re, im]`",
        ),
        (
            "pole as a table",
            edited(None, "[observer.pl]\nmethod = \"place\"\npoles = [{ re = -1.0 }]\n"),
            "expected a pole: a real number",
        ),
        (
            "pole as a flag",
            edited(None, "[observer.pl]\nmethod = \"place\"\npoles = [true]\n"),
            "expected a pole",
        ),
        (
            "a 10 MB string where a number goes",
            edited(Some(("Delta1 = 0.01", &format!("Delta1 = \"{huge}\""))), ""),
            "the expression is longer than 1000000 characters",
        ),
        (
            "an invisible character in a sweep name",
            edited(None, "[sweep.\"a\u{202E}b\"]\nparam = \"Dc\"\nvalues = [1.0]\nscenario = \"obsf_lmi\"\n"),
            "a\\u{202E}b",
        ),
        (
            "a byte-order mark in a tune name",
            edited(None, "[tune.\"\u{FEFF}t\"]\nscenario = \"obsf_lmi\"\nparams = [{ path = \"Dc\", range = [1.0, 2.0] }]\n"),
            "\\u{FEFF}t",
        ),
    ];
    let n = cases.len();
    for (what, text, want) in cases {
        let t0 = Instant::now();
        let e = config_error(&text, &dir);
        assert!(e.contains(want), "{what}: {}", &e[..e.len().min(2000)]);
        assert!(e.len() < 6000, "{what}: a message of {} bytes", e.len());
        assert!(t0.elapsed().as_secs() < 20, "{what}: {:?}", t0.elapsed());
        assert!(
            e.starts_with(&dir.join("case.toml").display().to_string()),
            "{what}: {e}"
        );
    }
    assert!(n >= 23);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_bad_name_is_located_at_its_key_not_at_a_comment_mentioning_it() {
    let dir = tmp("name");
    let text = edited(
        None,
        "# the tune \"fast one\" below searches Delta1\n\n[tune.\"fast one\"]\nscenario = \"obsf_lmi\"\nparams = [{ path = \"Dc\", range = [1.0, 2.0] }]\n",
    );
    let line = text.lines().position(|l| l.starts_with("[tune.")).unwrap() + 1;
    let e = config_error(&text, &dir);
    let file = dir.join("case.toml").display().to_string();
    assert!(e.starts_with(&format!("{file}:{line}:")), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The error of resolving a sweep of the parameter `param` on `small.toml`.
fn param_error(param: &str) -> String {
    let setup = Setup::new(small()).unwrap();
    SweepRequest {
        param: Some(param.into()),
        values: Some(vec![1.0]),
        name: None,
        scenario: Some("obsf_lmi".into()),
    }
    .resolve(&setup)
    .unwrap_err()
    .to_string()
}

#[test]
fn parameter_paths_to_keys_without_numbers_say_what_is_there() {
    let cases = [
        ("observer.lqe.method", "`method` is a string, not a number"),
        ("name", "`name` is a string, not a number"),
        (
            "simulation.settle_signal",
            "`settle_signal` is a string, not a number",
        ),
        (
            "designs.lmi_lmi.observer",
            "`designs` is a table that holds no settable number",
        ),
        ("regress.scenarios", "`scenarios` is a list"),
        ("observer.lqe.Nope", "no key `Nope` here"),
    ];
    let file = small().file.display().to_string();
    for (param, want) in cases {
        let e = param_error(param);
        assert!(e.contains(want) && e.starts_with(&file), "{param}: {e}");
    }
}

/// The error of a points file `text` read as `[sweep.p]` of `small.toml`, resolved.
fn points_error(dir: &Path, text: &[u8]) -> Result<SweepSpace, String> {
    let csv = dir.join("pts.csv");
    std::fs::write(&csv, text).unwrap();
    let mut loaded: LoadedConfig = parse_config(
        &edited(
            None,
            "[sweep.p]\npoints = \"pts.csv\"\nscenario = \"obsf_lmi\"\n",
        ),
        &dir.join("case.toml"),
    )
    .unwrap();
    loaded.base_dir = dir.to_path_buf();
    let setup = Setup::new(loaded).map_err(|e| e.to_string())?;
    SweepRequest {
        name: Some("p".into()),
        ..SweepRequest::default()
    }
    .resolve(&setup)
    .map(|r| r.space)
    .map_err(|e| e.to_string())
}

#[test]
fn points_files_are_refused_with_their_file_and_line() {
    let dir = tmp("points");
    let wide = vec!["feedback.lmi.Delta1"; 500_000].join(",") + "\n0.01\n";
    let long_cell = format!("feedback.lmi.Delta1\n{}\n", "7".repeat(5000) + "x");
    let many_rows = "feedback.lmi.Delta1\n".to_string() + &"0.01\n".repeat(1_000_001);
    let cases: Vec<(&str, Vec<u8>, usize, &str)> = vec![
        (
            "500 000 columns",
            wide.into_bytes(),
            1,
            "the header's columns (one per parameter) = 500000 parameters, over the limit of 64 (set PHS_OBSF_MAX_SWEEP_PARAMS",
        ),
        (
            "a repeated column",
            b"feedback.lmi.Delta1,feedback.lmi.Delta2,feedback.lmi.Delta1\n1,2,3\n".to_vec(),
            1,
            "column 3: parameter `feedback.lmi.Delta1` appears twice in the header",
        ),
        ("an empty column", b"feedback.lmi.Delta1,,x\n1,2,3\n".to_vec(), 1, "column 2 of the header is empty"),
        ("a blank header", b" , \n1,2\n".to_vec(), 1, "column 1 of the header is empty"),
        ("too many values", b"feedback.lmi.Delta1\n0.01,0.02\n".to_vec(), 2, "2 value(s), expected 1"),
        ("too few values", b"feedback.lmi.Delta1,Dc\n0.01\n".to_vec(), 2, "1 value(s), expected 2"),
        ("a word", b"feedback.lmi.Delta1\n0.01\nabc\n".to_vec(), 3, "`abc` (column 1, feedback.lmi.Delta1) is not a number"),
        ("an empty cell", b"feedback.lmi.Delta1,Dc\n0.01,\n".to_vec(), 2, "`` (column 2, Dc) is not a number"),
        ("inf", b"feedback.lmi.Delta1\ninf\n".to_vec(), 2, "`inf` (column 1, feedback.lmi.Delta1) is not finite"),
        ("NaN", b"feedback.lmi.Delta1\nNaN\n".to_vec(), 2, "is not finite"),
        ("1e999", b"feedback.lmi.Delta1\n1e999\n".to_vec(), 2, "`1e999` (column 1, feedback.lmi.Delta1) is not finite"),
        ("two numbers in a cell", b"feedback.lmi.Delta1\n1 2\n".to_vec(), 2, "`1 2` (column 1"),
        ("an empty file", b"".to_vec(), 1, "empty file (expected a header of parameter paths)"),
        ("only comments", b"# nothing\n\n# here\n".to_vec(), 1, "empty file"),
        ("a header only", b"# pts\nfeedback.lmi.Delta1\n".to_vec(), 2, "no points after the header"),
        ("not UTF-8", b"feedback.lmi.Delta1\n0.01\n\xff\xfe\n".to_vec(), 3, "not UTF-8 text"),
        ("a byte-order mark inside", "feedback.lmi.Delta1\n\u{FEFF}0.01\n".as_bytes().to_vec(), 2, "`\\u{FEFF}0.01`"),
        ("a control character", b"feedback.lmi.Delta1\n0.01\x07\n".to_vec(), 2, "`0.01\\u{0007}`"),
        ("a bidi override", "feedback.lmi.Delta1\n0.0\u{202E}1\n".as_bytes().to_vec(), 2, "\\u{202E}"),
        ("a 5 kB cell", long_cell.into_bytes(), 2, "… (4801 more bytes)"),
        ("lines after comments", b"# c\nfeedback.lmi.Delta1\n\n# c\n0.01\nbad\n".to_vec(), 6, "`bad`"),
        ("a million and one rows", many_rows.into_bytes(), 1_000_002, "the rows of the points file = 1000001 points, over the limit of 1000000"),
        ("a header that names no key", b"feedback.lmi.Nope\n0.01\n".to_vec(), 1, "column 1 `feedback.lmi.Nope` (with the first row's value 0.01): no key `Nope` here"),
        ("a header naming a string key", b"feedback.lmi.Delta1,observer.lqe.method\n0.01,1\n".to_vec(), 1, "column 2 `observer.lqe.method` (with the first row's value 1): `method` is a string, not a number"),
        ("a header value the config refuses", b"simulation.horizon\n-1\n".to_vec(), 1, "column 1 `simulation.horizon` (with the first row's value -1)"),
    ];
    let csv = dir.join("pts.csv").display().to_string();
    for (what, text, line, want) in cases {
        let t0 = Instant::now();
        let e = points_error(&dir, &text).unwrap_err();
        assert!(
            e.starts_with(&format!("{csv}:{line}: ")) && e.contains(want),
            "{what}: {}",
            &e[..e.len().min(1000)]
        );
        assert!(e.len() < 6000, "{what}: {} bytes", e.len());
        assert!(t0.elapsed().as_secs() < 20, "{what}: {:?}", t0.elapsed());
    }
    // A missing file is located at the config's key.
    std::fs::remove_file(dir.join("pts.csv")).ok();
    let loaded = parse_config(
        &edited(
            None,
            "[sweep.p]\npoints = \"none.csv\"\nscenario = \"obsf_lmi\"\n",
        ),
        &dir.join("case.toml"),
    )
    .unwrap();
    let e = SweepSpace::of_config(&loaded, "p").unwrap_err().to_string();
    assert!(
        e.contains("sweep.p.points: cannot read the points file"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn points_files_saved_by_spreadsheets_are_read() {
    let dir = tmp("bom");
    // A UTF-8 byte-order mark and CRLF line ends, as spreadsheets save CSV.
    let s = points_error(
        &dir,
        "\u{FEFF}feedback.lmi.Delta1,Dc\r\n0.01,1.0\r\n0.02,2.0\r\n".as_bytes(),
    )
    .unwrap();
    assert_eq!(s.params, vec!["feedback.lmi.Delta1", "Dc"]);
    assert_eq!((s.len(), s.point(1)), (2, Some(vec![0.02, 2.0])));
    std::fs::remove_dir_all(&dir).ok();
}

/// A 3 × 3 grid sweep of the parameters `a`, `b` in two shards with fake results, in `dir`.
fn shards(dir: &Path) -> SweepSpace {
    let g = [
        ("a".to_string(), vec![0.001, 0.01, 0.1]),
        ("b".to_string(), vec![10.0, 20.0, 30.0]),
    ]
    .into_iter()
    .collect();
    let space = SweepSpace::grid(&g).unwrap();
    for k in 0..2 {
        let s = Shard { k, n: 2 };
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
            indices: s.indices(space.len()),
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
    space
}

const S0: &str = "sweep_ab.shard-0-of-2.jsonl";
const S1: &str = "sweep_ab.shard-1-of-2.jsonl";
const M0: &str = "sweep_ab.shard-0-of-2.json";

/// Rewrites line `line` (1-based) of `file` with `edit`.
fn edit_line(dir: &Path, file: &str, line: usize, edit: &dyn Fn(&str) -> String) {
    let p = dir.join(file);
    let text = std::fs::read_to_string(&p).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    lines[line - 1] = edit(&lines[line - 1]);
    std::fs::write(&p, lines.join("\n") + "\n").unwrap();
}

/// Edits the JSON record on line `line` of `file`.
fn edit_record(dir: &Path, file: &str, line: usize, f: &dyn Fn(&mut serde_json::Value)) {
    edit_line(dir, file, line, &|l| {
        let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
        f(&mut v);
        serde_json::to_string(&v).unwrap()
    });
}

type Edit = Box<dyn Fn(&Path)>;

/// A merge case: what, the edit, the `file:line` the error names, the reason it gives.
type MergeCase = (
    &'static str,
    Edit,
    Option<(&'static str, usize)>,
    &'static str,
);

#[test]
fn merge_refuses_edited_truncated_and_foreign_records() {
    let set = |k: &'static str, v: serde_json::Value| -> Box<dyn Fn(&mut serde_json::Value)> {
        Box::new(move |r| r[k] = v.clone())
    };
    let rec = |file: &'static str, line: usize, f: Box<dyn Fn(&mut serde_json::Value)>| -> Edit {
        Box::new(move |d| edit_record(d, file, line, &*f))
    };
    let cases: Vec<MergeCase> = vec![
        (
            "an edited value",
            rec(S0, 1, set("value", serde_json::json!(0.0011))),
            Some((S0, 1)),
            "record 0 says a = 0.0011, but its point is a = 0.001, b = 10",
        ),
        (
            "an edited param",
            rec(S0, 2, set("param", serde_json::json!("b"))),
            Some((S0, 2)),
            "says b = ",
        ),
        (
            "an edited point",
            rec(S1, 1, Box::new(|r| r["point"][1][1] = serde_json::json!(20.5))),
            Some((S1, 1)),
            "record 1 (a = 0.001, b = 20.5) is not point 1 of the sweep (a = 0.001, b = 20)",
        ),
        (
            "an index past the end",
            rec(S0, 1, set("index", serde_json::json!(99))),
            Some((S0, 1)),
            "record 99 is past the last point of the sweep (9 points)",
        ),
        (
            "an index moved to another point",
            rec(S0, 2, set("index", serde_json::json!(3))),
            Some((S0, 2)),
            "record 3 (a = 0.001, b = 30) is not point 3",
        ),
        (
            "an edited config hash",
            rec(S1, 2, set("config_hash", serde_json::json!("0123456789abcdef"))),
            Some((S1, 2)),
            "has config hash 0123456789abcdef",
        ),
        (
            "no config hash",
            rec(S1, 2, Box::new(|r| {
                r.as_object_mut().unwrap().remove("config_hash");
            })),
            Some((S1, 2)),
            "has config hash (none)",
        ),
        (
            "neither result nor error",
            rec(S0, 1, Box::new(|r| {
                r.as_object_mut().unwrap().remove("result");
            })),
            Some((S0, 1)),
            "record 0 has neither a result nor an error (truncated?)",
        ),
        (
            "both result and error",
            rec(S0, 1, set("error", serde_json::json!("x"))),
            Some((S0, 1)),
            "has both a result and an error",
        ),
        (
            "a record cut in the middle",
            Box::new(|d| edit_line(d, S0, 2, &|l| l[..l.len() / 2].to_string())),
            Some((S0, 2)),
            "not a sweep record",
        ),
        (
            "a torn last record",
            Box::new(|d| {
                let p = d.join(S1);
                let t = std::fs::read_to_string(&p).unwrap();
                std::fs::write(&p, &t[..t.len() - 30]).unwrap();
            }),
            Some((S1, 4)),
            "an incomplete last record",
        ),
        (
            "a record in the other shard's file",
            Box::new(|d| {
                let l = std::fs::read_to_string(d.join(S0)).unwrap();
                let first = l.lines().next().unwrap().to_string();
                let mut t = std::fs::read_to_string(d.join(S1)).unwrap();
                t.push_str(&first);
                t.push('\n');
                std::fs::write(d.join(S1), t).unwrap();
            }),
            Some((S1, 5)),
            "point 0 does not belong to shard 1/2",
        ),
        (
            "a record twice",
            Box::new(|d| {
                let mut t = std::fs::read_to_string(d.join(S0)).unwrap();
                let first = t.lines().next().unwrap().to_string();
                t.push_str(&first);
                t.push('\n');
                std::fs::write(d.join(S0), t).unwrap();
            }),
            None,
            "point 0 (a = 0.001, b = 10) appears 2 times",
        ),
        (
            "a line of bytes that are not text",
            Box::new(|d| {
                let mut b = std::fs::read(d.join(S0)).unwrap();
                b.extend_from_slice(b"\xff\xfe{}\n");
                std::fs::write(d.join(S0), b).unwrap();
            }),
            Some((S0, 6)),
            "not UTF-8 text",
        ),
        (
            "a line of JSON that is no record",
            Box::new(|d| {
                let mut t = std::fs::read_to_string(d.join(S0)).unwrap();
                t.push_str("[1, 2, 3]\n");
                std::fs::write(d.join(S0), t).unwrap();
            }),
            Some((S0, 6)),
            "not a sweep record",
        ),
        (
            "an emptied shard",
            Box::new(|d| std::fs::write(d.join(S1), "").unwrap()),
            None,
            "4 of 9 point(s) missing",
        ),
        (
            "a manifest under another shard's name",
            Box::new(|d| {
                std::fs::remove_file(d.join("sweep_ab.shard-1-of-2.json")).unwrap();
                std::fs::copy(d.join(M0), d.join("sweep_ab.shard-1-of-2.json")).unwrap();
            }),
            None,
            "the manifest describes shard 0/2 of `ab` (file sweep_ab.shard-0-of-2.json), not this file",
        ),
        (
            "a manifest whose config name leaves the directory",
            manifest(|m| m["config_name"] = serde_json::json!("../../evil")),
            None,
            "config_name `../../evil` must start with an ASCII letter or digit",
        ),
        (
            "a manifest with shard_n = 0",
            manifest(|m| m["shard_n"] = serde_json::json!(0)),
            None,
            "the manifest describes shard 1/0",
        ),
        (
            "a manifest with an axis too few",
            manifest(|m| {
                m["space"]["axes"].as_array_mut().unwrap().pop();
            }),
            None,
            "not a shard manifest: a grid of 2 parameter(s) with 1 list(s) of values",
        ),
        (
            "a manifest with an empty axis",
            manifest(|m| m["space"]["axes"][0] = serde_json::json!([])),
            None,
            "not a shard manifest: parameter `a` has no values",
        ),
        (
            "a manifest with unsorted parameters",
            manifest(|m| m["space"]["params"] = serde_json::json!(["b", "a"])),
            None,
            "not sorted by path",
        ),
        (
            "a manifest with points and axes",
            manifest(|m| m["space"]["points"] = serde_json::json!([[1.0, 2.0]])),
            None,
            "exactly one of `points` and `axes`",
        ),
        (
            "a manifest with a huge grid",
            manifest(|m| {
                m["space"]["axes"] = serde_json::json!([vec![1.0; 5000], (0..5000).map(f64::from).collect::<Vec<_>>()])
            }),
            None,
            "= 25000000 points, over the limit of 1000000",
        ),
        (
            "a manifest with a 10 MB slug",
            manifest(|m| m["slug"] = serde_json::json!("s".repeat(10_000_000))),
            None,
            "more bytes)",
        ),
        (
            "a manifest of another config",
            manifest(|m| m["config_hash"] = serde_json::json!("ffffffffffffffff")),
            None,
            "computed from different configs",
        ),
    ];
    for (what, edit, at, want) in cases {
        let dir = tmp("merge");
        shards(&dir);
        assert!(
            merge_dir(&dir, None).is_ok(),
            "{what}: the unedited set merges"
        );
        edit(&dir);
        let e = merge_dir(&dir, None).unwrap_err().to_string();
        assert!(e.contains(want), "{what}: {}", &e[..e.len().min(2000)]);
        assert!(e.len() < 10_000, "{what}: {} bytes", e.len());
        if let Some((file, line)) = at {
            let loc = format!("{}:{line}: ", dir.join(file).display());
            assert!(e.contains(&loc), "{what}: {loc} not in {e}");
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}

/// Edits the manifest of shard 1 of 2.
fn manifest(f: fn(&mut serde_json::Value)) -> Edit {
    Box::new(move |d| {
        let p = d.join("sweep_ab.shard-1-of-2.json");
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        f(&mut v);
        std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
    })
}

fn tune_config(params: usize, budget: Option<usize>) -> TuneConfig {
    TuneConfig {
        scenario: "obsf_lmi".into(),
        params: (0..params)
            .map(|i| TuneParamConfig {
                path: format!("p.k{i}"),
                range: [1e-3, 1.0],
                scale: TuneScale::Log,
                label: None,
            })
            .collect(),
        objective: Default::default(),
        constraints: Vec::new(),
        budget,
        ..TuneConfig::default()
    }
}

#[test]
fn tunes_are_counted_before_they_are_built() {
    let cases: Vec<(&str, TuneConfig, &str)> = vec![
        (
            "22 parameters, the default budget",
            tune_config(22, None),
            "the tune's budget (`budget` or --budget; by default the first grid and three refinements) = 125524238433 points, over the limit of 1000000 (set PHS_OBSF_MAX_SWEEP_POINTS",
        ),
        (
            "60 parameters, the default budget",
            tune_config(60, None),
            "the default budget of 60 parameters (3^60 grid points and three refinements of 3^60 − 1) is too large to count; give `budget` (--budget)",
        ),
        (
            "70 parameters",
            tune_config(70, Some(10)),
            "the tune's parameters = 70 parameters, over the limit of 64",
        ),
        (
            "a budget of two million",
            tune_config(1, Some(2_000_000)),
            "= 2000000 points, over the limit of 1000000",
        ),
        (
            "a budget of usize::MAX",
            tune_config(3, Some(usize::MAX)),
            "over the limit of 1000000",
        ),
        ("a budget of one", tune_config(1, Some(1)), "budget 1 is too small"),
        (
            "a parameter twice",
            {
                let mut t = tune_config(2, Some(10));
                t.params[1].path = "p.k0".into();
                t
            },
            "parameter `p.k0` is given twice",
        ),
        (
            "an empty range",
            {
                let mut t = tune_config(1, Some(10));
                t.params[0].range = [1.0, 1.0];
                t
            },
            "is empty (need lo < hi)",
        ),
        (
            "a negative range on a log scale",
            {
                let mut t = tune_config(1, Some(10));
                t.params[0].range = [-1.0, 1.0];
                t
            },
            "must be positive on a log scale",
        ),
    ];
    for (what, t, want) in cases {
        let t0 = Instant::now();
        let e = TuneSpec::from_config(&t, String::new())
            .unwrap_err()
            .to_string();
        assert!(e.contains(want), "{what}: {e}");
        assert!(t0.elapsed().as_secs() < 5, "{what}");
    }
}

#[test]
fn a_tune_of_22_parameters_evaluates_only_its_budget() {
    let dir = tmp("tune22");
    let spec = TuneSpec::from_config(&tune_config(22, Some(10)), String::new()).unwrap();
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let t0 = Instant::now();
    let e = search(
        &spec,
        2,
        &dir.join("t.jsonl"),
        |_| {
            calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            Err(PipelineError::invalid("infeasible here"))
        },
        &|_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("all 10 evaluations failed"), "{e}");
    assert_eq!(calls.into_inner(), 10);
    assert!(t0.elapsed().as_secs() < 10, "{:?}", t0.elapsed());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_shard_of_a_large_grid_decodes_its_points_without_building_the_grid() {
    // 40^3 points: a shard's points are decoded from their index, last parameter fastest,
    // and agree with the row-major order of the whole grid.
    let g = [
        ("a".to_string(), (0..40).map(f64::from).collect::<Vec<_>>()),
        (
            "b".to_string(),
            (0..40).map(|i| 100.0 + f64::from(i)).collect(),
        ),
        (
            "c".to_string(),
            (0..40).map(|i| 1000.0 + f64::from(i)).collect(),
        ),
    ]
    .into_iter()
    .collect();
    let s = SweepSpace::grid(&g).unwrap();
    assert_eq!(s.len(), 64_000);
    let i = (7 * 40 + 13) * 40 + 29;
    assert_eq!(s.point(i), Some(vec![7.0, 113.0, 1029.0]));
    assert_eq!(s.point(64_000), None);
    let shard = Shard { k: 5, n: 1000 };
    let idx = shard.indices(s.len());
    assert_eq!(idx.len(), 64);
    assert!(idx.iter().all(|&i| s.point(i).is_some()));
    // The manifest stores the axes, not the points.
    let json = serde_json::to_string(&s).unwrap();
    assert!(
        json.len() < 2000 && json.contains("\"axes\""),
        "{}",
        json.len()
    );
    let back: SweepSpace = serde_json::from_str(&json).unwrap();
    assert_eq!(back, s);
}
