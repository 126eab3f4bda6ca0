//! The serializable [`DesignRecord`] of an OBSF design (both stages, certificates, solver
//! summary): the top of the design layer. The options every design takes are re-exported here
//! from [`crate::options`].

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

use crate::problem::SolveStatus;

pub use crate::margin::{ANALYTIC_ACCEPT_DECREMENT, EVIDENCE_CAP};
pub use crate::normalize::Normalization;
pub use crate::options::{
    solve_problem, Centering, DesignOptions, DesignOptionsBuilder, NewtonPath, Solver,
    SolverReport, MATRIX_FREE_FROM_N,
};

/// Certificates of both stages of an OBSF design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordCertificate {
    /// Observer gain certificate.
    pub observer: crate::certificate::ObserverCertificate,
    /// PH controller certificate.
    pub feedback: crate::certificate::FeedbackCertificate,
    /// Both passed.
    pub pass: bool,
}

/// Solver summary of an OBSF design (`"solver"` of the record).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordSolver {
    /// Worst status over the stages (`Solved` if every stage solved).
    pub status: SolveStatus,
    /// Total interior-point iterations.
    pub iterations: u32,
    /// Total seconds of the SDP / closed-form solves.
    pub seconds: f64,
    /// Per-stage reports (observer SDP if any, then feedback).
    pub stages: Vec<SolverReport>,
}

/// The serializable record of one OBSF design (`{"designs": {NAME: record}}` in the CLI output).
/// Matrices are row-major nested arrays.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignRecord {
    /// Plant `A = (J − R)Q`.
    #[serde(rename = "A", with = "phs_core::serde_mat")]
    pub a: Mat<f64>,
    /// Plant `B`.
    #[serde(rename = "B", with = "phs_core::serde_mat")]
    pub b: Mat<f64>,
    /// Plant `C = BᵀQ`.
    #[serde(rename = "C", with = "phs_core::serde_mat")]
    pub c: Mat<f64>,
    /// `D_c`.
    #[serde(rename = "Dc", with = "phs_core::serde_mat")]
    pub dc: Mat<f64>,
    /// Observer gain `L`.
    #[serde(rename = "L", with = "phs_core::serde_mat")]
    pub l: Mat<f64>,
    /// `K = B_cᵀQ_c`.
    #[serde(rename = "K", with = "phs_core::serde_mat")]
    pub k: Mat<f64>,
    /// `J_c`.
    #[serde(rename = "Jc", with = "phs_core::serde_mat")]
    pub jc: Mat<f64>,
    /// `R_c`.
    #[serde(rename = "Rc", with = "phs_core::serde_mat")]
    pub rc: Mat<f64>,
    /// `Q_c`.
    #[serde(rename = "Qc", with = "phs_core::serde_mat")]
    pub qc: Mat<f64>,
    /// `B_c = L`.
    #[serde(rename = "Bc", with = "phs_core::serde_mat")]
    pub bc: Mat<f64>,
    /// Certificates.
    pub certificate: RecordCertificate,
    /// Solver summary.
    pub solver: RecordSolver,
    /// The observer's own structure (see [`crate::observer_structure`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observer_structure: Option<crate::observer_structure::ObserverStructure>,
    /// What the feedback certificate was computed from beyond the matrices above (see
    /// [`FeedbackStructure`]); `None` only in records assembled by [`DesignRecord::new`]
    /// without it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub feedback_structure: Option<FeedbackStructure>,
}

/// The controller's structure as recorded beside `K, J_c, R_c, Q_c`, so that the feedback
/// certificate can be recomputed from the record alone ([`crate::recheck`]): `X = Q_c⁻¹` (the
/// LMI variable), `A_c = (J_c − R_c)Q_c`, the parameters `Γ₁, Γ₂, Δ₁, Δ₂` of eq. (14) as the
/// evaluated matrices the certificate checked (in `relax` mode `Δ₁` is the relaxed one), and
/// the diagonal balancing `d` (`x = diag(d) z`) of the residuals in balanced coordinates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeedbackStructure {
    /// `X = Q_c⁻¹`.
    #[serde(rename = "X", with = "phs_core::serde_mat")]
    pub x: Mat<f64>,
    /// `A_c = (J_c − R_c)Q_c`, the controller's state matrix.
    #[serde(rename = "A_c", with = "phs_core::serde_mat")]
    pub a_c: Mat<f64>,
    /// `Γ₁, Γ₂, Δ₁, Δ₂` as checked by the certificate.
    #[serde(flatten)]
    pub params: crate::feedback::Corollary2Params,
    /// The balancing `d` of the certificate's scaled residuals.
    pub balancing: Vec<f64>,
}

fn severity(s: SolveStatus) -> u8 {
    match s {
        SolveStatus::Solved => 0,
        SolveStatus::AlmostSolved => 1,
        _ => 2,
    }
}

impl DesignRecord {
    /// Assembles the record of a certified observer + controller pair.
    pub fn new(
        plant: &phs_core::LinearPhs,
        dc: MatRef<'_, f64>,
        observer: &crate::observer::ObserverGain,
        feedback: &crate::feedback::FeedbackDesign,
    ) -> Self {
        let ctl = &feedback.controller;
        let mut stages = Vec::new();
        if let Some(s) = &observer.solver {
            stages.push(s.clone());
        }
        stages.push(feedback.solver.clone());
        let status = stages
            .iter()
            .map(|s| s.status)
            .max_by_key(|s| severity(*s))
            .unwrap_or(SolveStatus::Solved);
        DesignRecord {
            a: plant.a(),
            b: plant.b().to_owned(),
            c: plant.c(),
            dc: dc.to_owned(),
            l: observer.l.clone(),
            k: feedback.k.clone(),
            jc: ctl.jc().to_owned(),
            rc: ctl.rc().to_owned(),
            qc: ctl.qc().to_owned(),
            bc: ctl.bc().to_owned(),
            certificate: RecordCertificate {
                observer: observer.certificate.clone(),
                feedback: feedback.certificate.clone(),
                pass: observer.certificate.pass && feedback.certificate.pass,
            },
            solver: RecordSolver {
                status,
                iterations: stages.iter().map(|s| s.iterations).sum(),
                seconds: stages.iter().map(|s| s.seconds).sum(),
                stages,
            },
            observer_structure: crate::observer_structure::ObserverStructure::of(observer),
            feedback_structure: None,
        }
    }

    /// [`DesignRecord::new`] with the [`FeedbackStructure`] of `feedback`: the parameters
    /// `params` its certificate checked and the balancing `balancing` it used.
    pub fn certified(
        plant: &phs_core::LinearPhs,
        dc: MatRef<'_, f64>,
        observer: &crate::observer::ObserverGain,
        feedback: &crate::feedback::FeedbackDesign,
        params: &crate::feedback::Corollary2Params,
        balancing: Vec<f64>,
    ) -> Self {
        let mut rec = Self::new(plant, dc, observer, feedback);
        rec.feedback_structure = Some(FeedbackStructure {
            x: feedback.x.clone(),
            a_c: feedback.controller.a(),
            params: params.clone(),
            balancing,
        });
        rec
    }
}
