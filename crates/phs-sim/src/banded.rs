//! Band solvers for the plant block of the midpoint matrix.
//!
//! A discretized 1-D boundary-controlled PHS couples each element only with its neighbours, so
//! after a reverse Cuthill–McKee (RCM) ordering its matrices are banded with a bandwidth that
//! does not grow with the number of elements. The midpoint matrix `I − (dt/2)A_p` is factorized
//! once by Gaussian elimination with partial pivoting in LAPACK band storage (the algorithm of
//! `dgbtf2`/`dgbtrs`), so each step costs `O(n (2k_l + k_u))` flops with no fill outside the band.

use std::collections::VecDeque;

use crate::error::{Result, SimError};
use crate::sparse::Csr;

/// Reverse Cuthill–McKee ordering of the symmetric pattern of `a + aᵀ`. Returns `perm` with
/// `new index i ↔ old index perm[i]`.
pub(crate) fn rcm(a: &Csr) -> Vec<usize> {
    let n = a.nrows;
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (i, j, _) in a.triplets() {
        if i != j {
            adj[i].push(j);
            adj[j].push(i);
        }
    }
    for l in &mut adj {
        l.sort_unstable();
        l.dedup();
    }
    let deg: Vec<usize> = adj.iter().map(Vec::len).collect();
    let mut visited = vec![false; n];
    let mut order = Vec::with_capacity(n);
    // BFS returning the level structure depth and the last (farthest, smallest degree) node.
    let bfs_far = |start: usize, visited: &Vec<bool>| -> (usize, usize) {
        let mut level = vec![usize::MAX; n];
        let mut q = VecDeque::new();
        level[start] = 0;
        q.push_back(start);
        let mut far = start;
        while let Some(v) = q.pop_front() {
            if level[v] > level[far] || (level[v] == level[far] && deg[v] < deg[far]) {
                far = v;
            }
            for &w in &adj[v] {
                if !visited[w] && level[w] == usize::MAX {
                    level[w] = level[v] + 1;
                    q.push_back(w);
                }
            }
        }
        (far, level[far])
    };
    for s0 in 0..n {
        if visited[s0] {
            continue;
        }
        // Pseudo-peripheral start node (George–Liu).
        let mut start = s0;
        let (mut far, mut depth) = bfs_far(start, &visited);
        for _ in 0..8 {
            let (f2, d2) = bfs_far(far, &visited);
            if d2 <= depth {
                break;
            }
            start = far;
            far = f2;
            depth = d2;
        }
        let _ = far;
        let mut q = VecDeque::new();
        visited[start] = true;
        q.push_back(start);
        while let Some(v) = q.pop_front() {
            order.push(v);
            let mut nb: Vec<usize> = adj[v].iter().copied().filter(|&w| !visited[w]).collect();
            nb.sort_by_key(|&w| (deg[w], w));
            for w in nb {
                visited[w] = true;
                q.push_back(w);
            }
        }
    }
    order.reverse();
    order
}

/// Inverse of a permutation.
pub(crate) fn inverse_perm(p: &[usize]) -> Vec<usize> {
    let mut inv = vec![0; p.len()];
    for (i, &pi) in p.iter().enumerate() {
        inv[pi] = i;
    }
    inv
}

/// `(k_l, k_u)`: lower and upper bandwidth of `a`.
pub(crate) fn bandwidths(a: &Csr) -> (usize, usize) {
    let (mut kl, mut ku) = (0, 0);
    for (i, j, _) in a.triplets() {
        if i > j {
            kl = kl.max(i - j);
        } else {
            ku = ku.max(j - i);
        }
    }
    (kl, ku)
}

/// LU factorization with partial pivoting of a band matrix (LAPACK `dgbtrf` layout:
/// `ab[kv + i − j + j·ldab] = A(i, j)`, `kv = k_l + k_u`, `ldab = 2k_l + k_u + 1`).
#[derive(Debug, Clone)]
pub(crate) struct BandLu {
    n: usize,
    kl: usize,
    ipiv: Vec<usize>,
    /// `U(j, j)`.
    udiag: Vec<f64>,
    /// Whether any row interchange happened.
    pivoted: bool,
    /// Compact solve data: `L` columns (`k_l` entries each, zero padded) and row-scaled
    /// `U(i, j)/U(i, i)` columns above the diagonal (`uw` entries each, rows `j − uw .. j`).
    lcols: Vec<f64>,
    uw: usize,
    ucols: Vec<f64>,
}

impl BandLu {
    /// Factorizes the square matrix `a` (already in its band-friendly ordering).
    ///
    /// Elimination without row interchanges is tried first (the midpoint matrix
    /// `I − h(J − R)Q` of a PHS with diagonal `Q` is similar to a matrix with positive definite
    /// symmetric part, for which it is stable) and kept when its growth factor
    /// `max|U| / max|A|` is ≤ 100; otherwise partial pivoting is used.
    pub fn factor(what: &str, a: &Csr) -> Result<Self> {
        match Self::factor_with(what, a, false) {
            Ok(lu) if lu.growth(a) <= 100.0 => Ok(lu),
            _ => Self::factor_with(what, a, true),
        }
    }

    fn growth(&self, a: &Csr) -> f64 {
        let umax = self
            .udiag
            .iter()
            .map(|v| v.abs())
            .chain(
                self.ucols
                    .iter()
                    .zip(0..)
                    .map(|(v, k)| (v * self.udiag[self.row_of(k)]).abs()),
            )
            .fold(0.0f64, f64::max);
        umax / a.max_abs().max(f64::MIN_POSITIVE)
    }

    /// Row index of the `k`-th entry of `ucols` (may point into the padding: clamped).
    fn row_of(&self, k: usize) -> usize {
        let (j, t) = (k / self.uw.max(1), k % self.uw.max(1));
        (j + t).saturating_sub(self.uw).min(self.n - 1)
    }

    fn factor_with(what: &str, a: &Csr, pivoting: bool) -> Result<Self> {
        let n = a.nrows;
        let (kl, ku) = bandwidths(a);
        let kv = kl + ku;
        let ldab = 2 * kl + ku + 1;
        let mut ab = vec![0.0; ldab * n.max(1)];
        for (i, j, v) in a.triplets() {
            ab[kv + i - j + j * ldab] = v;
        }
        let scale = a.max_abs();
        let mut ipiv = vec![0usize; n];
        let mut ju = 0usize;
        for j in 0..n {
            let km = kl.min(n - 1 - j);
            let col = j * ldab;
            let mut jp = 0;
            let mut best = ab[col + kv].abs();
            for t in 1..=(if pivoting { km } else { 0 }) {
                let v = ab[col + kv + t].abs();
                if v > best {
                    best = v;
                    jp = t;
                }
            }
            ipiv[j] = j + jp;
            if !(best > 1e-14 * scale) {
                return Err(SimError::Singular {
                    what: what.into(),
                    detail: format!(
                        "pivot {best:.3e} in column {j} of {n} (matrix max entry {scale:.3e})"
                    ),
                });
            }
            ju = ju.max((j + ku + jp).min(n - 1));
            if jp != 0 {
                for c in j..=ju {
                    ab.swap(kv + j - c + c * ldab, kv + j + jp - c + c * ldab);
                }
            }
            if km > 0 {
                let piv = ab[col + kv];
                for t in 1..=km {
                    ab[col + kv + t] /= piv;
                }
                for c in (j + 1)..=ju {
                    let ujc = ab[kv + j - c + c * ldab];
                    if ujc != 0.0 {
                        for t in 1..=km {
                            let l = ab[col + kv + t];
                            ab[kv + j + t - c + c * ldab] -= l * ujc;
                        }
                    }
                }
            }
        }
        // Row-scale U to unit diagonal: U = D U₁. The solve then divides by D (a correctly
        // rounded division each step) instead of multiplying by a stored reciprocal, whose fixed
        // rounding error would bias every step the same way and make a conserved energy drift
        // linearly in the number of steps.
        let udiag: Vec<f64> = (0..n).map(|j| ab[kv + j * ldab]).collect();
        for j in 0..n {
            for i in j.saturating_sub(kv)..j {
                ab[kv + i - j + j * ldab] /= udiag[i];
            }
        }
        let pivoted = ipiv.iter().enumerate().any(|(j, &p)| p != j);
        let mut uw = 0;
        for j in 0..n {
            for i in j.saturating_sub(kv)..j {
                if ab[kv + i - j + j * ldab] != 0.0 {
                    uw = uw.max(j - i);
                }
            }
        }
        let mut lcols = vec![0.0; n * kl];
        for j in 0..n {
            for t in 1..=kl.min(n - 1 - j) {
                lcols[j * kl + t - 1] = ab[j * ldab + kv + t];
            }
        }
        let mut ucols = vec![0.0; n * uw];
        for j in 0..n {
            for t in 0..uw {
                if j + t >= uw {
                    let i = j + t - uw;
                    ucols[j * uw + t] = ab[kv + i - j + j * ldab];
                }
            }
        }
        Ok(Self {
            n,
            kl,
            ipiv,
            udiag,
            pivoted,
            lcols,
            uw,
            ucols,
        })
    }

    /// Dimension.
    #[allow(dead_code)]
    pub fn n(&self) -> usize {
        self.n
    }

    /// `(k_l, u_w)`: the bandwidths of `L` and `U` (`u_w ≤ k_u + k_l`, `= k_u` without row
    /// interchanges).
    pub fn factor_bandwidths(&self) -> (usize, usize) {
        (self.kl, self.uw)
    }

    /// Whether partial pivoting interchanged rows.
    pub fn pivoted(&self) -> bool {
        self.pivoted
    }

    /// Length of the padded right-hand side used by [`Self::solve_padded`]: `u_w + n + k_l`.
    pub fn padded_len(&self) -> usize {
        self.uw + self.n + self.kl
    }

    /// Offset of the vector inside the padded buffer.
    pub fn pad_offset(&self) -> usize {
        self.uw
    }

    /// Solves `A x = b` in place where `bp = [0; u_w] ++ b ++ [0; k_l]` (the paddings must be
    /// zero on entry and are zero on exit). Fixed-length inner loops, no bounds branches.
    #[inline]
    pub fn solve_padded(&self, bp: &mut [f64]) {
        let (n, kl, uw) = (self.n, self.kl, self.uw);
        assert_eq!(bp.len(), uw + n + kl);
        if !self.pivoted && n > kl + uw {
            // Register-window kernels: the running entries stay in registers, so the
            // sequential dependency per column is one FMA instead of a store/load round trip.
            let done = match kl {
                0 => true,
                1 => self.fwd_win::<1>(bp),
                2 => self.fwd_win::<2>(bp),
                3 => self.fwd3(bp),
                4 => self.fwd_win::<4>(bp),
                5 => self.fwd_win::<5>(bp),
                6 => self.fwd_win::<6>(bp),
                _ => false,
            };
            if done {
                for (x, &d) in bp[uw..uw + n].iter_mut().zip(&self.udiag) {
                    *x /= d;
                }
                let done = match uw {
                    0 => true,
                    1 => self.bwd_win::<1>(bp),
                    2 => self.bwd_win::<2>(bp),
                    3 => self.bwd3(bp),
                    4 => self.bwd_win::<4>(bp),
                    5 => self.bwd_win::<5>(bp),
                    6 => self.bwd_win::<6>(bp),
                    _ => false,
                };
                if !done {
                    self.bwd_loop(bp);
                }
                return;
            }
        }
        if kl > 0 {
            for j in 0..n {
                if self.pivoted {
                    bp.swap(uw + j, uw + self.ipiv[j]);
                }
                let bj = bp[uw + j];
                let l = &self.lcols[j * kl..(j + 1) * kl];
                let seg = &mut bp[uw + j + 1..uw + j + 1 + kl];
                for (x, &lv) in seg.iter_mut().zip(l) {
                    *x -= lv * bj;
                }
            }
        }
        for (x, &d) in bp[uw..uw + n].iter_mut().zip(&self.udiag) {
            *x /= d;
        }
        self.bwd_loop(bp);
    }

    fn bwd_loop(&self, bp: &mut [f64]) {
        let (n, uw) = (self.n, self.uw);
        if uw > 0 {
            for j in (0..n).rev() {
                let xj = bp[uw + j];
                let u = &self.ucols[j * uw..(j + 1) * uw];
                let seg = &mut bp[j..j + uw];
                for (x, &uv) in seg.iter_mut().zip(u) {
                    *x -= uv * xj;
                }
            }
        }
    }
}

impl BandLu {
    /// [`Self::fwd_win`] for `K = 3` with the window in named scalars (an array window gets
    /// vectorized into stack stores that stall store-to-load forwarding).
    #[inline(always)]
    fn fwd3(&self, bp: &mut [f64]) -> bool {
        let (n, uw) = (self.n, self.uw);
        let b = &mut bp[uw..uw + n + 3];
        let l = &self.lcols[..n * 3];
        let (mut w0, mut w1, mut w2) = (b[0], b[1], b[2]);
        for j in 0..n {
            let bj = w0;
            b[j] = bj;
            let lj = &l[j * 3..j * 3 + 3];
            w0 = w1 - lj[0] * bj;
            w1 = w2 - lj[1] * bj;
            w2 = b[j + 3] - lj[2] * bj;
        }
        true
    }

    /// [`Self::bwd_win`] for `K = 3` with the window in named scalars.
    #[inline(always)]
    fn bwd3(&self, bp: &mut [f64]) -> bool {
        let n = self.n;
        let u = &self.ucols[..n * 3];
        // w_s = b_{j−1−s}; ucols[j*3 + t] = U'(j − 3 + t, j).
        let mut cur = bp[3 + n - 1];
        let (mut w0, mut w1, mut w2) = (bp[3 + n - 2], bp[3 + n - 3], bp[3 + n - 4]);
        for j in (0..n).rev() {
            let xj = cur;
            bp[3 + j] = xj;
            let uj = &u[j * 3..j * 3 + 3];
            w0 -= uj[2] * xj;
            w1 -= uj[1] * xj;
            w2 -= uj[0] * xj;
            cur = w0;
            w0 = w1;
            w1 = w2;
            w2 = if j >= 1 { bp[j - 1] } else { 0.0 };
        }
        true
    }

    /// Unit-lower forward substitution without interchanges, window of `K = k_l` entries.
    #[inline(always)]
    fn fwd_win<const K: usize>(&self, bp: &mut [f64]) -> bool {
        let (n, uw) = (self.n, self.uw);
        let b = &mut bp[uw..uw + n + K];
        let l = &self.lcols[..n * K];
        let mut w = [0.0f64; K];
        w.copy_from_slice(&b[..K]);
        for j in 0..n {
            let bj = w[0];
            b[j] = bj;
            let lj: &[f64; K] = l[j * K..j * K + K].try_into().expect("K entries");
            for t in 0..K - 1 {
                w[t] = w[t + 1] - lj[t] * bj;
            }
            w[K - 1] = b[j + K] - lj[K - 1] * bj;
        }
        true
    }

    /// Unit-upper back substitution (row-scaled `U`), window of `K = u_w` entries.
    #[inline(always)]
    fn bwd_win<const K: usize>(&self, bp: &mut [f64]) -> bool {
        let n = self.n;
        // Rows j−K..j of b live at bp[j..j+K] (K leading zeros of padding).
        let u = &self.ucols[..n * K];
        // w[s] = b_{j−1−s}
        let mut w = [0.0f64; K];
        let mut cur = bp[K + n - 1];
        for s in 0..K {
            w[s] = bp[K + n - 2 - s];
        }
        for j in (0..n).rev() {
            let xj = cur;
            bp[K + j] = xj;
            let uj: &[f64; K] = u[j * K..j * K + K].try_into().expect("K entries");
            // ucols[j*K + t] = U'(j − K + t, j): row j−1−s ↔ t = K − 1 − s.
            for s in 0..K {
                w[s] -= uj[K - 1 - s] * xj;
            }
            cur = w[0];
            for s in 0..K - 1 {
                w[s] = w[s + 1];
            }
            // next window entry: b_{j−1−K} at bp[j − 1] (padding zero when j − 1 − K < 0).
            w[K - 1] = if j >= 1 { bp[j - 1] } else { 0.0 };
        }
        true
    }
}

/// Cholesky of a symmetric band matrix in the given ordering; returns the smallest pivot
/// `d_j = L(j,j)²` relative to the largest diagonal entry, or `Err(j)` with the first
/// non-positive pivot. A positive result certifies positive definiteness.
pub(crate) fn band_cholesky_min_pivot(
    a: &Csr,
    shift: f64,
) -> std::result::Result<f64, (usize, f64)> {
    let n = a.nrows;
    let (kl, _) = bandwidths(a);
    let w = kl + 1;
    // Lower band storage: l[j*w + (i - j)] = A(i, j), i ≥ j.
    let mut l = vec![0.0; n * w];
    for (i, j, v) in a.triplets() {
        if i >= j {
            l[j * w + (i - j)] = v;
        }
    }
    for j in 0..n {
        l[j * w] += shift;
    }
    let dmax = (0..n)
        .fold(0.0f64, |m, j| m.max(l[j * w].abs()))
        .max(f64::MIN_POSITIVE);
    let mut minpiv = f64::INFINITY;
    for j in 0..n {
        let d = l[j * w];
        if !(d > 0.0) {
            return Err((j, d));
        }
        minpiv = minpiv.min(d / dmax);
        let s = d.sqrt();
        let m = kl.min(n - 1 - j);
        for t in 1..=m {
            l[j * w + t] /= s;
        }
        for c in 1..=m {
            let lc = l[j * w + c];
            for t in c..=m {
                l[(j + c) * w + (t - c)] -= l[j * w + t] * lc;
            }
        }
    }
    Ok(minpiv)
}
