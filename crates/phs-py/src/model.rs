//! `phs_obsf.LinearPhs`: the linear port-Hamiltonian plant `ẋ = (J − R)Qx + Bu`, `y = BᵀQx`
//! (eq. (1) of the paper), validated by `phs_core::LinearPhs`.

use std::collections::BTreeMap;
use std::path::PathBuf;

use faer::Mat;
use numpy::PyArray2;
use phs_core::LinearPhs;
use phs_pipeline::load::load_config;
use phs_pipeline::setup::Setup;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{matrix, to_numpy};
use crate::errors::{config_err, model_err};
use crate::statespace::state_space;

/// A config loaded and made ready (design model, `D_c`), with config errors as `ConfigError`.
pub fn setup_of(py: Python<'_>, path: PathBuf) -> PyResult<Setup> {
    py.allow_threads(|| {
        let loaded = load_config(&path)?;
        Setup::new(loaded)
    })
    .map_err(|m| config_err(py, m))
}

/// A linear port-Hamiltonian system ``dx/dt = (J - R) Q x + B u``, ``y = B^T Q x``.
///
/// ``LinearPhs(J, R, Q, B)`` validates the structure: ``J = -J^T``, ``R = R^T >= 0``,
/// ``Q = Q^T > 0``, ``B`` of full column rank ``m`` (``phs_obsf.ModelError`` otherwise).
/// Arrays are copied (any real dtype and memory layout; see the package docs).
#[pyclass(name = "LinearPhs", module = "phs_obsf", frozen)]
pub struct PyLinearPhs {
    pub(crate) inner: LinearPhs,
    pub(crate) outputs: BTreeMap<String, Mat<f64>>,
    pub(crate) dc: Option<Mat<f64>>,
}

impl PyLinearPhs {
    pub(crate) fn wrap(inner: LinearPhs) -> Self {
        Self {
            inner,
            outputs: BTreeMap::new(),
            dc: None,
        }
    }
}

#[pymethods]
impl PyLinearPhs {
    #[new]
    #[pyo3(signature = (J, R, Q, B))]
    #[allow(non_snake_case)]
    fn new(
        py: Python<'_>,
        J: &Bound<'_, PyAny>,
        R: &Bound<'_, PyAny>,
        Q: &Bound<'_, PyAny>,
        B: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let (j, r, q, b) = (
            matrix("J", J)?,
            matrix("R", R)?,
            matrix("Q", Q)?,
            matrix("B", B)?,
        );
        if j.nrows() != j.ncols() {
            return Err(PyValueError::new_err(format!(
                "J must be square, got shape ({}, {})",
                j.nrows(),
                j.ncols()
            )));
        }
        let inner = LinearPhs::new(j, r, q, b).map_err(|e| model_err(py, &e))?;
        Ok(Self::wrap(inner))
    }

    /// The design model of a config file, for every model kind (``timoshenko``, ``string``,
    /// ``bcphs``: the discretization at ``design_n_d``; ``mems``: the linearization at the
    /// computed equilibrium; ``linear``: the given matrices). Its named output rows are in
    /// ``outputs`` and the config's ``D_c`` in ``Dc``.
    #[staticmethod]
    fn from_config(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let setup = setup_of(py, path)?;
        Ok(Self {
            inner: setup.design.phs.clone(),
            outputs: setup.design.outputs.clone(),
            dc: Some(setup.dc.clone()),
        })
    }

    /// State dimension n.
    #[getter]
    fn n(&self) -> usize {
        self.inner.n()
    }

    /// Number of ports m.
    #[getter]
    fn m(&self) -> usize {
        self.inner.m()
    }

    /// ``J`` (n×n, skew).
    #[getter(J)]
    fn j<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.inner.j())
    }

    /// ``R`` (n×n, ⪰ 0).
    #[getter(R)]
    fn r<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.inner.r())
    }

    /// ``Q`` (n×n, ≻ 0).
    #[getter(Q)]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.inner.q())
    }

    /// ``B`` (n×m).
    #[getter(B)]
    fn b<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.inner.b())
    }

    /// ``A = (J − R)Q``.
    #[getter(A)]
    fn a<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.inner.a().as_ref())
    }

    /// ``C = BᵀQ`` (the collocated output).
    #[getter(C)]
    fn c<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.inner.c().as_ref())
    }

    /// The config's ``D_c`` (``from_config`` only, else ``None``).
    #[getter(Dc)]
    fn dc<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.dc.as_ref().map(|d| to_numpy(py, d.as_ref()))
    }

    /// Named output rows of a config model (``{"C_w": array (k×n), …}``).
    #[getter]
    fn outputs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in &self.outputs {
            d.set_item(k, to_numpy(py, v.as_ref()))?;
        }
        Ok(d)
    }

    /// The Hamiltonian ``H(x) = ½ xᵀQx``.
    fn hamiltonian(&self, x: Vec<f64>) -> PyResult<f64> {
        if x.len() != self.inner.n() {
            return Err(PyValueError::new_err(format!(
                "x has length {}, expected n = {}",
                x.len(),
                self.inner.n()
            )));
        }
        Ok(self.inner.hamiltonian(&x))
    }

    /// The plant as ``control.StateSpace(A, B, C, 0)`` (needs python-control).
    fn to_statespace<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let p = &self.inner;
        let d = Mat::<f64>::zeros(p.m(), p.m());
        state_space(py, p.a().as_ref(), p.b(), p.c().as_ref(), d.as_ref())
    }

    fn __repr__(&self) -> String {
        format!("LinearPhs(n={}, m={})", self.inner.n(), self.inner.m())
    }
}
