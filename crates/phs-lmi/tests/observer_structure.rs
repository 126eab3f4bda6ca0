//! The observer structure recorded in a design file is enough to re-verify the observer from
//! the JSON alone: Corollary 1's bounds (`Λ₁ ≺ Q_d ≺ Λ₂`, the Ξ box, `R_d ≻ 0`) and matching,
//! the LQE Riccati solution, the placed poles. Nothing here uses the certificate code.

mod common;
use common::{random_phs, scaled_eye};
use faer::Mat;
use phs_core::dense::{eigenvalues, matmul, matmul3, spd_inverse, sym_eig_range, sym_part};
use phs_lmi::design::{DesignOptions, DesignRecord};
use phs_lmi::feedback::{feedback_lmi, Corollary2Params};
use phs_lmi::observer::{
    observer_lmi, observer_lqe, observer_place, Corollary1Params, LqeParams, ObserverGain,
};
use phs_lmi::placement::PlaceParams;
use serde_json::Value;

const N: usize = 5;
const M: usize = 2;

fn mat(v: &Value, key: &str) -> Mat<f64> {
    let rows: Vec<Vec<f64>> = v[key]
        .as_array()
        .unwrap_or_else(|| panic!("`{key}` missing"))
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|e| e.as_f64().unwrap())
                .collect()
        })
        .collect();
    let cols = rows.first().map_or(0, |r| r.len());
    Mat::from_fn(rows.len(), cols, |i, j| rows[i][j])
}

fn min_eig(m: &Mat<f64>) -> f64 {
    sym_eig_range("m", sym_part(m.as_ref()).as_ref()).unwrap().0
}

/// The record of `obs` + a Corollary 2 design, as the JSON text a user would get.
fn record_json(obs: &ObserverGain) -> Value {
    let plant = random_phs(N, M, 7);
    let dc = scaled_eye(M, 0.5);
    let pf = Corollary2Params::scaled_identity(N, 1e-3, 1e3, 1e-3, 1e3);
    let fb = feedback_lmi(
        &plant,
        dc.as_ref(),
        obs.l.as_ref(),
        &pf,
        &DesignOptions::default(),
    )
    .unwrap();
    let rec = DesignRecord::new(&plant, dc.as_ref(), obs, &fb);
    let text = serde_json::to_string(&rec).unwrap();
    // The structure reads back exactly (as `xtask simulate --designs FILE` reads records).
    let back: DesignRecord = serde_json::from_str(&text).unwrap();
    assert!(rec.observer_structure.is_some());
    assert_eq!(back.observer_structure, rec.observer_structure);
    serde_json::from_str(&text).unwrap()
}

/// `A_D = A − B D_c C` from the file.
fn a_d_of(rec: &Value) -> Mat<f64> {
    let (a, b, c, dc) = (mat(rec, "A"), mat(rec, "B"), mat(rec, "C"), mat(rec, "Dc"));
    &a - matmul3(b.as_ref(), dc.as_ref(), c.as_ref())
}

#[test]
fn corollary1_bounds_reverify_from_the_json_alone() {
    let plant = random_phs(N, M, 7);
    let dc = scaled_eye(M, 0.5);
    let p = Corollary1Params::scaled_identity(N, M, 0.01, 1000.0, 0.01, 1000.0, 1.0);
    let obs = observer_lmi(&plant, dc.as_ref(), &p, &DesignOptions::default()).unwrap();
    let rec = record_json(&obs);
    let s = &rec["observer_structure"];
    assert_eq!(s["kind"], "Corollary 1 (dual)");
    let (x, qd, jd, rd, sd) = (
        mat(s, "X_d"),
        mat(s, "Q_d"),
        mat(s, "J_d"),
        mat(s, "R_d"),
        mat(s, "S_d"),
    );
    let (bp, l1, l2, x1, x2) = (
        mat(s, "B_perp"),
        mat(s, "Lambda1"),
        mat(s, "Lambda2"),
        mat(s, "Xi1"),
        mat(s, "Xi2"),
    );
    assert_eq!(s["gamma"].as_f64(), Some(1.0));
    let (c, l) = (mat(&rec, "C"), mat(&rec, "L"));
    let a_d = a_d_of(&rec);
    // Q_d = X_d⁻¹, S_d = J_d − R_d.
    let qi = spd_inverse("X_d", x.as_ref()).unwrap();
    assert!((&qi - &qd).norm_l2() <= 1e-8 * qd.norm_l2());
    assert!((&sd - (&jd - &rd)).norm_l2() <= 1e-10 * sd.norm_l2());
    // Λ₁ ≺ Q_d ≺ Λ₂ (strict), R_d ≻ 0.
    assert!(min_eig(&(&qd - &l1)) > 0.0);
    assert!(min_eig(&(&l2 - &qd)) > 0.0);
    assert!(min_eig(&rd) > 0.0, "λ_min(R_d) = {:.3e}", min_eig(&rd));
    // Ξ₁ ⪯ M ⪯ Ξ₂ with M = −(E X B⊥ᵀ + B⊥ X Eᵀ), E = B⊥A_Dᵀ (dual of eq. (12)).
    assert!((matmul(bp.as_ref(), c.transpose())).norm_l2() <= 1e-10 * bp.norm_l2() * c.norm_l2());
    let e = matmul(bp.as_ref(), a_d.transpose());
    let exb = matmul3(e.as_ref(), x.as_ref(), bp.transpose());
    let mm = -(&exb + exb.transpose());
    let w = (&x2 - &x1).norm_l2();
    assert!(
        min_eig(&(&mm - &x1)) >= -1e-7 * w,
        "{:.3e}",
        min_eig(&(&mm - &x1))
    );
    assert!(min_eig(&(&x2 - &mm)) >= -1e-7 * w);
    // Matching A_Dᵀ − CᵀLᵀ = (J_d − R_d)Q_d, and A_D − LC Hurwitz.
    let lhs = a_d.transpose() - matmul(c.transpose(), l.transpose());
    let res = &lhs - matmul(sd.as_ref(), qd.as_ref());
    assert!(
        res.norm_l2() <= 1e-8 * a_d.norm_l2(),
        "{:.3e}",
        res.norm_l2()
    );
    let al = &a_d - matmul(l.as_ref(), c.as_ref());
    let ev = eigenvalues("A_D - LC", al.as_ref()).unwrap();
    assert!(ev.iter().all(|e| e.0 < 0.0));
}

#[test]
fn lqe_riccati_solution_is_recorded() {
    let plant = random_phs(N, M, 7);
    let dc = scaled_eye(M, 0.5);
    let (qbar, rbar) = (scaled_eye(N, 2.0), scaled_eye(M, 0.5));
    let obs = observer_lqe(
        &plant,
        dc.as_ref(),
        &LqeParams {
            q_bar: qbar.clone(),
            r_bar: rbar.clone(),
            n_bar: None,
        },
        &DesignOptions::default(),
    )
    .unwrap();
    let rec = record_json(&obs);
    let s = &rec["observer_structure"];
    assert_eq!(s["kind"], "LQE");
    let p = mat(s, "P");
    let (c, l) = (mat(&rec, "C"), mat(&rec, "L"));
    let a_d = a_d_of(&rec);
    // A_D P + P A_Dᵀ − P Cᵀ R̄⁻¹ C P + Q̄ = 0 and L = P Cᵀ R̄⁻¹.
    let ri = spd_inverse("Rbar", rbar.as_ref()).unwrap();
    let pct = matmul(p.as_ref(), c.transpose());
    let ap = matmul(a_d.as_ref(), p.as_ref());
    let res = &ap + ap.transpose() - matmul3(pct.as_ref(), ri.as_ref(), pct.transpose()) + &qbar;
    assert!(
        res.norm_l2() <= 1e-9 * (a_d.norm_l2() * p.norm_l2()),
        "{:.3e}",
        res.norm_l2()
    );
    let lref = matmul(pct.as_ref(), ri.as_ref());
    assert!((&l - &lref).norm_l2() <= 1e-10 * lref.norm_l2());
    assert!(min_eig(&p) > 0.0);
}

#[test]
fn placed_poles_are_recorded_and_match_the_file() {
    let plant = random_phs(N, M, 7);
    let dc = scaled_eye(M, 0.5);
    let poles = vec![
        (-1.0, 1.0),
        (-1.0, -1.0),
        (-2.0, 0.0),
        (-3.0, 0.0),
        (-4.0, 0.0),
    ];
    let obs = observer_place(
        &plant,
        dc.as_ref(),
        &PlaceParams::new(poles.clone()),
        &DesignOptions::default(),
    )
    .unwrap();
    let rec = record_json(&obs);
    let s = &rec["observer_structure"];
    assert_eq!(s["kind"], "pole placement");
    let req: Vec<[f64; 2]> = serde_json::from_value(s["requested"].clone()).unwrap();
    let ach: Vec<[f64; 2]> = serde_json::from_value(s["achieved"].clone()).unwrap();
    assert_eq!(req, poles.iter().map(|p| [p.0, p.1]).collect::<Vec<_>>());
    assert!(s["eigenvector_condition"].as_f64().unwrap() >= 1.0);
    // The recorded achieved poles are the eigenvalues of A_D − LC computed from the file.
    let al = a_d_of(&rec) - matmul(mat(&rec, "L").as_ref(), mat(&rec, "C").as_ref());
    let ev = eigenvalues("A_D - LC", al.as_ref()).unwrap();
    for a in &ach {
        let d = ev
            .iter()
            .map(|e| (e.0 - a[0]).hypot(e.1 - a[1]))
            .fold(f64::INFINITY, f64::min);
        assert!(d <= 1e-10 * a[0].hypot(a[1]), "{a:?}: {d:.3e}");
    }
    for (r, a) in req.iter().zip(&ach) {
        assert!((r[0] - a[0]).hypot(r[1] - a[1]) <= 1e-8 * r[0].hypot(r[1]));
    }
}

// ---- eq. (13) recomputed from the file in plain dense algebra (no faer, no phs code) ----

type Dense = Vec<Vec<f64>>;

fn dense(v: &Value, key: &str) -> Dense {
    serde_json::from_value(v[key].clone()).unwrap_or_else(|e| panic!("`{key}`: {e}"))
}
fn tr(a: &Dense) -> Dense {
    (0..a[0].len())
        .map(|j| a.iter().map(|r| r[j]).collect())
        .collect()
}
fn mul(a: &Dense, b: &Dense) -> Dense {
    a.iter()
        .map(|r| {
            (0..b[0].len())
                .map(|j| r.iter().zip(b).map(|(x, row)| x * row[j]).sum())
                .collect()
        })
        .collect()
}
fn lin(a: &Dense, sa: f64, b: &Dense, sb: f64) -> Dense {
    a.iter()
        .zip(b)
        .map(|(r, s)| r.iter().zip(s).map(|(x, y)| sa * x + sb * y).collect())
        .collect()
}
/// `A⁻¹B` by Gaussian elimination with partial pivoting.
fn solve_dense(a: &Dense, b: &Dense) -> Dense {
    let n = a.len();
    let mut m: Dense = a
        .iter()
        .zip(b)
        .map(|(r, s)| r.iter().chain(s).copied().collect())
        .collect();
    for k in 0..n {
        let p = (k..n)
            .max_by(|&i, &j| m[i][k].abs().total_cmp(&m[j][k].abs()))
            .unwrap();
        m.swap(k, p);
        for i in k + 1..n {
            let f = m[i][k] / m[k][k];
            let (top, rest) = m.split_at_mut(i);
            for (x, y) in rest[0].iter_mut().zip(&top[k]).skip(k) {
                *x -= f * y;
            }
        }
    }
    let w = b[0].len();
    let mut x = vec![vec![0.0; w]; n];
    for k in (0..n).rev() {
        for c in 0..w {
            let s: f64 = (k + 1..n).map(|j| m[k][j] * x[j][c]).sum();
            x[k][c] = (m[k][n + c] - s) / m[k][k];
        }
    }
    x
}
fn rel_dense(a: &Dense, b: &Dense) -> f64 {
    let d: f64 = a
        .iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| (x - y).powi(2))
        .sum();
    let s: f64 = b.iter().flatten().map(|y| y * y).sum();
    (d / s).sqrt()
}

/// Eq. (13) on the dual problem (`A → A_Dᵀ`, `B → Cᵀ`) evaluated from the exported `X_d`,
/// `B_perp` and `gamma` exactly as printed, in the model's units:
/// `S_d = [B⊥; Bᵀ]⁻¹[E⊥X; −BᵀXE⊥ᵀ(B⊥B⊥ᵀ)⁻¹B⊥ − γBᵀ]`, `F = (BᵀB)⁻¹Bᵀ(S_dX⁻¹ − A)`,
/// `L = −Fᵀ`; compared with the exported `S_d` and `L`.
fn eq13_from_file(rec: &Value) -> (f64, f64) {
    let s = &rec["observer_structure"];
    let (a, b, c, dc) = (
        dense(rec, "A"),
        dense(rec, "B"),
        dense(rec, "C"),
        dense(rec, "Dc"),
    );
    let a_d = lin(&a, 1.0, &mul(&mul(&b, &dc), &c), -1.0);
    let (ap, bp) = (tr(&a_d), tr(&c));
    let (x, bperp) = (dense(s, "X_d"), dense(s, "B_perp"));
    let gamma = s["gamma"].as_f64().unwrap();
    let e = mul(&bperp, &ap);
    let ex = mul(&e, &x);
    let proj = solve_dense(&mul(&bperp, &tr(&bperp)), &bperp); // (B⊥B⊥ᵀ)⁻¹B⊥
    let lower = lin(
        &mul(&mul(&tr(&bp), &tr(&ex)), &proj),
        -1.0,
        &tr(&bp),
        -gamma,
    );
    let t: Dense = bperp.iter().cloned().chain(tr(&bp)).collect();
    let rhs: Dense = ex.into_iter().chain(lower).collect();
    let sd = solve_dense(&t, &rhs);
    let n = x.len();
    let eye: Dense = (0..n)
        .map(|i| (0..n).map(|j| f64::from(u8::from(i == j))).collect())
        .collect();
    let q = solve_dense(&x, &eye);
    let sq = lin(&mul(&sd, &q), 1.0, &ap, -1.0);
    let f = solve_dense(&mul(&tr(&bp), &bp), &mul(&tr(&bp), &sq));
    let l = lin(&tr(&f), -1.0, &tr(&f), 0.0);
    (
        rel_dense(&sd, &dense(s, "S_d")),
        rel_dense(&l, &dense(rec, "L")),
    )
}

#[test]
fn exported_s_d_and_l_follow_eq_13_in_the_model_units() {
    // A random PHS, with an orthonormal and with a non-orthonormal given annihilator.
    let plant = random_phs(N, M, 7);
    let dc = scaled_eye(M, 0.5);
    let p = Corollary1Params::scaled_identity(N, M, 0.01, 1000.0, 0.01, 1000.0, 1.0);
    let ct = plant.c().transpose().to_owned();
    let bp = phs_lmi::observer::orthonormal_annihilator(ct.as_ref()).unwrap();
    let g = Mat::from_fn(
        N - M,
        N - M,
        |i, j| if i == j { 1.0 + i as f64 } else { 0.3 },
    );
    let given = Corollary1Params {
        b_perp: phs_lmi::observer::BPerp::Given(matmul(g.as_ref(), bp.as_ref())),
        ..p.clone()
    };
    for (what, params) in [("orthonormal B⊥", &p), ("given B⊥", &given)] {
        let obs = observer_lmi(&plant, dc.as_ref(), params, &DesignOptions::default()).unwrap();
        let (es, el) = eq13_from_file(&record_json(&obs));
        eprintln!("random PHS, {what}: S_d {es:.3e}, L {el:.3e}");
        assert!(es < 1e-9 && el < 1e-9, "{what}: S_d {es:.3e}, L {el:.3e}");
    }
    // The paper's beam (n_d = 10) with Table I and Table II (LMI column).
    let beam = common::beam(10);
    let (n, m) = (beam.n(), beam.m());
    let dc = scaled_eye(m, 0.1);
    let po = Corollary1Params::scaled_identity(n, m, 0.1, 5000.0, 1.0, 1000.0, 10.0);
    let opts = DesignOptions::default();
    let obs = observer_lmi(&beam, dc.as_ref(), &po, &opts).unwrap();
    let pf = Corollary2Params::scaled_identity(n, 0.001, 1000.0, 0.002, 1.0);
    let fb = feedback_lmi(&beam, dc.as_ref(), obs.l.as_ref(), &pf, &opts).unwrap();
    let rec = DesignRecord::new(&beam, dc.as_ref(), &obs, &fb);
    let v: Value = serde_json::from_str(&serde_json::to_string(&rec).unwrap()).unwrap();
    let (es, el) = eq13_from_file(&v);
    eprintln!("beam: S_d {es:.3e}, L {el:.3e}");
    assert!(es < 1e-9 && el < 1e-9, "beam: S_d {es:.3e}, L {el:.3e}");
}
