//! # phs-discretize — structure-preserving staggered-grid finite differences for 1-D BC-PHS
//!
//! A uniform string (wave equation) on `[0, 1]`, clamped at `a` and forced at `b`: the
//! discretization is a PHS whose energy balance `dH/dt = uᵀy` holds exactly (no damping).
//!
//! ```
//! use phs_discretize::{discretize, BcPhsSpec, BoundaryCondition, End, VariableKind, VariableSpec};
//!
//! let var = |name: &str, kind, boundary| VariableSpec {
//!     name: name.into(), kind, coefficient: 1.0.into(), reciprocal: false, boundary,
//!     input_name: None, damping: None,
//! };
//! let spec = BcPhsSpec {
//!     domain: [0.0, 1.0], n_d: 20, p1: vec![vec![0.0, 1.0], vec![1.0, 0.0]], p0: None,
//!     velocity_end: End::Left,
//!     variables: vec![
//!         var("strain", VariableKind::Strain, BoundaryCondition::Input),
//!         var("momentum", VariableKind::Momentum, BoundaryCondition::Homogeneous),
//!     ],
//! };
//! let model = discretize(&spec)?;
//! assert_eq!((model.n(), model.m(), model.inputs()[0].name.as_str()), (40, 1, "strain@b"));
//! let x: Vec<f64> = (0..model.n()).map(|i| (0.3 * i as f64).sin()).collect();
//! let (u, xdot, y) = ([0.7], model.rhs(&x, &[0.7]), model.output(&x));
//! let dh: f64 = (0..40).map(|i| model.q_diag()[i] * x[i] * xdot[i]).sum();
//! assert!((dh - u[0] * y[0]).abs() < 1e-12 * dh.abs().max(1.0));
//! # Ok::<(), phs_discretize::DiscretizeError>(())
//! ```
//!
//! The scheme of Trenchant, Ramirez, Le Gorrec, Kotyczka (J. Comput. Phys. 373, 2018), used in
//! Section III-A of the paper for the Timoshenko beam, for the class of the Appendix
//!
//! ```text
//! ∂z/∂t = P₁ ∂(𝓗z)/∂ζ + (P₀ − 𝓡) 𝓗z,   ζ ∈ [a, b],
//! ```
//!
//! where `P₁` pairs strain-like with momentum-like variables, `P₀ = −P₀ᵀ`, `𝓗(ζ) > 0`
//! diagonal, `𝓡(ζ) ⪰ 0` diagonal (optional), with one velocity-imposed and one force-imposed
//! end. Momentum variables live at the nodes `a + kh`, strain variables at the half points
//! `a + (i − ½)h`, `h = 2(b − a)/(2n_d + 1)` (mirrored when the velocity end is `b`).
//! The result is the linear PHS of eq. (1), `ẋ = (J − R)Qx + Bu`, `y = BᵀQx` with
//! `J = −Jᵀ` exactly, `Q = h·diag(𝓗(ζ_i))`, so `dH/dt = −(Qx)ᵀR(Qx) + uᵀy` holds exactly.
//! See [`scheme`] for the formulas and `docs/discretization.md` for the comparison with the
//! matrices `D`, `F`, `b_ij` printed in the paper.
//!
//! Entry point: [`discretize`] on a general [`BcPhsSpec`] (the Timoshenko beam and the string
//! are instances of it in phs-examples); the result is a sparse [`Discretized`] with
//! [`Discretized::to_linear_phs`] and [`ExportedModel`] (every matrix as nested rows, for files).
//!
//! ## Layers
//!
//! A module names only modules of the layers below its own (checked by `tests/tests/tidy.rs`):
//!
//! ```text
//! scheme                       — the staggered-grid scheme: a spec to a discretized model
//! discretized                  — the sparse discretized model, its output rows and export
//! spec                         — the BC-PHS class
//! coefficient sparse           — coefficient profiles; sparse helpers
//! error                        — DiscretizeError
//! ```

pub mod coefficient;
pub mod discretized;
pub mod error;
pub mod scheme;
mod sparse;
pub mod spec;

pub use coefficient::{Coefficient, Profile, Sign};
pub use discretized::{Discretized, ExportedModel, GridVariable, InputInfo, PointQuantity};
pub use error::{DiscretizeError, Result};
pub use scheme::discretize;
pub use spec::{BcPhsSpec, BoundaryCondition, End, VariableKind, VariableSpec};
