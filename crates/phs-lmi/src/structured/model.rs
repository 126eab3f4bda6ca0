//! The LMI compiled to the dual-standard form `max bᵀy  s.t.  S = C + 𝒜ᵀ(y) ⪰ 0`, with the
//! linear map `𝒜ᵀ`, its adjoint `𝒜` and the Schur complement `M = 𝒜 (W·W) 𝒜ᵀ` evaluated from the
//! congruence terms directly (the basis images `F_i` are never formed).
//!
//! Coordinates: a symmetric `k×k` variable `X` contributes `k(k+1)/2` entries of `y`, the entry
//! of `(p, q)`, `p ≤ q`, at offset `q(q+1)/2 + p`, with basis matrix `E_pq = e_p e_qᵀ + e_q e_pᵀ`
//! (`E_pp = e_p e_pᵀ`), so that `y_pq = X_pq`. A scalar contributes one entry.

use std::collections::BTreeMap;

use faer::{Mat, MatMut, MatRef};

use super::dense::{fro, inner, mm, mm_tn, wrw};
use crate::problem::{BackendError, LmiProblem, Objective, Term, VarKind};

/// Offset of `(p, q)`, `p ≤ q`, in the packed coordinates of a symmetric variable.
#[inline]
pub(crate) fn sidx(p: usize, q: usize) -> usize {
    q * (q + 1) / 2 + p
}

/// A decision variable in the packed coordinates `y`.
#[derive(Debug, Clone, Copy)]
pub(crate) enum IVar {
    /// Symmetric `k×k`, entries `y[off .. off + k(k+1)/2]`.
    Sym { off: usize, k: usize },
    /// Scalar `y[off]`.
    Scalar { off: usize },
}

impl IVar {
    pub(crate) fn off(&self) -> usize {
        match *self {
            IVar::Sym { off, .. } | IVar::Scalar { off } => off,
        }
    }
}

/// A term of a compiled block.
#[derive(Debug, Clone)]
pub(crate) enum ITerm {
    /// `A X Bᵀ + B X Aᵀ`.
    Cong {
        var: usize,
        a: Mat<f64>,
        b: Mat<f64>,
    },
    /// `t·M`.
    Scal { var: usize, m: Mat<f64> },
}

/// A compiled block `scale · F_k`.
#[derive(Debug, Clone)]
pub(crate) struct IBlock {
    pub c: Mat<f64>,
    pub terms: Vec<ITerm>,
    /// Positive factor the user's block was multiplied by (1 for internal blocks).
    pub scale: f64,
    /// Index of the user's block, `None` for internal blocks (the margin cap).
    pub user: Option<usize>,
}

impl IBlock {
    pub(crate) fn size(&self) -> usize {
        self.c.nrows()
    }
}

/// The compiled problem.
#[derive(Debug, Clone)]
pub(crate) struct Model {
    pub vars: Vec<IVar>,
    pub blocks: Vec<IBlock>,
    /// Number of unknowns `m`.
    pub m: usize,
    /// Objective `max bᵀy`.
    pub b: Vec<f64>,
    /// Internal margin variable (Feasibility objective), an index into `vars`.
    pub margin: Option<usize>,
    /// Sign relating `bᵀy` to the user's objective value (`-1` for Minimize).
    pub obj_sign: f64,
}

fn err(message: String) -> BackendError {
    BackendError {
        backend: "structured",
        message,
    }
}

fn check_finite(what: &str, m: MatRef<'_, f64>) -> Result<(), BackendError> {
    phs_core::dense::check_finite(what, m).map_err(|e| err(e.to_string()))
}

fn check_symmetric(what: &str, m: MatRef<'_, f64>) -> Result<(), BackendError> {
    let scale = m.norm_max().max(1.0);
    for j in 0..m.ncols() {
        for i in 0..j {
            if (m[(i, j)] - m[(j, i)]).abs() > 1e-10 * scale {
                return Err(err(format!(
                    "{what}: not symmetric (entries ({i}, {j}) = {} and ({j}, {i}) = {})",
                    m[(i, j)],
                    m[(j, i)]
                )));
            }
        }
    }
    Ok(())
}

/// Validates the user's problem (every failure names the field and the reason).
pub(crate) fn validate(problem: &LmiProblem) -> Result<(), BackendError> {
    if problem.blocks.is_empty() {
        return Err(err("problem.blocks: no LMI block".into()));
    }
    for (v, decl) in problem.vars.iter().enumerate() {
        if let VarKind::Symmetric(0) = decl.kind {
            return Err(err(format!(
                "problem.vars[{v}] ({}): symmetric variable of size 0",
                decl.name
            )));
        }
    }
    let mut used = vec![false; problem.vars.len()];
    for (kb, blk) in problem.blocks.iter().enumerate() {
        let s = blk.size();
        let name = format!("problem.blocks[{kb}] ({})", blk.name);
        if s == 0 || blk.constant.ncols() != s {
            return Err(err(format!(
                "{name}.constant: must be square and non-empty, is {}×{}",
                blk.constant.nrows(),
                blk.constant.ncols()
            )));
        }
        check_finite(&format!("{name}.constant"), blk.constant.as_ref())?;
        check_symmetric(&format!("{name}.constant"), blk.constant.as_ref())?;
        for (it, term) in blk.terms.iter().enumerate() {
            let tname = format!("{name}.terms[{it}]");
            match term {
                Term::Congruence { var, a, b } => {
                    let Some(decl) = problem.vars.get(var.0) else {
                        return Err(err(format!(
                            "{tname}: variable index {} out of range",
                            var.0
                        )));
                    };
                    let VarKind::Symmetric(k) = decl.kind else {
                        return Err(err(format!(
                            "{tname}: congruence term on variable {} ({}), which is a scalar",
                            var.0, decl.name
                        )));
                    };
                    for (mname, mat) in [("a", a), ("b", b)] {
                        if mat.nrows() != s || mat.ncols() != k {
                            return Err(err(format!(
                                "{tname}.{mname}: must be {s}×{k} (block × variable size), is {}×{}",
                                mat.nrows(),
                                mat.ncols()
                            )));
                        }
                        check_finite(&format!("{tname}.{mname}"), mat.as_ref())?;
                    }
                    used[var.0] = true;
                }
                Term::Scalar { var, m } => {
                    let Some(decl) = problem.vars.get(var.0) else {
                        return Err(err(format!(
                            "{tname}: variable index {} out of range",
                            var.0
                        )));
                    };
                    if decl.kind != VarKind::Scalar {
                        return Err(err(format!(
                            "{tname}: scalar term on variable {} ({}), which is a matrix",
                            var.0, decl.name
                        )));
                    }
                    if m.nrows() != s || m.ncols() != s {
                        return Err(err(format!(
                            "{tname}.m: must be {s}×{s}, is {}×{}",
                            m.nrows(),
                            m.ncols()
                        )));
                    }
                    check_finite(&format!("{tname}.m"), m.as_ref())?;
                    check_symmetric(&format!("{tname}.m"), m.as_ref())?;
                    used[var.0] = true;
                }
            }
        }
    }
    for (v, u) in used.iter().enumerate() {
        if !u {
            return Err(err(format!(
                "problem.vars[{v}] ({}): appears in no block (the solution would not be determined)",
                problem.vars[v].name
            )));
        }
    }
    let list = match &problem.objective {
        Objective::Feasibility => &[][..],
        Objective::Maximize(l) | Objective::Minimize(l) => &l[..],
    };
    for (i, (var, c)) in list.iter().enumerate() {
        let Some(decl) = problem.vars.get(var.0) else {
            return Err(err(format!(
                "problem.objective[{i}]: variable index {} out of range",
                var.0
            )));
        };
        if decl.kind != VarKind::Scalar {
            return Err(err(format!(
                "problem.objective[{i}]: variable {} ({}) is a matrix; objectives are over scalars",
                var.0, decl.name
            )));
        }
        if !c.is_finite() {
            return Err(err(format!(
                "problem.objective[{i}]: coefficient {c} is not finite"
            )));
        }
    }
    Ok(())
}

/// Positive factor normalising a block's data to unit size.
fn block_scale(blk: &crate::problem::LmiBlock) -> f64 {
    let mut s = fro(blk.constant.as_ref());
    for t in &blk.terms {
        s = s.max(match t {
            Term::Congruence { a, b, .. } => 2.0 * fro(a.as_ref()) * fro(b.as_ref()),
            Term::Scalar { m, .. } => fro(m.as_ref()),
        });
    }
    if s > 0.0 && s.is_finite() {
        1.0 / s
    } else {
        1.0
    }
}

impl Model {
    /// Compiles a validated problem. `Feasibility` gets an internal margin `τ`: every block
    /// becomes `scale·F_k − τ I ⪰ 0`, plus the cap `1 − τ ≥ 0`, and the objective `max τ`.
    pub(crate) fn compile(problem: &LmiProblem) -> Result<Model, BackendError> {
        validate(problem)?;
        let mut vars = Vec::with_capacity(problem.vars.len() + 1);
        let mut m = 0usize;
        for decl in &problem.vars {
            match decl.kind {
                VarKind::Symmetric(k) => {
                    vars.push(IVar::Sym { off: m, k });
                    m += k * (k + 1) / 2;
                }
                VarKind::Scalar => {
                    vars.push(IVar::Scalar { off: m });
                    m += 1;
                }
            }
        }
        let mut blocks = Vec::with_capacity(problem.blocks.len() + 1);
        for (kb, blk) in problem.blocks.iter().enumerate() {
            let sc = block_scale(blk);
            let terms = blk
                .terms
                .iter()
                .map(|t| match t {
                    Term::Congruence { var, a, b } => ITerm::Cong {
                        var: var.0,
                        a: a * faer::Scale(sc),
                        b: b.clone(),
                    },
                    Term::Scalar { var, m } => ITerm::Scal {
                        var: var.0,
                        m: m * faer::Scale(sc),
                    },
                })
                .collect();
            blocks.push(IBlock {
                c: super::dense::sym(blk.constant.as_ref()) * faer::Scale(sc),
                terms,
                scale: sc,
                user: Some(kb),
            });
        }
        let mut b = vec![0.0; m];
        let mut obj_sign = 1.0;
        let mut margin = None;
        match &problem.objective {
            Objective::Maximize(l) => {
                for (v, c) in l {
                    b[vars[v.0].off()] += c;
                }
            }
            Objective::Minimize(l) => {
                obj_sign = -1.0;
                for (v, c) in l {
                    b[vars[v.0].off()] -= c;
                }
            }
            Objective::Feasibility => {
                let tv = vars.len();
                vars.push(IVar::Scalar { off: m });
                m += 1;
                b.push(1.0);
                for blk in &mut blocks {
                    let s = blk.size();
                    blk.terms.push(ITerm::Scal {
                        var: tv,
                        m: -Mat::<f64>::identity(s, s),
                    });
                }
                blocks.push(IBlock {
                    c: Mat::from_fn(1, 1, |_, _| 1.0),
                    terms: vec![ITerm::Scal {
                        var: tv,
                        m: Mat::from_fn(1, 1, |_, _| -1.0),
                    }],
                    scale: 1.0,
                    user: None,
                });
                margin = Some(tv);
            }
        }
        Ok(Model {
            vars,
            blocks,
            m,
            b,
            margin,
            obj_sign,
        })
    }

    /// Total dimension `Σ s_k` of the cone.
    pub(crate) fn cone_dim(&self) -> usize {
        self.blocks.iter().map(IBlock::size).sum()
    }

    /// The symmetric matrix of variable `v` read from `y`.
    pub(crate) fn unpack(&self, v: usize, y: &[f64]) -> Mat<f64> {
        match self.vars[v] {
            IVar::Sym { off, k } => Mat::from_fn(k, k, |i, j| {
                let (p, q) = if i <= j { (i, j) } else { (j, i) };
                y[off + sidx(p, q)]
            }),
            IVar::Scalar { off } => Mat::from_fn(1, 1, |_, _| y[off]),
        }
    }

    /// `𝒜ᵀ(y) = Σ_i y_i F_i` block by block (without the constants).
    pub(crate) fn lin(&self, y: &[f64]) -> Vec<Mat<f64>> {
        let xs: Vec<Option<Mat<f64>>> = (0..self.vars.len())
            .map(|v| match self.vars[v] {
                IVar::Sym { .. } => Some(self.unpack(v, y)),
                IVar::Scalar { .. } => None,
            })
            .collect();
        self.blocks
            .iter()
            .map(|blk| {
                let s = blk.size();
                let mut out = Mat::<f64>::zeros(s, s);
                for t in &blk.terms {
                    match t {
                        ITerm::Cong { var, a, b } => {
                            let x = xs[*var].as_ref().expect("validated: matrix variable");
                            let ax = mm(a.as_ref(), x.as_ref());
                            let axb = mm(ax.as_ref(), b.transpose());
                            for j in 0..s {
                                for i in 0..s {
                                    out[(i, j)] += axb[(i, j)] + axb[(j, i)];
                                }
                            }
                        }
                        ITerm::Scal { var, m } => {
                            let tv = y[self.vars[*var].off()];
                            out += m * faer::Scale(tv);
                        }
                    }
                }
                out
            })
            .collect()
    }

    /// The adjoint `𝒜(R)_i = Σ_k ⟨F_{k,i}, R_k⟩`.
    pub(crate) fn adj(&self, r: &[Mat<f64>]) -> Vec<f64> {
        let mut out = vec![0.0; self.m];
        for (blk, rk) in self.blocks.iter().zip(r) {
            for t in &blk.terms {
                match t {
                    ITerm::Cong { var, a, b } => {
                        let IVar::Sym { off, k } = self.vars[*var] else {
                            unreachable!()
                        };
                        let h = cong_adjoint(a.as_ref(), b.as_ref(), rk.as_ref());
                        for q in 0..k {
                            for p in 0..=q {
                                out[off + sidx(p, q)] += h[(p, q)];
                            }
                        }
                        debug_assert_eq!(h.nrows(), k);
                    }
                    ITerm::Scal { var, m } => {
                        out[self.vars[*var].off()] += inner(m.as_ref(), rk.as_ref());
                    }
                }
            }
        }
        out
    }

    /// Matrix-free Schur product `M v = 𝒜(W 𝒜ᵀ(v) W)`.
    #[cfg(test)]
    pub(crate) fn schur_apply(&self, w: &[Mat<f64>], v: &[f64]) -> Vec<f64> {
        let l = self.lin(v);
        let r: Vec<Mat<f64>> = l
            .iter()
            .zip(w)
            .map(|(lk, wk)| wrw(wk.as_ref(), lk.as_ref()))
            .collect();
        self.adj(&r)
    }

    /// Fills the lower triangle of the Schur complement `M_ij = Σ_k ⟨F_{k,i}, W_k F_{k,j} W_k⟩`
    /// (upper triangle left untouched; `out` is overwritten).
    pub(crate) fn assemble_schur(&self, w: &[Mat<f64>], mut out: MatMut<'_, f64>) {
        let m = self.m;
        for j in 0..m {
            for i in j..m {
                out[(i, j)] = 0.0;
            }
        }
        // Congruence–congruence contributions are grouped by their (row, column) variable
        // pair over all blocks and added in one pass over `M` (see `cong_cong`).
        type Group = (usize, usize, bool, Vec<[Mat<f64>; 4]>);
        let mut groups: BTreeMap<(usize, usize), Group> = BTreeMap::new();
        for (blk, wk) in self.blocks.iter().zip(w) {
            // W·A and W·B of every congruence term.
            let wab: Vec<Option<(Mat<f64>, Mat<f64>)>> = blk
                .terms
                .iter()
                .map(|t| match t {
                    ITerm::Cong { a, b, .. } => {
                        Some((mm(wk.as_ref(), a.as_ref()), mm(wk.as_ref(), b.as_ref())))
                    }
                    ITerm::Scal { .. } => None,
                })
                .collect();
            for tt in &blk.terms {
                for (iu, tu) in blk.terms.iter().enumerate() {
                    let vt = term_var(tt);
                    let vu = term_var(tu);
                    let (ot, ou) = (self.vars[vt].off(), self.vars[vu].off());
                    if ot < ou {
                        continue;
                    }
                    match (tt, tu) {
                        (ITerm::Cong { a: at, b: bt, .. }, ITerm::Cong { .. }) => {
                            let (wau, wbu) = wab[iu].as_ref().expect("congruence");
                            let p = mm_tn(at.as_ref(), wau.as_ref());
                            let q = mm_tn(at.as_ref(), wbu.as_ref());
                            let r = mm_tn(bt.as_ref(), wau.as_ref());
                            let tm = mm_tn(bt.as_ref(), wbu.as_ref());
                            let IVar::Sym { k: kt, .. } = self.vars[vt] else {
                                unreachable!()
                            };
                            let IVar::Sym { k: ku, .. } = self.vars[vu] else {
                                unreachable!()
                            };
                            groups
                                .entry((ot, ou))
                                .or_insert_with(|| (kt, ku, vt == vu, Vec::new()))
                                .3
                                .push([p, q, r, tm]);
                        }
                        (ITerm::Cong { a, b, .. }, ITerm::Scal { m: mu, .. }) => {
                            // rows of the matrix variable (later), column of the scalar.
                            let rr = wrw(wk.as_ref(), mu.as_ref());
                            let h = cong_adjoint(a.as_ref(), b.as_ref(), rr.as_ref());
                            let IVar::Sym { k, .. } = self.vars[vt] else {
                                unreachable!()
                            };
                            for q in 0..k {
                                for p in 0..=q {
                                    out[(ot + sidx(p, q), ou)] += h[(p, q)];
                                }
                            }
                        }
                        (ITerm::Scal { m: mt, .. }, ITerm::Cong { a, b, .. }) => {
                            let rr = wrw(wk.as_ref(), mt.as_ref());
                            let h = cong_adjoint(a.as_ref(), b.as_ref(), rr.as_ref());
                            let IVar::Sym { k, .. } = self.vars[vu] else {
                                unreachable!()
                            };
                            for q in 0..k {
                                for p in 0..=q {
                                    out[(ot, ou + sidx(p, q))] += h[(p, q)];
                                }
                            }
                        }
                        (ITerm::Scal { m: mt, .. }, ITerm::Scal { m: mu, .. }) => {
                            let rr = wrw(wk.as_ref(), mu.as_ref());
                            out[(ot, ou)] += inner(mt.as_ref(), rr.as_ref());
                        }
                    }
                }
            }
        }
        for (&(ot, ou), (kt, ku, same, pqrt)) in &groups {
            let g = CongGroup {
                ot,
                kt: *kt,
                ou,
                ku: *ku,
                same: *same,
                pqrt,
            };
            cong_cong(out.as_mut(), &g);
        }
    }
}

fn term_var(t: &ITerm) -> usize {
    match t {
        ITerm::Cong { var, .. } | ITerm::Scal { var, .. } => *var,
    }
}

/// The coordinates of `⟨A E Bᵀ + B E Aᵀ, R⟩` over the basis `E_pq`: with
/// `G = AᵀRB + BᵀRA`, entry `(p, q)` (`p ≤ q`) of the result is `2 G_pq` off the diagonal and
/// `G_pp` on it. Returned as a `k×k` matrix whose upper triangle holds the coordinates.
pub(crate) fn cong_adjoint(a: MatRef<'_, f64>, b: MatRef<'_, f64>, r: MatRef<'_, f64>) -> Mat<f64> {
    let rb = mm(r, b);
    let h = mm_tn(a, rb.as_ref());
    let k = h.nrows();
    Mat::from_fn(k, k, |p, q| {
        if p < q {
            2.0 * (h[(p, q)] + h[(q, p)])
        } else if p == q {
            2.0 * h[(p, p)]
        } else {
            0.0
        }
    })
}

/// Adds the congruence–congruence contribution of one block and one pair of terms `(t, u)` to
/// the lower triangle of `M`. With `P = A_tᵀWA_u`, `Q = A_tᵀWB_u`, `R = B_tᵀWA_u`,
/// `T = B_tᵀWB_u` (from `(B⊗A)ᵀ(W⊗W)(D⊗C) = (BᵀWD)⊗(AᵀWC)`),
/// `⟨a_p b_qᵀ + b_q a_pᵀ, W (c_r d_sᵀ + d_s c_rᵀ) W⟩ = 2 (P_pr T_qs + Q_ps R_qr)`, summed over
/// the symmetrisations `(p,q),(q,p)` and `(r,s),(s,r)` of the basis elements (halved on a
/// diagonal index).
fn cong_cong(out: MatMut<'_, f64>, g: &CongGroup<'_>) {
    // Runtime dispatch to wider vector units: the crate is compiled for baseline x86-64 (SSE2),
    // and this loop is ~1/4 of an iteration at the beam's size. The kernel is element-wise
    // (no reductions, and Rust never contracts `a*b + c` into an FMA), so every path computes
    // bit-identical sums.
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F (checked above).
            return unsafe { cong_cong_avx512(out, g) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked above).
            return unsafe { cong_cong_avx2(out, g) };
        }
    }
    cong_cong_kernel(out, g)
}

/// One group of congruence–congruence contributions: variable offsets and sizes of the row
/// (`t`) and column (`u`) variables, whether they are the same variable (lower triangle only),
/// and `[P, Q, R, T]` of every block.
struct CongGroup<'a> {
    ot: usize,
    kt: usize,
    ou: usize,
    ku: usize,
    same: bool,
    pqrt: &'a [[Mat<f64>; 4]],
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn cong_cong_avx512(out: MatMut<'_, f64>, g: &CongGroup<'_>) {
    cong_cong_kernel(out, g)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn cong_cong_avx2(out: MatMut<'_, f64>, g: &CongGroup<'_>) {
    cong_cong_kernel(out, g)
}

#[inline(always)]
fn cong_cong_kernel(mut out: MatMut<'_, f64>, g: &CongGroup<'_>) {
    let CongGroup {
        ot,
        kt,
        ou,
        ku,
        same,
        pqrt,
    } = *g;
    for s in 0..ku {
        for rr in 0..=s {
            let j = ou + sidx(rr, s);
            let fj = if rr == s { 1.0 } else { 2.0 };
            let col = out
                .as_mut()
                .col_mut(j)
                .try_as_col_major_mut()
                .expect("column-major")
                .as_slice_mut();
            let q_start = if same { s } else { 0 };
            for qq in q_start..kt {
                let p_start = if same && qq == s { rr } else { 0 };
                let base = ot + sidx(0, qq);
                // The segment `col[base + p_start ..= base + qq]` stays in L1 while every
                // block's contribution is added to it, in block order (the same sums as one
                // pass per block).
                for [p, q, r, t] in pqrt {
                    let pr = p.col_as_slice(rr);
                    let ps = p.col_as_slice(s);
                    let tr = t.col_as_slice(rr);
                    let ts = t.col_as_slice(s);
                    let qr = q.col_as_slice(rr);
                    let qs = q.col_as_slice(s);
                    let rcr = r.col_as_slice(rr);
                    let rcs = r.col_as_slice(s);
                    let (t_qs, t_qr, p_qr, p_qs) = (ts[qq], tr[qq], pr[qq], ps[qq]);
                    let (r_qr, r_qs, q_qs, q_qr) = (rcr[qq], rcs[qq], qs[qq], qr[qq]);
                    if p_start < qq {
                        let rg = p_start..qq;
                        let dst = &mut col[base + p_start..base + qq];
                        let len = dst.len();
                        let (a1, a2, a3, a4) = (
                            &pr[rg.clone()],
                            &ps[rg.clone()],
                            &ts[rg.clone()],
                            &tr[rg.clone()],
                        );
                        let (a5, a6, a7, a8) =
                            (&qs[rg.clone()], &qr[rg.clone()], &rcr[rg.clone()], &rcs[rg]);
                        let (a1, a2, a3, a4) = (&a1[..len], &a2[..len], &a3[..len], &a4[..len]);
                        let (a5, a6, a7, a8) = (&a5[..len], &a6[..len], &a7[..len], &a8[..len]);
                        for i in 0..len {
                            dst[i] += fj
                                * (t_qs * a1[i]
                                    + t_qr * a2[i]
                                    + p_qr * a3[i]
                                    + p_qs * a4[i]
                                    + r_qr * a5[i]
                                    + r_qs * a6[i]
                                    + q_qs * a7[i]
                                    + q_qr * a8[i]);
                        }
                    }
                    if p_start <= qq {
                        let pp = qq;
                        let f = t_qs * pr[pp]
                            + t_qr * ps[pp]
                            + p_qr * ts[pp]
                            + p_qs * tr[pp]
                            + r_qr * qs[pp]
                            + r_qs * qr[pp]
                            + q_qs * rcr[pp]
                            + q_qr * rcs[pp];
                        col[base + qq] += 0.5 * fj * f;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::{LmiBlock, VarDecl, VarId};

    fn pseudo(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    fn rand_mat(r: usize, c: usize, seed: &mut u64) -> Mat<f64> {
        Mat::from_fn(r, c, |_, _| pseudo(seed))
    }

    /// Two random blocks (sizes `s1`, `s2`) in a scalar and two symmetric variables (sizes `k1`,
    /// `k2`), congruence and scalar terms, the same variable twice in a block.
    fn two_block_problem(
        seed: &mut u64,
        (k1, k2, s1, s2): (usize, usize, usize, usize),
    ) -> LmiProblem {
        let vars = vec![
            VarDecl {
                name: "t".into(),
                kind: VarKind::Scalar,
            },
            VarDecl {
                name: "X".into(),
                kind: VarKind::Symmetric(k1),
            },
            VarDecl {
                name: "Y".into(),
                kind: VarKind::Symmetric(k2),
            },
        ];
        let blk1 = LmiBlock {
            name: "b1".into(),
            constant: sym_rand(s1, seed),
            terms: vec![
                Term::Congruence {
                    var: VarId(1),
                    a: rand_mat(s1, k1, seed),
                    b: rand_mat(s1, k1, seed),
                },
                Term::Congruence {
                    var: VarId(1),
                    a: rand_mat(s1, k1, seed),
                    b: rand_mat(s1, k1, seed),
                },
                Term::Congruence {
                    var: VarId(2),
                    a: rand_mat(s1, k2, seed),
                    b: rand_mat(s1, k2, seed),
                },
                Term::Scalar {
                    var: VarId(0),
                    m: sym_rand(s1, seed),
                },
            ],
        };
        let blk2 = LmiBlock {
            name: "b2".into(),
            constant: sym_rand(s2, seed),
            terms: vec![
                Term::Scalar {
                    var: VarId(0),
                    m: sym_rand(s2, seed),
                },
                Term::Congruence {
                    var: VarId(2),
                    a: rand_mat(s2, k2, seed),
                    b: rand_mat(s2, k2, seed),
                },
                Term::Scalar {
                    var: VarId(0),
                    m: sym_rand(s2, seed),
                },
            ],
        };
        LmiProblem {
            vars,
            blocks: vec![blk1, blk2],
            objective: Objective::Maximize(vec![(VarId(0), 1.0)]),
        }
    }

    fn sym_rand(n: usize, seed: &mut u64) -> Mat<f64> {
        let a = rand_mat(n, n, seed);
        &a + a.transpose()
    }

    /// Schur complement from the Kronecker formulas against the definition
    /// `M_ij = Σ_k ⟨F_{k,i}, W_k F_{k,j} W_k⟩` with the basis images `F_{k,i}` formed explicitly.
    #[test]
    fn schur_matches_explicit_basis() {
        let mut seed = 7u64;
        let (s1, s2) = (4usize, 3usize);
        let problem = two_block_problem(&mut seed, (3, 2, s1, s2));
        let model = Model::compile(&problem).unwrap();
        let m = model.m;
        assert_eq!(m, 1 + 6 + 3);
        let w: Vec<Mat<f64>> = [s1, s2]
            .iter()
            .map(|&s| {
                let g = rand_mat(s, s, &mut seed);
                &mm(g.as_ref(), g.transpose()) + &Mat::<f64>::identity(s, s)
            })
            .collect();
        let basis: Vec<Vec<Mat<f64>>> = (0..m)
            .map(|i| {
                let mut e = vec![0.0; m];
                e[i] = 1.0;
                model.lin(&e)
            })
            .collect();
        let mut schur = Mat::<f64>::zeros(m, m);
        model.assemble_schur(&w, schur.as_mut());
        let mut max_err = 0.0f64;
        for j in 0..m {
            for i in j..m {
                let mut want = 0.0;
                for k in 0..2 {
                    want += inner(
                        basis[i][k].as_ref(),
                        wrw(w[k].as_ref(), basis[j][k].as_ref()).as_ref(),
                    );
                }
                max_err = max_err.max((schur[(i, j)] - want).abs() / (1.0 + want.abs()));
            }
        }
        assert!(max_err < 1e-12, "max relative error {max_err}");
        // The adjoint: ⟨𝒜ᵀ(e_i), R⟩ = 𝒜(R)_i.
        let r: Vec<Mat<f64>> = [s1, s2].iter().map(|&s| sym_rand(s, &mut seed)).collect();
        let a = model.adj(&r);
        for i in 0..m {
            let want: f64 = (0..2)
                .map(|k| inner(basis[i][k].as_ref(), r[k].as_ref()))
                .sum();
            assert!(
                (a[i] - want).abs() < 1e-12 * (1.0 + want.abs()),
                "adjoint {i}: {} vs {want}",
                a[i]
            );
        }
        // The matrix-free product agrees with the assembled matrix.
        let v: Vec<f64> = (0..m).map(|_| pseudo(&mut seed)).collect();
        let mv = model.schur_apply(&w, &v);
        for i in 0..m {
            let want: f64 = (0..m)
                .map(|j| if i >= j { schur[(i, j)] } else { schur[(j, i)] } * v[j])
                .sum();
            assert!((mv[i] - want).abs() < 1e-10 * (1.0 + want.abs()));
        }
    }
}
