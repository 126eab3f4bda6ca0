//! The command line's results do not depend on the thread counts the environment asks for:
//! a design and a simulation run with `OPENBLAS_NUM_THREADS` / `RAYON_NUM_THREADS` = 1 and 2
//! write byte-identical files (timing fields aside).

use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_phs-obsf");

fn configs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs")
}

fn run(threads: &str, args: &[&str], cwd: &Path) {
    let out = Command::new(BIN)
        .args(args)
        .current_dir(cwd)
        .env("OPENBLAS_NUM_THREADS", threads)
        .env("RAYON_NUM_THREADS", threads)
        .env("OMP_NUM_THREADS", threads)
        .output()
        .expect("run phs-obsf");
    assert!(
        out.status.success(),
        "phs-obsf {args:?} with {threads} thread(s) failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Removes the wall-clock fields (`seconds`, `*_seconds`) of a JSON document, recursively.
fn strip_timings(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(m) => {
            m.retain(|k, _| k != "seconds" && !k.ends_with("_seconds"));
            m.values_mut().for_each(strip_timings);
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(strip_timings),
        _ => {}
    }
}

fn json_without_timings(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    strip_timings(&mut v);
    serde_json::to_string_pretty(&v).unwrap()
}

#[test]
fn design_and_simulation_are_bit_identical_for_1_and_2_threads() {
    let tmp = std::env::temp_dir().join(format!("phs-obsf-threads-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).unwrap();
    let config = configs().join("timoshenko.toml");
    let config = config.to_str().unwrap();
    for t in ["1", "2"] {
        let design = format!("design{t}.json");
        run(
            t,
            &["-q", "design", "--config", config, "--out", &design],
            &tmp,
        );
        let sim = format!("sim{t}");
        run(
            t,
            &[
                "-q",
                "simulate",
                "--config",
                config,
                "--design",
                &design,
                "--scenario",
                "obsf_lqe",
                "--out",
                &sim,
            ],
            &tmp,
        );
    }
    let d1 = json_without_timings(&tmp.join("design1.json"));
    let d2 = json_without_timings(&tmp.join("design2.json"));
    assert!(d1.len() > 1000, "design file too small to be a design");
    assert!(d1 == d2, "the designs differ between 1 and 2 threads");
    let c1 = std::fs::read(tmp.join("sim1/obsf_lqe.csv")).unwrap();
    let c2 = std::fs::read(tmp.join("sim2/obsf_lqe.csv")).unwrap();
    assert!(c1.len() > 1000 && c1 == c2, "the simulated series differ");
    let m1 = json_without_timings(&tmp.join("sim1/obsf_lqe.metrics.json"));
    let m2 = json_without_timings(&tmp.join("sim2/obsf_lqe.metrics.json"));
    assert_eq!(m1, m2, "the simulation metrics differ");
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn timing_fields_are_the_only_ones_stripped() {
    let mut v = serde_json::json!({"a": {"seconds": 1.0, "sim_seconds": 2.0, "gain": [1.0]}});
    strip_timings(&mut v);
    assert_eq!(v, serde_json::json!({"a": {"gain": [1.0]}}));
}
