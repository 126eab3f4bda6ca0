//! # phs-examples — the paper's two benchmark systems
//!
//! * [`mems`] — the MEMS optical switch of Section III-B (nonlinear PHS, eq. (15)), its
//!   equilibrium and linearization (eq. (16)).
//! * [`instances`] — the Timoshenko beam of Section III-A and the vibrating string, as
//!   boundary-controlled PHS discretized by phs-discretize.

pub mod instances;
pub mod mems;

pub use instances::{ModelDescription, StringParams, TimoshenkoParams};
