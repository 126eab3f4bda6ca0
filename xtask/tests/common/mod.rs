//! Helpers of the xtask integration tests: the binary, temporary directories, test configs.

#![allow(dead_code, unreachable_pub)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The xtask binary under test.
pub fn xtask() -> Command {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
}

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// A fresh temporary directory for one test (absolute).
pub fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phs-xtask-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// Runs a command, returning its output (the command line is printed on failure to spawn).
pub fn run(cmd: &mut Command) -> Output {
    cmd.output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"))
}

/// stdout and stderr of an output, for assertion messages.
pub fn text(o: &Output) -> String {
    format!(
        "status {}\n--- stdout\n{}\n--- stderr\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Writes `configs/timoshenko.toml` on a coarse grid (design n_d = 4, plant n_d = 20) with a
/// `[sweep.grid]` of 2 × 4 = 8 points into `dir/beam.toml`.
pub fn coarse_beam(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(root().join("configs/timoshenko.toml")).expect("config");
    let mut out = String::new();
    for line in text.lines() {
        if line.starts_with("design_n_d =") {
            out.push_str("design_n_d = 4\n");
        } else if line.starts_with("plant_n_d = 100") {
            out.push_str("plant_n_d = 20\n");
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    out.push_str(
        "\n[sweep.grid]\n\
         grid = { \"feedback.lmi.Delta1.identity\" = [0.0001, 0.001], \
         \"feedback.lmi.Gamma1.identity\" = [0.0001, 0.001, 0.01, 0.1] }\n\
         scenario = \"obsf_lmi\"\n",
    );
    let p = dir.join("beam.toml");
    std::fs::write(&p, out).expect("write config");
    p
}

/// The files a whole sweep writes, compared byte for byte between runs.
pub const OUTPUTS: [&str; 4] = [
    "sweep_grid.csv",
    "sweep_grid.md",
    "_grid_family.svg",
    "_grid_settling.svg",
];

/// Asserts that the outputs of two sweep directories are byte-identical (figures prefixed by
/// the config name `cfg`) and that their records agree apart from timings.
pub fn assert_same_outputs(a: &Path, b: &Path, cfg: &str) {
    for f in OUTPUTS {
        let name = if f.starts_with('_') {
            format!("{cfg}{f}")
        } else {
            f.to_string()
        };
        // A figure is only written when it has data (the settling figure needs a settled
        // point): then it must be missing from both runs.
        let figure = f.ends_with(".svg");
        if figure && !a.join(&name).exists() && !b.join(&name).exists() {
            continue;
        }
        let x = std::fs::read(a.join(&name))
            .unwrap_or_else(|e| panic!("{}: {e}", a.join(&name).display()));
        let y = std::fs::read(b.join(&name))
            .unwrap_or_else(|e| panic!("{}: {e}", b.join(&name).display()));
        assert!(
            x == y,
            "{name} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
    let recs = |d: &Path| -> Vec<serde_json::Value> {
        let text = std::fs::read_to_string(d.join("sweep_grid.jsonl")).expect("records");
        let mut v: Vec<serde_json::Value> = text
            .lines()
            .map(|l| {
                let mut r: serde_json::Value = serde_json::from_str(l).expect("record");
                let o = r.as_object_mut().expect("object");
                o.remove("seconds");
                if let Some(res) = o.get_mut("result").and_then(|v| v.as_object_mut()) {
                    res.remove("sim_seconds");
                }
                r
            })
            .collect();
        v.sort_by_key(|r| r["index"].as_u64());
        v
    };
    assert_eq!(recs(a), recs(b));
}
