//! `tune`: the search of design parameters for the best certified closed loop of a scenario
//! (phs-pipeline's `tune` engine), its files (evaluations, best design, summary, figure) and the
//! progress lines.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use phs_lmi::design::DesignOptions;
use phs_pipeline::config::{
    TuneConfig, TuneNeighbourhood, TuneObjective, TuneParamConfig, TuneScale,
};
use phs_pipeline::design::ObserverOutcome;
use phs_pipeline::io::{write_atomic, write_json};
use phs_pipeline::loaded::named;
use phs_pipeline::measure::Measured;
use phs_pipeline::point::StudyBase;
use phs_pipeline::records::DesignsFile;
use phs_pipeline::setup::Setup;
use phs_pipeline::shard::Shard;
use phs_pipeline::tune::{
    design_at, fragile, pareto, search, sensitivity, Evaluation, Evaluator, RobustContext, Search,
    SearchStatus, SensitivityRow, ShardRole, ShardedRounds, Standing, TuneError, TuneOutcome,
    TuneProgress, TuneSpec,
};
use plotters::style::RGBColor;

use crate::common::load;
use crate::error::{usage, CliError};
use crate::plot::{self, Figure, Group, Shape};
use phs_pipeline::PipelineError;
use serde::de::IntoDeserializer;
use serde::Deserialize;

mod front;

// The command-line form of a tune (each given flag overrides the `[tune.NAME]` table); a
// comment, not a doc comment, which clap would take for the `tune` command's description.
#[derive(clap::Args)]
pub(crate) struct TuneArgs {
    /// A `[tune.NAME]` of the config (default: its only one); flags override its keys.
    #[arg(long)]
    pub name: Option<String>,
    /// Dotted path of a parameter (repeatable, one --range each).
    #[arg(long)]
    pub param: Vec<String>,
    /// Range `lo,hi[,log|linear]` of the --param at the same position (log by default); `lo`
    /// may be negative (`--range -0.05,0.05,linear`).
    #[arg(long, allow_hyphen_values = true)]
    pub range: Vec<String>,
    /// Scenario designed and simulated at each evaluation.
    #[arg(long)]
    pub scenario: Option<String>,
    /// settling_time (default), overshoot, iae or ise.
    #[arg(long)]
    pub objective: Option<String>,
    /// Constraint such as "overshoot <= 0.1" or "closed_loop_margin >= 0.05" (repeatable).
    #[arg(long)]
    pub constraint: Vec<String>,
    /// Maximum number of evaluations (default 30 for one parameter, 49 for two).
    #[arg(long)]
    pub budget: Option<usize>,
    /// Two objectives `A,B` minimized together: the tune returns their Pareto front.
    #[arg(long)]
    pub objectives: Option<String>,
    /// Robustness: also evaluate each parameter × (1 ± EPS), e.g. 0.02.
    #[arg(long)]
    pub neighbourhood: Option<f64>,
    /// Robustness: a plant variant `PATH=VALUE[,PATH=VALUE…]` set on the simulated plant only
    /// (repeatable).
    #[arg(long)]
    pub plant: Vec<String>,
    /// With a robustness set: score each point by this quantile of its values (default 1, the
    /// worst case).
    #[arg(long)]
    pub quantile: Option<f64>,
    /// Write one design file per point of the Pareto front (`tune_NAME_front_K_design.json`).
    #[arg(long)]
    pub front_designs: bool,
    /// With --shard: the round whose share this run evaluates (0: the grid); every earlier
    /// round must be complete in its shard files in --out.
    #[arg(long)]
    pub round: Option<usize>,
    /// Evaluate only shard K of N of --round's new points, into
    /// `tune_NAME.round-R.shard-K-of-N.jsonl`, and stop (a Slurm array task).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Run the tune from the shard files of N shards per round (every round complete), without
    /// evaluating, and write the outputs of a one-machine run.
    #[arg(long, value_name = "N")]
    pub merge_shards: Option<usize>,
}

/// How a tune runs (not part of its definition).
#[derive(Debug, Clone, Copy)]
pub(crate) struct TuneOptions {
    /// Worker threads.
    pub jobs: usize,
    /// One design file per Pareto-front point.
    pub front_designs: bool,
    /// Read every round from the shard files of this many shards instead of evaluating.
    pub from_shards: Option<usize>,
}

/// The shard file of round `round`, shard `k` of `n`, of tune `name` in `dir`.
pub(crate) fn round_file(dir: &Path, name: &str, round: usize, k: usize, n: usize) -> PathBuf {
    dir.join(format!("tune_{name}.round-{round}.shard-{k}-of-{n}.jsonl"))
}

/// A finished tune and the files it wrote.
pub(crate) struct TuneReport {
    /// The tune's name.
    pub name: String,
    /// Its definition.
    pub config: TuneConfig,
    /// The search.
    pub outcome: TuneOutcome,
    /// The best point's certificate margins (recomputed design).
    pub margins: BTreeMap<String, f64>,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Wall time [s].
    pub wall: f64,
    /// Jobs used.
    pub jobs: usize,
    /// The best point's sensitivity: its nominal standing and the table's rows.
    pub sensitivity: Option<(Standing, Vec<SensitivityRow>)>,
    /// The Pareto front of a two-objective tune: (evaluation, first, second objective), by the
    /// first objective.
    pub front: Vec<(usize, f64, f64)>,
}

pub(crate) fn cmd_tune(
    config: &Path,
    args: TuneArgs,
    jobs: usize,
    out: &Path,
) -> Result<ExitCode, CliError> {
    let setup = load(config)?;
    let topts = TuneOptions {
        jobs,
        front_designs: args.front_designs,
        from_shards: args.merge_shards,
    };
    if topts.from_shards == Some(0) {
        return Err(usage("--merge-shards must be at least 1"));
    }
    let task = match (&args.shard, args.round) {
        (Some(k), Some(r)) => Some((Shard::parse(k).map_err(|e| usage(e.to_string()))?, r)),
        (None, None) => None,
        _ => return Err(usage("--shard and --round go together")),
    };
    if task.is_some() && topts.from_shards.is_some() {
        return Err(usage(
            "--merge-shards runs no shard: give either it or --shard/--round",
        ));
    }
    let (name, tc) = resolve(&setup, args)?;
    let (obs, _) = setup.scenario_needs(&tc.scenario)?;
    let opts = DesignOptions::default();
    let observers: BTreeMap<_, _> = [(obs.clone(), setup.design_observer(&obs, &opts))]
        .into_iter()
        .collect();
    let log = |l: &str| eprintln!("{l}");
    if let Some((shard, round)) = task {
        return tune_shard(
            &setup,
            &observers,
            &name,
            &tc,
            (shard, round, jobs),
            out,
            &log,
        );
    }
    let svg = out.join(format!("tune_{name}.svg"));
    let report = tune_into(&setup, &observers, &name, &tc, topts, out, &svg, &log)?;
    println!("{}", summary_markdown(&setup, &report));
    println!("wall time {:.1} s on {} job(s)", report.wall, report.jobs);
    Ok(ExitCode::SUCCESS)
}

/// The tune to run: the config's `[tune.NAME]` (or its only one) with the flags applied.
fn resolve(setup: &Setup, a: TuneArgs) -> Result<(String, TuneConfig), CliError> {
    let cfg = &setup.loaded.config;
    let table = match &a.name {
        Some(n) => Some(named(&setup.loaded, &cfg.tune, n, "tune", "tune")?),
        None if a.param.is_empty() && cfg.tune.len() == 1 => cfg.tune.values().next(),
        None => None,
    };
    let params = if a.param.is_empty() {
        table.map(|t| t.params.clone()).ok_or_else(|| usage("--param and --range are required (the config has no single [tune.NAME]; give --name)"))?
    } else {
        flag_params(&a.param, &a.range)?
    };
    let scenario = a
        .scenario
        .or_else(|| table.map(|t| t.scenario.clone()))
        .ok_or_else(|| usage("--scenario is required (no [tune.NAME] given)"))?;
    let objective = match a.objective {
        Some(o) => parse_objective("--objective", &o)?,
        None => table.map(|t| t.objective).unwrap_or_default(),
    };
    let constraints = if a.constraint.is_empty() {
        table.map(|t| t.constraints.clone()).unwrap_or_default()
    } else {
        a.constraint
    };
    let budget = a.budget.or_else(|| table.and_then(|t| t.budget));
    let objectives = match &a.objectives {
        Some(o) => o
            .split(',')
            .map(|s| parse_objective("--objectives", s.trim()))
            .collect::<Result<Vec<_>, _>>()?,
        None => table.map(|t| t.objectives.clone()).unwrap_or_default(),
    };
    let plants = if a.plant.is_empty() {
        table.map(|t| t.plants.clone()).unwrap_or_default()
    } else {
        a.plant
            .iter()
            .map(|p| flag_plant(p))
            .collect::<Result<Vec<_>, _>>()?
    };
    let neighbourhood = match a.neighbourhood {
        Some(relative) => Some(TuneNeighbourhood { relative }),
        None => table.and_then(|t| t.neighbourhood),
    };
    let quantile = a.quantile.or_else(|| table.and_then(|t| t.quantile));
    let name = a
        .name
        .clone()
        .unwrap_or_else(|| match cfg.tune.iter().next() {
            Some((n, _)) if table.is_some() => n.clone(),
            _ => flag_name(&params),
        });
    Ok((
        name,
        TuneConfig {
            scenario,
            params,
            objective,
            constraints,
            budget,
            objectives,
            neighbourhood,
            plants,
            quantile,
        },
    ))
}

/// The name of a tune given by flags: the parameters' last path components other than
/// `identity` (`feedback.lmi.Delta1.identity` → `Delta1`), joined by `_`.
fn flag_name(params: &[TuneParamConfig]) -> String {
    let parts: Vec<&str> = params
        .iter()
        .map(|p| {
            p.path
                .rsplit('.')
                .find(|c| *c != "identity")
                .unwrap_or(p.path.as_str())
        })
        .collect();
    phs_pipeline::names::slug(&parts.join("_"))
}

/// `--param P --range lo,hi[,log|linear]`, paired in order.
fn flag_params(paths: &[String], ranges: &[String]) -> Result<Vec<TuneParamConfig>, CliError> {
    if paths.len() != ranges.len() {
        return Err(usage(format!(
            "{} --param but {} --range: give one `--range lo,hi[,log|linear]` per --param",
            paths.len(),
            ranges.len()
        )));
    }
    paths
        .iter()
        .zip(ranges)
        .map(|(p, r)| {
            let parts: Vec<&str> = r.split(',').map(str::trim).collect();
            let num = |s: &str| {
                s.parse::<f64>()
                    .map_err(|e| usage(format!("--range {r}: `{s}` is not a number ({e})")))
            };
            let scale = match parts.get(2) {
                None | Some(&"log") => TuneScale::Log,
                Some(&"linear") => TuneScale::Linear,
                Some(s) => {
                    return Err(usage(format!(
                        "--range {r}: scale `{s}` is neither `log` nor `linear`"
                    )))
                }
            };
            if !(2..=3).contains(&parts.len()) {
                return Err(usage(format!("--range {r}: expected lo,hi[,log|linear]")));
            }
            Ok(TuneParamConfig {
                path: p.clone(),
                range: [num(parts[0])?, num(parts[1])?],
                scale,
                label: None,
            })
        })
        .collect()
}

fn parse_objective(flag: &str, s: &str) -> Result<TuneObjective, CliError> {
    TuneObjective::deserialize(s.into_deserializer()).map_err(|_: serde::de::value::Error| {
        usage(format!(
            "{flag} `{s}`: expected one of settling_time, overshoot, iae, ise, itae, peak_u"
        ))
    })
}

/// `--plant PATH=VALUE[,PATH=VALUE…]`.
fn flag_plant(s: &str) -> Result<BTreeMap<String, f64>, CliError> {
    s.split(',')
        .map(|kv| {
            let (k, v) = kv.split_once('=').ok_or_else(|| {
                usage(format!(
                    "--plant {s}: `{kv}` is not PATH=VALUE (e.g. model.timoshenko.plant_n_d=50)"
                ))
            })?;
            let v: f64 = v
                .trim()
                .parse()
                .map_err(|e| usage(format!("--plant {s}: `{}` is not a number ({e})", v.trim())))?;
            Ok((k.trim().to_string(), v))
        })
        .collect()
}

/// Runs a tune into `dir`: `tune_NAME.jsonl` (evaluations, resumable), `tune_NAME.csv`,
/// `tune_NAME_design.json` (the best design), `tune_NAME.md`, and the figure `svg`; for a
/// two-objective tune also `tune_NAME_front.csv`, `tune_NAME_front.svg` (and with
/// `front_designs` one design file per front point). `log` receives one progress line per
/// finished evaluation.
#[allow(clippy::too_many_arguments)]
pub(crate) fn tune_into(
    setup: &Setup,
    observers: &BTreeMap<String, Result<ObserverOutcome, PipelineError>>,
    name: &str,
    tc: &TuneConfig,
    topts: TuneOptions,
    dir: &Path,
    svg: &Path,
    log: &(dyn Fn(&str) + Sync),
) -> Result<TuneReport, CliError> {
    let t0 = Instant::now();
    let loaded = &setup.loaded;
    let spec = TuneSpec::resolve(setup, name, tc)?;
    let opts = DesignOptions::default();
    let base = StudyBase::with_observers(setup, observers.clone(), &spec.scenario, opts);
    let ctx = RobustContext {
        study: &base,
        params: &spec.params,
    };
    let jsonl = dir.join(format!("tune_{name}.jsonl"));
    let labels: Vec<String> = spec.params.iter().map(|p| p.label.clone()).collect();
    let progress = |p: TuneProgress<'_>| log(&progress_line(name, &labels, spec.objective, p));
    let eval = |x: &[f64]| ctx.evaluate(&spec.robust, x);
    let outcome = match topts.from_shards {
        None => search(&spec, topts.jobs, &jsonl, eval, &progress),
        Some(n) => merge_rounds(&spec, dir, name, n, &eval, &progress, &jsonl),
    }
    .map_err(|e| PipelineError::file(&loaded.file, format!("tune.{name}: {e}")))?;
    let best = outcome.best().point.clone();
    let (margins, mut files) = write_design(
        setup,
        &spec,
        &best,
        &dir.join(format!("tune_{name}_design.json")),
    )?;
    files.insert(0, jsonl.clone());
    let front = front_of(&spec, &outcome);
    let sens = match spec.second {
        None => Some(sensitivity(&ctx, &spec, &best, topts.jobs)?),
        Some(_) => None,
    };
    let csv = dir.join(format!("tune_{name}.csv"));
    write_atomic(&csv, evaluations_csv(&spec, &outcome).as_bytes())?;
    files.push(csv);
    let title = format!(
        "{}: tune `{name}` ({} evaluations)",
        loaded.config.name,
        outcome.evaluations.len()
    );
    let obj = objective_name(spec.objective);
    plot::write(&figure(&title, &spec, &outcome, obj), svg)?;
    files.push(svg.to_path_buf());
    if spec.second.is_some() {
        files.extend(front::write(
            setup,
            &spec,
            &outcome,
            &front,
            name,
            dir,
            topts.front_designs,
        )?);
    }
    let mut report = TuneReport {
        name: name.to_string(),
        config: tc.clone(),
        outcome,
        margins,
        files,
        wall: 0.0,
        jobs: topts.jobs,
        sensitivity: sens,
        front,
    };
    report.wall = t0.elapsed().as_secs_f64();
    let md = dir.join(format!("tune_{name}.md"));
    report.files.push(md.clone());
    write_atomic(&md, summary_markdown(setup, &report).as_bytes())?;
    Ok(report)
}

/// The search replayed from the shard files of `n` shards per round (nothing evaluated); the
/// records go to `jsonl` in index order, as a one-machine run would have stored them.
fn merge_rounds(
    spec: &TuneSpec,
    dir: &Path,
    name: &str,
    n: usize,
    eval: &dyn Evaluator,
    progress: &(dyn Fn(TuneProgress<'_>) + Sync),
    jsonl: &Path,
) -> Result<TuneOutcome, TuneError> {
    let mut rounds = ShardedRounds {
        file: |r: usize, k: usize| round_file(dir, name, r, k, n),
        shards: n,
        role: ShardRole::Merge,
    };
    let outcome = Search::new(spec)?.run(&mut rounds, eval, progress)?;
    let mut text = String::new();
    for e in &outcome.evaluations {
        let line = serde_json::to_string(&e.record)
            .map_err(|e| TuneError::Store(Box::new(PipelineError::file(jsonl, e))))?;
        text.push_str(&line);
        text.push('\n');
    }
    write_atomic(jsonl, text.as_bytes()).map_err(|e| TuneError::Store(Box::new(e)))?;
    Ok(outcome)
}

/// One Slurm array task of a tune: shard `K/N` of round `R` into its shard file (the earlier
/// rounds read from theirs); a round past the end of the search does nothing.
fn tune_shard(
    setup: &Setup,
    observers: &BTreeMap<String, Result<ObserverOutcome, PipelineError>>,
    name: &str,
    tc: &TuneConfig,
    (shard, round, jobs): (Shard, usize, usize),
    dir: &Path,
    log: &(dyn Fn(&str) + Sync),
) -> Result<ExitCode, CliError> {
    let loaded = &setup.loaded;
    let spec = TuneSpec::resolve(setup, name, tc)?;
    let opts = DesignOptions::default();
    let base = StudyBase::with_observers(setup, observers.clone(), &spec.scenario, opts);
    let ctx = RobustContext {
        study: &base,
        params: &spec.params,
    };
    let labels: Vec<String> = spec.params.iter().map(|p| p.label.clone()).collect();
    let progress = |p: TuneProgress<'_>| log(&progress_line(name, &labels, spec.objective, p));
    let eval = |x: &[f64]| ctx.evaluate(&spec.robust, x);
    let mut rounds = ShardedRounds {
        file: |r: usize, k: usize| round_file(dir, name, r, k, shard.n),
        shards: shard.n,
        role: ShardRole::Task {
            round,
            shard: shard.k,
            jobs,
        },
    };
    let in_file = |e: TuneError| PipelineError::file(&loaded.file, format!("tune.{name}: {e}"));
    let mut search = Search::new(&spec).map_err(in_file)?;
    while search.status() == SearchStatus::Running {
        search
            .step(&mut rounds, &eval, &progress)
            .map_err(in_file)?;
    }
    match search.status() {
        SearchStatus::Paused { .. } => println!(
            "tune {name}: round {round}, shard {}/{}: done ({})",
            shard.k,
            shard.n,
            round_file(dir, name, round, shard.k, shard.n).display()
        ),
        s => println!("tune {name}: round {round}, shard {}/{}: nothing to do, the search ended before this round ({s:?})", shard.k, shard.n),
    }
    Ok(ExitCode::SUCCESS)
}

/// Redoes the design of the scenario at `point` (deterministic: the design the search
/// evaluated), writes it to `file` if the scenario has one, and returns its certificate margins
/// and the files written.
fn write_design(
    setup: &Setup,
    spec: &TuneSpec,
    point: &[f64],
    file: &Path,
) -> Result<(BTreeMap<String, f64>, Vec<PathBuf>), CliError> {
    let opts = DesignOptions::default();
    let paths: Vec<String> = spec.params.iter().map(|p| p.path.clone()).collect();
    let set = design_at(setup, &spec.scenario, &paths, point, &opts)?;
    let design_name = setup.scenario_needs(&spec.scenario)?.1;
    let margins = match design_name.as_ref().and_then(|d| set.designs.get(d)) {
        Some(Ok(d)) => phs_pipeline::metrics::design_metrics(d),
        Some(Err(e)) => {
            return Err(usage(format!(
                "the design at {point:?} failed when redone: {e}"
            )))
        }
        None => BTreeMap::new(),
    };
    let mut files = Vec::new();
    if design_name.is_some() {
        write_json(file, &DesignsFile::of(&set))?;
        files.push(file.to_path_buf());
    }
    Ok((margins, files))
}

/// The Pareto front of a two-objective tune (evaluation indices by the first objective; empty
/// for one objective).
fn front_of(spec: &TuneSpec, o: &TuneOutcome) -> Vec<(usize, f64, f64)> {
    if spec.second.is_none() {
        return Vec::new();
    }
    let pts: Vec<(f64, f64)> = o
        .evaluations
        .iter()
        .map(|e| match (&e.standing, spec.objective_values(&e.record)) {
            (Standing::Admissible { .. }, Some(v)) => (v[0], v[1]),
            _ => (f64::NAN, f64::NAN),
        })
        .collect();
    pareto::front(&pts)
        .into_iter()
        .map(|i| (i, pts[i].0, pts[i].1))
        .collect()
}

/// The progress line of a finished evaluation (plain text: readable in a batch log).
fn progress_line(name: &str, labels: &[String], obj: TuneObjective, p: TuneProgress<'_>) -> String {
    match p {
        TuneProgress::Resumed { round, count } => {
            format!(
                "tune {name}: round {round}: {count} finished evaluation(s) taken from the file"
            )
        }
        TuneProgress::Round {
            round,
            evaluations,
            centres,
            refined,
            status,
        } => {
            let next = match status {
                SearchStatus::Running => format!(
                    "refining around {centres} point(s), {refined} of {} parameter(s) still \
                     refined at the best",
                    labels.len()
                ),
                SearchStatus::Paused { .. } => "paused".into(),
                SearchStatus::Stopped(why) => format!("stopped: {why}"),
            };
            format!("tune {name}: round {round} done, {evaluations} evaluation(s); {next}")
        }
        TuneProgress::Finished {
            done,
            budget,
            point,
            standing,
            best,
        } => {
            let what = match standing {
                Standing::Admissible { objective } => {
                    format!("{} {}", objective_name(obj), num(*objective))
                }
                Standing::Violating {
                    what, objective, ..
                } => format!(
                    "{} {}, violates {what}",
                    objective_name(obj),
                    num(*objective)
                ),
                Standing::Failed { reason } => format!("failed: {}", first_line(reason, 120)),
            };
            let best = match best {
                Some((p, o)) => format!("{} at {}", num(o), point_text(labels, &p)),
                None => "none yet".into(),
            };
            format!(
                "tune {name} [{done}/{budget}, {} left] {}: {what} | best {best}",
                budget.saturating_sub(done),
                point_text(labels, point)
            )
        }
    }
}

fn objective_name(o: TuneObjective) -> &'static str {
    match o {
        TuneObjective::SettlingTime => "settling time [s]",
        TuneObjective::Overshoot => "overshoot",
        TuneObjective::Iae => "∫|e|dt/|e(0)| [s]",
        TuneObjective::Ise => "∫e²dt/e(0)² [s]",
        TuneObjective::Itae => "∫t|e|dt/|e(0)| [s²]",
        TuneObjective::PeakU => "peak |u − u*|",
    }
}

fn num(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if (1e-2..1e4).contains(&v.abs()) {
        format!("{v:.4}")
    } else {
        format!("{v:.4e}")
    }
}

fn point_text(labels: &[String], p: &[f64]) -> String {
    labels
        .iter()
        .zip(p)
        .map(|(l, v)| format!("{l} = {v:.4e}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn first_line(s: &str, n: usize) -> String {
    let l = s.lines().next().unwrap_or("").replace('|', "/");
    if l.chars().count() > n {
        format!("{}…", l.chars().take(n).collect::<String>())
    } else {
        l
    }
}

fn measured(e: &Evaluation) -> Option<&Measured> {
    e.record.result.as_ref()?.tune.as_ref()
}

fn evaluations_csv(spec: &TuneSpec, o: &TuneOutcome) -> String {
    let mut s = String::from("index,round");
    for p in &spec.params {
        let _ = write!(s, ",{}", p.path);
    }
    s.push_str(",standing,objective,nominal_objective,settled,settling_time,overshoot,final_deviation_rel,iae,ise,itae,peak_u,closed_loop_margin,seconds,reason\n");
    for e in &o.evaluations {
        let _ = write!(s, "{},{}", e.index, e.round);
        for v in &e.point {
            let _ = write!(s, ",{v:e}");
        }
        let m = measured(e);
        let f = |v: Option<f64>| v.map(|v| format!("{v:.9e}")).unwrap_or_default();
        let (kind, reason) = match &e.standing {
            Standing::Admissible { .. } => ("admissible", String::new()),
            Standing::Violating { what, .. } => ("violating", what.clone()),
            Standing::Failed { reason } => ("failed", reason.clone()),
        };
        let _ = writeln!(
            s,
            ",{kind},{},{},{},{},{},{},{},{},{},{},{},{:.3},\"{}\"",
            f(e.standing.objective()),
            f(e.nominal.objective()),
            m.map(|m| m.settling_time.is_some().to_string())
                .unwrap_or_default(),
            f(m.and_then(|m| m.settling_time)),
            f(m.map(|m| m.overshoot)),
            f(m.map(|m| m.final_deviation_rel)),
            f(m.map(|m| m.iae)),
            f(m.map(|m| m.ise)),
            f(m.map(|m| m.itae)),
            f(m.and_then(|m| m.peak_u)),
            f(m.and_then(|m| m.closed_loop_margin)),
            e.record.seconds,
            reason.replace(['"', '\n'], "'")
        );
    }
    s
}

const ADMISSIBLE: RGBColor = RGBColor(31, 119, 180);
const VIOLATING: RGBColor = RGBColor(230, 171, 2);
const FAILED: RGBColor = RGBColor(214, 39, 40);
const BEST: RGBColor = RGBColor(44, 160, 44);
/// Light to dark: objective quartiles of the two-parameter map.
const BANDS: [RGBColor; 4] = [
    RGBColor(253, 231, 37),
    RGBColor(94, 201, 98),
    RGBColor(33, 145, 140),
    RGBColor(59, 82, 139),
];

/// Objective against the parameter (one parameter), or the map of the evaluations (two or more:
/// the first two parameters), with the best point ringed and the failed points crossed.
fn figure<'a>(
    title: &'a str,
    spec: &'a TuneSpec,
    o: &TuneOutcome,
    obj: &'a str,
) -> Figure<'a, Group> {
    if spec.params.len() == 1 {
        objective_curve(title, spec, o, obj)
    } else {
        evaluation_map(title, spec, o, obj)
    }
}

fn group(label: String, points: Vec<(f64, f64)>, color: RGBColor, shape: Shape) -> Group {
    Group {
        label,
        points,
        color,
        shape,
        line: false,
    }
}

/// The evaluations of one kind: admissible, violating, or failed.
fn of_kind(o: &TuneOutcome, kind: u8) -> Vec<&Evaluation> {
    o.evaluations
        .iter()
        .filter(|e| {
            kind == match e.standing {
                Standing::Admissible { .. } => 0,
                Standing::Violating { .. } => 1,
                Standing::Failed { .. } => 2,
            }
        })
        .collect()
}

fn objective_curve<'a>(
    title: &'a str,
    spec: &'a TuneSpec,
    o: &TuneOutcome,
    obj: &'a str,
) -> Figure<'a, Group> {
    let p0 = &spec.params[0];
    let xy = |es: &[&Evaluation]| -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = es
            .iter()
            .filter_map(|e| Some((e.point[0], e.standing.objective()?)))
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    let top = o
        .evaluations
        .iter()
        .filter_map(|e| e.standing.objective())
        .fold(f64::NEG_INFINITY, f64::max);
    let best = o.best();
    let bo = best.standing.objective().unwrap_or(top);
    let mut admissible = group(
        "admissible".into(),
        xy(&of_kind(o, 0)),
        ADMISSIBLE,
        Shape::Dot,
    );
    admissible.line = true;
    let groups = vec![
        admissible,
        group(
            "violates a constraint".into(),
            xy(&of_kind(o, 1)),
            VIOLATING,
            Shape::Dot,
        ),
        group(
            "no certified design / failed (drawn at the top)".into(),
            of_kind(o, 2).iter().map(|e| (e.point[0], top)).collect(),
            FAILED,
            Shape::Cross,
        ),
        group(
            format!("best: {}", num(bo)),
            vec![(best.point[0], bo)],
            BEST,
            Shape::Ring,
        ),
    ];
    Figure {
        title,
        x_label: &p0.label,
        y_label: obj,
        log_x: p0.scale == TuneScale::Log,
        log_y: false,
        series: groups,
    }
}

fn evaluation_map<'a>(
    title: &'a str,
    spec: &'a TuneSpec,
    o: &TuneOutcome,
    obj: &'a str,
) -> Figure<'a, Group> {
    let (p0, p1) = (&spec.params[0], &spec.params[1]);
    let at = |es: &[&Evaluation]| -> Vec<(f64, f64)> {
        es.iter().map(|e| (e.point[0], e.point[1])).collect()
    };
    let adm = of_kind(o, 0);
    let mut vals: Vec<f64> = adm.iter().filter_map(|e| e.standing.objective()).collect();
    vals.sort_by(f64::total_cmp);
    let q = |f: f64| {
        vals.get(((vals.len().saturating_sub(1)) as f64 * f) as usize)
            .copied()
            .unwrap_or(0.0)
    };
    let cuts = [q(0.25), q(0.5), q(0.75), f64::INFINITY];
    let mut groups = Vec::new();
    let mut lo = f64::NEG_INFINITY;
    for (k, &hi) in cuts.iter().enumerate() {
        let band: Vec<&Evaluation> = adm
            .iter()
            .copied()
            .filter(|e| e.standing.objective().is_some_and(|v| v > lo && v <= hi))
            .collect();
        let label = if hi.is_finite() {
            format!("quartile {}: objective ≤ {hi:.6e}", k + 1)
        } else {
            format!("quartile 4: objective > {lo:.6e}")
        };
        groups.push(group(label, at(&band), BANDS[k], Shape::Dot));
        lo = hi;
    }
    let best = o.best();
    let bo = best.standing.objective().unwrap_or(f64::NAN);
    groups.push(group(
        "violates a constraint".into(),
        at(&of_kind(o, 1)),
        VIOLATING,
        Shape::Dot,
    ));
    groups.push(group(
        "no certified design / failed".into(),
        at(&of_kind(o, 2)),
        FAILED,
        Shape::Cross,
    ));
    groups.push(group(
        format!("best: {obj} = {}", num(bo)),
        vec![(best.point[0], best.point[1])],
        BEST,
        Shape::Ring,
    ));
    Figure {
        title,
        x_label: &p0.label,
        y_label: &p1.label,
        log_x: p0.scale == TuneScale::Log,
        log_y: p1.scale == TuneScale::Log,
        series: groups,
    }
}

/// The summary: best point, objective, certificate margins, evaluations used.
pub(crate) fn summary_markdown(setup: &Setup, r: &TuneReport) -> String {
    let o = &r.outcome;
    let best = o.best();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "### Tune `{}` ({}, scenario `{}`)\n",
        r.name,
        setup.loaded.file.display(),
        r.config.scenario
    );
    let params: Vec<String> = r
        .config
        .params
        .iter()
        .map(|p| {
            format!(
                "`{}` in [{:e}, {:e}] ({})",
                p.path,
                p.range[0],
                p.range[1],
                if p.scale == TuneScale::Log {
                    "log"
                } else {
                    "linear"
                }
            )
        })
        .collect();
    let _ = writeln!(
        s,
        "Parameters: {}; {}{}.\n",
        params.join(", "),
        match r.config.objectives.as_slice() {
            [a, b] => format!(
                "objectives: {} and {} (Pareto front; the best point is the first's)",
                objective_name(*a),
                objective_name(*b)
            ),
            _ => format!("objective: {}", objective_name(r.config.objective)),
        },
        if r.config.constraints.is_empty() {
            String::new()
        } else {
            format!(
                "; constraints: {}",
                r.config
                    .constraints
                    .iter()
                    .map(|c| format!("`{c}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    );
    let failed = o
        .evaluations
        .iter()
        .filter(|e| matches!(e.standing, Standing::Failed { .. }))
        .count();
    let violating = o
        .evaluations
        .iter()
        .filter(|e| matches!(e.standing, Standing::Violating { .. }))
        .count();
    let _ = writeln!(s, "| best point | {} | certified | closed-loop margin | error-dynamics margin | min relative bound margin | evaluations (failed, violating) | rounds | stopped |", objective_name(r.config.objective));
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    let m = |k: &str| {
        r.margins
            .iter()
            .find(|(n, _)| n.starts_with(k))
            .map(|(_, v)| num(*v))
            .unwrap_or_else(|| "—".into())
    };
    let labels: Vec<String> = r
        .config
        .params
        .iter()
        .map(|p| p.label.clone().unwrap_or_else(|| p.path.clone()))
        .collect();
    let _ = writeln!(
        s,
        "| {} | {} | {} | {} | {} | {} | {} ({failed}, {violating}) | {} | {} |",
        point_text(&labels, &best.point),
        best.standing.objective().map(num).unwrap_or_default(),
        if r.margins.is_empty() {
            "observer only (feedthrough)"
        } else {
            "pass"
        },
        m("margin.hurwitz.closed_loop"),
        m("margin.error_dynamics"),
        m("margin.min_relative_bound"),
        o.evaluations.len(),
        o.rounds,
        o.stop,
    );
    s.push_str(&robust_lines(r));
    s.push_str(&sensitivity_table(r));
    s.push_str(&front_table(r, &labels));
    if o.resumed > 0 {
        let _ = writeln!(
            s,
            "\n{} evaluation(s) resumed from the JSON-lines file.",
            o.resumed
        );
    }
    let files: Vec<String> = r
        .files
        .iter()
        .map(|f| format!("`{}`", f.display()))
        .collect();
    let _ = writeln!(s, "\nFiles: {}", files.join(", "));
    s
}

/// For a robust tune: the best point's score over its robustness set against its nominal value.
fn robust_lines(r: &TuneReport) -> String {
    let c = &r.config;
    if c.neighbourhood.is_none() && c.plants.is_empty() {
        return String::new();
    }
    let best = r.outcome.best();
    let q = c.quantile.unwrap_or(1.0);
    let what = if q == 1.0 {
        "worst case".to_string()
    } else {
        format!("{q} quantile")
    };
    let mut set = Vec::new();
    if let Some(n) = c.neighbourhood {
        set.push(format!("each parameter × (1 ± {})", n.relative));
    }
    for p in &c.plants {
        let v: Vec<String> = p.iter().map(|(k, v)| format!("`{k}` = {v}")).collect();
        set.push(format!("plant {}", v.join(", ")));
    }
    match (best.standing.objective(), best.nominal.objective()) {
        (Some(w), Some(n)) => format!(
            "\nRobust objective: the {what} over the nominal loop and {}: **{}** at the best \
             point, whose nominal value is {} ({:+.2} %).\n",
            set.join("; "),
            num(w),
            num(n),
            (w / n - 1.0) * 100.0
        ),
        _ => String::new(),
    }
}

/// The best point's objective at ±1 % and ±5 % of each parameter and on each plant variant.
fn sensitivity_table(r: &TuneReport) -> String {
    let Some((nominal, rows)) = &r.sensitivity else {
        return String::new();
    };
    let Some(n) = nominal.objective() else {
        return String::new();
    };
    let obj = objective_name(r.config.objective);
    let mut s = format!(
        "\nSensitivity of the best point (nominal loop, {obj}):\n\n| variant | {obj} | change |\n|---|---|---|\n| nominal | {} | — |\n",
        num(n)
    );
    for row in rows {
        let (v, ch) = match &row.standing {
            Standing::Failed { reason } => {
                (format!("failed: {}", first_line(reason, 80)), "—".into())
            }
            st => {
                let v = st.objective().unwrap_or(f64::NAN);
                let note = match st {
                    Standing::Violating { what, .. } => format!(" (violates {what})"),
                    _ => String::new(),
                };
                (
                    format!("{}{note}", num(v)),
                    format!("{:+.2} %", row.change(n) * 100.0),
                )
            }
        };
        let _ = writeln!(s, "| {} | {v} | {ch} |", row.name);
    }
    let verdict = if fragile(n, rows) {
        format!(
            "**fragile**: a neighbour or plant variant is more than {:.0} % worse (or fails)",
            phs_pipeline::tune::FRAGILE * 100.0
        )
    } else {
        format!(
            "not fragile: every neighbour and plant variant is within {:.0} %",
            phs_pipeline::tune::FRAGILE * 100.0
        )
    };
    let _ = writeln!(s, "\nThe best point is {verdict}.");
    s
}

/// The Pareto front of a two-objective tune.
fn front_table(r: &TuneReport, labels: &[String]) -> String {
    let Some(second) = r.config.objectives.get(1) else {
        return String::new();
    };
    let o = &r.outcome;
    let (a, b) = (
        objective_name(r.config.objectives[0]),
        objective_name(*second),
    );
    let mut s = format!(
        "\nPareto front ({} of {} evaluations):\n\n| point | {a} | {b} |\n|---|---|---|\n",
        r.front.len(),
        o.evaluations.len()
    );
    for &(i, a, b) in &r.front {
        let e = &o.evaluations[i];
        let _ = writeln!(
            s,
            "| {} | {} | {} |",
            point_text(labels, &e.point),
            num(a),
            num(b)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_the_files_and_the_best_design_replays() {
        let root = crate::root();
        let setup = load(&root.join("tests/data/small.toml")).unwrap();
        let dir = std::env::temp_dir().join(format!("phs-xtask-tune-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let tc = TuneConfig {
            scenario: "obsf_lmi".into(),
            params: flag_params(&["feedback.lmi.Delta1".into()], &["1e-3,3e-2".into()]).unwrap(),
            objective: TuneObjective::SettlingTime,
            constraints: vec![],
            budget: Some(13),
            ..TuneConfig::default()
        };
        let lines = std::sync::Mutex::new(Vec::new());
        let log = |l: &str| lines.lock().unwrap().push(l.to_string());
        let svg = dir.join("t.svg");
        let topts = TuneOptions {
            jobs: 2,
            front_designs: false,
            from_shards: None,
        };
        let r = tune_into(&setup, &BTreeMap::new(), "d1", &tc, topts, &dir, &svg, &log).unwrap();
        // The grid (9) and refinements within the budget (the search may stop before it).
        let n = r.outcome.evaluations.len();
        assert!((9..=13).contains(&n), "{n}");
        // One progress line per evaluation, with the best so far and the evaluations left, and
        // one per round.
        let lines = lines.into_inner().unwrap();
        assert_eq!(lines.iter().filter(|l| l.contains("left]")).count(), n);
        let last = format!("[{n}/13, {} left]", 13 - n);
        assert!(lines
            .iter()
            .any(|l| l.contains(&last) && l.contains("| best")));
        assert!(lines
            .iter()
            .any(|l| l.contains("round 0 done, 9 evaluation(s)")));
        for f in [
            "tune_d1.jsonl",
            "tune_d1.csv",
            "tune_d1.md",
            "tune_d1_design.json",
            "t.svg",
        ] {
            assert!(dir.join(f).exists(), "{f}");
        }
        let csv = std::fs::read_to_string(dir.join("tune_d1.csv")).unwrap();
        assert_eq!(csv.lines().count(), n + 1);
        // `simulate --design` reads the best design and reproduces the best closed loop.
        let set = crate::simulate::set_from_file(&setup, &dir.join("tune_d1_design.json")).unwrap();
        let plant = setup.plant(None).unwrap();
        let sim = setup.run_scenario(&plant, &set, "obsf_lmi", None).unwrap();
        let best = r.outcome.best().standing.objective().unwrap();
        assert_eq!(sim.metrics.settling.time(), Some(best));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn flag_ranges_and_names() {
        let p = flag_params(&["a.b.identity".into()], &["1,2,linear".into()]).unwrap();
        assert_eq!(p[0].scale, TuneScale::Linear);
        assert_eq!(flag_name(&p), "b");
        assert!(flag_params(&["a".into()], &[])
            .unwrap_err()
            .to_string()
            .contains("--range"));
        assert!(flag_params(&["a".into()], &["1,x".into()])
            .unwrap_err()
            .to_string()
            .contains("`x`"));
        assert!(flag_params(&["a".into()], &["1,2,cubic".into()])
            .unwrap_err()
            .to_string()
            .contains("cubic"));
        assert!(parse_objective("--objective", "ise").is_ok());
        assert!(parse_objective("--objective", "fast").is_err());
    }
}
