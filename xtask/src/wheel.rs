//! `wheel`: the Python package `phs_obsf` (crates/phs-py) as a self-contained wheel, built by
//! maturin: release profile, CPython's stable ABI (one wheel for every CPython ≥ 3.9), and
//! `--auditwheel repair`, which copies the shared libraries the extension links (OpenBLAS,
//! libgfortran, libquadmath) into the wheel and points the extension at them with patchelf.
//! The command only finds the two tools and runs maturin; maturin does the work.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use crate::error::{usage, CliError};

/// How to install what the command needs (maturin with its patchelf extra, in a virtual
/// environment).
const INSTALL: &str =
    "python3 -m venv .venv && .venv/bin/pip install \"maturin[patchelf]>=1.5,<2\", \
                       then run with .venv/bin on PATH";

/// The Python package's manifest in the checkout this program was built from.
fn manifest() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../crates/phs-py/Cargo.toml")
}

/// The first executable `name` on `PATH`.
fn on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(name))
        .find(|p| p.is_file())
}

/// Builds the wheel into `out` and prints where it is.
pub(crate) fn cmd_wheel(out: &Path) -> Result<ExitCode, CliError> {
    let manifest = manifest();
    if !manifest.is_file() {
        return Err(usage(format!(
            "{} not found: `wheel` builds the Python package of a phs-obsf checkout",
            manifest.display()
        )));
    }
    let maturin = on_path("maturin").ok_or_else(|| {
        usage(format!(
            "maturin not found on PATH: the wheel is built by maturin; install it with {INSTALL}"
        ))
    })?;
    if on_path("patchelf").is_none() {
        return Err(usage(format!(
            "patchelf not found on PATH: maturin needs it to bundle OpenBLAS into the wheel; \
             install both with {INSTALL}"
        )));
    }
    let status = Command::new(&maturin)
        .arg("build")
        .arg("--release")
        .args(["--auditwheel", "repair"])
        .arg("--manifest-path")
        .arg(&manifest)
        .arg("--out")
        .arg(out)
        .status()
        .map_err(|e| usage(format!("cannot run {}: {e}", maturin.display())))?;
    if !status.success() {
        return Err(usage(format!(
            "{} build failed ({status}); its messages are above",
            maturin.display()
        )));
    }
    println!("wheel written to {}", out.display());
    Ok(ExitCode::SUCCESS)
}
