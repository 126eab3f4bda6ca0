//! `sweep`: one numeric config parameter over a list of values, in parallel and resumable.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use indicatif::ProgressBar;
use phs_examples::io::write_atomic;
use phs_examples::pipeline::{ObserverOutcome, Setup};
use phs_examples::runner::sweep_point;
use phs_examples::sweep::{parse_values, run_sweep, SweepRecord};
use phs_lmi::design::DesignOptions;

use crate::{load, progress, report};

/// Runs a sweep into `dir` (JSON lines, CSV, plots); returns its records.
#[allow(clippy::too_many_arguments)]
pub(crate) fn sweep_into(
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

pub(crate) fn write_sweep_csv(path: &Path, records: &[SweepRecord]) -> Result<(), String> {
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

pub(crate) fn cmd_sweep(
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
    let first = *values
        .first()
        .ok_or("the sweep has no values (give at least one)")?;
    // A wrong parameter path fails once, before any point runs.
    phs_examples::config::with_param(&setup.loaded, &param, first).map_err(|e| e.to_string())?;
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
            (Some(e), _) => eprintln!("  {param} = {:e}: FAILED: {e}", r.value),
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
