//! Pole placement (KNV method 0) and the pole-placement observer: eigenvalues recomputed
//! independently (faer's Francis QR here, while the certificate uses LAPACK `dgeev`), on
//! random pairs, the paper's beam (n = 40, 2 outputs), a mass–spring chain given as matrices,
//! and against `scipy.signal.place_poles` (tests/data/place_poles_scipy.json, written by
//! tests/data/place_poles_scipy.py).

mod common;
use common::{beam, random_phs, scaled_eye};
use faer::Mat;
use phs_core::dense::{eigenvalues, matmul};
use phs_core::LinearPhs;
use phs_lmi::design::DesignOptions;
use phs_lmi::observer::observer_place;
use phs_lmi::placement::{match_poles, place_poles, PlaceOptions, PlaceParams, PlacementError};
use phs_lmi::LmiError;

/// `max |λ_achieved − λ_requested| / |λ_requested|` with eigenvalues by faer.
fn max_rel_error(m: &Mat<f64>, poles: &[(f64, f64)]) -> f64 {
    let ev = eigenvalues("closed loop", m.as_ref()).unwrap();
    let got = match_poles(poles, &ev);
    poles
        .iter()
        .zip(&got)
        .map(|(r, a)| (a.0 - r.0).hypot(a.1 - r.1) / r.0.hypot(r.1))
        .fold(0.0, f64::max)
}

fn error_dynamics(plant: &LinearPhs, dc: &Mat<f64>, l: &Mat<f64>) -> Mat<f64> {
    let c = plant.c();
    let a_d = plant.a() - matmul(matmul(plant.b(), dc.as_ref()).as_ref(), c.as_ref());
    a_d - matmul(l.as_ref(), c.as_ref())
}

#[test]
fn random_pairs_get_their_poles() {
    for (n, m, seed) in [(6, 2, 1u64), (8, 3, 2), (7, 1, 3), (10, 2, 4)] {
        let p = random_phs(n, m, seed);
        let a = p.a();
        let b = p.b().to_owned();
        let mut poles = Vec::new();
        let mut k = 0;
        while poles.len() < n {
            let re = -0.5 - 0.3 * k as f64;
            if poles.len() + 2 <= n && k % 2 == 0 {
                poles.push((re, 1.0 + k as f64));
                poles.push((re, -1.0 - k as f64));
            } else {
                poles.push((re, 0.0));
            }
            k += 1;
        }
        let pl = place_poles(a.as_ref(), b.as_ref(), &poles, &PlaceOptions::default()).unwrap();
        let cl = &a - matmul(b.as_ref(), pl.k.as_ref());
        let err = max_rel_error(&cl, &poles);
        eprintln!(
            "n = {n}, m = {m}: max rel error {err:.2e}, κ(V) = {:.3e}, {} sweeps",
            pl.eigenvector_condition, pl.iterations
        );
        assert!(err < 1e-8, "n = {n}, m = {m}: {err:.3e}");
        assert!(pl.eigenvector_condition.is_finite() && pl.eigenvector_condition >= 1.0);
    }
}

#[test]
fn repeated_poles_up_to_the_input_count() {
    let p = random_phs(6, 2, 7);
    let (a, b) = (p.a(), p.b().to_owned());
    let poles = vec![
        (-1.0, 0.0),
        (-1.0, 0.0),
        (-2.0, 1.0),
        (-2.0, -1.0),
        (-2.0, 1.0),
        (-2.0, -1.0),
    ];
    let pl = place_poles(a.as_ref(), b.as_ref(), &poles, &PlaceOptions::default()).unwrap();
    let cl = &a - matmul(b.as_ref(), pl.k.as_ref());
    // A double eigenvalue with two independent eigenvectors (semisimple) is well conditioned:
    // its computed copies stay within rounding·κ(V), not √rounding.
    let err = max_rel_error(&cl, &poles);
    assert!(
        err < 1e-8,
        "{err:.3e}, κ(V) = {:.3e}",
        pl.eigenvector_condition
    );
    let three = vec![(-1.0, 0.0); 3]
        .into_iter()
        .chain([(-2.0, 0.0), (-3.0, 0.0), (-4.0, 0.0)])
        .collect::<Vec<_>>();
    let e = place_poles(a.as_ref(), b.as_ref(), &three, &PlaceOptions::default()).unwrap_err();
    assert!(
        matches!(e, PlacementError::TooManyRepeats { count: 3, m: 2, .. }),
        "{e}"
    );
}

/// KNV improves the conditioning over its own starting point (one sweep vs. converged).
#[test]
fn sweeps_improve_the_eigenvector_conditioning() {
    let p = random_phs(12, 3, 11);
    let (a, b) = (p.a(), p.b().to_owned());
    let poles: Vec<(f64, f64)> = (0..12).map(|k| (-1.0 - 0.25 * k as f64, 0.0)).collect();
    let one = place_poles(
        a.as_ref(),
        b.as_ref(),
        &poles,
        &PlaceOptions {
            max_iter: 1,
            rtol: 0.0,
        },
    )
    .unwrap();
    let full = place_poles(a.as_ref(), b.as_ref(), &poles, &PlaceOptions::default()).unwrap();
    eprintln!(
        "κ(V): 1 sweep {:.3e}, converged ({} sweeps) {:.3e}",
        one.eigenvector_condition, full.iterations, full.eigenvector_condition
    );
    assert!(full.eigenvector_condition < one.eigenvector_condition);
}

/// Beam poles: every open-loop mode `±iω` of `A_D` moved to `−0.1|λ| ± i·Im λ` (real modes to
/// `−(1 + |λ|)`).
fn beam_poles(a_d: &Mat<f64>) -> Vec<(f64, f64)> {
    eigenvalues("A_D", a_d.as_ref())
        .unwrap()
        .into_iter()
        .map(|(re, im)| {
            let r = re.hypot(im);
            if im.abs() > 1e-9 * r {
                (-0.1 * r - 0.5, im)
            } else {
                (-(1.0 + r), 0.0)
            }
        })
        .collect()
}

#[test]
fn beam_observer_by_pole_placement() {
    let plant = beam(10);
    let (n, m) = (plant.n(), plant.m());
    assert_eq!((n, m), (40, 2));
    let dc = scaled_eye(2, 0.1);
    let c = plant.c();
    let a_d = plant.a() - matmul(matmul(plant.b(), dc.as_ref()).as_ref(), c.as_ref());
    let poles = beam_poles(&a_d);
    let t0 = std::time::Instant::now();
    let obs = observer_place(
        &plant,
        dc.as_ref(),
        &PlaceParams::new(poles.clone()),
        &DesignOptions::default(),
    )
    .unwrap();
    let secs = t0.elapsed().as_secs_f64();
    let pc = obs.certificate.placement.as_ref().unwrap();
    let err = max_rel_error(&error_dynamics(&plant, &dc, &obs.l), &poles);
    eprintln!(
        "beam placement: {secs:.3} s, {} sweeps, κ(V) = {:.3e}, certificate max rel distance \
         {:.2e}, independent {err:.2e}, ‖L‖_F = {:.3e}",
        pc.iterations,
        pc.eigenvector_condition,
        pc.max_relative_distance,
        obs.l.norm_l2()
    );
    assert!(err < 1e-6, "{err:.3e}");
    // The error dynamics' margin is the closed form min(−Re λ) over the requested poles.
    let want = poles.iter().map(|p| -p.0).fold(f64::INFINITY, f64::min);
    let got = obs.certificate.error_dynamics.margin;
    assert!(
        (got - want).abs() <= 1e-6 * want.abs(),
        "{got:.6e} vs {want:.6e}"
    );
    assert_eq!(pc.requested.len(), n);
    assert!(pc.max_relative_distance <= 1e-6);
}

/// A chain of 4 masses and springs (positions/momenta interleaved), damped at the first mass,
/// forces at masses 1 and 4, given as PH matrices.
fn chain() -> LinearPhs {
    let nm = 4;
    let n = 2 * nm;
    // State (q₁ − q₀, p₁, q₂ − q₁, p₂, …): spring elongations and momenta.
    let mut j = Mat::<f64>::zeros(n, n);
    for k in 0..nm {
        // elongation k is driven by p_k − p_{k−1}.
        j[(2 * k, 2 * k + 1)] = 1.0;
        j[(2 * k + 1, 2 * k)] = -1.0;
        if k > 0 {
            j[(2 * k, 2 * k - 1)] = -1.0;
            j[(2 * k - 1, 2 * k)] = 1.0;
        }
    }
    let mut r = Mat::<f64>::zeros(n, n);
    r[(1, 1)] = 0.05;
    let q = Mat::from_fn(n, n, |i, k| {
        if i != k {
            0.0
        } else if i % 2 == 0 {
            [2.0, 1.0, 3.0, 1.5][i / 2] // stiffness
        } else {
            1.0 / [1.0, 2.0, 0.5, 1.0][i / 2] // 1/mass
        }
    });
    let mut b = Mat::<f64>::zeros(n, 2);
    b[(1, 0)] = 1.0;
    b[(7, 1)] = 1.0;
    LinearPhs::new(j, r, q, b).unwrap()
}

#[test]
fn chain_observer_by_pole_placement() {
    let plant = chain();
    let dc = scaled_eye(2, 0.5);
    let poles = vec![
        (-1.0, 2.0),
        (-1.0, -2.0),
        (-1.5, 1.0),
        (-1.5, -1.0),
        (-2.0, 0.0),
        (-2.5, 0.0),
        (-3.0, 0.5),
        (-3.0, -0.5),
    ];
    let obs = observer_place(
        &plant,
        dc.as_ref(),
        &PlaceParams::new(poles.clone()),
        &DesignOptions::default(),
    )
    .unwrap();
    let err = max_rel_error(&error_dynamics(&plant, &dc, &obs.l), &poles);
    assert!(err < 1e-9, "{err:.3e}");
    let pc = obs.certificate.placement.as_ref().unwrap();
    assert!(pc.distance.iter().all(|d| *d < 1e-8));
    assert!(obs.certificate.error_dynamics.margin > 0.99);
}

#[test]
fn impossible_requests_are_clear_errors() {
    let plant = chain();
    let dc = scaled_eye(2, 0.5);
    let opts = DesignOptions::default();
    let err = |poles: Vec<(f64, f64)>| {
        observer_place(&plant, dc.as_ref(), &PlaceParams::new(poles), &opts)
            .unwrap_err()
            .to_string()
    };
    let base: Vec<(f64, f64)> = (1..=8).map(|k| (-(k as f64), 0.0)).collect();
    assert!(err(base[..7].to_vec()).contains("7 poles requested for a system of order n = 8"));
    let mut conj = base.clone();
    conj[0] = (-1.0, 1.0);
    assert!(err(conj).contains("conjugate"));
    let mut rep = base.clone();
    rep[1] = (-1.0, 0.0);
    rep[2] = (-1.0, 0.0);
    assert!(err(rep).contains("at most m = 2"));
    let mut unstable = base.clone();
    unstable[3] = (0.5, 0.0);
    assert!(err(unstable).contains("not stable"));

    // An unobservable mode: a lossless oscillator decoupled from both outputs.
    let mut j = Mat::<f64>::zeros(4, 4);
    j[(0, 1)] = 1.0;
    j[(1, 0)] = -1.0;
    j[(2, 3)] = 3.0;
    j[(3, 2)] = -3.0;
    let mut b = Mat::<f64>::zeros(4, 2);
    b[(0, 0)] = 1.0;
    b[(1, 1)] = 1.0;
    let p = LinearPhs::new(j, Mat::zeros(4, 4), Mat::identity(4, 4), b).unwrap();
    let e = observer_place(
        &p,
        dc.as_ref(),
        &PlaceParams::new(vec![(-1.0, 0.0), (-2.0, 0.0), (-3.0, 0.0), (-4.0, 0.0)]),
        &opts,
    )
    .unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(
            e,
            LmiError::Placement {
                source: PlacementError::Uncontrollable { dim: 2, n: 4, .. },
                ..
            }
        ),
        "{msg}"
    );
    // The unobservable modes ±3i are named.
    assert!(msg.contains("3.000000e0i"), "{msg}");
}

/// `scipy.signal.place_poles` on the same small pairs: the same eigenvalues; for m = 1 the gain
/// is unique and must agree; for m > 1 our conditioning is within a factor 2 of scipy's.
#[test]
fn agrees_with_scipy_place_poles() {
    let text = include_str!("data/place_poles_scipy.json");
    let v: serde_json::Value = serde_json::from_str(text).unwrap();
    let mat = |x: &serde_json::Value| -> Mat<f64> {
        let rows: Vec<Vec<f64>> = x
            .as_array()
            .unwrap()
            .iter()
            .map(|r| {
                r.as_array()
                    .unwrap()
                    .iter()
                    .map(|e| e.as_f64().unwrap())
                    .collect()
            })
            .collect();
        Mat::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
    };
    let cases = v["cases"].as_array().unwrap();
    assert!(cases.len() >= 3);
    for case in cases {
        let name = case["name"].as_str().unwrap();
        let a = mat(&case["A"]);
        let b = mat(&case["B"]);
        let poles: Vec<(f64, f64)> = case["poles"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
            .collect();
        let k_scipy = mat(&case["K"]);
        let cond_scipy = case["cond"].as_f64().unwrap();
        let pl = place_poles(a.as_ref(), b.as_ref(), &poles, &PlaceOptions::default()).unwrap();
        let cl = &a - matmul(b.as_ref(), pl.k.as_ref());
        let cl_scipy = &a - matmul(b.as_ref(), k_scipy.as_ref());
        let (e_ours, e_scipy) = (max_rel_error(&cl, &poles), max_rel_error(&cl_scipy, &poles));
        eprintln!(
            "{name}: rel error ours {e_ours:.2e} scipy {e_scipy:.2e}; κ(V) ours {:.4e} scipy \
             {cond_scipy:.4e}",
            pl.eigenvector_condition
        );
        assert!(e_ours < 1e-9, "{name}: {e_ours:.3e}");
        if b.ncols() == 1 {
            let d = (&pl.k - &k_scipy).norm_l2() / k_scipy.norm_l2();
            assert!(d < 1e-8, "{name}: ‖K − K_scipy‖/‖K_scipy‖ = {d:.3e}");
        } else {
            assert!(
                pl.eigenvector_condition <= 2.0 * cond_scipy,
                "{name}: κ(V) {:.4e} vs scipy {cond_scipy:.4e}",
                pl.eigenvector_condition
            );
        }
    }
}
