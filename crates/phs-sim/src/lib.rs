//! # phs-sim — structure-preserving simulation of PHS closed loops
//!
//! Simulates the closed loops of Toledo, Ramirez, Wu, Le Gorrec: a plant (eq. (1), or a
//! nonlinear PHS) interconnected with an observer-based state feedback written as a PH
//! controller (Proposition 2, eq. (10)–(11)):
//!
//! * [`LinearClosedLoop`] — sparse linear plant ([`SparseLinearPlant`]) + dense observer
//!   ([`Observer`]) + input law ([`ControlLaw`]), implicit midpoint with one factorization
//!   (band LU on the RCM-ordered plant block, Schur complement on the controller).
//! * [`NonlinearClosedLoop`] — nonlinear PHS ([`phs_core::nonlinear::NonlinearPhs`]) with the
//!   average-vector-field discrete gradient (exact discrete energy balance for polynomial `H`) and Newton, controller in
//!   deviation coordinates around an [`OperatingPoint`].
//! * [`Reference`], [`Recording`]/[`Probe`] → [`Trajectory`] (CSV), [`Metrics`] (JSON).

// `!(x > tol)` is deliberate throughout: it rejects NaN as well. Index loops mirror the
// matrix formulas they implement.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

pub(crate) mod banded;
pub mod control;
pub mod cpu;
pub mod error;
pub mod linear;
pub mod metrics;
pub mod nonlinear;
pub mod plant;
pub mod record;
pub mod reference;
pub(crate) mod sparse;

pub use control::{ControlLaw, Observer};
pub use error::{Result, SimError};
pub use linear::{simulate_linear, LinearClosedLoop};
pub use metrics::{Band, Metrics, Settling, SettlingSpec};
pub use nonlinear::{
    discrete_gradient, simulate_nonlinear, NewtonOptions, NewtonStats, NonlinearClosedLoop,
    OperatingPoint,
};
pub use plant::SparseLinearPlant;
pub use record::{Probe, ProbeKind, Recording, Trajectory};
pub use reference::Reference;
