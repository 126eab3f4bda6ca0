//! # phs-sim — structure-preserving simulation of PHS closed loops
//!
//! A mass–spring pair damped by the feedthrough law `u = −D_c y`: the implicit midpoint rule
//! keeps the discrete energy balance `H_{k+1} − H_k = −Δt D_c y_{k+½}²` to rounding, so the
//! energy never increases.
//!
//! ```
//! use faer::mat;
//! use phs_sim::{ControlLaw, LinearClosedLoop, Observer, Probe, ProbeKind, Recording};
//! use phs_sim::{Reference, SparseLinearPlant};
//!
//! let (j, r) = (mat![[0.0, 1.0], [-1.0, 0.0]], mat![[0.0, 0.0], [0.0, 0.0]]);
//! let (q, b) = (mat![[2.0, 0.0], [0.0, 1.0]], mat![[0.0], [1.0]]);
//! let plant = SparseLinearPlant::from_dense(&phs_core::LinearPhs::new(j, r, q, b)?);
//! let law = ControlLaw::FeedthroughOnly { dc: mat![[0.5]] };
//! let sim = LinearClosedLoop::new(&plant, Observer::none(1), &law, 1e-3)?;
//! let rec = Recording::new(100)
//!     .with(Probe::new("H", ProbeKind::PlantEnergy))
//!     .with(Probe::new("balance", ProbeKind::PowerBalanceResidual));
//! let traj = sim.simulate(&[1.0, 0.0], &[], 10_000, &Reference::Zero, &rec)?;
//! let h = traj.signal("H").unwrap();
//! assert!(h.windows(2).all(|w| w[1] <= w[0]) && h[h.len() - 1] < 0.05 * h[0]);
//! assert!(traj.signal("balance").unwrap().iter().all(|e| e.abs() < 1e-14));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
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
//! * [`SampledLoop`] — the sampled-data loop: the plant between samples, a discrete controller
//!   with its output held, and the one-period map of a linear plant ([`sampled::one_period_map`]).
//! * [`Reference`], [`Recording`]/[`Probe`] → [`Trajectory`] (CSV), [`Metrics`] (JSON).
//!
//! ## Layers
//!
//! A module names only modules of the layers below its own (checked by `tests/tests/tidy.rs`):
//!
//! ```text
//! sampled                          — the sampled-data loop
//! linear nonlinear                 — the closed loops
//! plant record reference control   — plant, recording, references, control laws and observers
//! banded metrics                   — band LU; settling metrics
//! sparse                           — sparse kernels
//! error cpu                        — SimError; the CPU features of the kernels
//! ```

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
pub mod sampled;
pub(crate) mod sparse;

pub use control::{ControlLaw, Observer};
pub use error::{Result, SimError};
pub use linear::LinearClosedLoop;
pub use metrics::{Band, Metrics, MetricsTracker, Settling, SettlingSpec};
pub use nonlinear::{
    discrete_gradient, NewtonOptions, NewtonStats, NonlinearClosedLoop, OperatingPoint,
};
pub use plant::SparseLinearPlant;
pub use record::{Probe, ProbeKind, Recording, TrackedMetric, Trajectory};
pub use reference::Reference;
pub use sampled::SampledLoop;
