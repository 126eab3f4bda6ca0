//! # phs-lmi — the design layer of the paper (Section II)
//!
//! * [`problem`] — backend-neutral LMI problems (`C + Σ A X Bᵀ + B X Aᵀ ⪰ 0`).
//! * [`clarabel_backend`] — compiles an [`problem::LmiProblem`] to Clarabel's conic form.
//! * [`structured`] — a primal–dual interior-point SDP solver that exploits the structure of
//!   these LMIs (Schur complement assembled from Kronecker identities).
//! * [`lyapunov`], [`riccati`] — dense Lyapunov (Bartels–Stewart) and CARE solvers, LQE / LQR.
pub mod clarabel_backend;
pub mod lyapunov;
pub mod riccati;
pub mod problem;
pub mod structured;
