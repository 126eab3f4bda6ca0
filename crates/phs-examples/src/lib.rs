//! # phs-examples — the paper's two benchmark systems
//!
//! ```
//! use phs_examples::{mems::Mems, TimoshenkoParams};
//!
//! // The MEMS of Table III at the gap q* = 0.5 µm: Q* = 4.0363e−11 C, u* = 0.1083 V.
//! let mems = Mems::paper();
//! let eq = mems.equilibrium(0.5e-6)?;
//! assert!((eq.x[2] / 4.0363e-11 - 1.0).abs() < 1e-4 && (eq.u / 0.1083 - 1.0).abs() < 5e-4);
//! // Its linearization, eq. (16): the linear PHS (J, R, ∇²H(x*), g).
//! let lin = mems.linearize(&eq)?;
//! assert_eq!((lin.n(), lin.m()), (3, 1));
//! // The Timoshenko beam of Section III-A with n_d = 10 elements per variable: 40 states.
//! let beam = TimoshenkoParams::paper(10).discretize()?;
//! assert_eq!(beam.n(), 40);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! * [`mems`] — the MEMS optical switch of Section III-B (nonlinear PHS, eq. (15)) as a
//!   [`phs_core::nonlinear::NonlinearPhs`], its equilibrium and linearization (eq. (16)).
//! * [`instances`] — the Timoshenko beam of Section III-A and the vibrating string, as
//!   boundary-controlled PHS discretized by phs-discretize.
//!
//! ## Layers
//!
//! The two modules are independent (checked by `tests/tests/tidy.rs`):
//!
//! ```text
//! instances mems
//! ```
//!
//! The numerical crates' tests and benches take these models from here (one copy of each).

pub mod instances;
pub mod mems;

pub use instances::{ModelDescription, StringParams, TimoshenkoParams};
