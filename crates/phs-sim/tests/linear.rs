//! Linear closed loop: midpoint = Cayley map, energy conservation, discrete power balance,
//! sparse input, validation errors.
#![allow(
    clippy::needless_range_loop,
    clippy::too_many_arguments,
    clippy::type_complexity
)]

mod common;

use common::{matmul, random_phs, string_chain, Lcg};
use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use faer::Mat;
use phs_sim::{
    ControlLaw, LinearClosedLoop, Observer, Probe, ProbeKind, Recording, Reference, SimError,
    SparseLinearPlant,
};

/// Dense closed-loop matrices `A_cl`, `B_r` built directly from the definitions.
fn closed_loop_dense(
    a: &Mat<f64>,
    b: &Mat<f64>,
    c: &Mat<f64>,
    f: &Mat<f64>,
    gu: &Mat<f64>,
    gy: &Mat<f64>,
    k: &Mat<f64>,
    d: &Mat<f64>,
) -> (Mat<f64>, Mat<f64>) {
    let (n, nc) = (a.nrows(), f.nrows());
    let bdc = matmul(matmul(b.as_ref(), d.as_ref()).as_ref(), c.as_ref());
    let bk = matmul(b.as_ref(), k.as_ref());
    let gyc = matmul(gy.as_ref(), c.as_ref());
    let gudc = matmul(matmul(gu.as_ref(), d.as_ref()).as_ref(), c.as_ref());
    let guk = matmul(gu.as_ref(), k.as_ref());
    let acl = Mat::from_fn(n + nc, n + nc, |i, j| match (i < n, j < n) {
        (true, true) => a[(i, j)] - bdc[(i, j)],
        (true, false) => -bk[(i, j - n)],
        (false, true) => gyc[(i - n, j)] - gudc[(i - n, j)],
        (false, false) => f[(i - n, j - n)] - guk[(i - n, j - n)],
    });
    let br = Mat::from_fn(n + nc, b.ncols(), |i, j| {
        if i < n {
            b[(i, j)]
        } else {
            gu[(i - n, j)]
        }
    });
    (acl, br)
}

fn all_states(n: usize, nc: usize) -> Recording {
    Recording::new(1)
        .with_plant_states("x", n)
        .with_observer_states("xh", nc)
}

#[test]
fn midpoint_equals_cayley_map_with_reference() {
    let mut g = Lcg(7);
    let (n, m, nc) = (9, 2, 4);
    let p = random_phs(&mut g, n, m, 0.3);
    let f = g.mat(nc, nc);
    let gu = g.mat(nc, m);
    let gy = g.mat(nc, m);
    let k = g.mat(m, nc);
    let d = Mat::from_fn(m, m, |i, j| if i == j { 0.5 } else { 0.1 });
    let obs = Observer::from_matrices(f.clone(), gu.clone(), gy.clone()).unwrap();
    let law = ControlLaw::Obsf {
        k: k.clone(),
        dc: d.clone(),
    };
    let dt = 0.01;
    let sp = SparseLinearPlant::from_dense(&p);
    let lp = LinearClosedLoop::new(&sp, obs, &law, dt).unwrap();
    let x0: Vec<f64> = (0..n).map(|_| g.next()).collect();
    let xh0: Vec<f64> = (0..nc).map(|_| g.next()).collect();
    let refsig = Reference::closure(|t, r| {
        r[0] = (3.0 * t).sin();
        r[1] = 0.5;
    });
    let steps = 300;
    let tr = lp
        .simulate(&x0, &xh0, steps, &refsig, &all_states(n, nc))
        .unwrap();

    // Closed form: z_{k+1} = Φ z_k + (I − hA)⁻¹ Δt B_r r_{k+½}, Φ = (I − hA)⁻¹(I + hA).
    let (acl, br) = closed_loop_dense(&p.a(), &p.b().to_owned(), &p.c(), &f, &gu, &gy, &k, &d);
    let nn = n + nc;
    let h = dt / 2.0;
    let mm = Mat::from_fn(
        nn,
        nn,
        |i, j| if i == j { 1.0 } else { 0.0 } - h * acl[(i, j)],
    );
    let mp = Mat::from_fn(
        nn,
        nn,
        |i, j| if i == j { 1.0 } else { 0.0 } + h * acl[(i, j)],
    );
    let lu = mm.partial_piv_lu();
    let phi = lu.solve(&mp);
    let gam = lu.solve(&Mat::from_fn(nn, m, |i, j| dt * br[(i, j)]));
    let mut z = Mat::from_fn(nn, 1, |i, _| if i < n { x0[i] } else { xh0[i - n] });
    let mut maxerr = 0.0f64;
    let mut maxz = 0.0f64;
    for kk in 0..=steps {
        for i in 0..nn {
            let name = if i < n {
                format!("x{i}")
            } else {
                format!("xh{}", i - n)
            };
            let s = tr.signal(&name).unwrap()[kk];
            maxerr = maxerr.max((s - z[(i, 0)]).abs());
            maxz = maxz.max(z[(i, 0)].abs());
        }
        let tm = (kk as f64 + 0.5) * dt;
        let r = Mat::from_fn(m, 1, |j, _| if j == 0 { (3.0 * tm).sin() } else { 0.5 });
        z = &phi * &z + &gam * &r;
    }
    assert!(
        maxerr <= 1e-12 * maxz,
        "max error {maxerr:e} vs max |z| {maxz:e}"
    );
}

#[test]
fn lossless_energy_conserved_1e5_steps() {
    let (n, j, q, b) = string_chain(20, 4.0);
    let plant = SparseLinearPlant::from_triplets(n, 1, &j, &[], &q, &b).unwrap();
    let lp = LinearClosedLoop::new(&plant, Observer::none(1), &ControlLaw::OpenLoop, 1e-3).unwrap();
    let x0: Vec<f64> = (0..n).map(|i| ((i * 7 % 11) as f64 - 5.0) / 5.0).collect();
    let rec = Recording::new(1000).with(Probe::new("H", ProbeKind::PlantEnergy));
    let tr = lp
        .simulate(&x0, &[], 100_000, &Reference::Zero, &rec)
        .unwrap();
    let h = tr.signal("H").unwrap();
    let drift = h.iter().map(|v| (v - h[0]).abs()).fold(0.0, f64::max) / h[0];
    assert_eq!(h.len(), 101);
    assert!(drift <= 1e-12, "relative energy drift {drift:e}");
}

#[test]
fn discrete_power_balance_with_inputs_and_dissipation() {
    // Lossy plant under OBSF with a reference: H_{k+1} − H_k = Δt(−e_mᵀRe_m + u_mᵀy_m),
    // checked (i) by the internal residual probe and (ii) from recorded node values, using that
    // for a linear loop all midpoint quantities are averages of node values.
    let mut g = Lcg(11);
    let (n, m, nc) = (8, 2, 3);
    let p = random_phs(&mut g, n, m, 0.5);
    let obs = Observer::from_matrices(g.mat(nc, nc), g.mat(nc, m), g.mat(nc, m)).unwrap();
    let law = ControlLaw::Obsf {
        k: g.mat(m, nc),
        dc: Mat::from_fn(m, m, |i, j| if i == j { 0.2 } else { 0.0 }),
    };
    let dt = 0.02;
    let lp = LinearClosedLoop::new(&SparseLinearPlant::from_dense(&p), obs, &law, dt).unwrap();
    let x0: Vec<f64> = (0..n).map(|_| g.next()).collect();
    let xh0: Vec<f64> = (0..nc).map(|_| g.next()).collect();
    let refsig = Reference::Step {
        at: 0.3,
        value: vec![1.0, -2.0],
    };
    let mut rec = all_states(n, nc)
        .with(Probe::new("H", ProbeKind::PlantEnergy))
        .with(Probe::new("bal", ProbeKind::PowerBalanceResidual));
    for j in 0..m {
        rec = rec.with(Probe::new(format!("u{j}"), ProbeKind::Input(j)));
        rec = rec.with(Probe::new(format!("y{j}"), ProbeKind::Output(j)));
    }
    let steps = 200;
    let tr = lp.simulate(&x0, &xh0, steps, &refsig, &rec).unwrap();
    let h = tr.signal("H").unwrap();
    let hmax = h.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let bal = tr.signal("bal").unwrap();
    let worst = bal.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(worst <= 1e-12 * hmax, "internal balance residual {worst:e}");
    // Independent check from node values (u, y are linear in the state and r is piecewise
    // constant except on the switching step).
    let qm = p.q();
    let rm = p.r();
    let mut worst2 = 0.0f64;
    for k in 0..steps {
        let tm = (k as f64 + 0.5) * dt;
        if (tm - 0.3).abs() < dt {
            continue;
        }
        let xm: Vec<f64> = (0..n)
            .map(|i| {
                0.5 * (tr.signal(&format!("x{i}")).unwrap()[k]
                    + tr.signal(&format!("x{i}")).unwrap()[k + 1])
            })
            .collect();
        let e: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|l| qm[(i, l)] * xm[l]).sum())
            .collect();
        let diss: f64 = (0..n)
            .map(|i| (0..n).map(|l| e[i] * rm[(i, l)] * e[l]).sum::<f64>())
            .sum();
        let sup: f64 = (0..m)
            .map(|j| {
                let um = 0.5
                    * (tr.signal(&format!("u{j}")).unwrap()[k]
                        + tr.signal(&format!("u{j}")).unwrap()[k + 1]);
                let ym = 0.5
                    * (tr.signal(&format!("y{j}")).unwrap()[k]
                        + tr.signal(&format!("y{j}")).unwrap()[k + 1]);
                um * ym
            })
            .sum();
        worst2 = worst2.max((h[k + 1] - h[k] - dt * (sup - diss)).abs());
    }
    assert!(
        worst2 <= 1e-11 * hmax,
        "node-value balance residual {worst2:e}"
    );
}

#[test]
fn obsf_from_controller_matches_proposition_2_form() {
    // With the OBSF law, Observer::from_controller must run x̂̇ = (J_c − R_c)Q_c x̂ + B_c y + B r:
    // compare against an Observer given directly in that form with the law u = r − K x̂ − D y
    // replaced by the equivalent split (F = A_c, G_u = B, G_y = B_c) and K folded out.
    let mut g = Lcg(5);
    let (n, m, nc) = (6, 1, 4);
    let p = random_phs(&mut g, n, m, 0.2);
    let jc0 = g.mat(nc, nc);
    let jc = Mat::from_fn(nc, nc, |i, j| jc0[(i, j)] - jc0[(j, i)]);
    let rc = Mat::from_fn(nc, nc, |i, j| if i == j { 0.3 } else { 0.0 });
    let qc = Mat::from_fn(nc, nc, |i, j| if i == j { 1.0 + i as f64 } else { 0.0 });
    let bc = g.mat(nc, m);
    let dc = Mat::from_fn(m, m, |_, _| 0.7);
    let ctrl = phs_core::PhController::new(jc, rc, qc, bc.clone(), dc).unwrap();
    let bd = g.mat(nc, m);
    let obs = Observer::from_controller(&ctrl, bd.as_ref()).unwrap();
    let sp = SparseLinearPlant::from_dense(&p);
    let dt = 0.05;
    let l1 = LinearClosedLoop::new(&sp, obs, &ControlLaw::obsf(&ctrl), dt).unwrap();
    // The same loop with the controller written as in eq. (11): observer sees u_c = y only and
    // the plant input is u = r − y_c; equivalently F = A_c, G_u = B (for r), G_y = B_c with
    // law (K, D_c) and G_u compensated: G_u u = B(r − Kx̂ − D y) ⇒ use F = A_c + BK, G_y = B_c + BD.
    let ac = ctrl.a();
    let k = ctrl.k();
    let f2 = &ac + &matmul(bd.as_ref(), k.as_ref());
    let gy2 = &bc + &matmul(bd.as_ref(), ctrl.dc());
    let obs2 = Observer::from_matrices(f2, bd.clone(), gy2).unwrap();
    let l2 = LinearClosedLoop::new(&sp, obs2, &ControlLaw::obsf(&ctrl), dt).unwrap();
    let x0: Vec<f64> = (0..n).map(|_| g.next()).collect();
    let xh0 = vec![0.0; nc];
    let (xa, xha) = l1.run_final(&x0, &xh0, 100).unwrap();
    let (xb, xhb) = l2.run_final(&x0, &xh0, 100).unwrap();
    for (a, b) in xa.iter().chain(&xha).zip(xb.iter().chain(&xhb)) {
        assert!((a - b).abs() <= 1e-13 * (1.0 + a.abs()));
    }
    // And the closed-loop controller matrix equals A_c: check one step against the dense form
    // with F = A_c, G_u = B_d, G_y = B_c and K = 0 for the observer part.
    let (acl, _) = closed_loop_dense(
        &p.a(),
        &p.b().to_owned(),
        &p.c(),
        &obs_f(&ctrl, &bd),
        &bd,
        &(&bc + &matmul(bd.as_ref(), ctrl.dc())),
        &k,
        &ctrl.dc().to_owned(),
    );
    let lower_right = Mat::from_fn(nc, nc, |i, j| acl[(n + i, n + j)]);
    assert!((&lower_right - &ac).norm_max() <= 1e-12 * ac.norm_max());
    let lower_left = Mat::from_fn(nc, n, |i, j| acl[(n + i, j)]);
    let bcc = matmul(bc.as_ref(), p.c().as_ref());
    assert!((&lower_left - &bcc).norm_max() <= 1e-12 * bcc.norm_max().max(1.0));
}

fn obs_f(ctrl: &phs_core::PhController, bd: &Mat<f64>) -> Mat<f64> {
    &ctrl.a() + &matmul(bd.as_ref(), ctrl.k().as_ref())
}

#[test]
fn faer_sparse_input_and_permuted_ordering_match_dense() {
    // A chain whose states are scrambled: RCM must recover a narrow band, results must come
    // back in the caller's ordering and agree with the dense path.
    let (n, j, q, b) = string_chain(15, 2.0);
    let perm: Vec<usize> = (0..n).map(|i| (i * 7) % n).collect(); // 7 coprime with 30
    let map = |t: &[(usize, usize, f64)],
               cols_are_states: bool|
     -> Vec<Triplet<usize, usize, f64>> {
        t.iter()
            .map(|&(r, c, v)| Triplet::new(perm[r], if cols_are_states { perm[c] } else { c }, v))
            .collect()
    };
    let jm = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &map(&j, true)).unwrap();
    let rm = SparseColMat::<usize, f64>::try_new_from_triplets(
        n,
        n,
        &[Triplet::new(perm[3], perm[3], 0.1)],
    )
    .unwrap();
    let qm = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &map(&q, true)).unwrap();
    let bm = SparseColMat::<usize, f64>::try_new_from_triplets(n, 1, &map(&b, false)).unwrap();
    let sp = SparseLinearPlant::new(&jm, &rm, &qm, &bm).unwrap();
    let dense =
        phs_core::LinearPhs::new(jm.to_dense(), rm.to_dense(), qm.to_dense(), bm.to_dense())
            .unwrap();
    let sd = SparseLinearPlant::from_dense(&dense);
    let law = ControlLaw::FeedthroughOnly {
        dc: Mat::from_fn(1, 1, |_, _| 0.3),
    };
    let l1 = LinearClosedLoop::new(&sp, Observer::none(1), &law, 1e-2).unwrap();
    let l2 = LinearClosedLoop::new(&sd, Observer::none(1), &law, 1e-2).unwrap();
    let (kl, ku) = l1.plant_factor_bandwidths();
    assert!(kl <= 3 && ku <= 6, "band after RCM: ({kl}, {ku})");
    let x0: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
    let (xa, _) = l1.run_final(&x0, &[], 500).unwrap();
    let (xb, _) = l2.run_final(&x0, &[], 500).unwrap();
    // Against a dense Cayley propagation in the caller's ordering.
    let a = dense.a();
    let c = dense.c();
    let bb = dense.b().to_owned();
    let acl = &a
        - &matmul(
            matmul(bb.as_ref(), Mat::from_fn(1, 1, |_, _| 0.3).as_ref()).as_ref(),
            c.as_ref(),
        );
    let h = 0.5e-2;
    let mm = Mat::from_fn(
        n,
        n,
        |i, j| if i == j { 1.0 } else { 0.0 } - h * acl[(i, j)],
    );
    let mp = Mat::from_fn(
        n,
        n,
        |i, j| if i == j { 1.0 } else { 0.0 } + h * acl[(i, j)],
    );
    let phi = mm.partial_piv_lu().solve(&mp);
    let mut z = Mat::from_fn(n, 1, |i, _| x0[i]);
    for _ in 0..500 {
        z = &phi * &z;
    }
    for i in 0..n {
        assert!(
            (xa[i] - z[(i, 0)]).abs() <= 1e-12,
            "{i}: {} vs {}",
            xa[i],
            z[(i, 0)]
        );
        assert!((xb[i] - xa[i]).abs() <= 1e-13);
    }
}

#[test]
fn invalid_inputs_are_named() {
    let (n, mut j, q, b) = string_chain(4, 1.0);
    j.push((0, 3, 1.0)); // breaks skew symmetry
    let e = SparseLinearPlant::from_triplets(n, 1, &j, &[], &q, &b).unwrap_err();
    assert!(e.to_string().contains("plant.J"), "{e}");
    let (n, j, mut q, b) = string_chain(4, 1.0);
    q[2].2 = -1.0;
    let e = SparseLinearPlant::from_triplets(n, 1, &j, &[], &q, &b).unwrap_err();
    assert!(
        e.to_string().contains("plant.Q") && e.to_string().contains("positive definite"),
        "{e}"
    );
    let (n, j, q, b) = string_chain(4, 1.0);
    let e = SparseLinearPlant::from_triplets(n, 1, &j, &[(0, 0, -1.0)], &q, &b).unwrap_err();
    assert!(e.to_string().contains("plant.R"), "{e}");
    let plant = SparseLinearPlant::from_triplets(n, 1, &j, &[], &q, &b).unwrap();
    let e =
        LinearClosedLoop::new(&plant, Observer::none(2), &ControlLaw::OpenLoop, 0.1).unwrap_err();
    assert!(matches!(e, SimError::Invalid { .. }), "{e}");
    let e =
        LinearClosedLoop::new(&plant, Observer::none(1), &ControlLaw::OpenLoop, -1.0).unwrap_err();
    assert!(e.to_string().contains("dt"));
    let lp = LinearClosedLoop::new(&plant, Observer::none(1), &ControlLaw::OpenLoop, 0.1).unwrap();
    let bad = Recording::new(1).with(Probe::new("Hc", ProbeKind::ControllerEnergy));
    let e = lp
        .simulate(&vec![0.0; n], &[], 3, &Reference::Zero, &bad)
        .unwrap_err();
    assert!(e.to_string().contains("energy matrix"), "{e}");
    let e = lp
        .simulate(&[0.0], &[], 3, &Reference::Zero, &Recording::new(1))
        .unwrap_err();
    assert!(e.to_string().contains("x0"), "{e}");
}

#[test]
fn long_chain_two_chain_solver_with_controller_equals_cayley_map() {
    // n = 60 ≥ 32: the plant block is solved by the two-chain (twisted) band kernels with the
    // controller's action on the port rows and the fused midpoint update; compare with the
    // dense Cayley map.
    let (ne, m, nc) = (30, 2, 5);
    let (n, j, q, mut b) = string_chain(ne, 3.0);
    b.push((0, 1, 0.5));
    b.push((n / 2, 1, -0.25));
    let r = vec![(4, 4, 0.2), (n - 3, n - 3, 0.1)];
    let sp = SparseLinearPlant::from_triplets(n, m, &j, &r, &q, &b).unwrap();
    let dense = |t: &[(usize, usize, f64)], c: usize| {
        let mut a = Mat::<f64>::zeros(n, c);
        for &(i, k, v) in t {
            a[(i, k)] += v;
        }
        a
    };
    let p =
        phs_core::LinearPhs::new(dense(&j, n), dense(&r, n), dense(&q, n), dense(&b, m)).unwrap();
    let mut g = Lcg(31);
    let f = Mat::from_fn(nc, nc, |i, k| g.next() - if i == k { 2.0 } else { 0.0 });
    let gu = g.mat(nc, m);
    let gy = g.mat(nc, m);
    let k = g.mat(m, nc);
    let d = Mat::from_fn(m, m, |i, k| if i == k { 0.3 } else { 0.05 });
    let obs = Observer::from_matrices(f.clone(), gu.clone(), gy.clone()).unwrap();
    let law = ControlLaw::Obsf {
        k: k.clone(),
        dc: d.clone(),
    };
    let dt = 2e-3;
    let lp = LinearClosedLoop::new(&sp, obs, &law, dt).unwrap();
    assert_eq!(lp.plant_product_storage(), "pair-diagonal");
    let (kl, ku) = lp.plant_factor_bandwidths();
    assert!(kl <= 3 && ku <= 3, "per-lane bandwidths ({kl}, {ku})");
    let x0: Vec<f64> = (0..n).map(|i| (i as f64 * 0.21).cos()).collect();
    let xh0: Vec<f64> = (0..nc).map(|_| g.next()).collect();
    let refsig = Reference::closure(|t, r| {
        r[0] = (5.0 * t).sin();
        r[1] = -0.4;
    });
    let steps = 400;
    let tr = lp
        .simulate(&x0, &xh0, steps, &refsig, &all_states(n, nc))
        .unwrap();
    let (acl, br) = closed_loop_dense(&p.a(), &p.b().to_owned(), &p.c(), &f, &gu, &gy, &k, &d);
    let nn = n + nc;
    let h = dt / 2.0;
    let eye = |i: usize, j: usize| if i == j { 1.0 } else { 0.0 };
    let mm = Mat::from_fn(nn, nn, |i, j| eye(i, j) - h * acl[(i, j)]);
    let mp = Mat::from_fn(nn, nn, |i, j| eye(i, j) + h * acl[(i, j)]);
    let lu = mm.partial_piv_lu();
    let phi = lu.solve(&mp);
    let gam = lu.solve(&Mat::from_fn(nn, m, |i, j| dt * br[(i, j)]));
    let mut z = Mat::from_fn(nn, 1, |i, _| if i < n { x0[i] } else { xh0[i - n] });
    let (mut maxerr, mut maxz) = (0.0f64, 0.0f64);
    for kk in 0..=steps {
        for i in 0..nn {
            let name = if i < n {
                format!("x{i}")
            } else {
                format!("xh{}", i - n)
            };
            let s = tr.signal(&name).unwrap()[kk];
            maxerr = maxerr.max((s - z[(i, 0)]).abs());
            maxz = maxz.max(z[(i, 0)].abs());
        }
        let tm = (kk as f64 + 0.5) * dt;
        let rr = Mat::from_fn(m, 1, |j, _| if j == 0 { (5.0 * tm).sin() } else { -0.4 });
        z = &phi * &z + &gam * &rr;
    }
    assert!(
        maxerr <= 1e-12 * maxz,
        "max error {maxerr:e} vs max |z| {maxz:e}"
    );
}
