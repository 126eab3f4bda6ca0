//! The magnetic levitation config on the command line: `design` refuses it before any SDP (the
//! message names the state direction and the eigenvalue) and writes no design file.

use std::path::Path;
use std::process::Command;

#[test]
fn design_refuses_the_maglev_and_writes_no_design_file() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = std::env::temp_dir().join(format!("xtask-maglev-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let out = dir.join("designs.json");
    let o = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["-q", "design", "--config"])
        .arg(root.join("configs/maglev.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .expect("xtask runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "the design must fail: {err}");
    for needle in [
        "maglev.toml:",
        "model.nonlinear",
        "refused",
        "has eigenvalue -",
        "along the state direction",
        "positive definite energy",
    ] {
        assert!(err.contains(needle), "missing `{needle}` in: {err}");
    }
    assert!(
        !out.exists(),
        "no design file may be written for a refused model"
    );
    assert_eq!(std::fs::read_dir(&dir).map(|d| d.count()).unwrap_or(0), 0);
    let _ = std::fs::remove_dir_all(&dir);
}
