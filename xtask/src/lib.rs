//! `cargo xtask …` — the project's command line: reproduce the paper, design, simulate, export,
//! sweep, regress.

mod design;
mod export;
mod plot;
mod regress;
mod report;
mod reproduce;
mod simulate;
mod slurm;
mod sweep;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use phs_examples::config::{load_config, parse_config, LoadedConfig};
use phs_examples::pipeline::{DesignSet, Setup};

/// The default configs, embedded so that `cargo xtask reproduce` needs no arguments.
pub const EMBEDDED: [(&str, &str); 2] = [
    (
        "configs/timoshenko.toml",
        include_str!("../../configs/timoshenko.toml"),
    ),
    ("configs/mems.toml", include_str!("../../configs/mems.toml")),
];

#[derive(Parser)]
#[command(
    name = "cargo xtask",
    about = "Design, certify and simulate OBSF controllers for port-Hamiltonian systems (Toledo et al.)"
)]
struct Cli {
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
        model: ModelChoice,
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
        /// Config file (TOML).
        #[arg(long, required = true)]
        config: Option<PathBuf>,
        /// Dotted path of the parameter (e.g. feedback.lmi.Delta1.identity); default: the
        /// config's `[sweep.NAME]` given by --name (or its only sweep).
        #[arg(long)]
        param: Option<String>,
        /// Comma-separated values v1,v2,…
        #[arg(long)]
        values: Option<String>,
        /// A `[sweep.NAME]` of the config providing param, values and scenario.
        #[arg(long)]
        name: Option<String>,
        /// Scenario to run at each point (default: the sweep's).
        #[arg(long)]
        scenario: Option<String>,
        /// Worker threads.
        #[arg(long, default_value_t = 1)]
        jobs: usize,
        /// Output directory.
        #[arg(long, default_value = "results/sweep")]
        out: PathBuf,
        /// Run only shard K of N (K from 0) into its own `…shard-K-of-N.jsonl`; default:
        /// SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT when set.
        #[arg(long, value_name = "K/N")]
        shard: Option<String>,
    },
    /// Write a Slurm job array (one shard per task) and a merge job for a `[sweep.NAME]`;
    /// `--submit` submits them with sbatch.
    Slurm(slurm::SlurmArgs),
    /// Recompute the embedded configs' [regress] designs and closed loops and compare with
    /// configs/baselines.toml; non-zero exit on drift.
    Regress {
        /// Rewrite the baseline with the measured values.
        #[arg(long)]
        bless: bool,
        /// Baseline file.
        #[arg(long, default_value = "configs/baselines.toml")]
        baseline: PathBuf,
        /// Configs to check (default: the embedded ones).
        #[arg(long)]
        config: Vec<PathBuf>,
    },
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum ModelChoice {
    /// The model the controller is designed on.
    Design,
    /// The (finer) simulation plant.
    Plant,
}

/// Parses the command line and runs the command (the body of both binaries).
pub fn run() -> ExitCode {
    let cli = Cli::parse();
    // Every numerical kernel runs sequentially: parallelism is across independent designs and
    // sweep points only, so the numbers do not depend on --jobs or on the machine's cores.
    faer::set_global_parallelism(faer::Par::Seq);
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
        Cmd::Sweep {
            action: None,
            config,
            param,
            values,
            name,
            scenario,
            jobs,
            out,
            shard,
        } => sweep::cmd_sweep(
            &config.unwrap_or_default(),
            param,
            values,
            name,
            scenario,
            jobs,
            &out,
            shard.as_deref(),
        ),
        Cmd::Slurm(args) => slurm::cmd_slurm(&args),
        Cmd::Regress {
            bless,
            baseline,
            config,
        } => with_pool(None, || regress::cmd_regress(bless, &baseline, &config)),
    };
    match res {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

pub(crate) fn with_pool<T: Send>(
    jobs: Option<usize>,
    f: impl FnOnce() -> Result<T, String> + Send,
) -> Result<T, String> {
    let n = jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    if n == 0 {
        return Err("--jobs must be at least 1".into());
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .map_err(|e| format!("cannot build a pool of {n} threads: {e}"))?
        .install(f)
}

/// The workspace root (configs and results are relative to it for embedded configs).
pub(crate) fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

pub(crate) fn embedded() -> Result<Vec<LoadedConfig>, String> {
    EMBEDDED
        .iter()
        .map(|(p, text)| {
            let mut l = parse_config(text, Path::new(p)).map_err(|e| e.to_string())?;
            l.base_dir = root().join("configs");
            Ok(l)
        })
        .collect()
}

pub(crate) fn load(path: &Path) -> Result<Setup, String> {
    let l = load_config(path).map_err(|e| e.to_string())?;
    Setup::new(l)
}

pub(crate) fn designs_json(set: &DesignSet) -> serde_json::Value {
    phs_examples::pipeline::designs_to_json(set)
}

pub(crate) fn progress(total: u64, msg: &str) -> ProgressBar {
    let pb = ProgressBar::new(total);
    pb.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.set_message(msg.to_string());
    pb
}
