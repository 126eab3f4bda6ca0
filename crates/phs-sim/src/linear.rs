//! Implicit midpoint for the linear closed loop (plant of eq. (1) + observer (3) + law (4)).
//!
//! With `z = (x, x̂)`, the loop is `ż = A_cl z + B_r r` with
//!
//! ```text
//! A_cl = ⎡ A − BDC        −BK     ⎤     B_r = ⎡ B   ⎤     A = (J − R)Q,  C = BᵀQ,
//!        ⎣ (G_y − G_u D)C  F − G_uK ⎦           ⎣ G_u ⎦
//! ```
//!
//! and the implicit midpoint rule (Trenchant et al. 2018) reads, with `h = Δt/2`,
//! `(I − hA_cl) z_{k+1} = (I + hA_cl) z_k + Δt B_r r_{k+½}`, equivalently
//!
//! ```text
//! M z_{k+½} = z_k + h B_r r_{k+½},   z_{k+1} = 2 z_{k+½} − z_k,   M = I − hA_cl.
//! ```
//!
//! `M` is factorized once. Its plant block `M_pp = I − h(J − R − BDBᵀ)Q` is sparse and, after a
//! reverse Cuthill–McKee ordering, banded: it gets a band LU with partial pivoting. The coupling
//! blocks `hBK` and `−h(G_y − G_uD)C` have rank `m`, so the controller is eliminated through the
//! dense `n_c×n_c` Schur complement `S = M_cc − W C M_pp⁻¹ hB K`, `W = −h(G_y − G_uD)`:
//!
//! ```text
//! s = M_pp⁻¹ a,   x̂_{k+½} = S⁻¹(b − W C s),   x_{k+½} = M_pp⁻¹(a − hB K x̂_{k+½}).
//! ```
//!
//! `C s` is needed before `s` itself: it is `Zᵀa` with the precomputed port response
//! `Z = M_pp⁻ᵀCᵀ`, so each step makes one band solve (with `hBKx̂_{k+½}` already on the port
//! rows of its right-hand side).
//!
//! **Increment form for the plant.** Writing `x_{k+½} = x_k + d` the plant rows become
//! `M_pp d + hBK x̂_{k+½} = h(A_p x_k + B r_{k+½})` with `A_p = (J − R − BDBᵀ)Q` (same matrix `M`,
//! right-hand side from one sparse product), and `x_{k+1} = x_k + 2d`. The fixed rounding errors
//! of the stored LU factors (e.g. `U(j,j) ≈ 1` carries a relative error `ε` that is the same at
//! every step) then act on the `O(h‖A‖)`-small increment instead of on the state: with the
//! direct form `x_{k+1} = 2x_{k+½} − x_k` a lossless chain drifts linearly by `≈ ε` per step
//! (`1.7e−11` after 1e5 steps), with the increment form by `≈ ε·h‖A‖` (`~1e−14`).
//!
//! This is an exact solve of the midpoint system (no splitting), so for a quadratic energy the
//! discrete balance `H_{k+1} − H_k = Δt(−e_{k+½}ᵀR e_{k+½} + u_{k+½}ᵀy_{k+½})` (`e = Qx`) holds to
//! rounding, and with `R = 0`, `u = 0` the energy is conserved.

use faer::Mat;
use phs_core::dense::inverse;

use crate::banded::{inverse_perm, rcm, twist, BandLu};
use crate::control::{colmajor, dot, gemv_acc, gemv_set, ControlLaw, Observer};
use crate::error::{invalid, Result, SimError};
use crate::plant::SparseLinearPlant;
use crate::record::{resolve, Node, Recording, Trackers, Trajectory};
use crate::reference::Reference;
use crate::sparse::{Csr, PairDia};

/// Plant size from which the twisted ordering (two-chain band solve) is used.
const TWIST_MIN_N: usize = 32;

/// A linear closed loop with its midpoint matrix factorized (build once, simulate many times).
#[derive(Debug, Clone)]
pub struct LinearClosedLoop {
    /// Plant in the internal (RCM) ordering.
    plant: SparseLinearPlant,
    perm: Vec<usize>,
    inv: Vec<usize>,
    observer: Observer,
    dt: f64,
    n: usize,
    nc: usize,
    m: usize,
    /// `K` (m×n_c) and `D` (m×m), column-major.
    k: Vec<f64>,
    d: Vec<f64>,
    lu: BandLu,
    /// `h A_p = h(J − R − BDBᵀ)Q` (internal ordering).
    hap: Csr,
    /// `h A_p` in pair-diagonal form when the ordering is twisted (the product of the step;
    /// [`Csr`] rows otherwise).
    hap_dia: Option<PairDia>,
    /// `hB` as (row, col, value) in internal ordering.
    hb: Vec<(usize, usize, f64)>,
    /// `C = BᵀQ` (m×n, internal ordering).
    c: Csr,
    /// `Z = M_pp⁻ᵀ Cᵀ` (n×m, column-major; `Zᵀa = C M_pp⁻¹ a`) and `Zᵀ hB` (m×m).
    z: Vec<f64>,
    zhb: Vec<f64>,
    /// `Z` vanishes (exactly, after the flush in [`LinearClosedLoop::new`]) from this index on.
    z_len: usize,
    /// `−S⁻¹W = h S⁻¹(G_y − G_u D)` (n_c×m, column-major).
    sw: Vec<f64>,
    /// `S⁻¹ h G_u` (n_c×m, column-major).
    sgu: Vec<f64>,
    /// `S⁻¹` (n_c×n_c, column-major).
    sinv: Vec<f64>,
    /// `F − G_u K` and `G_y − G_u D` (for [`LinearClosedLoop::a_cl_triplets`]).
    fk: Mat<f64>,
    gyd: Mat<f64>,
}

/// Reusable per-step buffers.
struct Work {
    /// Padded right-hand side / solution of the band solve (`a` lives at `off..off + n`).
    a: Vec<f64>,
    off: usize,
    mid: Vec<f64>,
    cs: Vec<f64>,
    xhm: Vec<f64>,
    kx: Vec<f64>,
}

impl Work {
    fn new(lu: &BandLu, n: usize, nc: usize, m: usize) -> Self {
        Self {
            a: vec![0.0; lu.padded_len()],
            off: lu.pad_offset(),
            mid: vec![0.0; n],
            cs: vec![0.0; m],
            xhm: vec![0.0; nc],
            kx: vec![0.0; m],
        }
    }
}

/// The plant in the internal ordering: `A_p = (J − R − BDBᵀ)Q` in the caller's ordering, the
/// RCM band ordering of `M_pp = I − hA_p` (twisted from [`TWIST_MIN_N`] states on, so that the
/// band solve runs as two independent recurrences, see `banded::Pairs`) and its inverse.
fn plant_ordering(
    plant: &SparseLinearPlant,
    d: &Mat<f64>,
    h: f64,
) -> (Csr, Csr, Vec<usize>, Vec<usize>) {
    let n = plant.n();
    let dm = Csr::from_dense(d.as_ref());
    let bdbt = plant.b.matmul(&dm).matmul(&plant.b.transpose());
    let ap = plant
        .j
        .add(1.0, &plant.r, -1.0)
        .add(1.0, &bdbt, -1.0)
        .matmul(&plant.q);
    let mpp0 = Csr::identity(n).add(1.0, &ap, -h);
    let perm = rcm(&mpp0);
    let perm = if n >= TWIST_MIN_N { twist(&perm) } else { perm };
    let inv = inverse_perm(&perm);
    (ap, mpp0, perm, inv)
}

/// `P = M_pp⁻¹ hB` (n×m, column-major), for the Schur complement only: the step solves with
/// `hBKx̂` moved to the right-hand side instead.
fn port_solve(lu: &BandLu, hb: &[(usize, usize, f64)], n: usize, m: usize) -> Vec<f64> {
    let mut p = vec![0.0; n * m];
    for &(i, j, v) in hb {
        p[j * n + i] += v;
    }
    let mut buf = vec![0.0; lu.padded_len()];
    let off = lu.pad_offset();
    for j in 0..m {
        buf[off..off + n].copy_from_slice(&p[j * n..(j + 1) * n]);
        lu.solve_padded(&mut buf);
        p[j * n..(j + 1) * n].copy_from_slice(&buf[off..off + n]);
    }
    p
}

/// The port response `Z = M_pp⁻ᵀ Cᵀ` (n×m, column-major, from a factorization of `M_ppᵀ`), so
/// that `C s = Zᵀa` is known before the band solve, and the length of its support.
///
/// `Z` decays geometrically along the chain away from the ports (for the 400-state beam-like
/// bench by ~1.6 decades per pair of the twisted ordering) and would underflow to subnormal
/// numbers, whose products cost ~100 cycles each on x86. Entries below ε² ≈ 4.9e−32 of their
/// column's largest one are set to zero: this perturbs the map a ↦ Zᵀa by at most
/// ε²‖Z‖_max‖a‖₁, sixteen orders of magnitude below the ε-level backward error of the band
/// solve that Zᵀa stands for, and the dot products then stop at the last nonzero entry
/// (`z_len`; 44 of 400 on that bench).
fn port_response(mpp: &Csr, c: &Csr, n: usize, m: usize, nc: usize) -> Result<(Vec<f64>, usize)> {
    let mut z = vec![0.0; n * m];
    if nc > 0 {
        let lut = BandLu::factor("transposed plant block", &mpp.transpose())?;
        let mut buf = vec![0.0; lut.padded_len()];
        let off = lut.pad_offset();
        for q in 0..m {
            let (ci, vi) = c.row(q);
            buf.iter_mut().for_each(|v| *v = 0.0);
            for (&i, &v) in ci.iter().zip(vi) {
                buf[off + i] = v;
            }
            lut.solve_padded(&mut buf);
            z[q * n..(q + 1) * n].copy_from_slice(&buf[off..off + n]);
        }
    }
    let tiny = f64::EPSILON * f64::EPSILON;
    for col in z.chunks_mut(n.max(1)) {
        let big = col.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for v in col.iter_mut() {
            if v.abs() < tiny * big {
                *v = 0.0;
            }
        }
    }
    let z_len = z
        .chunks(n.max(1))
        .map(|col| col.iter().rposition(|&e| e != 0.0).map_or(0, |i| i + 1))
        .max()
        .unwrap_or(0);
    Ok((z, z_len))
}

/// The controller's side of the elimination: `S = I − h(F − G_uK) − W (C P) K` with
/// `W = −h(G_y − G_uD)`, and what the step needs of it.
struct ControllerSchur {
    /// `S⁻¹`, `−S⁻¹W`, `S⁻¹ hG_u` (column-major; empty without a controller).
    sinv: Vec<f64>,
    sw: Vec<f64>,
    sgu: Vec<f64>,
    /// `F − G_u K` and `G_y − G_u D`.
    fk: Mat<f64>,
    gyd: Mat<f64>,
}

/// [`ControllerSchur`] from the observer, the gains, `C` and `P = M_pp⁻¹ hB` (n×m).
fn controller_schur(
    observer: &Observer,
    (k, d): (&Mat<f64>, &Mat<f64>),
    c: &Csr,
    (p, n): (&[f64], usize),
    h: f64,
) -> Result<ControllerSchur> {
    let (nc, m) = (observer.n(), observer.m());
    let gud = phs_core::dense::matmul(observer.g_u.as_ref(), d.as_ref());
    let wmat = Mat::from_fn(nc, m, |i, j| -h * (observer.g_y[(i, j)] - gud[(i, j)]));
    let hgu = Mat::from_fn(nc, m, |i, j| h * observer.g_u[(i, j)]);
    // C P (m×m).
    let mut cp = Mat::<f64>::zeros(m, m);
    for jj in 0..m {
        let col = &p[jj * n..(jj + 1) * n];
        for i in 0..m {
            let (ci, vi) = c.row(i);
            cp[(i, jj)] = ci.iter().zip(vi).map(|(&q, &v)| v * col[q]).sum();
        }
    }
    let guk = phs_core::dense::matmul(observer.g_u.as_ref(), k.as_ref());
    let wcpk = phs_core::dense::matmul3(wmat.as_ref(), cp.as_ref(), k.as_ref());
    let s = Mat::from_fn(nc, nc, |i, j| {
        let id = if i == j { 1.0 } else { 0.0 };
        id - h * (observer.f[(i, j)] - guk[(i, j)]) - wcpk[(i, j)]
    });
    let fk = Mat::from_fn(nc, nc, |i, j| observer.f[(i, j)] - guk[(i, j)]);
    let gyd = Mat::from_fn(nc, m, |i, j| observer.g_y[(i, j)] - gud[(i, j)]);
    let (sinv, sw, sgu) = if nc > 0 {
        let si = inverse("controller Schur complement S", s.as_ref())?;
        if !si.norm_max().is_finite() {
            return Err(SimError::Singular {
                what: "controller Schur complement S".into(),
                detail: "its inverse is not finite".into(),
            });
        }
        let sw = phs_core::dense::matmul(si.as_ref(), wmat.as_ref());
        let sgu = phs_core::dense::matmul(si.as_ref(), hgu.as_ref());
        let sw = Mat::from_fn(nc, m, |i, j| -sw[(i, j)]);
        (
            colmajor(si.as_ref()),
            colmajor(sw.as_ref()),
            colmajor(sgu.as_ref()),
        )
    } else {
        (Vec::new(), Vec::new(), Vec::new())
    };
    Ok(ControllerSchur {
        sinv,
        sw,
        sgu,
        fk,
        gyd,
    })
}

impl LinearClosedLoop {
    /// Builds the loop `plant + observer + law` for step `dt` and factorizes `I − (dt/2)A_cl`:
    /// the plant's band ordering and LU, the port solve `P = M_pp⁻¹hB`, the port response `Z`,
    /// and the controller's Schur complement.
    pub fn new(
        plant: &SparseLinearPlant,
        observer: Observer,
        law: &ControlLaw,
        dt: f64,
    ) -> Result<Self> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(invalid("dt", format!("{dt} is not a positive finite step")));
        }
        let (n, m, nc) = (plant.n(), plant.m(), observer.n());
        if observer.m() != m {
            return Err(invalid(
                "observer",
                format!("has {} ports, the plant has m = {m}", observer.m()),
            ));
        }
        let (k, d) = law.gains(m, nc)?;
        let h = 0.5 * dt;
        let (ap, mpp0, perm, inv) = plant_ordering(plant, &d, h);
        let pl = SparseLinearPlant {
            j: plant.j.permute_sym(&inv),
            r: plant.r.permute_sym(&inv),
            q: plant.q.permute_sym(&inv),
            b: plant.b.permute_rows(&inv),
        };
        let mpp = mpp0.permute_sym(&inv);
        let hap = ap.permute_sym(&inv).add(h, &Csr::identity(n), 0.0);
        let lu = BandLu::factor("plant block I − (dt/2)(J − R − BDBᵀ)Q", &mpp)?;
        let hb: Vec<_> = pl.b.triplets().map(|(i, j, v)| (i, j, h * v)).collect();
        let c = pl.b.transpose().matmul(&pl.q);
        let p = port_solve(&lu, &hb, n, m);
        let (z, z_len) = port_response(&mpp, &c, n, m, nc)?;
        let mut zhb = vec![0.0; m * m];
        for &(i, j, v) in &hb {
            for q in 0..m {
                zhb[j * m + q] += z[q * n + i] * v;
            }
        }
        let cs = controller_schur(&observer, (&k, &d), &c, (&p, n), h)?;
        Ok(Self {
            plant: pl,
            perm,
            inv,
            dt,
            n,
            nc,
            m,
            k: colmajor(k.as_ref()),
            d: colmajor(d.as_ref()),
            lu,
            hap_dia: if n >= TWIST_MIN_N {
                PairDia::from_csr(&hap)
            } else {
                None
            },
            hap,
            hb,
            c,
            z,
            zhb,
            z_len,
            sw: cs.sw,
            sgu: cs.sgu,
            sinv: cs.sinv,
            fk: cs.fk,
            gyd: cs.gyd,
            observer,
        })
    }

    /// The closed-loop matrices `(A_cl, B_r)` as triplets over `z = (x, x̂)` in the caller's
    /// plant ordering (for baselines and eigen-analysis; not used by the stepper).
    #[allow(clippy::type_complexity)]
    pub fn a_cl_triplets(&self) -> (Vec<(usize, usize, f64)>, Vec<(usize, usize, f64)>) {
        let (n, nc, m) = (self.n, self.nc, self.m);
        let h = 0.5 * self.dt;
        let p = &self.perm;
        let mut a: Vec<(usize, usize, f64)> = self
            .hap
            .triplets()
            .map(|(i, j, v)| (p[i], p[j], v / h))
            .collect();
        let mut br = Vec::new();
        for &(i, j, v) in &self.hb {
            br.push((p[i], j, v / h));
            for c in 0..nc {
                a.push((p[i], n + c, -(v / h) * self.k[c * m + j]));
            }
        }
        for i in 0..nc {
            for q in 0..m {
                let (ci, vi) = self.c.row(q);
                for (&col, &v) in ci.iter().zip(vi) {
                    a.push((n + i, p[col], self.gyd[(i, q)] * v));
                }
            }
            for j in 0..nc {
                a.push((n + i, n + j, self.fk[(i, j)]));
            }
            for j in 0..m {
                br.push((n + i, j, self.observer.g_u[(i, j)]));
            }
        }
        (a, br)
    }

    /// Time step.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// `(n, n_c, m)`.
    pub fn dims(&self) -> (usize, usize, usize) {
        (self.n, self.nc, self.m)
    }
    /// `(k_l, k_u)` of the band LU factors of the plant block (after RCM ordering).
    pub fn plant_factor_bandwidths(&self) -> (usize, usize) {
        self.lu.factor_bandwidths()
    }
    /// Kernel of the plant block's band solve: `"two-chain"` (twisted ordering, two
    /// independent recurrences) or `"band"` (one band recurrence, or pivoted).
    pub fn plant_solve_kernel(&self) -> &'static str {
        if self.lu.two_chain() {
            "two-chain"
        } else {
            "band"
        }
    }
    /// Storage of the plant product `hA_p x` in the step: `"pair-diagonal"` (twisted
    /// ordering of a band) or `"csr"` (compressed rows).
    pub fn plant_product_storage(&self) -> &'static str {
        if self.hap_dia.is_some() {
            "pair-diagonal"
        } else {
            "csr"
        }
    }
    /// Whether the band LU of the plant block needed row interchanges.
    pub fn plant_factor_pivoted(&self) -> bool {
        self.lu.pivoted()
    }

    /// One midpoint step in internal ordering: `(x, x̂) ← (x_{k+1}, x̂_{k+1})`; leaves
    /// `x̂_{k+½}` in `w.xhm` and, if `want_mid`, `x_{k+½}` in `w.mid`.
    ///
    /// With `a = h(A_p x_k + B r)`, `s = M_pp⁻¹ a`: `x̂_{k+½} = S⁻¹x̂_k + S⁻¹hG_u r −
    /// S⁻¹W C(x_k + s)` (the Schur complement solve with `S⁻¹` applied to each term), where
    /// `C s = Zᵀa`, `Z = M_pp⁻ᵀCᵀ`, is taken as soon as `a` is formed — so the controller
    /// half-step and `kx = K x̂_{k+½}` are known before the band solve. The plant rows then
    /// read `M_pp d = a − hB kx` (a change of the `m` port entries of `a`), and
    /// `x_{k+1} = x_k + 2d` is applied inside the back substitution as each `d_j` becomes final
    /// ([`BandLu::solve_add_twice`]).
    #[inline]
    fn step(
        &self,
        x: &mut [f64],
        xh: &mut [f64],
        r: &[f64],
        rzero: bool,
        w: &mut Work,
        want_mid: bool,
    ) {
        let (n, nc, m) = (self.n, self.nc, self.m);
        let off = w.off;
        if nc > 0 {
            // a = h A_p x and cs = Zᵀa (= C M_pp⁻¹ a, the port outputs of the solve)
            self.plant_product(x, &mut w.a[off..off + n]);
            self.port_dots(&w.a[off..off + n], &mut w.cs);
            // cs = C(x + s) = Cx + Zᵀ(h A_p x) + Zᵀ hB r
            for i in 0..m {
                let (ci, vi) = self.c.row(i);
                w.cs[i] += ci.iter().zip(vi).map(|(&q, &v)| v * x[q]).sum::<f64>();
            }
            // x̂_{k+½} = S⁻¹x̂ + S⁻¹hG_u r − S⁻¹W cs, kx = K x̂_{k+½}
            gemv_set(&self.sinv, nc, xh, &mut w.xhm);
            if !rzero {
                gemv_acc(&self.zhb, m, r, &mut w.cs);
                gemv_acc(&self.sgu, nc, r, &mut w.xhm);
            }
            gemv_acc(&self.sw, nc, &w.cs, &mut w.xhm);
            w.kx.iter_mut().for_each(|v| *v = 0.0);
            gemv_acc(&self.k, m, &w.xhm, &mut w.kx);
            for (o, &v) in xh.iter_mut().zip(&w.xhm) {
                *o = 2.0 * v - *o;
            }
        } else {
            self.plant_product(x, &mut w.a[off..off + n]);
            w.kx.iter_mut().for_each(|v| *v = 0.0);
        }
        // a += h B (r − kx): the reference and the controller's action on the plant rows
        for &(i, j, v) in &self.hb {
            let uj = if rzero { -w.kx[j] } else { r[j] - w.kx[j] };
            w.a[off + i] += v * uj;
        }
        // d = M_pp⁻¹ a, x ← x + 2d (and x_{k+½} = x + d)
        if !want_mid {
            self.lu.solve_add_twice(&mut w.a, x);
            return;
        }
        self.lu.solve_padded(&mut w.a);
        for ((o, mo), &d) in x.iter_mut().zip(&mut w.mid).zip(&w.a[off..off + n]) {
            *mo = *o + d;
            *o += 2.0 * d;
        }
    }

    /// `a = hA_p x` (pair-diagonal storage where available, else compressed rows).
    #[inline]
    fn plant_product(&self, x: &[f64], a: &mut [f64]) {
        match &self.hap_dia {
            Some(pd) => pd.matvec(x, a),
            None => self.hap.matvec(x, a),
        }
    }

    /// `cs = Zᵀa` over the support of `Z`.
    #[inline]
    fn port_dots(&self, a: &[f64], cs: &mut [f64]) {
        let (n, len) = (self.n, self.z_len);
        for (q, cq) in cs.iter_mut().enumerate() {
            *cq = dot(&self.z[q * n..q * n + len], &a[..len]);
        }
    }

    /// Node quantities `y = Cx`, `u = r − Kx̂ − Dy`.
    fn node_io(&self, x: &[f64], xh: &[f64], r: &[f64], u: &mut [f64], y: &mut [f64]) {
        for (i, yi) in y.iter_mut().enumerate() {
            let (ci, vi) = self.c.row(i);
            *yi = ci.iter().zip(vi).map(|(&q, &v)| v * x[q]).sum();
        }
        u.copy_from_slice(r);
        for (i, ui) in u.iter_mut().enumerate() {
            for j in 0..self.nc {
                *ui -= self.k[j * self.m + i] * xh[j];
            }
            for j in 0..self.m {
                *ui -= self.d[j * self.m + i] * y[j];
            }
        }
    }

    /// Discrete power-balance residual of a step with midpoint `(xm, xhm)`, reference `rm`.
    fn balance(&self, h0: f64, h1: f64, xm: &[f64], xhm: &[f64], rm: &[f64]) -> f64 {
        let (mut u, mut y) = (vec![0.0; self.m], vec![0.0; self.m]);
        self.node_io(xm, xhm, rm, &mut u, &mut y);
        let supplied: f64 = u.iter().zip(&y).map(|(a, b)| a * b).sum();
        h1 - h0 - self.dt * (supplied - self.plant.dissipation(xm))
    }

    /// Simulates `n_steps` midpoint steps from `(x(0), x̂(0)) = (x0, xhat0)` (plant state in
    /// the plant's own ordering) and records `rec` at `t_k = k·Δt` for `k ≡ 0 mod every`.
    /// The reference is sampled at the midpoints `t_{k+½}`.
    pub fn simulate(
        &self,
        x0: &[f64],
        xhat0: &[f64],
        n_steps: usize,
        reference: &Reference,
        rec: &Recording,
    ) -> Result<Trajectory> {
        let (n, nc, m) = (self.n, self.nc, self.m);
        if x0.len() != n || x0.iter().any(|v| !v.is_finite()) {
            return Err(invalid(
                "x0",
                format!("needs {n} finite entries, got {}", x0.len()),
            ));
        }
        if xhat0.len() != nc || xhat0.iter().any(|v| !v.is_finite()) {
            return Err(invalid(
                "xhat0",
                format!("needs {nc} finite entries, got {}", xhat0.len()),
            ));
        }
        reference.check(m)?;
        let inv = &self.inv;
        let probes = resolve(rec, n, nc, m, self.observer.energy.is_some(), &|i| inv[i])?;
        let need_balance = probes
            .iter()
            .any(|p| matches!(p, crate::record::Resolved::Balance));
        let mut x: Vec<f64> = self.perm.iter().map(|&p| x0[p]).collect();
        let mut xh = xhat0.to_vec();
        let mut w = Work::new(&self.lu, n, nc, m);
        let rzero = reference.is_zero();
        let mut r = vec![0.0; m];
        let (mut u, mut y) = (vec![0.0; m], vec![0.0; m]);
        let mut traj = Trajectory::with_names(
            rec.probes.iter().map(|p| p.name.clone()),
            n_steps / rec.every + 1,
        );
        let mut xprev = vec![0.0; if need_balance { n } else { 0 }];
        let mut trackers = Trackers::new(rec, &probes)?;
        // One node evaluation for the recording (when `traj` is given) and the trackers (every
        // step); what no consumer reads is not computed.
        let mut observe = |k: usize,
                           x: &[f64],
                           xh: &[f64],
                           balance: f64,
                           traj: Option<&mut Trajectory>,
                           trackers: &mut Trackers| {
            let t = k as f64 * self.dt;
            let full = traj.is_some();
            if full || trackers.needs_io {
                reference.eval(t, &mut r);
                self.node_io(x, xh, &r, &mut u, &mut y);
            }
            let energy = full || trackers.needs_energy;
            let nd = Node {
                x,
                xh,
                u: &u,
                y: &y,
                r: &r,
                h: if energy {
                    self.plant.hamiltonian(x)
                } else {
                    f64::NAN
                },
                hc: if energy {
                    self.observer.energy_of(xh).unwrap_or(f64::NAN)
                } else {
                    f64::NAN
                },
                balance,
            };
            if let Some(traj) = traj {
                traj.push(t, &probes, &nd);
            }
            trackers.push(t, &probes, &nd);
        };
        observe(0, &x, &xh, 0.0, Some(&mut traj), &mut trackers);
        let mut rm = vec![0.0; m];
        for k in 0..n_steps {
            if !rzero {
                reference.eval((k as f64 + 0.5) * self.dt, &mut rm);
            }
            let rec_next = (k + 1) % rec.every == 0;
            if need_balance && rec_next {
                xprev.copy_from_slice(&x);
            }
            self.step(
                &mut x,
                &mut xh,
                &rm,
                rzero,
                &mut w,
                need_balance && rec_next,
            );
            if rec_next {
                if !x.iter().all(|v| v.is_finite()) {
                    return Err(SimError::InvalidState {
                        step: k,
                        time: k as f64 * self.dt,
                        detail: "non-finite plant state".into(),
                    });
                }
                let bal = if need_balance {
                    let h0 = self.plant.hamiltonian(&xprev);
                    let h1 = self.plant.hamiltonian(&x);
                    self.balance(h0, h1, &w.mid, &w.xhm, &rm)
                } else {
                    0.0
                };
                observe(k + 1, &x, &xh, bal, Some(&mut traj), &mut trackers);
            } else if !trackers.is_empty() {
                observe(k + 1, &x, &xh, 0.0, None, &mut trackers);
            }
        }
        traj.metrics = trackers.finish()?;
        Ok(traj)
    }

    /// Runs `n_steps` with `r ≡ 0` and returns only the final `(x, x̂)` (plant state in the
    /// plant's ordering) — the kernel timed by the benchmark.
    pub fn run_final(
        &self,
        x0: &[f64],
        xhat0: &[f64],
        n_steps: usize,
    ) -> Result<(Vec<f64>, Vec<f64>)> {
        let (n, nc, m) = (self.n, self.nc, self.m);
        if x0.len() != n || xhat0.len() != nc {
            return Err(invalid("x0/xhat0", format!("lengths must be {n} and {nc}")));
        }
        let mut x: Vec<f64> = self.perm.iter().map(|&p| x0[p]).collect();
        let mut xh = xhat0.to_vec();
        let mut w = Work::new(&self.lu, n, nc, m);
        let r = vec![0.0; m];
        for _ in 0..n_steps {
            self.step(&mut x, &mut xh, &r, true, &mut w, false);
        }
        let mut out = vec![0.0; n];
        for (i, &p) in self.perm.iter().enumerate() {
            out[p] = x[i];
        }
        Ok((out, xh))
    }
}
