//! Infeasible-start primal–dual path-following on the compiled [`Model`]: NT direction,
//! Mehrotra predictor–corrector, Schur complement on the `m` unknowns `y`.
//!
//! Pair of problems (`S`: slack of the LMI, `Z`: its multiplier):
//!
//! ```text
//! (D)  max bᵀy   s.t.  S = C + 𝒜ᵀ(y) ⪰ 0
//! (P)  min ⟨C, Z⟩ s.t.  𝒜(Z) = −b,  Z ⪰ 0          gap  ⟨C, Z⟩ − bᵀy = ⟨S, Z⟩ ≥ 0
//! ```
//!
//! Newton system with the NT point `W` (`W S W = Z`):
//! `ΔS = r_S + 𝒜ᵀ(Δy)`, `ΔZ = R_c − W ΔS W`, `M Δy = 𝒜(R_c − W r_S W) − r_p`, where
//! `r_S = C + 𝒜ᵀ(y) − S`, `r_p = −b − 𝒜(Z)`, `M = 𝒜(W 𝒜ᵀ(·) W)`.

use faer::Mat;

use super::dense::{
    chol, chol_in_place, chol_solve_in_place, fro, inner, lambda_min, mm, solve_lt, svd_u, sym, wrw,
};
use super::model::Model;
use super::settings::StructuredSettings;
use crate::progress::{Iteration, Progress};

/// How the iteration ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Exit {
    /// All tolerances met.
    Optimal,
    /// Stopped (stall / numerical trouble / iteration limit) with the reduced tolerances met.
    AlmostOptimal,
    /// `Z / (−⟨C, Z⟩)` is an approximate Farkas certificate of infeasibility of the LMI.
    Infeasible,
    /// `y / bᵀy` is an approximate improving ray.
    Unbounded,
    /// Feasibility objective: a point with a comfortable margin was reached.
    FeasiblePoint,
    MaxIterations,
    Numerical,
}

/// Final iterate and measures.
#[derive(Debug, Clone)]
pub(crate) struct IpmResult {
    pub exit: Exit,
    pub y: Vec<f64>,
    pub z: Vec<Mat<f64>>,
    pub iterations: u32,
    pub pres: f64,
    pub dres: f64,
    pub pobj: f64,
}

/// NT scaling of one block: `W = G Gᵀ`, `Gᵀ S G = G⁻¹ Z G⁻ᵀ = V = diag(λ)`.
struct Nt {
    w: Mat<f64>,
    g: Mat<f64>,
    ginv: Mat<f64>,
    lam: Vec<f64>,
}

/// `L_S = chol(S)`, `L_Z = chol(Z)`, `L_Sᵀ L_Z = U Σ Qᵀ`; `G = L_S⁻ᵀ U Σ^{1/2}`, `V = Σ`
/// (Todd–Toh–Tütüncü).
fn nt_scaling(s: &Mat<f64>, z: &Mat<f64>) -> Option<Nt> {
    let ls = chol(s.as_ref())?;
    let lz = chol(z.as_ref())?;
    let k = mm(ls.transpose(), lz.as_ref());
    let (sig, u) = svd_u(k.as_ref())?;
    if sig.iter().any(|&x| x <= 0.0) {
        return None;
    }
    let n = s.nrows();
    let us = Mat::from_fn(n, n, |i, j| u[(i, j)] * sig[j].sqrt());
    let g = solve_lt(ls.as_ref(), us.as_ref());
    let utls = mm(u.transpose(), ls.transpose());
    let ginv = Mat::from_fn(n, n, |i, j| utls[(i, j)] / sig[i].sqrt());
    let w = sym(mm(g.as_ref(), g.transpose()).as_ref());
    Some(Nt {
        w,
        g,
        ginv,
        lam: sig,
    })
}

/// Largest `α` with `V + α D ⪰ 0` (`V = diag(λ)`), `∞` if none.
fn max_step(lam: &[f64], d: &Mat<f64>) -> Option<f64> {
    let n = lam.len();
    let isq: Vec<f64> = lam.iter().map(|l| 1.0 / l.sqrt()).collect();
    let sc = Mat::from_fn(n, n, |i, j| isq[i] * d[(i, j)] * isq[j]);
    let lmin = lambda_min(sc.as_ref())?;
    Some(if lmin < 0.0 {
        -1.0 / lmin
    } else {
        f64::INFINITY
    })
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

fn blocks_inner(a: &[Mat<f64>], b: &[Mat<f64>]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| inner(x.as_ref(), y.as_ref()))
        .sum()
}

fn blocks_norm(a: &[Mat<f64>]) -> f64 {
    a.iter()
        .map(|x| fro(x.as_ref()).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Maximal preconditioned CG steps of a Schur solve (each costs two triangular solves with the
/// factor and one matrix-free product, `O(m²)` — small next to the `m³/3` factorization).
const CG_STEPS: usize = 25;

/// Iterations without progress (see `best_merit`) after which a point meeting the reduced
/// tolerances is returned as `AlmostOptimal`.
const STALL_ITERS: u32 = 5;

/// CG stops after this many steps without a new smallest residual.
const CG_PATIENCE: usize = 4;

/// The factored Schur complement (lower triangle of `l`) and the scalings it was built with.
struct Factored<'a> {
    /// Cholesky factor of the equilibrated `D⁻¹ M D⁻¹` (`D = diag(√M_ii)`), possibly shifted.
    l: &'a Mat<f64>,
    /// `1/√M_ii`.
    dinv: Vec<f64>,
    w: Vec<Mat<f64>>,
}

impl Factored<'_> {
    /// Solves `M Δy = rhs` with the factor: `Δy = D⁻¹ (L Lᵀ)⁻¹ D⁻¹ rhs`.
    fn solve(&self, rhs: &[f64]) -> Vec<f64> {
        let m = rhs.len();
        let mut x = Mat::from_fn(m, 1, |i, _| rhs[i] * self.dinv[i]);
        chol_solve_in_place(self.l.as_ref(), x.as_mut());
        (0..m).map(|i| x[(i, 0)] * self.dinv[i]).collect()
    }
}

/// Symmetric diagonal equilibration of the lower triangle of `M` in place: `M_ij ← M_ij/(d_i d_j)`
/// with `d_i = √M_ii` (unit diagonal), so that a diagonal shift of the Cholesky is relative to
/// each row's own size — near the optimum the `M_ii` span many orders of magnitude, and a shift
/// relative to `max M_ii` would swamp the small rows. Returns `1/d_i`.
pub(crate) fn equilibrate(mut a: faer::MatMut<'_, f64>) -> Vec<f64> {
    let m = a.nrows();
    let dinv: Vec<f64> = (0..m)
        .map(|i| {
            let d = a[(i, i)];
            if d > 0.0 && d.is_finite() {
                1.0 / d.sqrt()
            } else {
                1.0
            }
        })
        .collect();
    for j in 0..m {
        let col = a
            .as_mut()
            .col_mut(j)
            .try_as_col_major_mut()
            .expect("column-major")
            .as_slice_mut();
        let dj = dinv[j];
        for i in j..m {
            col[i] *= dinv[i] * dj;
        }
    }
    dinv
}

/// Runs the interior-point iteration; the time spent in the Schur complement's assembly and
/// Cholesky factorization is logged at the `debug` level.
pub(crate) fn run(model: &Model, st: &StructuredSettings, progress: &Progress) -> IpmResult {
    let mut timing = Timing::default();
    let t_start = std::time::Instant::now();
    let out = run_timed(model, st, progress, &mut timing);
    let total = t_start.elapsed().as_secs_f64();
    log::debug!(
        "structured: {total:.3} s (Schur assembly {:.3} s, Cholesky {:.3} s, other {:.3} s)",
        timing.assembly,
        timing.cholesky,
        total - timing.assembly - timing.cholesky
    );
    out
}

/// Seconds spent in the two dominant kernels.
#[derive(Default)]
struct Timing {
    assembly: f64,
    cholesky: f64,
}

/// Data of the model used by every iteration: the blocks' constant terms and the norms of the
/// stopping tests.
struct Data<'a> {
    model: &'a Model,
    c: Vec<Mat<f64>>,
    nb: usize,
    m: usize,
    n_cone: f64,
    norm_b: f64,
    b_inf: f64,
    c_inf: f64,
}

impl<'a> Data<'a> {
    fn new(model: &'a Model) -> Self {
        let c: Vec<Mat<f64>> = model.blocks.iter().map(|b| b.c.clone()).collect();
        let c_inf = c.iter().fold(0.0f64, |a, ck| a.max(ck.norm_max()));
        Data {
            model,
            nb: model.blocks.len(),
            m: model.m,
            n_cone: model.cone_dim() as f64,
            norm_b: norm(&model.b),
            b_inf: model.b.iter().fold(0.0f64, |a, x| a.max(x.abs())),
            c_inf,
            c,
        }
    }
}

/// The primal–dual iterate `(y, S, Z)`.
struct Iterate {
    y: Vec<f64>,
    s: Vec<Mat<f64>>,
    z: Vec<Mat<f64>>,
}

/// Initial point (SDPT3-like): `y = 0`, `S = ξ I`, `Z = ζ I` with
/// `ξ = max(10, √k, ‖C_k‖_F)`, `ζ = max(10, √k, ‖b‖_∞)`.
fn initial_point(d: &Data<'_>) -> Iterate {
    let mut s: Vec<Mat<f64>> = Vec::with_capacity(d.nb);
    let mut z: Vec<Mat<f64>> = Vec::with_capacity(d.nb);
    let bmax = d.model.b.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    for blk in &d.model.blocks {
        let k = blk.size();
        let xi = 10f64.max((k as f64).sqrt()).max(fro(blk.c.as_ref()));
        let zeta = 10f64.max((k as f64).sqrt()).max(bmax);
        s.push(Mat::<f64>::identity(k, k) * faer::Scale(xi));
        z.push(Mat::<f64>::identity(k, k) * faer::Scale(zeta));
    }
    Iterate {
        y: vec![0.0; d.m],
        s,
        z,
    }
}

/// Residuals, objectives and the stopping measures of one iterate.
struct Residuals {
    /// `𝒜ᵀ(y)` per block.
    lin_y: Vec<Mat<f64>>,
    /// `r_S = C + 𝒜ᵀ(y) − S`.
    r_s: Vec<Mat<f64>>,
    /// `𝒜(Z)`.
    adj_z: Vec<f64>,
    /// `r_p = −b − 𝒜(Z)`.
    r_p: Vec<f64>,
    pobj: f64,
    dobj: f64,
    mu: f64,
    pres: f64,
    dres: f64,
    /// Normalisation of the dual residual.
    dres_scale: f64,
    gap_abs: f64,
    rgap: f64,
}

/// Residuals and measures of `it`. Clarabel's normalisation (`res_primal`, `res_dual`,
/// `gap_rel` of Clarabel 0.11, with its `x, s, z, b, q` = our `y, S, Z, C, −b`): residuals
/// relative to the data's ∞-norm plus the iterates' norms, gap relative to the smaller objective.
fn residuals(d: &Data<'_>, it: &Iterate) -> Residuals {
    let model = d.model;
    let lin_y = model.lin(&it.y);
    let r_s: Vec<Mat<f64>> = (0..d.nb)
        .map(|k| &(&d.c[k] + &lin_y[k]) - &it.s[k])
        .collect();
    let adj_z = model.adj(&it.z);
    let r_p: Vec<f64> = (0..d.m).map(|i| -model.b[i] - adj_z[i]).collect();
    let pobj = dot(&model.b, &it.y);
    let dobj = blocks_inner(&d.c, &it.z);
    let sz = blocks_inner(&it.s, &it.z);
    let mu = sz / d.n_cone;
    let norm_y = norm(&it.y);
    let pres = blocks_norm(&r_s) / (d.c_inf + norm_y + blocks_norm(&it.s)).max(1.0);
    let dres_scale = (d.b_inf + norm_y + blocks_norm(&it.z)).max(1.0);
    let dres = norm(&r_p) / dres_scale;
    let gap_abs = (dobj - pobj).abs().max(sz.max(0.0));
    let rgap = gap_abs / pobj.abs().min(dobj.abs()).max(1.0);
    Residuals {
        lin_y,
        r_s,
        adj_z,
        r_p,
        pobj,
        dobj,
        mu,
        pres,
        dres,
        dres_scale,
        gap_abs,
        rgap,
    }
}

impl StructuredSettings {
    /// The reduced tolerances of an `AlmostOptimal` stop.
    fn reduced_ok(&self, r: &Residuals) -> bool {
        r.pres <= self.reduced_tol_feas
            && r.dres <= self.reduced_tol_feas
            && r.rgap <= self.reduced_tol_gap_rel
    }

    /// `AlmostOptimal` if the reduced tolerances are met, else `fallback`.
    fn almost_or(&self, r: &Residuals, fallback: Exit) -> Exit {
        if self.reduced_ok(r) {
            Exit::AlmostOptimal
        } else {
            fallback
        }
    }
}

/// The stopping tests on the measures of the current iterate, in order: non-finite measures,
/// optimality, infeasibility of the LMI (`Z/(−⟨C,Z⟩)` nearly satisfies `𝒜(Z) = 0`),
/// unboundedness (`y/bᵀy` an improving ray) and, for a feasibility objective, a point with a
/// comfortable margin.
fn termination(d: &Data<'_>, st: &StructuredSettings, it: &Iterate, r: &Residuals) -> Option<Exit> {
    if !(r.pobj.is_finite() && r.dobj.is_finite() && r.mu.is_finite()) {
        return Some(Exit::Numerical);
    }
    if r.pres <= st.tol_feas
        && r.dres <= st.tol_feas
        && (r.rgap <= st.tol_gap_rel || r.gap_abs <= st.tol_gap_abs)
    {
        return Some(Exit::Optimal);
    }
    if r.dobj < 0.0 && norm(&r.adj_z) / (-r.dobj) <= st.tol_infeas * (1.0 + d.norm_b) {
        return Some(Exit::Infeasible);
    }
    if r.pobj > 1.0 / st.tol_infeas && improving_ray(d, st, r) {
        return Some(Exit::Unbounded);
    }
    if comfortable_margin(d, it, r) {
        return Some(Exit::FeasiblePoint);
    }
    None
}

/// Whether `𝒜ᵀ(y)/bᵀy ⪰ −tol_infeas` on every block.
fn improving_ray(d: &Data<'_>, st: &StructuredSettings, r: &Residuals) -> bool {
    let lin_dir: Vec<Mat<f64>> = (0..d.nb)
        .map(|k| &r.lin_y[k] * faer::Scale(1.0 / r.pobj))
        .collect();
    let worst = lin_dir
        .iter()
        .map(|l| lambda_min(l.as_ref()).unwrap_or(f64::NEG_INFINITY))
        .fold(f64::INFINITY, f64::min);
    worst >= -st.tol_infeas
}

/// Feasibility objective (phase-I margin `τ`): whether every user block satisfies
/// `C + 𝒜ᵀ(y) + (τ − ½) I ≻ 0`.
fn comfortable_margin(d: &Data<'_>, it: &Iterate, r: &Residuals) -> bool {
    let Some(tv) = d.model.margin else {
        return false;
    };
    let toff = d.model.vars[tv].off();
    d.model.blocks.iter().enumerate().all(|(k, blk)| {
        if blk.user.is_none() {
            return true;
        }
        let kk = blk.size();
        let f = &(&d.c[k] + &r.lin_y[k])
            + &(Mat::<f64>::identity(kk, kk) * faer::Scale(it.y[toff] - 0.5));
        chol(f.as_ref()).is_some()
    })
}

/// Progress measure `max(pres, dres)/tol_feas ∨ rgap/tol_gap_rel` and the iterations since it
/// last fell by 10 %: near a degenerate optimum the Schur complement is too ill-conditioned for
/// further progress, and the iteration stops instead of running to `max_iter`.
struct StallMonitor {
    best_merit: f64,
    stalled: u32,
}

impl StallMonitor {
    /// Records the measures of one iteration; returns the iterations without progress.
    fn update(&mut self, st: &StructuredSettings, r: &Residuals) -> u32 {
        let merit = (r.pres.max(r.dres) / st.tol_feas).max(r.rgap / st.tol_gap_rel);
        if merit < 0.9 * self.best_merit {
            self.best_merit = merit;
            self.stalled = 0;
        } else {
            self.stalled += 1;
        }
        self.stalled
    }
}

/// The NT scaling of every block, `None` if a block has lost definiteness.
fn nt_scalings(it: &Iterate) -> Option<Vec<Nt>> {
    let nt_all: Vec<Option<Nt>> =
        it.s.iter()
            .zip(&it.z)
            .map(|(s, z)| nt_scaling(s, z))
            .collect();
    nt_all.into_iter().collect()
}

/// Assembles the Schur complement `M = 𝒜(W 𝒜ᵀ(·) W)` into `schur`, equilibrates it and factors
/// it in place, retrying with a diagonal shift `10⁻¹⁴·100^(attempt−1)` of the unit diagonal
/// (relative to every row) up to five times. Returns the equilibration `1/√M_ii`, or `None`
/// if no attempt factored.
fn factor_schur(
    model: &Model,
    w: &[Mat<f64>],
    schur: &mut Mat<f64>,
    timing: &mut Timing,
) -> Option<Vec<f64>> {
    let m = model.m;
    for attempt in 0..6 {
        let ta = std::time::Instant::now();
        model.assemble_schur(w, schur.as_mut());
        let dinv = equilibrate(schur.as_mut());
        timing.assembly += ta.elapsed().as_secs_f64();
        if attempt > 0 {
            let shift = 1e-14 * 100f64.powi(attempt - 1);
            for i in 0..m {
                schur[(i, i)] += shift;
            }
        }
        let tc = std::time::Instant::now();
        let ok = chol_in_place(schur.as_mut()).is_ok() && (0..m).all(|i| schur[(i, i)].is_finite());
        timing.cholesky += tc.elapsed().as_secs_f64();
        if attempt > 0 {
            log::debug!(
                "      Schur complement needed diagonal shift (attempt {attempt}, ok = {ok})"
            );
        }
        if ok {
            return Some(dinv);
        }
    }
    None
}

/// A search direction `(Δy, ΔS, ΔZ)`.
struct Direction {
    dy: Vec<f64>,
    ds: Vec<Mat<f64>>,
    dz: Vec<Mat<f64>>,
}

/// The Newton system of one iteration: the factored Schur complement and the residuals.
struct Newton<'a> {
    d: &'a Data<'a>,
    fac: Factored<'a>,
    r: &'a Residuals,
    /// CG target on `‖r_p − 𝒜(ΔZ)‖`: well below what the stopping test on the dual residual needs.
    target: f64,
}

impl Newton<'_> {
    /// `r_p − 𝒜(ΔZ)`.
    fn resid(&self, dz: &[Mat<f64>]) -> Vec<f64> {
        let adz = self.d.model.adj(dz);
        (0..self.d.m).map(|i| self.r.r_p[i] - adz[i]).collect()
    }

    /// The direction for the complementarity right-hand side `R_c`.
    ///
    /// The Schur system `M Δy = rhs` is solved by preconditioned conjugate gradients on the
    /// unshifted operator applied matrix-free, `M v = 𝒜(W 𝒜ᵀ(v) W)`, with the (possibly
    /// shifted) Cholesky factor as preconditioner. The residual is always the dual residual of
    /// the direction itself, `e = r_p − 𝒜(ΔZ) = rhs − M Δy` formed from the small `ΔZ` (no
    /// cancellation of large terms), and `Δy`, `ΔS = r_S + 𝒜ᵀ(Δy)`, `ΔZ = R_c − W ΔS W` are
    /// updated together. Without a shift the first step is the classical iterative refinement;
    /// with one, CG removes the few eigen-directions the shift distorted (each costs about one
    /// iteration) where plain refinement stalls.
    fn direction(&self, rc: &[Mat<f64>]) -> Direction {
        let (model, nb, m, fac, r_s) = (self.d.model, self.d.nb, self.d.m, &self.fac, &self.r.r_s);
        let t: Vec<Mat<f64>> = (0..nb)
            .map(|k| &rc[k] - &wrw(fac.w[k].as_ref(), r_s[k].as_ref()))
            .collect();
        let at = model.adj(&t);
        let rhs: Vec<f64> = (0..m).map(|i| at[i] - self.r.r_p[i]).collect();
        let dy = fac.solve(&rhs);
        let ldy = model.lin(&dy);
        let ds: Vec<Mat<f64>> = (0..nb).map(|k| &r_s[k] + &ldy[k]).collect();
        let dz: Vec<Mat<f64>> = (0..nb)
            .map(|k| sym((&rc[k] - &wrw(fac.w[k].as_ref(), ds[k].as_ref())).as_ref()))
            .collect();
        self.refine(Direction { dy, ds, dz })
    }

    /// Preconditioned CG on `M Δy = rhs` from `dir`; returns the iterate of smallest residual.
    fn refine(&self, dir: Direction) -> Direction {
        let (model, nb, fac) = (self.d.model, self.d.nb, &self.fac);
        let Direction {
            mut dy,
            mut ds,
            mut dz,
        } = dir;
        let mut since_best = 0;
        let mut r = self.resid(&dz);
        let mut rn = norm(&r);
        let mut best = (rn, dy.clone(), ds.clone(), dz.clone());
        let mut zr = fac.solve(&r);
        let mut rz = dot(&r, &zr);
        let mut pdir = zr.clone();
        for step in 0..CG_STEPS {
            log::trace!("      CG {step}: ‖r_p − 𝒜ΔZ‖ = {rn:.2e}");
            if rn <= self.target || !(rz > 0.0) {
                break;
            }
            let lp = model.lin(&pdir);
            let wlw: Vec<Mat<f64>> = (0..nb)
                .map(|k| wrw(fac.w[k].as_ref(), lp[k].as_ref()))
                .collect();
            let q = model.adj(&wlw);
            let pq = dot(&pdir, &q);
            if !(pq > 0.0) {
                break;
            }
            let alpha = rz / pq;
            for (yi, pi) in dy.iter_mut().zip(&pdir) {
                *yi += alpha * pi;
            }
            for k in 0..nb {
                ds[k] += &(&lp[k] * faer::Scale(alpha));
                dz[k] -= &(&wlw[k] * faer::Scale(alpha));
            }
            r = self.resid(&dz);
            rn = norm(&r);
            // CG minimises the error in the M-norm; ‖r‖ need not decrease monotonically.
            if rn < best.0 {
                best = (rn, dy.clone(), ds.clone(), dz.clone());
                since_best = 0;
            } else {
                since_best += 1;
                if since_best >= CG_PATIENCE {
                    break;
                }
            }
            zr = fac.solve(&r);
            let rz_new = dot(&r, &zr);
            let beta = rz_new / rz;
            rz = rz_new;
            for (pi, zi) in pdir.iter_mut().zip(&zr) {
                *pi = zi + beta * *pi;
            }
        }
        let (_, dy, ds, dz) = best;
        Direction { dy, ds, dz }
    }
}

/// The direction in the NT-scaled space: `ΔŜ = Gᵀ ΔS G`, `ΔẐ = G⁻¹ ΔZ G⁻ᵀ`.
fn scaled(nts: &[Nt], dir: &Direction) -> (Vec<Mat<f64>>, Vec<Mat<f64>>) {
    let dsh = nts
        .iter()
        .zip(&dir.ds)
        .map(|(nt, ds)| sym(mm(mm(nt.g.transpose(), ds.as_ref()).as_ref(), nt.g.as_ref()).as_ref()))
        .collect();
    let dzh = nts
        .iter()
        .zip(&dir.dz)
        .map(|(nt, dz)| {
            sym(mm(
                mm(nt.ginv.as_ref(), dz.as_ref()).as_ref(),
                nt.ginv.transpose(),
            )
            .as_ref())
        })
        .collect();
    (dsh, dzh)
}

/// Step length: the largest `(α_S, α_Z)` keeping `V + α ΔŜ ⪰ 0` and `V + α ΔẐ ⪰ 0` on every
/// block, `None` on a failed eigenvalue computation.
fn step_lengths(nts: &[Nt], dsh: &[Mat<f64>], dzh: &[Mat<f64>]) -> Option<(f64, f64)> {
    let per: Vec<Option<(f64, f64)>> = (0..nts.len())
        .map(|k| {
            Some((
                max_step(&nts[k].lam, &dsh[k])?,
                max_step(&nts[k].lam, &dzh[k])?,
            ))
        })
        .collect();
    let mut a_s = f64::INFINITY;
    let mut a_z = f64::INFINITY;
    for st in per {
        let (bs, bz) = st?;
        a_s = a_s.min(bs);
        a_z = a_z.min(bz);
    }
    Some((a_s, a_z))
}

/// Mehrotra's centring parameter `σ = (μ_aff/μ)^e` (`e = 3` after a long predictor step, else
/// 2) from the complementarity `μ_aff` reached by the affine steps.
fn centring(d: &Data<'_>, it: &Iterate, pred: &Direction, steps: (f64, f64), mu: f64) -> f64 {
    let a_s = steps.0.min(1.0);
    let a_z = steps.1.min(1.0);
    let mut mu_aff = 0.0;
    for k in 0..d.nb {
        let sk = &it.s[k] + &(&pred.ds[k] * faer::Scale(a_s));
        let zk = &it.z[k] + &(&pred.dz[k] * faer::Scale(a_z));
        mu_aff += inner(sk.as_ref(), zk.as_ref());
    }
    mu_aff /= d.n_cone;
    let expon = if a_s.min(a_z) > 0.3 { 3.0 } else { 2.0 };
    (mu_aff.max(0.0) / mu).powf(expon).clamp(0.0, 1.0)
}

/// Corrector right-hand side: `V∘(ΔẐ + ΔŜ) = σμI − ΔẐ_a∘ΔŜ_a − V²`, i.e.
/// `R̂ = L_V⁻¹(σμI − ΔẐ_a∘ΔŜ_a) − V`, `R_c = G R̂ Gᵀ = G L_V⁻¹(σμI − ΔẐ_a∘ΔŜ_a) Gᵀ − Z`.
fn corrector_rhs(
    nts: &[Nt],
    it: &Iterate,
    dsh_a: &[Mat<f64>],
    dzh_a: &[Mat<f64>],
    sigma_mu: f64,
) -> Vec<Mat<f64>> {
    (0..nts.len())
        .map(|k| {
            let lam = &nts[k].lam;
            let kk = lam.len();
            let zs = mm(dzh_a[k].as_ref(), dsh_a[k].as_ref());
            let rhat = Mat::from_fn(kk, kk, |i, j| {
                let mut r = -0.5 * (zs[(i, j)] + zs[(j, i)]);
                if i == j {
                    r += sigma_mu;
                }
                2.0 * r / (lam[i] + lam[j])
            });
            // −G V Gᵀ = −Z exactly: use Z itself, not its (ill-conditioned) product form.
            let g = &nts[k].g;
            let grg = mm(mm(g.as_ref(), rhat.as_ref()).as_ref(), g.transpose());
            sym((&grg - &it.z[k]).as_ref())
        })
        .collect()
}

/// One predictor–corrector step from `it` (NT scaling, Schur factorization, affine predictor,
/// centring, corrector, step length); returns the step lengths `(α_S, α_Z)` taken, or the exit
/// when a step cannot be computed.
fn step(
    d: &Data<'_>,
    st: &StructuredSettings,
    it: &mut Iterate,
    r: &Residuals,
    schur: &mut Mat<f64>,
    timing: &mut Timing,
) -> Result<(f64, f64), Exit> {
    let nts = nt_scalings(it).ok_or_else(|| st.almost_or(r, Exit::Numerical))?;
    let w: Vec<Mat<f64>> = nts.iter().map(|n| n.w.clone()).collect();
    let dinv =
        factor_schur(d.model, &w, schur, timing).ok_or_else(|| st.almost_or(r, Exit::Numerical))?;
    let newton = Newton {
        d,
        fac: Factored { l: schur, dinv, w },
        r,
        target: 1e-2 * st.tol_feas * r.dres_scale,
    };

    // Predictor (affine scaling): R_c = −Z.
    let rc_aff: Vec<Mat<f64>> = it.z.iter().map(|zk| -zk).collect();
    let pred = newton.direction(&rc_aff);
    let (dsh_a, dzh_a) = scaled(&nts, &pred);
    let pred_steps = step_lengths(&nts, &dsh_a, &dzh_a).ok_or(Exit::Numerical)?;
    let sigma = centring(d, it, &pred, pred_steps, r.mu);

    let rc = corrector_rhs(&nts, it, &dsh_a, &dzh_a, sigma * r.mu);
    let dir = newton.direction(&rc);
    let (dsh, dzh) = scaled(&nts, &dir);
    let (as_max, az_max) = step_lengths(&nts, &dsh, &dzh).ok_or(Exit::Numerical)?;
    let gamma = 0.9 + 0.09 * as_max.min(az_max).min(1.0);
    let a_s = (gamma * as_max).min(1.0);
    let a_z = (gamma * az_max).min(1.0);
    for (yi, di) in it.y.iter_mut().zip(&dir.dy) {
        *yi += a_s * di;
    }
    for k in 0..d.nb {
        it.s[k] = sym((&it.s[k] + &(&dir.ds[k] * faer::Scale(a_s))).as_ref());
        it.z[k] = sym((&it.z[k] + &(&dir.dz[k] * faer::Scale(a_z))).as_ref());
    }
    Ok((a_s, a_z))
}

/// The iteration: residuals and measures, progress report, termination tests, stall and
/// step-length stops, then one predictor–corrector [`step`].
fn run_timed(
    model: &Model,
    st: &StructuredSettings,
    progress: &Progress,
    timing: &mut Timing,
) -> IpmResult {
    let t_start = std::time::Instant::now();
    let d = Data::new(model);
    let mut it = initial_point(&d);
    let mut schur = Mat::<f64>::zeros(d.m, d.m);
    let mut out = IpmResult {
        exit: Exit::MaxIterations,
        y: it.y.clone(),
        z: it.z.clone(),
        iterations: 0,
        pres: f64::INFINITY,
        dres: f64::INFINITY,
        pobj: 0.0,
    };
    log::debug!(
        "structured: m = {}, {} blocks, cone dimension {}\n iter   pobj          dobj          pres      dres      rgap      mu        step_s    step_z",
        d.m,
        d.nb,
        d.n_cone
    );
    let mut steps = (0.0f64, 0.0f64);
    let mut stall = StallMonitor {
        best_merit: f64::INFINITY,
        stalled: 0,
    };
    let mut last = None;
    for iter in 0..=st.max_iter {
        let r = residuals(&d, &it);
        out = IpmResult {
            exit: Exit::MaxIterations,
            y: it.y.clone(),
            z: it.z.clone(),
            iterations: iter,
            pres: r.pres,
            dres: r.dres,
            pobj: r.pobj,
        };
        progress.report(&Iteration {
            solver: "structured",
            iteration: iter,
            max_iter: st.max_iter,
            gap_rel: r.rgap,
            res_primal: r.pres,
            res_dual: r.dres,
            elapsed: t_start.elapsed().as_secs_f64(),
            cg_iterations: 0,
        });
        log::debug!(
            "{iter:4}  {:+.6e}  {:+.6e}  {:.2e}  {:.2e}  {:.2e}  {:.2e}  {:.2e}  {:.2e}",
            r.pobj,
            r.dobj,
            r.pres,
            r.dres,
            r.rgap,
            r.mu,
            steps.0,
            steps.1
        );
        if let Some(exit) = termination(&d, st, &it, &r) {
            if exit == Exit::Infeasible {
                out.z =
                    it.z.iter()
                        .map(|zk| zk * faer::Scale(1.0 / -r.dobj))
                        .collect();
            }
            out.exit = exit;
            return out;
        }
        let stalled = stall.update(st, &r);
        if stalled >= STALL_ITERS && st.reduced_ok(&r) {
            log::debug!("      no progress in {stalled} iterations: stopping");
            out.exit = Exit::AlmostOptimal;
            return out;
        }
        if iter == st.max_iter {
            last = Some(r);
            break;
        }
        if steps.0.max(steps.1) < 1e-10 && iter > 0 {
            out.exit = st.almost_or(&r, Exit::Numerical);
            return out;
        }
        match step(&d, st, &mut it, &r, &mut schur, timing) {
            Ok(s) => steps = s,
            Err(exit) => {
                out.exit = exit;
                return out;
            }
        }
    }
    out.exit = match last {
        Some(r) => st.almost_or(&r, Exit::MaxIterations),
        None => Exit::MaxIterations,
    };
    out
}
