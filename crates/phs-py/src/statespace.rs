//! `to_statespace()`: a `control.StateSpace` of python-control, imported on demand (the
//! package does not depend on python-control).

use faer::MatRef;
use pyo3::exceptions::PyImportError;
use pyo3::prelude::*;

use crate::convert::to_numpy;

/// `control.StateSpace(A, B, C, D)`, or an `ImportError` saying how to install python-control.
pub fn state_space<'py>(
    py: Python<'py>,
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
    d: MatRef<'_, f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let control = py.import("control").map_err(|e| {
        let err = PyImportError::new_err(
            "to_statespace() needs python-control, which is not installed: \
             `pip install control` (phs_obsf itself does not depend on it)",
        );
        err.set_cause(py, Some(e));
        err
    })?;
    control.getattr("StateSpace")?.call1((
        to_numpy(py, a),
        to_numpy(py, b),
        to_numpy(py, c),
        to_numpy(py, d),
    ))
}
