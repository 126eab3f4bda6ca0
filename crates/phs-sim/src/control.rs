//! The controller side of the loop: the observer (eq. (3)) and the plant-input law
//! (eq. (4), Proposition 2).
//!
//! The observer is written in the general form
//!
//! ```text
//! x̂̇ = F x̂ + G_u u + G_y y,
//! ```
//!
//! which for the damped Luenberger observer of eq. (3) on a design model `(A, B, C)` is
//! `F = A_D − LC`, `A_D = A − B D_c C`, `G_u = B`, `G_y = L + B D_c`. The plant input is
//!
//! ```text
//! u = r − K x̂ − D y                                      (eq. (4))
//! ```
//!
//! with `(K, D) = (B_cᵀQ_c, D_c)` for the OBSF law and `(0, D_c)` for the feedthrough-only law
//! `u = r − D_c y` (the observer still runs, driven by the true `u` and `y`). Substituting the
//! OBSF law into the observer gives `x̂̇ = (J_c − R_c)Q_c x̂ + B_c y + B r`, i.e. the PH controller
//! of eq. (11) interconnected by `u = r − y_c`, `u_c = y` (eq. (10)) — Proposition 2.

use faer::{Mat, MatRef};
use phs_core::dense::matmul;
use phs_core::{LinearPhs, PhController};

use crate::error::{invalid, Result};

/// A linear observer `x̂̇ = F x̂ + G_u u + G_y y` (dense; the controller is designed on a small
/// model), with an optional energy matrix `Q_c` for recording `H_c = ½ x̂ᵀQ_c x̂`.
#[derive(Debug, Clone, PartialEq)]
pub struct Observer {
    pub(crate) f: Mat<f64>,
    pub(crate) g_u: Mat<f64>,
    pub(crate) g_y: Mat<f64>,
    pub(crate) energy: Option<Mat<f64>>,
}

fn check_finite(name: &str, m: MatRef<'_, f64>) -> Result<()> {
    phs_core::dense::check_finite(name, m).map_err(|e| invalid(name, e.to_string()))
}

fn check_shape(name: &str, m: MatRef<'_, f64>, r: usize, c: usize) -> Result<()> {
    if m.nrows() != r || m.ncols() != c {
        return Err(invalid(
            name,
            format!("shape {}×{}, expected {r}×{c}", m.nrows(), m.ncols()),
        ));
    }
    check_finite(name, m)
}

impl Observer {
    /// General form from its matrices: `F` (n_c×n_c), `G_u`, `G_y` (n_c×m).
    pub fn from_matrices(f: Mat<f64>, g_u: Mat<f64>, g_y: Mat<f64>) -> Result<Self> {
        let nc = f.nrows();
        check_shape("observer.F", f.as_ref(), nc, nc)?;
        let m = g_u.ncols();
        if m == 0 {
            return Err(invalid("observer.G_u", "has no columns (m = 0)"));
        }
        check_shape("observer.G_u", g_u.as_ref(), nc, m)?;
        check_shape("observer.G_y", g_y.as_ref(), nc, m)?;
        Ok(Self {
            f,
            g_u,
            g_y,
            energy: None,
        })
    }

    /// No observer (`n_c = 0`) for a plant with `m` ports: open loop or pure output feedback.
    pub fn none(m: usize) -> Self {
        Self {
            f: Mat::zeros(0, 0),
            g_u: Mat::zeros(0, m),
            g_y: Mat::zeros(0, m),
            energy: None,
        }
    }

    /// The damped Luenberger observer of eq. (3) on the design model `(A, B, C)` of `design`:
    /// `x̂̇ = A_D x̂ + B u + L(y − C x̂) + B D_c y`, `A_D = A − B D_c C`.
    pub fn luenberger(design: &LinearPhs, l: MatRef<'_, f64>, dc: MatRef<'_, f64>) -> Result<Self> {
        let (n, m) = (design.n(), design.m());
        check_shape("observer.L", l, n, m)?;
        check_shape("observer.Dc", dc, m, m)?;
        let a = design.a();
        let c = design.c();
        let b = design.b();
        let bdc = matmul(b, dc);
        let f = &(&a - &matmul(bdc.as_ref(), c.as_ref())) - &matmul(l, c.as_ref());
        let g_y = l.to_owned() + &bdc;
        Ok(Self {
            f,
            g_u: b.to_owned(),
            g_y,
            energy: None,
        })
    }

    /// The observer of a PH controller (Proposition 2) on a design model with input matrix
    /// `b_design` (n_c×m): `F = (J_c − R_c)Q_c + B K` (= `A_D − LC` by the matching equation
    /// (12)), `G_u = B`, `G_y = B_c + B D_c`, energy `Q_c`. With the OBSF law
    /// [`ControlLaw::obsf`] this is exactly the controller of eq. (11).
    pub fn from_controller(ctrl: &PhController, b_design: MatRef<'_, f64>) -> Result<Self> {
        let (nc, m) = (ctrl.n(), ctrl.m());
        check_shape("observer.B (design model)", b_design, nc, m)?;
        let k = ctrl.k();
        let f = ctrl.a() + matmul(b_design, k.as_ref());
        let g_y = ctrl.bc().to_owned() + matmul(b_design, ctrl.dc());
        Ok(Self {
            f,
            g_u: b_design.to_owned(),
            g_y,
            energy: Some(ctrl.qc().to_owned()),
        })
    }

    /// Attaches the energy matrix used by [`crate::ProbeKind::ControllerEnergy`].
    pub fn with_energy(mut self, qc: Mat<f64>) -> Result<Self> {
        let nc = self.n();
        check_shape("observer.Qc", qc.as_ref(), nc, nc)?;
        self.energy = Some(qc);
        Ok(self)
    }

    /// Observer state dimension `n_c`.
    pub fn n(&self) -> usize {
        self.f.nrows()
    }
    /// Port dimension `m`.
    pub fn m(&self) -> usize {
        self.g_u.ncols()
    }
    /// `F`.
    pub fn f(&self) -> MatRef<'_, f64> {
        self.f.as_ref()
    }
    /// `G_u`.
    pub fn g_u(&self) -> MatRef<'_, f64> {
        self.g_u.as_ref()
    }
    /// `G_y`.
    pub fn g_y(&self) -> MatRef<'_, f64> {
        self.g_y.as_ref()
    }

    pub(crate) fn energy_of(&self, xh: &[f64]) -> Option<f64> {
        let q = self.energy.as_ref()?;
        let n = self.n();
        let mut s = 0.0;
        for j in 0..n {
            let mut c = 0.0;
            for i in 0..n {
                c += q[(i, j)] * xh[i];
            }
            s += xh[j] * c;
        }
        Some(0.5 * s)
    }
}

/// The plant-input law `u = r − K x̂ − D y` (eq. (4)).
#[derive(Debug, Clone, PartialEq)]
pub enum ControlLaw {
    /// `u = r` (the observer, if any, still runs).
    OpenLoop,
    /// `u = r − D_c y`: the feedthrough term only (the paper's figures of true vs observed
    /// states); the observer still runs.
    FeedthroughOnly {
        /// `D_c` (m×m).
        dc: Mat<f64>,
    },
    /// `u = r − K x̂ − D_c y` with `K = B_cᵀQ_c` (Proposition 2).
    Obsf {
        /// `K` (m×n_c).
        k: Mat<f64>,
        /// `D_c` (m×m).
        dc: Mat<f64>,
    },
}

impl ControlLaw {
    /// OBSF law of a PH controller: `K = B_cᵀQ_c`, `D = D_c`.
    pub fn obsf(ctrl: &PhController) -> Self {
        Self::Obsf {
            k: ctrl.k(),
            dc: ctrl.dc().to_owned(),
        }
    }
    /// Feedthrough-only law of a PH controller: `u = r − D_c y`.
    pub fn feedthrough_only(ctrl: &PhController) -> Self {
        Self::FeedthroughOnly {
            dc: ctrl.dc().to_owned(),
        }
    }

    /// `(K, D)` checked against the loop's dimensions.
    pub(crate) fn gains(&self, m: usize, nc: usize) -> Result<(Mat<f64>, Mat<f64>)> {
        match self {
            Self::OpenLoop => Ok((Mat::zeros(m, nc), Mat::zeros(m, m))),
            Self::FeedthroughOnly { dc } => {
                check_shape("law.Dc", dc.as_ref(), m, m)?;
                Ok((Mat::zeros(m, nc), dc.clone()))
            }
            Self::Obsf { k, dc } => {
                check_shape("law.K", k.as_ref(), m, nc)?;
                check_shape("law.Dc", dc.as_ref(), m, m)?;
                Ok((k.clone(), dc.clone()))
            }
        }
    }
}

/// Column-major copy of a dense matrix.
pub(crate) fn colmajor(m: MatRef<'_, f64>) -> Vec<f64> {
    let mut v = Vec::with_capacity(m.nrows() * m.ncols());
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            v.push(m[(i, j)]);
        }
    }
    v
}

/// `aᵀb` with four partial sums (independent additions instead of one chain).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let mut acc = [0.0f64; 4];
    let (ac, bc) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ac
        .remainder()
        .iter()
        .zip(bc.remainder())
        .map(|(u, v)| u * v)
        .sum();
    for (u, v) in ac.zip(bc) {
        for l in 0..4 {
            acc[l] += u[l] * v[l];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// `out += M x` for a column-major `rows×cols` matrix (sums over the columns in order).
#[inline]
pub(crate) fn gemv_acc(m: &[f64], rows: usize, x: &[f64], out: &mut [f64]) {
    // A few rows (the port gains K x̂, Zᵀ hB r): the sums stay in registers instead of making
    // a store/load round trip through `out` per column.
    match rows {
        1 => return gemv_acc_rows::<1>(m, x, out),
        2 => return gemv_acc_rows::<2>(m, x, out),
        3 => return gemv_acc_rows::<3>(m, x, out),
        4 => return gemv_acc_rows::<4>(m, x, out),
        _ => {}
    }
    for (j, &xj) in x.iter().enumerate() {
        if xj != 0.0 {
            let col = &m[j * rows..(j + 1) * rows];
            for (o, &a) in out[..rows].iter_mut().zip(col) {
                *o += a * xj;
            }
        }
    }
}

#[inline(always)]
fn gemv_acc_rows<const R: usize>(m: &[f64], x: &[f64], out: &mut [f64]) {
    let mut acc: [f64; R] = out[..R].try_into().expect("R entries");
    for (col, &xj) in m.chunks_exact(R).zip(x) {
        if xj != 0.0 {
            for r in 0..R {
                acc[r] += col[r] * xj;
            }
        }
    }
    out[..R].copy_from_slice(&acc);
}

/// `out = M x` for a column-major `rows×cols` matrix, a block of rows at a time with the
/// block's sums in registers (same summation order over the columns as [`gemv_acc`] on a
/// zeroed `out`, and no fused multiply-add: every path gives the same bits).
///
/// On x86-64 CPUs with AVX the blocks are 32 rows wide (eight 4-wide accumulators, enough
/// independent additions to hide their latency); the baseline SSE2 build has registers for
/// eight rows only. The controller's `S⁻¹x̂` (40×40 on the beam bench) is the largest dense
/// product of a closed-loop step.
pub(crate) fn gemv_set(m: &[f64], rows: usize, x: &[f64], out: &mut [f64]) {
    assert!(m.len() >= rows * x.len() && out.len() >= rows);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: AVX is available on this CPU (checked just above).
        unsafe { gemv_set_avx(m, rows, x, out) };
        return;
    }
    let i0 = gemv_blocks::<8>(m, rows, x, out, 0);
    gemv_rest(m, rows, x, out, i0);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn gemv_set_avx(m: &[f64], rows: usize, x: &[f64], out: &mut [f64]) {
    let i0 = gemv_blocks::<32>(m, rows, x, out, 0);
    let i0 = gemv_blocks::<8>(m, rows, x, out, i0);
    gemv_rest(m, rows, x, out, i0);
}

/// Rows `i0..` of `out = M x` in blocks of `B`; returns the first row not done.
#[inline(always)]
fn gemv_blocks<const B: usize>(
    m: &[f64],
    rows: usize,
    x: &[f64],
    out: &mut [f64],
    mut i0: usize,
) -> usize {
    while i0 + B <= rows {
        let mut acc = [0.0f64; B];
        for (j, &xj) in x.iter().enumerate() {
            let c: &[f64; B] = m[j * rows + i0..j * rows + i0 + B]
                .try_into()
                .expect("B entries");
            for r in 0..B {
                acc[r] += c[r] * xj;
            }
        }
        out[i0..i0 + B].copy_from_slice(&acc);
        i0 += B;
    }
    i0
}

#[inline(always)]
fn gemv_rest(m: &[f64], rows: usize, x: &[f64], out: &mut [f64], i0: usize) {
    for i in i0..rows {
        out[i] = x
            .iter()
            .enumerate()
            .fold(0.0, |acc, (j, &xj)| acc + m[j * rows + i] * xj);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_with_partial_sums_matches_the_exact_sum() {
        for len in [0, 1, 3, 4, 5, 8, 50, 51] {
            // Integers: every partial sum is exact, so any summation order gives the same bits.
            let a: Vec<f64> = (0..len).map(|i| (i % 7) as f64 - 3.0).collect();
            let b: Vec<f64> = (0..len).map(|i| (i % 5) as f64 + 1.0).collect();
            let want: f64 = a.iter().zip(&b).map(|(u, v)| u * v).sum();
            assert_eq!(dot(&a, &b), want, "len = {len}");
        }
    }

    #[test]
    fn gemv_set_gives_the_bits_of_the_sequential_sum_on_every_path() {
        let cols = 13;
        for rows in [1, 2, 3, 4, 5, 7, 8, 9, 31, 32, 33, 40, 45, 72] {
            let m: Vec<f64> = (0..rows * cols)
                .map(|k| ((k * 7919 % 1013) as f64 - 506.0) / 97.0)
                .collect();
            let x: Vec<f64> = (0..cols).map(|j| (j as f64 * 0.37).sin()).collect();
            // Reference: out_i = ((0 + m_i0 x_0) + m_i1 x_1) + …, one rounding per operation.
            let want: Vec<f64> = (0..rows)
                .map(|i| {
                    let mut s = 0.0;
                    for (j, &xj) in x.iter().enumerate() {
                        s += m[j * rows + i] * xj;
                    }
                    s
                })
                .collect();
            let mut out = vec![f64::NAN; rows];
            gemv_set(&m, rows, &x, &mut out);
            assert_eq!(out, want, "rows = {rows}: dispatched path");
            let mut out = vec![f64::NAN; rows];
            let i0 = gemv_blocks::<8>(&m, rows, &x, &mut out, 0);
            gemv_rest(&m, rows, &x, &mut out, i0);
            assert_eq!(out, want, "rows = {rows}: portable path");
            let mut acc = vec![0.0; rows];
            gemv_acc(&m, rows, &x, &mut acc);
            assert_eq!(acc, want, "rows = {rows}: gemv_acc");
        }
    }
}
