//! Sharded sweeps through the command line: shards merge into the same bytes as a one-machine
//! run, a killed shard resumes its share without losing or repeating points, the Slurm array
//! variables select the shard, and `sweep merge` refuses incomplete or mixed shard sets.

mod common;

use std::path::{Path, PathBuf};

use common::{assert_same_outputs, run, text, tmpdir, xtask};

/// `tests/data/small.toml` with a 3 × 2 grid whose last row is infeasible (Δ₁ above Δ₂).
fn small_grid(dir: &Path, extra: &str) -> PathBuf {
    let mut s = std::fs::read_to_string(common::root().join("tests/data/small.toml")).unwrap();
    s.push_str(extra);
    s.push_str(
        "\n[sweep.grid]\n\
         grid = { \"feedback.lmi.Delta1\" = [0.001, 0.01, 500.0], \"feedback.lmi.Gamma1\" = [0.001, 0.01] }\n\
         scenario = \"obsf_lmi\"\n",
    );
    let p = dir.join(format!("small{}.toml", extra.len()));
    std::fs::write(&p, s).unwrap();
    p
}

fn shard(cfg: &Path, out: &Path, spec: &str) -> std::process::Output {
    run(xtask()
        .args(["sweep", "--name", "grid", "--shard", spec, "--config"])
        .arg(cfg)
        .arg("--out")
        .arg(out)
        .env_remove("SLURM_ARRAY_TASK_ID"))
}

fn merge(dir: &Path) -> std::process::Output {
    run(xtask().args(["sweep", "merge"]).arg(dir))
}

fn lines(p: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(p)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn shards_merge_into_the_one_machine_outputs() {
    let dir = tmpdir("shards");
    let cfg = small_grid(&dir, "");
    let one = dir.join("one");
    let o = run(xtask()
        .args(["sweep", "--name", "grid", "--jobs", "2", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&one)
        .env_remove("SLURM_ARRAY_TASK_ID"));
    // Exit 2: every point recorded, the infeasible ones as failures.
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));

    let sh = dir.join("sh");
    for k in ["0/3", "2/3"] {
        let o = shard(&cfg, &sh, k);
        assert!(
            o.status.code().is_some_and(|c| c == 0 || c == 2),
            "{}",
            text(&o)
        );
    }
    // Shard 1 killed after its first point: one complete record and a torn one.
    let o = shard(&cfg, &sh, "1/3");
    assert!(
        o.status.code().is_some_and(|c| c == 0 || c == 2),
        "{}",
        text(&o)
    );
    let f1 = sh.join("sweep_grid.shard-1-of-3.jsonl");
    let full = std::fs::read_to_string(&f1).unwrap();
    let first: Vec<&str> = full.lines().collect();
    assert_eq!(first.len(), 2);
    std::fs::write(&f1, format!("{}\n{}", first[0], &first[1][..20])).unwrap();

    let o = merge(&sh);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("1 of 6 point(s) missing") && err.contains("feedback.lmi.Delta1 = "),
        "{err}"
    );

    let o = shard(&cfg, &sh, "1/3");
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("resumed 1 finished point(s)"),
        "{}",
        text(&o)
    );
    let recs = lines(&f1);
    let idx: Vec<u64> = recs.iter().map(|r| r["index"].as_u64().unwrap()).collect();
    assert_eq!(idx.len(), 2, "{idx:?}");
    assert!(idx.contains(&1) && idx.contains(&4), "{idx:?}");
    for r in &recs {
        assert!(r["host"].is_string() && r["cpu"].is_string() && r["config_hash"].is_string());
        assert_eq!(r["point"].as_array().unwrap().len(), 2);
    }

    let o = merge(&sh);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert_same_outputs(&one, &sh, "small");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn slurm_variables_select_the_shard_and_mixed_configs_are_refused() {
    let dir = tmpdir("mixed");
    let cfg = small_grid(&dir, "");
    let other = small_grid(&dir, "\n# a changed config\n");
    let sh = dir.join("sh");
    let o = run(xtask()
        .args(["sweep", "--name", "grid", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&sh)
        .env("SLURM_ARRAY_TASK_ID", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "2")
        .env_remove("SLURM_ARRAY_TASK_MIN")
        .env_remove("SLURM_ARRAY_TASK_STEP"));
    assert!(
        o.status.code().is_some_and(|c| c == 0 || c == 2),
        "{}",
        text(&o)
    );
    let idx: Vec<u64> = lines(&sh.join("sweep_grid.shard-1-of-2.jsonl"))
        .iter()
        .map(|r| r["index"].as_u64().unwrap())
        .collect();
    let mut sorted = idx.clone();
    sorted.sort();
    assert_eq!(sorted, vec![1, 3, 5]);

    // Shard 0 from a different config: refused, naming both hashes.
    let o = shard(&other, &sh, "0/2");
    assert!(
        o.status.code().is_some_and(|c| c == 0 || c == 2),
        "{}",
        text(&o)
    );
    let o = merge(&sh);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("different configs") && err.contains("shard-0-of-2.json"),
        "{err}"
    );
    // Rerunning shard 1 on the changed config refuses its file instead of mixing records.
    let o = shard(&other, &sh, "1/2");
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("another config"),
        "{}",
        text(&o)
    );
    // A bad shard spec is an error, before anything is written.
    let o = shard(&cfg, &dir.join("bad"), "2/2");
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("not below"),
        "{}",
        text(&o)
    );
    assert!(!dir.join("bad").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn slurm_scripts_are_written_for_a_sweep() {
    let dir = tmpdir("scripts");
    let cfg = small_grid(&dir, "");
    let out = dir.join("out");
    let o = run(xtask()
        .args([
            "slurm",
            "--name",
            "grid",
            "--array",
            "4",
            "--mem",
            "300M",
            "--partition",
            "short",
            "--config",
        ])
        .arg(&cfg)
        .arg("--out")
        .arg(&out));
    assert!(o.status.success(), "{}", text(&o));
    let array = std::fs::read_to_string(out.join("slurm/grid.array.sbatch")).unwrap();
    assert!(array.contains("#SBATCH --array=0-3\n"), "{array}");
    assert!(
        array.contains("#SBATCH --mem=300M\n") && array.contains("#SBATCH --partition=short\n")
    );
    assert!(
        array.contains("--shard \"${SLURM_ARRAY_TASK_ID}/4\""),
        "{array}"
    );
    let merge = std::fs::read_to_string(out.join("slurm/grid.merge.sbatch")).unwrap();
    assert!(
        merge.contains(" sweep merge ") && merge.contains("--sweep 'grid'"),
        "{merge}"
    );
    // More tasks than points is refused.
    let o = run(xtask()
        .args(["slurm", "--name", "grid", "--array", "7", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(dir.join("o2")));
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("exceeds the 6 point(s)"));
    assert!(!dir.join("o2").exists());
    std::fs::remove_dir_all(&dir).ok();
}
