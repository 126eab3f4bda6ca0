//! # phs-core — port-Hamiltonian models that validate themselves
//!
//! A mass–spring–damper as the PHS of eq. (1): the constructor checks the structure, and a
//! `J` that is not skew is refused with the matrix named.
//!
//! ```
//! use faer::mat;
//! use phs_core::{analysis::hurwitz_margin, LinearPhs, PhsError};
//!
//! let (j, r) = (mat![[0.0, 1.0], [-1.0, 0.0]], mat![[0.0, 0.0], [0.0, 0.1]]);
//! let (q, b) = (mat![[2.0, 0.0], [0.0, 1.0]], mat![[0.0], [1.0]]);
//! let plant = LinearPhs::new(j, r.clone(), q.clone(), b.clone())?;
//! // A = (J − R)Q = [[0, 1], [−2, −0.1]]: eigenvalues −0.05 ± i·√1.9975.
//! let margin = hurwitz_margin("A", plant.a().as_ref())?;
//! assert!((margin - 0.05).abs() < 1e-12);
//! // y = BᵀQx is the velocity: collocated with the force input.
//! assert_eq!(plant.c()[(0, 1)], 1.0);
//! let bad = LinearPhs::new(mat![[0.0, 1.0], [1.0, 0.0]], r, q, b);
//! assert!(matches!(bad, Err(PhsError::NotSkew { .. })));
//! # Ok::<(), PhsError>(())
//! ```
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
//! * [`discrete`] — the controller for a sample time `h` (implicit midpoint, Tustin, zero-order
//!   hold through [`expm`]) with its discrete certificate (energy balance, dissipation
//!   inequality, eigenvalues in the unit disc).
//! * [`nonlinear`] — nonlinear PHS as a trait ([`nonlinear::NonlinearPhs`], with
//!   `y = gᵀ∇H` and `f(x, u)` as provided methods), finite-difference Hessians and Jacobians
//!   with per-coordinate steps, equilibria by scaled Newton with a line search
//!   ([`nonlinear::equilibrium`]) and linearization to a [`LinearPhs`]
//!   ([`nonlinear::linearize`]).
//!
//! ## Layers
//!
//! A module names only modules of the layers below its own (checked by `tests/tests/tidy.rs`):
//!
//! ```text
//! discrete                     — the sampled controller and its certificate
//! controller nonlinear         — the PH controller; nonlinear PHS and their linearization
//! linear                       — the linear PHS of eq. (1)
//! analysis expm serde_mat      — Hurwitz and staircase analysis, expm, matrix JSON
//! dense                        — sequential dense kernels
//! error                        — PhsError
//! ```
//!
//! Matrices are `faer::Mat<f64>` in owned structs and `faer::MatRef<'_, f64>` at API boundaries.
//! Every computation here uses sequential faer kernels (`Par::Seq`), so results do not depend on
//! the number of threads.

// `!(a > b)` is used on purpose: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod analysis;
pub mod controller;
pub mod dense;
pub mod discrete;
pub mod error;
pub mod expm;
pub mod linear;
pub mod nonlinear;
pub mod serde_mat;

pub use controller::{PassivityReport, PhController};
pub use error::{PhsError, Result};
pub use linear::LinearPhs;

/// Re-export of the dense matrix type used throughout the workspace.
pub use faer::{Mat, MatMut, MatRef};
