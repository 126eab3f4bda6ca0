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
