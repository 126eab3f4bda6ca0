//! `cargo install` puts a working `phs-obsf` on disk that runs from an empty directory: the
//! built-in configs come out of the binary (`configs export`), `reproduce` runs them from the
//! binary into `--out`, the baseline is found next to the exported configs, and nothing but
//! what was asked for is written.
//!
//! The install reuses this test's target directory and the dev profile (`--debug`), but
//! `cargo install` resolves the features of `phs-obsf`'s dependencies alone (no dev-dependencies,
//! no other workspace member), so it rebuilds most of the workspace's dependency graph: minutes
//! on two cores. The test is therefore `#[ignore]`d in a plain `cargo test` (reported as
//! ignored, never as passed) and `.ci/run` runs it explicitly with
//! `cargo test -p xtask --test install -- --ignored`.

use std::path::{Path, PathBuf};
use std::process::Command;

fn target_dir() -> PathBuf {
    // CARGO_BIN_EXE_phs-obsf is <target>/<profile>/phs-obsf.
    let bin = Path::new(env!("CARGO_BIN_EXE_phs-obsf"));
    bin.parent().and_then(Path::parent).unwrap().to_path_buf()
}

fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
#[ignore = "runs `cargo install` (a rebuild of the dependency graph); .ci/run runs it with --ignored"]
fn installed_binary_works_in_an_empty_directory() {
    let tmp = std::env::temp_dir().join(format!("phs-obsf-install-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let (root, work) = (tmp.join("root"), tmp.join("work"));
    std::fs::create_dir_all(&work).unwrap();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let st = Command::new(cargo)
        .args(["install", "--debug", "--locked", "--offline", "--quiet"])
        .args([
            "--bin",
            "phs-obsf",
            "--path",
            env!("CARGO_MANIFEST_DIR"),
            "--root",
        ])
        .arg(&root)
        .env("CARGO_TARGET_DIR", target_dir())
        .status()
        .expect("run cargo install");
    assert!(st.success(), "cargo install failed");
    let bin = root.join("bin").join("phs-obsf");
    assert!(bin.is_file());

    let run = |args: &[&str]| {
        let out = Command::new(&bin)
            .args(args)
            .current_dir(&work)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "phs-obsf {args:?} failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let help = run(&["--help"]);
    assert!(help.contains("Usage: phs-obsf"), "{help}");
    run(&["configs", "export", "cfg"]);
    assert_eq!(
        listing(&work.join("cfg")),
        [
            "baselines.toml",
            "maglev.toml",
            "mems.toml",
            "pendulum.toml",
            "timoshenko.toml"
        ]
    );
    let exported = std::fs::read_to_string(work.join("cfg/timoshenko.toml")).unwrap();
    let source = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/timoshenko.toml"),
    )
    .unwrap();
    assert_eq!(exported, source);
    run(&[
        "export",
        "--config",
        "cfg/timoshenko.toml",
        "--out",
        "model.json",
    ]);
    assert!(std::fs::metadata(work.join("model.json")).unwrap().len() > 100);
    // The baseline next to the configs is found without --baseline (the comparison itself is
    // CI's `cargo xtask regress`: here only that it reads cfg/baselines.toml).
    let out = Command::new(&bin)
        .args(["-q", "regress", "--config", "cfg/timoshenko.toml"])
        .args(["--config", "cfg/mems.toml"])
        .current_dir(&work)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout) + String::from_utf8_lossy(&out.stderr);
    assert!(
        text.contains("within tolerance of cfg/baselines.toml")
            || text.contains("drifted from cfg/baselines.toml"),
        "{text}"
    );
    // The main job from the binary alone: the embedded configs, written under --out only.
    let out = Command::new(&bin)
        .args(["-q", "reproduce", "--out", "paper"])
        .current_dir(&work)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "phs-obsf reproduce failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = std::fs::read_to_string(work.join("paper/summary.md")).unwrap();
    for needle in [
        "## timoshenko (`configs/timoshenko.toml`)",
        "## mems (`configs/mems.toml`)",
        "| obsf_lmi | Corollary 1 (dual) | pass |",
    ] {
        assert!(
            summary.contains(needle),
            "summary lacks `{needle}`:\n{summary}"
        );
    }
    assert!(work.join("paper/timoshenko").is_dir() && work.join("paper/mems").is_dir());
    let figures = listing(&work.join("paper/figures"));
    assert!(
        figures.contains(&"beam_closed_loop.svg".to_string()),
        "{figures:?}"
    );
    // A second export refuses to overwrite.
    let again = Command::new(&bin)
        .args(["configs", "export", "cfg"])
        .current_dir(&work)
        .output()
        .unwrap();
    assert!(!again.status.success());
    assert_eq!(
        listing(&work),
        ["cfg", "model.json", "paper"],
        "nothing else written"
    );
    let _ = std::fs::remove_dir_all(&tmp);
}
