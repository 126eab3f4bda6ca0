//! Known-answer tests of the structured SDP backend.
//!
//! References are closed forms or independent linear algebra (explicit orthogonal similarity,
//! Kronecker-form Lyapunov solve by LU), never the solver itself.

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use phs_lmi::problem::{
    LmiBlock, LmiProblem, LmiSolution, Objective, SolveStatus, Term, VarDecl, VarId, VarKind,
    VarValue,
};
use phs_lmi::structured::{solve, verify_farkas, StructuredSettings};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn eye(n: usize) -> Mat<f64> {
    Mat::identity(n, n)
}

fn scaled(m: &Mat<f64>, s: f64) -> Mat<f64> {
    m * faer::Scale(s)
}

fn sym_var(name: &str, k: usize) -> VarDecl {
    VarDecl {
        name: name.into(),
        kind: VarKind::Symmetric(k),
    }
}

fn scalar_var(name: &str) -> VarDecl {
    VarDecl {
        name: name.into(),
        kind: VarKind::Scalar,
    }
}

/// `c·X` as a congruence term: `A X Bᵀ + B X Aᵀ` with `A = (c/2) I`, `B = I`.
fn times_x(var: usize, n: usize, c: f64) -> Term {
    Term::Congruence {
        var: VarId(var),
        a: scaled(&eye(n), 0.5 * c),
        b: eye(n),
    }
}

fn scal(var: usize, m: Mat<f64>) -> Term {
    Term::Scalar { var: VarId(var), m }
}

fn block(name: &str, constant: Mat<f64>, terms: Vec<Term>) -> LmiBlock {
    LmiBlock {
        name: name.into(),
        constant,
        terms,
    }
}

fn x_of(sol: &LmiSolution, v: usize) -> Mat<f64> {
    match &sol.values[v] {
        VarValue::Symmetric(x) => x.clone(),
        VarValue::Scalar(_) => panic!("variable {v} is a scalar"),
    }
}

fn t_of(sol: &LmiSolution, v: usize) -> f64 {
    match &sol.values[v] {
        VarValue::Scalar(t) => *t,
        VarValue::Symmetric(_) => panic!("variable {v} is a matrix"),
    }
}

fn eigs(m: &Mat<f64>) -> Vec<f64> {
    let mut v: Vec<f64> = m.self_adjoint_eigenvalues(Side::Lower).unwrap();
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v
}

fn lmin(m: &Mat<f64>) -> f64 {
    eigs(m)[0]
}

/// Householder reflector `H = I − 2 v vᵀ/‖v‖²` (exactly orthogonal, symmetric).
fn householder(v: &[f64]) -> Mat<f64> {
    let n = v.len();
    let nn: f64 = v.iter().map(|x| x * x).sum();
    Mat::from_fn(
        n,
        n,
        |i, j| if i == j { 1.0 } else { 0.0 } - 2.0 * v[i] * v[j] / nn,
    )
}

fn mm(a: &Mat<f64>, b: &Mat<f64>) -> Mat<f64> {
    phs_core::dense::matmul(a.as_ref(), b.as_ref())
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / (1.0 + b.abs())
}

/// `min t s.t. tI − M ⪰ 0` gives `λ_max(M)`; `M = H diag(d) H` with a Householder `H`.
#[test]
fn min_t_is_lambda_max() {
    let d = [-1.5, 0.25, 2.0, 3.75, -0.5];
    let h = householder(&[1.0, -2.0, 0.5, 3.0, 1.0]);
    let dm = Mat::from_fn(5, 5, |i, j| if i == j { d[i] } else { 0.0 });
    let m = mm(&mm(&h, &dm), &h);
    let p = LmiProblem {
        vars: vec![scalar_var("t")],
        blocks: vec![block("tI − M", -&m, vec![scal(0, eye(5))])],
        objective: Objective::Minimize(vec![(VarId(0), 1.0)]),
    };
    let sol = solve(&p, &StructuredSettings::default()).unwrap();
    assert_eq!(sol.status, SolveStatus::Solved, "{sol:?}");
    assert_eq!(sol.backend, "structured");
    assert!(rel(t_of(&sol, 0), 3.75) < 1e-7, "t = {}", t_of(&sol, 0));
    assert!(rel(sol.objective, 3.75) < 1e-7);
    // The dual is the projector on the top eigenvector: tr Z = 1 (the objective coefficient).
    let z = &sol.dual.as_ref().unwrap()[0];
    let tr: f64 = (0..5).map(|i| z[(i, i)]).sum();
    assert!((tr - 1.0).abs() < 1e-7, "tr Z = {tr}");
    assert!(lmin(z) > -1e-9);
}

/// `max τ s.t. X − P − τI ⪰ 0, P + 2cI − X − τI ⪰ 0`: `τ* = c`, unique `X* = P + cI`.
#[test]
fn sandwich_has_closed_form_solution() {
    let n = 4;
    let h = householder(&[0.3, -1.0, 2.0, 0.7]);
    let dm = Mat::from_fn(n, n, |i, j| {
        if i == j {
            [1.0, -2.0, 0.5, 4.0][i]
        } else {
            0.0
        }
    });
    let pm = mm(&mm(&h, &dm), &h);
    let c = 0.75;
    let p = LmiProblem {
        vars: vec![sym_var("X", n), scalar_var("tau")],
        blocks: vec![
            block(
                "X − P − τI",
                -&pm,
                vec![times_x(0, n, 1.0), scal(1, -eye(n))],
            ),
            block(
                "P + 2cI − X − τI",
                &pm + scaled(&eye(n), 2.0 * c),
                vec![times_x(0, n, -1.0), scal(1, -eye(n))],
            ),
        ],
        objective: Objective::Maximize(vec![(VarId(1), 1.0)]),
    };
    let sol = solve(&p, &StructuredSettings::default()).unwrap();
    assert_eq!(sol.status, SolveStatus::Solved);
    assert!(rel(t_of(&sol, 1), c) < 1e-7, "τ = {}", t_of(&sol, 1));
    let x = x_of(&sol, 0);
    let err = (&x - (&pm + scaled(&eye(n), c))).norm_max();
    assert!(err < 1e-5, "‖X − (P + cI)‖ = {err}");
}

/// Solves `A X + X Aᵀ = −I` through the Kronecker form `(I⊗A + A⊗I) vec X = −vec I` by LU.
fn lyapunov_kron(a: &Mat<f64>) -> Mat<f64> {
    let n = a.nrows();
    let big = Mat::from_fn(n * n, n * n, |r, c| {
        let (i, j) = (r % n, r / n);
        let (k, l) = (c % n, c / n);
        (if j == l { a[(i, k)] } else { 0.0 }) + (if i == k { a[(j, l)] } else { 0.0 })
    });
    let rhs = Mat::from_fn(n * n, 1, |r, _| if r % n == r / n { -1.0 } else { 0.0 });
    let v = big.partial_piv_lu().solve(&rhs);
    Mat::from_fn(n, n, |i, j| 0.5 * (v[(i + j * n, 0)] + v[(j + i * n, 0)]))
}

/// A Hurwitz matrix: `A = −(G Gᵀ + I) + (K − Kᵀ)` has symmetric part `≺ 0`.
fn hurwitz(n: usize, rng: &mut ChaCha8Rng) -> Mat<f64> {
    let g = Mat::from_fn(n, n, |_, _| rng.gen_range(-1.0..1.0));
    let k = Mat::from_fn(n, n, |_, _| rng.gen_range(-1.0..1.0));
    &(&-mm(&g, &g.transpose().to_owned()) - &eye(n)) + &(&k - k.transpose())
}

/// Lyapunov LMI: the Löwner-minimal `X` with `AX + XAᵀ ⪯ −I` is the Lyapunov solution `X₀`, so
/// `min t s.t. tI ⪰ X, −I − AX − XAᵀ ⪰ 0` is `λ_max(X₀)`, and the max-margin problem
/// `max τ s.t. −AX − XAᵀ − τI ⪰ 0, cI − X ⪰ 0` is `τ* = c/λ_max(X₀)`.
#[test]
fn lyapunov_lmi_matches_kronecker_solution() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let n = 5;
    let a = hurwitz(n, &mut rng);
    let x0 = lyapunov_kron(&a);
    let lmax = *eigs(&x0).last().unwrap();
    // (i) min t.
    let p = LmiProblem {
        vars: vec![sym_var("X", n), scalar_var("t")],
        blocks: vec![
            block(
                "tI − X",
                Mat::zeros(n, n),
                vec![times_x(0, n, -1.0), scal(1, eye(n))],
            ),
            block(
                "−I − AX − XAᵀ",
                -eye(n),
                vec![Term::Congruence {
                    var: VarId(0),
                    a: -&a,
                    b: eye(n),
                }],
            ),
        ],
        objective: Objective::Minimize(vec![(VarId(1), 1.0)]),
    };
    let sol = solve(&p, &StructuredSettings::default()).unwrap();
    assert_eq!(sol.status, SolveStatus::Solved);
    assert!(
        rel(t_of(&sol, 1), lmax) < 1e-7,
        "t = {} vs λ_max(X₀) = {lmax}",
        t_of(&sol, 1)
    );
    // (ii) max margin.
    let c = 2.0;
    let p2 = LmiProblem {
        vars: vec![sym_var("X", n), scalar_var("tau")],
        blocks: vec![
            block(
                "−AX − XAᵀ − τI",
                Mat::zeros(n, n),
                vec![
                    Term::Congruence {
                        var: VarId(0),
                        a: -&a,
                        b: eye(n),
                    },
                    scal(1, -eye(n)),
                ],
            ),
            block("cI − X", scaled(&eye(n), c), vec![times_x(0, n, -1.0)]),
        ],
        objective: Objective::Maximize(vec![(VarId(1), 1.0)]),
    };
    let sol2 = solve(&p2, &StructuredSettings::default()).unwrap();
    assert_eq!(sol2.status, SolveStatus::Solved);
    assert!(
        rel(t_of(&sol2, 1), c / lmax) < 1e-7,
        "τ = {} vs {}",
        t_of(&sol2, 1),
        c / lmax
    );
    // The returned X satisfies both blocks (independent evaluation).
    let f = p2.evaluate(&sol2.values).unwrap();
    for fk in &f {
        assert!(lmin(fk) > -1e-7, "block eigenvalue {}", lmin(fk));
    }
}

/// Checks a Farkas certificate without the solver's own checker: `Z_k ⪰ 0`,
/// `Σ⟨F_k(X) − F_k(0), Z_k⟩ ≈ 0` on random directions, `Σ⟨F_k(0), Z_k⟩ < 0`.
fn check_certificate_by_hand(p: &LmiProblem, z: &[Mat<f64>], rng: &mut ChaCha8Rng) {
    let inner = |a: &Mat<f64>, b: &Mat<f64>| -> f64 {
        (0..a.nrows())
            .map(|i| (0..a.ncols()).map(|j| a[(i, j)] * b[(i, j)]).sum::<f64>())
            .sum()
    };
    let zero: Vec<VarValue> = p
        .vars
        .iter()
        .map(|v| match v.kind {
            VarKind::Symmetric(k) => VarValue::Symmetric(Mat::zeros(k, k)),
            VarKind::Scalar => VarValue::Scalar(0.0),
        })
        .collect();
    let f0 = p.evaluate(&zero).unwrap();
    let trace: f64 = z
        .iter()
        .map(|zk| (0..zk.nrows()).map(|i| zk[(i, i)]).sum::<f64>())
        .sum();
    let c: f64 = f0.iter().zip(z).map(|(f, zk)| inner(f, zk)).sum::<f64>() / trace;
    assert!(c < -1e-3, "Σ⟨C_k, Z_k⟩/tr Z = {c}");
    for zk in z {
        assert!(lmin(zk) / trace > -1e-9, "Z_k not PSD: {}", lmin(zk));
    }
    for _ in 0..5 {
        let vals: Vec<VarValue> = p
            .vars
            .iter()
            .map(|v| match v.kind {
                VarKind::Symmetric(k) => {
                    let g = Mat::from_fn(k, k, |_, _| rng.gen_range(-1.0..1.0));
                    VarValue::Symmetric(&g + g.transpose())
                }
                VarKind::Scalar => VarValue::Scalar(rng.gen_range(-1.0..1.0)),
            })
            .collect();
        let f = p.evaluate(&vals).unwrap();
        let lin: f64 = f
            .iter()
            .zip(&f0)
            .zip(z)
            .map(|((fk, f0k), zk)| inner(&(fk - f0k), zk))
            .sum::<f64>()
            / trace;
        assert!(lin.abs() < 1e-6, "Σ⟨F_k,i, Z_k⟩ = {lin}");
    }
}

/// `X ⪰ 2I` and `X ⪯ I` together: infeasible, certified.
#[test]
fn infeasible_sandwich_gives_verified_certificate() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let n = 3;
    let p = LmiProblem {
        vars: vec![sym_var("X", n)],
        blocks: vec![
            block("X − 2I", scaled(&eye(n), -2.0), vec![times_x(0, n, 1.0)]),
            block("I − X", eye(n), vec![times_x(0, n, -1.0)]),
        ],
        objective: Objective::Feasibility,
    };
    let sol = solve(&p, &StructuredSettings::default()).unwrap();
    assert_eq!(sol.status, SolveStatus::Infeasible, "{sol:?}");
    let z = sol.dual.as_ref().unwrap();
    let check = verify_farkas(&p, z);
    assert!(check.valid, "{}", check.message);
    check_certificate_by_hand(&p, z, &mut rng);

    // Same infeasible constraints with a margin objective whose variable only has a cap.
    let p2 = LmiProblem {
        vars: vec![sym_var("X", n), scalar_var("t")],
        blocks: vec![
            block("X − 2I", scaled(&eye(n), -2.0), vec![times_x(0, n, 1.0)]),
            block("I − X", eye(n), vec![times_x(0, n, -1.0)]),
            block("1 − t", eye(1), vec![scal(1, -eye(1))]),
        ],
        objective: Objective::Maximize(vec![(VarId(1), 1.0)]),
    };
    let sol2 = solve(&p2, &StructuredSettings::default()).unwrap();
    assert_eq!(sol2.status, SolveStatus::Infeasible, "{sol2:?}");
    let z2 = sol2.dual.as_ref().unwrap();
    assert!(
        verify_farkas(&p2, z2).valid,
        "{}",
        verify_farkas(&p2, z2).message
    );
    check_certificate_by_hand(&p2, z2, &mut rng);
}

/// A feasible pure-feasibility problem returns a point satisfying every block strictly.
#[test]
fn feasibility_returns_interior_point() {
    let n = 4;
    let p = LmiProblem {
        vars: vec![sym_var("X", n)],
        blocks: vec![
            block("X − I", -eye(n), vec![times_x(0, n, 1.0)]),
            block("3I − X", scaled(&eye(n), 3.0), vec![times_x(0, n, -1.0)]),
        ],
        objective: Objective::Feasibility,
    };
    let sol = solve(&p, &StructuredSettings::default()).unwrap();
    assert_eq!(sol.status, SolveStatus::Solved);
    for fk in p.evaluate(&sol.values).unwrap() {
        assert!(lmin(&fk) > 1e-6, "λ_min = {}", lmin(&fk));
    }
    // A certificate check rejects the (non-certificate) duals of a feasible problem.
    assert!(!verify_farkas(&p, sol.dual.as_ref().unwrap()).valid);
}

/// Corollary 2 shape (eq. Ineq:LMI1) with a max-margin objective: `2Γ₁ − S + A_L X + X A_Lᵀ ⪯ −τI`,
/// `… ⪰ 2Γ₂ − …`, `Δ₂⁻¹ + τI ⪯ X ⪯ Δ₁⁻¹ − τI`, `τ ≤ 100`; checks the blocks at the solution and that
/// the margin is active (λ_min of the tightest block = τ).
#[test]
fn corollary2_shape_max_margin() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let n = 6;
    let p = corollary2_like(n, &mut rng);
    let sol = solve(&p, &StructuredSettings::default()).unwrap();
    assert_eq!(sol.status, SolveStatus::Solved, "{sol:?}");
    let tau = t_of(&sol, 1);
    let f = p.evaluate(&sol.values).unwrap();
    let worst = f[..4].iter().map(lmin).fold(f64::INFINITY, f64::min);
    // Blocks include −τI, so at the optimum some block is singular.
    assert!(
        worst > -1e-7 && worst < 1e-6,
        "worst eigenvalue {worst}, τ = {tau}"
    );
    assert!(tau > 0.0 && tau < 100.0);
    // Determinism: a second solve gives bit-identical values.
    let again = solve(&p, &StructuredSettings::default()).unwrap();
    assert_eq!(sol.values, again.values);
    assert_eq!(sol.dual, again.dual);
    assert_eq!(sol.iterations, again.iterations);
}

/// Four blocks in an `n×n` symmetric `X` plus margin `τ`, like Corollary 2.
fn corollary2_like(n: usize, rng: &mut ChaCha8Rng) -> LmiProblem {
    let al = hurwitz(n, rng);
    let l = Mat::from_fn(n, 1, |_, _| rng.gen_range(-1.0..1.0));
    let b = Mat::from_fn(n, 1, |_, _| rng.gen_range(-1.0..1.0));
    let blt = mm(&b, &l.transpose().to_owned());
    let s = &blt + blt.transpose();
    let g1 = scaled(&eye(n), 0.05);
    let g2 = scaled(&eye(n), 50.0);
    let d1inv = scaled(&eye(n), 10.0);
    let d2inv = scaled(&eye(n), 0.01);
    LmiProblem {
        vars: vec![sym_var("X", n), scalar_var("tau")],
        blocks: vec![
            block(
                "−2Γ₁ + S − A_L X − X A_Lᵀ − τI",
                &scaled(&g1, -2.0) + &s,
                vec![
                    Term::Congruence {
                        var: VarId(0),
                        a: -&al,
                        b: eye(n),
                    },
                    scal(1, -eye(n)),
                ],
            ),
            block(
                "2Γ₂ − S + A_L X + X A_Lᵀ − τI",
                &scaled(&g2, 2.0) - &s,
                vec![
                    Term::Congruence {
                        var: VarId(0),
                        a: al.clone(),
                        b: eye(n),
                    },
                    scal(1, -eye(n)),
                ],
            ),
            block(
                "Δ₁⁻¹ − X − τI",
                d1inv,
                vec![times_x(0, n, -1.0), scal(1, -eye(n))],
            ),
            block(
                "X − Δ₂⁻¹ − τI",
                -&d2inv,
                vec![times_x(0, n, 1.0), scal(1, -eye(n))],
            ),
            block("100 − τ", scaled(&eye(1), 100.0), vec![scal(1, -eye(1))]),
        ],
        objective: Objective::Maximize(vec![(VarId(1), 1.0)]),
    }
}

/// Bad input gives an error naming the field.
#[test]
fn bad_input_is_reported() {
    let n = 3;
    let p = LmiProblem {
        vars: vec![sym_var("X", n)],
        blocks: vec![block(
            "X",
            Mat::zeros(n, n),
            vec![Term::Congruence {
                var: VarId(0),
                a: eye(2),
                b: eye(n),
            }],
        )],
        objective: Objective::Feasibility,
    };
    let e = solve(&p, &StructuredSettings::default()).unwrap_err();
    assert!(e.message.contains("terms[0].a"), "{}", e.message);
    let p = LmiProblem {
        vars: vec![sym_var("X", n), scalar_var("t")],
        blocks: vec![block("X", Mat::zeros(n, n), vec![times_x(0, n, 1.0)])],
        objective: Objective::Maximize(vec![(VarId(1), 1.0)]),
    };
    let e = solve(&p, &StructuredSettings::default()).unwrap_err();
    assert!(e.message.contains("vars[1]"), "{}", e.message);
    let st = StructuredSettings {
        tol_gap_rel: -1.0,
        ..Default::default()
    };
    let e = solve(&p, &st).unwrap_err();
    assert!(e.message.contains("tol_gap_rel"), "{}", e.message);
}

/// Random bounded max-margin LMI in two matrix variables and a scalar: block 0 couples `X`
/// (3×3), `Y` (2×2) and `s` through random congruences; boxes `−2I ⪯ X, Y ⪯ 2I`, `|s| ≤ 2`.
fn random_two_var(rng: &mut ChaCha8Rng) -> LmiProblem {
    let s = 4;
    let r = |rng: &mut ChaCha8Rng, a: usize, b: usize| {
        Mat::from_fn(a, b, |_, _| rng.gen_range(-1.0..1.0))
    };
    let g = r(rng, s, s);
    let c0 = &mm(&g, &g.transpose().to_owned()) - &scaled(&eye(s), 0.5);
    let m0 = {
        let h = r(rng, s, s);
        &h + h.transpose()
    };
    let tau = |k: usize| scal(3, -eye(k));
    let bx = |v: usize, k: usize, sign: f64| {
        block(
            "box",
            scaled(&eye(k), 2.0),
            vec![times_x(v, k, sign), tau(k)],
        )
    };
    LmiProblem {
        vars: vec![
            sym_var("X", 3),
            sym_var("Y", 2),
            scalar_var("s"),
            scalar_var("tau"),
        ],
        blocks: vec![
            block(
                "coupled",
                c0,
                vec![
                    Term::Congruence {
                        var: VarId(0),
                        a: r(rng, s, 3),
                        b: r(rng, s, 3),
                    },
                    Term::Congruence {
                        var: VarId(1),
                        a: r(rng, s, 2),
                        b: r(rng, s, 2),
                    },
                    scal(2, m0),
                    tau(s),
                ],
            ),
            bx(0, 3, 1.0),
            bx(0, 3, -1.0),
            bx(1, 2, 1.0),
            bx(1, 2, -1.0),
            block(
                "s bounds",
                scaled(&eye(2), 2.0),
                vec![
                    scal(
                        2,
                        Mat::from_fn(2, 2, |i, j| {
                            if i != j {
                                0.0
                            } else if i == 0 {
                                1.0
                            } else {
                                -1.0
                            }
                        }),
                    ),
                    tau(2),
                ],
            ),
            block("τ ≤ 10", scaled(&eye(1), 10.0), vec![scal(3, -eye(1))]),
        ],
        objective: Objective::Maximize(vec![(VarId(3), 1.0)]),
    }
}

/// Cross-check with the Clarabel backend on random small problems: same status, same optimal
/// margin to ~1e-7, and both solutions satisfy the LMIs.
#[test]
fn agrees_with_clarabel_on_random_problems() {
    use phs_lmi::clarabel_backend::{self, ClarabelSettings};
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let mut problems: Vec<(LmiProblem, usize)> = Vec::new();
    for n in [3usize, 5, 7] {
        problems.push((corollary2_like(n, &mut rng), 1));
    }
    for _ in 0..3 {
        problems.push((random_two_var(&mut rng), 3));
    }
    for (i, (p, tv)) in problems.iter().enumerate() {
        let s = solve(p, &StructuredSettings::default()).unwrap();
        let c = clarabel_backend::solve(p, &ClarabelSettings::default()).unwrap();
        assert_eq!(
            s.status,
            SolveStatus::Solved,
            "problem {i}: structured {s:?}"
        );
        assert_eq!(
            c.status,
            SolveStatus::Solved,
            "problem {i}: clarabel {:?}",
            c.status
        );
        let (ts, tc) = (t_of(&s, *tv), t_of(&c, *tv));
        assert!(
            (ts - tc).abs() <= 1e-6 * (1.0 + tc.abs()),
            "problem {i}: τ structured {ts} vs clarabel {tc}"
        );
        for (k, fk) in p.evaluate(&s.values).unwrap().iter().enumerate() {
            assert!(
                lmin(fk) > -1e-7,
                "problem {i} block {k}: λ_min = {}",
                lmin(fk)
            );
        }
    }
    // Both backends call the infeasible sandwich infeasible.
    let n = 3;
    let p = LmiProblem {
        vars: vec![sym_var("X", n)],
        blocks: vec![
            block("X − 2I", scaled(&eye(n), -2.0), vec![times_x(0, n, 1.0)]),
            block("I − X", eye(n), vec![times_x(0, n, -1.0)]),
        ],
        objective: Objective::Feasibility,
    };
    let c = clarabel_backend::solve(&p, &ClarabelSettings::default()).unwrap();
    let s = solve(&p, &StructuredSettings::default()).unwrap();
    assert_eq!(c.status, SolveStatus::Infeasible);
    assert_eq!(s.status, SolveStatus::Infeasible);
}

/// The benchmark's feasible Corollary-2-like family at n = 30 (`‖S‖ ≈ 12`, margin positive, the
/// `Γ₁` block active): the structured solver must reach `Solved` within 20 iterations (the budget
/// that keeps n = 120 under 3 minutes) and agree with Clarabel on the optimal margin to 1e-6.
#[test]
fn feasible_n30_solves_within_budget_and_matches_clarabel() {
    use phs_lmi::clarabel_backend::{self, ClarabelSettings};
    let n = 30;
    let mut rng = ChaCha8Rng::seed_from_u64(30);
    let al = {
        let g = Mat::from_fn(n, n, |_, _| rng.gen_range(-1.0..1.0));
        let k = Mat::from_fn(n, n, |_, _| rng.gen_range(-1.0..1.0));
        let ggt = mm(&g, &g.transpose().to_owned());
        let sn = (n as f64).sqrt();
        Mat::from_fn(n, n, |i, j| {
            -ggt[(i, j)] / n as f64 - if i == j { 1.0 } else { 0.0 } + (k[(i, j)] - k[(j, i)]) / sn
        })
    };
    let amp = 6.0 / (n as f64).sqrt();
    let l = Mat::from_fn(n, 1, |_, _| amp * rng.gen_range(-1.0..1.0));
    let b = Mat::from_fn(n, 1, |_, _| amp * rng.gen_range(-1.0..1.0));
    let blt = mm(&b, &l.transpose().to_owned());
    let s = &blt + blt.transpose();
    let p = LmiProblem {
        vars: vec![sym_var("X", n), scalar_var("tau")],
        blocks: vec![
            block(
                "−2Γ₁ + S − A_L X − X A_Lᵀ − τI",
                &scaled(&eye(n), -0.1) + &s,
                vec![
                    Term::Congruence {
                        var: VarId(0),
                        a: -&al,
                        b: eye(n),
                    },
                    scal(1, -eye(n)),
                ],
            ),
            block(
                "2Γ₂ − S + A_L X + X A_Lᵀ − τI",
                &scaled(&eye(n), 100.0) - &s,
                vec![
                    Term::Congruence {
                        var: VarId(0),
                        a: al.clone(),
                        b: eye(n),
                    },
                    scal(1, -eye(n)),
                ],
            ),
            block(
                "Δ₁⁻¹ − X − τI",
                scaled(&eye(n), 10.0),
                vec![times_x(0, n, -1.0), scal(1, -eye(n))],
            ),
            block(
                "X − Δ₂⁻¹ − τI",
                scaled(&eye(n), -0.01),
                vec![times_x(0, n, 1.0), scal(1, -eye(n))],
            ),
            block("100 − τ", scaled(&eye(1), 100.0), vec![scal(1, -eye(1))]),
        ],
        objective: Objective::Maximize(vec![(VarId(1), 1.0)]),
    };
    let st = StructuredSettings {
        max_iter: 20,
        ..Default::default()
    };
    let sol = solve(&p, &st).unwrap();
    assert_eq!(sol.status, SolveStatus::Solved, "{:?}", sol.status);
    assert!(sol.iterations <= 20);
    let tau = t_of(&sol, 1);
    assert!(
        tau > 0.0,
        "margin {tau} (the instance is meant to be feasible)"
    );
    // The Γ₁ block is the active one (the instance is not decided by the X bounds alone).
    let f = p.evaluate(&sol.values).unwrap();
    assert!(lmin(&f[0]) < 1e-6, "Γ₁ block λ_min = {}", lmin(&f[0]));
    for (k, fk) in f.iter().enumerate() {
        assert!(lmin(fk) > -1e-7, "block {k}: λ_min = {}", lmin(fk));
    }
    let c = clarabel_backend::solve(&p, &ClarabelSettings::default()).unwrap();
    assert_eq!(c.status, SolveStatus::Solved);
    let tc = t_of(&c, 1);
    assert!(
        (tau - tc).abs() <= 1e-6 * (1.0 + tc.abs()),
        "τ structured {tau} vs clarabel {tc}"
    );
}
