//! The corpus of malformed inputs in `tests/data/malformed/`: every config (with the matrix
//! files under `files/` it references) and every design file under `designs/` must be rejected
//! with a clean error — no panic, no acceptance — that names the file, is located (line and
//! column for configs) and contains the reason given by the case.
//!
//! * `NAME.toml` starts with `# expect: SUBSTRING`; it is read, built, designed and simulated
//!   as far as it goes, and the first error is checked.
//! * `designs/NAME.json` has a sibling `designs/NAME.expect` holding the substring; it is read
//!   against `tests/data/small.toml` as `simulate --design` does.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use phs_lmi::design::DesignOptions;
use phs_pipeline::load::load_config;
use phs_pipeline::setup::Setup;

fn corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/malformed")
}

/// Runs a config as far as it goes; the first error.
fn first_error(path: &Path) -> Option<String> {
    let loaded = match load_config(path) {
        Ok(l) => l,
        Err(e) => return Some(e.to_string()),
    };
    let setup = match Setup::new(loaded) {
        Ok(s) => s,
        Err(e) => return Some(e.to_string()),
    };
    let plant = match setup.plant(None) {
        Ok(p) => p,
        Err(e) => return Some(e.to_string()),
    };
    let opts = DesignOptions::default();
    let set = setup.design_all(&opts);
    for r in set.observers.values() {
        if let Err(e) = r {
            return Some(e.to_string());
        }
    }
    for r in set.designs.values() {
        if let Err(e) = r {
            return Some(e.to_string());
        }
    }
    let names: Vec<String> = setup
        .loaded
        .config
        .simulation
        .iter()
        .flat_map(|s| s.scenarios.keys().cloned())
        .collect();
    for n in names {
        if let Err(e) = setup.run_scenario(&plant, &set, &n, None) {
            return Some(e.to_string());
        }
    }
    None
}

fn expectation(text: &str) -> Option<String> {
    text.lines()
        .next()?
        .strip_prefix("# expect: ")
        .map(|s| s.trim().to_string())
}

/// `FILE:LINE:COL: ` at the start of a config error.
fn located(err: &str, file: &str) -> bool {
    let Some(rest) = err.strip_prefix(file).and_then(|r| r.strip_prefix(':')) else {
        return false;
    };
    let mut parts = rest.splitn(3, ':');
    let num =
        |p: Option<&str>| p.is_some_and(|s| !s.is_empty() && s.chars().all(|c| c.is_ascii_digit()));
    num(parts.next()) && num(parts.next())
}

fn small_setup() -> Setup {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/small.toml");
    Setup::new(load_config(&path).expect("small.toml loads")).expect("small.toml builds")
}

/// Reads a design file as `simulate --design` does; its error, `None` if it is accepted.
fn design_file_error(setup: &Setup, path: &Path) -> Option<String> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).expect("readable case");
    phs_pipeline::design_file::read_designs(setup, &text, &file)
        .err()
        .map(|e| e.to_string())
}

#[test]
fn every_malformed_input_gets_a_clean_located_error() {
    let dir = corpus();
    let mut configs: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("corpus directory")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    configs.sort();
    let mut designs: Vec<PathBuf> = std::fs::read_dir(dir.join("designs"))
        .expect("designs directory")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    designs.sort();
    assert!(
        configs.len() + designs.len() >= 100,
        "the corpus has {} configs and {} design files",
        configs.len(),
        designs.len()
    );
    let mut failures = Vec::new();
    for path in &configs {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).expect("readable case");
        let Some(expect) = expectation(&text) else {
            failures.push(format!("{file}: no `# expect:` line"));
            continue;
        };
        match catch_unwind(AssertUnwindSafe(|| first_error(path))) {
            Err(_) => failures.push(format!("{file}: PANICKED")),
            Ok(None) => failures.push(format!("{file}: accepted (want `{expect}`)")),
            Ok(Some(e)) if !located(&e, &file) => {
                failures.push(format!("{file}: not located at FILE:LINE:COL: {e}"))
            }
            Ok(Some(e)) if !e.contains(&expect) => {
                failures.push(format!("{file}: wrong error (want `{expect}`): {e}"))
            }
            Ok(Some(_)) => {}
        }
    }
    let setup = small_setup();
    for path in &designs {
        let expect = std::fs::read_to_string(path.with_extension("expect"))
            .map(|s| s.trim().to_string())
            .unwrap_or_else(|_| panic!("{}: no .expect file", path.display()));
        let file = path.display().to_string();
        match catch_unwind(AssertUnwindSafe(|| design_file_error(&setup, path))) {
            Err(_) => failures.push(format!("{file}: PANICKED")),
            Ok(None) => failures.push(format!("{file}: accepted (want `{expect}`)")),
            Ok(Some(e)) if !e.starts_with(&file) => {
                failures.push(format!("{file}: error does not name the file: {e}"))
            }
            Ok(Some(e)) if !e.contains(&expect) => {
                failures.push(format!("{file}: wrong error (want `{expect}`): {e}"))
            }
            Ok(Some(_)) => {}
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        configs.len() + designs.len(),
        failures.join("\n")
    );
}
