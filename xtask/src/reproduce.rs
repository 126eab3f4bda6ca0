//! `reproduce`: every embedded config end to end, figures and `summary.md`.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use indicatif::ProgressBar;
use phs_lmi::design::DesignOptions;
use phs_pipeline::design::DesignSet;
use phs_pipeline::io::write_atomic;
use phs_pipeline::io::write_json;
use phs_pipeline::loaded::LoadedConfig;
use phs_pipeline::nonlinear_plant::{refusal_of, Refusal};
use phs_pipeline::point::StudyBase;
use phs_pipeline::records::DesignsFile;
use phs_pipeline::setup::Setup;
use phs_pipeline::simulation::SimOutcome;

use crate::common::{design_options, embedded, examples, progress};
use crate::error::CliError;
use crate::simulate::write_scenario;
use crate::sweep::{sweep_into, write_sweep_csv};
use crate::{report, tune};
use phs_pipeline::grid::{config_hash, SweepSpace};
use phs_pipeline::sweep::SweepPlan;
use phs_pipeline::PipelineError;

/// A config the method refuses: its name, file and the reason.
type Refused = (String, String, Refusal);

pub(crate) fn reproduce(out: &Path) -> Result<ExitCode, CliError> {
    let t_all = Instant::now();
    let mut configs = embedded()?;
    configs.extend(examples()?);
    let jobs = rayon::current_num_threads();
    let (setups, refusals) = set_up_or_refuse(configs, out)?;
    let pb = progress(setups.iter().map(work_units).sum(), "reproduce");
    let mut reports = Vec::new();
    let mut tunes = Vec::new();
    for setup in &setups {
        reports.push(reproduce_config(setup, out, jobs, &pb, &mut tunes)?);
    }
    pb.finish_and_clear();
    let mut md = report::summary_markdown(&reports);
    md.push_str(&refusals_markdown(&refusals));
    if !tunes.is_empty() {
        md.push_str(
            "\n## Tunes (`cargo xtask tune`, the paper's step \"tune Γ₁, Γ₂, Δ₁, Δ₂\")\n\n",
        );
        md.push_str(&tunes.join("\n"));
    }
    write_atomic(&out.join("summary.md"), md.as_bytes())?;
    let timings = report::timings_markdown(&reports, t_all.elapsed().as_secs_f64(), jobs);
    write_atomic(&out.join("timings.md"), timings.as_bytes())?;
    println!("{}", report::summary_table(&reports));
    for (name, _, r) in &refusals {
        println!("{name}: {r}");
    }
    println!(
        "wrote {}, {} and {} figure(s) in {}/figures ({:.1} s on {jobs} thread(s))",
        out.join("summary.md").display(),
        out.join("timings.md").display(),
        reports.iter().map(|r| r.figures.len()).sum::<usize>(),
        out.display(),
        t_all.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}

/// Each config made ready, or refused before any design (its `refusal.json` written).
fn set_up_or_refuse(
    configs: Vec<LoadedConfig>,
    out: &Path,
) -> Result<(Vec<Setup>, Vec<Refused>), CliError> {
    let mut setups = Vec::new();
    let mut refusals = Vec::new();
    for l in configs {
        if let Some(r) = refusal_of(&l)? {
            write_refusal(out, &l, &r)?;
            refusals.push((l.config.name.clone(), l.file.display().to_string(), r));
            continue;
        }
        setups.push(Setup::new(l)?);
    }
    Ok((setups, refusals))
}

/// The progress units of a config: its designs, scenarios, sweep points and tunes.
fn work_units(s: &Setup) -> u64 {
    let c = &s.loaded.config;
    let sweep_points: usize = c
        .sweep
        .keys()
        .map(|n| SweepSpace::of_config(&s.loaded, n).map_or(0, |sp| sp.len()))
        .sum();
    (c.observer.len() + c.designs.len()) as u64
        + c.simulation.as_ref().map_or(0, |s| s.scenarios.len()) as u64
        + sweep_points as u64
        + one_parameter_tunes(c).count() as u64
}

/// One config end to end under `out/NAME`: designs, scenarios (in parallel), sweeps, tunes
/// (their summaries appended to `tunes`) and figures.
fn reproduce_config(
    setup: &Setup,
    out: &Path,
    jobs: usize,
    pb: &ProgressBar,
    tunes: &mut Vec<String>,
) -> Result<report::ConfigReport, CliError> {
    let cfg = &setup.loaded.config;
    let dir = out.join(&cfg.name);
    pb.set_message(format!("{}: designs", cfg.name));
    let t0 = Instant::now();
    let set = setup.design_all(&design_options(Some(pb)));
    let design_wall = t0.elapsed().as_secs_f64();
    pb.inc((cfg.observer.len() + cfg.designs.len()) as u64);
    write_json(&dir.join("designs.json"), &DesignsFile::of(&set))?;
    pb.set_message(format!("{}: simulations", cfg.name));
    let sims = simulate_all(setup, &set, pb)?;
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
        let base = StudyBase::with_observers(
            setup,
            set.observers.clone(),
            &sw.scenario,
            DesignOptions::default(),
        );
        let recs = sweep_into(&base, &plan, jobs, &jsonl, pb)?;
        write_sweep_csv(&dir.join(format!("sweep_{sname}.csv")), &recs)?;
        sweeps.insert(sname.clone(), recs);
    }
    for (tname, tc) in one_parameter_tunes(cfg) {
        pb.set_message(format!("{}: tune {tname}", cfg.name));
        let _ = std::fs::remove_file(dir.join(format!("tune_{tname}.jsonl")));
        let svg = out
            .join("figures")
            .join(format!("{}_tune_{tname}.svg", cfg.name));
        let log = |l: &str| pb.suspend(|| eprintln!("{l}"));
        let topts = tune::TuneOptions {
            jobs,
            front_designs: false,
            from_shards: None,
        };
        let r = tune::tune_into(setup, &set.observers, tname, tc, topts, &dir, &svg, &log)?;
        pb.inc(1);
        let mut md = tune::summary_markdown(setup, &r);
        md.push_str(&sweep_comparison(cfg, tc, &sweeps));
        tunes.push(md);
    }
    pb.set_message(format!("{}: figures", cfg.name));
    let figs = report::figures(setup, &sims, &sweeps, &out.join("figures"))?;
    Ok(report::ConfigReport {
        name: cfg.name.clone(),
        file: setup.loaded.file.display().to_string(),
        set,
        sims,
        sweeps,
        figures: figs,
        design_wall,
    })
}

/// Every scenario of the config on its plant, in parallel.
fn simulate_all(
    setup: &Setup,
    set: &DesignSet,
    pb: &ProgressBar,
) -> Result<BTreeMap<String, Result<SimOutcome, PipelineError>>, CliError> {
    use rayon::prelude::*;
    let plant = setup.plant(None)?;
    let names: Vec<String> = setup
        .loaded
        .config
        .simulation
        .as_ref()
        .map(|s| s.scenarios.keys().cloned().collect())
        .unwrap_or_default();
    Ok(names
        .par_iter()
        .map(|n| {
            let r = setup.run_scenario(&plant, set, n, None);
            pb.inc(1);
            (n.clone(), r)
        })
        .collect())
}

/// `{out}/{name}/refusal.json`: the config, `"status": "refused"` and the reason. A refused
/// config gets no `designs.json` (no controller is designed).
fn write_refusal(out: &Path, l: &LoadedConfig, r: &Refusal) -> Result<(), PipelineError> {
    /// The record written for a refused config.
    #[derive(serde::Serialize)]
    struct RefusalRecord<'a> {
        config: String,
        status: &'static str,
        reason: String,
        eigenvalue: f64,
        eigenvalues: &'a [f64],
        direction: &'a [(String, f64)],
        x_star: &'a [(String, f64)],
    }
    let dir = out.join(&l.config.name);
    let _ = std::fs::remove_file(dir.join("designs.json"));
    let record = RefusalRecord {
        config: l.file.display().to_string(),
        status: "refused",
        reason: r.to_string(),
        eigenvalue: r.eigenvalue,
        eigenvalues: &r.eigenvalues,
        direction: &r.direction,
        x_star: &r.x,
    };
    write_json(&dir.join("refusal.json"), &record)
}

/// The summary's section on refused configs.
fn refusals_markdown(refusals: &[Refused]) -> String {
    if refusals.is_empty() {
        return String::new();
    }
    let mut s = String::from(
        "
## Refused (the paper's method does not apply at the operating point)

",
    );
    for (name, file, r) in refusals {
        s.push_str(&format!(
            "- `{name}` (`{file}`): {r}.
"
        ));
    }
    s
}

/// The config's `[tune.NAME]` tables of one parameter without a robustness set (`reproduce`
/// runs these, the two-objective ones included).
fn one_parameter_tunes(
    c: &phs_pipeline::config::Config,
) -> impl Iterator<Item = (&String, &phs_pipeline::config::TuneConfig)> {
    // A robust tune evaluates several loops per candidate: run by its own command
    // (docs/reproduction.md), not here.
    c.tune
        .iter()
        .filter(|(_, t)| t.params.len() == 1 && t.neighbourhood.is_none() && t.plants.is_empty())
}

/// "Best point of `[sweep.S]`: …" for the sweeps over the tune's parameter and scenario.
fn sweep_comparison(
    c: &phs_pipeline::config::Config,
    tc: &phs_pipeline::config::TuneConfig,
    sweeps: &BTreeMap<String, Vec<phs_pipeline::sweep::SweepRecord>>,
) -> String {
    let mut out = String::new();
    for (name, sw) in &c.sweep {
        if sw.param.as_deref() != Some(tc.params[0].path.as_str()) || sw.scenario != tc.scenario {
            continue;
        }
        let best = sweeps.get(name).and_then(|recs| {
            recs.iter()
                .filter_map(|r| Some((r.result.as_ref()?.settling_time?, r.value)))
                .min_by(|a, b| a.0.total_cmp(&b.0))
        });
        if let Some((t, v)) = best {
            out.push_str(&format!(
                "\nFor comparison, the best point of `[sweep.{name}]` ({} values): settling time {t:.6e} s at {v:e}.\n",
                sw.values.len()
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use phs_pipeline::point::PointResult;
    use phs_pipeline::sweep::SweepRecord;

    #[test]
    fn compares_a_tune_with_the_best_point_of_its_sweep() {
        let setup = crate::common::load(&crate::root().join("tests/data/small.toml")).unwrap();
        let cfg = &setup.loaded.config;
        let sw = &cfg.sweep["delta1"];
        let tc = phs_pipeline::config::TuneConfig {
            scenario: sw.scenario.clone(),
            params: vec![phs_pipeline::config::TuneParamConfig {
                path: sw.param.clone().unwrap(),
                range: [1e-3, 3e-2],
                scale: Default::default(),
                label: None,
            }],
            objective: Default::default(),
            constraints: vec![],
            budget: None,
            ..Default::default()
        };
        let rec = |index, value, t: Option<f64>| SweepRecord {
            index,
            param: sw.param.clone().unwrap(),
            value,
            result: Some(PointResult {
                settling_time: t,
                ..Default::default()
            }),
            ..Default::default()
        };
        let recs = vec![
            rec(0, 1e-3, Some(5.0)),
            rec(1, 3e-3, Some(4.0)),
            rec(2, 1e-2, None),
        ];
        let sweeps: BTreeMap<_, _> = [("delta1".to_string(), recs)].into_iter().collect();
        let s = sweep_comparison(cfg, &tc, &sweeps);
        assert!(
            s.contains("`[sweep.delta1]`") && s.contains("4.000000e0 s at 3e-3"),
            "{s}"
        );
        let mut other = tc.clone();
        other.scenario = "ft".into();
        assert!(sweep_comparison(cfg, &other, &sweeps).is_empty());
    }
}
