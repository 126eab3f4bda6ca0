//! Structural properties of the scheme: exact skew symmetry, the paper's printed blocks,
//! the discrete power balance, purely imaginary spectrum, validation and serde.

use std::collections::BTreeMap;

use faer::Mat;
use phs_discretize::*;
use phs_examples::{ModelDescription, StringParams, TimoshenkoParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn skew_residual(m: &Mat<f64>) -> f64 {
    let mut r = 0.0f64;
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            r = r.max((m[(i, j)] + m[(j, i)]).abs());
        }
    }
    r
}

/// A general description: 2 strain + 2 momentum variables in shuffled order, a non-identity
/// pairing K, a full skew P₀ (including strain–strain and momentum–momentum couplings),
/// piecewise-linear coefficients, damping, both ends partly actuated.
fn general_spec(velocity_end: End, n_d: usize) -> BcPhsSpec {
    let tab =
        |v0: f64, v1: f64| Coefficient::Table(vec![[-0.5, v0], [0.3, 0.5 * (v0 + v1)], [1.5, v1]]);
    let v = |name: &str, kind, c, rec, bc, damp: Option<Coefficient>| VariableSpec {
        name: name.into(),
        kind,
        coefficient: c,
        reciprocal: rec,
        boundary: bc,
        input_name: None,
        damping: damp,
    };
    use BoundaryCondition::{Homogeneous, Input};
    use VariableKind::{Momentum, Strain};
    BcPhsSpec {
        domain: [-0.5, 1.5],
        n_d,
        variables: vec![
            v(
                "p_a",
                Momentum,
                tab(1.0, 2.0),
                true,
                Input,
                Some(tab(0.0, 0.3)),
            ),
            v("q_a", Strain, tab(2.0, 1.0), false, Input, None),
            v(
                "q_b",
                Strain,
                Coefficient::Constant(0.7),
                false,
                Homogeneous,
                Some(0.1.into()),
            ),
            v("p_b", Momentum, tab(0.5, 1.5), false, Homogeneous, None),
        ],
        // K = P1[q, p] = [[1, 0.5], [-0.3, 2]] (rows q_a, q_b; cols p_a, p_b)
        p1: vec![
            vec![0.0, 1.0, -0.3, 0.0],
            vec![1.0, 0.0, 0.0, 0.5],
            vec![-0.3, 0.0, 0.0, 2.0],
            vec![0.0, 0.5, 2.0, 0.0],
        ],
        p0: Some(vec![
            vec![0.0, 0.4, -1.0, 0.2],
            vec![-0.4, 0.0, 0.3, -0.6],
            vec![1.0, -0.3, 0.0, 0.8],
            vec![-0.2, 0.6, -0.8, 0.0],
        ]),
        velocity_end,
    }
}

#[test]
fn j_is_exactly_skew_and_r_q_are_diagonal() {
    for end in [End::Left, End::Right] {
        let d = discretize(&general_spec(end, 7)).unwrap();
        let j = d.j_dense();
        assert_eq!(
            skew_residual(&j),
            0.0,
            "J + Jᵀ must vanish exactly ({end:?})"
        );
        let r = d.r_dense();
        for i in 0..d.n() {
            for k in 0..d.n() {
                if i != k {
                    assert_eq!(r[(i, k)], 0.0);
                }
            }
            assert!(r[(i, i)] >= 0.0);
            assert!(d.q_diag()[i] > 0.0);
        }
        assert_eq!(d.m(), 2);
        d.to_linear_phs().unwrap();
    }
}

/// The matrices printed in Section III-A: J = [[0, D, 0, −F], [−Dᵀ, 0, 0, 0], [0, 0, 0, D],
/// [Fᵀ, 0, −Dᵀ, 0]], D = (1/h²)·lower-bidiag(1, −1), F = (1/2h)·lower-bidiag(1, 1),
/// Q = diag(hQᵢ), b₁₁ = −e₁/h, b₁₂ = −e₁/2, b₃₂ = b₁₁, b₂₃ = e_n/h, b₄₃ = e_n/2, b₄₄ = b₂₃.
#[test]
fn beam_matches_the_papers_printed_blocks() {
    let nd = 6;
    let mut p = TimoshenkoParams::paper(nd);
    p.left_actuated = true;
    p.t = Coefficient::Table(vec![[0.0, 1.0], [1.0, 3.0]]);
    p.rho = 2.0.into();
    let d = p.discretize().unwrap();
    let h = 2.0 / (2.0 * nd as f64 + 1.0);
    assert!((d.h() - h).abs() < 1e-15);
    let dm = Mat::from_fn(nd, nd, |i, j| {
        if i == j {
            1.0 / (h * h)
        } else if i == j + 1 {
            -1.0 / (h * h)
        } else {
            0.0
        }
    });
    let fm = Mat::from_fn(nd, nd, |i, j| {
        if i == j || i == j + 1 {
            1.0 / (2.0 * h)
        } else {
            0.0
        }
    });
    let z = Mat::<f64>::zeros(nd, nd);
    let blocks: [[Mat<f64>; 4]; 4] = [
        [z.clone(), dm.clone(), z.clone(), -&fm],
        [-dm.transpose().to_owned(), z.clone(), z.clone(), z.clone()],
        [z.clone(), z.clone(), z.clone(), dm.clone()],
        [
            fm.transpose().to_owned(),
            z.clone(),
            -dm.transpose().to_owned(),
            z.clone(),
        ],
    ];
    let j = d.j_dense();
    for (bi, row) in blocks.iter().enumerate() {
        for (bj, blk) in row.iter().enumerate() {
            for i in 0..nd {
                for k in 0..nd {
                    let got = j[(bi * nd + i, bj * nd + k)];
                    let want = blk[(i, k)];
                    assert!(
                        (got - want).abs() <= 1e-12 * want.abs().max(1.0),
                        "J block ({bi},{bj}) entry ({i},{k}): {got} vs {want}"
                    );
                }
            }
        }
    }
    // Q = diag(h T(ζ_{i−½}), h/ρ, h EI, h/I_ρ)
    for i in 0..nd {
        let zq = (i as f64 + 0.5) * h;
        assert!((d.q_diag()[i] - h * (1.0 + 2.0 * zq)).abs() < 1e-14);
        assert!((d.q_diag()[nd + i] - h / 2.0).abs() < 1e-15);
    }
    // B columns: velocity@a, angular_velocity@a, force@b, torque@b
    assert_eq!(
        d.input_names(),
        ["velocity@a", "angular_velocity@a", "force@b", "torque@b"]
    );
    let b = d.b_dense();
    let mut want = Mat::<f64>::zeros(4 * nd, 4);
    want[(0, 0)] = -1.0 / h; // b11
    want[(0, 1)] = -0.5; // b12
    want[(2 * nd, 1)] = -1.0 / h; // b32 = b11
    want[(2 * nd - 1, 2)] = 1.0 / h; // b23
    want[(4 * nd - 1, 2)] = 0.5; // b43
    want[(4 * nd - 1, 3)] = 1.0 / h; // b44 = b23
    for i in 0..4 * nd {
        for c in 0..4 {
            assert!((b[(i, c)] - want[(i, c)]).abs() < 1e-12, "B({i},{c})");
        }
    }
    // Clamped beam: only the b23/b43 and b44 columns remain.
    let dc = TimoshenkoParams::paper(nd).discretize().unwrap();
    assert_eq!(dc.input_names(), ["force@b", "torque@b"]);
    let bc = dc.b_dense();
    assert_eq!(bc.ncols(), 2);
    assert!((bc[(2 * nd - 1, 0)] - 1.0 / h).abs() < 1e-12);
    assert!((bc[(4 * nd - 1, 0)] - 0.5).abs() < 1e-12);
    assert!((bc[(4 * nd - 1, 1)] - 1.0 / h).abs() < 1e-12);
}

/// dH/dt = (Qx)ᵀẋ = −(Qx)ᵀR(Qx) + uᵀy with y = BᵀQx, to rounding, for random x and u.
#[test]
fn discrete_power_balance() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut models = vec![
        discretize(&general_spec(End::Left, 9)).unwrap(),
        discretize(&general_spec(End::Right, 9)).unwrap(),
        TimoshenkoParams::paper(8).discretize().unwrap(),
    ];
    let mut damped = TimoshenkoParams::paper(8);
    damped.left_actuated = true;
    damped.damping_w = Some(Coefficient::Table(vec![[0.0, 0.0], [1.0, 0.5]]));
    models.push(damped.discretize().unwrap());
    let mut s = StringParams::uniform(2.0, 0.5, 3.0, 11);
    s.fixed_end = End::Right;
    s.fixed_end_actuated = true;
    models.push(s.discretize().unwrap());
    for d in &models {
        for _ in 0..5 {
            let x: Vec<f64> = (0..d.n()).map(|_| rng.gen_range(-1.0..1.0)).collect();
            let u: Vec<f64> = (0..d.m()).map(|_| rng.gen_range(-1.0..1.0)).collect();
            let dx = d.rhs(&x, &u);
            let e: Vec<f64> = x.iter().zip(d.q_diag()).map(|(x, q)| x * q).collect();
            let dh: f64 = e.iter().zip(&dx).map(|(e, v)| e * v).sum();
            let y = d.output(&x);
            let supplied: f64 = u.iter().zip(&y).map(|(u, y)| u * y).sum();
            let r = d.r_dense();
            let diss: f64 = (0..d.n()).map(|i| e[i] * r[(i, i)] * e[i]).sum();
            let scale: f64 =
                e.iter().zip(&dx).map(|(e, v)| (e * v).abs()).sum::<f64>() + supplied.abs();
            assert!(
                (dh - (supplied - diss)).abs() <= 1e-12 * scale,
                "dH/dt = {dh}, uᵀy − diss = {}",
                supplied - diss
            );
            // the dense C agrees with the sparse output
            let c = d.c_dense();
            for (k, yk) in y.iter().enumerate() {
                let v: f64 = (0..d.n()).map(|i| c[(k, i)] * x[i]).sum();
                assert!((v - yk).abs() <= 1e-12 * (1.0 + yk.abs()));
            }
        }
    }
}

#[test]
fn undamped_spectrum_is_imaginary() {
    for d in [
        discretize(&{
            let mut s = general_spec(End::Right, 12);
            for v in &mut s.variables {
                v.damping = None;
            }
            s
        })
        .unwrap(),
        TimoshenkoParams::paper(15).discretize().unwrap(),
    ] {
        let ev = phs_core::dense::eigenvalues("A", d.a_dense().as_ref()).unwrap();
        let big = ev.iter().fold(0.0f64, |m, (re, im)| m.max(re.hypot(*im)));
        for (re, _) in &ev {
            assert!(re.abs() <= 1e-9 * big, "Re λ = {re} (|λ|max = {big})");
        }
    }
    // with damping, the spectrum moves to the left half plane
    let d = discretize(&general_spec(End::Left, 12)).unwrap();
    let ev = phs_core::dense::eigenvalues("A", d.a_dense().as_ref()).unwrap();
    assert!(ev.iter().all(|(re, _)| *re <= 1e-9));
    assert!(ev.iter().any(|(re, _)| *re < -1e-3));
}

#[test]
fn validation_names_the_field() {
    let mut p = TimoshenkoParams::paper(0);
    let e = p.discretize().unwrap_err();
    assert!(matches!(e, DiscretizeError::TooFewElements { .. }) && e.to_string().contains("n_d"));
    p.n_d = 4;
    p.rho = Coefficient::Constant(-1.0);
    assert!(p.discretize().unwrap_err().to_string().starts_with("rho"));
    p.rho = Coefficient::Table(vec![[0.0, 1.0], [0.5, 1.0]]);
    assert!(matches!(
        p.discretize(),
        Err(DiscretizeError::TableDoesNotCover { .. })
    ));
    p.rho = Coefficient::Table(vec![[0.0, 1.0], [0.6, 1.0], [0.5, 1.0], [1.0, 1.0]]);
    assert!(matches!(
        p.discretize(),
        Err(DiscretizeError::TableNotSorted { index: 2, .. })
    ));
    p.rho = 1.0.into();
    p.ei = f64::INFINITY.into();
    assert!(matches!(
        p.discretize(),
        Err(DiscretizeError::NonFinite { .. })
    ));
    p.ei = 1.0.into();
    p.domain = [1.0, 1.0];
    assert!(matches!(
        p.discretize(),
        Err(DiscretizeError::BadDomain { .. })
    ));

    let mut s = general_spec(End::Left, 3);
    s.p0.as_mut().unwrap()[0][1] = 0.5;
    let e = discretize(&s).unwrap_err();
    assert!(e.to_string().contains("p0[0][1]"), "{e}");
    let mut s = general_spec(End::Left, 3);
    s.p1[1][2] = 1.0;
    s.p1[2][1] = 1.0; // couples two strain variables
    assert!(discretize(&s).unwrap_err().to_string().contains("p1[1][2]"));
    let mut s = general_spec(End::Left, 3);
    s.p1 = vec![
        vec![0.0, 1.0, 0.0, 0.0],
        vec![1.0, 0.0, 0.0, 0.0],
        vec![0.0; 4],
        vec![0.0; 4],
    ];
    assert!(discretize(&s).unwrap_err().to_string().contains("singular"));
    let mut s = general_spec(End::Left, 3);
    s.variables[3].kind = VariableKind::Strain;
    assert!(matches!(
        discretize(&s),
        Err(DiscretizeError::Structure { .. })
    ));
    let mut s = general_spec(End::Left, 3);
    s.variables[2].damping = Some((-0.1).into());
    assert!(discretize(&s)
        .unwrap_err()
        .to_string()
        .contains("variables[2].damping"));
    let d = discretize(&general_spec(End::Left, 3)).unwrap();
    assert!(matches!(
        d.point_row("nope", 0.0, PointQuantity::State),
        Err(DiscretizeError::UnknownVariable { .. })
    ));
    assert!(d.point_row("q_a", 7.0, PointQuantity::State).is_err());
}

#[test]
fn serde_round_trip_and_unknown_fields() {
    let toml_text = r#"
        t = 1.0
        rho = [[0.0, 1.0], [1.0, 2.0]]
        ei = 1
        i_rho = 1.0
        length = [0.0, 1.0]
        n_d = 10
    "#;
    let p: TimoshenkoParams = toml::from_str(toml_text).unwrap();
    assert_eq!(p.rho, Coefficient::Table(vec![[0.0, 1.0], [1.0, 2.0]]));
    assert_eq!(p.ei, Coefficient::Constant(1.0));
    assert_eq!(p.discretize().unwrap().n(), 40);
    assert!(toml::from_str::<TimoshenkoParams>(&format!("{toml_text}\nbogus = 1")).is_err());

    let s: StringParams =
        toml::from_str("t = 2.0\nrho = 1.0\nn_d = 5\nfixed_end = \"right\"\n").unwrap();
    assert_eq!(s.fixed_end, End::Right);
    assert!(toml::from_str::<StringParams>("t = 2.0\nrho = 1.0\nn_d = 5\nfixd_end = 1").is_err());

    let spec = general_spec(End::Right, 4);
    let js = serde_json::to_string(&spec).unwrap();
    let back: BcPhsSpec = serde_json::from_str(&js).unwrap();
    assert_eq!(back, spec);
    let mut v: serde_json::Value = serde_json::from_str(&js).unwrap();
    v["variables"][0]["colour"] = serde_json::json!(1);
    assert!(serde_json::from_value::<BcPhsSpec>(v).is_err());
}

#[test]
fn tagged_model_description() {
    let m: ModelDescription =
        toml::from_str("type = \"timoshenko\"\nt = 1\nrho = 1\nei = 1\ni_rho = 1\nn_d = 10\n")
            .unwrap();
    assert_eq!(m, ModelDescription::Timoshenko(TimoshenkoParams::paper(10)));
    let fine = m.with_n_d(100);
    assert_eq!(fine.n_d(), 100);
    assert_eq!(fine.discretize().unwrap().n(), 400);
    let s: ModelDescription =
        toml::from_str("type = \"string\"\nt = 1\nrho = [[0, 1], [1, 2]]\nn_d = 4\n").unwrap();
    assert_eq!(s.discretize().unwrap().input_names(), ["force@b"]);
    let g = ModelDescription::General(general_spec(End::Right, 3));
    let back: ModelDescription = serde_json::from_str(&serde_json::to_string(&g).unwrap()).unwrap();
    assert_eq!(back, g);
    assert!(toml::from_str::<ModelDescription>(
        "type = \"string\"\nt = 1\nrho = 1\nn_d = 4\nextra = 2\n"
    )
    .is_err());
    assert!(toml::from_str::<ModelDescription>("type = \"plate\"\nn_d = 4\n").is_err());
}

#[test]
fn export_has_the_documented_keys() {
    let d = TimoshenkoParams::paper(3).discretize().unwrap();
    let v = serde_json::to_value(ExportedModel::new(&d)).unwrap();
    for k in [
        "J", "R", "Q", "B", "A", "C", "C_w", "C_phi", "C_1", "C_2", "n_d", "h",
    ] {
        assert!(v.get(k).is_some(), "missing key {k}");
    }
    assert_eq!(v["n_d"], 3);
    assert_eq!(v["A"].as_array().unwrap().len(), 12);
    assert_eq!(v["B"][0].as_array().unwrap().len(), 2);
    assert_eq!(v["C_w"].as_array().unwrap().len(), 1);
    assert_eq!(v["C_w"][0].as_array().unwrap().len(), 12);
    let back: ExportedModel = serde_json::from_value(v).unwrap();
    let a = d.a_dense();
    assert_eq!(back.a[2][5], a[(2, 5)]);
    assert_eq!(back.outputs["C_phi"][0], d.output_row("C_phi").unwrap());
    // the dense A equals (J − R)Q
    let jq = phs_core::dense::matmul((&d.j_dense() - &d.r_dense()).as_ref(), d.q_dense().as_ref());
    assert!((&jq - &a).norm_max() == 0.0);
}

#[test]
fn sampling_and_point_rows() {
    let d = TimoshenkoParams::paper(20).discretize().unwrap();
    let mut prof = BTreeMap::new();
    prof.insert(
        "z3".to_string(),
        Coefficient::Table(vec![[0.0, 1.0], [1.0, -1.0]]),
    );
    let x = d.sample_profiles(&prof).unwrap();
    let v3 = d.variable("z3").unwrap();
    for (i, &z) in v3.points.iter().enumerate() {
        assert!((x[v3.offset + i] - (1.0 - 2.0 * z)).abs() < 1e-14);
    }
    assert!(x[..20].iter().all(|&v| v == 0.0));
    // point rows reproduce linear profiles exactly, also in the extrapolated half cell
    for zeta in [0.0, 0.013, 0.5, 0.99, 1.0] {
        let row = d.point_row("z3", zeta, PointQuantity::State).unwrap();
        let val: f64 = row.iter().zip(&x).map(|(r, x)| r * x).sum();
        assert!(
            (val - (1.0 - 2.0 * zeta)).abs() < 1e-12,
            "ζ = {zeta}: {val}"
        );
    }
    prof.insert("bad".to_string(), 1.0.into());
    assert!(matches!(
        d.sample_profiles(&prof),
        Err(DiscretizeError::UnknownVariable { .. })
    ));
}

/// The sparse path builds the n_d = 1000 beam (4000 states) quickly (the bench measures it;
/// here a loose bound guards against an accidental dense path).
#[test]
fn large_sparse_build_is_fast() {
    let t0 = std::time::Instant::now();
    let d = TimoshenkoParams::paper(1000).discretize().unwrap();
    let a = d.a();
    let el = t0.elapsed();
    eprintln!("n_d = 1000 beam: discretize + A in {el:?}");
    assert_eq!(d.n(), 4000);
    assert!(a.compute_nnz() < 20 * 4000);
    assert!(el.as_secs_f64() < 1.0, "build took {el:?}");
}
