//! `reproduce`: every embedded config end to end, figures and `summary.md`.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use phs_examples::io::write_atomic;
use phs_examples::io::write_json;
use phs_examples::pipeline::{Setup, SimOutcome};
use phs_lmi::design::DesignOptions;

use crate::simulate::write_scenario;
use crate::sweep::{sweep_into, write_sweep_csv};
use crate::{designs_json, embedded, progress, report};
use phs_examples::grid::{config_hash, SweepSpace};
use phs_examples::sweep::SweepPlan;

pub(crate) fn reproduce(out: &Path) -> Result<ExitCode, String> {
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
        total += c
            .sweep
            .keys()
            .map(|n| SweepSpace::of_config(&s.loaded, n).map_or(0, |sp| sp.len()))
            .sum::<usize>() as u64;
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
            let space = SweepSpace::of_config(&setup.loaded, sname)?;
            let hash = config_hash(&setup.loaded.source, &sw.scenario, &space);
            let plan = SweepPlan::all(&space, hash);
            let recs = sweep_into(
                setup,
                &set.observers,
                &sw.scenario,
                &plan,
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
