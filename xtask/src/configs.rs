//! `configs`: the built-in configs and their regression baseline, listed or written out for
//! editing.

use std::path::Path;
use std::process::ExitCode;

use phs_pipeline::io::write_atomic;

use crate::common::{BASELINES, EMBEDDED, EXAMPLES};
use crate::error::{usage, CliError};

/// The embedded files under their exported names (`timoshenko.toml`, `mems.toml`, the
/// nonlinear examples `pendulum.toml` and `maglev.toml`, and `baselines.toml`).
fn files() -> impl Iterator<Item = (&'static str, &'static str)> {
    EMBEDDED
        .iter()
        .chain(EXAMPLES.iter())
        .chain(std::iter::once(&BASELINES))
        .map(|(path, text)| (path.rsplit('/').next().unwrap_or(path), *text))
}

pub(crate) fn cmd_list() -> Result<ExitCode, CliError> {
    for (name, text) in files() {
        println!("{name} ({} bytes)", text.len());
    }
    Ok(ExitCode::SUCCESS)
}

/// Writes every embedded file into `dir` (created if needed). Existing files are left alone
/// unless `force`: the check runs before anything is written.
pub(crate) fn cmd_export(dir: &Path, force: bool) -> Result<ExitCode, CliError> {
    if !force {
        let existing: Vec<String> = files()
            .map(|(name, _)| dir.join(name))
            .filter(|p| p.exists())
            .map(|p| p.display().to_string())
            .collect();
        if !existing.is_empty() {
            return Err(usage(format!(
                "configs export: {} already exist(s); pass --force to overwrite",
                existing.join(", ")
            )));
        }
    }
    for (name, text) in files() {
        write_atomic(&dir.join(name), text.as_bytes())?;
        println!("wrote {}", dir.join(name).display());
    }
    Ok(ExitCode::SUCCESS)
}
