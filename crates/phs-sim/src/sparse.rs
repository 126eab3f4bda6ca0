//! A small compressed-sparse-row matrix used internally (assembly, products, permutations), and
//! the conversion from `faer::sparse::SparseColMat`.

use std::collections::BTreeMap;

use faer::sparse::SparseColMat;
use faer::MatRef;

use crate::error::{invalid, Result};

/// Compressed sparse rows; duplicates summed, exact zeros dropped, columns sorted per row.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Csr {
    pub nrows: usize,
    pub ncols: usize,
    pub row_ptr: Vec<usize>,
    pub col: Vec<usize>,
    pub val: Vec<f64>,
}

impl Csr {
    /// From triplets `(i, j, v)`; duplicates are summed and exact zeros dropped.
    pub(crate) fn from_triplets(
        name: &str,
        nrows: usize,
        ncols: usize,
        t: impl IntoIterator<Item = (usize, usize, f64)>,
    ) -> Result<Self> {
        let mut map: BTreeMap<(usize, usize), f64> = BTreeMap::new();
        for (i, j, v) in t {
            if i >= nrows || j >= ncols {
                return Err(invalid(
                    name,
                    format!("entry ({i}, {j}) outside the {nrows}×{ncols} shape"),
                ));
            }
            if !v.is_finite() {
                return Err(invalid(name, format!("non-finite entry {v} at ({i}, {j})")));
            }
            *map.entry((i, j)).or_insert(0.0) += v;
        }
        let mut row_ptr = vec![0usize; nrows + 1];
        let mut col = Vec::with_capacity(map.len());
        let mut val = Vec::with_capacity(map.len());
        for (&(i, j), &v) in &map {
            if v != 0.0 {
                row_ptr[i + 1] += 1;
                col.push(j);
                val.push(v);
            }
        }
        for i in 0..nrows {
            row_ptr[i + 1] += row_ptr[i];
        }
        Ok(Self {
            nrows,
            ncols,
            row_ptr,
            col,
            val,
        })
    }

    pub(crate) fn from_faer(name: &str, m: &SparseColMat<usize, f64>) -> Result<Self> {
        let m = m.as_ref();
        let mut t = Vec::new();
        for j in 0..m.ncols() {
            for (i, &v) in m.symbolic().row_idx_of_col(j).zip(m.val_of_col(j)) {
                t.push((i, j, v));
            }
        }
        Self::from_triplets(name, m.nrows(), m.ncols(), t)
    }

    pub(crate) fn from_dense(m: MatRef<'_, f64>) -> Self {
        let mut t = Vec::new();
        for i in 0..m.nrows() {
            for j in 0..m.ncols() {
                let v = m[(i, j)];
                if v != 0.0 {
                    t.push((i, j, v));
                }
            }
        }
        Self::from_triplets("dense", m.nrows(), m.ncols(), t).expect("finite dense matrix")
    }

    pub(crate) fn identity(n: usize) -> Self {
        Self {
            nrows: n,
            ncols: n,
            row_ptr: (0..=n).collect(),
            col: (0..n).collect(),
            val: vec![1.0; n],
        }
    }

    pub(crate) fn nnz(&self) -> usize {
        self.val.len()
    }

    pub(crate) fn triplets(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        (0..self.nrows).flat_map(move |i| {
            (self.row_ptr[i]..self.row_ptr[i + 1]).map(move |p| (i, self.col[p], self.val[p]))
        })
    }

    pub(crate) fn row(&self, i: usize) -> (&[usize], &[f64]) {
        let r = self.row_ptr[i]..self.row_ptr[i + 1];
        (&self.col[r.clone()], &self.val[r])
    }

    pub(crate) fn get(&self, i: usize, j: usize) -> f64 {
        let (c, v) = self.row(i);
        match c.binary_search(&j) {
            Ok(p) => v[p],
            Err(_) => 0.0,
        }
    }

    pub(crate) fn transpose(&self) -> Self {
        let t = self.triplets().map(|(i, j, v)| (j, i, v));
        Self::from_triplets("transpose", self.ncols, self.nrows, t).expect("valid")
    }

    /// `α·self + β·other`.
    pub(crate) fn add(&self, alpha: f64, other: &Self, beta: f64) -> Self {
        assert_eq!((self.nrows, self.ncols), (other.nrows, other.ncols));
        let t = self
            .triplets()
            .map(|(i, j, v)| (i, j, alpha * v))
            .chain(other.triplets().map(|(i, j, v)| (i, j, beta * v)));
        Self::from_triplets("sum", self.nrows, self.ncols, t).expect("valid")
    }

    /// `self · other`.
    pub(crate) fn matmul(&self, other: &Self) -> Self {
        assert_eq!(self.ncols, other.nrows);
        let mut t = Vec::new();
        let mut acc: BTreeMap<usize, f64> = BTreeMap::new();
        for i in 0..self.nrows {
            acc.clear();
            let (ci, vi) = self.row(i);
            for (&k, &a) in ci.iter().zip(vi) {
                let (ck, vk) = other.row(k);
                for (&j, &b) in ck.iter().zip(vk) {
                    *acc.entry(j).or_insert(0.0) += a * b;
                }
            }
            t.extend(acc.iter().map(|(&j, &v)| (i, j, v)));
        }
        Self::from_triplets("product", self.nrows, other.ncols, t).expect("valid")
    }

    /// `out = self · x`.
    pub(crate) fn matvec(&self, x: &[f64], out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate().take(self.nrows) {
            let (c, v) = self.row(i);
            *o = c.iter().zip(v).map(|(&j, &a)| a * x[j]).sum();
        }
    }

    /// Symmetric permutation `P A Pᵀ` with `new[i] = old[perm[i]]`, i.e. entry `(i, j)` of the
    /// result is entry `(perm[i], perm[j])` of `self`.
    pub(crate) fn permute_sym(&self, inv: &[usize]) -> Self {
        let t = self.triplets().map(|(i, j, v)| (inv[i], inv[j], v));
        Self::from_triplets("permuted", self.nrows, self.ncols, t).expect("valid")
    }

    /// Row permutation: row `inv[i]` of the result is row `i` of `self`.
    pub(crate) fn permute_rows(&self, inv: &[usize]) -> Self {
        let t = self.triplets().map(|(i, j, v)| (inv[i], j, v));
        Self::from_triplets("permuted", self.nrows, self.ncols, t).expect("valid")
    }

    pub(crate) fn max_abs(&self) -> f64 {
        self.val.iter().fold(0.0f64, |a, &v| a.max(v.abs()))
    }

    /// `max |A_ij + s·A_ji|` (s = +1: skew residual, s = −1: symmetry residual).
    pub(crate) fn transpose_residual(&self, s: f64) -> f64 {
        let mut r = 0.0f64;
        for (i, j, v) in self.triplets() {
            r = r.max((v + s * self.get(j, i)).abs());
        }
        r
    }
}

/// Pair-diagonal storage of a matrix in the [`twist`](crate::banded::twist)ed ordering of a band
/// matrix: positions `2t` and `2t + 1` are the rows `t` and `n − 1 − t` of the band, so away
/// from the ends of the ordering each row only touches positions of its own parity at pair
/// offsets `δ = −k..k`. On the interior rows `2k ≤ i < 2(n/2 − k)` the product is
///
/// ```text
/// out_i = Σ_{d=0}^{2k} D_d[i] · x[i + 2(d − k)]     (+ the few entries of other parity)
/// ```
///
/// with contiguous loads of `D_d` and of `x` (four rows at a time, as fused multiply-adds
/// where the CPU has FMA; 8-row AVX-512 blocks measured no faster),
/// instead of an index, a value and a gather per stored entry. The remaining rows (the
/// first `2k`, the last `2k` or `2k + 1`, with the junction of the two lanes) use their CSR
/// rows.
/// Zero entries of `D_d` cost an exact `+0`; each interior sum is taken over `d` in order.
#[derive(Debug, Clone)]
pub(crate) struct PairDia {
    n: usize,
    k: usize,
    /// Interior rows `lo..hi`, `lo = 2k`, `hi = 2(⌊n/2⌋ − k)`.
    lo: usize,
    hi: usize,
    /// `D_d[i] = diag[d·n + i]`, zero outside the interior rows.
    diag: Vec<f64>,
    /// Entries of interior rows that are not on a pair diagonal (row, column, value).
    rest: Vec<(usize, usize, f64)>,
    /// The whole matrix, for the non-interior rows.
    csr: Csr,
}

impl PairDia {
    /// Largest pair offset stored on diagonals.
    const K_MAX: usize = 4;

    /// The pair-diagonal form of the square `a`, or `None` if its same-parity entries reach
    /// beyond pair offset 4, it has fewer than 8 interior rows, or more than `n/16` entries
    /// of interior rows lie off the pair diagonals (it is then not a twisted band matrix).
    pub(crate) fn from_csr(a: &Csr) -> Option<Self> {
        let n = a.nrows;
        if a.ncols != n || n < 16 {
            return None;
        }
        let np = n / 2;
        let mut k = 0usize;
        for (i, j, _) in a.triplets() {
            if i < 2 * np && j < 2 * np && i % 2 == j % 2 {
                k = k.max((i / 2).abs_diff(j / 2));
            }
        }
        if k > Self::K_MAX || np < 2 * k + 4 {
            return None;
        }
        let (lo, hi) = (2 * k, 2 * (np - k));
        let nd = 2 * k + 1;
        let mut diag = vec![0.0; nd * n];
        let mut rest = Vec::new();
        for (i, j, v) in a.triplets() {
            if i < lo || i >= hi {
                continue;
            }
            if j < 2 * np && i % 2 == j % 2 {
                let d = (j / 2 + k) - i / 2;
                diag[d * n + i] = v;
            } else {
                rest.push((i, j, v));
            }
        }
        if rest.len() > n / 16 {
            return None;
        }
        Some(Self {
            n,
            k,
            lo,
            hi,
            diag,
            rest,
            csr: a.clone(),
        })
    }

    /// `out = self · x`.
    pub(crate) fn matvec(&self, x: &[f64], out: &mut [f64]) {
        let n = self.n;
        assert!(x.len() >= n && out.len() >= n);
        for i in (0..self.lo).chain(self.hi..n) {
            let (c, v) = self.csr.row(i);
            out[i] = c.iter().zip(v).map(|(&j, &a)| a * x[j]).sum();
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: AVX and FMA are available on this CPU (checked just above).
            unsafe { self.interior_fma(x, out) };
            self.add_rest(x, out);
            return;
        }
        self.interior::<4, false>(x, out);
        self.add_rest(x, out);
    }

    #[inline(always)]
    fn add_rest(&self, x: &[f64], out: &mut [f64]) {
        for &(i, j, v) in &self.rest {
            out[i] += v * x[j];
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,fma")]
    unsafe fn interior_fma(&self, x: &[f64], out: &mut [f64]) {
        self.interior::<4, true>(x, out);
    }

    #[inline(always)]
    fn interior<const B: usize, const FUSED: bool>(&self, x: &[f64], out: &mut [f64]) {
        match self.k {
            0 => self.interior_k::<1, B, FUSED>(x, out),
            1 => self.interior_k::<3, B, FUSED>(x, out),
            2 => self.interior_k::<5, B, FUSED>(x, out),
            3 => self.interior_k::<7, B, FUSED>(x, out),
            _ => self.interior_k::<9, B, FUSED>(x, out),
        }
    }

    /// Interior rows with `ND = 2k + 1` pair diagonals, `B` rows per block; `FUSED`: one
    /// multiply-add per term (only where the CPU has FMA: `f64::mul_add` is a slow library
    /// call otherwise).
    #[inline(always)]
    fn interior_k<const ND: usize, const B: usize, const FUSED: bool>(
        &self,
        x: &[f64],
        out: &mut [f64],
    ) {
        let (n, lo, hi) = (self.n, self.lo, self.hi);
        debug_assert_eq!(ND, 2 * self.k + 1);
        assert!(x.len() >= n && out.len() >= n && self.diag.len() == ND * n && lo == ND - 1);
        let (xp, dp) = (x.as_ptr(), self.diag.as_ptr());
        // SAFETY: for lo ≤ i < hi and d < ND the reads are diag[d·n + i] (< ND·n) and
        // x[i + 2d − 2k] with 0 ≤ lo − 2k = 0 and hi − 1 + 2k = 2⌊n/2⌋ − 1 < n.
        let term = |s: f64, d: usize, i: usize| {
            // SAFETY: see above (lo ≤ i < hi, d < ND).
            let (a, v) = unsafe { (*dp.add(d * n + i), *xp.add(i + 2 * d - (ND - 1))) };
            if FUSED {
                a.mul_add(v, s)
            } else {
                s + a * v
            }
        };
        let row = |i: usize| -> f64 { (0..ND).fold(0.0, |s, d| term(s, d, i)) };
        let mut i = lo;
        while i + B <= hi {
            let mut acc = [0.0f64; B];
            for d in 0..ND {
                for (l, a) in acc.iter_mut().enumerate() {
                    *a = term(*a, d, i + l);
                }
            }
            out[i..i + B].copy_from_slice(&acc);
            i += B;
        }
        while i < hi {
            out[i] = row(i);
            i += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pair_diagonal_product_matches_csr_on_twisted_band_matrices() {
        use crate::banded::{inverse_perm, twist};
        for &(n, kb) in &[(40usize, 1usize), (41, 2), (100, 3), (57, 4), (400, 3)] {
            let mut t = Vec::new();
            for i in 0..n {
                for j in i.saturating_sub(kb)..(i + kb + 1).min(n) {
                    if (i * 3 + j * 5) % 7 != 0 {
                        t.push((i, j, 1.0 + ((i * 31 + j * 17) % 23) as f64 / 7.0));
                    }
                }
            }
            let a = Csr::from_triplets("band", n, n, t).unwrap();
            let perm = twist(&(0..n).collect::<Vec<_>>());
            let at = a.permute_sym(&inverse_perm(&perm));
            let pd = PairDia::from_csr(&at).expect("a twisted band matrix");
            assert!(pd.rest.is_empty() && pd.k <= kb, "n = {n}: k = {}", pd.k);
            let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.77).sin()).collect();
            let (mut y0, mut y1) = (vec![0.0; n], vec![f64::NAN; n]);
            at.matvec(&x, &mut y0);
            pd.matvec(&x, &mut y1);
            for i in 0..n {
                assert!(
                    (y0[i] - y1[i]).abs() <= 1e-14 * (1.0 + y0[i].abs()),
                    "n = {n}, i = {i}"
                );
            }
            let mut y2 = vec![f64::NAN; n];
            pd.interior::<4, false>(&x, &mut y2);
            for i in pd.lo..pd.hi {
                assert!(
                    (y1[i] - y2[i]).abs() <= 1e-14 * (1.0 + y2[i].abs()),
                    "i = {i}"
                );
            }
        }
        // Not a twisted band: a long-range entry in every row.
        let t = (0..64).flat_map(|i| [(i, i, 2.0), (i, (i + 20) % 64, 1.0)]);
        assert!(PairDia::from_csr(&Csr::from_triplets("far", 64, 64, t).unwrap()).is_none());
    }
}
