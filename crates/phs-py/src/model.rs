//! `phs_obsf.LinearPhs`: the linear port-Hamiltonian plant `ẋ = (J − R)Qx + Bu`, `y = BᵀQx`
//! (eq. (1) of the paper), validated by `phs_core::LinearPhs`.

use std::collections::BTreeMap;

use faer::{Mat, MatRef};
use numpy::PyArray2;
use phs_core::LinearPhs;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{check_shape, matrix, square_matrix, square_param, to_numpy, vector};
use crate::errors::{model_err, param_err};
use crate::source::setup_of;
use crate::statespace::state_space;

/// A linear port-Hamiltonian plant ``dx/dt = (J - R) Q x + B u``, ``y = B^T Q x``.
///
/// The structure is validated: ``J = -J^T``, ``R = R^T >= 0``, ``Q = Q^T > 0`` and ``B`` of
/// full column rank ``m``. Arrays are copied (any real dtype and memory layout).
///
/// Parameters
/// ----------
/// J : array_like, shape (n, n)
///     Skew-symmetric interconnection matrix.
/// R : array_like, shape (n, n)
///     Symmetric positive semidefinite dissipation matrix.
/// Q : array_like, shape (n, n)
///     Symmetric positive definite energy matrix, ``H(x) = 1/2 x^T Q x``.
/// B : array_like, shape (n, m)
///     Input matrix of full column rank.
/// Dc : float or array_like, shape (m, m), optional
///     The feedthrough gain ``D_c`` (symmetric positive definite; a scalar ``c`` means
///     ``c I``) of the law ``u = -K x_hat - D_c y``. Stored on the plant: the design
///     functions use it unless given their own ``Dc``. Default ``None`` (no stored gain).
///
/// Raises
/// ------
/// ShapeError
///     An array of the wrong shape.
/// NonFiniteError
///     A NaN or infinite entry.
/// InputTypeError
///     An array that is not of real numbers.
/// ModelError
///     A structural property fails (skewness, ``R >= 0``, ``Q > 0``, rank of ``B``).
/// ParameterError
///     ``Dc`` is not symmetric positive definite.
#[pyclass(name = "LinearPhs", module = "phs_obsf", frozen)]
pub struct PyLinearPhs {
    pub(crate) inner: LinearPhs,
    pub(crate) outputs: BTreeMap<String, Mat<f64>>,
    pub(crate) dc: Option<Mat<f64>>,
}

impl PyLinearPhs {
    /// The plant of a config's design model, with its named outputs and `D_c`.
    pub(crate) fn of_setup(setup: &phs_pipeline::setup::Setup) -> Self {
        Self {
            inner: setup.design.phs.clone(),
            outputs: setup.design.outputs.clone(),
            dc: Some(setup.dc.clone()),
        }
    }

    /// The `D_c` of a design call: `given` (a matrix or a scalar `c·I`), else the plant's;
    /// checked (m×m, finite, symmetric positive definite) as `(D_c, A_D = A − B D_c C)`.
    pub(crate) fn dc_in_use(
        &self,
        py: Python<'_>,
        given: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<(Mat<f64>, Mat<f64>)> {
        let m = self.inner.m();
        let dc = match (given, &self.dc) {
            (Some(g), _) if !g.is_none() => square_param("Dc", g, m)?,
            (_, Some(d)) => d.clone(),
            _ => {
                return Err(param_err(
                    py,
                    "Dc is needed: store it on the plant (LinearPhs(J, R, Q, B, Dc=...)) or \
                     pass Dc=... to this call"
                        .into(),
                ))
            }
        };
        let a_d = damped(py, &self.inner, dc.as_ref())?;
        Ok((dc, a_d))
    }
}

/// `A_D = A − B D_c C`, with `D_c` checked (a `ParameterError` if it is not symmetric positive
/// definite).
pub(crate) fn damped(py: Python<'_>, plant: &LinearPhs, dc: MatRef<'_, f64>) -> PyResult<Mat<f64>> {
    phs_lmi::observer::damped_matrix(plant, dc).map_err(|e| param_err(py, e.to_string()))
}

#[pymethods]
impl PyLinearPhs {
    #[new]
    #[pyo3(signature = (J, R, Q, B, *, Dc=None))]
    #[allow(non_snake_case)]
    fn new(
        py: Python<'_>,
        J: &Bound<'_, PyAny>,
        R: &Bound<'_, PyAny>,
        Q: &Bound<'_, PyAny>,
        B: &Bound<'_, PyAny>,
        Dc: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let j = square_matrix("J", J)?;
        let n = j.nrows();
        let (r, q, b) = (matrix("R", R)?, matrix("Q", Q)?, matrix("B", B)?);
        check_shape(py, "R", &r, n, n)?;
        check_shape(py, "Q", &q, n, n)?;
        check_shape(py, "B", &b, n, b.ncols())?;
        let inner = LinearPhs::new(j, r, q, b).map_err(|e| model_err(py, &e))?;
        let mut plant = Self {
            inner,
            outputs: BTreeMap::new(),
            dc: None,
        };
        if let Some(d) = Dc.filter(|d| !d.is_none()) {
            plant.dc = Some(plant.dc_in_use(py, Some(d))?.0);
        }
        Ok(plant)
    }

    /// The design model of a config, for every model kind.
    ///
    /// ``timoshenko``, ``string``, ``bcphs``: the discretization at ``design_n_d``;
    /// ``mems`` and ``nonlinear``: the linearization at the computed equilibrium; ``linear``:
    /// the given matrices. Its named output rows are in ``outputs`` and the config's ``D_c``
    /// in ``Dc``.
    ///
    /// Parameters
    /// ----------
    /// config : str, os.PathLike or Config
    ///     A config file (TOML) or a loaded ``Config``.
    ///
    /// Returns
    /// -------
    /// LinearPhs
    ///     The design model, with ``Dc`` and ``outputs``.
    ///
    /// Raises
    /// ------
    /// ConfigError
    ///     The config cannot be read or is invalid (file, line, key and reason).
    #[staticmethod]
    fn from_config(py: Python<'_>, config: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self::of_setup(&setup_of(py, config)?))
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

    /// The stored feedthrough gain ``D_c`` (m×m), or ``None``.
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

    /// The energy ``H(x) = 1/2 x^T Q x``.
    ///
    /// Parameters
    /// ----------
    /// x : array_like, shape (n,)
    ///     A state.
    ///
    /// Returns
    /// -------
    /// float
    ///     ``H(x)``.
    ///
    /// Raises
    /// ------
    /// ShapeError
    ///     ``x`` is not of length ``n``.
    /// NonFiniteError
    ///     ``x`` has a NaN or infinite entry.
    fn hamiltonian(&self, x: &Bound<'_, PyAny>) -> PyResult<f64> {
        let x = vector("x", x, Some(self.inner.n()))?;
        Ok(self.inner.hamiltonian(&x))
    }

    /// The plant as a python-control state space.
    ///
    /// Returns
    /// -------
    /// control.StateSpace
    ///     ``StateSpace(A, B, C, 0)``.
    ///
    /// Raises
    /// ------
    /// ImportError
    ///     python-control is not installed (``pip install control``).
    fn to_statespace<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let p = &self.inner;
        let d = Mat::<f64>::zeros(p.m(), p.m());
        state_space(py, p.a().as_ref(), p.b(), p.c().as_ref(), d.as_ref())
    }

    fn __repr__(&self) -> String {
        let dc = if self.dc.is_some() { ", Dc stored" } else { "" };
        format!("LinearPhs(n={}, m={}{dc})", self.inner.n(), self.inner.m())
    }
}
