//! `tune` end to end on configs: the search finds a known optimum, reports an all-infeasible
//! range with its reasons, resumes after a kill, and does not depend on the number of jobs.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use phs_integration_tests::{small, tmpdir};
use phs_lmi::design::DesignOptions;
use phs_pipeline::design::ObserverOutcome;
use phs_pipeline::load::parse_config;
use phs_pipeline::loaded::LoadedConfig;
use phs_pipeline::measure::Measured;
use phs_pipeline::point::PointResult;
use phs_pipeline::point::StudyBase;
use phs_pipeline::setup::Setup;
use phs_pipeline::tune::{
    config_fingerprint, evaluate_point, search, RobustContext, Standing, TuneError, TuneOutcome,
    TuneSpec,
};
use phs_pipeline::PipelineError;

/// A mass-spring oscillator `q̇ = p, ṗ = −k q + u` (k = 4, m = 1) under `u = −D_c y`, `y = p`:
/// the damping is `c = D_c`, and `∫q² dt / q(0)² = 1/(2c) + c/(2k)` (from the Lyapunov equation
/// `AᵀP + PA = −e₁e₁ᵀ`), unimodal with its minimum 1/2 at `c = √k = 2`.
const OSCILLATOR: &str = r#"
name = "oscillator"
Dc = 1.0

[model.linear]
J = [[0, 1], [-1, 0]]
R = [[0, 0], [0, 0]]
Q = [[4, 0], [0, 1]]
B = [[0], [1]]
outputs = { C_q = [[1, 0]] }

[observer.lqe]
method = "lqe"
Qbar = { identity = 1 }
Rbar = 1
Nbar = 0

[simulation]
horizon = 30.0
dt = 0.001
record_every = 10
settle_signal = "C_q"
initial_state = { values = [1.0, 0.0] }

[simulation.scenarios.ft]
law = "feedthrough"
observer = "lqe"

[tune.damping]
scenario = "ft"
objective = "ise"
params = [{ path = "Dc", range = [0.1, 10.0] }]
"#;

fn ise_closed_form(c: f64) -> f64 {
    1.0 / (2.0 * c) + c / 8.0
}

fn oscillator() -> LoadedConfig {
    parse_config(OSCILLATOR, Path::new("oscillator.toml")).unwrap()
}

fn run(
    setup: &Setup,
    observers: &BTreeMap<String, Result<ObserverOutcome, PipelineError>>,
    spec: &TuneSpec,
    jobs: usize,
    jsonl: &Path,
    calls: &AtomicUsize,
) -> Result<TuneOutcome, TuneError> {
    let base = StudyBase::with_observers(
        setup,
        observers.clone(),
        &spec.scenario,
        DesignOptions::default(),
    );
    let paths: Vec<String> = spec.params.iter().map(|p| p.path.clone()).collect();
    search(
        spec,
        jobs,
        jsonl,
        |x| {
            calls.fetch_add(1, Ordering::SeqCst);
            evaluate_point(&base, &paths, x)
        },
        &|_| {},
    )
}

fn spec_of(l: &LoadedConfig, name: &str) -> TuneSpec {
    TuneSpec::from_config(&l.config.tune[name], config_fingerprint(l)).unwrap()
}

#[test]
fn finds_the_optimal_damping_of_an_oscillator() {
    let l = oscillator();
    let spec = spec_of(&l, "damping");
    assert_eq!(spec.budget, 30);
    let setup = Setup::new(l).unwrap();
    let dir = tmpdir("tune-osc");
    let calls = AtomicUsize::new(0);
    let out = run(
        &setup,
        &BTreeMap::new(),
        &spec,
        2,
        &dir.join("t.jsonl"),
        &calls,
    )
    .unwrap();
    assert_eq!(out.evaluations.len(), calls.load(Ordering::SeqCst));
    assert!(out.evaluations.len() <= 30);
    let best = out.best();
    let c = best.point[0];
    assert!((c - 2.0).abs() < 0.04, "best damping {c}");
    // The measured objective agrees with the closed form at every evaluation (where the
    // horizon is long enough: the slowest decay rate is min(c, k/c)/2 ≥ 0.2 for c ∈ [0.4, 10]).
    for e in &out.evaluations {
        let c = e.point[0];
        let Standing::Admissible { objective } = e.standing else {
            panic!("{c}: {:?}", e.standing)
        };
        if c >= 0.4 {
            let want = ise_closed_form(c);
            assert!(
                (objective - want).abs() < 2e-4 * want,
                "c = {c}: ISE {objective} vs {want}"
            );
        }
    }
    let m: &Measured = best.record.result.as_ref().unwrap().tune.as_ref().unwrap();
    assert!((m.ise - 0.5).abs() < 1e-3, "{m:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The robust ISE of the oscillator at damping `c`: the worst of the nominal loop, the dampings
/// `c·(1 ± 5 %)` and the plants of stiffness 3.6 and 4.4 (the design, here the feedthrough law,
/// stays the candidate's).
fn robust_ise(c: f64) -> f64 {
    let ise = |c: f64, k: f64| 1.0 / (2.0 * c) + c / (2.0 * k);
    [
        ise(c, 4.0),
        ise(0.95 * c, 4.0),
        ise(1.05 * c, 4.0),
        ise(c, 3.6),
        ise(c, 4.4),
    ]
    .into_iter()
    .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn a_robust_tune_scores_the_worst_case_of_its_variants_and_resumes_them() {
    let text = format!(
        "{OSCILLATOR}\n[tune.robust]\nscenario = \"ft\"\nobjective = \"ise\"\n\
         params = [{{ path = \"Dc\", range = [0.4, 10.0] }}]\nbudget = 13\n\
         neighbourhood = {{ relative = 0.05 }}\n\
         plants = [{{ \"model.linear.Q.0.0\" = 3.6 }}, {{ \"model.linear.Q.0.0\" = 4.4 }}]\n"
    );
    let l = parse_config(&text, Path::new("oscillator.toml")).unwrap();
    let spec = spec_of(&l, "robust");
    assert_eq!(spec.robust.variants(1).len(), 4);
    let setup = Setup::new(l).unwrap();
    let dir = tmpdir("tune-robust");
    let base = StudyBase::with_observers(
        &setup,
        BTreeMap::new(),
        &spec.scenario,
        DesignOptions::default(),
    );
    let ctx = RobustContext {
        study: &base,
        params: &spec.params,
    };
    let calls = AtomicUsize::new(0);
    let go = |jobs: usize, file: &str| {
        search(
            &spec,
            jobs,
            &dir.join(file),
            |x| {
                calls.fetch_add(1, Ordering::SeqCst);
                ctx.evaluate(&spec.robust, x)
            },
            &|_| {},
        )
        .unwrap()
    };
    let a = go(2, "a.jsonl");
    for e in &a.evaluations {
        let c = e.point[0];
        let (Some(score), Some(nominal)) = (e.standing.objective(), e.nominal.objective()) else {
            panic!("{c}: {:?}", e.standing)
        };
        let want = robust_ise(c);
        assert!(
            (score - want).abs() < 3e-4 * want,
            "c = {c}: {score} vs {want}"
        );
        assert!(score >= nominal);
        let variants = &e.record.result.as_ref().unwrap().variants;
        assert_eq!(variants.len(), 4);
        assert_eq!(variants[3].name, "plant: model.linear.Q.0.0 = 4.4");
    }
    // The robust optimum lies where the softest plant's and the lightest damping's ISE balance,
    // not at the nominal optimum c = 2.
    let best = a.best().point[0];
    let grid: Vec<f64> = (0..2000)
        .map(|k| 0.4 * (25f64).powf(k as f64 / 1999.0))
        .collect();
    let brute = grid
        .iter()
        .copied()
        .map(robust_ise)
        .fold(f64::INFINITY, f64::min);
    assert!(
        robust_ise(best) < 1.01 * brute,
        "{best}: {} vs {brute}",
        robust_ise(best)
    );
    // Same search on one job; a second run takes every evaluation, variants included, from the
    // file.
    let b = go(1, "b.jsonl");
    let points = |o: &TuneOutcome| -> Vec<(Vec<f64>, Standing)> {
        o.evaluations
            .iter()
            .map(|e| (e.point.clone(), e.standing.clone()))
            .collect()
    };
    assert_eq!(points(&a), points(&b));
    let before = calls.load(Ordering::SeqCst);
    let c = go(2, "a.jsonl");
    assert_eq!(calls.load(Ordering::SeqCst), before);
    assert_eq!(points(&c), points(&a));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn jobs_do_not_change_the_search_and_a_killed_tune_resumes() {
    let l = oscillator();
    let mut spec = spec_of(&l, "damping");
    spec.budget = 17;
    let setup = Setup::new(l).unwrap();
    let dir = tmpdir("tune-resume");
    let calls = AtomicUsize::new(0);
    let obs = BTreeMap::new();
    let one = run(&setup, &obs, &spec, 1, &dir.join("one.jsonl"), &calls).unwrap();
    let two = run(&setup, &obs, &spec, 2, &dir.join("two.jsonl"), &calls).unwrap();
    let key = |o: &TuneOutcome| -> Vec<(Vec<f64>, Standing, Option<PointResult>)> {
        o.evaluations
            .iter()
            .map(|e| {
                let mut r = e.record.result.clone();
                if let Some(r) = r.as_mut() {
                    r.sim_seconds = 0.0;
                }
                (e.point.clone(), e.standing.clone(), r)
            })
            .collect()
    };
    assert_eq!(key(&one), key(&two));
    assert_eq!(one.best, two.best);
    // Kill after 11 evaluations (inside round 1), the 12th line half written.
    let p = dir.join("one.jsonl");
    let text = std::fs::read_to_string(&p).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    std::fs::write(
        &p,
        format!("{}\n{}", lines[..11].join("\n"), &lines[11][..30]),
    )
    .unwrap();
    let calls = AtomicUsize::new(0);
    let again = run(&setup, &obs, &spec, 2, &p, &calls).unwrap();
    assert_eq!(again.resumed, 11);
    assert_eq!(calls.load(Ordering::SeqCst), 17 - 11);
    assert_eq!(key(&again), key(&one));
    assert_eq!(std::fs::read_to_string(&p).unwrap().lines().count(), 17);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_all_infeasible_range_names_the_reasons() {
    // Δ₁ ⪯ Q_c ⪯ Δ₂ = 100 I has no solution for Δ₁ ≥ 200 I.
    let mut text = small().source;
    text.push_str(
        "\n[tune.too_large]\nscenario = \"obsf_lmi\"\nparams = [{ path = \"feedback.lmi.Delta1\", range = [200.0, 1000.0] }]\n",
    );
    let l = parse_config(&text, Path::new("small.toml")).unwrap();
    let spec = spec_of(&l, "too_large");
    let setup = Setup::new(l).unwrap();
    let dir = tmpdir("tune-infeasible");
    let calls = AtomicUsize::new(0);
    let e = run(
        &setup,
        &BTreeMap::new(),
        &spec,
        2,
        &dir.join("t.jsonl"),
        &calls,
    )
    .unwrap_err();
    let s = e.to_string();
    assert!(
        matches!(e, TuneError::AllFailed { evaluations: 9, .. }),
        "{s}"
    );
    assert!(s.contains("all 9 evaluations failed"), "{s}");
    assert!(
        s.contains("9 × (first at [200.0])") && s.contains("Delta2 - Delta1"),
        "{s}"
    );
    // The failures are in the file with their reasons.
    let lines = std::fs::read_to_string(dir.join("t.jsonl")).unwrap();
    assert_eq!(lines.lines().filter(|l| l.contains("\"error\"")).count(), 9);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_embedded_configs_tunes_are_well_formed() {
    for name in ["timoshenko", "mems"] {
        let l = phs_integration_tests::default_config(name);
        assert!(l.config.tune.contains_key("delta1"), "{name}");
        for (t, tc) in &l.config.tune {
            let spec = TuneSpec::from_config(tc, config_fingerprint(&l))
                .unwrap_or_else(|e| panic!("{name}.{t}: {e}"));
            let paths: Vec<String> = spec.params.iter().map(|p| p.path.clone()).collect();
            for end in [0.0, 1.0] {
                let u = vec![end; paths.len()];
                phs_pipeline::tune::apply_params(&l, &paths, &spec.values(&u))
                    .unwrap_or_else(|e| panic!("{name}.{t}: {e}"));
            }
            let setup = Setup::new(l.clone()).unwrap();
            setup
                .scenario_needs(&spec.scenario)
                .unwrap_or_else(|e| panic!("{name}.{t}: {e}"));
        }
    }
}
