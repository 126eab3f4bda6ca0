//! The matrix-free path of the analytic centre (phase 1 by the method of centres, Newton
//! systems by preconditioned CG on the matrix-free Hessian product) against the dense path
//! (max-margin interior point, assembled Hessian) as the oracle: the same `X`, the same bits on
//! any thread count, and an infeasible system reported with its margin and a valid Farkas
//! certificate.

mod common;
use common::beam;
use faer::Mat;
use phs_lmi::analytic_centre::phase1::margin_start;
use phs_lmi::analytic_centre::{
    analytic_centre, CentreStatus, CgPreconditioner, NewtonSettings, NewtonSystem,
};
use phs_lmi::design::{DesignOptions, NewtonPath, Solver};
use phs_lmi::feedback::{feedback_lmi, Corollary2Params};
use phs_lmi::observer::{observer_lmi, Corollary1Params};
use phs_lmi::problem::{LmiBlock, LmiProblem, Objective, Term, VarId};
use phs_lmi::structured::{self, StructuredSettings};
use phs_lmi::LmiError;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn eye(n: usize) -> Mat<f64> {
    Mat::identity(n, n)
}

fn rel(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    (a - b).norm_max() / b.norm_max()
}

/// The Corollary-2-like margin LMI of `benches/structured.rs` (`Instance::Feasible`): `X`,
/// margin `τ ≤ 100`, blocks `−2Γ₁ + S − A_L X − X A_Lᵀ − τI`, `2Γ₂ − S + A_L X + X A_Lᵀ − τI`,
/// `Δ₁⁻¹ − X − τI`, `X − Δ₂⁻¹ − τI`.
fn corollary2_like(n: usize, seed: u64) -> LmiProblem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let g = Mat::from_fn(n, n, |_, _| rng.gen_range(-1.0..1.0));
    let k = Mat::from_fn(n, n, |_, _| rng.gen_range(-1.0..1.0));
    let sn = (n as f64).sqrt();
    let ggt = phs_core::dense::matmul(g.as_ref(), g.transpose());
    let al = Mat::from_fn(n, n, |i, j| {
        -ggt[(i, j)] / n as f64 - if i == j { 1.0 } else { 0.0 } + (k[(i, j)] - k[(j, i)]) / sn
    });
    let l = Mat::from_fn(n, 1, |_, _| 6.0 / sn * rng.gen_range(-1.0..1.0));
    let b = Mat::from_fn(n, 1, |_, _| 6.0 / sn * rng.gen_range(-1.0..1.0));
    let blt = phs_core::dense::matmul(b.as_ref(), l.transpose());
    let s = &blt + blt.transpose();
    let mut p = LmiProblem::new(Objective::Feasibility);
    let x = p.add_symmetric("X", n);
    let t = p.add_scalar("tau");
    p.objective = Objective::Maximize(vec![(t, 1.0)]);
    let sc = |c: f64| eye(n) * faer::Scale(c);
    p.add_block(
        LmiBlock::new("lyapunov low", &sc(-0.1) + &s)
            .congruence(x, -&al, eye(n))
            .scalar(t, -eye(n)),
    );
    p.add_block(
        LmiBlock::new("lyapunov high", &sc(100.0) - &s)
            .congruence(x, al.clone(), eye(n))
            .scalar(t, -eye(n)),
    );
    p.add_block(
        LmiBlock::new("X upper", sc(10.0))
            .congruence(x, sc(-0.5), eye(n))
            .scalar(t, -eye(n)),
    );
    p.add_block(
        LmiBlock::new("X lower", sc(-0.01))
            .congruence(x, sc(0.5), eye(n))
            .scalar(t, -eye(n)),
    );
    p.add_block(
        LmiBlock::new("tau cap", Mat::from_fn(1, 1, |_, _| 100.0))
            .scalar(t, Mat::from_fn(1, 1, |_, _| -1.0)),
    );
    p
}

/// The blocks without `τ` (and without the cap): the set whose analytic centre is computed.
fn margin_free(p: &LmiProblem) -> LmiProblem {
    LmiProblem {
        vars: p.vars[..1].to_vec(),
        blocks: p.blocks[..4]
            .iter()
            .map(|b| LmiBlock {
                name: b.name.clone(),
                constant: b.constant.clone(),
                terms: b
                    .terms
                    .iter()
                    .filter(|t| matches!(t, Term::Congruence { .. }))
                    .cloned()
                    .collect(),
            })
            .collect(),
        objective: Objective::Feasibility,
    }
}

fn mf_settings() -> NewtonSettings {
    NewtonSettings {
        system: NewtonSystem::MatrixFree,
        ..NewtonSettings::default()
    }
}

/// The matrix-free centre of `p`'s margin-free blocks: phase 1, then CG Newton.
fn matrix_free_centre(p: &LmiProblem, settings: &NewtonSettings) -> (Mat<f64>, u32) {
    let st = margin_start(p, VarId(1), 1e-9, settings, &Default::default()).unwrap();
    assert!(st.feasible && st.margin > 0.0, "{st:?}");
    let c = analytic_centre(&margin_free(p), &st.values[..1], settings).unwrap();
    assert_eq!(c.status, CentreStatus::Converged, "{c:?}");
    assert!(c.cg_iterations > 0);
    (c.values[0].as_matrix().unwrap().clone(), c.cg_iterations)
}

/// The dense oracle: structured max-margin point, then dense Newton.
fn dense_centre(p: &LmiProblem) -> Mat<f64> {
    let sol = structured::solve(p, &StructuredSettings::default()).unwrap();
    let c = analytic_centre(
        &margin_free(p),
        &[sol.values[0].clone()],
        &NewtonSettings::default(),
    )
    .unwrap();
    assert_eq!(c.status, CentreStatus::Converged, "{c:?}");
    assert_eq!(c.cg_iterations, 0);
    c.values[0].as_matrix().unwrap().clone()
}

#[test]
fn same_centre_as_the_dense_path_at_n_40_and_80() {
    for n in [40, 80] {
        let p = corollary2_like(n, n as u64);
        let (x_mf, cg) = matrix_free_centre(&p, &mf_settings());
        let x_d = dense_centre(&p);
        let e = rel(&x_mf, &x_d);
        eprintln!("n = {n}: ‖X_mf − X_dense‖/‖X_dense‖ = {e:.2e} (max entries), {cg} CG");
        assert!(e <= 1e-8, "n = {n}: relative difference {e:.3e}");
        // Without a preconditioner the same point (the preconditioner changes the path only).
        let plain = NewtonSettings {
            preconditioner: CgPreconditioner::Identity,
            ..mf_settings()
        };
        let (x_plain, _) = matrix_free_centre(&p, &plain);
        assert!(rel(&x_plain, &x_d) <= 1e-8);
    }
}

#[test]
fn same_bits_on_one_and_two_threads() {
    let p = corollary2_like(30, 3);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| matrix_free_centre(&p, &mf_settings()))
    };
    let (a, ca) = run(1);
    let (b, cb) = run(2);
    assert_eq!(ca, cb);
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            assert_eq!(a[(i, j)].to_bits(), b[(i, j)].to_bits(), "({i}, {j})");
        }
    }
}

/// `x − 2 − τ ≥ 0`, `1 − x − τ ≥ 0`, `τ ≤ 10⁻³`: the largest margin is `τ* = −½`.
#[test]
fn infeasible_system_reports_its_margin_and_a_farkas_certificate() {
    let one = Mat::from_fn(1, 1, |_, _| 1.0);
    let c = |v: f64| Mat::from_fn(1, 1, |_, _| v);
    let mut p = LmiProblem::new(Objective::Feasibility);
    let x = p.add_symmetric("x", 1);
    let t = p.add_scalar("tau");
    p.add_block(LmiBlock::new("tau cap", c(1e-3)).scalar(t, -&one));
    p.add_block(
        LmiBlock::new("x >= 2", c(-2.0))
            .congruence(x, c(0.5), one.clone())
            .scalar(t, -&one),
    );
    p.add_block(
        LmiBlock::new("x <= 1", c(1.0))
            .congruence(x, c(-0.5), one.clone())
            .scalar(t, -&one),
    );
    let st = margin_start(&p, t, 1e-9, &mf_settings(), &Default::default()).unwrap();
    assert!(!st.feasible);
    assert!(st.margin <= -0.5 + 1e-12, "margin reached {}", st.margin);
    assert!(
        st.upper >= -0.5 - 1e-9 && st.upper < 0.0,
        "upper {}",
        st.upper
    );
    let free = LmiProblem {
        vars: p.vars.clone(),
        blocks: p.blocks[1..]
            .iter()
            .map(|b| LmiBlock {
                name: b.name.clone(),
                constant: b.constant.clone(),
                terms: b
                    .terms
                    .iter()
                    .filter(|t| matches!(t, Term::Congruence { .. }))
                    .cloned()
                    .collect(),
            })
            .collect(),
        objective: Objective::Feasibility,
    };
    let mut free = free;
    free.vars.truncate(1);
    let f = structured::verify_farkas(&free, &st.duals[1..]);
    assert!(f.valid, "{f:?}");
}

/// The beam's full design (Tables I/II, n = 40) on both paths of the design layer: the same
/// `X` of both stages to 1e−8, and the matrix-free reports count their CG iterations.
#[test]
fn beam_design_same_on_both_paths() {
    let plant = beam(10);
    let n = plant.n();
    let dc = eye(2) * faer::Scale(0.1);
    let po = Corollary1Params::scaled_identity(n, 2, 0.1, 5000.0, 1.0, 1000.0, 10.0);
    let pf = Corollary2Params::scaled_identity(n, 0.001, 1000.0, 0.002, 1.0);
    let run = |newton: NewtonPath| {
        let o = DesignOptions {
            solver: Solver::Structured,
            newton,
            ..DesignOptions::default()
        };
        let obs = observer_lmi(&plant, dc.as_ref(), &po, &o).unwrap();
        let fb = feedback_lmi(&plant, dc.as_ref(), obs.l.as_ref(), &pf, &o).unwrap();
        (obs, fb)
    };
    let (od, fd) = run(NewtonPath::Dense);
    let (om, fm) = run(NewtonPath::MatrixFree);
    let so = om.solver.as_ref().unwrap();
    assert_eq!(so.backend, "matrix-free");
    assert!(so.cg_iterations > 0 && fm.solver.cg_iterations > 0);
    assert_eq!(od.solver.as_ref().unwrap().cg_iterations, 0);
    let e1 = rel(&om.dual.unwrap().x, &od.dual.unwrap().x);
    let e2 = rel(&fm.x, &fd.x);
    assert!(e1 <= 1e-8 && e2 <= 1e-8, "{e1:.3e}, {e2:.3e}");
}

/// An infeasible Corollary 2 on the matrix-free path is an `Infeasible` error with the margin.
#[test]
fn infeasible_feedback_on_the_matrix_free_path() {
    let plant = beam(3);
    let n = plant.n();
    let dc = eye(2) * faer::Scale(0.1);
    let po = Corollary1Params::scaled_identity(n, 2, 0.1, 5000.0, 1.0, 1000.0, 10.0);
    // Δ₁ ⪯ Q_c ⪯ Δ₂ with a narrow box and R_c within a narrow band: infeasible.
    let pf = Corollary2Params::scaled_identity(n, 0.999, 1.0, 0.002, 0.0021);
    let o = DesignOptions {
        newton: NewtonPath::MatrixFree,
        ..DesignOptions::default()
    };
    let obs = observer_lmi(&plant, dc.as_ref(), &po, &o).unwrap();
    match feedback_lmi(&plant, dc.as_ref(), obs.l.as_ref(), &pf, &o) {
        Err(LmiError::Infeasible {
            max_margin: Some(t),
            detail,
            ..
        }) => {
            assert!(t < 1e-9, "{t}");
            assert!(detail.contains("matrix-free phase 1"), "{detail}");
        }
        other => panic!("expected Infeasible, got {other:?}"),
    }
}
