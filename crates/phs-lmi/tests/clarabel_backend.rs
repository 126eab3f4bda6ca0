//! Known-answer SDPs for the Clarabel backend (tests the PSD-triangle convention end to end).

use faer::Mat;
use phs_lmi::clarabel_backend::{smat, solve, svec, ClarabelSettings};
use phs_lmi::problem::{LmiBlock, LmiProblem, Objective, SolveStatus};

fn eye(n: usize) -> Mat<f64> {
    Mat::identity(n, n)
}

/// min t s.t. tI − M ⪰ 0 gives λ_max(M) (full, non-diagonal M: tests the √2 off-diagonals).
#[test]
fn lambda_max_known_answer() {
    let m = Mat::from_fn(4, 4, |i, j| {
        1.0 / (1.0 + i as f64 + j as f64) + if i == j { 0.3 } else { 0.0 }
    });
    let lmax = phs_core::dense::sym_eig_range("M", m.as_ref()).unwrap().1;
    let mut p = LmiProblem::new(Objective::Minimize(vec![]));
    let t = p.add_scalar("t");
    p.objective = Objective::Minimize(vec![(t, 1.0)]);
    p.add_block(LmiBlock::new("tI − M", -&m).scalar(t, eye(4)));
    let s = solve(&p, &ClarabelSettings::default()).unwrap();
    assert_eq!(s.status, SolveStatus::Solved);
    assert!(
        (s.objective - lmax).abs() < 1e-7 * lmax,
        "{} vs {lmax}",
        s.objective
    );
    assert!((s.values[0].as_scalar().unwrap() - lmax).abs() < 1e-7);
}

/// max tr(CX)-type problem with a matrix variable: min ⟨I, X⟩… expressed through a scalar:
/// min t s.t. X ⪰ M (2×2 full M), t ≥ X₀₀ + X₁₁  ⇒ X = M, t = tr M. Checks the matrix-variable
/// columns (off-diagonal unknowns) and the dual matrices.
#[test]
fn matrix_variable_known_answer() {
    let m = faer::mat![[2.0, -0.7], [-0.7, 1.0]];
    let mut p = LmiProblem::new(Objective::Feasibility);
    let x = p.add_symmetric("X", 2);
    let t = p.add_scalar("t");
    p.objective = Objective::Minimize(vec![(t, 1.0)]);
    // X − M ⪰ 0: term A X Bᵀ + B X Aᵀ with A = ½I, B = I.
    p.add_block(LmiBlock::new("X − M", -&m).congruence(x, eye(2) * faer::Scale(0.5), eye(2)));
    // t − X₀₀ − X₁₁ ≥ 0 as a 1×1 block: e_iᵀXe_i = ½(e_iᵀ X e_i + e_iᵀ X e_i).
    let e0 = faer::mat![[1.0, 0.0]];
    let e1 = faer::mat![[0.0, 1.0]];
    p.add_block(
        LmiBlock::new("t − tr X", Mat::zeros(1, 1))
            .scalar(t, Mat::identity(1, 1))
            .congruence(x, e0.clone() * faer::Scale(-0.5), e0)
            .congruence(x, e1.clone() * faer::Scale(-0.5), e1),
    );
    let s = solve(&p, &ClarabelSettings::default()).unwrap();
    assert_eq!(s.status, SolveStatus::Solved);
    let xv = s.values[0].as_matrix().unwrap();
    assert!((xv - &m).norm_max() < 1e-6, "X = {xv:?}");
    assert!((s.objective - 3.0).abs() < 1e-7);
    // Independent check of the returned point through LmiProblem::evaluate.
    let f = p.evaluate(&s.values).unwrap();
    for fk in &f {
        let (lmin, _) = phs_core::dense::sym_eig_range("F", fk.as_ref()).unwrap();
        assert!(lmin > -1e-7);
    }
    // Dual of the X ⪰ M block: Z = I at the optimum (∂/∂X of tr X).
    let z = &s.dual.as_ref().unwrap()[0];
    assert!((z - eye(2)).norm_max() < 1e-6, "Z = {z:?}");
}

/// 2×2 with a known optimum that depends on an off-diagonal entry:
/// max x s.t. [[1, x], [x, 1]] ⪰ 0  ⇒ x = 1 (a wrong off-diagonal scale would give √2 or 1/√2).
#[test]
fn off_diagonal_scaling_known_answer() {
    let mut p = LmiProblem::new(Objective::Feasibility);
    let x = p.add_scalar("x");
    p.objective = Objective::Maximize(vec![(x, 1.0)]);
    p.add_block(
        LmiBlock::new("[[1,x],[x,1]]", eye(2)).scalar(x, faer::mat![[0.0, 1.0], [1.0, 0.0]]),
    );
    let s = solve(&p, &ClarabelSettings::default()).unwrap();
    assert_eq!(s.status, SolveStatus::Solved);
    assert!((s.objective - 1.0).abs() < 1e-7, "{}", s.objective);
}

/// X ⪰ I and X ⪯ ½I: certified infeasible; the dual is a Farkas certificate.
#[test]
fn infeasible_status_and_farkas_certificate() {
    let mut p = LmiProblem::new(Objective::Feasibility);
    let x = p.add_symmetric("X", 3);
    p.add_block(LmiBlock::new("X − I", -eye(3)).congruence(x, eye(3) * faer::Scale(0.5), eye(3)));
    p.add_block(
        LmiBlock::new("½I − X", eye(3) * faer::Scale(0.5)).congruence(
            x,
            eye(3) * faer::Scale(-0.5),
            eye(3),
        ),
    );
    let s = solve(&p, &ClarabelSettings::default()).unwrap();
    assert_eq!(s.status, SolveStatus::Infeasible);
    let z = s.dual.unwrap();
    // Σ_k ⟨C_k, Z_k⟩ < 0 and Σ_k ⟨F_k,i, Z_k⟩ = 0 (here F_1,i = −F_2,i ⇒ Z_1 = Z_2).
    let c = -(z[0].transpose() * eye(3)).diagonal().column_vector().sum()
        + 0.5 * z[1].diagonal().column_vector().sum();
    assert!(c < 0.0);
    assert!((&z[0] - &z[1]).norm_max() < 1e-6 * z[0].norm_max());
}

#[test]
fn svec_roundtrip_and_convention() {
    let m = faer::mat![[1.0, 2.0, 4.0], [2.0, 3.0, 5.0], [4.0, 5.0, 6.0]];
    let v = svec(&m);
    let r2 = std::f64::consts::SQRT_2;
    let expect = [1.0, 2.0 * r2, 3.0, 4.0 * r2, 5.0 * r2, 6.0];
    for (a, b) in v.iter().zip(expect) {
        assert!((a - b).abs() < 1e-15);
    }
    assert!((smat(&v, 3) - &m).norm_max() < 1e-15);
}

#[test]
fn bad_problem_is_rejected_with_message() {
    let mut p = LmiProblem::new(Objective::Feasibility);
    let x = p.add_symmetric("X", 2);
    p.add_block(LmiBlock::new("bad", eye(3)).congruence(x, eye(2), eye(2)));
    let e = solve(&p, &ClarabelSettings::default()).unwrap_err();
    assert!(e.message.contains("expected 3×2"), "{e}");
}
