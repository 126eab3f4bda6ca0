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

/// Calls `f::<K>(args)` for the lane bandwidth `k` of the two-chain kernels (`1 ≤ k ≤ 6`; the
/// kernels are const-generic so that their windows stay in registers).
macro_rules! with_lane_bandwidth {
    ($k:expr, $f:ident($($arg:expr),*)) => {
        match $k {
            1 => $f::<1>($($arg),*),
            2 => $f::<2>($($arg),*),
            3 => $f::<3>($($arg),*),
            4 => $f::<4>($($arg),*),
            5 => $f::<5>($($arg),*),
            _ => $f::<6>($($arg),*),
        }
    };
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
    /// Two-chain kernel data when the matrix is in a [`twist`]ed ordering.
    pairs: Option<Pairs>,
}

/// Solve data of the two-chain ("twisted") kernels: in the ordering of [`twist`], positions
/// `2t` and `2t + 1` are rows `t` and `n − 1 − t` of a band matrix, so away from its middle the
/// factors only couple positions of equal parity (lane `a` = even, lane `b` = odd): two
/// independent recurrences that the CPU overlaps, each with half the length.
#[derive(Debug, Clone)]
struct Pairs {
    /// Lane bandwidth in pairs (`1 ≤ k ≤ 6`): the leading columns couple positions `2q` apart,
    /// `q ≤ k`, within a lane.
    k: usize,
    /// Pairs `0..tf` are eliminated by [`BandLu::fwd_pairs`].
    tf: usize,
    /// Per pair `t < tf`, `2k + 2` entries: `L(2t+2q, 2t), L(2t+2q+1, 2t+1)` for `q = 1..k`, then
    /// `1/U(2t, 2t), 1/U(2t+1, 2t+1)`.
    fwd: Vec<f64>,
    /// Pairs `0..tb` are back-substituted by [`BandLu::bwd_pairs`].
    tb: usize,
    /// Per pair `t < tb`, `2k` entries: `U'(2t−2q, 2t), U'(2t−2q+1, 2t+1)` for `q = 1..k`
    /// (row-scaled `U`, zero for negative rows).
    bwd: Vec<f64>,
    /// Bandwidths `(k_l, u_w)` of each lane (in pairs).
    lane_bw: (usize, usize),
    /// Whether the bulk recurrences run as fused multiply-adds on both lanes at once
    /// ([`pairs_fma`]; x86-64 with FMA, detected at run time).
    fma: bool,
}

/// Twisted ordering of a band ordering `perm` (new ↔ old as for [`rcm`]): new position `2t` is
/// `perm[t]`, `2t + 1` is `perm[n − 1 − t]` (and the middle last for odd `n`). A band matrix of
/// bandwidth `k` becomes one of bandwidth `≤ 2k + 1` whose elimination runs from both ends
/// towards the middle (no fill beyond the original band); see [`Pairs`].
pub(crate) fn twist(perm: &[usize]) -> Vec<usize> {
    let n = perm.len();
    let mut out = Vec::with_capacity(n);
    for t in 0..n / 2 {
        out.push(perm[t]);
        out.push(perm[n - 1 - t]);
    }
    if n % 2 == 1 {
        out.push(perm[n / 2]);
    }
    out
}

impl BandLu {
    /// Factorizes the square matrix `a` (already in its band-friendly ordering).
    ///
    /// Elimination without row interchanges is tried first (the midpoint matrix
    /// `I − h(J − R)Q` of a PHS with diagonal `Q` is similar to a matrix with positive definite
    /// symmetric part, for which it is stable) and kept when its growth factor
    /// `max|U| / max|A|` is ≤ 100; otherwise partial pivoting is used.
    pub(crate) fn factor(what: &str, a: &Csr) -> Result<Self> {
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
        let mut lu = Self {
            n,
            kl,
            ipiv,
            udiag,
            pivoted,
            lcols,
            uw,
            ucols,
            pairs: None,
        };
        if !pivoted {
            lu.pairs = lu.pair_data();
        }
        Ok(lu)
    }

    /// `L(i, j)` for `i > j` (zero outside the band).
    fn l_at(&self, i: usize, j: usize) -> f64 {
        if i < self.n && i > j && i - j <= self.kl {
            self.lcols[j * self.kl + i - j - 1]
        } else {
            0.0
        }
    }

    /// Row-scaled `U'(i, j)` for `i < j` (zero outside the band).
    fn u_at(&self, i: usize, j: usize) -> f64 {
        if i < j && j < self.n && j - i <= self.uw {
            self.ucols[j * self.uw + i + self.uw - j]
        } else {
            0.0
        }
    }

    /// The two-chain data if the leading columns of the factors couple equal parities only,
    /// with lane bandwidths ≤ 6 pairs (the [`twist`]ed RCM ordering of a 1-D chain).
    fn pair_data(&self) -> Option<Pairs> {
        let n = self.n;
        // Entries at odd offsets (between the lanes) only occur at the junction, so the lane
        // bandwidth is half the largest even offset: ⌊max(k_l, u_w)/2⌋.
        let k = self.kl.max(self.uw) / 2;
        if n < 16 || k == 0 || k > 6 {
            return None;
        }
        // Column j is "lane-pure" if its off-diagonal entries sit at even offsets ≤ 2k.
        let l_pure = |j: usize| {
            (1..=self.kl).all(|o| (o % 2 == 0 && o <= 2 * k) || self.l_at(j + o, j) == 0.0)
        };
        let u_pure = |j: usize| {
            (1..=self.uw.min(j)).all(|o| (o % 2 == 0 && o <= 2 * k) || self.u_at(j - o, j) == 0.0)
        };
        let tmax = (n - 2 * k) / 2;
        let tf = (0..tmax)
            .take_while(|&t| l_pure(2 * t) && l_pure(2 * t + 1))
            .count();
        let tb = (0..n / 2)
            .take_while(|&t| u_pure(2 * t) && u_pure(2 * t + 1))
            .count();
        if tf < (k + 1).max(4) || tb < (k + 1).max(4) {
            return None;
        }
        let mut fwd = Vec::with_capacity((2 * k + 2) * tf);
        let (mut lkl, mut lku) = (0, 0);
        for t in 0..tf {
            let (ja, jb) = (2 * t, 2 * t + 1);
            for q in 1..=k {
                let (la, lb) = (self.l_at(ja + 2 * q, ja), self.l_at(jb + 2 * q, jb));
                if la != 0.0 || lb != 0.0 {
                    lkl = lkl.max(q);
                }
                fwd.push(la);
                fwd.push(lb);
            }
            fwd.push(1.0 / self.udiag[ja]);
            fwd.push(1.0 / self.udiag[jb]);
        }
        let mut bwd = Vec::with_capacity(2 * k * tb);
        for t in 0..tb {
            let (ja, jb) = (2 * t, 2 * t + 1);
            for q in 1..=k {
                let ua = if ja >= 2 * q {
                    self.u_at(ja - 2 * q, ja)
                } else {
                    0.0
                };
                let ub = if jb >= 2 * q {
                    self.u_at(jb - 2 * q, jb)
                } else {
                    0.0
                };
                if ua != 0.0 || ub != 0.0 {
                    lku = lku.max(q);
                }
                bwd.push(ua);
                bwd.push(ub);
            }
        }
        Some(Pairs {
            k,
            tf,
            fwd,
            tb,
            bwd,
            lane_bw: (lkl, lku),
            fma: pairs_fma::available(),
        })
    }

    /// Dimension.
    #[allow(dead_code)]
    pub(crate) fn n(&self) -> usize {
        self.n
    }

    /// `(k_l, u_w)`: the bandwidths of `L` and `U` (`u_w ≤ k_u + k_l`, `= k_u` without row
    /// interchanges).
    pub(crate) fn factor_bandwidths(&self) -> (usize, usize) {
        match &self.pairs {
            Some(p) => p.lane_bw,
            None => (self.kl, self.uw),
        }
    }

    /// Whether the two-chain kernels are used (see [`Pairs`]).
    pub(crate) fn two_chain(&self) -> bool {
        self.pairs.is_some()
    }

    /// Whether partial pivoting interchanged rows.
    pub(crate) fn pivoted(&self) -> bool {
        self.pivoted
    }

    /// Length of the padded right-hand side used by [`Self::solve_padded`]: `u_w + n + k_l`.
    pub(crate) fn padded_len(&self) -> usize {
        self.uw + self.n + self.kl
    }

    /// Offset of the vector inside the padded buffer.
    pub(crate) fn pad_offset(&self) -> usize {
        self.uw
    }

    /// Solves `A x = b` in place where `bp = [0; u_w] ++ b ++ [0; k_l]` (the paddings must be
    /// zero on entry and are zero on exit). Fixed-length inner loops, no bounds branches.
    #[inline]
    pub(crate) fn solve_padded(&self, bp: &mut [f64]) {
        let (n, kl, uw) = (self.n, self.kl, self.uw);
        assert_eq!(bp.len(), uw + n + kl);
        if let Some(p) = &self.pairs {
            self.solve_pairs(p, bp);
            return;
        }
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
        self.bwd_loop_from(bp, 0);
    }

    /// Back substitution over the columns `stop..n` (from the last one down).
    fn bwd_loop_from(&self, bp: &mut [f64], stop: usize) {
        let (n, uw) = (self.n, self.uw);
        if uw > 0 {
            for j in (stop..n).rev() {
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

impl BandLu {
    /// Two-chain solve (see [`Pairs`]): bulk of the forward elimination in two register
    /// windows (lanes `a`, `b`) with the division by `U(j, j)` folded in off the dependency
    /// chain, generic column loops over the junction in the middle, then the bulk of the back
    /// substitution in two windows again.
    fn solve_pairs(&self, p: &Pairs, bp: &mut [f64]) {
        let (n, uw) = (self.n, self.uw);
        self.fwd_pairs(p, &mut bp[uw..uw + n]);
        self.fwd_tail(p, bp);
        self.bwd_loop_from(bp, 2 * p.tb);
        self.bwd_pairs(p, &mut bp[uw..uw + n]);
    }

    /// Forward elimination of the pairs `0..tf` on the unpadded vector `b` (`2tf + 2k ≤ n`).
    /// Leaves `b_j / U(j, j)` at the eliminated positions and the running values of the next
    /// `k` pairs in place.
    #[inline(always)]
    fn fwd_pairs(&self, p: &Pairs, b: &mut [f64]) {
        let (tf, k) = (p.tf, p.k);
        let c = &p.fwd[..(2 * k + 2) * tf];
        let b = &mut b[..2 * tf + 2 * k];
        #[cfg(target_arch = "x86_64")]
        if p.fma {
            // SAFETY: `p.fma` is only set where the CPU has FMA (`pairs_fma::available`).
            unsafe { pairs_fma::fwd(c, b, k) };
            return;
        }
        with_lane_bandwidth!(k, fwd_bulk(c, b))
    }

    /// Solves `A s = b` like [`Self::solve_padded`] and applies the midpoint update
    /// `x ← x + 2s`. With the two-chain kernels the update is fused into the back substitution
    /// (each `s_j` is added to `x_j` as it becomes final, so `s` is never stored); `bp` then
    /// holds no useful values on exit, but its padding stays zero.
    pub(crate) fn solve_add_twice(&self, bp: &mut [f64], x: &mut [f64]) {
        let (n, kl, uw) = (self.n, self.kl, self.uw);
        assert!(bp.len() == uw + n + kl && x.len() == n);
        let Some(p) = &self.pairs else {
            self.solve_padded(bp);
            for (o, &s) in x.iter_mut().zip(&bp[uw..uw + n]) {
                *o += 2.0 * s;
            }
            return;
        };
        self.fwd_pairs(p, &mut bp[uw..uw + n]);
        self.fwd_tail(p, bp);
        self.bwd_loop_from(bp, 2 * p.tb);
        let s = &bp[uw..uw + n];
        for j in 2 * p.tb..n {
            x[j] += 2.0 * s[j];
        }
        // Bulk: as `bwd_pairs`, without storing s.
        let (tb, k) = (p.tb, p.k);
        let c = &p.bwd[..2 * k * tb];
        let b = &bp[uw..uw + 2 * tb];
        let x = &mut x[..2 * tb];
        #[cfg(target_arch = "x86_64")]
        if p.fma {
            // SAFETY: `p.fma` is only set where the CPU has FMA (`pairs_fma::available`).
            unsafe { pairs_fma::bwd_add_twice(c, b, x, k) };
            return;
        }
        bwd_bulk_k(
            k,
            c,
            |q| [b[2 * q], b[2 * q + 1]],
            |t, s| {
                x[2 * t] += 2.0 * s[0];
                x[2 * t + 1] += 2.0 * s[1];
            },
        );
    }

    /// Forward elimination of the columns after the two-chain bulk, then the division by
    /// `U(j, j)` there.
    fn fwd_tail(&self, p: &Pairs, bp: &mut [f64]) {
        let (n, kl, uw) = (self.n, self.kl, self.uw);
        if kl > 0 {
            for j in 2 * p.tf..n {
                let bj = bp[uw + j];
                let l = &self.lcols[j * kl..(j + 1) * kl];
                let seg = &mut bp[uw + j + 1..uw + j + 1 + kl];
                for (x, &lv) in seg.iter_mut().zip(l) {
                    *x -= lv * bj;
                }
            }
        }
        for (x, &d) in bp[uw + 2 * p.tf..uw + n]
            .iter_mut()
            .zip(&self.udiag[2 * p.tf..])
        {
            *x /= d;
        }
    }

    /// Back substitution of the pairs `tb − 1, …, 0` on the unpadded vector `b` whose entries
    /// `≥ 2tb` are final and whose entries `< 2tb` have received the contributions of them.
    #[inline(always)]
    fn bwd_pairs(&self, p: &Pairs, b: &mut [f64]) {
        let (tb, k) = (p.tb, p.k);
        let c = &p.bwd[..2 * k * tb];
        let b = &mut b[..2 * tb];
        #[cfg(target_arch = "x86_64")]
        if p.fma {
            // SAFETY: `p.fma` is only set where the CPU has FMA (`pairs_fma::available`).
            unsafe { pairs_fma::bwd(c, b, k) };
            return;
        }
        // Pair t − 1 − k is read after pair t is stored (not yet overwritten): shared cells.
        let cells = std::cell::Cell::from_mut(b).as_slice_of_cells();
        bwd_bulk_k(
            k,
            c,
            |q| [cells[2 * q].get(), cells[2 * q + 1].get()],
            |t, s| {
                cells[2 * t].set(s[0]);
                cells[2 * t + 1].set(s[1]);
            },
        );
    }
}

/// Portable bulk of the two-chain forward elimination with lane bandwidth `K` (pairs):
/// `c` holds `2K + 2` entries per pair, `b` has `2·tf + 2K` entries (see [`Pairs`]).
#[inline(always)]
fn fwd_bulk<const K: usize>(c: &[f64], b: &mut [f64]) {
    let tf = c.len() / (2 * K + 2);
    assert!(c.len() == (2 * K + 2) * tf && b.len() == 2 * tf + 2 * K);
    // w[q] = running value of pair t + q (both lanes).
    let mut w = [[0.0f64; 2]; K];
    for (q, wq) in w.iter_mut().enumerate() {
        *wq = [b[2 * q], b[2 * q + 1]];
    }
    for t in 0..tf {
        let ct = &c[(2 * K + 2) * t..(2 * K + 2) * (t + 1)];
        let x = w[0];
        b[2 * t] = x[0] * ct[2 * K];
        b[2 * t + 1] = x[1] * ct[2 * K + 1];
        for q in 0..K - 1 {
            for l in 0..2 {
                w[q][l] = w[q + 1][l] - ct[2 * q + l] * x[l];
            }
        }
        for l in 0..2 {
            w[K - 1][l] = b[2 * t + 2 * K + l] - ct[2 * K - 2 + l] * x[l];
        }
    }
    for (q, wq) in w.iter().enumerate() {
        b[2 * tf + 2 * q..2 * tf + 2 * q + 2].copy_from_slice(wq);
    }
}

/// [`bwd_bulk`] for the lane bandwidth `k` (1 ≤ k ≤ 6).
#[inline(always)]
fn bwd_bulk_k(
    k: usize,
    c: &[f64],
    get: impl Fn(usize) -> [f64; 2],
    emit: impl FnMut(usize, [f64; 2]),
) {
    with_lane_bandwidth!(k, bwd_bulk(c, get, emit))
}

/// Portable bulk of the two-chain back substitution with lane bandwidth `K`: pairs
/// `tb − 1, …, 0` (`tb = c.len()/2K ≥ K + 1`) from the running values `get(q)` (pair
/// `t − 1 − K` is read after pair `t` is emitted), each final pair passed to `emit(t, s)`.
#[inline(always)]
fn bwd_bulk<const K: usize>(
    c: &[f64],
    get: impl Fn(usize) -> [f64; 2],
    mut emit: impl FnMut(usize, [f64; 2]),
) {
    let tb = c.len() / (2 * K);
    assert!(c.len() == 2 * K * tb && tb > K);
    // cur = pair t, w[s] = pair t − 1 − s.
    let mut cur = get(tb - 1);
    let mut w = [[0.0f64; 2]; K];
    for (s, ws) in w.iter_mut().enumerate() {
        *ws = get(tb - 2 - s);
    }
    for t in (0..tb).rev() {
        let x = cur;
        emit(t, x);
        let ct = &c[2 * K * t..2 * K * (t + 1)];
        for l in 0..2 {
            cur[l] = w[0][l] - ct[l] * x[l];
        }
        for q in 0..K - 1 {
            for l in 0..2 {
                w[q][l] = w[q + 1][l] - ct[2 * q + 2 + l] * x[l];
            }
        }
        w[K - 1] = if t > K { get(t - 1 - K) } else { [0.0; 2] };
    }
}

/// The two-chain bulk recurrences with both lanes in one 128-bit register and one fused
/// multiply-add per band entry.
///
/// Each pair step of the forward elimination and of the back substitution has a loop-carried
/// dependency `x_{t+1} = w − c·x_t`: as a multiply then a subtraction it costs the sum of both
/// latencies per step, as one `vfnmadd` one latency. The portable kernels cannot use it (Rust
/// never contracts `w − c·x` on its own, and with `f64::mul_add` LLVM packs two pairs into one
/// 256-bit register with lane shuffles on the dependency chain). With FMA the computed
/// solution differs from the portable kernels' by rounding only (one rounding per entry
/// instead of two); it is the same on every CPU that has FMA.
mod pairs_fma {
    /// Whether this CPU runs the kernels of this module.
    pub(super) fn available() -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            // The VEX-encoded FMA instructions also need the OS to save AVX state, which
            // the "avx" check includes.
            std::arch::is_x86_feature_detected!("avx") && std::arch::is_x86_feature_detected!("fma")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    #[cfg(target_arch = "x86_64")]
    pub(super) use kernels::*;

    #[cfg(target_arch = "x86_64")]
    mod kernels {
        use std::arch::x86_64::{
            __m128d, _mm_add_pd, _mm_fnmadd_pd, _mm_loadu_pd, _mm_mul_pd, _mm_setzero_pd,
            _mm_storeu_pd,
        };

        /// Forward elimination as [`super::super::fwd_bulk`] (`c`: `2k + 2` entries per pair,
        /// `b`: `2·tf + 2k` entries, `1 ≤ k ≤ 6`).
        ///
        /// # Safety
        /// The CPU must support FMA.
        #[target_feature(enable = "fma")]
        pub(in super::super) unsafe fn fwd(c: &[f64], b: &mut [f64], k: usize) {
            let tf = c.len() / (2 * k + 2);
            assert!(
                (1..=6).contains(&k) && c.len() == (2 * k + 2) * tf && b.len() == 2 * tf + 2 * k
            );
            let (c, b) = (c.as_ptr(), b.as_mut_ptr());
            // SAFETY: the lengths were asserted above (see `fwd_k`).
            unsafe { with_lane_bandwidth!(k, fwd_k(c, b, tf)) }
        }

        /// # Safety
        /// FMA; `c` valid for `(2K + 2)·tf` reads, `b` for `2·tf + 2K` reads and writes.
        #[inline(always)]
        unsafe fn fwd_k<const K: usize>(c: *const f64, b: *mut f64, tf: usize) {
            // SAFETY (all pointer accesses): pair t reads c[(2K+2)t..(2K+2)(t+1)] and
            // b[2t+2K..2t+2K+2] and writes b[2t..2t+2], t < tf (caller's contract).
            unsafe {
                let mut w = [_mm_setzero_pd(); K];
                for (q, wq) in w.iter_mut().enumerate() {
                    *wq = _mm_loadu_pd(b.add(2 * q));
                }
                for t in 0..tf {
                    let ct = c.add((2 * K + 2) * t);
                    let x = w[0];
                    _mm_storeu_pd(b.add(2 * t), _mm_mul_pd(x, _mm_loadu_pd(ct.add(2 * K))));
                    for q in 0..K - 1 {
                        w[q] = _mm_fnmadd_pd(_mm_loadu_pd(ct.add(2 * q)), x, w[q + 1]);
                    }
                    w[K - 1] = _mm_fnmadd_pd(
                        _mm_loadu_pd(ct.add(2 * K - 2)),
                        x,
                        _mm_loadu_pd(b.add(2 * t + 2 * K)),
                    );
                }
                for (q, wq) in w.iter().enumerate() {
                    _mm_storeu_pd(b.add(2 * tf + 2 * q), *wq);
                }
            }
        }

        /// Back substitution as [`super::super::bwd_bulk`] (`c`: `2K` entries per pair, `b`:
        /// `2·tb` entries, `tb > K`); with `add_twice` the solution is not stored but added
        /// twice to `x` instead (`x` then has `2·tb` entries).
        ///
        /// # Safety
        /// The CPU must support FMA; `b` and `x` are valid for `2·tb` entries, `x` only read
        /// and written when `add_twice`, `b` only written when not.
        #[inline(always)]
        unsafe fn bwd_k<const K: usize>(c: &[f64], b: *mut f64, x: *mut f64, add_twice: bool) {
            let tb = c.len() / (2 * K);
            assert!(c.len() == 2 * K * tb && tb > K);
            let c = c.as_ptr();
            // SAFETY (all pointer accesses): pair t reads c[2Kt..2K(t+1)] and b[2(t−1−K)..]
            // (when t > K) and reads/writes b or x at [2t..2t+2], t < tb (caller's contract).
            unsafe {
                let at = |q: usize| _mm_loadu_pd(b.add(2 * q));
                let mut cur = at(tb - 1);
                let mut w = [_mm_setzero_pd(); K];
                for (s, ws) in w.iter_mut().enumerate() {
                    *ws = at(tb - 2 - s);
                }
                for t in (0..tb).rev() {
                    let ct = c.add(2 * K * t);
                    let s: __m128d = cur;
                    if add_twice {
                        let xt = x.add(2 * t);
                        _mm_storeu_pd(xt, _mm_add_pd(_mm_loadu_pd(xt), _mm_add_pd(s, s)));
                    } else {
                        _mm_storeu_pd(b.add(2 * t), s);
                    }
                    cur = _mm_fnmadd_pd(_mm_loadu_pd(ct), s, w[0]);
                    for q in 0..K - 1 {
                        w[q] = _mm_fnmadd_pd(_mm_loadu_pd(ct.add(2 * q + 2)), s, w[q + 1]);
                    }
                    w[K - 1] = if t > K {
                        at(t - 1 - K)
                    } else {
                        _mm_setzero_pd()
                    };
                }
            }
        }

        /// # Safety
        /// FMA, and the pointer contract of [`bwd_k`].
        #[inline(always)]
        unsafe fn bwd_dispatch(k: usize, c: &[f64], b: *mut f64, x: *mut f64, add_twice: bool) {
            // SAFETY: forwarded contract.
            unsafe { with_lane_bandwidth!(k, bwd_k(c, b, x, add_twice)) }
        }

        /// # Safety
        /// The CPU must support FMA.
        #[target_feature(enable = "fma")]
        pub(in super::super) unsafe fn bwd(c: &[f64], b: &mut [f64], k: usize) {
            assert!((1..=6).contains(&k) && b.len() * k == c.len());
            // SAFETY: `b` has the 2·tb entries `bwd_k` accesses; `x` is not used.
            unsafe { bwd_dispatch(k, c, b.as_mut_ptr(), std::ptr::null_mut(), false) }
        }

        /// # Safety
        /// The CPU must support FMA.
        #[target_feature(enable = "fma")]
        pub(in super::super) unsafe fn bwd_add_twice(
            c: &[f64],
            b: &[f64],
            x: &mut [f64],
            k: usize,
        ) {
            assert!((1..=6).contains(&k) && b.len() * k == c.len() && x.len() == b.len());
            // SAFETY: `b` (only read) and `x` have the 2·tb entries `bwd_k` accesses.
            unsafe { bwd_dispatch(k, c, b.as_ptr().cast_mut(), x.as_mut_ptr(), true) }
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Random diagonally dominant band matrix (bandwidths `kl`, `ku`), deterministic.
    fn band(n: usize, kl: usize, ku: usize, seed: u64) -> Csr {
        let mut s = seed;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let mut t = Vec::new();
        for i in 0..n {
            t.push((i, i, 1.0 + 0.1 * rnd()));
            for o in 1..=kl.min(i) {
                t.push((i, i - o, 0.05 * rnd()));
            }
            for o in 1..=ku.min(n - 1 - i) {
                t.push((i, i + o, 0.05 * rnd()));
            }
        }
        Csr::from_triplets("band", n, n, t).unwrap()
    }

    fn solve(lu: &BandLu, b: &[f64]) -> Vec<f64> {
        let mut bp = vec![0.0; lu.padded_len()];
        let off = lu.pad_offset();
        bp[off..off + b.len()].copy_from_slice(b);
        lu.solve_padded(&mut bp);
        assert!(bp[..off]
            .iter()
            .chain(&bp[off + b.len()..])
            .all(|&v| v == 0.0));
        bp[off..off + b.len()].to_vec()
    }

    #[test]
    fn fused_midpoint_update_matches_solve_then_update() {
        for (n, twisted) in [(120, true), (121, true), (40, false)] {
            let a = band(n, 3, 3, 9);
            let a = if twisted {
                let perm = twist(&(0..n).collect::<Vec<_>>());
                a.permute_sym(&inverse_perm(&perm))
            } else {
                a
            };
            let lu = BandLu::factor("band", &a).unwrap();
            assert_eq!(lu.two_chain(), twisted);
            let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.3).sin()).collect();
            let s = solve(&lu, &b);
            let x0: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos()).collect();
            let mut x = x0.clone();
            let mut bp = vec![0.0; lu.padded_len()];
            let off = lu.pad_offset();
            bp[off..off + n].copy_from_slice(&b);
            lu.solve_add_twice(&mut bp, &mut x);
            assert!(bp[..off].iter().chain(&bp[off + n..]).all(|&v| v == 0.0));
            for i in 0..n {
                // Same operations in the same order as solve-then-update: bit-identical.
                assert_eq!(x[i], x0[i] + 2.0 * s[i], "n = {n}, i = {i}");
            }
        }
    }

    #[test]
    fn fma_and_portable_two_chain_kernels_agree_to_rounding() {
        for kb in [1, 3, 4, 6] {
            fma_and_portable_agree(200, kb);
        }
    }

    fn fma_and_portable_agree(n: usize, kb: usize) {
        let a = band(n, kb, kb, 5);
        let perm = twist(&(0..n).collect::<Vec<_>>());
        let lu = BandLu::factor("twisted", &a.permute_sym(&inverse_perm(&perm))).unwrap();
        assert!(lu.two_chain());
        let mut portable = lu.clone();
        portable.pairs.as_mut().unwrap().fma = false;
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).cos()).collect();
        let (s, s0) = (solve(&lu, &b), solve(&portable, &b));
        for i in 0..n {
            assert!(
                (s[i] - s0[i]).abs() <= 1e-14 * (1.0 + s0[i].abs()),
                "i = {i}"
            );
        }
        // The fused update uses the same kernels as the plain solve on either path.
        for f in [&lu, &portable] {
            let mut x = vec![1.0; n];
            let mut bp = vec![0.0; f.padded_len()];
            let off = f.pad_offset();
            bp[off..off + n].copy_from_slice(&b);
            f.solve_add_twice(&mut bp, &mut x);
            let s = solve(f, &b);
            assert!((0..n).all(|i| x[i] == 1.0 + 2.0 * s[i]));
        }
    }

    #[test]
    fn two_chain_kernels_solve_the_twisted_system() {
        for &(n, kl, ku) in &[
            (100, 3, 3),
            (101, 3, 3),
            (57, 2, 3),
            (64, 1, 1),
            (40, 3, 2),
            (120, 4, 4),
            (121, 5, 4),
            (150, 6, 6),
            (90, 4, 2),
        ] {
            let a = band(n, kl, ku, n as u64);
            let perm = twist(&(0..n).collect::<Vec<_>>());
            let at = a.permute_sym(&inverse_perm(&perm));
            let lu = BandLu::factor("twisted", &at).unwrap();
            assert!(
                lu.two_chain() && !lu.pivoted(),
                "n = {n}: pair kernels not used"
            );
            // Lane b runs the band backwards: its lower and upper bandwidths are swapped.
            let k = kl.max(ku);
            assert_eq!(lu.factor_bandwidths(), (k, k), "n = {n}");
            // Reference: the plain band factorization of the untwisted matrix.
            let lu0 = BandLu::factor("band", &a).unwrap();
            assert!(!lu0.two_chain());
            let b: Vec<f64> = (0..n).map(|i| ((i * 37 % 17) as f64 - 8.0) / 3.0).collect();
            let bt: Vec<f64> = perm.iter().map(|&p| b[p]).collect();
            let xt = solve(&lu, &bt);
            let x0 = solve(&lu0, &b);
            let mut ax = vec![0.0; n];
            a.matvec(&x0, &mut ax);
            for i in 0..n {
                assert!((xt[i] - x0[perm[i]]).abs() <= 1e-14 * (1.0 + x0[perm[i]].abs()));
                assert!((ax[i] - b[i]).abs() <= 1e-13);
            }
        }
    }
}
