//! Config → design → certificate → simulation, end to end, on small and fast settings.

use faer::Mat;
use phs_core::dense::matmul;
use phs_integration_tests::{
    assert_certified_margin, closed_loop_check, default_config, error_dynamics, obsf_loop,
    set_solver, small,
};
use phs_lmi::design::DesignOptions;
use phs_pipeline::config::ModelConfig;
use phs_pipeline::load::with_param;
use phs_pipeline::records::matching_residual;
use phs_pipeline::setup::Setup;
use phs_pipeline::simulation::PlantModel;

#[test]
fn small_linear_config_designs_certifies_and_settles() {
    let setup = Setup::new(small()).unwrap();
    let set = setup.design_all(&DesignOptions::default());
    for (name, d) in &set.designs {
        let d = d.as_ref().unwrap_or_else(|e| panic!("{name}: {e}"));
        // The certified margins are those of the loops assembled here from the record.
        let r = &d.record;
        assert_certified_margin(closed_loop_check(r), &obsf_loop(&r.a, &r.b, &r.c, r));
        let ed = error_dynamics(&r.a, &r.b, &r.c, &r.dc, &r.l);
        assert_certified_margin(&r.certificate.observer.error_dynamics, &ed);
        // The matching equation (12), recomputed here from the record.
        let res = matching_residual(&setup, d);
        assert!(res < 1e-8, "{name}: matching residual {res:e}");
        // K = B_cᵀQ_c.
        let k = phs_core::dense::matmul(d.record.bc.transpose(), d.record.qc.as_ref());
        assert!((&k - &d.record.k).norm_max() <= 1e-9 * d.record.k.norm_max());
    }
    let plant = setup.plant(None).unwrap();
    for sc in ["ft", "obsf_lmi", "obsf_cons"] {
        let sim = setup.run_scenario(&plant, &set, sc, None).unwrap();
        let t = sim.metrics.settling.time();
        assert!(
            t.is_some_and(|t| t > 0.0 && t < 40.0),
            "{sc}: {:?}",
            sim.metrics.settling
        );
        // The observer converges: the estimate of C_q1 approaches the true value.
        let (y, yh) = (
            sim.trajectory.signal("C_q1").unwrap(),
            sim.trajectory.signal("C_q1_hat").unwrap(),
        );
        let last = y.len() - 1;
        assert!(
            (y[last] - yh[last]).abs() < 1e-3 * y[0].abs(),
            "{sc}: estimate did not converge"
        );
    }
}

#[test]
fn beam_on_a_coarse_grid_end_to_end() {
    // The paper's beam tables on a 12-state design model and a 36-state plant, 3 s horizon,
    // set on the parsed config (a field that does not exist does not compile).
    let mut loaded = default_config("timoshenko");
    match &mut loaded.config.model {
        ModelConfig::Timoshenko(t) => (t.design_n_d, t.plant_n_d) = (3, 9),
        other => panic!("configs/timoshenko.toml is not a beam: {other:?}"),
    }
    let sim = loaded.config.simulation.as_mut().expect("[simulation]");
    (sim.horizon, sim.dt, sim.record_every) = (3.0, 1e-3, 10);
    let setup = Setup::new(loaded).unwrap();
    assert_eq!(setup.design.phs.n(), 12);
    let set = setup
        .design_for(
            &["obsf_lmi".to_string(), "feedthrough_lqe".to_string()],
            &DesignOptions::default(),
        )
        .unwrap();
    let d = set.designs["obsf_lmi"].as_ref().unwrap();
    // The certified margins are the spectral abscissae of the loops assembled here from the
    // record, computed by another eigenvalue routine.
    let rec = &d.record;
    assert_certified_margin(
        closed_loop_check(rec),
        &obsf_loop(&rec.a, &rec.b, &rec.c, rec),
    );
    let ed = error_dynamics(&rec.a, &rec.b, &rec.c, &rec.dc, &rec.l);
    assert_certified_margin(&rec.certificate.observer.error_dynamics, &ed);
    // The simulated loop on the 36-state plant is the midpoint map of the loop assembled here
    // from the plant's matrices and the record, z ← (I − hM/2)⁻¹(I + hM/2) z, sample by sample.
    let plant = setup.plant(None).unwrap();
    assert_eq!(plant.n(), 36);
    let PlantModel::Linear { outputs, x0, .. } = &plant else {
        panic!("the beam's plant is linear")
    };
    let fine = phs_pipeline::model::discretize_model(&setup.loaded, 9)
        .unwrap()
        .expect("a BC-PHS model")
        .to_linear_phs()
        .unwrap();
    let m_plant = obsf_loop(&fine.a(), &fine.b().to_owned(), &fine.c(), rec);
    let ob = setup.run_scenario(&plant, &set, "obsf_lmi", None).unwrap();
    let w = ob.trajectory.signal("C_w").unwrap();
    let row = &outputs["C_w"][0];
    let nn = m_plant.nrows();
    let h = 0.5 * ob.dt;
    let eye = |s: f64| {
        Mat::from_fn(nn, nn, |i, j| {
            f64::from(u8::from(i == j)) + s * m_plant[(i, j)]
        })
    };
    let step = matmul(
        phs_core::dense::inverse("I − hM/2", eye(-h).as_ref())
            .unwrap()
            .as_ref(),
        eye(h).as_ref(),
    );
    let mut z: Vec<f64> = x0
        .iter()
        .copied()
        .chain(std::iter::repeat(0.0))
        .take(nn)
        .collect();
    let scale = w.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    for (k, wk) in w.iter().enumerate() {
        let w_ref: f64 = row.iter().zip(&z).map(|(r, x)| r * x).sum();
        assert!(
            (wk - w_ref).abs() <= 1e-9 * scale,
            "C_w at sample {k}: simulated {wk:e}, midpoint map {w_ref:e}"
        );
        for _ in 0..10 {
            z = (0..nn)
                .map(|i| (0..nn).map(|j| step[(i, j)] * z[j]).sum())
                .collect();
        }
    }
    assert_eq!(w.len(), 301);
    // The initial tip deflection is the static one of the paper's tip force: 0.01 + 0.01/3.
    let ft = setup
        .run_scenario(&plant, &set, "feedthrough_lqe", None)
        .unwrap();
    let w0 = ft.trajectory.signal("C_w").unwrap()[0];
    assert!((w0 - 0.04 / 3.0).abs() < 2e-3, "w(b, 0) = {w0}");
}

#[test]
fn mems_equilibrium_linearization_and_lqe_loop() {
    let setup = Setup::new(default_config("mems")).unwrap();
    let eq = setup.nonlinear.clone().unwrap();
    assert!((eq.y[0] / 2.1654e-7 - 1.0).abs() < 1e-3);
    // C₃ = (q_max − q*)/(A_s ε r) > 0 (the paper prints −q* − q_max).
    let c = setup.design.phs.c();
    assert!(c[(0, 2)] > 0.0);
    let obs = setup
        .design_observer("lqe", &DesignOptions::default())
        .unwrap();
    let phs = &setup.design.phs;
    let ed = error_dynamics(&phs.a(), &phs.b().to_owned(), &c, &setup.dc, &obs.gain.l);
    assert_certified_margin(&obs.gain.certificate.error_dynamics, &ed);
    let mut set = phs_pipeline::design::DesignSet::default();
    set.observers.insert("lqe".into(), Ok(obs));
    let plant = setup.plant(None).unwrap();
    let t = phs_pipeline::simulation::TimeSettings {
        horizon: 2e-3,
        dt: 1e-6,
        record_every: 10,
    };
    let sim = setup
        .run_scenario(&plant, &set, "feedthrough_lqe", Some(t))
        .unwrap();
    let q = sim.trajectory.signal("Q").unwrap();
    // Q(0) = 0.9 Q*, driven back towards Q* by u = u* − D_c(y − y*).
    assert!((q[0] / eq.x[2] - 0.9).abs() < 1e-12);
    let last = q[q.len() - 1];
    assert!((last - eq.x[2]).abs() < (q[0] - eq.x[2]).abs());
}

/// The MEMS loops with Table IV's LMI observer (fastest error mode −6.5e7 s⁻¹, `L` up to
/// 2.2e8): the nonlinear Newton step converges (its dense LU pivots in every column here), the
/// estimate converges to the state, and the relaxed OBSF loop settles. On the scenario's own step
/// (0.1 µs, resolving the stiff mode), over 5 ms: the certified error-dynamics margin (571 s⁻¹)
/// bounds the decay of the slowest error mode by e^(−2.9) ≈ 0.06 over that horizon.
#[test]
fn mems_lmi_observer_loops_run_and_the_estimate_converges() {
    let setup = Setup::new(default_config("mems")).unwrap();
    let eq = setup.nonlinear.clone().unwrap();
    let set = setup
        .design_for(
            &["feedthrough_lmi".into(), "obsf_lmi_relaxed".into()],
            &DesignOptions::default(),
        )
        .unwrap();
    let plant = setup.plant(None).unwrap();
    let t = phs_pipeline::simulation::TimeSettings {
        horizon: 5e-3,
        dt: 1e-6,
        record_every: 10,
    };
    for sc in ["feedthrough_lmi", "obsf_lmi_relaxed"] {
        let sim = setup
            .run_scenario(&plant, &set, sc, Some(t))
            .unwrap_or_else(|e| panic!("{sc}: {e}"));
        assert_eq!(sim.dt, 1e-7, "{sc}: the scenario's dt override applies");
        let (q, qh) = (
            sim.trajectory.signal("Q").unwrap(),
            sim.trajectory.signal("Q_hat").unwrap(),
        );
        // Recorded every 10 µs as configured (dt·record_every kept): 5 ms → 501 samples.
        assert_eq!(q.len(), 501, "{sc}");
        let last = q.len() - 1;
        let (e0, e1) = (q[0] - qh[0], q[last] - qh[last]);
        assert!(e0.abs() > 0.05 * eq.x[2], "{sc}: initial error {e0:e}");
        assert!(e1.abs() < 0.05 * e0.abs(), "{sc}: Q − Q̂ = {e0:e} → {e1:e}");
        assert!((q[last] - eq.x[2]).abs() < (q[0] - eq.x[2]).abs(), "{sc}");
    }
}

#[test]
fn sweeping_a_parameter_changes_the_design() {
    let l = small();
    let l2 = with_param(&l, "feedback.lmi.Delta1", 0.03).unwrap();
    let s2 = Setup::new(l2).unwrap();
    let set = s2
        .design_for(&["obsf_lmi".into()], &DesignOptions::default())
        .unwrap();
    let d = set.designs["lmi_lmi"].as_ref().unwrap();
    // Q_c ⪰ Δ₁ = 0.03 I is certified.
    let b = d
        .record
        .certificate
        .feedback
        .bounds
        .iter()
        .find(|b| b.name.contains("Delta1"))
        .unwrap();
    assert!(b.pass && b.min_eig >= -1e-9, "{b:?}");
    let qmin = phs_core::dense::sym_eig_range("Qc", d.record.qc.as_ref())
        .unwrap()
        .0;
    assert!(qmin >= 0.03 * (1.0 - 1e-6), "λ_min(Q_c) = {qmin}");
}

#[test]
fn a_saved_design_simulates_exactly_like_a_fresh_one() {
    let setup = Setup::new(small()).unwrap();
    let set = setup.design_all(&DesignOptions::default());
    let text = serde_json::to_string(&phs_pipeline::records::DesignsFile::of(&set)).unwrap();
    let saved = phs_pipeline::records::designs_from_json(&text, "designs.json").unwrap();
    // The recorded parameters read back as the config's entries.
    for (name, d) in &set.designs {
        if let Ok(d) = d {
            let s = saved.designs[name].as_ref().unwrap();
            assert_eq!(d.params, s.params, "{name}");
        }
    }
    let plant = setup.plant(None).unwrap();
    for sc in ["ft", "obsf_lmi", "obsf_cons"] {
        let a = setup.run_scenario(&plant, &set, sc, None).unwrap();
        let b = setup.run_scenario(&plant, &saved, sc, None).unwrap();
        assert_eq!(a.trajectory.signals, b.trajectory.signals, "{sc}");
    }
    // A corrupted record is an error naming the design.
    let bad = text.replacen("\"Qc\":[[", "\"Qc\":[[-", 1);
    let e = phs_pipeline::records::designs_from_json(&bad, "designs.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("designs.json: designs."), "{e}");
}

/// Table IV's LMI observer on the MEMS (natural annihilator) is certified. Its R_d spans
/// 1e−7 … 1e13, so R_d ≻ 0 is only decidable through the congruence T R_d Tᵀ of Corollary 1;
/// the direct eigenvalue test is below rounding and used to reject this design.
#[test]
fn mems_table_iv_lmi_observer_is_certified() {
    let setup = Setup::new(default_config("mems")).unwrap();
    let obs = setup
        .design_observer("lmi", &DesignOptions::default())
        .unwrap();
    // The certified error-dynamics margin is the spectral abscissa of A_D − LC recomputed here
    // (faer's eigenvalues; the certificate uses LAPACK's).
    let phs = &setup.design.phs;
    let ed = error_dynamics(
        &phs.a(),
        &phs.b().to_owned(),
        &phs.c(),
        &setup.dc,
        &obs.gain.l,
    );
    assert_certified_margin(&obs.gain.certificate.error_dynamics, &ed);
}

/// On a max-margin objective with an inactive cap (a unique optimum, so both backends
/// must return the same point up to their tolerances) Clarabel and the structured backend give
/// certified designs whose gains and closed-loop settling times agree. The paper's beam with the
/// LQE observer (unique: a CARE) and Table II's LQE column for Corollary 2; the loop is simulated
/// on an n_d = 30 plant with 1 ms steps for the paper's 15 s.
#[test]
fn structured_and_clarabel_agree_on_the_max_margin_design() {
    use phs_lmi::design::{Centering, Solver};
    let mut base = default_config("timoshenko");
    // Let the options choose the backend (the config pins `solver = "structured"`).
    assert_eq!(set_solver(&mut base, None), 3);
    let setup = Setup::new(base).unwrap();
    let plant = setup.plant(Some(30)).unwrap();
    let time = phs_pipeline::simulation::TimeSettings {
        horizon: 15.0,
        dt: 1e-3,
        record_every: 10,
    };
    let mut runs = Vec::new();
    for solver in [Solver::Clarabel, Solver::Structured] {
        let opts = DesignOptions {
            solver,
            centering: Centering::MaxMargin { cap: 0.9 },
            ..DesignOptions::default()
        };
        let set = setup.design_for(&["obsf_lqe".into()], &opts).unwrap();
        let d = set.designs["obsf_lqe"]
            .as_ref()
            .unwrap_or_else(|e| panic!("{solver:?}: {e}"));
        let r = &d.record;
        assert_certified_margin(closed_loop_check(r), &obsf_loop(&r.a, &r.b, &r.c, r));
        let want = match solver {
            Solver::Clarabel => "clarabel",
            Solver::Structured => "structured",
        };
        let stages = &d.record.solver.stages;
        assert!(
            stages.iter().any(|s| s.backend == want),
            "{solver:?}: {stages:?}"
        );
        let tau: Vec<f64> = stages.iter().filter_map(|s| s.margin).collect();
        assert!(
            tau.iter().all(|&t| t > 0.0 && t < 0.5),
            "{solver:?}: the cap must be inactive, τ* = {tau:?}"
        );
        let sim = setup
            .run_scenario(&plant, &set, "obsf_lqe", Some(time))
            .unwrap();
        let w = sim.trajectory.signal("C_w").unwrap().to_vec();
        runs.push((d.record.k.clone(), tau, sim.metrics.settling.time(), w));
    }
    let (k0, tau0, t0, w0) = &runs[0];
    let (k1, tau1, t1, w1) = &runs[1];
    let dk = (k0 - k1).norm_max() / k0.norm_max();
    assert!(
        (tau0[0] - tau1[0]).abs() <= 1e-6 * tau0[0],
        "τ* {tau0:?} vs {tau1:?}"
    );
    // The optimal margin is unique (τ* agrees to 1e−9) but the objective is flat along some
    // directions of X at the solvers' 1e−8 gap: measured ‖K_c − K_s‖/‖K‖ = 5.7e−3, settling
    // times 8.6420 vs 8.6414 s.
    assert!(dk < 2e-2, "K differs by {dk:e}");
    let dw = w0
        .iter()
        .zip(w1)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        dw <= 1e-3 * w0[0].abs(),
        "tip displacements differ by {dw:e}"
    );
    match (t0, t1) {
        (Some(a), Some(b)) => assert!((a - b).abs() <= 1e-3 * a, "settling {a} vs {b}"),
        (None, None) => {}
        _ => panic!("one loop settles, the other does not: {t0:?} vs {t1:?}"),
    }
}

/// The design files of the nonlinear configs (the MEMS, badly scaled; `relax` designs; an
/// expression model) read back: every certificate recomputed from the file passes and matches
/// the stored one, and the record carries the operating point, which must be the config's.
#[test]
fn nonlinear_design_files_recheck_and_carry_their_operating_point() {
    for name in ["mems", "pendulum"] {
        let setup = Setup::new(default_config(name)).unwrap();
        let set = setup.design_all(&DesignOptions::default());
        let v = serde_json::to_value(phs_pipeline::records::DesignsFile::of(&set)).unwrap();
        let text = v.to_string();
        let back = phs_pipeline::design_file::read_designs(&setup, &text, "d.json")
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let (first, rec) = v["designs"].as_object().unwrap().iter().next().unwrap();
        assert_eq!(
            back.designs.len(),
            v["designs"].as_object().unwrap().len(),
            "{name}"
        );
        let op = &rec["params"]["operating_point"];
        let nl = setup.nonlinear.as_ref().unwrap();
        assert_eq!(op["x_star"], serde_json::json!(nl.x), "{name}");
        assert_eq!(op["u_star"], serde_json::json!(nl.u), "{name}");
        assert!(rec["feedback_structure"]["X"].is_array(), "{name}");
        assert!(rec["feedback_structure"]["A_c"].is_array(), "{name}");
        assert!(rec["feedback_structure"]["Delta1"].is_array(), "{name}");
        // Another equilibrium: refused, naming the field.
        let mut bad = v.clone();
        let x0 = &mut bad["designs"][first]["params"]["operating_point"]["x_star"][0];
        *x0 = serde_json::json!(x0.as_f64().unwrap() * 1.001 + 1e-3);
        let e = phs_pipeline::design_file::read_designs(&setup, &bad.to_string(), "d.json")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!(
                "designs.{first}.params.operating_point: x_star = "
            )),
            "{name}: {e}"
        );
    }
}
