//! `cargo xtask wheel` with stand-in tools: a clear error naming how to install maturin or
//! patchelf when either is missing, the maturin command it runs, and maturin's failure passed
//! on. The real build (a wheel with OpenBLAS inside, installed where there is no Rust) is a CI
//! step (.ci/run).

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("xtask-wheel-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// An executable shell script `name` in `dir`.
fn script(dir: &Path, name: &str, body: &str) {
    let p = dir.join(name);
    std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).expect("script");
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).expect("chmod");
}

/// `xtask wheel --out OUT` with `PATH` = `bin` only.
fn wheel(bin: &Path, out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["wheel", "--out"])
        .arg(out)
        .env("PATH", bin)
        .output()
        .expect("xtask runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn without_maturin_the_error_says_how_to_install_it() {
    let dir = tmp("no-maturin");
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let out = wheel(&bin, &dir.join("out"));
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("maturin not found on PATH"), "{err}");
    assert!(
        err.contains("pip install \"maturin[patchelf]>=1.5,<2\""),
        "{err}"
    );
    assert!(!dir.join("out").exists(), "nothing written");
}

#[test]
fn without_patchelf_the_error_says_how_to_install_it() {
    let dir = tmp("no-patchelf");
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    script(&bin, "maturin", "exit 0");
    let out = wheel(&bin, &dir.join("out"));
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("patchelf not found on PATH"), "{err}");
    assert!(err.contains("maturin[patchelf]"), "{err}");
}

#[test]
fn maturin_builds_a_repaired_release_wheel_and_its_failure_is_an_error() {
    let dir = tmp("runs");
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let args = dir.join("args");
    script(&bin, "patchelf", "exit 0");
    let record = format!(
        "for a in \"$@\"; do printf '%s\\n' \"$a\"; done > '{}'",
        args.display()
    );
    script(&bin, "maturin", &format!("{record}\nexit 3"));
    let out_dir = dir.join("wheels dir");
    let out = wheel(&bin, &out_dir);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("build failed") && err.contains('3'), "{err}");
    let got: Vec<String> = std::fs::read_to_string(&args)
        .expect("maturin was run")
        .lines()
        .map(String::from)
        .collect();
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR")).join("../crates/phs-py/Cargo.toml");
    let want = [
        "build",
        "--release",
        "--auditwheel",
        "repair",
        "--manifest-path",
        manifest.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ];
    assert_eq!(got, want);

    script(&bin, "maturin", &format!("{record}\nexit 0"));
    let out = wheel(&bin, &out_dir);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("wheel written to"));
}
