//! Every design is a function of the problem alone: the same `L`, `X_d`, `S_d`, `K`, `X`,
//! `J_c`, `R_c`, `Q_c` (and relax `t`) to 1e−8 relative whatever the SDP's scaling (none,
//! balance, a random diagonal), the annihilator among rotated orthonormal ones, the block
//! normalization and the SDP backend. On the beam, a random PHS and a spring–damper chain
//! given as matrices (the MEMS is in `tests/mems.rs`).

mod common;
use common::invariance::{assert_invariant, Problem};
use common::{beam, random_phs, scaled_eye};
use faer::Mat;
use phs_core::LinearPhs;
use phs_lmi::feedback::Corollary2Params;
use phs_lmi::observer::{Corollary1Params, LqeParams};
use phs_lmi::placement::PlaceParams;

const TOL: f64 = 1e-8;

fn lqe(n: usize, m: usize) -> LqeParams {
    LqeParams {
        q_bar: scaled_eye(n, 2.0),
        r_bar: scaled_eye(m, 0.5),
        n_bar: None,
    }
}

/// The paper's beam (n_d = 10, 40 states) with Tables I and II (LMI column).
#[test]
fn beam_designs_do_not_depend_on_how_they_are_computed() {
    let plant = beam(10);
    let (n, m) = (plant.n(), plant.m());
    let p = Problem {
        name: "beam",
        dc: scaled_eye(m, 0.1),
        lmi: Some(Corollary1Params::scaled_identity(
            n, m, 0.1, 5000.0, 1.0, 1000.0, 10.0,
        )),
        lqe: Some(lqe(n, m)),
        place: None,
        pf: Corollary2Params::scaled_identity(n, 0.001, 1000.0, 0.002, 1.0),
        feedback: (true, false),
        relax: None,
        plant,
    };
    assert_invariant(&p, TOL, true);
}

/// A random 6-state PHS with two ports: every observer method, every feedback method.
#[test]
fn random_phs_designs_do_not_depend_on_how_they_are_computed() {
    let (n, m) = (6, 2);
    let plant = random_phs(n, m, 7);
    let poles = vec![
        (-1.0, 1.0),
        (-1.0, -1.0),
        (-2.0, 0.0),
        (-3.0, 0.0),
        (-4.0, 0.0),
        (-5.0, 0.0),
    ];
    let p = Problem {
        name: "random PHS",
        dc: scaled_eye(m, 0.5),
        lmi: Some(Corollary1Params::scaled_identity(
            n, m, 0.01, 1000.0, 0.01, 1000.0, 1.0,
        )),
        lqe: Some(lqe(n, m)),
        place: Some(PlaceParams::new(poles)),
        pf: Corollary2Params::scaled_identity(n, 1e-3, 1e3, 1e-3, 1e3),
        feedback: (true, true),
        // Q_c ⪰ 1e4·I is infeasible (tests/design_small.rs): relax scales it down.
        relax: Some(Corollary2Params::scaled_identity(n, 1e-3, 1e3, 1e4, 1e5)),
        plant,
    };
    assert_invariant(&p, TOL, true);
}

/// Three masses in a chain (`m = [1, 2, 0.5]`, springs `k = [4, 1, 2]` from the wall, dampers
/// `c = [0.1, 0, 0.3]`), force on the last mass, its velocity measured: a PHS written as
/// matrices, state `(q₁, q₂, q₃, p₁, p₂, p₃)` with spring elongations `qᵢ` and momenta `pᵢ`.
fn chain() -> LinearPhs {
    let (mass, k, c) = ([1.0, 2.0, 0.5], [4.0, 1.0, 2.0], [0.1, 0.0, 0.3]);
    let mut j = Mat::<f64>::zeros(6, 6);
    // q̇₁ = v₁, q̇ᵢ = vᵢ − vᵢ₋₁; ṗᵢ = −Fᵢ + Fᵢ₊₁ (spring forces Fᵢ = kᵢqᵢ).
    for i in 0..3 {
        j[(i, 3 + i)] = 1.0;
        j[(3 + i, i)] = -1.0;
        if i > 0 {
            j[(i, 3 + i - 1)] = -1.0;
            j[(3 + i - 1, i)] = 1.0;
        }
    }
    let r = Mat::from_fn(6, 6, |a, b| if a == b && a >= 3 { c[a - 3] } else { 0.0 });
    let q = Mat::from_fn(6, 6, |a, b| match (a == b, a < 3) {
        (true, true) => k[a],
        (true, false) => 1.0 / mass[a - 3],
        _ => 0.0,
    });
    let b = Mat::from_fn(6, 1, |a, _| if a == 5 { 1.0 } else { 0.0 });
    LinearPhs::new(j, r, q, b).unwrap()
}

#[test]
fn chain_designs_do_not_depend_on_how_they_are_computed() {
    let plant = chain();
    let (n, m) = (plant.n(), plant.m());
    let poles = vec![
        (-0.5, 1.0),
        (-0.5, -1.0),
        (-1.0, 2.0),
        (-1.0, -2.0),
        (-1.5, 0.0),
        (-2.0, 0.0),
    ];
    let p = Problem {
        name: "chain",
        dc: scaled_eye(m, 0.5),
        lmi: Some(Corollary1Params::scaled_identity(
            n, m, 0.01, 1000.0, 0.01, 1000.0, 1.0,
        )),
        lqe: Some(lqe(n, m)),
        place: Some(PlaceParams::new(poles)),
        pf: Corollary2Params::scaled_identity(n, 1e-3, 1e3, 1e-3, 1e3),
        feedback: (true, true),
        relax: Some(Corollary2Params::scaled_identity(n, 1e-3, 1e3, 1e4, 1e5)),
        plant,
    };
    assert_invariant(&p, TOL, true);
}
