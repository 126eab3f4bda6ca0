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
use super::StructuredSettings;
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
    pub rgap: f64,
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

/// Runs the interior-point iteration.
pub(crate) fn run(model: &Model, st: &StructuredSettings, progress: &Progress) -> IpmResult {
    let mut timing = [0.0f64; 3];
    let t_start = std::time::Instant::now();
    let out = run_timed(model, st, progress, &mut timing);
    if st.verbose {
        let total = t_start.elapsed().as_secs_f64();
        eprintln!(
            "structured: {total:.3} s (Schur assembly {:.3} s, Cholesky {:.3} s, other {:.3} s)",
            timing[0],
            timing[1],
            total - timing[0] - timing[1]
        );
    }
    out
}

fn run_timed(
    model: &Model,
    st: &StructuredSettings,
    progress: &Progress,
    timing: &mut [f64; 3],
) -> IpmResult {
    let t_start = std::time::Instant::now();
    let nb = model.blocks.len();
    let n_cone = model.cone_dim() as f64;
    let m = model.m;
    let c: Vec<Mat<f64>> = model.blocks.iter().map(|b| b.c.clone()).collect();
    let norm_b = norm(&model.b);
    let b_inf = model.b.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let c_inf = c.iter().fold(0.0f64, |a, ck| a.max(ck.norm_max()));

    // Initial point (SDPT3-like): y = 0, S = ξ I, Z = ζ I.
    let mut y = vec![0.0; m];
    let mut s: Vec<Mat<f64>> = Vec::with_capacity(nb);
    let mut z: Vec<Mat<f64>> = Vec::with_capacity(nb);
    let bmax = model.b.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    for blk in &model.blocks {
        let k = blk.size();
        let xi = 10f64.max((k as f64).sqrt()).max(fro(blk.c.as_ref()));
        let zeta = 10f64.max((k as f64).sqrt()).max(bmax);
        s.push(Mat::<f64>::identity(k, k) * faer::Scale(xi));
        z.push(Mat::<f64>::identity(k, k) * faer::Scale(zeta));
    }

    let mut schur = Mat::<f64>::zeros(m, m);
    let mut out = IpmResult {
        exit: Exit::MaxIterations,
        y: y.clone(),
        z: z.clone(),
        iterations: 0,
        pres: f64::INFINITY,
        dres: f64::INFINITY,
        rgap: f64::INFINITY,
        pobj: 0.0,
    };
    let reduced_ok = |pres: f64, dres: f64, rgap: f64| {
        pres <= st.reduced_tol_feas && dres <= st.reduced_tol_feas && rgap <= st.reduced_tol_gap_rel
    };

    if st.verbose {
        eprintln!(
            "structured: m = {m}, {nb} blocks, cone dimension {n_cone}\n iter   pobj          dobj          pres      dres      rgap      mu        step_s    step_z"
        );
    }
    let mut steps = (0.0f64, 0.0f64);
    // Progress measure max(pres, dres)/tol_feas ∨ rgap/tol_gap_rel and the iterations since it
    // last fell by 10 %: near a degenerate optimum the Schur complement is too ill-conditioned
    // for further progress, and the iteration stops instead of running to `max_iter`.
    let mut best_merit = f64::INFINITY;
    let mut stalled = 0u32;
    for iter in 0..=st.max_iter {
        // Residuals and measures.
        let lin_y = model.lin(&y);
        let r_s: Vec<Mat<f64>> = (0..nb).map(|k| &(&c[k] + &lin_y[k]) - &s[k]).collect();
        let adj_z = model.adj(&z);
        let r_p: Vec<f64> = (0..m).map(|i| -model.b[i] - adj_z[i]).collect();
        let pobj = dot(&model.b, &y);
        let dobj = blocks_inner(&c, &z);
        let sz = blocks_inner(&s, &z);
        let mu = sz / n_cone;
        // Clarabel's normalisation (`res_primal`, `res_dual`, `gap_rel` of Clarabel 0.11, with
        // its `x, s, z, b, q` = our `y, S, Z, C, −b`): residuals relative to the data's
        // ∞-norm plus the iterates' norms, gap relative to the smaller objective.
        let norm_y = norm(&y);
        let pres = blocks_norm(&r_s) / (c_inf + norm_y + blocks_norm(&s)).max(1.0);
        let dres_scale = (b_inf + norm_y + blocks_norm(&z)).max(1.0);
        let dres = norm(&r_p) / dres_scale;
        let gap_abs = (dobj - pobj).abs().max(sz.max(0.0));
        let rgap = gap_abs / pobj.abs().min(dobj.abs()).max(1.0);
        out = IpmResult {
            exit: Exit::MaxIterations,
            y: y.clone(),
            z: z.clone(),
            iterations: iter,
            pres,
            dres,
            rgap,
            pobj,
        };
        progress.report(&Iteration {
            solver: "structured",
            iteration: iter,
            max_iter: st.max_iter,
            gap_rel: rgap,
            res_primal: pres,
            res_dual: dres,
            elapsed: t_start.elapsed().as_secs_f64(),
        });
        if st.verbose {
            eprintln!(
                "{iter:4}  {pobj:+.6e}  {dobj:+.6e}  {pres:.2e}  {dres:.2e}  {rgap:.2e}  {mu:.2e}  {:.2e}  {:.2e}",
                steps.0, steps.1
            );
        }
        if !(pobj.is_finite() && dobj.is_finite() && mu.is_finite()) {
            out.exit = Exit::Numerical;
            return out;
        }
        if pres <= st.tol_feas
            && dres <= st.tol_feas
            && (rgap <= st.tol_gap_rel || gap_abs <= st.tol_gap_abs)
        {
            out.exit = Exit::Optimal;
            return out;
        }
        // Infeasibility of the LMI: Z/(−⟨C,Z⟩) nearly satisfies 𝒜(Z) = 0.
        if dobj < 0.0 && norm(&adj_z) / (-dobj) <= st.tol_infeas * (1.0 + norm_b) {
            let zn = z.iter().map(|zk| zk * faer::Scale(1.0 / -dobj)).collect();
            out.z = zn;
            out.exit = Exit::Infeasible;
            return out;
        }
        // Unboundedness: y/bᵀy is an improving ray.
        if pobj > 1.0 / st.tol_infeas {
            let lin_dir: Vec<Mat<f64>> = (0..nb)
                .map(|k| &lin_y[k] * faer::Scale(1.0 / pobj))
                .collect();
            let worst = lin_dir
                .iter()
                .map(|l| lambda_min(l.as_ref()).unwrap_or(f64::NEG_INFINITY))
                .fold(f64::INFINITY, f64::min);
            if worst >= -st.tol_infeas {
                out.exit = Exit::Unbounded;
                return out;
            }
        }
        // Feasibility objective: stop at a point with a comfortable margin.
        if let Some(tv) = model.margin {
            let toff = model.vars[tv].off();
            let ok = model.blocks.iter().enumerate().all(|(k, blk)| {
                if blk.user.is_none() {
                    return true;
                }
                let kk = blk.size();
                let f = &(&c[k] + &lin_y[k])
                    + &(Mat::<f64>::identity(kk, kk) * faer::Scale(y[toff] - 0.5));
                chol(f.as_ref()).is_some()
            });
            if ok {
                out.exit = Exit::FeasiblePoint;
                return out;
            }
        }
        let merit = (pres.max(dres) / st.tol_feas).max(rgap / st.tol_gap_rel);
        if merit < 0.9 * best_merit {
            best_merit = merit;
            stalled = 0;
        } else {
            stalled += 1;
        }
        if stalled >= STALL_ITERS && reduced_ok(pres, dres, rgap) {
            if st.verbose {
                eprintln!("      no progress in {stalled} iterations: stopping");
            }
            out.exit = Exit::AlmostOptimal;
            return out;
        }
        if iter == st.max_iter {
            break;
        }
        if steps.0.max(steps.1) < 1e-10 && iter > 0 {
            out.exit = if reduced_ok(pres, dres, rgap) {
                Exit::AlmostOptimal
            } else {
                Exit::Numerical
            };
            return out;
        }

        // NT scaling.
        let nt_all: Vec<Option<Nt>> = (0..nb).map(|k| nt_scaling(&s[k], &z[k])).collect();
        let mut nts = Vec::with_capacity(nb);
        for nt in nt_all {
            match nt {
                Some(nt) => nts.push(nt),
                None => {
                    out.exit = if reduced_ok(pres, dres, rgap) {
                        Exit::AlmostOptimal
                    } else {
                        Exit::Numerical
                    };
                    return out;
                }
            }
        }
        let w: Vec<Mat<f64>> = nts.iter().map(|n| n.w.clone()).collect();

        // Schur complement, factored in place (with a diagonal shift if needed).
        let mut factored = false;
        let mut dinv = Vec::new();
        for attempt in 0..6 {
            let ta = std::time::Instant::now();
            model.assemble_schur(&w, schur.as_mut());
            dinv = equilibrate(schur.as_mut());
            timing[0] += ta.elapsed().as_secs_f64();
            if attempt > 0 {
                // Unit diagonal after equilibration: the shift is relative to every row.
                let shift = 1e-14 * 100f64.powi(attempt - 1);
                for i in 0..m {
                    schur[(i, i)] += shift;
                }
            }
            let tc = std::time::Instant::now();
            let ok =
                chol_in_place(schur.as_mut()).is_ok() && (0..m).all(|i| schur[(i, i)].is_finite());
            timing[1] += tc.elapsed().as_secs_f64();
            if st.verbose && attempt > 0 {
                eprintln!(
                    "      Schur complement needed diagonal shift (attempt {attempt}, ok = {ok})"
                );
            }
            if ok {
                factored = true;
                break;
            }
        }
        if !factored {
            out.exit = if reduced_ok(pres, dres, rgap) {
                Exit::AlmostOptimal
            } else {
                Exit::Numerical
            };
            return out;
        }
        let fac = Factored { l: &schur, dinv, w };

        // Newton direction. The Schur system `M Δy = rhs` is solved by preconditioned conjugate
        // gradients on the unshifted operator applied matrix-free, `M v = 𝒜(W 𝒜ᵀ(v) W)`, with
        // the (possibly shifted) Cholesky factor as preconditioner. The residual is always the
        // dual residual of the direction itself, `e = r_p − 𝒜(ΔZ) = rhs − M Δy` formed from the
        // small `ΔZ` (no cancellation of large terms), and `Δy`, `ΔS = r_S + 𝒜ᵀ(Δy)`,
        // `ΔZ = R_c − W ΔS W` are updated together. Without a shift the first step is the
        // classical iterative refinement; with one, CG removes the few eigen-directions the
        // shift distorted (each costs about one iteration) where plain refinement stalls.
        let direction = |rc: &[Mat<f64>]| -> (Vec<f64>, Vec<Mat<f64>>, Vec<Mat<f64>>) {
            let t: Vec<Mat<f64>> = (0..nb)
                .map(|k| &rc[k] - &wrw(fac.w[k].as_ref(), r_s[k].as_ref()))
                .collect();
            let at = model.adj(&t);
            let rhs: Vec<f64> = (0..m).map(|i| at[i] - r_p[i]).collect();
            let mut dy = fac.solve(&rhs);
            let ldy = model.lin(&dy);
            let mut ds: Vec<Mat<f64>> = (0..nb).map(|k| &r_s[k] + &ldy[k]).collect();
            let mut dz: Vec<Mat<f64>> = (0..nb)
                .map(|k| sym((&rc[k] - &wrw(fac.w[k].as_ref(), ds[k].as_ref())).as_ref()))
                .collect();
            let resid = |dz: &[Mat<f64>]| -> Vec<f64> {
                let adz = model.adj(dz);
                (0..m).map(|i| r_p[i] - adz[i]).collect()
            };
            // Well below what the stopping test on the dual residual needs.
            let target = 1e-2 * st.tol_feas * dres_scale;
            let mut since_best = 0;
            let mut r = resid(&dz);
            let mut rn = norm(&r);
            let mut best = (rn, dy.clone(), ds.clone(), dz.clone());
            let mut zr = fac.solve(&r);
            let mut rz = dot(&r, &zr);
            let mut pdir = zr.clone();
            for step in 0..CG_STEPS {
                if st.verbose {
                    eprintln!("      CG {step}: ‖r_p − 𝒜ΔZ‖ = {rn:.2e}");
                }
                if rn <= target || !(rz > 0.0) {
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
                r = resid(&dz);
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
            (dy, ds, dz)
        };
        // Scaled directions and the largest feasible steps.
        let scaled = |ds: &[Mat<f64>], dz: &[Mat<f64>]| -> (Vec<Mat<f64>>, Vec<Mat<f64>>) {
            let dsh = (0..nb)
                .map(|k| {
                    sym(mm(
                        mm(nts[k].g.transpose(), ds[k].as_ref()).as_ref(),
                        nts[k].g.as_ref(),
                    )
                    .as_ref())
                })
                .collect();
            let dzh = (0..nb)
                .map(|k| {
                    sym(mm(
                        mm(nts[k].ginv.as_ref(), dz[k].as_ref()).as_ref(),
                        nts[k].ginv.transpose(),
                    )
                    .as_ref())
                })
                .collect();
            (dsh, dzh)
        };
        let steps_of = |dsh: &[Mat<f64>], dzh: &[Mat<f64>]| -> Option<(f64, f64)> {
            let per: Vec<Option<(f64, f64)>> = (0..nb)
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
        };

        // Predictor (affine scaling): R_c = −Z.
        let rc_aff: Vec<Mat<f64>> = z.iter().map(|zk| -zk).collect();
        let (_, ds_a, dz_a) = direction(&rc_aff);
        let (dsh_a, dzh_a) = scaled(&ds_a, &dz_a);
        let Some((as_max, az_max)) = steps_of(&dsh_a, &dzh_a) else {
            out.exit = Exit::Numerical;
            return out;
        };
        let a_s = as_max.min(1.0);
        let a_z = az_max.min(1.0);
        let mut mu_aff = 0.0;
        for k in 0..nb {
            let sk = &s[k] + &(&ds_a[k] * faer::Scale(a_s));
            let zk = &z[k] + &(&dz_a[k] * faer::Scale(a_z));
            mu_aff += inner(sk.as_ref(), zk.as_ref());
        }
        mu_aff /= n_cone;
        let expon = if a_s.min(a_z) > 0.3 { 3.0 } else { 2.0 };
        let sigma = (mu_aff.max(0.0) / mu).powf(expon).clamp(0.0, 1.0);

        // Corrector: V∘(ΔẐ + ΔŜ) = σμI − ΔẐ_a∘ΔŜ_a − V², i.e. R̂ = L_V⁻¹(σμI − ΔẐ_a∘ΔŜ_a) − V,
        // R_c = G R̂ Gᵀ = G L_V⁻¹(σμI − ΔẐ_a∘ΔŜ_a) Gᵀ − Z.
        let rc: Vec<Mat<f64>> = (0..nb)
            .map(|k| {
                let lam = &nts[k].lam;
                let kk = lam.len();
                let zs = mm(dzh_a[k].as_ref(), dsh_a[k].as_ref());
                let rhat = Mat::from_fn(kk, kk, |i, j| {
                    let mut r = -0.5 * (zs[(i, j)] + zs[(j, i)]);
                    if i == j {
                        r += sigma * mu;
                    }
                    2.0 * r / (lam[i] + lam[j])
                });
                // −G V Gᵀ = −Z exactly: use Z itself, not its (ill-conditioned) product form.
                let g = &nts[k].g;
                let grg = mm(mm(g.as_ref(), rhat.as_ref()).as_ref(), g.transpose());
                sym((&grg - &z[k]).as_ref())
            })
            .collect();
        let (dy, ds, dz) = direction(&rc);
        let (dsh, dzh) = scaled(&ds, &dz);
        let Some((as_max, az_max)) = steps_of(&dsh, &dzh) else {
            out.exit = Exit::Numerical;
            return out;
        };
        let gamma = 0.9 + 0.09 * as_max.min(az_max).min(1.0);
        let a_s = (gamma * as_max).min(1.0);
        let a_z = (gamma * az_max).min(1.0);
        steps = (a_s, a_z);
        for (yi, di) in y.iter_mut().zip(&dy) {
            *yi += a_s * di;
        }
        for k in 0..nb {
            s[k] = sym((&s[k] + &(&ds[k] * faer::Scale(a_s))).as_ref());
            z[k] = sym((&z[k] + &(&dz[k] * faer::Scale(a_z))).as_ref());
        }
    }
    out.exit = if reduced_ok(out.pres, out.dres, out.rgap) {
        Exit::AlmostOptimal
    } else {
        Exit::MaxIterations
    };
    out
}
