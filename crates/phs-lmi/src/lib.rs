//! # phs-lmi — the design layer of the paper (Section II)
//!
//! From the matrices of a PHS to a certified OBSF controller: the observer gain `L` by
//! Corollary 1, the PH controller by Corollary 2, and the certificate recomputed from the
//! returned matrices only (a failing certificate is an error).
//!
//! ```
//! use faer::{mat, Mat};
//! use phs_lmi::design::DesignOptions;
//! use phs_lmi::feedback::{feedback_lmi, Corollary2Params};
//! use phs_lmi::observer::{observer_lmi, Corollary1Params};
//!
//! // Two masses, two springs, damping on mass 1; force on mass 2, its velocity measured.
//! let j = mat![[0., 0., 1., 0.], [0., 0., -1., 1.], [-1., 1., 0., 0.], [0., -1., 0., 0.]];
//! let r = Mat::from_fn(4, 4, |i, k| if (i, k) == (2, 2) { 0.1 } else { 0.0 });
//! let q = Mat::from_fn(4, 4, |i, k| if i == k { [2.0, 1.0, 1.0, 1.0][i] } else { 0.0 });
//! let plant = phs_core::LinearPhs::new(j, r, q, mat![[0.], [0.], [0.], [1.]])?;
//! let (dc, opts) = (mat![[0.5]], DesignOptions::default());
//! let p1 = Corollary1Params::scaled_identity(4, 1, 0.01, 1e3, 0.01, 1e3, 1.0);
//! let obs = observer_lmi(&plant, dc.as_ref(), &p1, &opts)?;
//! let p2 = Corollary2Params::scaled_identity(4, 1e-3, 1e3, 1e-3, 1e3);
//! let fb = feedback_lmi(&plant, dc.as_ref(), obs.l.as_ref(), &p2, &opts)?;
//! let cert = &fb.certificate;
//! assert!(cert.hurwitz.iter().all(|h| h.margin > 0.0) && cert.matching_residual < 1e-8);
//! assert!(cert.passivity.isp && cert.passivity.osp && cert.passivity.zsd);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! * [`analytic_centre`] — the analytic centre of an LMI system (damped Newton on the
//!   log-det barrier), the default design point.
//! * [`problem`] — backend-neutral LMI problems (`C + Σ A X Bᵀ + B X Aᵀ ⪰ 0`).
//! * [`clarabel_backend`] — compiles an [`problem::LmiProblem`] to Clarabel's conic form.
//! * [`structured`] — a primal–dual interior-point SDP solver that exploits the structure of
//!   these LMIs (Schur complement assembled from Kronecker identities).
//! * [`lyapunov`], [`riccati`] — dense Lyapunov (Bartels–Stewart) and CARE solvers, LQE / LQR.
//! * [`observer`] — Proposition 1 / Corollary 1 (eqs. (7)–(9), (12)–(13)) and its dual for the
//!   observer gain `L` (Remark 2), the LQE observer and the pole-placement observer.
//! * [`observer_structure`] — the observer's own structure (`X_d … S_d`, `P`, poles) as
//!   recorded beside `L` in a design file.
//! * [`placement`] — eigenvalue assignment with robust eigenvectors (Kautsky–Nichols–Van
//!   Dooren), the pole-placement request and the pole record of its certificate.
//! * [`feedback`] — Corollary 2 (eq. (14)): the PH controller `(J_c, R_c, Q_c, B_c = L, D_c)`
//!   and `K = B_cᵀQ_c`, by SDP, by the constructive Lyapunov design of the proof, and the
//!   `relax` mode.
//! * [`certificate`] — solver-independent certificates of every design.
//! * [`scaling`] — diagonal state balancing used to solve every SDP in well-scaled coordinates.
//! * [`normalize`] — block normalizations and margin metrics (Cholesky factors of widths,
//!   geometric means), shared by the designs and the certificates.
//! * [`options`] — design options (backend, centring, solver settings) and the stage report.
//! * [`margin`] — the margin ("which point") formulation of every SDP design and the honest
//!   mapping of a backend's status to errors.
//! * [`design`] — the serializable [`design::DesignRecord`] of an OBSF design (and the options,
//!   re-exported).
//! * [`recheck`] — a design record's certificate recomputed from the record's own matrices and
//!   compared with the stored one (how a design file is read back).
//!
//! ## Layers
//!
//! Module imports point one way: a module names only modules of the layers below its own
//! (checked by `tests/tests/tidy.rs`). The numerical kernels know nothing of designs or
//! certificates, so the types that [`error`] and [`certificate`] name (`PlacementError`,
//! `PoleCheck`) live in [`placement`].
//!
//! ```text
//! recheck                                   — a record re-checked
//! design                                    — the design record
//! feedback observer_structure               — Corollary 2; the observer's structure
//! observer                                  — the observer designs
//! margin                                    — the margin formulation, one SDP stage solved
//! options                                   — design options, the choice of backend
//! certificate                               — the certificates
//! normalize scaling                         — block normalizations; balancing
//! error                                     — LmiError
//! kernels:
//!     placement riccati analytic_centre clarabel_backend
//!     lyapunov structured                   — LAPACK wrappers; the structured SDP solver
//! leaves:
//!     problem progress threads
//! ```
// `!(x > tol)` is used on purpose throughout: it is true for NaN, so a NaN never passes a check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod analytic_centre;
pub mod certificate;
pub mod clarabel_backend;
pub mod design;
pub mod error;
pub mod feedback;
pub mod lyapunov;
pub mod margin;
pub mod normalize;
pub mod observer;
pub mod observer_structure;
pub mod options;
pub mod placement;
pub mod problem;
pub mod progress;
pub mod recheck;
pub mod riccati;
pub mod scaling;
pub mod structured;
pub mod threads;

pub use error::{LmiError, LmiResult};
