//! `sweep`: config parameters over a list of values, a grid or a points file, in parallel and
//! resumable; `--shard K/N` runs one share of the points (see `phs_pipeline::shard`), and
//! `sweep merge DIR` turns a complete set of shards into the outputs of a one-machine run.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::Subcommand;
use indicatif::ProgressBar;
use phs_lmi::design::DesignOptions;
use phs_pipeline::grid::{config_hash, describe_point, SweepRequest};
use phs_pipeline::io::{write_atomic, write_json};
use phs_pipeline::metrics::MetricValue;
use phs_pipeline::point::StudyBase;
use phs_pipeline::shard::{merge_dir, Shard, ShardManifest};
use phs_pipeline::sweep::{self, parse_values, SweepPlan, SweepRecord};

use crate::common::{load, progress};
use crate::error::{usage, CliError};
use crate::report;
use phs_pipeline::PipelineError;

/// `sweep merge`.
#[derive(Subcommand)]
pub(crate) enum SweepAction {
    /// Check the shard files of a directory (every point exactly once, one config hash) and
    /// write the CSV, summary and figures of the whole sweep.
    Merge {
        /// Directory holding the `sweep_SLUG.shard-K-of-N.{json,jsonl}` files.
        dir: PathBuf,
        /// The sweep's slug, when the directory holds shards of several sweeps.
        #[arg(long)]
        sweep: Option<String>,
        /// Output directory (default: DIR).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// Runs a sweep plan into `jsonl`, the progress on `pb`; returns its records.
pub(crate) fn sweep_into(
    base: &StudyBase,
    plan: &SweepPlan,
    jobs: usize,
    jsonl: &Path,
    pb: &ProgressBar,
) -> Result<Vec<SweepRecord>, CliError> {
    let base_done = pb.position();
    let outcome = sweep::run(base, plan, jobs, jsonl, &|done, _, _| {
        pb.set_position(base_done + done as u64)
    })?;
    if outcome.resumed > 0 {
        eprintln!(
            "{}: resumed {} finished point(s)",
            jsonl.display(),
            outcome.resumed
        );
    }
    Ok(outcome.records)
}

/// The summary CSV: one row per point (`index,value,…` for one parameter, `index,PATH…,…` for
/// several).
pub(crate) fn write_sweep_csv(path: &Path, records: &[SweepRecord]) -> Result<(), CliError> {
    let params: Vec<String> = match records.first() {
        Some(r) if r.point.len() > 1 => r.point.iter().map(|(p, _)| p.clone()).collect(),
        _ => vec!["value".into()],
    };
    let mut s = format!(
        "index,{},ok,settled,settling_time,overshoot,final_deviation_rel,error\n",
        params.join(",")
    );
    for r in records {
        let m = r.result.as_ref().map(|v| &v.metrics);
        let num = |k: &str| {
            m.and_then(|m| m.get(k))
                .and_then(MetricValue::as_f64)
                .map(|v| format!("{v:.9e}"))
                .unwrap_or_default()
        };
        let settled = match m.and_then(|m| m.get("settled")) {
            Some(MetricValue::Flag(b)) => b.to_string(),
            _ => String::new(),
        };
        let e = r
            .error
            .clone()
            .unwrap_or_default()
            .replace(['"', '\n'], "'");
        let coords: Vec<String> = if r.point.len() > 1 {
            r.point.iter().map(|(_, v)| format!("{v:e}")).collect()
        } else {
            vec![format!("{:e}", r.value)]
        };
        s.push_str(&format!(
            "{},{},{},{},{},{},{},\"{}\"\n",
            r.index,
            coords.join(","),
            r.ok(),
            settled,
            num("settling_time"),
            num("overshoot"),
            num("final_deviation_rel"),
            e
        ));
    }
    Ok(write_atomic(path, s.as_bytes())?)
}

/// The shard to run: `--shard K/N`, else the Slurm array task's, else none.
fn shard_of(spec: Option<&str>) -> Result<Option<Shard>, CliError> {
    if let Some(s) = spec {
        return Ok(Some(Shard::parse(s).map_err(PipelineError::from)?));
    }
    match Shard::from_slurm(|v| std::env::var(v).ok()) {
        Some(Ok(s)) => {
            eprintln!(
                "sweep: shard {}/{} from SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT",
                s.k, s.n
            );
            Ok(Some(s))
        }
        Some(Err(e)) => Err(PipelineError::from(e).into()),
        None => Ok(None),
    }
}

// The command-line form of a sweep (a comment, not a doc comment, which clap would take for
// the `sweep` command's description).
#[derive(clap::Args)]
pub(crate) struct SweepArgs {
    /// Config file (TOML).
    #[arg(long, required = true)]
    pub config: Option<PathBuf>,
    /// Dotted path of the parameter (e.g. feedback.lmi.Delta1.identity); default: the
    /// config's `[sweep.NAME]` given by --name (or its only sweep).
    #[arg(long)]
    pub param: Option<String>,
    /// Comma-separated values v1,v2,… (the first may be negative: `--values -1,0,1`).
    #[arg(long, allow_hyphen_values = true)]
    pub values: Option<String>,
    /// A `[sweep.NAME]` of the config providing param, values and scenario.
    #[arg(long)]
    pub name: Option<String>,
    /// Scenario to run at each point (default: the sweep's).
    #[arg(long)]
    pub scenario: Option<String>,
    /// Worker threads.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Output directory.
    #[arg(long, default_value = "results/sweep")]
    pub out: PathBuf,
    /// Run only shard K of N (K from 0) into its own `…shard-K-of-N.jsonl`; default:
    /// SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT when set.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
}

pub(crate) fn cmd_sweep(args: SweepArgs) -> Result<ExitCode, CliError> {
    let SweepArgs {
        config,
        param,
        values,
        name,
        scenario,
        jobs,
        out,
        shard,
    } = args;
    let (config, out) = (config.unwrap_or_default(), out.as_path());
    let shard = shard.as_deref();
    let setup = load(&config)?;
    let shard = shard_of(shard)?;
    let values = values.as_deref().map(parse_values).transpose()?;
    let sw = SweepRequest {
        param,
        values,
        name,
        scenario,
    }
    .resolve(&setup)?;
    let cfg = &setup.loaded.config;
    let manifest = ShardManifest {
        slug: sw.slug.clone(),
        config_name: cfg.name.clone(),
        config_hash: config_hash(&setup.loaded.source, &sw.scenario, &sw.space),
        scenario: sw.scenario.clone(),
        label: sw.label.clone(),
        signal: cfg
            .simulation
            .as_ref()
            .map(|s| s.settle_signal.clone())
            .unwrap_or_default(),
        space: sw.space.clone(),
        shard_k: shard.map_or(0, |s| s.k),
        shard_n: shard.map_or(0, |s| s.n),
    };
    let t0 = Instant::now();
    let base = StudyBase::new(&setup, &sw.scenario, DesignOptions::default())?;
    // Only this run's indices are listed (a shard of a large grid never lists the whole grid).
    let plan = SweepPlan {
        space: &sw.space,
        indices: shard.unwrap_or(Shard::ALL).indices(sw.space.len()),
        config_hash: manifest.config_hash.clone(),
        exclusive: shard.is_some(),
    };
    let jsonl = match shard {
        Some(_) => {
            write_json(&out.join(manifest.file_name()), &manifest)?;
            out.join(manifest.jsonl_name())
        }
        None => out.join(format!("{}.jsonl", manifest.stem())),
    };
    let what = match shard {
        Some(s) => format!("sweep {} [{}]", sw.slug, s.tag()),
        None => format!("sweep {}", sw.label),
    };
    let pb = progress(plan.indices.len() as u64, &what);
    let records = sweep_into(&base, &plan, jobs, &jsonl, &pb)?;
    pb.finish_and_clear();
    if shard.is_none() {
        write_outputs(out, &manifest, &records)?;
    }
    print_records(&records, t0, jobs, &jsonl);
    Ok(exit_code(&records))
}

/// `sweep merge DIR`.
pub(crate) fn cmd_merge(
    dir: &Path,
    sweep: Option<&str>,
    out: Option<&Path>,
) -> Result<ExitCode, CliError> {
    let t0 = Instant::now();
    let merged = merge_dir(dir, sweep).map_err(|e| PipelineError::file(dir, e))?;
    let out = out.unwrap_or(dir);
    let m = &merged.manifest;
    let mut all = String::new();
    for r in &merged.records {
        all.push_str(&serde_json::to_string(r).map_err(|e| usage(e.to_string()))?);
        all.push('\n');
    }
    let jsonl = out.join(format!("{}.jsonl", m.stem()));
    write_atomic(&jsonl, all.as_bytes())?;
    write_outputs(out, m, &merged.records)?;
    println!(
        "merged {} shard file(s) of {} ({} points, config hash {})",
        merged.files.len(),
        m.stem(),
        merged.records.len(),
        m.config_hash
    );
    print_machines(&merged.records);
    print_records(&merged.records, t0, 1, &jsonl);
    Ok(exit_code(&merged.records))
}

/// The CSV, the markdown summary and the figures of a whole sweep (a one-machine run and a
/// merge write the same bytes for the same records).
fn write_outputs(out: &Path, m: &ShardManifest, records: &[SweepRecord]) -> Result<(), CliError> {
    write_sweep_csv(&out.join(format!("{}.csv", m.stem())), records)?;
    write_atomic(
        &out.join(format!("{}.md", m.stem())),
        summary_markdown(m, records).as_bytes(),
    )?;
    report::sweep_figures(
        out,
        &format!("{}_{}", m.config_name, m.slug),
        &m.config_name,
        &m.label,
        records,
        1.0,
        "t [s]",
        &m.signal,
    )
}

/// The sweep's summary (no timings: it depends only on the records' numbers and provenance).
fn summary_markdown(m: &ShardManifest, records: &[SweepRecord]) -> String {
    let mut s = String::new();
    let failed = records.iter().filter(|r| !r.ok()).count();
    let _ = writeln!(s, "# Sweep `{}` of `{}`\n", m.slug, m.config_name);
    let _ = writeln!(
        s,
        "Scenario `{}`, {} point(s) over {}, {failed} failed; config hash `{}`.\n",
        m.scenario,
        records.len(),
        m.space
            .params
            .iter()
            .map(|p| format!("`{p}`"))
            .collect::<Vec<_>>()
            .join(", "),
        m.config_hash
    );
    let cols: Vec<String> = m.space.params.iter().map(|p| format!("`{p}`")).collect();
    let _ = writeln!(
        s,
        "| index | {} | settling time of {} [s] | overshoot | error |",
        cols.join(" | "),
        m.signal
    );
    let _ = writeln!(s, "|---|{}---|---|---|", "---|".repeat(cols.len()));
    for r in records {
        let res = r.result.as_ref();
        let st = res
            .and_then(|v| v.settling_time)
            .map(|t| format!("{t:.6}"))
            .unwrap_or_else(|| {
                if r.ok() {
                    "not settled".into()
                } else {
                    "—".into()
                }
            });
        let ov = res
            .and_then(|v| v.metrics.get("overshoot"))
            .and_then(MetricValue::as_f64)
            .map(|o| format!("{:.2} %", 100.0 * o))
            .unwrap_or_else(|| "—".into());
        let coords: Vec<String> = m
            .space
            .point(r.index)
            .unwrap_or_default()
            .iter()
            .map(|v| phs_pipeline::matexpr::fmt_num(*v))
            .collect();
        let err = r
            .error
            .as_deref()
            .map(|e| e.replace(['|', '\n'], " "))
            .unwrap_or_default();
        let _ = writeln!(
            s,
            "| {} | {} | {st} | {ov} | {err} |",
            r.index,
            coords.join(" | ")
        );
    }
    s
}

/// The hosts and CPU features of the records, with a warning when the CPU features differ.
fn print_machines(records: &[SweepRecord]) {
    let mut hosts: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
    for r in records {
        hosts
            .entry(r.cpu.as_deref().unwrap_or("unknown CPU features"))
            .or_default()
            .insert(r.host.as_deref().unwrap_or("unknown host"));
    }
    for (cpu, h) in &hosts {
        let h: Vec<&str> = h.iter().copied().collect();
        println!("computed with {cpu} kernels on {}", h.join(", "));
    }
    if hosts.len() > 1 {
        println!(
            "warning: the points were computed with different CPU features; results are \
             bit-identical only between machines with the same features"
        );
    }
}

fn print_records(records: &[SweepRecord], t0: Instant, jobs: usize, jsonl: &Path) {
    let failed = records.iter().filter(|r| !r.ok()).count();
    println!(
        "{} points ({} failed) in {:.2} s on {jobs} job(s); wrote {}",
        records.len(),
        failed,
        t0.elapsed().as_secs_f64(),
        jsonl.display()
    );
    for r in records {
        let id = if r.point.len() > 1 {
            describe_point(&r.point)
        } else {
            format!("{} = {:e}", r.param, r.value)
        };
        let st = r.result.as_ref().and_then(|v| v.settling_time);
        match (&r.error, st) {
            (Some(e), _) => eprintln!("  {id}: FAILED: {e}"),
            (None, Some(t)) => println!("  {id}: settling time {t:.4} s"),
            (None, None) => println!("  {id}: not settled within the horizon"),
        }
    }
}

fn exit_code(records: &[SweepRecord]) -> ExitCode {
    if records.iter().any(|r| !r.ok()) {
        ExitCode::from(2)
    } else {
        ExitCode::SUCCESS
    }
}
