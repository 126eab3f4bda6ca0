//! # phs-py — the Python package `phs_obsf`
//!
//! PyO3 bindings of the design, certificates and simulation (built with maturin as an abi3
//! wheel for CPython ≥ 3.9; see `docs/python.md`):
//!
//! * [`model`] — `LinearPhs(J, R, Q, B)` from NumPy arrays (validated by `phs_core`), and
//!   `LinearPhs.from_config(path)` for every model kind of the configs;
//! * [`design`] — `observer_lmi`, `observer_lqe`, `observer_place`, `feedback_lmi`, `feedback_constructive` with
//!   the paper's keyword names (`Lambda1`, `Xi2`, `gamma`, `Gamma1`, `Delta1`, …; a scalar `c`
//!   means `c·I`), returning `ObserverGain` / `Controller` objects whose matrices are NumPy
//!   arrays and whose `certificate` is a dict; `Controller.closed_loop()` (Proposition 2);
//! * [`pipeline`] — `design(config_path)`, `simulate(config_path, design=None)` and
//!   `sweep(…, jobs=…)`, the functions behind `cargo xtask design / simulate / sweep`;
//! * [`statespace`] — `to_statespace()` into python-control (imported on demand);
//! * [`convert`] — the NumPy input policy (dtype, layout, shape, finiteness);
//! * [`errors`] — the exception hierarchy (`ModelError`, `Infeasible` with its `max_margin`, …).
//!
//! ## Layers
//!
//! A module names only modules of the layers below its own (checked by `tests/tests/tidy.rs`):
//!
//! ```text
//! pipeline                     — config runs, over the design objects
//! design                       — observer and controller designs
//! model                        — LinearPhs
//! statespace                   — python-control
//! convert errors               — NumPy input policy; exceptions
//! ```
//!
//! The Rust designs run with the GIL released.

pub mod convert;
pub mod design;
pub mod errors;
pub mod model;
pub mod pipeline;
pub mod statespace;

use pyo3::prelude::*;

/// Pins OpenBLAS (Clarabel's PSD cones, the LAPACK Schur solvers, the structured solver's
/// dense kernels) to one thread, as `cargo xtask` runs it (`OPENBLAS_NUM_THREADS = 1` in
/// `.cargo/config.toml`): its multi-threaded kernels round differently, and a design from
/// Python must equal the CLI's bit for bit whatever the caller's environment.
fn single_threaded_blas() {
    extern "C" {
        fn openblas_set_num_threads(num_threads: std::ffi::c_int);
    }
    // SAFETY: an OpenBLAS API function without preconditions (the library is linked through
    // phs-lmi's `openblas-src`).
    unsafe { openblas_set_num_threads(1) };
}

/// The Python module `phs_obsf`.
#[pymodule]
fn phs_obsf(m: &Bound<'_, PyModule>) -> PyResult<()> {
    single_threaded_blas();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    m.add_class::<model::PyLinearPhs>()?;
    m.add_class::<design::PyObserverGain>()?;
    m.add_class::<design::PyController>()?;
    m.add_class::<design::PyClosedLoop>()?;
    m.add_function(wrap_pyfunction!(design::observer_lmi, m)?)?;
    m.add_function(wrap_pyfunction!(design::observer_lqe, m)?)?;
    m.add_function(wrap_pyfunction!(design::observer_place, m)?)?;
    m.add_function(wrap_pyfunction!(design::feedback_lmi, m)?)?;
    m.add_function(wrap_pyfunction!(design::feedback_constructive, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::design, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::sweep, m)?)?;
    Ok(())
}
