//! # phs-lmi — the design layer of the paper (Section II)
//!
//! * [`analytic_centre`] — the analytic centre of an LMI system (damped Newton on the
//!   log-det barrier), the default design point.
//! * [`problem`] — backend-neutral LMI problems (`C + Σ A X Bᵀ + B X Aᵀ ⪰ 0`).
//! * [`clarabel_backend`] — compiles an [`problem::LmiProblem`] to Clarabel's conic form.
//! * [`structured`] — a primal–dual interior-point SDP solver that exploits the structure of
//!   these LMIs (Schur complement assembled from Kronecker identities).
//! * [`lyapunov`], [`riccati`] — dense Lyapunov (Bartels–Stewart) and CARE solvers, LQE / LQR.
//! * [`observer`] — Proposition 1 / Corollary 1 (eqs. (7)–(9), (12)–(13)) and its dual for the
//!   observer gain `L` (Remark 2), and the LQE observer.
//! * [`observer_structure`] — the observer's own structure (`X_d … S_d`, `P`, poles) as
//!   recorded beside `L` in a design file.
//! * [`placement`] — eigenvalue assignment with robust eigenvectors (Kautsky–Nichols–Van
//!   Dooren) and the pole-placement observer.
//! * [`feedback`] — Corollary 2 (eq. (14)): the PH controller `(J_c, R_c, Q_c, B_c = L, D_c)`
//!   and `K = B_cᵀQ_c`, by SDP, by the constructive Lyapunov design of the proof, and the
//!   `relax` mode.
//! * [`certificate`] — solver-independent certificates of every design.
//! * [`scaling`] — diagonal state balancing used to solve every SDP in well-scaled coordinates.
//! * [`design`] — solver selection, options and the serializable [`design::DesignRecord`].
// `!(x > tol)` is used on purpose throughout: it is true for NaN, so a NaN never passes a check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod analytic_centre;
pub mod certificate;
pub mod clarabel_backend;
pub mod design;
pub mod error;
pub mod feedback;
pub mod lyapunov;
pub mod observer;
pub mod observer_structure;
pub mod placement;
pub mod problem;
pub mod progress;
pub mod riccati;
pub mod scaling;
pub mod structured;
pub mod threads;

pub use error::{LmiError, LmiResult};
