//! A design record re-checked from its own matrices: the certificate of both stages is
//! recomputed by the functions of [`crate::certificate`] from what the record holds (`A, B, C,
//! D_c, L, K, J_c, R_c, Q_c, B_c`, the [`crate::design::FeedbackStructure`] and the
//! [`crate::observer_structure::ObserverStructure`]), and the certificate stored in the record
//! is only compared with the recomputed one.
//!
//! Besides the certificates' own checks, the record must be consistent with itself:
//! `B_c = L`, `A_c = (J_c − R_c)Q_c` and `(J_c, R_c, Q_c)` a PHS. The tolerances are the stored
//! ones, each capped at [`CertTol::default`] (a record cannot loosen its own checks).
//!
//! A stored certificate is **stale** when it does not describe the record's matrices: it does
//! not pass, its checks have other names, or a Hurwitz margin differs from the recomputed one
//! by more than [`STALE_RTOL`] of the spectral radius, or a bound's relative margin by more
//! than [`STALE_RTOL`]` · max(1, |margin|)`.

use faer::{Mat, MatRef};
use phs_core::dense::{matmul, sym_eig_range};
use phs_core::PhController;

use crate::certificate::{
    self, BoundCheck, BoundPair, CertTol, FeedbackCertificate, HurwitzCheck, ObserverCertificate,
};
use crate::design::{DesignRecord, RecordCertificate};
use crate::error::{Ctx, LmiError};
use crate::observer_structure::ObserverStructure;
use crate::placement::{PlaceParams, Placement};

/// Largest relative difference between a stored and a recomputed margin (the recomputation
/// works on the very matrices the design computed, so the two agree to rounding).
pub const STALE_RTOL: f64 = 1e-6;

/// Why a record does not re-check.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RecheckError {
    /// The record lacks what the recomputation needs.
    #[error("{0}; run `design` again to write a file that carries it")]
    Missing(String),
    /// The certificate recomputed from the record's matrices fails.
    #[error("the certificate recomputed from the file's matrices fails: {}", .0.join("; "))]
    Fails(Vec<String>),
    /// The stored certificate does not describe the record's matrices.
    #[error("the stored certificate is stale: {0}")]
    Stale(String),
    /// A numerical step of the recomputation failed.
    #[error("the certificate could not be recomputed: {0}")]
    Numerical(String),
}

impl From<LmiError> for RecheckError {
    fn from(e: LmiError) -> Self {
        RecheckError::Numerical(e.to_string())
    }
}

/// Recomputes the record's certificate from its matrices and compares the stored one with it;
/// returns the recomputed certificate.
pub fn recheck(rec: &DesignRecord) -> Result<RecordCertificate, RecheckError> {
    let recomputed = recertify(rec)?;
    if !recomputed.pass {
        let mut f = recomputed.observer.failures.clone();
        f.extend(recomputed.feedback.failures.iter().cloned());
        return Err(RecheckError::Fails(f));
    }
    compare(&rec.certificate, &recomputed)?;
    Ok(recomputed)
}

/// The stored tolerances, each capped at the default.
fn capped(t: &CertTol) -> CertTol {
    let d = CertTol::default();
    CertTol {
        matching: if t.matching <= d.matching {
            t.matching
        } else {
            d.matching
        },
        bound: if t.bound <= d.bound { t.bound } else { d.bound },
    }
}

/// `‖x − y‖_F / ‖y‖_F` (`‖x − y‖_F` when `y = 0`).
fn rel_diff(x: MatRef<'_, f64>, y: MatRef<'_, f64>) -> f64 {
    let num = (x.to_owned() - y).norm_l2();
    let den = y.norm_l2();
    if den > 0.0 {
        num / den
    } else {
        num
    }
}

/// Both certificates recomputed from the record (see the module docs).
pub fn recertify(rec: &DesignRecord) -> Result<RecordCertificate, RecheckError> {
    let bdc = matmul(rec.b.as_ref(), rec.dc.as_ref());
    let a_d = &rec.a - matmul(bdc.as_ref(), rec.c.as_ref());
    let fs = rec.feedback_structure.as_ref().ok_or_else(|| {
        RecheckError::Missing(
            "no `feedback_structure` (X, A_c, Gamma1, Gamma2, Delta1, Delta2, balancing)".into(),
        )
    })?;
    let ftol = capped(&rec.certificate.feedback.tolerances);
    let otol = capped(&rec.certificate.observer.tolerances);
    let observer = recertify_observer(rec, a_d.as_ref(), &fs.balancing, &otol)?;
    let feedback = recertify_feedback(rec, a_d.as_ref(), &ftol)?;
    let pass = observer.pass && feedback.pass;
    Ok(RecordCertificate {
        observer,
        feedback,
        pass,
    })
}

fn recertify_feedback(
    rec: &DesignRecord,
    a_d: MatRef<'_, f64>,
    tol: &CertTol,
) -> Result<FeedbackCertificate, RecheckError> {
    let fs = rec
        .feedback_structure
        .as_ref()
        .ok_or_else(|| RecheckError::Missing("no `feedback_structure`".into()))?;
    let n = rec.a.nrows();
    if fs.balancing.len() != n || fs.balancing.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return Err(RecheckError::Fails(vec![format!(
            "feedback_structure.balancing: needs {n} positive finite entries, has {}",
            fs.balancing.len()
        )]));
    }
    let controller = PhController::new(
        rec.jc.clone(),
        rec.rc.clone(),
        rec.qc.clone(),
        rec.bc.clone(),
        rec.dc.clone(),
    )
    .map_err(|e| RecheckError::Fails(vec![format!("(Jc, Rc, Qc, Bc, Dc) is not a PHS: {e}")]))?;
    let p = &fs.params;
    crate::feedback::check_corollary2_params(p, n)
        .map_err(|e| RecheckError::Fails(vec![format!("feedback_structure: {e}")]))?;
    let (g1min, _) = sym_eig_range("Gamma1", p.gamma1.as_ref()).ctx("feedback_structure")?;
    let mut cert = certificate::certify_feedback(
        &rec.certificate.feedback.method,
        &certificate::FeedbackInputs {
            a_d,
            b: rec.b.as_ref(),
            c: rec.c.as_ref(),
            l: rec.l.as_ref(),
            k: rec.k.as_ref(),
            controller: &controller,
            jc_raw: rec.jc.as_ref(),
            x: fs.x.as_ref(),
            gamma: BoundPair {
                name: "Gamma",
                lower: p.gamma1.as_ref(),
                upper: p.gamma2.as_ref(),
            },
            delta: BoundPair {
                name: "Delta",
                lower: p.delta1.as_ref(),
                upper: p.delta2.as_ref(),
            },
            d: &fs.balancing,
            require_osp: g1min > 0.0,
        },
        tol,
    )?;
    // The record's own consistency: B_c = L, A_c = (J_c − R_c)Q_c.
    for (name, x, y) in [
        ("Bc = L", rec.bc.as_ref(), rec.l.as_ref()),
        (
            "A_c = (Jc - Rc) Qc",
            fs.a_c.as_ref(),
            controller.a().as_ref(),
        ),
    ] {
        let r = rel_diff(x, y);
        if !(r <= tol.matching) {
            cert.failures.push(format!(
                "{name}: relative residual {r:.3e} > {:.1e}",
                tol.matching
            ));
        }
    }
    cert.pass = cert.failures.is_empty();
    Ok(cert)
}

fn recertify_observer(
    rec: &DesignRecord,
    a_d: MatRef<'_, f64>,
    d: &[f64],
    tol: &CertTol,
) -> Result<ObserverCertificate, RecheckError> {
    let (l, c) = (rec.l.as_ref(), rec.c.as_ref());
    let stored = &rec.certificate.observer;
    let missing = |what: &str| {
        RecheckError::Missing(format!(
            "no `observer_structure` with {what} for the `{}` observer",
            stored.method
        ))
    };
    match &rec.observer_structure {
        Some(ObserverStructure::Corollary1(s)) => {
            if d.len() != a_d.nrows() {
                return Err(missing("a balancing of the right length"));
            }
            Ok(certificate::certify_observer_lmi(
                &certificate::ObserverLmiInputs {
                    a_d,
                    c,
                    l,
                    jd: s.j_d.as_ref(),
                    rd: s.r_d.as_ref(),
                    qd: s.q_d.as_ref(),
                    x: s.x_d.as_ref(),
                    b_perp: s.b_perp.as_ref(),
                    lambda: BoundPair {
                        name: "Lambda",
                        lower: s.lambda1.as_ref(),
                        upper: s.lambda2.as_ref(),
                    },
                    xi: BoundPair {
                        name: "Xi",
                        lower: s.xi1.as_ref(),
                        upper: s.xi2.as_ref(),
                    },
                    d,
                },
                tol,
            )?)
        }
        Some(ObserverStructure::Lqe { p, weights }) => {
            let w = weights
                .as_ref()
                .ok_or_else(|| missing("the weights Qbar, Rbar"))?;
            Ok(certificate::certify_observer_lqe(
                a_d,
                c,
                l,
                p.as_ref(),
                w.q_bar.as_ref(),
                w.r_bar.as_ref(),
                w.n_bar.as_ref().map(|m| m.as_ref()),
                crate::observer::RICCATI_TOL,
                tol,
            )?)
        }
        Some(ObserverStructure::Placement {
            requested,
            eigenvector_condition,
            ..
        }) => {
            let pc = stored
                .placement
                .as_ref()
                .ok_or_else(|| missing("the pole check"))?;
            let mut params = PlaceParams::new(requested.iter().map(|p| (p[0], p[1])).collect());
            params.pole_tol = pc.tolerance.min(PlaceParams::new(vec![]).pole_tol);
            let placement = Placement {
                k: Mat::zeros(0, 0),
                eigenvector_condition: *eigenvector_condition,
                iterations: pc.iterations,
                converged: pc.converged,
            };
            Ok(certificate::certify_observer_place(
                a_d, c, l, &params, &placement, tol,
            )?)
        }
        None => Err(missing("its structure")),
    }
}

/// `Ok` when `stored` describes the same checks as `recomputed` (see the module docs), else
/// [`RecheckError::Stale`] with the first difference.
pub fn compare(
    stored: &RecordCertificate,
    recomputed: &RecordCertificate,
) -> Result<(), RecheckError> {
    if !stored.pass || !stored.observer.pass || !stored.feedback.pass {
        return Err(stale("`certificate.pass` is false in the file"));
    }
    if stored.observer.method != recomputed.observer.method {
        return Err(stale(format!(
            "certificate.observer.method is {:?}, the file's observer structure is {:?}",
            stored.observer.method, recomputed.observer.method
        )));
    }
    hurwitz_same(
        "certificate.observer.error_dynamics",
        &stored.observer.error_dynamics,
        &recomputed.observer.error_dynamics,
    )?;
    bounds_same(
        "certificate.observer.bounds",
        &stored.observer.bounds,
        &recomputed.observer.bounds,
    )?;
    bounds_same(
        "certificate.feedback.bounds",
        &stored.feedback.bounds,
        &recomputed.feedback.bounds,
    )?;
    if stored.feedback.hurwitz.len() != recomputed.feedback.hurwitz.len() {
        return Err(stale(
            "certificate.feedback.hurwitz: another number of checks",
        ));
    }
    for (s, r) in stored
        .feedback
        .hurwitz
        .iter()
        .zip(&recomputed.feedback.hurwitz)
    {
        hurwitz_same("certificate.feedback.hurwitz", s, r)?;
    }
    let (sp, rp) = (&stored.feedback.passivity, &recomputed.feedback.passivity);
    if (sp.isp, sp.osp, sp.zsd) != (rp.isp, rp.osp, rp.zsd) {
        return Err(stale(format!(
            "certificate.feedback.passivity: ISP/OSP/ZSD are {}/{}/{} in the file, recomputed \
             {}/{}/{}",
            sp.isp, sp.osp, sp.zsd, rp.isp, rp.osp, rp.zsd
        )));
    }
    Ok(())
}

fn hurwitz_same(at: &str, s: &HurwitzCheck, r: &HurwitzCheck) -> Result<(), RecheckError> {
    let scale = r.spectral_radius.max(f64::MIN_POSITIVE);
    if s.name != r.name || !((s.margin - r.margin).abs() <= STALE_RTOL * scale) {
        return Err(stale(format!(
            "{at}[\"{}\"].margin is {:.6e} in the file, recomputed {:.6e} (\"{}\")",
            s.name, s.margin, r.margin, r.name
        )));
    }
    Ok(())
}

fn bounds_same(at: &str, s: &[BoundCheck], r: &[BoundCheck]) -> Result<(), RecheckError> {
    if s.len() != r.len() {
        return Err(stale(format!(
            "{at}: {} checks in the file, {} recomputed",
            s.len(),
            r.len()
        )));
    }
    for (s, r) in s.iter().zip(r) {
        let tol = STALE_RTOL * r.relative_margin.abs().max(1.0);
        if s.name != r.name || !((s.relative_margin - r.relative_margin).abs() <= tol) {
            return Err(stale(format!(
                "{at}[\"{}\"].relative_margin is {:.6e} in the file, recomputed {:.6e} (\"{}\")",
                s.name, s.relative_margin, r.relative_margin, r.name
            )));
        }
    }
    Ok(())
}

/// [`RecheckError::Stale`].
fn stale(why: impl Into<String>) -> RecheckError {
    RecheckError::Stale(why.into())
}
