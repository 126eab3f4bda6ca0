//! The command line on bad input: errors on stderr with file, line and key; exit codes 0 / 1 / 2
//! as documented in the README; nothing written outside `--out`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn small() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/small.toml"))
        .expect("small.toml")
}

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("xtask-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn xtask(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .output()
        .expect("xtask runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .expect("needle")
        + 1
}

/// Every file under `dir`, recursively.
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(files_under(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn a_scenario_name_that_escapes_out_is_an_error_and_nothing_is_written() {
    let dir = tmp("escape");
    let cfg = small().replace(
        "[simulation.scenarios.ft]",
        "[simulation.scenarios.\"../../x\"]",
    );
    let path = dir.join("sub/a/cfg.toml");
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(&path, &cfg).unwrap();
    let out = dir.join("sub/a/out");
    let o = xtask(&[
        "simulate",
        "--config",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    let line = line_of(&cfg, "../../x");
    assert!(
        err.contains(&format!("cfg.toml:{line}:")) && err.contains("names become file names"),
        "{err}"
    );
    assert!(text(&o.stdout).is_empty(), "{}", text(&o.stdout));
    assert_eq!(files_under(&dir), vec![path]);
}

#[test]
fn an_invalid_observer_no_design_uses_fails_the_design_command() {
    let dir = tmp("observer");
    let cfg = small().replace(
        "[observer.lqe]",
        "[observer.spare]\nmethod = \"lmi\"\nLambda1 = 0.01\nLambda2 = 100\nXi1 = 0.01\nXi2 = 100\ngamma = 1\nB_perp = [[1, 0, 0, 0]]\n\n[observer.lqe]",
    );
    let path = dir.join("cfg.toml");
    std::fs::write(&path, &cfg).unwrap();
    let out = dir.join("d.json");
    let o = xtask(&[
        "design",
        "--config",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("observer spare: FAILED") && err.contains("observer.spare.B_perp"),
        "{err}"
    );
}

#[test]
fn sweeps_report_bad_values_and_failed_points_on_stderr() {
    let dir = tmp("sweep");
    let empty = small().replace("values = [0.001, 0.003, 0.01, 0.03]", "values = []");
    let path = dir.join("empty.toml");
    std::fs::write(&path, &empty).unwrap();
    let out = dir.join("out");
    let o = xtask(&[
        "sweep",
        "--config",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("sweep.delta1.values: is empty"), "{err}");
    // One good point and one whose Δ₁ is not positive definite.
    let cfg = small();
    let path = dir.join("cfg.toml");
    std::fs::write(&path, &cfg).unwrap();
    let o = xtask(&[
        "sweep",
        "--config",
        path.to_str().unwrap(),
        "--values",
        "0.01,-1",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let line = line_of(&cfg, "Delta1 = 0.01");
    assert!(
        err.contains("FAILED: at feedback.lmi.Delta1 = -1e0:")
            && err.contains(&format!("cfg.toml:{line}:")),
        "{err}"
    );
    assert!(!text(&o.stdout).contains("FAILED"), "{}", text(&o.stdout));
}

#[test]
fn regress_with_a_zero_step_names_the_key() {
    let dir = tmp("regress");
    let cfg = small().replace("horizon = 30.0\ndt = 0.02", "horizon = 30.0\ndt = 0");
    let path = dir.join("cfg.toml");
    std::fs::write(&path, &cfg).unwrap();
    let o = xtask(&[
        "regress",
        "--config",
        path.to_str().unwrap(),
        "--baseline",
        dir.join("b.toml").to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let line = cfg.lines().position(|l| l == "dt = 0").expect("dt line") + 1;
    assert!(
        err.contains(&format!("cfg.toml:{line}:")) && err.contains("regress.dt"),
        "{err}"
    );
}

#[test]
fn a_design_for_another_model_is_rejected_by_simulate() {
    let dir = tmp("design");
    let cfg = small();
    let path = dir.join("cfg.toml");
    std::fs::write(&path, &cfg).unwrap();
    let d = dir.join("d.json");
    let o = xtask(&[
        "design",
        "--config",
        path.to_str().unwrap(),
        "--out",
        d.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let other = cfg.replace("Q = [[2, 0, 0, 0]", "Q = [[3, 0, 0, 0]");
    let opath = dir.join("other.toml");
    std::fs::write(&opath, other).unwrap();
    let out = dir.join("out");
    let o = xtask(&[
        "simulate",
        "--config",
        opath.to_str().unwrap(),
        "--design",
        d.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("designs.") && err.contains(".A: differs"),
        "{err}"
    );
    assert!(!out.exists());
}

/// `simulate --design F.json` without `--scenario` runs the scenarios the file can serve and
/// notes the others (exit 0); a file that serves none is an error with a hint.
#[test]
fn simulate_with_a_partial_design_file_runs_what_it_can_serve() {
    let dir = tmp("partial");
    let cfg = small();
    let path = dir.join("cfg.toml");
    std::fs::write(&path, &cfg).unwrap();
    let d = dir.join("d.json");
    let o = xtask(&[
        "design",
        "--config",
        path.to_str().unwrap(),
        "--out",
        d.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&d).unwrap()).expect("design file is JSON");
    v["designs"].as_object_mut().unwrap().remove("lqe_cons");
    let partial = dir.join("partial.json");
    std::fs::write(&partial, v.to_string()).unwrap();
    let out = dir.join("out");
    let o = xtask(&[
        "simulate",
        "--config",
        path.to_str().unwrap(),
        "--design",
        partial.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(out.join("obsf_lmi.metrics.json").exists(), "{err}");
    assert!(!out.join("obsf_cons.metrics.json").exists(), "{err}");
    assert!(
        err.contains("obsf_cons: skipped: its design `lqe_cons` is not in")
            && err.contains("ft: skipped: its observer `lqe` is not in")
            && err.contains("--scenario"),
        "{err}"
    );
    // A file that serves none of the scenarios.
    v["designs"].as_object_mut().unwrap().clear();
    std::fs::write(&partial, v.to_string()).unwrap();
    let out = dir.join("out2");
    let o = xtask(&[
        "simulate",
        "--config",
        path.to_str().unwrap(),
        "--design",
        partial.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("serves none of the config's scenarios"),
        "{err}"
    );
}

/// `xtask slurm` with the options `extra` and, for those of `--name`, `--array`, `--config` and
/// `--out` that `extra` does not give, valid values (the small config's 4-point sweep, `--out
/// dir/out`).
fn slurm(dir: &Path, extra: &[&std::ffi::OsStr]) -> Output {
    let cfg = dir.join("cfg.toml");
    if !cfg.exists() {
        std::fs::write(&cfg, small()).unwrap();
    }
    let given = |opt: &str| {
        extra.iter().any(|a| {
            let a = a.to_string_lossy();
            a == opt || a.starts_with(&format!("{opt}="))
        })
    };
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_xtask"));
    cmd.arg("slurm");
    let defaults: [(&str, std::ffi::OsString); 4] = [
        ("--name", "delta1".into()),
        ("--array", "2".into()),
        ("--config", cfg.into()),
        ("--out", dir.join("out").into()),
    ];
    for (opt, v) in defaults {
        if !given(opt) {
            cmd.arg(opt).arg(v);
        }
    }
    // No `sbatch` on PATH: these calls do not submit.
    cmd.args(extra).env("PATH", dir.join("no-such-dir"));
    cmd.output().expect("xtask runs")
}

#[test]
fn slurm_values_that_would_break_the_job_script_are_refused_naming_the_option() {
    let dir = tmp("slurm-values");
    let d = dir.display().to_string();
    let long = "9".repeat(300);
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec!["--partition".into(), "p\ntouch INJECTED".into()],
            "--partition: contains a newline (U+000A) at byte 1; Slurm partition names are ASCII letters"),
        (vec!["--partition".into(), "a b".into()], "--partition: contains a space (U+0020) at byte 1"),
        (vec!["--partition".into(), "a,,b".into()], "--partition: \"a,,b\" is not of the accepted form"),
        (vec!["--partition".into(), "gpu;rm".into()], "--partition: contains `;` (U+003B) at byte 3"),
        (vec!["--partition=".into()], "--partition: is empty"),
        (vec!["--partition".into(), "a\u{202E}b".into()],
            "--partition: contains an invisible format character (U+202E) at byte 1"),
        (vec!["--mem".into(), "1.5G".into()],
            "--mem: \"1.5G\" is not of the accepted form; sbatch --mem takes a whole number"),
        (vec!["--mem".into(), "1G\nexit 0".into()], "--mem: contains a newline (U+000A) at byte 2"),
        (vec!["--mem".into(), "1G #x".into()], "--mem: contains a space (U+0020) at byte 2"),
        (vec!["--mem=".into()], "--mem: is empty"),
        (vec!["--mem".into(), "1GB".into()], "--mem: \"1GB\" is not of the accepted form"),
        (vec!["--mem".into(), long.clone()], "--mem: has 300 bytes, at most 256 are allowed"),
        (vec!["--time".into(), "2:00:00:00".into()],
            "--time: \"2:00:00:00\" is not of the accepted form; sbatch --time takes whole numbers"),
        (vec!["--time".into(), "02:00:00\r".into()],
            "--time: contains a carriage return (U+000D) at byte 8"),
        (vec!["--time".into(), "1-".into()], "--time: \"1-\" is not of the accepted form"),
        (vec!["--time".into(), "$(reboot)".into()], "--time: \"$(reboot)\" is not of the accepted form"),
        (vec!["--time".into(), "tomorrow".into()], "--time: \"tomorrow\" is not of the accepted form"),
        (vec!["--time=-5".into()], "--time: \"-5\" is not of the accepted form"),
        (vec!["--account".into(), "a\"b".into()], "--account: contains `\"` (U+0022) at byte 1; Slurm account names"),
        (vec!["--account".into(), "x\ty".into()], "--account: contains a tab (U+0009) at byte 1"),
        (vec!["--qos".into(), "q#1".into()], "--qos: contains `#` (U+0023) at byte 1; Slurm QOS names"),
        (vec!["--qos".into(), "\u{1b}[2J".into()], "--qos: contains a control character (U+001B) at byte 0"),
        (vec!["--constraint".into(), "avx2 && fma".into()],
            "--constraint: contains a space (U+0020) at byte 4; node features are"),
        (vec!["--constraint".into(), "a`id`".into()], "--constraint: contains a backtick (U+0060) at byte 1"),
        (vec!["--name".into(), "delta1\nx".into()],
            "--name: contains a newline (U+000A) at byte 6; sweep names are"),
        (vec!["--name".into(), "../x".into()], "--name: contains `/` (U+002F) at byte 2"),
        (vec!["--name=-x".into()], "--name: \"-x\" is not of the accepted form"),
        (vec!["--name".into(), "nosuch".into()], "sweep: no sweep `nosuch`; defined: `delta1`"),
        (vec!["--out".into(), format!("{d}/a b")],
            "/a b\": contains a space (U+0020) at byte"),
        (vec!["--out".into(), format!("{d}/a%j")], "/a%j\": contains `%` (U+0025) at byte"),
        (vec!["--out".into(), format!("{d}/a#b")], "/a#b\": contains `#` (U+0023) at byte"),
        (vec!["--out".into(), format!("{d}/a\nb")], "/a\\nb\": contains a newline (U+000A) at byte"),
        (vec!["--out".into(), format!("{d}/it's")], "/it's\": contains `'` (U+0027) at byte"),
        (vec!["--out".into(), format!("{d}/a\\b")], "/a\\\\b\": contains `\\` (U+005C) at byte"),
        (vec!["--config".into(), format!("{d}/c\nfg.toml")],
            "/c\\nfg.toml\": contains a newline (U+000A) at byte"),
        (vec!["--xtask".into(), format!("{d}/x\u{7f}")], "/x\\u{7f}\": contains a control character (U+007F) at byte"),
        (vec!["--xtask".into(), format!("{d}/missing")], "/missing: no such file"),
        (vec!["--array".into(), "0".into()], "--array must be at least 1"),
        (vec!["--array".into(), "5".into()], "--array 5 exceeds the 4 point(s) of sweep `delta1`"),
        (vec!["--array=-1".into()], "invalid value '-1' for '--array <ARRAY>'"),
        (vec!["--cpus-per-task".into(), "0".into()], "--cpus-per-task must be at least 1"),
        (vec!["--cpus-per-task".into(), "two".into()], "invalid value 'two' for '--cpus-per-task"),
        (vec!["--partition".into()], "a value is required for '--partition <PARTITION>'"),
    ];
    assert!(cases.len() >= 40);
    for (extra, want) in &cases {
        let extra: Vec<&std::ffi::OsStr> = extra.iter().map(std::ffi::OsStr::new).collect();
        let o = slurm(&dir, &extra);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {err}");
        assert!(
            err.starts_with("error: ") && err.contains(want),
            "{extra:?}:\n{err}\n  wanted: {want}"
        );
        assert!(text(&o.stdout).is_empty(), "{extra:?}: {}", text(&o.stdout));
        // Nothing is written: the directory holds the config only.
        assert_eq!(files_under(&dir), vec![dir.join("cfg.toml")], "{extra:?}");
    }
    // A config path that is not UTF-8 could not be written into the script as it is.
    use std::os::unix::ffi::OsStringExt;
    let raw = std::ffi::OsString::from_vec([d.as_bytes(), b"/c\xff.toml"].concat());
    let o = slurm(&dir, &[std::ffi::OsStr::new("--config"), &raw]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--config \"") && err.contains("is not valid UTF-8 (from byte"),
        "{err}"
    );
    assert_eq!(files_under(&dir), vec![dir.join("cfg.toml")]);
}

#[test]
fn slurm_writes_accepted_values_verbatim_and_a_failed_submission_says_so() {
    let dir = tmp("slurm-ok");
    let opts = [
        "--partition",
        "short,long",
        "--account",
        "proj-42",
        "--qos",
        "normal",
        "--constraint",
        "avx2&fma",
        "--mem",
        "500M",
        "--time",
        "1-12:30",
    ];
    let extra: Vec<&std::ffi::OsStr> = opts.iter().map(std::ffi::OsStr::new).collect();
    let o = slurm(&dir, &extra);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let script = std::fs::read_to_string(dir.join("out/slurm/delta1.array.sbatch")).unwrap();
    for line in [
        "#SBATCH --partition=short,long",
        "#SBATCH --account=proj-42",
        "#SBATCH --qos=normal",
        "#SBATCH --constraint=avx2&fma",
        "#SBATCH --mem=500M",
        "#SBATCH --time=1-12:30",
        &format!(
            "#SBATCH --output={}/out/slurm/delta1-%A_%a.out",
            dir.display()
        ),
    ] {
        assert!(
            script.lines().any(|l| l == line),
            "no `{line}` in\n{script}"
        );
    }
    // --submit with an sbatch that fails, then with one that prints no job id.
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let sbatch = bin.join("sbatch");
    for (body, want) in [
        (
            "echo 'sbatch: error: invalid partition' >&2; exit 1",
            "sbatch: error: invalid partition",
        ),
        (
            "echo 'Submitted batch job'",
            "sbatch printed no job id: `Submitted batch job`",
        ),
    ] {
        std::fs::write(&sbatch, format!("#!/bin/sh\n{body}\n")).unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&sbatch, std::fs::Permissions::from_mode(0o755)).unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_xtask"))
            .args([
                "slurm", "--name", "delta1", "--array", "2", "--submit", "--config",
            ])
            .arg(dir.join("cfg.toml"))
            .arg("--out")
            .arg(dir.join("out"))
            .env("PATH", format!("{}:/usr/bin:/bin", bin.display()))
            .output()
            .unwrap();
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains(want), "{err}");
    }
}

#[test]
fn argument_errors_exit_1_help_and_version_exit_0() {
    let cases: [(&[&str], &str); 7] = [
        (
            &["tune", "--config", "c.toml", "--budget", "1e12"],
            "invalid value '1e12' for '--budget <BUDGET>'",
        ),
        (
            &["design", "--bogus"],
            "unexpected argument '--bogus' found",
        ),
        (
            &["design"],
            "the following required arguments were not provided",
        ),
        (
            &["sweep", "--config", "c.toml", "--jobs", "-1"],
            "unexpected argument '-1' found",
        ),
        (
            &[
                "export", "--config", "c.toml", "--out", "o.json", "--model", "fine",
            ],
            "invalid value 'fine' for '--model <MODEL>'",
        ),
        (&["bogus"], "unrecognized subcommand 'bogus'"),
        (&[], "Usage: cargo xtask [OPTIONS] <COMMAND>"),
    ];
    for (args, want) in cases {
        let o = xtask(args);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(text(&o.stdout).is_empty(), "{args:?}");
    }
    for args in [
        &["--help"][..],
        &["slurm", "--help"],
        &["--version"],
        &["help", "tune"],
    ] {
        let o = xtask(args);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", text(&o.stderr));
        assert!(
            !text(&o.stdout).is_empty() && text(&o.stderr).is_empty(),
            "{args:?}"
        );
    }
}

#[test]
fn negative_numbers_are_values_of_range_and_values() {
    let dir = tmp("negative");
    let path = dir.join("cfg.toml");
    std::fs::write(&path, small()).unwrap();
    let cfg = path.to_str().unwrap();
    // Written as the docs write it; the objective, read after the ranges, is what fails.
    let o = xtask(&[
        "tune",
        "--config",
        cfg,
        "--param",
        "feedback.lmi.Delta1",
        "--range",
        "-0.05,0.05,linear",
        "--scenario",
        "obsf_lmi",
        "--objective",
        "fastest",
        "--out",
        dir.join("t").to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--objective `fastest`: expected one of"),
        "{err}"
    );
    let o = xtask(&[
        "tune",
        "--config",
        cfg,
        "--param",
        "feedback.lmi.Delta1",
        "--range",
        "-0.05,x",
        "--scenario",
        "obsf_lmi",
        "--out",
        dir.join("t").to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--range -0.05,x: `x` is not a number"),
        "{err}"
    );
    // A leading negative value of a sweep is a value (and its point fails: Δ₁ < 0).
    let o = xtask(&[
        "sweep",
        "--config",
        cfg,
        "--values",
        "-1",
        "--out",
        dir.join("s").to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("FAILED: at feedback.lmi.Delta1 = -1e0:"),
        "{err}"
    );
    assert!(!dir.join("t").exists());
}

#[test]
fn sharded_tune_flags_are_checked_and_an_incomplete_merge_names_its_round() {
    let dir = tmp("tune-shards");
    let path = dir.join("cfg.toml");
    std::fs::write(&path, small()).unwrap();
    let cfg = path.to_str().unwrap();
    let out = dir.join("t");
    let tune = |extra: &[&str]| {
        let mut a = vec![
            "tune",
            "--config",
            cfg,
            "--param",
            "feedback.lmi.Delta1",
            "--range",
            "1e-3,3e-2",
            "--scenario",
            "obsf_lmi",
            "--out",
            out.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        xtask(&a)
    };
    for (extra, want) in [
        (&["--shard", "0/2"][..], "--shard and --round go together"),
        (&["--round", "1"][..], "--shard and --round go together"),
        (
            &["--merge-shards", "0"][..],
            "--merge-shards must be at least 1",
        ),
        (
            &["--merge-shards", "2", "--shard", "0/2", "--round", "0"][..],
            "give either it or --shard/--round",
        ),
        (&["--shard", "2/2", "--round", "0"][..], "2/2"),
        (&["--merge-shards", "2"][..], "round 0 is not complete"),
    ] {
        let o = tune(extra);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {err}");
        assert!(err.contains(want), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?} wrote {}", out.display());
    }
}
