//! Multi-input eigenvalue assignment by robust eigenvector selection (Kautsky, Nichols,
//! Van Dooren 1985, "method 0", extended to conjugate pairs by an exact rank-two update), the
//! request of a pole-placement observer ([`PlaceParams`]) and what its certificate records
//! ([`PoleCheck`]). The observer itself (Section III, step ii) is
//! [`crate::observer::observer_place`], its certificate
//! [`crate::certificate::certify_observer_place`]; this module depends on neither (only on
//! phs-core and the LAPACK wrappers), so that [`crate::error`] and [`crate::certificate`] can
//! name its types.
//!
//! ## The problem
//! Given `A` (n×n), `B` (n×m, rank m) and a self-conjugate list `λ₁ … λₙ`, find a real `K`
//! (m×n) with `eig(A − BK) = {λⱼ}`. For m > 1 the gain is not unique; KNV choose the one
//! whose closed-loop eigenvector matrix is best conditioned, which makes the assigned
//! eigenvalues insensitive to perturbations of `A − BK` (Bauer–Fike: an error `E` moves them
//! by at most `κ₂(V)‖E‖₂`).
//!
//! ## Eigenvector subspaces
//! With the orthogonal split `B = U₀Z` (`U₀` n×m, `Z` m×m invertible, `U = [U₀ U₁]`
//! orthogonal), `(A − BK)x = λx` for some `K` iff `U₁ᵀ(A − λI)x = 0`: the admissible
//! eigenvectors of `λ` form `𝒮(λ) = ker U₁ᵀ(A − λI)`, of dimension exactly m unless `λ` is an
//! uncontrollable eigenvalue of `(A, B)` (then `U₁ᵀ(A − λI)` loses rank: `wᴴ[A − λI, B] = 0`
//! for `w = U₁v`). A pole can therefore be repeated at most m times (its eigenvectors all lie
//! in the m-dimensional `𝒮(λ)`), and an uncontrollable mode cannot be moved at all. Both are
//! errors ([`PlacementError`]).
//!
//! ## Real form and the gain
//! For a conjugate pair `λ = σ + iω` with eigenvector `x = p + iq` the real columns `(p, q)`
//! satisfy `(A − BK)[p q] = [p q][[σ, ω], [−ω, σ]]`. With `X` the real n×n matrix of these
//! columns (one column per real pole) and `Λ` the matching real block diagonal,
//! `M = XΛX⁻¹` is real, `U₁ᵀ(A − M) = 0` by construction, and `K = Z⁻¹U₀ᵀ(A − M)`.
//!
//! ## Robust choice (KNV method 0)
//! Maximise `|det X|` over unit columns in their subspaces, one slot at a time with the others
//! fixed (`|det X|` is a proxy for `1/κ(X)`: by Hadamard `|det X| ≤ 1`, with equality iff the
//! columns are orthonormal). With `Y = X⁻¹` and `yⱼ` its rows, replacing columns by new ones
//! multiplies `det X` by the minor of `Y·[new columns]` at the replaced indices:
//! * a real pole, column `j`, `x = Sc` with `S` a real orthonormal basis of `𝒮(λ)`: the ratio
//!   is `yⱼᵀSc`, maximised over `‖c‖ = 1` by `c ∝ Sᵀyⱼ` (KNV's projection step);
//! * a pair in columns `(i, j)`, `z = p + iq = Sc` with `S` a complex orthonormal basis: the
//!   ratio is `(aᵀp)(bᵀq) − (aᵀq)(bᵀp) = Im(conj(aᵀz)·bᵀz) = cᴴ(SᴴHS)c` with `a = yᵢ`,
//!   `b = yⱼ` and the Hermitian `H = (abᵀ − baᵀ)/(2i)`; it is maximised over `‖c‖ = 1` by the
//!   eigenvector of `SᴴHS` with the eigenvalue of largest modulus (this is exact, where KNV's
//!   original method treats complex poles only approximately).
//!
//! Every step cannot decrease `|det X|`, so the sweeps converge; they stop when a sweep raises
//! `log|det X|` by less than `rtol` (default `1e-3`, as `scipy.signal.place_poles`) or after
//! `max_iter` sweeps. `Y` is refreshed by a rank-one / rank-two Woodbury update after each step
//! (`O(n²)`), and recomputed by LU at the start of each sweep. The start is a fixed
//! pseudo-random vector in each subspace (a splitmix64 sequence hand-written here so that the
//! result is deterministic without a random-number dependency in the library).
//!
//! The reported conditioning is `κ₂(V)` of the complex eigenvector matrix with unit columns,
//! the quantity of the Bauer–Fike bound.

use faer::{c64, Mat, MatRef, Side};
use phs_core::dense::{check_finite, check_shape, check_square, matmul, singular_values};
use serde::{Deserialize, Serialize};

/// Why a pole assignment was not computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlacementError {
    /// The number of requested poles differs from the state dimension.
    #[error("{got} poles requested for a system of order n = {n}")]
    WrongCount {
        /// Poles given.
        got: usize,
        /// State dimension.
        n: usize,
    },
    /// A requested pole is not finite.
    #[error("pole {index} = {re} + {im}i is not finite")]
    NotFinite {
        /// Position in the list (0-based).
        index: usize,
        /// Real part.
        re: f64,
        /// Imaginary part.
        im: f64,
    },
    /// A complex pole appears more often than its conjugate.
    #[error(
        "pole {re} + {im}i appears {count} time(s) but its conjugate {re} − {im}i appears \
         {conj_count} time(s): complex poles must come in conjugate pairs (write both [re, im] \
         and [re, −im])"
    )]
    MissingConjugate {
        /// Real part.
        re: f64,
        /// Imaginary part (> 0).
        im: f64,
        /// Multiplicity of `re + i·im`.
        count: usize,
        /// Multiplicity of `re − i·im`.
        conj_count: usize,
    },
    /// A pole is repeated more often than the input count allows.
    #[error(
        "pole {re} + {im}i is requested {count} times but at most m = {m} (the number of \
         inputs; for an observer, of outputs) independent eigenvectors exist for one eigenvalue"
    )]
    TooManyRepeats {
        /// Real part.
        re: f64,
        /// Imaginary part.
        im: f64,
        /// Multiplicity requested.
        count: usize,
        /// Input count.
        m: usize,
    },
    /// The requested pole is not in the open left half plane (observer only).
    #[error("pole {re} + {im}i is not stable: an observer needs Re λ < 0")]
    NotStable {
        /// Real part.
        re: f64,
        /// Imaginary part.
        im: f64,
    },
    /// `B` has not full column rank.
    #[error("B (n×m = {n}×{m}) has numerical rank {rank} < m (σ_min/σ_max = {ratio:.3e})")]
    RankDeficientB {
        /// Rows.
        n: usize,
        /// Columns.
        m: usize,
        /// Numerical rank.
        rank: usize,
        /// Smallest over largest singular value.
        ratio: f64,
    },
    /// The pair `(A, B)` has modes that no gain moves.
    #[error(
        "{pair} is not controllable: controllable subspace of dimension {dim} of n = {n}; the \
         modes {modes} cannot be moved by any gain (largest coupling declared zero: \
         {rejected:.3e}, relative)"
    )]
    Uncontrollable {
        /// Which pair (e.g. `"(A_Dᵀ, Cᵀ)"`).
        pair: String,
        /// Dimension of the controllable subspace.
        dim: usize,
        /// State dimension.
        n: usize,
        /// The uncontrollable eigenvalues, formatted.
        modes: String,
        /// Largest coupling singular value declared zero by the staircase.
        rejected: f64,
    },
    /// A requested pole is (numerically) an uncontrollable eigenvalue.
    #[error(
        "pole {re} + {im}i: U₁ᵀ(A − λI) has rank {rank} < n − m = {expected} \
         (σ_min/σ_max = {ratio:.3e}): λ is an uncontrollable eigenvalue of the pair"
    )]
    DegenerateSubspace {
        /// Real part.
        re: f64,
        /// Imaginary part.
        im: f64,
        /// Rank found.
        rank: usize,
        /// Rank needed.
        expected: usize,
        /// Conditioning of `U₁ᵀ(A − λI)`.
        ratio: f64,
    },
    /// The eigenvector matrix became singular (should not happen for a valid request).
    #[error("the eigenvector matrix is numerically singular (σ_min/σ_max = {ratio:.3e})")]
    SingularEigenvectors {
        /// Smallest over largest singular value.
        ratio: f64,
    },
    /// A matrix computation failed.
    #[error("{0}")]
    Model(#[from] phs_core::PhsError),
}

/// Iteration controls of [`place_poles`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlaceOptions {
    /// Maximum number of sweeps (default 30).
    pub max_iter: usize,
    /// Stop when a sweep raises `log|det X|` by less than this (default `1e-3`).
    pub rtol: f64,
}

impl Default for PlaceOptions {
    fn default() -> Self {
        Self {
            max_iter: 30,
            rtol: 1e-3,
        }
    }
}

/// Result of [`place_poles`].
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// The gain `K` (m×n): `eig(A − BK)` = the requested poles.
    pub k: Mat<f64>,
    /// `κ₂` of the complex eigenvector matrix with unit columns.
    pub eigenvector_condition: f64,
    /// Sweeps made.
    pub iterations: usize,
    /// Whether the `rtol` test stopped the sweeps (`false`: `max_iter` reached).
    pub converged: bool,
}

/// One slot of `X`: a real pole (one column) or a conjugate pair (two columns `(p, q)`).
enum Slot {
    Real {
        col: usize,
        re: f64,
        basis: Mat<f64>,
    },
    Pair {
        col: usize,
        re: f64,
        im: f64,
        basis: Mat<c64>,
    },
}

/// Relative tolerance for "the same pole" when counting multiplicities and conjugates.
const SAME_POLE_RTOL: f64 = 1e-12;

fn same(a: (f64, f64), b: (f64, f64)) -> bool {
    let scale = a.0.hypot(a.1).max(b.0.hypot(b.1)).max(f64::MIN_POSITIVE);
    (a.0 - b.0).hypot(a.1 - b.1) <= SAME_POLE_RTOL * scale
}

/// A distinct pole `(re, im)` and how often it is requested.
pub type PoleMultiplicity = ((f64, f64), usize);

/// Checks the pole list: finite, count n, closed under conjugation, multiplicity ≤ m; returns
/// the distinct poles with `Im ≥ 0` and their multiplicities.
pub fn check_poles(
    poles: &[(f64, f64)],
    n: usize,
    m: usize,
) -> Result<Vec<PoleMultiplicity>, PlacementError> {
    if poles.len() != n {
        return Err(PlacementError::WrongCount {
            got: poles.len(),
            n,
        });
    }
    for (index, &(re, im)) in poles.iter().enumerate() {
        if !(re.is_finite() && im.is_finite()) {
            return Err(PlacementError::NotFinite { index, re, im });
        }
    }
    let mut distinct: Vec<((f64, f64), usize)> = Vec::new();
    for &p in poles {
        let key = if p.1.abs() <= SAME_POLE_RTOL * p.0.abs() {
            (p.0, 0.0)
        } else {
            p
        };
        match distinct.iter_mut().find(|(q, _)| same(*q, key)) {
            Some((_, c)) => *c += 1,
            None => distinct.push((key, 1)),
        }
    }
    for &((re, im), count) in &distinct {
        if im > 0.0 {
            let conj_count = distinct
                .iter()
                .find(|(q, _)| same(*q, (re, -im)))
                .map_or(0, |d| d.1);
            if conj_count != count {
                return Err(PlacementError::MissingConjugate {
                    re,
                    im,
                    count,
                    conj_count,
                });
            }
        } else if im < 0.0 && !distinct.iter().any(|(q, _)| same(*q, (re, -im))) {
            return Err(PlacementError::MissingConjugate {
                re,
                im: -im,
                count: 0,
                conj_count: count,
            });
        }
        if count > m {
            return Err(PlacementError::TooManyRepeats { re, im, count, m });
        }
    }
    distinct.retain(|((_, im), _)| *im >= 0.0);
    Ok(distinct)
}

/// Errors when `(a, b)` has uncontrollable modes (orthogonal staircase of phs-core), naming
/// the modes.
pub fn require_controllable(
    pair: &str,
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
) -> Result<(), PlacementError> {
    let (rep, form) = phs_core::analysis::controllability_staircase(
        a,
        b,
        &phs_core::analysis::StaircaseOptions::default(),
    )?;
    if rep.is_controllable {
        return Ok(());
    }
    let (r, n) = (rep.dim_controllable, rep.n);
    let tail = Mat::from_fn(n - r, n - r, |i, j| form.a[(r + i, r + j)]);
    let ev = crate::lyapunov::lapack_util::eigenvalues(tail.as_ref(), "uncontrollable block")?;
    let modes = ev
        .iter()
        .map(|&(re, im)| format_pole(re, im))
        .collect::<Vec<_>>()
        .join(", ");
    Err(PlacementError::Uncontrollable {
        pair: pair.into(),
        dim: r,
        n,
        modes,
        rejected: rep.largest_rejected,
    })
}

/// `re`, or `re ± |im|i`.
pub fn format_pole(re: f64, im: f64) -> String {
    if im == 0.0 {
        format!("{re:.6e}")
    } else {
        format!(
            "{re:.6e} {} {:.6e}i",
            if im < 0.0 { "−" } else { "+" },
            im.abs()
        )
    }
}

/// `B = U₀Z` with `U = [U₀ U₁]` orthogonal.
struct InputSplit {
    u0: Mat<f64>,
    u1: Mat<f64>,
    /// `Z⁻¹`.
    zinv: Mat<f64>,
}

/// [`InputSplit`] from the SVD `B = UΣWᵀ`: `Z = ΣWᵀ`, `Z⁻¹ = WΣ⁻¹`.
fn split_input(b: MatRef<'_, f64>) -> Result<InputSplit, PlacementError> {
    let (n, m) = (b.nrows(), b.ncols());
    let svd = b.svd().map_err(|e| phs_core::PhsError::Decomposition {
        what: "SVD of B".into(),
        detail: format!("{e:?}"),
    })?;
    let s: Vec<f64> = (0..m).map(|i| svd.S()[i]).collect();
    let smax = s.iter().cloned().fold(0.0, f64::max);
    let smin = s.iter().cloned().fold(f64::INFINITY, f64::min);
    let rank = s.iter().filter(|&&v| v > 1e-12 * smax).count();
    if rank < m || smax == 0.0 {
        return Err(PlacementError::RankDeficientB {
            n,
            m,
            rank,
            ratio: if smax > 0.0 { smin / smax } else { 0.0 },
        });
    }
    let u = svd.U();
    let w = svd.V();
    let u0 = Mat::from_fn(n, m, |i, j| u[(i, j)]);
    let u1 = Mat::from_fn(n, n - m, |i, j| u[(i, m + j)]);
    let zinv = Mat::from_fn(m, m, |i, j| w[(i, j)] / s[j]);
    Ok(InputSplit { u0, u1, zinv })
}

/// Orthonormal basis (n×m) of `ker U₁ᵀ(A − λI)` for a real `λ`.
fn real_subspace(
    u1ta: &Mat<f64>,
    u1: &Mat<f64>,
    re: f64,
    m: usize,
) -> Result<Mat<f64>, PlacementError> {
    let (k, n) = (u1ta.nrows(), u1ta.ncols());
    if k == 0 {
        return Ok(Mat::identity(n, n));
    }
    let nmat = Mat::from_fn(k, n, |i, j| u1ta[(i, j)] - re * u1[(j, i)]);
    let svd = nmat.svd().map_err(|e| phs_core::PhsError::Decomposition {
        what: "SVD of U₁ᵀ(A − λI)".into(),
        detail: format!("{e:?}"),
    })?;
    let s: Vec<f64> = (0..k).map(|i| svd.S()[i]).collect();
    check_subspace_rank(&s, re, 0.0, k)?;
    let v = svd.V();
    Ok(Mat::from_fn(n, m, |i, j| v[(i, k + j)]))
}

/// Orthonormal basis (n×m, complex) of `ker U₁ᵀ(A − λI)` for `λ = re + i·im`.
fn complex_subspace(
    u1ta: &Mat<f64>,
    u1: &Mat<f64>,
    re: f64,
    im: f64,
    m: usize,
) -> Result<Mat<c64>, PlacementError> {
    let (k, n) = (u1ta.nrows(), u1ta.ncols());
    if k == 0 {
        return Ok(Mat::from_fn(n, n, |i, j| {
            c64::new(if i == j { 1.0 } else { 0.0 }, 0.0)
        }));
    }
    let nmat = Mat::from_fn(k, n, |i, j| {
        c64::new(u1ta[(i, j)] - re * u1[(j, i)], -im * u1[(j, i)])
    });
    let svd = nmat.svd().map_err(|e| phs_core::PhsError::Decomposition {
        what: "SVD of U₁ᵀ(A − λI)".into(),
        detail: format!("{e:?}"),
    })?;
    let s: Vec<f64> = (0..k).map(|i| svd.S()[i].re).collect();
    check_subspace_rank(&s, re, im, k)?;
    let v = svd.V();
    Ok(Mat::from_fn(n, m, |i, j| v[(i, k + j)]))
}

/// Singular values of `U₁ᵀ(A − λI)` (descending, as faer returns them): full rank `k` needed.
fn check_subspace_rank(s: &[f64], re: f64, im: f64, k: usize) -> Result<(), PlacementError> {
    let smax = s.iter().cloned().fold(0.0, f64::max);
    let smin = s.iter().cloned().fold(f64::INFINITY, f64::min);
    let rank = s.iter().filter(|&&v| v > 1e-12 * smax).count();
    if rank < k || smax == 0.0 {
        return Err(PlacementError::DegenerateSubspace {
            re,
            im,
            rank,
            expected: k,
            ratio: if smax > 0.0 { smin / smax } else { 0.0 },
        });
    }
    Ok(())
}

/// The subspaces of every slot, in the column order of `X`.
fn build_slots(
    a: MatRef<'_, f64>,
    u1: &Mat<f64>,
    distinct: &[((f64, f64), usize)],
    m: usize,
) -> Result<Vec<(Slot, usize)>, PlacementError> {
    let u1ta = matmul(u1.transpose(), a);
    let mut slots = Vec::new();
    let mut col = 0;
    for &((re, im), count) in distinct {
        if im == 0.0 {
            let basis = real_subspace(&u1ta, u1, re, m)?;
            for r in 0..count {
                slots.push((
                    Slot::Real {
                        col,
                        re,
                        basis: basis.clone(),
                    },
                    r,
                ));
                col += 1;
            }
        } else {
            let basis = complex_subspace(&u1ta, u1, re, im, m)?;
            for r in 0..count {
                slots.push((
                    Slot::Pair {
                        col,
                        re,
                        im,
                        basis: basis.clone(),
                    },
                    r,
                ));
                col += 2;
            }
        }
    }
    Ok(slots)
}

/// Initial `X`: a fixed pseudo-random unit vector in each subspace.
fn initial_x(slots: &[(Slot, usize)], n: usize) -> Mat<f64> {
    let mut rng = phs_core::dense::SplitMix(0x05EE_D0F1_C0DE);
    let mut x = Mat::<f64>::zeros(n, n);
    for (slot, _) in slots {
        match slot {
            Slot::Real { col, basis, .. } => {
                let c: Vec<f64> = (0..basis.ncols()).map(|_| rng.next()).collect();
                let v = Mat::from_fn(n, 1, |i, _| {
                    (0..c.len()).map(|k| basis[(i, k)] * c[k]).sum::<f64>()
                });
                set_real_col(&mut x, *col, &v);
            }
            Slot::Pair { col, basis, .. } => {
                let c: Vec<c64> = (0..basis.ncols())
                    .map(|_| c64::new(rng.next(), rng.next()))
                    .collect();
                set_pair_cols(&mut x, *col, &combine(basis, &c));
            }
        }
    }
    x
}

fn combine(basis: &Mat<c64>, c: &[c64]) -> Vec<c64> {
    (0..basis.nrows())
        .map(|i| (0..c.len()).fold(c64::new(0.0, 0.0), |s, k| s + basis[(i, k)] * c[k]))
        .collect()
}

fn set_real_col(x: &mut Mat<f64>, col: usize, v: &Mat<f64>) {
    let nrm = v.norm_l2();
    for i in 0..x.nrows() {
        x[(i, col)] = v[(i, 0)] / nrm;
    }
}

fn set_pair_cols(x: &mut Mat<f64>, col: usize, z: &[c64]) {
    let nrm = z
        .iter()
        .map(|v| v.re * v.re + v.im * v.im)
        .sum::<f64>()
        .sqrt();
    for (i, v) in z.iter().enumerate() {
        x[(i, col)] = v.re / nrm;
        x[(i, col + 1)] = v.im / nrm;
    }
}

/// `log|det X|` and `σ_min/σ_max` of `X`.
fn log_det(x: &Mat<f64>) -> Result<(f64, f64), PlacementError> {
    let s = singular_values("X", x.as_ref())?;
    let ratio = s[s.len() - 1] / s[0];
    Ok((s.iter().map(|v| v.ln()).sum(), ratio))
}

/// The KNV step of one slot: new columns maximizing `|det X|` with the others fixed.
fn best_columns(slot: &Slot, y: &Mat<f64>) -> Result<(usize, Vec<Vec<f64>>), PlacementError> {
    let n = y.nrows();
    match slot {
        Slot::Real { col, basis, .. } => {
            // c ∝ Sᵀyⱼ.
            let c: Vec<f64> = (0..basis.ncols())
                .map(|k| (0..n).map(|i| basis[(i, k)] * y[(*col, i)]).sum())
                .collect();
            let mut v: Vec<f64> = (0..n)
                .map(|i| (0..c.len()).map(|k| basis[(i, k)] * c[k]).sum())
                .collect();
            let nrm = v.iter().map(|t| t * t).sum::<f64>().sqrt();
            if !(nrm > 0.0) {
                // yⱼ ⟂ 𝒮(λ): every choice gives det 0 ratio; keep the current column.
                return Ok((*col, vec![]));
            }
            v.iter_mut().for_each(|t| *t /= nrm);
            Ok((*col, vec![v]))
        }
        Slot::Pair { col, basis, .. } => {
            let mdim = basis.ncols();
            // Sᴴa, Sᴴb with a = yᵢ, b = yⱼ (real).
            let proj = |row: usize| -> Vec<c64> {
                (0..mdim)
                    .map(|k| {
                        (0..n).fold(c64::new(0.0, 0.0), |s, i| {
                            s + basis[(i, k)].conj() * y[(row, i)]
                        })
                    })
                    .collect()
            };
            let (sa, sb) = (proj(*col), proj(col + 1));
            // SᴴHS = (sa·sbᴴ − sb·saᴴ)/(2i).
            let h = Mat::from_fn(mdim, mdim, |r, s| {
                let d = sa[r] * sb[s].conj() - sb[r] * sa[s].conj();
                d * c64::new(0.0, -0.5)
            });
            let evd = h.self_adjoint_eigen(Side::Lower).map_err(|e| {
                phs_core::PhsError::Decomposition {
                    what: "eigenvectors of SᴴHS".into(),
                    detail: format!("{e:?}"),
                }
            })?;
            let ev: Vec<f64> = (0..mdim).map(|k| evd.S()[k].re).collect();
            let best = (0..mdim)
                .max_by(|&i, &j| ev[i].abs().total_cmp(&ev[j].abs()))
                .unwrap_or(0);
            if !(ev[best].abs() > 0.0) {
                return Ok((*col, vec![]));
            }
            let c: Vec<c64> = (0..mdim).map(|k| evd.U()[(k, best)]).collect();
            let z = combine(basis, &c);
            let nrm = z
                .iter()
                .map(|v| v.re * v.re + v.im * v.im)
                .sum::<f64>()
                .sqrt();
            let p = z.iter().map(|v| v.re / nrm).collect();
            let q = z.iter().map(|v| v.im / nrm).collect();
            Ok((*col, vec![p, q]))
        }
    }
}

/// Replaces `cols.len()` columns of `X` starting at `col` and updates `Y = X⁻¹` by Woodbury:
/// `Y' = Y − (Y D) G⁻¹ (EᵀY)` with `D` the column changes and `G = EᵀY[new columns]`.
fn replace_columns(
    x: &mut Mat<f64>,
    y: &mut Mat<f64>,
    col: usize,
    cols: &[Vec<f64>],
) -> Result<(), PlacementError> {
    let n = x.nrows();
    let k = cols.len();
    if k == 0 {
        return Ok(());
    }
    let d = Mat::from_fn(n, k, |i, j| cols[j][i] - x[(i, col + j)]);
    let newc = Mat::from_fn(n, k, |i, j| cols[j][i]);
    let yd = matmul(y.as_ref(), d.as_ref());
    let ety = Mat::from_fn(k, n, |r, j| y[(col + r, j)]);
    let g = matmul(ety.as_ref(), newc.as_ref());
    let ginv_ety = phs_core::dense::solve("EᵀY[new columns]", g.as_ref(), ety.as_ref())?;
    *y -= matmul(yd.as_ref(), ginv_ety.as_ref());
    for (j, c) in cols.iter().enumerate() {
        for i in 0..n {
            x[(i, col + j)] = c[i];
        }
    }
    Ok(())
}

/// `M = XΛX⁻¹` with `Λ` the real block diagonal of the slots.
fn closed_loop_from(x: &Mat<f64>, slots: &[(Slot, usize)]) -> Result<Mat<f64>, PlacementError> {
    let n = x.nrows();
    let mut lam = Mat::<f64>::zeros(n, n);
    for (slot, _) in slots {
        match slot {
            Slot::Real { col, re, .. } => lam[(*col, *col)] = *re,
            Slot::Pair { col, re, im, .. } => {
                lam[(*col, *col)] = *re;
                lam[(*col + 1, *col + 1)] = *re;
                lam[(*col, *col + 1)] = *im;
                lam[(*col + 1, *col)] = -*im;
            }
        }
    }
    let xl = matmul(x.as_ref(), lam.as_ref());
    // M = (X Λ) X⁻¹ ⟺ Mᵀ = X⁻ᵀ(XΛ)ᵀ: one LU solve.
    let xt = x.transpose().to_owned();
    let mt = phs_core::dense::solve("Xᵀ", xt.as_ref(), xl.transpose())?;
    Ok(mt.transpose().to_owned())
}

/// `κ₂` of the complex eigenvector matrix (columns `p ± iq`, unit norm).
fn eigenvector_condition(x: &Mat<f64>, slots: &[(Slot, usize)]) -> Result<f64, PlacementError> {
    let n = x.nrows();
    let mut v = Mat::<c64>::zeros(n, n);
    for (slot, _) in slots {
        match slot {
            Slot::Real { col, .. } => {
                for i in 0..n {
                    v[(i, *col)] = c64::new(x[(i, *col)], 0.0);
                }
            }
            Slot::Pair { col, .. } => {
                // ‖p + iq‖ = 1 by construction.
                for i in 0..n {
                    v[(i, *col)] = c64::new(x[(i, *col)], x[(i, col + 1)]);
                    v[(i, col + 1)] = c64::new(x[(i, *col)], -x[(i, col + 1)]);
                }
            }
        }
    }
    let s = v
        .singular_values()
        .map_err(|e| phs_core::PhsError::Decomposition {
            what: "singular values of the eigenvector matrix".into(),
            detail: format!("{e:?}"),
        })?;
    let smax = s.iter().cloned().fold(0.0, f64::max);
    let smin = s.iter().cloned().fold(f64::INFINITY, f64::min);
    Ok(smax / smin)
}

/// Real `K` with `eig(A − BK)` = `poles` (`(re, im)`, self-conjugate, `n` of them, each
/// repeated at most `m` times), eigenvectors chosen by KNV method 0 (see the module docs).
pub fn place_poles(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    poles: &[(f64, f64)],
    opts: &PlaceOptions,
) -> Result<Placement, PlacementError> {
    let n = check_square("A", a)?;
    check_shape("B", b, n, b.ncols())?;
    check_finite("A", a)?;
    check_finite("B", b)?;
    let m = b.ncols();
    let distinct = check_poles(poles, n, m)?;
    let InputSplit { u0, u1, zinv } = split_input(b)?;
    let slots = build_slots(a, &u1, &distinct, m)?;
    let mut x = initial_x(&slots, n);
    let (mut ld, ratio) = log_det(&x)?;
    if !(ratio > 1e-14) {
        return Err(PlacementError::SingularEigenvectors { ratio });
    }
    let mut iterations = 0;
    let mut converged = false;
    while iterations < opts.max_iter {
        iterations += 1;
        let mut y = phs_core::dense::inverse("X", x.as_ref())?;
        for (slot, _) in &slots {
            let (col, cols) = best_columns(slot, &y)?;
            replace_columns(&mut x, &mut y, col, &cols)?;
        }
        let (ld_new, ratio) = log_det(&x)?;
        if !(ratio > 1e-14) {
            return Err(PlacementError::SingularEigenvectors { ratio });
        }
        let gain = ld_new - ld;
        ld = ld_new;
        if gain < opts.rtol {
            converged = true;
            break;
        }
    }
    let mmat = closed_loop_from(&x, &slots)?;
    // BK = A − M ⟹ K = Z⁻¹U₀ᵀ(A − M).
    let k = phs_core::dense::matmul3(
        zinv.as_ref(),
        u0.transpose(),
        (a.to_owned() - mmat).as_ref(),
    );
    Ok(Placement {
        k,
        eigenvector_condition: eigenvector_condition(&x, &slots)?,
        iterations,
        converged,
    })
}

/// A pole-placement observer request: `eig(A_D − LC)` = `poles`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlaceParams {
    /// Requested poles `(re, im)`; complex ones with their conjugates, each in `Re < 0`.
    pub poles: Vec<(f64, f64)>,
    /// Iteration controls.
    #[serde(default)]
    pub options: PlaceOptions,
    /// Largest accepted `|λ_achieved − λ_requested| / |λ_requested|` (default `1e-6`).
    #[serde(default = "default_pole_tol")]
    pub pole_tol: f64,
}

fn default_pole_tol() -> f64 {
    1e-6
}

impl PlaceParams {
    /// Default options and tolerance.
    pub fn new(poles: Vec<(f64, f64)>) -> Self {
        Self {
            poles,
            options: PlaceOptions::default(),
            pole_tol: default_pole_tol(),
        }
    }
}

/// What the certificate of a pole-placement observer records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoleCheck {
    /// Requested poles `[re, im]`, in the order given.
    pub requested: Vec<[f64; 2]>,
    /// The eigenvalues of `A_D − LC` (LAPACK `dgeev`), matched to `requested` (same order).
    pub achieved: Vec<[f64; 2]>,
    /// `|achieved − requested|` per pole.
    pub distance: Vec<f64>,
    /// `max |achieved − requested| / |requested|`.
    pub max_relative_distance: f64,
    /// The tolerance on `max_relative_distance`.
    pub tolerance: f64,
    /// `κ₂` of the unit-column eigenvector matrix of the placement.
    pub eigenvector_condition: f64,
    /// KNV sweeps.
    pub iterations: usize,
    /// Whether the sweeps met `rtol` (else `max_iter` stopped them).
    pub converged: bool,
}

/// Matches `achieved` to `requested` greedily: each requested pole, in order, takes the nearest
/// achieved eigenvalue not yet taken. Returns the achieved values in the requested order.
pub fn match_poles(requested: &[(f64, f64)], achieved: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut used = vec![false; achieved.len()];
    requested
        .iter()
        .map(|&(re, im)| {
            let best = (0..achieved.len()).filter(|&i| !used[i]).min_by(|&i, &j| {
                let di = (achieved[i].0 - re).hypot(achieved[i].1 - im);
                let dj = (achieved[j].0 - re).hypot(achieved[j].1 - im);
                di.total_cmp(&dj)
            });
            match best {
                Some(i) => {
                    used[i] = true;
                    achieved[i]
                }
                None => (f64::NAN, f64::NAN),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pole_list_errors() {
        assert!(matches!(
            check_poles(&[(-1.0, 0.0)], 2, 1),
            Err(PlacementError::WrongCount { got: 1, n: 2 })
        ));
        assert!(matches!(
            check_poles(&[(-1.0, 1.0), (-2.0, 0.0)], 2, 1),
            Err(PlacementError::MissingConjugate { .. })
        ));
        assert!(matches!(
            check_poles(&[(-1.0, 0.0), (-1.0, 0.0), (-1.0, 0.0)], 3, 2),
            Err(PlacementError::TooManyRepeats { count: 3, m: 2, .. })
        ));
        assert!(matches!(
            check_poles(&[(f64::NAN, 0.0)], 1, 1),
            Err(PlacementError::NotFinite { index: 0, .. })
        ));
        let ok = check_poles(&[(-1.0, 2.0), (-1.0, -2.0), (-3.0, 0.0)], 3, 1).unwrap();
        assert_eq!(ok, vec![((-1.0, 2.0), 1), ((-3.0, 0.0), 1)]);
    }

    #[test]
    fn matching_is_nearest_first() {
        let got = match_poles(&[(-1.0, 0.0), (-2.0, 0.0)], &[(-2.1, 0.0), (-0.9, 0.0)]);
        assert_eq!(got, vec![(-0.9, 0.0), (-2.1, 0.0)]);
    }
}
