//! The exceptions of `phs_obsf` and the mapping of the Rust errors onto them.
//!
//! The hierarchy is defined in Python (so that an exception can derive from both the package's
//! base class and `ValueError`, which `pyo3::create_exception!` cannot express):
//!
//! ```text
//! Error(Exception)
//! ├── ShapeError(Error, ValueError)      an array argument of the wrong dimension or shape
//! ├── NonFiniteError(Error, ValueError)  an argument with a NaN or ±∞ entry
//! ├── InputTypeError(Error, TypeError)   an argument of the wrong type (dtype, bool, …)
//! ├── ModelError(Error, ValueError)      a model property (J = −Jᵀ, R ⪰ 0, Q ≻ 0, rank B)
//! ├── ParameterError(Error, ValueError)  a design parameter (Λ₁ ≺ Λ₂, Γ₁ ⪰ 0, D_c ≻ 0, α, …)
//! ├── ConfigError(Error, ValueError)     a config file (file:line:col: key: reason)
//! ├── Infeasible(Error)                  the LMIs have no solution; .max_margin, .problem, .status
//! ├── CertificateError(Error)            a design whose independent certificate failed
//! ├── SolverError(Error)                 the SDP backend stopped without an answer
//! ├── DesignError(Error)                 a design's precondition failed (A_D − LC not
//! │                                      Hurwitz, a marginal mode), or config designs
//! │                                      failed (.failed, .designs)
//! └── SimulationError(Error)             a closed loop could not be simulated
//! ```

use phs_core::PhsError;
use phs_lmi::LmiError;
use phs_pipeline::PipelineError;
use pyo3::prelude::*;
use pyo3::sync::GILOnceCell;
use pyo3::types::{PyDict, PyModule};

const HIERARCHY: &str = r#"
class Error(Exception):
    """Base class of every phs_obsf error."""

class ShapeError(Error, ValueError):
    """An array argument has the wrong dimension or shape.

    The message reads "NAME has shape (r, c), expected (R, C)" (or "expected a 2-D array",
    "expected a square array", "expected a 1-D array").
    """

class NonFiniteError(Error, ValueError):
    """An argument holds NaN or an infinity; the message names the argument and the entry."""

class InputTypeError(Error, TypeError):
    """An argument has the wrong type: a boolean, complex, object or string array where real
    numbers are expected, or an object of the wrong class."""

class ModelError(Error, ValueError):
    """A model property is wrong (J = -J^T, R >= 0, Q > 0, rank B = m)."""

class ParameterError(Error, ValueError):
    """A design or simulation parameter is invalid (symmetry, ordering such as Gamma1 <= Gamma2,
    Dc > 0, alpha, the solver name, a time grid)."""

class ConfigError(Error, ValueError):
    """A config file is invalid; the message names the file, line, key and reason."""

class Infeasible(Error):
    """The LMIs of a design have no solution.

    Attributes: problem (which LMI system), status (the solver's status), max_margin (the
    largest relative margin tau* reached, or None when the solver certified infeasibility
    without a margin formulation).
    """

    def __init__(self, message, problem=None, status=None, max_margin=None):
        super().__init__(message)
        self.problem = problem
        self.status = status
        self.max_margin = max_margin

class CertificateError(Error):
    """A design was computed but its solver-independent certificate failed.

    Attribute: failures (one message per failed check).
    """

    def __init__(self, message, failures=()):
        super().__init__(message)
        self.failures = list(failures)

class SolverError(Error):
    """The SDP backend stopped without a usable answer."""

class DesignError(Error):
    """A design could not be made.

    Raised by the design functions when a precondition of the method fails (Corollary 2
    needs A_D - L C Hurwitz: an unstable or marginally stable observer gain L), and by
    design() when designs of a config failed.

    Attributes: failed (name -> message), designs (name -> Controller, the designs that
    passed); both empty for the design functions.
    """

    def __init__(self, message, failed=None, designs=None):
        super().__init__(message)
        self.failed = dict(failed or {})
        self.designs = dict(designs or {})

class SimulationError(Error):
    """A closed loop could not be simulated (a scenario of a config, or simulate() on a plant)."""
"#;

/// The names of the exception classes, in the order of `HIERARCHY`.
pub const NAMES: [&str; 12] = [
    "Error",
    "ShapeError",
    "NonFiniteError",
    "InputTypeError",
    "ModelError",
    "ParameterError",
    "ConfigError",
    "Infeasible",
    "CertificateError",
    "SolverError",
    "DesignError",
    "SimulationError",
];

static CLASSES: GILOnceCell<Py<PyModule>> = GILOnceCell::new();

fn classes(py: Python<'_>) -> PyResult<&Bound<'_, PyModule>> {
    CLASSES
        .get_or_try_init(py, || {
            PyModule::from_code(
                py,
                &std::ffi::CString::new(HIERARCHY).expect("no NUL in the hierarchy source"),
                c"phs_obsf/errors.py",
                c"phs_obsf.errors",
            )
            .map(|m| m.unbind())
        })
        .map(|m| m.bind(py))
}

/// Adds the exception classes to the module `m` (and re-homes them as `phs_obsf.NAME`).
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let c = classes(m.py())?;
    for name in NAMES {
        let cls = c.getattr(name)?;
        cls.setattr("__module__", "phs_obsf")?;
        m.add(name, cls)?;
    }
    Ok(())
}

/// An exception of class `name` built with `args` and keyword arguments `kwargs`.
pub fn new_err(
    py: Python<'_>,
    name: &str,
    message: String,
    kwargs: Option<&Bound<'_, PyDict>>,
) -> PyErr {
    let build = || -> PyResult<PyErr> {
        let cls = classes(py)?.getattr(name)?;
        let value = cls.call((message.clone(),), kwargs)?;
        Ok(PyErr::from_value(value))
    };
    build().unwrap_or_else(|e| e)
}

/// A shape as NumPy prints it: `(8,)`, `(8, 7)`.
pub fn fmt_shape(s: &[usize]) -> String {
    match s {
        [a] => format!("({a},)"),
        _ => format!(
            "({})",
            s.iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// `ShapeError`: "NAME has shape (r, c), expected EXPECTED" — the one format of every shape
/// message (`expected` is a shape such as `(8, 8)` or a phrase such as `a 2-D array`).
pub fn shape_err(py: Python<'_>, name: &str, got: &[usize], expected: &str) -> PyErr {
    new_err(
        py,
        "ShapeError",
        format!("{name} has shape {}, expected {expected}", fmt_shape(got)),
        None,
    )
}

/// `NonFiniteError` with `message`.
pub fn non_finite_err(py: Python<'_>, message: String) -> PyErr {
    new_err(py, "NonFiniteError", message, None)
}

/// `InputTypeError` with `message`.
pub fn type_err(py: Python<'_>, message: String) -> PyErr {
    new_err(py, "InputTypeError", message, None)
}

/// `ParameterError` with `message`.
pub fn param_err(py: Python<'_>, message: String) -> PyErr {
    new_err(py, "ParameterError", message, None)
}

/// The exception of a model error: `ShapeError`, `NonFiniteError`, or `ModelError` for the
/// structural properties.
pub fn model_err(py: Python<'_>, e: &PhsError) -> PyErr {
    let class = match e {
        PhsError::Shape { .. } => "ShapeError",
        PhsError::NonFinite { .. } => "NonFiniteError",
        _ => "ModelError",
    };
    new_err(py, class, e.to_string(), None)
}

/// The exception of a design-layer error.
pub fn lmi_err(py: Python<'_>, e: &LmiError) -> PyErr {
    let message = e.to_string();
    match e {
        // A precondition of the method on the gain or the model (Corollary 2 needs
        // A_L = A_D − LC Hurwitz): the design cannot be made, the model itself is valid.
        LmiError::Model {
            source: PhsError::NotHurwitz { .. },
            ..
        } => new_err(py, "DesignError", message, None),
        LmiError::Model { source, .. } => match source {
            PhsError::Shape { .. } => new_err(py, "ShapeError", message, None),
            PhsError::NonFinite { .. } => new_err(py, "NonFiniteError", message, None),
            _ => new_err(py, "ModelError", message, None),
        },
        LmiError::Parameter { .. } | LmiError::Placement { .. } => {
            new_err(py, "ParameterError", message, None)
        }
        LmiError::Marginal { .. } => new_err(py, "DesignError", message, None),
        LmiError::Infeasible {
            problem,
            status,
            max_margin,
            ..
        } => {
            let kw = PyDict::new(py);
            let set = || -> PyResult<()> {
                kw.set_item("problem", problem)?;
                kw.set_item("status", format!("{status:?}"))?;
                kw.set_item("max_margin", *max_margin)?;
                Ok(())
            };
            match set() {
                Ok(()) => new_err(py, "Infeasible", message, Some(&kw)),
                Err(err) => err,
            }
        }
        LmiError::Certificate { failures, .. } => {
            let kw = PyDict::new(py);
            match kw.set_item("failures", failures.clone()) {
                Ok(()) => new_err(py, "CertificateError", message, Some(&kw)),
                Err(err) => err,
            }
        }
        LmiError::Backend { .. } | LmiError::SolverFailed { .. } | LmiError::Unavailable(..) => {
            new_err(py, "SolverError", message, None)
        }
    }
}

/// A config-level error (`ConfigError`): the pipeline's error, located in the config where it
/// comes from one.
pub fn config_err(py: Python<'_>, e: impl Into<PipelineError>) -> PyErr {
    new_err(py, "ConfigError", e.into().to_string(), None)
}
