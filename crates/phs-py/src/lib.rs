//! # phs-py — the Python package `phs_obsf`
//!
//! PyO3 bindings of the design, certificates and simulation (built with maturin as an abi3
//! wheel for CPython ≥ 3.9; see `docs/python.md`):
//!
//! * [`model`] — `LinearPhs(J, R, Q, B, Dc=…)` from NumPy arrays (validated by `phs_core`,
//!   `D_c` stored on the plant), and `LinearPhs.from_config(config)` for every model kind;
//! * [`config`] — `Config(path)`, `Config.from_toml`, `Config.from_dict`: a config read once
//!   (design model, `D_c`, the nonlinear plant at its operating point); [`source`] — the
//!   `Config` object and what a `config` argument can be (a path or a `Config`);
//! * [`design`] — `observer_lmi`, `observer_lqe`, `observer_place`, `feedback_lmi`, `feedback_constructive` with
//!   the paper's keyword names (`Lambda1`, `Xi2`, `gamma`, `Gamma1`, `Delta1`, …; a scalar `c`
//!   means `c·I`), returning `ObserverGain` / `Controller` objects whose matrices are NumPy
//!   arrays, whose `certificate` is a dict and whose `E` are the observer / closed-loop
//!   eigenvalues; `Controller.closed_loop()` (Proposition 2);
//! * [`simulation`] — `simulate(plant, controller, x0=…, t=…)` (a `LinearPhs` or a `Config`,
//!   linear or nonlinear) and `simulate(config)`, the scenarios of a config;
//! * [`pipeline`] — `design(config)`, the scenario runs and `sweep(…, jobs=…)`, the functions
//!   behind `cargo xtask design / simulate / sweep`;
//! * [`statespace`] — `to_statespace()` into python-control (imported on demand);
//! * [`convert`] — the NumPy input policy (dtype, layout, shape, finiteness);
//! * [`errors`] — the exception hierarchy (`ShapeError`, `ModelError`, `Infeasible` with its
//!   `max_margin`, …).
//!
//! The Rust designs and simulations run with the GIL released. The docstrings seen from Python
//! are numpydoc (the `///` comments of the Python-facing items); the type stubs are
//! `phs_obsf.pyi` next to `Cargo.toml`, which maturin packs with `py.typed`.
//!
//! ## Layers
//!
//! A module names only modules of the layers below its own (checked by `tests/tests/tidy.rs`):
//!
//! ```text
//! simulation                   — simulate(plant or config, controller), over the rest
//! pipeline config              — config runs and their result dicts; Config's methods
//! design                       — observer and controller designs
//! model                        — LinearPhs
//! source statespace            — a config argument and the Config object; python-control
//! convert                      — NumPy input policy
//! errors                       — exceptions
//! ```

pub mod config;
pub mod convert;
pub mod design;
pub mod errors;
pub mod model;
pub mod pipeline;
pub mod simulation;
pub mod source;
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

/// The public names of the module (its `__all__`).
const PUBLIC: [&str; 14] = [
    "__version__",
    "LinearPhs",
    "Config",
    "ObserverGain",
    "Controller",
    "ClosedLoop",
    "observer_lmi",
    "observer_lqe",
    "observer_place",
    "feedback_lmi",
    "feedback_constructive",
    "design",
    "simulate",
    "sweep",
];

/// Observer-based state feedback for port-Hamiltonian systems (Toledo, Ramirez, Wu, Le Gorrec,
/// IEEE TAC 2023): LMI designs with solver-independent certificates, and closed-loop
/// simulation, from NumPy.
///
/// A mass on a spring with a damper, ``x = (q, p)``, force input, velocity output: an LQE
/// observer, the PH controller of Corollary 2, and the closed loop from ``q(0) = 1``.
///
/// >>> import numpy as np, phs_obsf
/// >>> J = np.array([[0.0, 1.0], [-1.0, 0.0]])
/// >>> R = np.diag([0.0, 0.1])
/// >>> B = np.array([[0.0], [1.0]])
/// >>> plant = phs_obsf.LinearPhs(J, R, np.eye(2), B, Dc=0.5)
/// >>> obs = phs_obsf.observer_lqe(plant, Qbar=1.0, Rbar=1.0)
/// >>> ctl = phs_obsf.feedback_lmi(plant, obs, Gamma1=1e-3, Gamma2=1e3, Delta1=1e-2, Delta2=1e2)
/// >>> ctl.certificate["pass"]
/// True
/// >>> np.round(ctl.E_observer, 4)
/// array([-0.7397-0.9312j, -0.7397+0.9312j])
/// >>> bool(np.all(ctl.E.real < 0))
/// True
/// >>> run = phs_obsf.simulate(plant, ctl, x0=[1.0, 0.0], t=np.linspace(0, 30, 301), dt=0.01,
/// ...                         settle_signal="x0")
/// >>> run["x"].shape, run["u"].shape
/// ((301, 2), (301, 1))
/// >>> run["summary"]["settled"], round(run["summary"]["settling_time"], 2)
/// (True, 11.22)
/// >>> f'{run["energy"]["final"] / run["energy"]["initial"]:.2e}'
/// '1.15e-08'
///
/// ``Error`` is the base class of every exception the package raises about its arguments and
/// results (``ShapeError``, ``NonFiniteError``, ``ParameterError``, ``Infeasible``, ...).
/// docs/python.md describes the whole API.
#[pymodule]
fn phs_obsf(m: &Bound<'_, PyModule>) -> PyResult<()> {
    single_threaded_blas();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    m.add_class::<model::PyLinearPhs>()?;
    m.add_class::<config::PyConfig>()?;
    m.add_class::<design::PyObserverGain>()?;
    m.add_class::<design::PyController>()?;
    m.add_class::<design::PyClosedLoop>()?;
    m.add_function(wrap_pyfunction!(design::observer_lmi, m)?)?;
    m.add_function(wrap_pyfunction!(design::observer_lqe, m)?)?;
    m.add_function(wrap_pyfunction!(design::observer_place, m)?)?;
    m.add_function(wrap_pyfunction!(design::feedback_lmi, m)?)?;
    m.add_function(wrap_pyfunction!(design::feedback_constructive, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::design, m)?)?;
    m.add_function(wrap_pyfunction!(simulation::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::sweep, m)?)?;
    let all: Vec<&str> = PUBLIC.iter().copied().chain(errors::NAMES).collect();
    m.add("__all__", all)?;
    Ok(())
}
