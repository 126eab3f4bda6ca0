//! # phs-core — port-Hamiltonian models that validate themselves
//!
//! The objects of Section II of Toledo, Ramirez, Wu, Le Gorrec (IEEE TAC 2023):
//!
//! * [`LinearPhs`] — the plant of eq. (1), `ẋ = (J − R)Qx + Bu`, `y = BᵀQx`, with a fallible
//!   constructor that checks `J = −Jᵀ`, `R = Rᵀ ⪰ 0`, `Q = Qᵀ ≻ 0` and `rank B = m`.
//! * [`PhController`] — the controller of eq. (11): a PHS with feedthrough
//!   `(J_c, R_c, Q_c, B_c, D_c)` whose ISP / OSP / ZSD properties are checked by matrix
//!   conditions and reported with margins.
//! * [`analysis`] — Hurwitz margins; controllability / observability by the orthogonal
//!   staircase reduction ([`analysis::controllability`], [`analysis::observability`],
//!   [`LinearPhs::check_controllable_observable`]), reliable at n = 400, with a PBH
//!   cross-check ([`analysis::pbh_margin`]) for small n.
//! * [`nonlinear`] — nonlinear PHS as a trait ([`nonlinear::NonlinearPhs`], with
//!   `y = gᵀ∇H` and `f(x, u)` as provided methods), finite-difference Hessians and Jacobians
//!   with per-coordinate steps, equilibria by scaled Newton with a line search
//!   ([`nonlinear::equilibrium`]) and linearization to a [`LinearPhs`]
//!   ([`nonlinear::linearize`]).
//!
//! Matrices are `faer::Mat<f64>` in owned structs and `faer::MatRef<'_, f64>` at API boundaries.
//! Every computation here uses sequential faer kernels (`Par::Seq`), so results do not depend on
//! the number of threads.

#![warn(missing_docs)]
// `!(a > b)` is used on purpose: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod analysis;
pub mod controller;
pub mod dense;
pub mod error;
pub mod linear;
pub mod nonlinear;
pub mod serde_mat;

pub use controller::{PassivityReport, PhController};
pub use error::{PhsError, Result};
pub use linear::LinearPhs;

/// Re-export of the dense matrix type used throughout the workspace.
pub use faer::{Mat, MatMut, MatRef};
