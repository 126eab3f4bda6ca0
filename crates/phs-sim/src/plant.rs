//! The linear plant of eq. (1) in sparse form: `ẋ = (J − R)Qx + Bu`, `y = BᵀQx`,
//! `H(x) = ½xᵀQx`.

use faer::sparse::SparseColMat;
use faer::Mat;
use phs_core::LinearPhs;

use crate::banded::{band_cholesky_min_pivot, rcm};
use crate::error::{invalid, Result};
use crate::sparse::Csr;

/// A validated linear PHS (eq. (1)) stored sparse. Use this for discretized BC-PHS plants
/// (e.g. the fine Timoshenko beam: 400–4000 states, a few nonzeros per row); a dense
/// [`LinearPhs`] converts with [`SparseLinearPlant::from_dense`].
///
/// Invariants checked by the constructors: shapes `J, R, Q: n×n`, `B: n×m` with `m ≥ 1`;
/// finite entries; `J = −Jᵀ`, `R = Rᵀ ⪰ 0`, `Q = Qᵀ ≻ 0` (definiteness certified by a band
/// Cholesky factorization in reverse Cuthill–McKee order, so it stays cheap for chains).
#[derive(Debug, Clone, PartialEq)]
pub struct SparseLinearPlant {
    pub(crate) j: Csr,
    pub(crate) r: Csr,
    pub(crate) q: Csr,
    pub(crate) b: Csr,
}

impl SparseLinearPlant {
    /// Validates and builds a plant from faer sparse matrices.
    pub fn new(
        j: &SparseColMat<usize, f64>,
        r: &SparseColMat<usize, f64>,
        q: &SparseColMat<usize, f64>,
        b: &SparseColMat<usize, f64>,
    ) -> Result<Self> {
        Self::from_csr(
            Csr::from_faer("plant.J", j)?,
            Csr::from_faer("plant.R", r)?,
            Csr::from_faer("plant.Q", q)?,
            Csr::from_faer("plant.B", b)?,
        )
    }

    /// Validates and builds a plant from triplet lists `(row, col, value)` (duplicates summed).
    pub fn from_triplets(
        n: usize,
        m: usize,
        j: &[(usize, usize, f64)],
        r: &[(usize, usize, f64)],
        q: &[(usize, usize, f64)],
        b: &[(usize, usize, f64)],
    ) -> Result<Self> {
        Self::from_csr(
            Csr::from_triplets("plant.J", n, n, j.iter().copied())?,
            Csr::from_triplets("plant.R", n, n, r.iter().copied())?,
            Csr::from_triplets("plant.Q", n, n, q.iter().copied())?,
            Csr::from_triplets("plant.B", n, m, b.iter().copied())?,
        )
    }

    /// Converts an already validated dense [`LinearPhs`] (exact zeros are dropped).
    pub fn from_dense(p: &LinearPhs) -> Self {
        Self {
            j: Csr::from_dense(p.j()),
            r: Csr::from_dense(p.r()),
            q: Csr::from_dense(p.q()),
            b: Csr::from_dense(p.b()),
        }
    }

    pub(crate) fn from_csr(j: Csr, r: Csr, q: Csr, b: Csr) -> Result<Self> {
        let n = j.nrows;
        if j.ncols != n {
            return Err(invalid(
                "plant.J",
                format!("shape {}×{} is not square", n, j.ncols),
            ));
        }
        for (name, mm) in [("plant.R", &r), ("plant.Q", &q)] {
            if mm.nrows != n || mm.ncols != n {
                return Err(invalid(
                    name,
                    format!("shape {}×{}, expected {n}×{n}", mm.nrows, mm.ncols),
                ));
            }
        }
        if b.nrows != n || b.ncols == 0 || b.ncols > n {
            return Err(invalid(
                "plant.B",
                format!(
                    "shape {}×{}, expected {n}×m with 1 ≤ m ≤ {n}",
                    b.nrows, b.ncols
                ),
            ));
        }
        if n == 0 {
            return Err(invalid("plant.J", "the plant has no state"));
        }
        let tol = 1e-12;
        let res = j.transpose_residual(1.0);
        if res > tol * j.max_abs().max(1e-300) {
            return Err(invalid(
                "plant.J",
                format!("not skew-symmetric: max|J + Jᵀ| = {res:.3e}"),
            ));
        }
        for (name, mm) in [("plant.R", &r), ("plant.Q", &q)] {
            let res = mm.transpose_residual(-1.0);
            if res > tol * mm.max_abs().max(1e-300) {
                return Err(invalid(
                    name,
                    format!("not symmetric: max|M − Mᵀ| = {res:.3e}"),
                ));
            }
        }
        // Definiteness in the RCM ordering (band Cholesky).
        let perm = rcm(&q);
        let inv = crate::banded::inverse_perm(&perm);
        match band_cholesky_min_pivot(&q.permute_sym(&inv), 0.0) {
            Ok(p) if p > 1e-15 => {}
            Ok(p) => {
                return Err(invalid(
                    "plant.Q",
                    format!("not positive definite: relative Cholesky pivot {p:.3e} ≤ 1e-15"),
                ))
            }
            Err((k, d)) => {
                return Err(invalid(
                    "plant.Q",
                    format!("not positive definite: Cholesky pivot {d:.3e} at position {k}"),
                ))
            }
        }
        if r.nnz() > 0 {
            let perm = rcm(&r);
            let inv = crate::banded::inverse_perm(&perm);
            let shift = 1e-9 * r.max_abs();
            if let Err((k, d)) = band_cholesky_min_pivot(&r.permute_sym(&inv), shift) {
                return Err(invalid(
                    "plant.R",
                    format!(
                        "not positive semidefinite: R + {shift:.1e}·I has Cholesky pivot {d:.3e} \
                         at position {k}"
                    ),
                ));
            }
        }
        // Store J exactly skew, R and Q exactly symmetric.
        let j = j.add(0.5, &j.transpose(), -0.5);
        let r = r.add(0.5, &r.transpose(), 0.5);
        let q = q.add(0.5, &q.transpose(), 0.5);
        Ok(Self { j, r, q, b })
    }

    /// State dimension `n`.
    pub fn n(&self) -> usize {
        self.j.nrows
    }
    /// Port dimension `m`.
    pub fn m(&self) -> usize {
        self.b.ncols
    }
    /// Total stored nonzeros of `J, R, Q, B`.
    pub fn nnz(&self) -> usize {
        self.j.nnz() + self.r.nnz() + self.q.nnz() + self.b.nnz()
    }
    /// `H(x) = ½ xᵀQx`.
    pub fn hamiltonian(&self, x: &[f64]) -> f64 {
        let mut e = vec![0.0; self.n()];
        self.q.matvec(x, &mut e);
        0.5 * x.iter().zip(&e).map(|(a, b)| a * b).sum::<f64>()
    }
    /// `y = BᵀQx`.
    pub fn output(&self, x: &[f64], y: &mut [f64]) {
        let mut e = vec![0.0; self.n()];
        self.q.matvec(x, &mut e);
        y.iter_mut().for_each(|v| *v = 0.0);
        for (i, j, v) in self.b.triplets() {
            y[j] += v * e[i];
        }
    }
    /// `(Qx)ᵀ R (Qx)`, the dissipated power.
    pub fn dissipation(&self, x: &[f64]) -> f64 {
        let n = self.n();
        let mut e = vec![0.0; n];
        self.q.matvec(x, &mut e);
        let mut re = vec![0.0; n];
        self.r.matvec(&e, &mut re);
        e.iter().zip(&re).map(|(a, b)| a * b).sum()
    }
    /// `A = (J − R)Q` as a dense matrix (for small plants and tests).
    pub fn a_dense(&self) -> Mat<f64> {
        let a = self.j.add(1.0, &self.r, -1.0).matmul(&self.q);
        let mut m = Mat::zeros(a.nrows, a.ncols);
        for (i, j, v) in a.triplets() {
            m[(i, j)] = v;
        }
        m
    }
    /// `C = BᵀQ` as a dense matrix.
    pub fn c_dense(&self) -> Mat<f64> {
        let c = self.b.transpose().matmul(&self.q);
        let mut m = Mat::zeros(c.nrows, c.ncols);
        for (i, j, v) in c.triplets() {
            m[(i, j)] = v;
        }
        m
    }
    /// `B` as a dense matrix.
    pub fn b_dense(&self) -> Mat<f64> {
        let mut m = Mat::zeros(self.b.nrows, self.b.ncols);
        for (i, j, v) in self.b.triplets() {
            m[(i, j)] = v;
        }
        m
    }
}
