//! Reference signals `r(t)` (the external port of the controller, eq. (10)–(11)).

use std::fmt;
use std::sync::Arc;

/// A reference closure `t ↦ r(t)` writing into a slice of length m.
pub type RefFn = Arc<dyn Fn(f64, &mut [f64]) + Send + Sync>;

/// A reference `r(t) ∈ ℝ^m`. In deviation coordinates (nonlinear plants) it is added to `u*`.
#[derive(Clone, Default)]
pub enum Reference {
    /// `r ≡ 0`.
    #[default]
    Zero,
    /// `r(t) = value` for `t ≥ at`, `0` before.
    Step {
        /// Switching time.
        at: f64,
        /// Value after the switch (length m).
        value: Vec<f64>,
    },
    /// Any closure writing `r(t)` into the output slice (length m).
    Func(RefFn),
}

impl fmt::Debug for Reference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Zero => write!(f, "Zero"),
            Self::Step { at, value } => write!(f, "Step {{ at: {at}, value: {value:?} }}"),
            Self::Func(_) => write!(f, "Func(..)"),
        }
    }
}

impl Reference {
    /// Wraps a closure.
    pub fn closure(f: impl Fn(f64, &mut [f64]) + Send + Sync + 'static) -> Self {
        Self::Func(Arc::new(f))
    }

    /// Writes `r(t)` into `out`.
    pub fn eval(&self, t: f64, out: &mut [f64]) {
        match self {
            Self::Zero => out.iter_mut().for_each(|v| *v = 0.0),
            Self::Step { at, value } => {
                for (o, &v) in out.iter_mut().zip(value) {
                    *o = if t >= *at { v } else { 0.0 };
                }
            }
            Self::Func(f) => f(t, out),
        }
    }

    pub(crate) fn check(&self, m: usize) -> crate::Result<()> {
        match self {
            Self::Step { at, value } => {
                if value.len() != m {
                    return Err(crate::error::invalid(
                        "reference.value",
                        format!("length {}, expected m = {m}", value.len()),
                    ));
                }
                if !at.is_finite() || value.iter().any(|v| !v.is_finite()) {
                    return Err(crate::error::invalid("reference", "non-finite step"));
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// True when `r ≡ 0` is known statically (lets the stepper skip the evaluation).
    pub(crate) fn is_zero(&self) -> bool {
        matches!(self, Self::Zero)
    }
}
