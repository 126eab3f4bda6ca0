//! Stability and system-theoretic tests: Hurwitz margins, controllability / observability.

use faer::MatRef;

use crate::dense::eigenvalues;
use crate::error::{PhsError, Result};

/// `−max Re λ(A)`: positive iff `A` is Hurwitz. (Eigenvalues by Hessenberg + Francis QR.)
pub fn hurwitz_margin(name: &str, a: MatRef<'_, f64>) -> Result<f64> {
    let ev = eigenvalues(name, a)?;
    Ok(-ev.iter().map(|e| e.0).fold(f64::NEG_INFINITY, f64::max))
}

/// Errors unless `max Re λ(A) ≤ −margin`; returns the measured margin `−max Re λ`.
pub fn require_hurwitz(name: &str, a: MatRef<'_, f64>, margin: f64) -> Result<f64> {
    let m = hurwitz_margin(name, a)?;
    if !(m > margin) {
        return Err(PhsError::NotHurwitz { name: name.into(), max_real: -m, margin });
    }
    Ok(m)
}
