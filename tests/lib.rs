//! Helpers of the workspace integration tests (`tests/tests/*.rs`).

use std::path::{Path, PathBuf};

use phs_pipeline::config::{load_config, parse_config, LoadedConfig};

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// `tests/data/small.toml`: a 4-state damped mass-spring chain.
pub fn small() -> LoadedConfig {
    load_config(&root().join("tests/data/small.toml")).expect("tests/data/small.toml parses")
}

/// An embedded default config (`configs/NAME.toml`), parsed with its path relative to the root.
pub fn default_config(name: &str) -> LoadedConfig {
    let rel = format!("configs/{name}.toml");
    let text = std::fs::read_to_string(root().join(&rel)).expect("config exists");
    let mut l = parse_config(&text, Path::new(&rel)).expect("default config parses");
    l.base_dir = root().join("configs");
    l
}

/// A fresh temporary directory for one test.
pub fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phs-it-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}
