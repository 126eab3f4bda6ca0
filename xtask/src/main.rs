//! `cargo xtask …` — the project's command line: reproduce the paper, design, simulate, export,
//! sweep, regress.

mod plot;
mod report;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use phs_examples::config::{load_config, parse_config, LoadedConfig};
use phs_examples::io::{write_atomic, write_json};
use phs_examples::pipeline::{
    discretize_model, resolutions, DesignSet, ObserverOutcome, Setup, SimOutcome,
};
use phs_examples::regress::{format_drifts, Baselines, Tolerance};
use phs_examples::runner::{design_for, regress_measure, sim_metrics, sweep_point};
use phs_examples::sweep::{parse_values, run_sweep, SweepRecord};
use phs_lmi::design::DesignOptions;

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
    /// Sweep a numeric config parameter in parallel (JSON lines, resumable, summary CSV and plots).
    Sweep {
        /// Config file (TOML).
        #[arg(long)]
        config: PathBuf,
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
    },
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
enum ModelChoice {
    /// The model the controller is designed on.
    Design,
    /// The (finer) simulation plant.
    Plant,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Every numerical kernel runs sequentially: parallelism is across independent designs and
    // sweep points only, so the numbers do not depend on --jobs or on the machine's cores.
    faer::set_global_parallelism(faer::Par::Seq);
    let res = match cli.cmd {
        Cmd::Reproduce { out, jobs } => with_pool(jobs, || reproduce(&out)),
        Cmd::Design { config, out } => with_pool(None, || cmd_design(&config, &out)),
        Cmd::Simulate {
            config,
            design,
            out,
            scenario,
        } => with_pool(None, || {
            cmd_simulate(&config, design.as_deref(), &out, &scenario)
        }),
        Cmd::Export { config, model, out } => cmd_export(&config, model, &out),
        Cmd::Sweep {
            config,
            param,
            values,
            name,
            scenario,
            jobs,
            out,
        } => cmd_sweep(&config, param, values, name, scenario, jobs, &out),
        Cmd::Regress {
            bless,
            baseline,
            config,
        } => with_pool(None, || cmd_regress(bless, &baseline, &config)),
    };
    match res {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn with_pool<T: Send>(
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
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

fn embedded() -> Result<Vec<LoadedConfig>, String> {
    EMBEDDED
        .iter()
        .map(|(p, text)| {
            let mut l = parse_config(text, Path::new(p)).map_err(|e| e.to_string())?;
            l.base_dir = root().join("configs");
            Ok(l)
        })
        .collect()
}

fn load(path: &Path) -> Result<Setup, String> {
    let l = load_config(path).map_err(|e| e.to_string())?;
    Setup::new(l)
}

fn designs_json(set: &DesignSet) -> serde_json::Value {
    phs_examples::pipeline::designs_to_json(set)
}

fn cmd_design(config: &Path, out: &Path) -> Result<ExitCode, String> {
    let setup = load(config)?;
    let set = setup.design_all(&DesignOptions::default());
    write_json(out, &designs_json(&set))?;
    let mut code = ExitCode::SUCCESS;
    for (k, d) in &set.designs {
        match d {
            Ok(d) => println!(
                "{k}: certified (solver {:?}, {:.2} s){}",
                d.record.solver.status,
                d.record.solver.seconds,
                d.relax
                    .map(|r| format!(", relax t = {:.4}", r.t_used))
                    .unwrap_or_default()
            ),
            Err(e) => {
                eprintln!("{k}: FAILED: {e}");
                code = ExitCode::from(2);
            }
        }
    }
    println!("wrote {}", out.display());
    Ok(code)
}

/// Rebuilds a design set from a `design --out` file.
fn set_from_file(path: &Path) -> Result<DesignSet, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    phs_examples::pipeline::designs_from_json(&text, &path.display().to_string())
}

fn write_scenario(dir: &Path, name: &str, sim: &SimOutcome) -> Result<(), String> {
    write_atomic(
        &dir.join(format!("{name}.csv")),
        sim.trajectory.to_csv().as_bytes(),
    )?;
    let v = serde_json::json!({
        "scenario": name,
        "metrics": sim.metrics,
        "summary": sim_metrics(sim),
        "horizon": sim.horizon,
        "dt": sim.dt,
        "sim_seconds": sim.seconds,
    });
    write_json(&dir.join(format!("{name}.metrics.json")), &v)
}

fn cmd_simulate(
    config: &Path,
    design: Option<&Path>,
    out: &Path,
    only: &[String],
) -> Result<ExitCode, String> {
    let setup = load(config)?;
    let sim = setup.loaded.config.simulation.as_ref().ok_or_else(|| {
        setup
            .loaded
            .error("simulation", "the config has no [simulation] table")
            .to_string()
    })?;
    let names: Vec<String> = if only.is_empty() {
        sim.scenarios.keys().cloned().collect()
    } else {
        only.to_vec()
    };
    let set = match design {
        Some(p) => set_from_file(p)?,
        None => design_for(&setup, &names, &DesignOptions::default())?,
    };
    let plant = setup.plant(None)?;
    let mut code = ExitCode::SUCCESS;
    for name in &names {
        match setup.run_scenario(&plant, &set, name, None) {
            Ok(s) => {
                write_scenario(out, name, &s)?;
                println!("{name}: {} ({:.2} s)", report::settling_text(&s), s.seconds);
            }
            Err(e) => {
                eprintln!("{name}: FAILED: {e}");
                code = ExitCode::from(2);
            }
        }
    }
    Ok(code)
}

fn cmd_export(config: &Path, model: ModelChoice, out: &Path) -> Result<ExitCode, String> {
    let loaded = load_config(config).map_err(|e| e.to_string())?;
    let v = match resolutions(&loaded) {
        Some((dn, pn)) => {
            let n_d = match model {
                ModelChoice::Design => dn,
                ModelChoice::Plant => pn,
            };
            let d = discretize_model(&loaded, n_d)?.ok_or("not a BC-PHS model")?;
            phs_discretize::export_json(&d)
        }
        None => {
            if matches!(model, ModelChoice::Plant)
                && matches!(
                    loaded.config.model,
                    phs_examples::config::ModelConfig::Mems(_)
                )
            {
                return Err(format!(
                    "{}: model.mems: the MEMS plant is nonlinear (eq. (15)); only --model design (its linearization, eq. (16)) can be exported",
                    config.display()
                ));
            }
            let setup = Setup::new(loaded)?;
            let p = &setup.design.phs;
            let rows = |m: faer::MatRef<'_, f64>| phs_core::dense::to_rows(m);
            let mut v = serde_json::json!({
                "J": rows(p.j()), "R": rows(p.r()), "Q": rows(p.q()), "B": rows(p.b()),
                "A": rows(p.a().as_ref()), "C": rows(p.c().as_ref()),
            });
            for (k, m) in &setup.design.outputs {
                v[k] = serde_json::to_value(rows(m.as_ref())).unwrap_or_default();
            }
            if let Some((_, eq)) = &setup.mems {
                v["equilibrium"] = serde_json::to_value(eq).unwrap_or_default();
            }
            v
        }
    };
    write_json(out, &v)?;
    println!("wrote {}", out.display());
    Ok(ExitCode::SUCCESS)
}

fn progress(total: u64, msg: &str) -> ProgressBar {
    let pb = ProgressBar::new(total);
    pb.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.set_message(msg.to_string());
    pb
}

/// Runs a sweep into `dir` (JSON lines, CSV, plots); returns its records.
#[allow(clippy::too_many_arguments)]
fn sweep_into(
    setup: &Setup,
    observers: &BTreeMap<String, Result<ObserverOutcome, String>>,
    scenario: &str,
    param: &str,
    values: &[f64],
    jobs: usize,
    jsonl: &Path,
    pb: &ProgressBar,
) -> Result<Vec<SweepRecord>, String> {
    let opts = DesignOptions::default();
    let base_done = pb.position();
    let outcome = run_sweep(
        param,
        values,
        jobs,
        jsonl,
        |_, v| sweep_point(setup, observers, scenario, param, v, &opts),
        &|done, _| pb.set_position(base_done + done as u64),
    )?;
    if outcome.resumed > 0 {
        eprintln!(
            "{}: resumed {} finished point(s)",
            jsonl.display(),
            outcome.resumed
        );
    }
    Ok(outcome.records)
}

fn write_sweep_csv(path: &Path, records: &[SweepRecord]) -> Result<(), String> {
    let mut s =
        String::from("index,value,ok,settled,settling_time,overshoot,final_deviation_rel,error\n");
    for r in records {
        let m = r.result.as_ref().map(|v| &v["metrics"]);
        let num = |k: &str| {
            m.and_then(|m| m.get(k))
                .and_then(|v| v.as_f64())
                .map(|v| format!("{v:.9e}"))
                .unwrap_or_default()
        };
        let settled = m
            .and_then(|m| m.get("settled"))
            .and_then(|v| v.as_bool())
            .map(|b| b.to_string())
            .unwrap_or_default();
        let e = r
            .error
            .clone()
            .unwrap_or_default()
            .replace(['"', '\n'], "'");
        s.push_str(&format!(
            "{},{:e},{},{},{},{},{},\"{}\"\n",
            r.index,
            r.value,
            r.ok(),
            settled,
            num("settling_time"),
            num("overshoot"),
            num("final_deviation_rel"),
            e
        ));
    }
    write_atomic(path, s.as_bytes())
}

fn cmd_sweep(
    config: &Path,
    param: Option<String>,
    values: Option<String>,
    name: Option<String>,
    scenario: Option<String>,
    jobs: usize,
    out: &Path,
) -> Result<ExitCode, String> {
    let setup = load(config)?;
    let cfg = &setup.loaded.config;
    let sw = match &name {
        Some(n) => Some(cfg.sweep.get(n).ok_or_else(|| {
            setup
                .loaded
                .error(
                    "sweep",
                    format!(
                        "no sweep `{n}`; defined: {}",
                        cfg.sweep.keys().cloned().collect::<Vec<_>>().join(", ")
                    ),
                )
                .to_string()
        })?),
        None if cfg.sweep.len() == 1 => cfg.sweep.values().next(),
        None => None,
    };
    let param = param
        .or_else(|| sw.map(|s| s.param.clone()))
        .ok_or("--param is required (the config has no single [sweep.NAME])")?;
    let values = match values {
        Some(v) => parse_values(&v)?,
        None => sw.map(|s| s.values.clone()).ok_or("--values is required")?,
    };
    let scenario = scenario
        .or_else(|| sw.map(|s| s.scenario.clone()))
        .ok_or("--scenario is required (the config has no single [sweep.NAME])")?;
    // A wrong parameter path fails once, before any point runs.
    phs_examples::config::with_param(&setup.loaded, &param, values[0])
        .map_err(|e| e.to_string())?;
    let (obs, _) = phs_examples::runner::scenario_needs(&setup, &scenario)?;
    let opts = DesignOptions::default();
    let observers: BTreeMap<_, _> = [(obs.clone(), setup.design_observer(&obs, &opts))]
        .into_iter()
        .collect();
    let slug = phs_examples::pipeline::slug(&param);
    let jsonl = out.join(format!("sweep_{slug}.jsonl"));
    let pb = progress(values.len() as u64, &format!("sweep {param}"));
    let t0 = Instant::now();
    let records = sweep_into(
        &setup, &observers, &scenario, &param, &values, jobs, &jsonl, &pb,
    )?;
    pb.finish_and_clear();
    write_sweep_csv(&out.join(format!("sweep_{slug}.csv")), &records)?;
    let label = sw
        .and_then(|s| s.label.clone())
        .unwrap_or_else(|| param.clone());
    report::sweep_figures(
        out,
        &format!("{}_{slug}", cfg.name),
        &cfg.name,
        &label,
        &records,
        1.0,
        "t [s]",
        &cfg.simulation
            .as_ref()
            .map(|s| s.settle_signal.clone())
            .unwrap_or_default(),
    )?;
    let failed = records.iter().filter(|r| !r.ok()).count();
    println!(
        "{} points ({} failed) in {:.2} s on {jobs} job(s); wrote {}",
        records.len(),
        failed,
        t0.elapsed().as_secs_f64(),
        jsonl.display()
    );
    for r in &records {
        let st = r.result.as_ref().and_then(|v| v["settling_time"].as_f64());
        match (&r.error, st) {
            (Some(e), _) => println!("  {param} = {:e}: FAILED: {e}", r.value),
            (None, Some(t)) => println!("  {param} = {:e}: settling time {t:.4} s", r.value),
            (None, None) => println!("  {param} = {:e}: not settled within the horizon", r.value),
        }
    }
    Ok(if failed > 0 {
        ExitCode::from(2)
    } else {
        ExitCode::SUCCESS
    })
}

fn default_tolerances() -> BTreeMap<String, Tolerance> {
    [
        (
            "default",
            Tolerance {
                rel: 1e-3,
                abs: 1e-12,
            },
        ),
        (
            "settling_time",
            Tolerance {
                rel: 0.02,
                abs: 0.0,
            },
        ),
        (
            "overshoot",
            Tolerance {
                rel: 0.05,
                abs: 1e-3,
            },
        ),
        (
            "final_deviation_rel",
            Tolerance {
                rel: 0.05,
                abs: 1e-4,
            },
        ),
        (
            "margin.",
            Tolerance {
                rel: 0.05,
                abs: 1e-12,
            },
        ),
        (
            "matching_residual",
            Tolerance {
                rel: 0.0,
                abs: 1e-8,
            },
        ),
        (
            "norm_",
            Tolerance {
                rel: 0.02,
                abs: 0.0,
            },
        ),
        (
            "relax.",
            Tolerance {
                rel: 0.02,
                abs: 0.0,
            },
        ),
    ]
    .into_iter()
    .map(|(k, t)| (k.to_string(), t))
    .collect()
}

fn cmd_regress(bless: bool, baseline: &Path, configs: &[PathBuf]) -> Result<ExitCode, String> {
    let baseline = if baseline.is_relative() && !baseline.exists() {
        root().join(baseline)
    } else {
        baseline.to_path_buf()
    };
    let loaded: Vec<LoadedConfig> = if configs.is_empty() {
        embedded()?
    } else {
        configs
            .iter()
            .map(|c| load_config(c).map_err(|e| e.to_string()))
            .collect::<Result<_, _>>()?
    };
    let t0 = Instant::now();
    let mut measured = BTreeMap::new();
    for l in loaded {
        let name = l.file.display().to_string();
        let setup = Setup::new(l)?;
        let m = regress_measure(&setup, &DesignOptions::default())
            .map_err(|e| format!("{name}: {e}"))?;
        measured.extend(m);
    }
    println!(
        "regress: measured {} config(s) in {:.2} s",
        measured.len(),
        t0.elapsed().as_secs_f64()
    );
    if bless {
        let tolerances = Baselines::load(&baseline)
            .map(|b| b.tolerances)
            .unwrap_or_else(|_| default_tolerances());
        let b = Baselines {
            tolerances,
            metrics: measured,
        };
        write_atomic(&baseline, b.to_toml()?.as_bytes())?;
        println!("blessed {}", baseline.display());
        return Ok(ExitCode::SUCCESS);
    }
    let b = Baselines::load(&baseline)?;
    let drifts = b.compare(&measured);
    if drifts.is_empty() {
        let n: usize = measured
            .values()
            .flat_map(|s| s.values())
            .map(|m| m.len())
            .sum();
        println!(
            "regress: {n} metrics within tolerance of {}",
            baseline.display()
        );
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "regress: {} metric(s) drifted from {}:\n{}",
            drifts.len(),
            baseline.display(),
            format_drifts(&drifts)
        );
        eprintln!("(run `cargo xtask regress --bless` to accept the new values)");
        Ok(ExitCode::FAILURE)
    }
}

fn reproduce(out: &Path) -> Result<ExitCode, String> {
    let t_all = Instant::now();
    let configs = embedded()?;
    let jobs = rayon::current_num_threads();
    let mut setups = Vec::new();
    let mut total = 0u64;
    for l in configs {
        let s = Setup::new(l)?;
        let c = &s.loaded.config;
        total += (c.observer.len() + c.designs.len()) as u64;
        total += c.simulation.as_ref().map_or(0, |s| s.scenarios.len()) as u64;
        total += c.sweep.values().map(|s| s.values.len()).sum::<usize>() as u64;
        setups.push(s);
    }
    let pb = progress(total, "reproduce");
    let mut reports = Vec::new();
    for setup in &setups {
        let cfg = &setup.loaded.config;
        let dir = out.join(&cfg.name);
        pb.set_message(format!("{}: designs", cfg.name));
        let t0 = Instant::now();
        let set = setup.design_all(&DesignOptions::default());
        let design_wall = t0.elapsed().as_secs_f64();
        pb.inc((cfg.observer.len() + cfg.designs.len()) as u64);
        write_json(&dir.join("designs.json"), &designs_json(&set))?;
        pb.set_message(format!("{}: simulations", cfg.name));
        let plant = setup.plant(None)?;
        let names: Vec<String> = cfg
            .simulation
            .as_ref()
            .map(|s| s.scenarios.keys().cloned().collect())
            .unwrap_or_default();
        use rayon::prelude::*;
        let sims: BTreeMap<String, Result<SimOutcome, String>> = names
            .par_iter()
            .map(|n| {
                let r = setup.run_scenario(&plant, &set, n, None);
                pb.inc(1);
                (n.clone(), r)
            })
            .collect();
        for (n, s) in &sims {
            if let Ok(s) = s {
                write_scenario(&dir, n, s)?;
            }
        }
        let mut sweeps = BTreeMap::new();
        for (sname, sw) in &cfg.sweep {
            pb.set_message(format!("{}: sweep {sname}", cfg.name));
            let jsonl = dir.join(format!("sweep_{sname}.jsonl"));
            let _ = std::fs::remove_file(&jsonl);
            let recs = sweep_into(
                setup,
                &set.observers,
                &sw.scenario,
                &sw.param,
                &sw.values,
                jobs,
                &jsonl,
                &pb,
            )?;
            write_sweep_csv(&dir.join(format!("sweep_{sname}.csv")), &recs)?;
            sweeps.insert(sname.clone(), recs);
        }
        pb.set_message(format!("{}: figures", cfg.name));
        let figs = report::figures(setup, &sims, &sweeps, &out.join("figures"))?;
        reports.push(report::ConfigReport {
            name: cfg.name.clone(),
            file: setup.loaded.file.display().to_string(),
            set,
            sims,
            sweeps,
            figures: figs,
            design_wall,
        });
    }
    pb.finish_and_clear();
    let md = report::summary_markdown(&reports, t_all.elapsed().as_secs_f64(), jobs);
    write_atomic(&out.join("summary.md"), md.as_bytes())?;
    println!("{}", report::summary_table(&reports));
    println!(
        "wrote {} and {} figure(s) in {}/figures ({:.1} s on {jobs} thread(s))",
        out.join("summary.md").display(),
        reports.iter().map(|r| r.figures.len()).sum::<usize>(),
        out.display(),
        t_all.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}
