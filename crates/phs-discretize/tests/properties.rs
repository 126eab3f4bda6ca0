//! Property tests over random models of the class: exact skew symmetry of J, the power
//! balance, and exactness of the output rows on linear profiles, for any n_d ≥ 1 and both
//! orientations.

use phs_discretize::*;
use proptest::prelude::*;

#[allow(clippy::needless_range_loop)]
fn spec_from(
    n_d: usize,
    left: bool,
    k: [f64; 2],
    p0: [f64; 6],
    coefs: [f64; 4],
    inputs: [bool; 4],
) -> BcPhsSpec {
    let v = |name: &str, kind, c: f64, input: bool| VariableSpec {
        name: name.into(),
        kind,
        coefficient: Coefficient::Table(vec![[0.0, c], [2.0, 1.0 + c]]),
        reciprocal: false,
        boundary: if input {
            BoundaryCondition::Input
        } else {
            BoundaryCondition::Homogeneous
        },
        input_name: None,
        damping: Some(Coefficient::Constant(0.1 * c)),
    };
    use VariableKind::{Momentum, Strain};
    // order: q1, p1, q2, p2; K = [[k0, 0.3], [0, k1]] is invertible for k0, k1 ≠ 0
    let p1 = vec![
        vec![0.0, k[0], 0.0, 0.3],
        vec![k[0], 0.0, 0.0, 0.0],
        vec![0.0, 0.0, 0.0, k[1]],
        vec![0.3, 0.0, k[1], 0.0],
    ];
    let mut p = vec![vec![0.0; 4]; 4];
    let mut t = 0;
    for i in 0..4 {
        for j in i + 1..4 {
            p[i][j] = p0[t];
            p[j][i] = -p0[t];
            t += 1;
        }
    }
    BcPhsSpec {
        domain: [0.0, 2.0],
        n_d,
        variables: vec![
            v("q1", Strain, coefs[0], inputs[0]),
            v("p1", Momentum, coefs[1], inputs[1]),
            v("q2", Strain, coefs[2], inputs[2]),
            v("p2", Momentum, coefs[3], inputs[3]),
        ],
        p1,
        p0: Some(p),
        velocity_end: if left { End::Left } else { End::Right },
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn skew_power_balance_and_linear_exactness(
        n_d in 1usize..9,
        left in any::<bool>(),
        k in prop::array::uniform2(prop_oneof![0.5f64..2.0, -2.0f64..-0.5]),
        p0 in prop::array::uniform6(-1.0f64..1.0),
        coefs in prop::array::uniform4(0.2f64..3.0),
        inputs in prop::array::uniform4(any::<bool>()),
        x_seed in prop::collection::vec(-1.0f64..1.0, 36),
        u_seed in prop::array::uniform4(-1.0f64..1.0),
        slope in -1.0f64..1.0,
    ) {
        let d = discretize(&spec_from(n_d, left, k, p0, coefs, inputs)).unwrap();
        prop_assert_eq!(d.n(), 4 * n_d);
        prop_assert_eq!(d.m(), inputs.iter().filter(|b| **b).count());
        let j = d.j_dense();
        for r in 0..d.n() {
            for c in 0..d.n() {
                prop_assert_eq!(j[(r, c)], -j[(c, r)]);
            }
        }
        let x: Vec<f64> = x_seed[..d.n()].to_vec();
        let u: Vec<f64> = u_seed[..d.m()].to_vec();
        let dx = d.rhs(&x, &u);
        let e: Vec<f64> = x.iter().zip(d.q_diag()).map(|(x, q)| x * q).collect();
        let dh: f64 = e.iter().zip(&dx).map(|(a, b)| a * b).sum();
        let y = d.output(&x);
        let sup: f64 = u.iter().zip(&y).map(|(a, b)| a * b).sum();
        let r = d.r_dense();
        let diss: f64 = (0..d.n()).map(|i| e[i] * r[(i, i)] * e[i]).sum();
        let scale: f64 = e.iter().zip(&dx).map(|(a, b)| (a * b).abs()).sum::<f64>() + sup.abs();
        prop_assert!((dh - (sup - diss)).abs() <= 1e-12 * scale.max(1e-300));
        // integral and point rows are exact on linear profiles (n_d ≥ 2)
        let xl = d.sample(|_, z| 1.0 + slope * z);
        for name in ["q1", "p2"] {
            let row = d.integral_row(name, &|_| 1.0).unwrap();
            let v: f64 = row.iter().zip(&xl).map(|(a, b)| a * b).sum();
            let exact = 2.0 + 2.0 * slope;
            let tol = if n_d >= 2 { 1e-12 } else { 0.4 * slope.abs() * d.h() * d.h() + 1e-12 };
            prop_assert!((v - exact).abs() <= tol, "{} ∫ = {} vs {}", name, v, exact);
            for zeta in [0.0, 0.7, 2.0] {
                let row = d.point_row(name, zeta, PointQuantity::State).unwrap();
                let v: f64 = row.iter().zip(&xl).map(|(a, b)| a * b).sum();
                if n_d >= 2 {
                    prop_assert!((v - (1.0 + slope * zeta)).abs() <= 1e-12);
                }
            }
        }
    }
}
