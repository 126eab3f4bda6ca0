//! What the commands share: the built-in configs and their baseline, configs loaded with their
//! warnings, the thread pool of a command, `-q`, design options with solver progress and the
//! progress bars.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use indicatif::{ProgressBar, ProgressStyle};
use phs_lmi::design::DesignOptions;
use phs_pipeline::load::{load_config, parse_config};
use phs_pipeline::loaded::LoadedConfig;
use phs_pipeline::setup::Setup;

use crate::error::{usage, CliError};
use crate::solver_progress;

/// The default configs, embedded so that `cargo xtask reproduce` needs no arguments.
pub const EMBEDDED: [(&str, &str); 2] = [
    (
        "configs/timoshenko.toml",
        include_str!("../../configs/timoshenko.toml"),
    ),
    ("configs/mems.toml", include_str!("../../configs/mems.toml")),
];

/// Nonlinear examples beyond the paper, run by `reproduce` after the embedded configs (not in
/// the regression baseline): a pendulum the method applies to, and a magnetic levitation it
/// must refuse.
pub const EXAMPLES: [(&str, &str); 2] = [
    (
        "configs/pendulum.toml",
        include_str!("../../configs/pendulum.toml"),
    ),
    (
        "configs/maglev.toml",
        include_str!("../../configs/maglev.toml"),
    ),
];

/// The regression baseline of the embedded configs.
pub const BASELINES: (&str, &str) = (
    "configs/baselines.toml",
    include_str!("../../configs/baselines.toml"),
);

static QUIET: AtomicBool = AtomicBool::new(false);

/// Sets `-q` for the whole run.
pub(crate) fn set_quiet(quiet: bool) {
    QUIET.store(quiet, Ordering::Relaxed);
}

pub(crate) fn with_pool<T: Send>(
    jobs: Option<usize>,
    f: impl FnOnce() -> Result<T, CliError> + Send,
) -> Result<T, CliError> {
    let n = jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    if n == 0 {
        return Err(usage("--jobs must be at least 1"));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .map_err(|e| usage(format!("cannot build a pool of {n} threads: {e}")))?
        .install(f)
}

/// The embedded configs; files they name (matrix sources) are relative to the current
/// directory.
pub(crate) fn embedded() -> Result<Vec<LoadedConfig>, CliError> {
    parse_embedded(&EMBEDDED)
}

/// [`EXAMPLES`], parsed.
pub(crate) fn examples() -> Result<Vec<LoadedConfig>, CliError> {
    parse_embedded(&EXAMPLES)
}

fn parse_embedded(files: &[(&str, &str)]) -> Result<Vec<LoadedConfig>, CliError> {
    files
        .iter()
        .map(|(p, text)| {
            let mut l = parse_config(text, Path::new(p))?;
            l.base_dir = PathBuf::from(".");
            Ok(l)
        })
        .collect()
}

/// Whether `-q` was given.
pub(crate) fn quiet() -> bool {
    QUIET.load(Ordering::Relaxed)
}

/// The design options of every command: the defaults, with solver progress on stderr unless
/// `-q` (as `bar`'s message when the command shows a bar).
pub(crate) fn design_options(bar: Option<&ProgressBar>) -> DesignOptions {
    DesignOptions {
        progress: solver_progress::observer(quiet(), bar),
        ..DesignOptions::default()
    }
}

pub(crate) fn load(path: &Path) -> Result<Setup, CliError> {
    let l = load_config(path)?;
    for w in phs_pipeline::validate::warnings(&l) {
        eprintln!("{w}");
    }
    Ok(Setup::new(l)?)
}

pub(crate) fn progress(total: u64, msg: &str) -> ProgressBar {
    if quiet() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(total);
    pb.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.set_message(msg.to_string());
    pb
}
