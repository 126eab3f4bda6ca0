//! Stability and system-theoretic tests: Hurwitz margins, controllability / observability.
//!
//! # Controllability by the orthogonal staircase reduction
//!
//! The paper assumes the plant `(A, B, C)` of eq. (1) controllable and observable (Section II).
//! The rank of the Kalman matrix `[B, AB, …, Aⁿ⁻¹B]` is useless at n = 400 (its columns are
//! powers of `A`, its singular values span hundreds of orders of magnitude), so this module uses
//! the *controllability staircase form* (Van Dooren 1981, Varga's `AB01OD`): an orthogonal `U`
//! with
//!
//! ```text
//!            ⎡ A₁₁  A₁₂  …   A₁ₖ   *  ⎤            ⎡ B₁ ⎤
//!            ⎢ A₂₁  A₂₂  …   A₂ₖ   *  ⎥            ⎢ 0  ⎥
//! Uᵀ Ã U  =  ⎢  0   A₃₂  …   A₃ₖ   *  ⎥ , Uᵀ B̃  =   ⎢ ⋮  ⎥
//!            ⎢  ⋮         ⋱   ⋮    ⋮  ⎥            ⎢    ⎥
//!            ⎣  0    0   …    0   A_u ⎦            ⎣ 0  ⎦
//! ```
//!
//! where `B₁` (r₁×m) and each coupling block `A_{i+1,i}` (r_{i+1}×r_i) have full row rank. The
//! controllable subspace has dimension `r₁ + … + r_k`; the pair is controllable iff the
//! uncontrollable block `A_u` is empty. Each rank decision is an SVD of one coupling block
//! (`B` itself, then `A_{i+1,i}`), so the reduction is backward stable: the computed form is
//! the exact form of `(Ã + E, B̃ + F)` with `‖E‖, ‖F‖ = O(n·ε_mach)` relative to the norms.
//! Cost: each step applies `r_i` Householder reflectors, `O(n³)` in total.
//!
//! **Balancing.** The rank decisions are relative to norms, so a badly scaled model (the MEMS
//! linearization has entries from 1e−7 to 1e13) is first balanced by an exact diagonal
//! similarity with powers of two, `Ã = D⁻¹AD`, `B̃ = D⁻¹B` (Parlett–Reinsch on the rows of
//! `[A B]` and the columns of `A`). Controllability is invariant under it.
//!
//! **Tolerances** ([`StaircaseOptions::rtol`]). The first rank decision is relative to
//! `‖B̃‖_F` (scaling `B` by a constant never changes controllability), the later ones to
//! `‖Ã‖_F`: a singular value `σ` of a coupling block is accepted iff `σ > rtol · ‖·‖_F`.
//! Default `rtol = 100 · max(n, m) · ε_mach` (≈ 8.9e−12 at n = 400), a few hundred times the
//! backward error of the reduction. The reported [`ControllabilityReport::margin`] is the
//! smallest accepted relative singular value: the relative size of the smallest perturbation
//! *of a coupling block* that makes the pair uncontrollable in this staircase. It is **not** the
//! distance to the nearest uncontrollable pair, which can be much smaller: for the n-state
//! string chain of the tests the coupling margin is ≈ 2.5e−2 at n = 400 while the PBH margin
//! decays like n⁻² (3.4e−4 at n = 40, 1.3e−5 at n = 200); for a string whose wave speed
//! grows away from the actuated end the highest grid modes are evanescent there and the PBH
//! margin falls to rounding level (≈ 1e−17 at n = 100) although every coupling is O(1).
//!
//! **PBH cross-check.** [`pbh_margin`] computes `min_λ σ_min([A − λI, B]) / ‖[A B]‖_F` over the
//! eigenvalues of `A` (complex SVD per eigenvalue, `O(n⁴)`): for small `n` only.

use faer::{c64, Mat, MatRef};
use serde::{Deserialize, Serialize};

use crate::dense::{check_cols, check_finite, check_rows, check_shape, check_square, eigenvalues};
use crate::error::{PhsError, Result};

/// `−max Re λ(A)`: positive iff `A` is Hurwitz. (Eigenvalues by Hessenberg + Francis QR.)
pub fn hurwitz_margin(name: &str, a: MatRef<'_, f64>) -> Result<f64> {
    let ev = eigenvalues(name, a)?;
    Ok(-ev.iter().map(|e| e.0).fold(f64::NEG_INFINITY, f64::max))
}

/// Errors unless `max Re λ(A) ≤ −margin`; returns the measured margin `−max Re λ`.
pub fn require_hurwitz(name: &str, a: MatRef<'_, f64>, margin: f64) -> Result<f64> {
    let m = hurwitz_margin(name, a)?;
    if !(m > margin) {
        return Err(PhsError::NotHurwitz {
            name: name.into(),
            max_real: -m,
            margin,
        });
    }
    Ok(m)
}

/// Options of the staircase reduction ([`controllability_with`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StaircaseOptions {
    /// Relative rank tolerance: a singular value `σ` of a coupling block is nonzero iff
    /// `σ > rtol · ‖B̃‖_F` (first step) or `σ > rtol · ‖Ã‖_F` (later steps). `None` selects
    /// `100 · max(n, m) · ε_mach`.
    pub rtol: Option<f64>,
    /// Balance `(A, B)` by a diagonal power-of-two similarity first (recommended).
    pub balance: bool,
}

impl Default for StaircaseOptions {
    fn default() -> Self {
        Self {
            rtol: None,
            balance: true,
        }
    }
}

/// Result of the staircase reduction of a pair `(A, B)`.
///
/// For [`observability`] the same fields describe the dual pair `(Aᵀ, Cᵀ)`: `dim_controllable`
/// is then the dimension of the observable subspace (`n −` dimension of the unobservable one).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllabilityReport {
    /// State dimension `n`.
    pub n: usize,
    /// Dimension `r₁ + … + r_k` of the controllable (or, dually, observable) subspace.
    pub dim_controllable: usize,
    /// Staircase block sizes `r₁, r₂, …` (ranks of `B₁`, `A₂₁`, `A₃₂`, …).
    pub blocks: Vec<usize>,
    /// Smallest accepted coupling singular value, relative to `‖B̃‖_F` (first block) or
    /// `‖Ã‖_F` (later blocks); `0` when nothing was accepted (`B = 0`).
    pub margin: f64,
    /// Largest coupling singular value declared zero (same normalization); `0` if none. For an
    /// uncontrollable pair this is the relative distance to a controllable one in this form.
    pub largest_rejected: f64,
    /// The relative tolerance used.
    pub rtol: f64,
    /// `dim_controllable == n`.
    pub is_controllable: bool,
}

/// The staircase form itself: `Ã_s = Uᵀ D⁻¹ A D U`, `B̃_s = Uᵀ D⁻¹ B` with `U` orthogonal and
/// `D = diag(d)` the balancing scales (powers of two; all ones without balancing).
#[derive(Debug, Clone)]
pub struct StaircaseForm {
    /// `Uᵀ D⁻¹ A D U`; rows `dim_controllable..` vanish in columns `..dim_controllable`.
    pub a: Mat<f64>,
    /// `Uᵀ D⁻¹ B`; rows `r₁..` vanish.
    pub b: Mat<f64>,
    /// The orthogonal factor `U`.
    pub u: Mat<f64>,
    /// Balancing scales `d` (`D = diag(d)`).
    pub d: Vec<f64>,
}

/// Observability report: the [`ControllabilityReport`] of the dual pair `(Aᵀ, Cᵀ)`.
pub type ObservabilityReport = ControllabilityReport;

/// Controllability of `(A, B)` by the orthogonal staircase reduction with default
/// [`StaircaseOptions`] (balancing on, `rtol = 100·max(n,m)·ε`).
pub fn controllability(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Result<ControllabilityReport> {
    controllability_with(a, b, &StaircaseOptions::default())
}

/// Controllability of `(A, B)` with explicit options.
pub fn controllability_with(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    opts: &StaircaseOptions,
) -> Result<ControllabilityReport> {
    controllability_staircase(a, b, opts).map(|(r, _)| r)
}

/// Observability of `(A, C)` by duality: the staircase of `(Aᵀ, Cᵀ)`.
pub fn observability(a: MatRef<'_, f64>, c: MatRef<'_, f64>) -> Result<ObservabilityReport> {
    observability_with(a, c, &StaircaseOptions::default())
}

/// Observability of `(A, C)` with explicit options.
pub fn observability_with(
    a: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
    opts: &StaircaseOptions,
) -> Result<ObservabilityReport> {
    let n = check_square("A", a)?;
    check_cols("C", c, n)?;
    controllability_with(a.transpose(), c.transpose(), opts)
}

/// Default relative rank tolerance `100 · max(n, m) · ε_mach`.
pub fn default_staircase_rtol(n: usize, m: usize) -> f64 {
    100.0 * (n.max(m).max(1) as f64) * f64::EPSILON
}

/// Diagonal power-of-two balancing of `(A, B)` in place (`A ← D⁻¹AD`, `B ← D⁻¹B`); returns `d`.
///
/// Parlett–Reinsch iteration on the 1-norms of the off-diagonal part of column `i` of `A` and
/// of row `i` of `[A B]`. Exact in floating point (scales are powers of two).
pub fn balance_pair(a: &mut Mat<f64>, b: &mut Mat<f64>) -> Vec<f64> {
    let n = a.nrows();
    let mut d = vec![1.0f64; n];
    const RADIX: f64 = 2.0;
    const B2: f64 = RADIX * RADIX;
    for _sweep in 0..200 {
        let mut changed = false;
        for i in 0..n {
            let mut c = 0.0;
            let mut r = 0.0;
            for j in 0..n {
                if j != i {
                    c += a[(j, i)].abs();
                    r += a[(i, j)].abs();
                }
            }
            for k in 0..b.ncols() {
                r += b[(i, k)].abs();
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0f64;
            let mut cc = c;
            let mut g = r / RADIX;
            while cc < g && f < 1e150 {
                f *= RADIX;
                cc *= B2;
            }
            g = r * RADIX;
            while cc >= g && f > 1e-150 {
                f /= RADIX;
                cc /= B2;
            }
            // New norms after scaling row i by 1/f and column i by f: c·f + r/f.
            if (c * f + r / f) < 0.95 * s && f != 1.0 {
                changed = true;
                d[i] *= f;
                let gi = 1.0 / f;
                for j in 0..n {
                    a[(i, j)] *= gi;
                }
                for k in 0..b.ncols() {
                    b[(i, k)] *= gi;
                }
                for j in 0..n {
                    a[(j, i)] *= f;
                }
            }
        }
        if !changed {
            break;
        }
    }
    d
}

/// A Householder reflector `H = I − τ v vᵀ` acting on indices `offset..offset+v.len()`.
struct Reflector {
    offset: usize,
    v: Vec<f64>,
    tau: f64,
}

impl Reflector {
    /// Reflector mapping `x` to `∓‖x‖ e₁` (LAPACK `dlarfg` convention, `v₀ = 1`).
    fn new(offset: usize, x: &[f64]) -> Self {
        let alpha = x[0];
        let xnorm = x[1..].iter().map(|v| v * v).sum::<f64>().sqrt();
        let mut v = x.to_vec();
        if xnorm == 0.0 {
            v.iter_mut().for_each(|e| *e = 0.0);
            v[0] = 1.0;
            return Self {
                offset,
                v,
                tau: 0.0,
            };
        }
        let beta = -alpha.signum() * alpha.hypot(xnorm);
        let beta = if beta == 0.0 { -xnorm } else { beta };
        let tau = (beta - alpha) / beta;
        let scale = 1.0 / (alpha - beta);
        v[0] = 1.0;
        for e in v[1..].iter_mut() {
            *e *= scale;
        }
        Self { offset, v, tau }
    }

    /// `M ← H M` on rows `offset..`.
    fn apply_left(&self, m: &mut Mat<f64>) {
        if self.tau == 0.0 {
            return;
        }
        for j in 0..m.ncols() {
            let mut s = 0.0;
            for (k, vk) in self.v.iter().enumerate() {
                s += vk * m[(self.offset + k, j)];
            }
            s *= self.tau;
            if s != 0.0 {
                for (k, vk) in self.v.iter().enumerate() {
                    m[(self.offset + k, j)] -= s * vk;
                }
            }
        }
    }

    /// `M ← M H` on columns `offset..`.
    fn apply_right(&self, m: &mut Mat<f64>) {
        if self.tau == 0.0 {
            return;
        }
        let nr = m.nrows();
        let mut w = vec![0.0; nr];
        for (k, vk) in self.v.iter().enumerate() {
            let col = self.offset + k;
            for (i, wi) in w.iter_mut().enumerate() {
                *wi += m[(i, col)] * vk;
            }
        }
        for (k, vk) in self.v.iter().enumerate() {
            let col = self.offset + k;
            let f = self.tau * vk;
            for (i, wi) in w.iter().enumerate() {
                m[(i, col)] -= f * wi;
            }
        }
    }
}

/// Singular values (descending) and the matching left singular vectors of `z` (p×q).
fn thin_svd_sorted(name: &str, z: MatRef<'_, f64>) -> Result<(Vec<f64>, Mat<f64>)> {
    let svd = z.thin_svd().map_err(|e| PhsError::Decomposition {
        what: format!("SVD of {name}"),
        detail: format!("{e:?}"),
    })?;
    let s = svd.S().column_vector();
    let k = s.nrows();
    let mut idx: Vec<usize> = (0..k).collect();
    idx.sort_by(|&i, &j| s[j].total_cmp(&s[i]));
    let sv: Vec<f64> = idx.iter().map(|&i| s[i]).collect();
    let u = svd.U();
    let us = Mat::from_fn(z.nrows(), k, |r, c| u[(r, idx[c])]);
    Ok((sv, us))
}

/// The staircase reduction of `(A, B)`: report and form (see the module docs).
///
/// Errors on shape mismatch (`A` square n×n, `B` n×m) or non-finite entries.
pub fn controllability_staircase(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    opts: &StaircaseOptions,
) -> Result<(ControllabilityReport, StaircaseForm)> {
    let n = check_square("A", a)?;
    let m = check_rows("B", b, n)?;
    check_finite("A", a)?;
    check_finite("B", b)?;
    let rtol = opts.rtol.unwrap_or_else(|| default_staircase_rtol(n, m));
    if !(rtol.is_finite() && rtol >= 0.0) {
        return Err(PhsError::Invalid {
            name: "StaircaseOptions.rtol".into(),
            reason: format!("must be finite and ≥ 0, got {rtol}"),
        });
    }
    let mut at = a.to_owned();
    let mut bt = b.to_owned();
    let d = if opts.balance {
        balance_pair(&mut at, &mut bt)
    } else {
        vec![1.0; n]
    };
    let mut u = Mat::<f64>::identity(n, n);
    let nb = bt.norm_l2();
    let na = at.norm_l2();

    let mut blocks = Vec::new();
    let mut margin = f64::INFINITY;
    let mut largest_rejected = 0.0f64;
    let mut nc = 0usize; // dimension reached
    let mut col0 = 0usize; // first column of the last accepted block
    let mut prev = 0usize; // size of the last accepted block

    if n > 0 && m > 0 && nb > 0.0 {
        // Step 1: rank of B.
        let (sv, u1) = thin_svd_sorted("B", bt.as_ref())?;
        let r = sv.iter().filter(|&&s| s > rtol * nb).count();
        if r < sv.len() {
            largest_rejected = largest_rejected.max(sv[r] / nb);
        }
        if r > 0 {
            margin = margin.min(sv[r - 1] / nb);
            let refl = reflectors_for(0, u1.as_ref(), r);
            for h in &refl {
                h.apply_left(&mut at);
                h.apply_left(&mut bt);
                h.apply_right(&mut at);
                h.apply_right(&mut u);
            }
            for i in r..n {
                for k in 0..m {
                    bt[(i, k)] = 0.0;
                }
            }
            blocks.push(r);
            nc = r;
            prev = r;
        }
        // Later steps: rank of the coupling block A[nc.., col0..nc].
        while nc < n && prev > 0 {
            let z = at.as_ref().submatrix(nc, col0, n - nc, prev).to_owned();
            let (sv, u1) = thin_svd_sorted("coupling block of A", z.as_ref())?;
            let scale = if na > 0.0 { na } else { 1.0 };
            let r = sv.iter().filter(|&&s| s > rtol * scale).count();
            if r < sv.len() {
                largest_rejected = largest_rejected.max(sv[r] / scale);
            }
            if r == 0 {
                break;
            }
            margin = margin.min(sv[r - 1] / scale);
            let refl = reflectors_for(nc, u1.as_ref(), r);
            for h in &refl {
                h.apply_left(&mut at);
                h.apply_right(&mut at);
                h.apply_right(&mut u);
            }
            for i in nc + r..n {
                for j in col0..nc {
                    at[(i, j)] = 0.0;
                }
            }
            blocks.push(r);
            col0 = nc;
            nc += r;
            prev = r;
        }
    }
    // Rows below the controllable part vanish in its columns (rounding removed explicitly).
    for i in nc..n {
        for j in 0..nc {
            at[(i, j)] = 0.0;
        }
    }
    if !margin.is_finite() {
        margin = 0.0;
    }
    let report = ControllabilityReport {
        n,
        dim_controllable: nc,
        blocks,
        margin,
        largest_rejected,
        rtol,
        is_controllable: nc == n,
    };
    Ok((report, StaircaseForm { a: at, b: bt, u, d }))
}

/// Householder reflectors `H₀ … H_{r−1}` (acting on rows `offset..`) such that the first `r`
/// columns of `H₀⋯H_{r−1}` span the first `r` columns of `w` (orthonormal, p×k).
fn reflectors_for(offset: usize, w: MatRef<'_, f64>, r: usize) -> Vec<Reflector> {
    let p = w.nrows();
    let mut work = w.submatrix(0, 0, p, r).to_owned();
    let mut out = Vec::with_capacity(r);
    for k in 0..r.min(p) {
        let x: Vec<f64> = (k..p).map(|i| work[(i, k)]).collect();
        let h = Reflector::new(k, &x);
        // Apply to the remaining columns of the work matrix.
        let mut rest = work.as_ref().submatrix(0, k, p, r - k).to_owned();
        h.apply_left(&mut rest);
        for j in 0..r - k {
            for i in 0..p {
                work[(i, k + j)] = rest[(i, j)];
            }
        }
        out.push(Reflector {
            offset: offset + k,
            v: h.v,
            tau: h.tau,
        });
    }
    out
}

/// Popov–Belevitch–Hautus margin `min_λ σ_min([A − λI, B]) / max(‖A‖_F, ‖B‖_F)` over the
/// eigenvalues `λ` of `A` (zero iff an eigenvalue is uncontrollable, up to rounding).
///
/// `O(n⁴)`: one complex SVD of an `n × (n+m)` matrix per eigenvalue. A cross-check for small
/// `n` (≲ 60); use [`controllability`] otherwise.
pub fn pbh_margin(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Result<f64> {
    let n = check_square("A", a)?;
    check_shape("B", b, n, b.ncols())?;
    check_finite("B", b)?;
    let m = b.ncols();
    let scale = a.norm_l2().max(b.norm_l2()).max(f64::MIN_POSITIVE);
    let ev = eigenvalues("A", a)?;
    let mut best = f64::INFINITY;
    for &(re, im) in &ev {
        if im < 0.0 {
            continue; // the conjugate gives the same σ_min
        }
        let mat = Mat::<c64>::from_fn(n, n + m, |i, j| {
            if j < n {
                let mut v = c64::new(a[(i, j)], 0.0);
                if i == j {
                    v -= c64::new(re, im);
                }
                v
            } else {
                c64::new(b[(i, j - n)], 0.0)
            }
        });
        let s = mat.singular_values().map_err(|e| PhsError::Decomposition {
            what: "SVD of [A − λI, B]".into(),
            detail: format!("{e:?}"),
        })?;
        let smin = s.iter().cloned().fold(f64::INFINITY, f64::min);
        best = best.min(smin);
    }
    Ok(if n == 0 { f64::INFINITY } else { best / scale })
}

/// Turns a report into an error naming the pair and what failed.
pub(crate) fn require(report: &ControllabilityReport, what: &str, property: &str) -> Result<()> {
    if report.is_controllable {
        return Ok(());
    }
    let sub = if property == "observable" {
        "observable"
    } else {
        "controllable"
    };
    Err(PhsError::Uncontrollable {
        what: what.into(),
        property: property.into(),
        detail: format!(
            "the {sub} subspace has dimension {} of n = {} (staircase blocks {:?}); the largest \
             coupling singular value declared zero is {:.3e} (relative), below the tolerance \
             {:.3e}",
            report.dim_controllable, report.n, report.blocks, report.largest_rejected, report.rtol
        ),
    })
}
