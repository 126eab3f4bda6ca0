//! The project's command line: reproduce the paper, design, simulate, export, sweep, tune,
//! regress, controller, and the Python wheel.
//!
//! Two binaries run it: `phs-obsf` (installed by `cargo install --path xtask`, works from any
//! directory: the built-in configs and baselines are embedded) and `xtask`, the in-repo front
//! door behind `cargo xtask`. Relative paths are relative to the current directory; nothing is
//! written outside the paths given on the command line (`--out`, `--baseline`, …).
//!
//! Each command is a module that maps its arguments onto phs-pipeline's operations and writes
//! what they return; `lib.rs` parses the command line, sets up the logger and dispatches.
//!
//! ## Layers
//!
//! A module names only modules of the layers below its own (checked by `tests/tests/tidy.rs`):
//!
//! ```text
//! commands:
//!     reproduce                                  — every built-in config end to end
//!     configs controller design export regress slurm sweep tune wheel
//!     simulate                                   — also the scenario files of reproduce
//!     report                                     — summaries, timings, figures of a config
//!     plot                                       — SVG figures
//! shared:
//!     common                                     — built-in configs, loading, pools, progress
//!     error                                      — CliError
//!     script_values solver_progress              — job-script values; solver progress lines
//! ```

mod common;
mod configs;
mod controller;
mod design;
mod error;
mod export;
mod plot;
mod regress;
mod report;
mod reproduce;
mod script_values;
mod simulate;
mod slurm;
mod solver_progress;
mod sweep;
mod tune;
mod wheel;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

use crate::common::with_pool;
pub use crate::common::{BASELINES, EMBEDDED, EXAMPLES};

#[derive(Parser)]
#[command(
    name = "phs-obsf",
    version,
    about = "Design, certify and simulate OBSF controllers for port-Hamiltonian systems (Toledo et al.)"
)]
struct Cli {
    /// No progress on stderr (solver iterations, progress bars).
    #[arg(short, long, global = true)]
    quiet: bool,
    /// Solver traces on stderr: `-v` one line per interior-point / Newton iteration, `-vv` also
    /// the inner steps (CG refinement of the structured solver).
    #[arg(short, long, global = true, action = clap::ArgAction::Count, conflicts_with = "quiet")]
    verbose: u8,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run every embedded default config: designs, certificates, simulations, sweeps, figures
    /// and results/summary.md.
    Reproduce {
        /// Output directory.
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Design every `[designs.NAME]` of a config and write {"designs": {NAME: record}}.
    Design {
        /// Config file (TOML).
        #[arg(long)]
        config: PathBuf,
        /// Output JSON file.
        #[arg(long)]
        out: PathBuf,
    },
    /// Simulate the scenarios of a config (CSV series + metrics JSON per scenario).
    Simulate {
        /// Config file (TOML).
        #[arg(long)]
        config: PathBuf,
        /// Re-use the designs of a `design --out` file instead of designing again.
        #[arg(long)]
        design: Option<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Only these scenarios (repeatable; default: all).
        #[arg(long)]
        scenario: Vec<String>,
    },
    /// Export the design model or the simulation plant as JSON (J, R, Q, B, A, C, named outputs).
    Export {
        /// Config file (TOML).
        #[arg(long)]
        config: PathBuf,
        /// Which model.
        #[arg(long, value_enum, default_value = "design")]
        model: export::ModelChoice,
        /// Output JSON file.
        #[arg(long)]
        out: PathBuf,
    },
    /// Sweep numeric config parameters in parallel (JSON lines, resumable, summary CSV and
    /// plots); `--shard K/N` runs one share, `sweep merge DIR` combines the shards.
    #[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
    Sweep {
        #[command(subcommand)]
        action: Option<sweep::SweepAction>,
        #[command(flatten)]
        args: sweep::SweepArgs,
    },
    /// Search design parameters for the best certified closed loop of a scenario (parallel
    /// grid-and-refine; resumable JSON lines, best design JSON, summary and SVG figure).
    Tune {
        /// Config file (TOML).
        #[arg(long)]
        config: PathBuf,
        #[command(flatten)]
        args: tune::TuneArgs,
        /// Worker threads (the result does not depend on it).
        #[arg(long, default_value_t = 1)]
        jobs: usize,
        /// Output directory.
        #[arg(long, default_value = "results/tune")]
        out: PathBuf,
    },
    /// Write a Slurm job array (one shard per task) and a merge job for a `[sweep.NAME]`;
    /// `--submit` submits them with sbatch.
    Slurm(slurm::SlurmArgs),
    /// Recompute the [regress] designs and closed loops and compare with a baseline; non-zero
    /// exit on drift.
    Regress {
        /// Rewrite the baseline with the measured values.
        #[arg(long)]
        bless: bool,
        /// Baseline file (default: `baselines.toml` next to the first --config; for the
        /// embedded configs, the embedded baseline, and `configs/baselines.toml` in the current
        /// directory for --bless).
        #[arg(long)]
        baseline: Option<PathBuf>,
        /// Configs to check (default: the embedded ones).
        #[arg(long)]
        config: Vec<PathBuf>,
    },
    /// Discretize a certified design for a sample time and write it for a processor (C99,
    /// JSON, npz) with its discrete certificate; `--sample-times` runs the sample-rate study.
    Controller(controller::ControllerArgs),
    /// The built-in configs (the ones `reproduce` runs) and their baseline.
    Configs {
        #[command(subcommand)]
        cmd: ConfigsCmd,
    },
    /// Build the Python package (crates/phs-py) as a self-contained wheel with maturin: release,
    /// abi3 (CPython >= 3.9), OpenBLAS bundled (needs maturin and patchelf on PATH:
    /// `pip install "maturin[patchelf]"`).
    Wheel {
        /// Output directory of the wheel.
        #[arg(long, default_value = "target/wheels")]
        out: PathBuf,
    },
}

#[derive(Subcommand)]
enum ConfigsCmd {
    /// List the built-in files.
    List,
    /// Write the built-in configs and baselines.toml into DIR for editing.
    Export {
        /// Target directory (created if needed).
        dir: PathBuf,
        /// Overwrite existing files.
        #[arg(long)]
        force: bool,
    },
}

/// Parses the command line and runs the command, named `cargo xtask` in help and errors.
pub fn run() -> ExitCode {
    run_as("cargo xtask")
}

/// Parses the command line and runs the command; `name` is how help and errors call the
/// program (the body of both binaries).
pub fn run_as(name: &'static str) -> ExitCode {
    let mut command = Cli::command().name(name).bin_name(name);
    let matches = match command.try_get_matches_from_mut(std::env::args_os()) {
        Ok(m) => m,
        Err(e) => return clap_exit(&e),
    };
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => return clap_exit(&e.format(&mut command)),
    };
    common::set_quiet(cli.quiet);
    init_logger(cli.quiet, cli.verbose);
    // Every numerical kernel runs sequentially (OpenBLAS pinned to one thread whatever
    // OPENBLAS_NUM_THREADS says, faer sequential): parallelism is across independent designs
    // and sweep points only, on pools sized from --jobs, so the numbers do not depend on the
    // environment or on the machine's cores.
    phs_lmi::threads::sequential_kernels();
    let res = match cli.cmd {
        Cmd::Reproduce { out, jobs } => with_pool(jobs, || reproduce::reproduce(&out)),
        Cmd::Design { config, out } => with_pool(None, || design::cmd_design(&config, &out)),
        Cmd::Simulate {
            config,
            design,
            out,
            scenario,
        } => with_pool(None, || {
            simulate::cmd_simulate(&config, design.as_deref(), &out, &scenario)
        }),
        Cmd::Export { config, model, out } => export::cmd_export(&config, model, &out),
        Cmd::Sweep {
            action: Some(sweep::SweepAction::Merge { dir, sweep, out }),
            ..
        } => sweep::cmd_merge(&dir, sweep.as_deref(), out.as_deref()),
        Cmd::Sweep { action: None, args } => sweep::cmd_sweep(args),
        Cmd::Slurm(args) => slurm::cmd_slurm(&args),
        Cmd::Tune {
            config,
            args,
            jobs,
            out,
        } => tune::cmd_tune(&config, args, jobs, &out),
        Cmd::Regress {
            bless,
            baseline,
            config,
        } => with_pool(None, || {
            regress::cmd_regress(bless, baseline.as_deref(), &config)
        }),
        Cmd::Controller(args) => with_pool(None, || controller::cmd_controller(&args)),
        Cmd::Configs { cmd } => match cmd {
            ConfigsCmd::List => configs::cmd_list(),
            ConfigsCmd::Export { dir, force } => configs::cmd_export(&dir, force),
        },
        Cmd::Wheel { out } => wheel::cmd_wheel(&out),
    };
    match res {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// What clap's own exit would do, but with the statuses of the README: `--help` and `--version`
/// print on stdout and exit 0; an argument the parser refuses (unknown, missing, malformed, out of
/// range) is an error on stderr with status 1, as every other usage error (clap exits 2, which
/// here means "some point failed").
fn clap_exit(e: &clap::Error) -> ExitCode {
    // A closed stdout or stderr leaves nothing to report to.
    let _ = e.print();
    if e.use_stderr() {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}

/// The `log` records of the numerical crates on stderr, at the level `-v` gives (`-v` debug,
/// `-vv` trace; warnings otherwise, nothing with `-q`). Written here rather than taken from
/// env_logger: the level comes from the command line only, and a record is one plain line.
fn init_logger(quiet: bool, verbose: u8) {
    struct Stderr;
    impl log::Log for Stderr {
        fn enabled(&self, m: &log::Metadata<'_>) -> bool {
            m.level() <= log::max_level()
        }
        fn log(&self, r: &log::Record<'_>) {
            if self.enabled(r.metadata()) {
                eprintln!("[{} {}] {}", r.level(), r.target(), r.args());
            }
        }
        fn flush(&self) {}
    }
    let level = match (quiet, verbose) {
        (true, _) => log::LevelFilter::Off,
        (false, 0) => log::LevelFilter::Warn,
        (false, 1) => log::LevelFilter::Debug,
        (false, _) => log::LevelFilter::Trace,
    };
    if log::set_logger(&Stderr).is_ok() {
        log::set_max_level(level);
    }
}

/// The workspace root, for tests that read the checkout's files (`tests/data/…`).
#[cfg(test)]
pub(crate) fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(std::path::Path::to_path_buf)
        .unwrap_or_default()
}
