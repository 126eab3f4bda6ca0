//! Nonlinear MEMS loop: equilibrium from the model, discrete energy balance, agreement with an
//! independent adaptive Dormand–Prince integration over the paper's 10 ms, Newton failure.
#![allow(
    clippy::needless_range_loop,
    clippy::too_many_arguments,
    clippy::type_complexity
)]

mod common;

use common::{dopri5, Mems};
use faer::Mat;
use phs_core::nonlinear::NonlinearPhs;
use phs_sim::{
    discrete_gradient, ControlLaw, NewtonOptions, NonlinearClosedLoop, Observer, OperatingPoint,
    Probe, ProbeKind, Recording, Reference, SimError,
};

const SCALES: [f64; 3] = [1e-6, 1e-12, 1e-11];

struct Setup {
    mems: Mems,
    op: OperatingPoint,
    obs: Observer,
    dc: Mat<f64>,
    k: Mat<f64>,
}

fn setup() -> Setup {
    let mems = Mems::paper();
    let eq = mems.equilibrium(0.5e-6).unwrap();
    let op = OperatingPoint::from_model(&mems, eq.x.to_vec(), vec![eq.u]).unwrap();
    let design = mems.linearize(&eq).unwrap();
    let dc = Mat::from_fn(1, 1, |_, _| 1e4);
    let l = Mat::from_fn(3, 1, |i, _| [1e-3, 0.0, 1e-6][i]);
    let obs = Observer::luenberger(&design, l.as_ref(), dc.as_ref()).unwrap();
    let k = Mat::from_fn(1, 3, |_, j| [1e4, 0.0, 1e9][j]);
    Setup {
        mems,
        op,
        obs,
        dc,
        k,
    }
}

#[test]
fn equilibrium_output_is_computed_from_the_model() {
    let s = setup();
    // Table III: Q* = 4.0363e−11 C, u* = 0.1083 V; y* = u*/r = 2.1654e−7 A (the table's
    // 2.1654e−8 is a factor 10 off).
    assert!((s.op.x[2] / 4.0363e-11 - 1.0).abs() < 1e-4);
    assert!((s.op.u[0] / 0.1083 - 1.0).abs() < 1e-3);
    assert!(
        (s.op.y[0] / 2.1654e-7 - 1.0).abs() < 1e-4,
        "y* = {}",
        s.op.y[0]
    );
    let drift = s.op.drift(&s.mems);
    for (d, sc) in drift.iter().zip([1e-6, 1e-12, 1e-11]) {
        assert!(d.abs() < 1e-12 * sc / 1e-6, "drift {drift:?}");
    }
    // Started at the equilibrium with δx̂ = 0, the OBSF loop stays there.
    let nl = NonlinearClosedLoop::new(
        &s.mems,
        s.obs.clone(),
        &ControlLaw::Obsf {
            k: s.k.clone(),
            dc: s.dc.clone(),
        },
        s.op.clone(),
        1e-6,
        NewtonOptions {
            scales: Some(SCALES.to_vec()),
            ..Default::default()
        },
    )
    .unwrap();
    let rec = Recording::new(1000).with_plant_states("x", 3);
    let tr = nl
        .simulate(&s.op.x, &[0.0; 3], 2000, &Reference::Zero, &rec)
        .unwrap();
    for i in 0..3 {
        let v = *tr.signal(&format!("x{i}")).unwrap().last().unwrap();
        assert!(
            (v - s.op.x[i]).abs() <= 1e-9 * SCALES[i],
            "x{i}: {v} vs {}",
            s.op.x[i]
        );
    }
    // With the table's y* the loop is driven away from x* (D_c·Δy* = 1e4·1.9e−7 V).
    let mut wrong = s.op.clone();
    wrong.y[0] = 2.1654e-8;
    let nl = NonlinearClosedLoop::new(
        &s.mems,
        s.obs.clone(),
        &ControlLaw::FeedthroughOnly { dc: s.dc.clone() },
        wrong,
        1e-6,
        NewtonOptions {
            scales: Some(SCALES.to_vec()),
            ..Default::default()
        },
    )
    .unwrap();
    let tr = nl
        .simulate(&s.op.x, &[0.0; 3], 2000, &Reference::Zero, &rec)
        .unwrap();
    let q = *tr.signal("x0").unwrap().last().unwrap();
    assert!((q - s.op.x[0]).abs() > 1e-3 * s.op.x[0], "q = {q}");
}

#[test]
fn avf_discrete_gradient_identity() {
    let m = Mems::paper();
    let xs = m.equilibrium(0.5e-6).unwrap().x;
    let mut g = common::Lcg(3);
    for _ in 0..50 {
        let x0: Vec<f64> = (0..3).map(|i| xs[i] + 0.2 * SCALES[i] * g.next()).collect();
        let x1: Vec<f64> = (0..3).map(|i| x0[i] + 0.1 * SCALES[i] * g.next()).collect();
        let mut dg = [0.0; 3];
        discrete_gradient(&m, &x0, &x1, &mut dg);
        let lhs: f64 = (0..3).map(|i| dg[i] * (x1[i] - x0[i])).sum();
        let rhs = m.hamiltonian(&x1) - m.hamiltonian(&x0);
        assert!(
            (lhs - rhs).abs() <= 1e-14 * m.hamiltonian(&x0),
            "{lhs:e} vs {rhs:e}"
        );
    }
}

#[test]
fn discrete_energy_balance_holds_every_step() {
    let s = setup();
    let nl = NonlinearClosedLoop::new(
        &s.mems,
        s.obs.clone(),
        &ControlLaw::Obsf {
            k: s.k.clone(),
            dc: s.dc.clone(),
        },
        s.op.clone(),
        1e-6,
        NewtonOptions {
            scales: Some(SCALES.to_vec()),
            ..Default::default()
        },
    )
    .unwrap();
    let x0 = vec![s.op.x[0], s.op.x[1], 0.9 * s.op.x[2]];
    let rec = Recording::new(1)
        .with(Probe::new("H", ProbeKind::PlantEnergy))
        .with(Probe::new("bal", ProbeKind::PowerBalanceResidual));
    let r = Reference::Step {
        at: 2e-3,
        value: vec![5e-3],
    };
    let tr = nl.simulate(&x0, &[0.0; 3], 5000, &r, &rec).unwrap();
    let h = tr.signal("H").unwrap();
    let hmax = h.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let dhmax = h.windows(2).fold(0.0f64, |a, w| a.max((w[1] - w[0]).abs()));
    let bal = tr.signal("bal").unwrap();
    let worst = bal.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(
        worst <= 1e-12 * hmax,
        "balance residual {worst:e}, max H {hmax:e}, max ΔH {dhmax:e}"
    );
    assert!(
        dhmax > 1e6 * worst,
        "the test must exercise energy exchange"
    );
}

/// Continuous closed loop for the reference integrator (written independently of the library's
/// residual): state (q, p, Q, δx̂).
fn rhs(s: &Setup, law_k: &Mat<f64>, t: f64, r_at: f64, r_val: f64, z: &[f64], out: &mut [f64]) {
    let m = &s.mems.params;
    let mut gh = [0.0; 3];
    s.mems.grad_hamiltonian(&z[..3], &mut gh);
    let y = gh[2] / m.r;
    let dy = y - s.op.y[0];
    let r = if t >= r_at { r_val } else { 0.0 };
    let kx: f64 = (0..3).map(|j| law_k[(0, j)] * z[3 + j]).sum();
    let du = r - kx - s.dc[(0, 0)] * dy;
    let u = s.op.u[0] + du;
    out[0] = gh[1];
    out[1] = -gh[0] - m.b * gh[1];
    out[2] = -gh[2] / m.r + u / m.r;
    let (f, gu, gy) = (s.obs.f(), s.obs.g_u(), s.obs.g_y());
    for i in 0..3 {
        out[3 + i] =
            (0..3).map(|j| f[(i, j)] * z[3 + j]).sum::<f64>() + gu[(i, 0)] * du + gy[(i, 0)] * dy;
    }
}

/// Max over the 10 ms horizon of |x_mid − x_ref| / max|x_ref| per component.
fn errors_vs_dopri(s: &Setup, k: &Mat<f64>, dt: f64) -> Vec<f64> {
    let law = ControlLaw::Obsf {
        k: k.clone(),
        dc: s.dc.clone(),
    };
    let nl = NonlinearClosedLoop::new(
        &s.mems,
        s.obs.clone(),
        &law,
        s.op.clone(),
        dt,
        NewtonOptions {
            scales: Some(SCALES.to_vec()),
            ..Default::default()
        },
    )
    .unwrap();
    let x0 = vec![s.op.x[0], s.op.x[1], 0.9 * s.op.x[2]];
    let steps = (10e-3 / dt).round() as usize;
    let rec = Recording::new(steps / 500)
        .with_plant_states("x", 3)
        .with_observer_states("e", 3);
    let tr = nl
        .simulate(&x0, &[0.0; 3], steps, &Reference::Zero, &rec)
        .unwrap();
    let z0: Vec<f64> = x0.iter().copied().chain([0.0; 3]).collect();
    let atol: Vec<f64> = SCALES.iter().chain(&SCALES).map(|v| v * 1e-13).collect();
    let f = |t: f64, z: &[f64], o: &mut [f64]| rhs(s, k, t, f64::INFINITY, 0.0, z, o);
    let refs = dopri5(&f, &z0, 0.0, &tr.t[1..], 1e-12, &atol);
    ["x0", "x1", "x2", "e0", "e1", "e2"]
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let sim = tr.signal(name).unwrap();
            let refc: Vec<f64> = std::iter::once(z0[c])
                .chain(refs.iter().map(|v| v[c]))
                .collect();
            let range = refc.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            sim.iter()
                .zip(&refc)
                .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()))
                / range
        })
        .collect()
}

#[test]
fn matches_adaptive_dormand_prince_over_10ms() {
    // Paper set-up: 10 ms, Δt = 1 µs, Q(0) = 0.9 Q*, observer at the equilibrium.
    let s = setup();
    for (label, k) in [("feedthrough", Mat::zeros(1, 3)), ("obsf", s.k.clone())] {
        let e = errors_vs_dopri(&s, &k, 1e-6);
        eprintln!("{label}: max|err|/max|ref| (q, p, Q, δq̂, δp̂, δQ̂) = {e:?}");
        // q and Q (magnitudes ~q*, Q*) to 1e−5; p oscillates about 0 and is measured against its
        // own amplitude, where the midpoint phase error (ωΔt)²ωT/12 ≈ 2e−5 (ω ≈ 4.1e3 rad/s) shows.
        assert!(e[0] <= 1e-5 && e[2] <= 1e-5, "{label}: {e:?}");
        assert!(e[1] <= 5e-5, "{label}: {e:?}");
        assert!(e[3..].iter().all(|v| *v <= 1e-4), "{label}: {e:?}");
    }
    // Second order: halving Δt divides the momentum error by ≈ 4.
    let e1 = errors_vs_dopri(&s, &Mat::zeros(1, 3), 1e-6);
    let e2 = errors_vs_dopri(&s, &Mat::zeros(1, 3), 0.5e-6);
    let ratio = e1[1] / e2[1];
    eprintln!("p error ratio Δt → Δt/2: {ratio:.3}");
    assert!((3.5..4.5).contains(&ratio), "ratio {ratio}");
}

#[test]
fn newton_failure_is_reported_with_step_time_and_residual() {
    let s = setup();
    let opts = NewtonOptions {
        scales: Some(SCALES.to_vec()),
        tol: 1e-30,
        max_iter: 3,
        ..Default::default()
    };
    let nl = NonlinearClosedLoop::new(
        &s.mems,
        s.obs.clone(),
        &ControlLaw::FeedthroughOnly { dc: s.dc.clone() },
        s.op.clone(),
        1e-6,
        opts,
    )
    .unwrap();
    let x0 = vec![s.op.x[0], s.op.x[1], 0.9 * s.op.x[2]];
    let e = nl
        .simulate(&x0, &[0.0; 3], 10, &Reference::Zero, &Recording::new(1))
        .unwrap_err();
    match &e {
        SimError::NewtonFailed {
            step,
            time,
            residual,
            iterations,
            ..
        } => {
            assert_eq!(*step, 0);
            assert_eq!(*time, 0.0);
            assert!(*residual > 0.0 && *iterations == 3);
        }
        other => panic!("unexpected {other}"),
    }
    assert!(e.to_string().contains("step 0"), "{e}");
    // Missing scale for p (p0 = p* = 0) is a named configuration error.
    let nl = NonlinearClosedLoop::new(
        &s.mems,
        s.obs.clone(),
        &ControlLaw::OpenLoop,
        s.op.clone(),
        1e-6,
        NewtonOptions::default(),
    )
    .unwrap();
    let e = nl
        .simulate(&x0, &[0.0; 3], 10, &Reference::Zero, &Recording::new(1))
        .unwrap_err();
    assert!(e.to_string().contains("newton.scales[1]"), "{e}");
}
