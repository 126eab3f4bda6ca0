//! The matrix-free Newton system of the analytic centre: preconditioned conjugate gradients
//! on `H v = 𝒜(W 𝒜ᵀ(v) W)`, the preconditioner, and the inexact-Newton forcing terms.
//!
//! ## Preconditioner: the bound blocks inverted exactly, the rest by its diagonal
//! A congruence term `A X Bᵀ + B X Aᵀ` with `A = c B` (a *bound block*: `X ⪰ Λ`, `X ⪯ Λ'`, the
//! `Δ` and `Λ` sides of Corollaries 1 and 2 after normalization) contributes to the diagonal
//! block `H_XX` exactly `X ↦ K X K` with `K = 2|c|·√w·BᵀWB` (`w` the block's barrier weight),
//! written in the packed coordinates. The two largest such parts are diagonalised together:
//! with `K₂ = LLᵀ`, `L⁻¹K₁L⁻ᵀ = U D Uᵀ`, `T⁻¹ = UᵀL⁻¹`, their sum is `Y ↦ (d dᵀ + 1) ∘ Y` in
//! `Y = TᵀXT`. Every other own-term contribution `X ↦ PXT + TXP + QXQ + QᵀXQᵀ` (`P = AᵀWA`,
//! `T = BᵀWB`, `Q = AᵀWB`: the Lyapunov-type blocks) is added by its diagonal in that basis, so
//! `P⁻¹` is `X = T⁻ᵀ [(T⁻¹ G T⁻ᵀ) ⊘ δ] T⁻¹` — symmetric positive definite, `O(k³)` to build
//! (one Cholesky, one symmetric eigendecomposition, a few `k×k` products per term) and `4k³`
//! flops per application. A scalar gets its exact diagonal entry `H_tt`. Measured against no
//! preconditioner in `docs/benchmarks.md` (it halves the centring's CG products on the
//! Corollary-2-like LMI).
//!
//! ## Forcing terms
//! Eisenstat–Walker choice 2 in the preconditioned norm `ν = (rᵀP⁻¹r)^{1/2}` of the
//! gradient: `η_k = 0.9 (ν_k/ν_{k−1})²`, safeguarded by `η_k ≥ 0.9 η_{k−1}²` when that is above
//! `0.1`, capped at `½`, floored at `10⁻¹⁰` (rounding in the product); CG stops when the
//! preconditioned residual is at most `η_k ν_k`. Measured against a variant with
//! `η_k ≥ min(ν_k, 0.1)` and the cap `0.1`: on the beam pair at n = 40 3.6 s against 6.4 s, on
//! the Corollary-2-like LMI at n = 40 19 + 5 Newton steps and 88 CG iterations against
//! 31 + 4 and 395. Near the centre `ν` falls quadratically and `η_k` with it, so the decrement
//! `λ² = rᵀΔ` of the stopping test comes from an accurate solve. Every CG iterate from zero is a descent
//! direction (`rᵀx > 0`), so a truncated solve still gives a step for the exact line search.

use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Mat, Par};

use super::{hessian_apply, Barrier, Factored};
use crate::structured::dense::{chol, mm, mm_tn, sym, sym_eig};
use crate::structured::model::{sidx, ITerm, IVar, Model};

/// The preconditioner `P⁻¹` (block diagonal over the variables).
pub(crate) struct Preconditioner {
    parts: Vec<Part>,
}

enum Part {
    /// `X = T⁻ᵀ [(T⁻¹ G T⁻ᵀ) ⊘ δ] T⁻¹`.
    Basis {
        off: usize,
        k: usize,
        tinv: Mat<f64>,
        delta: Mat<f64>,
    },
    /// Diagonal scaling of coordinates from `off` on.
    Diag { off: usize, inv: Vec<f64> },
}

/// `c` with `a = c·b` exactly up to rounding, if any.
pub(crate) fn proportional(a: &Mat<f64>, b: &Mat<f64>) -> Option<f64> {
    let (mut bi, mut bj, mut bmax) = (0, 0, 0.0f64);
    for j in 0..b.ncols() {
        for i in 0..b.nrows() {
            if b[(i, j)].abs() > bmax {
                (bi, bj, bmax) = (i, j, b[(i, j)].abs());
            }
        }
    }
    if bmax == 0.0 {
        return None;
    }
    let c = a[(bi, bj)] / b[(bi, bj)];
    let amax = a.norm_max();
    let ok = (0..b.ncols())
        .all(|j| (0..b.nrows()).all(|i| (a[(i, j)] - c * b[(i, j)]).abs() <= 1e-13 * amax));
    (ok && c != 0.0).then_some(c)
}

/// The Hessian's own-term parts on one symmetric variable: the bound parts `K` (`X ↦ KXK`)
/// and the other congruence terms as `[P, T, Q]` (`X ↦ PXT + TXP + QXQ + QᵀXQᵀ`, with
/// `P = w AᵀWA`, `T = BᵀWB`, `Q = √w AᵀWB`).
struct VarParts {
    bounds: Vec<Mat<f64>>,
    others: Vec<[Mat<f64>; 3]>,
}

fn var_parts(bar: &Barrier, fac: &Factored, v: usize) -> VarParts {
    let mut out = VarParts {
        bounds: Vec::new(),
        others: Vec::new(),
    };
    for ((blk, w), &wt) in bar.model.blocks.iter().zip(&fac.w).zip(&bar.weights) {
        let on_v: Vec<(&Mat<f64>, &Mat<f64>)> = blk
            .terms
            .iter()
            .filter_map(|t| match t {
                ITerm::Cong { var, a, b } if *var == v => Some((a, b)),
                _ => None,
            })
            .collect();
        for &(a, b) in &on_v {
            let wb = mm(w.as_ref(), b.as_ref());
            let t = sym(mm_tn(b.as_ref(), wb.as_ref()).as_ref());
            match proportional(a, b).filter(|_| on_v.len() == 1) {
                Some(c) => out.bounds.push(&t * faer::Scale(2.0 * c.abs() * wt.sqrt())),
                None => {
                    let wa = mm(w.as_ref(), a.as_ref());
                    let p = sym(mm_tn(a.as_ref(), wa.as_ref()).as_ref()) * faer::Scale(wt);
                    let q = mm_tn(a.as_ref(), wb.as_ref()) * faer::Scale(wt.sqrt());
                    out.others.push([p, t, q]);
                }
            }
        }
    }
    out
}

fn lower_inverse(l: &Mat<f64>) -> Mat<f64> {
    let k = l.nrows();
    let mut li = Mat::<f64>::identity(k, k);
    solve_lower_triangular_in_place(l.as_ref(), li.as_mut(), Par::Seq);
    li
}

fn trace(a: &Mat<f64>) -> f64 {
    (0..a.nrows()).map(|i| a[(i, i)]).sum()
}

/// The basis `T⁻¹` in which the two largest bound parts are `D` and `I`, and their diagonal
/// `δ_ij = d_i d_j + 1` (one bound part: `T⁻¹ = L⁻¹`, `δ = 1`; none: `T = I`, `δ = 0`).
fn bound_basis(k: usize, bounds: &mut Vec<Mat<f64>>) -> (Mat<f64>, Mat<f64>) {
    bounds.sort_by(|a, b| trace(b).total_cmp(&trace(a)));
    let none = || (Mat::<f64>::identity(k, k), Mat::<f64>::zeros(k, k));
    match bounds.len() {
        0 => none(),
        1 => match chol(bounds[0].as_ref()) {
            Some(l) => {
                bounds.clear();
                (lower_inverse(&l), Mat::from_fn(k, k, |_, _| 1.0))
            }
            None => none(),
        },
        _ => {
            let Some(l) = chol(bounds[1].as_ref()) else {
                return none();
            };
            let li = lower_inverse(&l);
            let c = sym(mm(mm(li.as_ref(), bounds[0].as_ref()).as_ref(), li.transpose()).as_ref());
            let Some((d, Some(u))) = sym_eig(c.as_ref(), true) else {
                return none();
            };
            bounds.drain(..2);
            (
                mm_tn(u.as_ref(), li.as_ref()),
                Mat::from_fn(k, k, |i, j| d[i] * d[j] + 1.0),
            )
        }
    }
}

/// Adds the diagonal (in the basis `T⁻¹`) of `Y ↦ P̂YT̂ + T̂YP̂ + Q̂YQ̂ + Q̂ᵀYQ̂ᵀ`, hats
/// `Ŝ = T⁻¹ S T⁻ᵀ`: `P̂_ii T̂_jj + P̂_jj T̂_ii + 2P̂_ij T̂_ij + 2(Q̂_ii Q̂_jj + Q̂_ij Q̂_ji)` off the
/// diagonal, half of it on the diagonal.
fn add_diagonal(delta: &mut Mat<f64>, tinv: &Mat<f64>, [p, t, q]: &[Mat<f64>; 3]) {
    let hat = |s: &Mat<f64>| mm(mm(tinv.as_ref(), s.as_ref()).as_ref(), tinv.transpose());
    let (ph, th, qh) = (hat(p), hat(t), hat(q));
    let k = delta.nrows();
    for j in 0..k {
        for i in 0..k {
            let v = ph[(i, i)] * th[(j, j)]
                + ph[(j, j)] * th[(i, i)]
                + 2.0 * ph[(i, j)] * th[(i, j)]
                + 2.0 * (qh[(i, i)] * qh[(j, j)] + qh[(i, j)] * qh[(j, i)]);
            delta[(i, j)] += if i == j { 0.5 * v } else { v };
        }
    }
}

/// The part of a symmetric variable at `off` of size `k`: the bound blocks inverted exactly
/// in their joint eigenbasis, the other terms by their diagonal in that basis.
fn sym_part(off: usize, k: usize, mut parts: VarParts) -> Part {
    let (tinv, mut delta) = bound_basis(k, &mut parts.bounds);
    // Bound parts beyond the two of the basis: `KXK = ½(KXK + KXK)`.
    for kb in parts.bounds.drain(..) {
        let h = &kb * faer::Scale(std::f64::consts::FRAC_1_SQRT_2);
        parts.others.push([h.clone(), h, Mat::zeros(k, k)]);
    }
    for o in &parts.others {
        add_diagonal(&mut delta, &tinv, o);
    }
    let scale = delta.norm_max();
    for j in 0..k {
        for i in 0..k {
            let v = 0.5 * (delta[(i, j)] + delta[(j, i)]);
            delta[(i, j)] = if v > 1e-14 * scale && v.is_finite() {
                v
            } else {
                scale.max(1.0)
            };
        }
    }
    Part::Basis {
        off,
        k,
        tinv,
        delta,
    }
}

impl Preconditioner {
    /// From the blocks at the current point.
    pub(crate) fn build(bar: &Barrier, fac: &Factored) -> Self {
        let model: &Model = &bar.model;
        let parts = (0..model.vars.len())
            .map(|v| match model.vars[v] {
                IVar::Sym { off, k } => sym_part(off, k, var_parts(bar, fac, v)),
                IVar::Scalar { off } => {
                    let mut e = vec![0.0; model.m];
                    e[off] = 1.0;
                    let h = hessian_apply(bar, &fac.w, &e)[off];
                    Part::Diag {
                        off,
                        inv: vec![if h > 0.0 && h.is_finite() {
                            1.0 / h
                        } else {
                            1.0
                        }],
                    }
                }
            })
            .collect();
        Self { parts }
    }

    /// `P = I` (plain CG).
    pub(crate) fn identity(m: usize) -> Self {
        Self {
            parts: vec![Part::Diag {
                off: 0,
                inv: vec![1.0; m],
            }],
        }
    }

    /// `P⁻¹ r`.
    pub(crate) fn apply(&self, r: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; r.len()];
        for part in &self.parts {
            match part {
                Part::Diag { off, inv } => {
                    for (i, s) in inv.iter().enumerate() {
                        out[off + i] = s * r[off + i];
                    }
                }
                Part::Basis {
                    off,
                    k,
                    tinv,
                    delta,
                } => {
                    let g = unpack_adjoint(&r[*off..], *k);
                    let mut y = mm(mm(tinv.as_ref(), g.as_ref()).as_ref(), tinv.transpose());
                    for j in 0..*k {
                        for i in 0..*k {
                            y[(i, j)] /= delta[(i, j)];
                        }
                    }
                    let x = mm(mm_tn(tinv.as_ref(), y.as_ref()).as_ref(), tinv.as_ref());
                    pack_into(&x, &mut out[*off..], *k);
                }
            }
        }
        out
    }
}

/// The symmetric `G` whose packed adjoint coordinates are `r` (`r_pq = 2G_pq` off the
/// diagonal, `r_pp = G_pp`; see [`crate::structured::model::cong_adjoint`]).
fn unpack_adjoint(r: &[f64], k: usize) -> Mat<f64> {
    Mat::from_fn(k, k, |i, j| {
        let (p, q) = if i <= j { (i, j) } else { (j, i) };
        let v = r[sidx(p, q)];
        if p == q {
            v
        } else {
            0.5 * v
        }
    })
}

/// Packs the symmetric part of `x` (`y_pq = X_pq`).
fn pack_into(x: &Mat<f64>, out: &mut [f64], k: usize) {
    for q in 0..k {
        for p in 0..=q {
            out[sidx(p, q)] = 0.5 * (x[(p, q)] + x[(q, p)]);
        }
    }
}

/// Eisenstat–Walker forcing terms (choice 2; see the module docs).
pub(crate) struct Forcing {
    prev_nu: Option<f64>,
    prev_eta: f64,
}

/// Largest and smallest forcing term.
const ETA_MAX: f64 = 0.5;
const ETA_MIN: f64 = 1e-10;

impl Forcing {
    pub(crate) fn new() -> Self {
        Self {
            prev_nu: None,
            prev_eta: ETA_MAX,
        }
    }

    /// The forcing term of a step whose gradient has preconditioned norm `nu`.
    fn next(&mut self, nu: f64) -> f64 {
        let ew = match self.prev_nu {
            None => ETA_MAX,
            Some(p) if p > 0.0 => {
                let mut e = 0.9 * (nu / p).powi(2);
                let safe = 0.9 * self.prev_eta * self.prev_eta;
                if safe > 0.1 {
                    e = e.max(safe);
                }
                e
            }
            Some(_) => ETA_MIN,
        };
        let eta = ew.clamp(ETA_MIN, ETA_MAX);
        self.prev_nu = Some(nu);
        self.prev_eta = eta;
        eta
    }
}

/// The solution of one CG solve.
pub(crate) struct CgOutcome {
    pub x: Vec<f64>,
    pub iterations: u32,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Preconditioned CG for `H x = r` from `x = 0`, to the relative preconditioned residual of
/// the next forcing term, at most `max_iter` products.
pub(crate) fn pcg(
    apply: &dyn Fn(&[f64]) -> Vec<f64>,
    pre: &Preconditioner,
    r: &[f64],
    forcing: &mut Forcing,
    max_iter: u32,
) -> CgOutcome {
    let n = r.len();
    let mut x = vec![0.0; n];
    let mut res = r.to_vec();
    let mut z = pre.apply(&res);
    let mut rz = dot(&res, &z);
    let nu = rz.max(0.0).sqrt();
    let eta = forcing.next(nu);
    let mut p = z.clone();
    let mut iterations = 0u32;
    if nu == 0.0 || !nu.is_finite() {
        return CgOutcome { x, iterations };
    }
    while iterations < max_iter.max(1) {
        let q = apply(&p);
        iterations += 1;
        let pq = dot(&p, &q);
        if !(pq > 0.0) {
            break;
        }
        let alpha = rz / pq;
        for i in 0..n {
            x[i] += alpha * p[i];
            res[i] -= alpha * q[i];
        }
        z = pre.apply(&res);
        let rz_new = dot(&res, &z);
        if rz_new.max(0.0).sqrt() <= eta * nu {
            break;
        }
        let beta = rz_new / rz;
        rz = rz_new;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
    }
    CgOutcome { x, iterations }
}
