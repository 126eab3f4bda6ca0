//! # phs-discretize — structure-preserving staggered-grid finite differences for 1-D BC-PHS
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
//! [`Discretized::to_linear_phs`] and [`export_json`].

#![warn(missing_docs)]

pub mod coefficient;
pub mod discretized;
pub mod error;
pub mod scheme;
pub mod spec;

pub use coefficient::{Coefficient, Profile, Sign};
pub use discretized::{
    export_json, Discretized, ExportedModel, GridVariable, InputInfo, PointQuantity,
};
pub use error::{DiscretizeError, Result};
pub use scheme::discretize;
pub use spec::{BcPhsSpec, BoundaryCondition, End, VariableKind, VariableSpec};
