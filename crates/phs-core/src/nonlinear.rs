//! Nonlinear port-Hamiltonian systems
//!
//! ```text
//! ẋ = (J(x) − R(x)) ∇H(x) + g(x) u,    y = g(x)ᵀ ∇H(x)
//! ```

use faer::Mat;

use crate::error::Result;

/// A nonlinear PHS given by its Hamiltonian and structure maps.
pub trait NonlinearPhs: Send + Sync {
    /// State dimension.
    fn n(&self) -> usize;
    /// Input dimension.
    fn m(&self) -> usize;
    /// Errors if `x` lies outside the model's domain (e.g. a MEMS gap `q ≥ q_max`).
    fn check_state(&self, _x: &[f64]) -> Result<()> {
        Ok(())
    }
    /// `H(x)`.
    fn hamiltonian(&self, x: &[f64]) -> f64;
    /// `∇H(x)` written into `out` (length n).
    fn grad_hamiltonian(&self, x: &[f64], out: &mut [f64]);
    /// `∇²H(x)` if known analytically; `None` selects a finite-difference Hessian.
    fn hessian(&self, _x: &[f64]) -> Option<Mat<f64>> {
        None
    }
    /// `J(x) = −J(x)ᵀ`.
    fn j(&self, x: &[f64]) -> Mat<f64>;
    /// `R(x) = R(x)ᵀ ⪰ 0`.
    fn r(&self, x: &[f64]) -> Mat<f64>;
    /// `g(x)`, n×m.
    fn g(&self, x: &[f64]) -> Mat<f64>;
}
