//! The observer's own structure as recorded in a design file, beside `L`, so that a reviewer
//! can re-verify the observer from the file alone.
//!
//! * **Corollary 1 (dual)**: the dual PHS `(J_d − R_d)Q_d = A_Dᵀ − CᵀLᵀ` with `X_d = Q_d⁻¹`,
//!   `S_d = J_d − R_d` (eq. (13)), the annihilator `B⊥` of `Cᵀ` and the parameters
//!   `Λ₁, Λ₂, Ξ₁, Ξ₂, γ`. From these and the record's `A, B, C, D_c, L` every bound of
//!   Corollary 1 can be re-checked: `Λ₁ ≺ Q_d ≺ Λ₂`, `Ξ₁ ⪯ M ⪯ Ξ₂` with
//!   `M = −(E X_d B⊥ᵀ + B⊥ X_d Eᵀ)`, `E = B⊥A_Dᵀ`, `A_D = A − BD_cC`, and `R_d ≻ 0`, as well as
//!   the matching `A_Dᵀ − CᵀLᵀ = (J_d − R_d)Q_d` and `A_D − LC = Q_d(−J_d − R_d)` Hurwitz.
//! * **LQE**: the Riccati solution `P` (`L = PCᵀR̄⁻¹`) and the weights `Q̄, R̄, N̄`.
//! * **Pole placement**: the requested poles, the eigenvalues of `A_D − LC` matched to them and
//!   the eigenvector conditioning of the assignment.
//!
//! Matrices are row-major nested arrays (as everywhere in the record).

use faer::Mat;
use serde::{Deserialize, Serialize};

use crate::observer::ObserverGain;

/// The observer structure of a design record (`"observer_structure"`), tagged by `"kind"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind")]
pub enum ObserverStructure {
    /// Corollary 1 on the dual problem (Remark 2).
    #[serde(rename = "Corollary 1 (dual)")]
    Corollary1(Box<Corollary1Structure>),
    /// The LQE observer.
    #[serde(rename = "LQE")]
    Lqe {
        /// The stabilizing Riccati solution `P`.
        #[serde(rename = "P", with = "phs_core::serde_mat")]
        p: Mat<f64>,
        /// The weights `Q̄, R̄, N̄` the Riccati equation was solved with (`None` when the
        /// record was assembled without them).
        #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
        weights: Option<crate::observer::LqeParams>,
    },
    /// Pole placement.
    #[serde(rename = "pole placement")]
    Placement {
        /// Requested poles `[re, im]`.
        requested: Vec<[f64; 2]>,
        /// Eigenvalues of `A_D − LC`, matched to `requested`.
        achieved: Vec<[f64; 2]>,
        /// `κ₂` of the unit-column eigenvector matrix.
        eigenvector_condition: f64,
    },
}

/// The dual PHS of a Corollary 1 observer and the parameters it satisfies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Corollary1Structure {
    /// `X_d = Q_d⁻¹` (the LMI variable).
    #[serde(rename = "X_d", with = "phs_core::serde_mat")]
    pub x_d: Mat<f64>,
    /// `Q_d`.
    #[serde(rename = "Q_d", with = "phs_core::serde_mat")]
    pub q_d: Mat<f64>,
    /// `J_d = ½(S_d − S_dᵀ)`.
    #[serde(rename = "J_d", with = "phs_core::serde_mat")]
    pub j_d: Mat<f64>,
    /// `R_d = −½(S_d + S_dᵀ)`.
    #[serde(rename = "R_d", with = "phs_core::serde_mat")]
    pub r_d: Mat<f64>,
    /// `S_d` of eq. (13).
    #[serde(rename = "S_d", with = "phs_core::serde_mat")]
    pub s_d: Mat<f64>,
    /// The annihilator `B⊥` of `Cᵀ` used.
    #[serde(rename = "B_perp", with = "phs_core::serde_mat")]
    pub b_perp: Mat<f64>,
    /// `Λ₁`.
    #[serde(rename = "Lambda1", with = "phs_core::serde_mat")]
    pub lambda1: Mat<f64>,
    /// `Λ₂`.
    #[serde(rename = "Lambda2", with = "phs_core::serde_mat")]
    pub lambda2: Mat<f64>,
    /// `Ξ₁`.
    #[serde(rename = "Xi1", with = "phs_core::serde_mat")]
    pub xi1: Mat<f64>,
    /// `Ξ₂`.
    #[serde(rename = "Xi2", with = "phs_core::serde_mat")]
    pub xi2: Mat<f64>,
    /// `γ` of eq. (13).
    pub gamma: f64,
}

impl ObserverStructure {
    /// The structure of a designed observer (`None` for a gain without one, e.g. a gain read
    /// back from a file that did not record it).
    pub fn of(gain: &ObserverGain) -> Option<Self> {
        if let Some(d) = &gain.dual {
            let p = d.params.as_ref()?;
            return Some(ObserverStructure::Corollary1(Box::new(
                Corollary1Structure {
                    x_d: d.x.clone(),
                    q_d: d.qd.clone(),
                    j_d: d.jd.clone(),
                    r_d: d.rd.clone(),
                    s_d: d.sd.clone(),
                    b_perp: d.b_perp.clone(),
                    lambda1: p.lambda1.clone(),
                    lambda2: p.lambda2.clone(),
                    xi1: p.xi1.clone(),
                    xi2: p.xi2.clone(),
                    gamma: p.gamma,
                },
            )));
        }
        if let Some(p) = &gain.p {
            return Some(ObserverStructure::Lqe {
                p: p.clone(),
                weights: None,
            });
        }
        gain.certificate
            .placement
            .as_ref()
            .map(|pc| ObserverStructure::Placement {
                requested: pc.requested.clone(),
                achieved: pc.achieved.clone(),
                eigenvector_condition: pc.eigenvector_condition,
            })
    }
}
