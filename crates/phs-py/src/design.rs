//! The design functions of the paper on NumPy arrays: the observer gain `L` (Corollary 1 on the
//! dual problem, or LQE) and the PH controller (Corollary 2 by SDP, or its constructive
//! design), each returned with its solver-independent certificate and its eigenvalues. The
//! keyword arguments carry the paper's names; a scalar `c` stands for `c·I`; `D_c` is the
//! plant's unless a call gives its own.
//!
//! Every call releases the GIL while the Rust design runs.

use faer::{Mat, MatRef};
use numpy::{Complex64, PyArray1, PyArray2};
use phs_core::{LinearPhs, PhController};
use phs_lmi::design::{DesignOptions, Solver};
use phs_lmi::feedback::{AlphaChoice, Corollary2Params, FeedbackDesign};
use phs_lmi::observer::{BPerp, Corollary1Params, LqeParams, ObserverGain};
use phs_lmi::placement::{PlaceOptions, PlaceParams};
use phs_lmi::LmiError;
use phs_pipeline::design::DesignOutcome;
use phs_pipeline::records::DesignEntry;
use pyo3::prelude::*;
use pyo3::types::PyString;
use pythonize::pythonize;

use crate::convert::{
    check_shape, matrix_of, optional_real, poles as pole_list, real, rect_param, square_param,
    to_numpy,
};
use crate::errors::{lmi_err, model_err, param_err, type_err};
use crate::model::PyLinearPhs;
use crate::statespace::state_space;

fn options(py: Python<'_>, solver: &str) -> PyResult<DesignOptions> {
    let solver = match solver {
        "clarabel" => Solver::Clarabel,
        "structured" => Solver::Structured,
        other => {
            return Err(param_err(
                py,
                format!("solver = {other:?}: expected \"clarabel\" or \"structured\""),
            ))
        }
    };
    Ok(DesignOptions {
        solver,
        ..DesignOptions::default()
    })
}

fn to_py<'py, T: serde::Serialize>(py: Python<'py>, v: &T) -> PyResult<Bound<'py, PyAny>> {
    pythonize(py, v).map_err(PyErr::from)
}

/// The eigenvalues of `m` as a complex NumPy vector, sorted as `numpy.sort_complex` sorts
/// (by real part, then imaginary part).
fn eigenvalues<'py>(
    py: Python<'py>,
    name: &str,
    m: MatRef<'_, f64>,
) -> PyResult<Bound<'py, PyArray1<Complex64>>> {
    let mut ev = phs_core::dense::eigenvalues(name, m).map_err(|e| model_err(py, &e))?;
    ev.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let ev: Vec<Complex64> = ev
        .into_iter()
        .map(|(re, im)| Complex64::new(re, im))
        .collect();
    Ok(PyArray1::from_vec(py, ev))
}

/// An observer gain ``L`` with its certificate, returned by ``observer_lmi``,
/// ``observer_lqe`` and ``observer_place``.
///
/// Attributes
/// ----------
/// L : numpy.ndarray, shape (n, m)
///     The gain; the error dynamics are ``de/dt = (A_D - L C) e``.
/// E : numpy.ndarray of complex, shape (n,)
///     The observer eigenvalues, ``eig(A_D - L C)`` (sorted by real part).
/// Dc : numpy.ndarray, shape (m, m)
///     The feedthrough gain the gain was designed with (``A_D = A - B D_c C``).
/// method : str
///     ``"Corollary 1 (dual)"``, ``"LQE"`` or ``"pole placement"``.
/// P : numpy.ndarray or None
///     The Riccati solution (LQE).
/// dual : dict or None
///     The dual PHS of Corollary 1.
/// certificate : dict
///     The measured margins and residuals.
/// solver : dict or None
///     The SDP solver's report (Corollary 1).
#[pyclass(name = "ObserverGain", module = "phs_obsf", frozen)]
pub struct PyObserverGain {
    pub(crate) inner: ObserverGain,
    /// The `D_c` of the design.
    pub(crate) dc: Mat<f64>,
    /// `A_D − LC`.
    pub(crate) error_dynamics: Mat<f64>,
}

impl PyObserverGain {
    fn new(plant: &PyLinearPhs, dc: Mat<f64>, a_d: &Mat<f64>, inner: ObserverGain) -> Self {
        let c = plant.inner.c();
        let error_dynamics = a_d - phs_core::dense::matmul(inner.l.as_ref(), c.as_ref());
        Self {
            inner,
            dc,
            error_dynamics,
        }
    }
}

#[pymethods]
impl PyObserverGain {
    /// ``L`` (n×m).
    #[getter(L)]
    fn l<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.inner.l.as_ref())
    }

    /// The observer eigenvalues ``eig(A_D − LC)`` (complex, sorted by real part, then
    /// imaginary part).
    #[getter(E)]
    fn e<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<Complex64>>> {
        eigenvalues(py, "A_D − LC", self.error_dynamics.as_ref())
    }

    /// The feedthrough gain ``D_c`` the gain was designed with.
    #[getter(Dc)]
    fn dc<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.dc.as_ref())
    }

    /// ``"Corollary 1 (dual)"``, ``"LQE"`` or ``"pole placement"``.
    #[getter]
    fn method(&self) -> &str {
        &self.inner.method
    }

    /// The Riccati solution ``P`` (LQE), else ``None``.
    #[getter(P)]
    fn p<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.inner.p.as_ref().map(|p| to_numpy(py, p.as_ref()))
    }

    /// The dual PHS ``(J_d, R_d, Q_d)`` of Corollary 1 as ``{"Jd": …, "Rd": …, "Qd": …, "X": …,
    /// "F": …, "Bperp": …}`` (Corollary 1), else ``None``.
    #[getter]
    fn dual<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, pyo3::types::PyDict>>> {
        let Some(d) = &self.inner.dual else {
            return Ok(None);
        };
        let out = pyo3::types::PyDict::new(py);
        for (k, m) in [
            ("Jd", &d.jd),
            ("Rd", &d.rd),
            ("Qd", &d.qd),
            ("X", &d.x),
            ("Sd", &d.sd),
            ("F", &d.f),
            ("Bperp", &d.b_perp),
        ] {
            out.set_item(k, to_numpy(py, m.as_ref()))?;
        }
        out.set_item("margin", d.margin)?;
        Ok(Some(out))
    }

    /// The certificate: a dict of the measured margins and residuals. For ``observer_place``
    /// its ``"placement"`` entry holds ``requested`` and ``achieved`` (``(re, im)`` pairs, the
    /// eigenvalues of ``A_D − LC`` matched to the requested order), ``distance``,
    /// ``max_relative_distance``, ``tolerance``, ``eigenvector_condition`` (``κ₂`` of the
    /// unit-column eigenvector matrix), ``iterations`` and ``converged``.
    #[getter]
    fn certificate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.inner.certificate)
    }

    /// The SDP solver's report (Corollary 1), else ``None``.
    #[getter]
    fn solver<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.inner.solver.as_ref().map(|s| to_py(py, s)).transpose()
    }

    fn __repr__(&self) -> String {
        format!(
            "ObserverGain(method={:?}, error-dynamics margin={:.4e})",
            self.inner.method, self.inner.certificate.error_dynamics.margin
        )
    }
}

/// Where a controller came from: a direct design, or a design of a config.
pub(crate) enum Origin {
    Direct(Box<FeedbackDesign>),
    Config(Box<DesignOutcome>),
}

/// A certified PH controller ``(J_c, R_c, Q_c, B_c = L, D_c)`` with ``K = B_c^T Q_c``
/// (eq. (11)), designed for a plant by ``feedback_lmi``, ``feedback_constructive`` or
/// ``design``.
///
/// Attributes
/// ----------
/// K : numpy.ndarray, shape (m, n)
///     The state feedback, ``u = -K x_hat - D_c y``.
/// L, Bc : numpy.ndarray, shape (n, m)
///     The observer gain ``L = B_c``.
/// Jc, Rc, Qc, Ac : numpy.ndarray, shape (n, n)
///     The controller's structure matrices and ``A_c = (J_c - R_c) Q_c``.
/// Dc : numpy.ndarray, shape (m, m)
///     The feedthrough gain.
/// E : numpy.ndarray of complex, shape (2 n,)
///     The closed-loop eigenvalues (Proposition 2, sorted by real part).
/// E_observer : numpy.ndarray of complex, shape (n,)
///     The observer eigenvalues ``eig(A_D - L C)``.
/// method : str
///     ``"Corollary 2 (SDP)"`` or ``"Corollary 2 (constructive)"``.
/// alpha : float or None
///     ``alpha`` of the constructive design.
/// certificate, solver : dict
///     The certificate's measured margins and the solver's report.
/// record : dict or None
///     The record ``cargo xtask design`` writes (config designs).
#[pyclass(name = "Controller", module = "phs_obsf", frozen)]
pub struct PyController {
    pub(crate) origin: Origin,
    /// The plant's `A_D = A − BD_cC`, `B`, `C` (for the closed loop).
    pub(crate) a_d: Mat<f64>,
    pub(crate) b: Mat<f64>,
    pub(crate) c: Mat<f64>,
}

impl PyController {
    fn controller(&self) -> &PhController {
        match &self.origin {
            Origin::Direct(d) => &d.controller,
            Origin::Config(d) => &d.controller,
        }
    }

    fn k(&self) -> MatRef<'_, f64> {
        match &self.origin {
            Origin::Direct(d) => d.k.as_ref(),
            Origin::Config(d) => d.record.k.as_ref(),
        }
    }

    pub(crate) fn from_direct(plant: &LinearPhs, a_d: Mat<f64>, d: FeedbackDesign) -> Self {
        let c = plant.c();
        let b = plant.b().to_owned();
        Self {
            origin: Origin::Direct(Box::new(d)),
            a_d,
            b,
            c,
        }
    }

    pub(crate) fn from_config(d: DesignOutcome) -> Self {
        let r = &d.record;
        let a_d = &r.a - phs_core::dense::matmul3(r.b.as_ref(), r.dc.as_ref(), r.c.as_ref());
        Self {
            a_d,
            b: r.b.clone(),
            c: r.c.clone(),
            origin: Origin::Config(Box::new(d)),
        }
    }

    /// The PH controller.
    pub(crate) fn ph(&self) -> &PhController {
        self.controller()
    }

    /// The config design behind this controller (designs of `design()` only).
    pub(crate) fn outcome(&self) -> Option<&DesignOutcome> {
        match &self.origin {
            Origin::Config(d) => Some(d),
            Origin::Direct(_) => None,
        }
    }

    fn closed_loop_matrix(&self) -> Mat<f64> {
        let ctl = self.controller();
        phs_lmi::certificate::closed_loop_matrix(
            self.a_d.as_ref(),
            self.b.as_ref(),
            self.c.as_ref(),
            ctl.bc(),
            self.k(),
            ctl.a().as_ref(),
        )
    }
}

#[pymethods]
impl PyController {
    /// ``K = B_cᵀQ_c`` (m×n): ``u = −K x̂ − D_c y``.
    #[getter(K)]
    fn k_py<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.k())
    }

    /// The observer gain ``L = B_c``.
    #[getter(L)]
    fn l<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.controller().bc())
    }

    /// ``J_c``.
    #[getter(Jc)]
    fn jc<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.controller().jc())
    }

    /// ``R_c``.
    #[getter(Rc)]
    fn rc<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.controller().rc())
    }

    /// ``Q_c``.
    #[getter(Qc)]
    fn qc<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.controller().qc())
    }

    /// ``B_c = L``.
    #[getter(Bc)]
    fn bc<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.controller().bc())
    }

    /// ``D_c``.
    #[getter(Dc)]
    fn dc<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.controller().dc())
    }

    /// ``A_c = (J_c − R_c)Q_c``.
    #[getter(Ac)]
    fn ac<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.controller().a().as_ref())
    }

    /// The closed-loop eigenvalues: ``eig`` of ``[[A_D, −BK], [LC, A_c]]`` (2n, complex,
    /// sorted by real part, then imaginary part).
    #[getter(E)]
    fn e<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<Complex64>>> {
        eigenvalues(py, "closed loop", self.closed_loop_matrix().as_ref())
    }

    /// The observer eigenvalues ``eig(A_D − LC)`` (n, complex, sorted).
    #[getter(E_observer)]
    fn e_observer<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<Complex64>>> {
        let lc = phs_core::dense::matmul(self.controller().bc(), self.c.as_ref());
        eigenvalues(py, "A_D − LC", (&self.a_d - lc).as_ref())
    }

    /// ``"Corollary 2 (SDP)"`` or ``"Corollary 2 (constructive)"``.
    #[getter]
    fn method(&self) -> String {
        match &self.origin {
            Origin::Direct(d) => d.method.clone(),
            Origin::Config(d) => d.record.certificate.feedback.method.clone(),
        }
    }

    /// ``α`` of the constructive design (``R_c = α/2·I``), else ``None``.
    #[getter]
    fn alpha(&self) -> Option<f64> {
        match &self.origin {
            Origin::Direct(d) => d.alpha,
            Origin::Config(_) => None,
        }
    }

    /// The certificate, a dict of the measured margins. For ``feedback_lmi`` /
    /// ``feedback_constructive``: the Corollary 2 certificate (matching residual, the bounds
    /// ``Γ₁ ⪯ R_c ⪯ Γ₂``, ``Δ₁ ⪯ Q_c ⪯ Δ₂``, Hurwitz margins, passivity). For a config design
    /// (``design()``): ``{"observer": …, "feedback": …, "pass": bool}``.
    #[getter]
    fn certificate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match &self.origin {
            Origin::Direct(d) => to_py(py, &d.certificate),
            Origin::Config(d) => to_py(py, &d.record.certificate),
        }
    }

    /// The solver's report.
    #[getter]
    fn solver<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match &self.origin {
            Origin::Direct(d) => to_py(py, &d.solver),
            Origin::Config(d) => to_py(py, &d.record.solver),
        }
    }

    /// The whole design record, as ``cargo xtask design`` writes it (config designs only).
    #[getter]
    fn record<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.outcome()
            .map(|d| to_py(py, &DesignEntry::of(d)))
            .transpose()
    }

    /// The closed loop of Proposition 2 with the plant it was designed for.
    ///
    /// Returns
    /// -------
    /// ClosedLoop
    ///     The loop in the coordinates ``(x, x_hat)``.
    fn closed_loop(&self) -> PyClosedLoop {
        PyClosedLoop {
            a: self.closed_loop_matrix(),
            b: self.b.clone(),
            c: self.c.clone(),
        }
    }

    /// The controller as a python-control state space.
    ///
    /// Input the plant output ``y``, output ``y_c = K x_c + D_c y``; the plant input is
    /// ``u = -y_c``.
    ///
    /// Returns
    /// -------
    /// control.StateSpace
    ///     ``StateSpace(A_c, B_c, K, D_c)``.
    ///
    /// Raises
    /// ------
    /// ImportError
    ///     python-control is not installed (``pip install control``).
    fn to_statespace<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let ctl = self.controller();
        state_space(py, ctl.a().as_ref(), ctl.bc(), self.k(), ctl.dc())
    }

    fn __repr__(&self) -> String {
        format!(
            "Controller(method={:?}, n={}, m={})",
            self.method(),
            self.controller().n(),
            self.controller().m()
        )
    }
}

/// The linear closed loop of Proposition 2 in the coordinates ``(x, x_hat)``, returned by
/// ``Controller.closed_loop()``.
///
/// Attributes
/// ----------
/// A : numpy.ndarray, shape (2 n, 2 n)
///     ``[[A_D, -B K], [L C, A_c]]`` with ``A_D = A - B D_c C``.
#[pyclass(name = "ClosedLoop", module = "phs_obsf", frozen)]
pub struct PyClosedLoop {
    a: Mat<f64>,
    b: Mat<f64>,
    c: Mat<f64>,
}

impl PyClosedLoop {
    fn io(&self) -> (Mat<f64>, Mat<f64>) {
        let (n2, n, m) = (self.a.nrows(), self.b.nrows(), self.b.ncols());
        let b = Mat::from_fn(n2, m, |i, j| if i < n { self.b[(i, j)] } else { 0.0 });
        let c = Mat::from_fn(m, n2, |i, j| if j < n { self.c[(i, j)] } else { 0.0 });
        (b, c)
    }
}

#[pymethods]
impl PyClosedLoop {
    /// The closed-loop matrix (2n×2n).
    #[getter(A)]
    fn a<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.a.as_ref())
    }

    /// The eigenvalues of ``A``.
    ///
    /// Returns
    /// -------
    /// numpy.ndarray of complex, shape (2 n,)
    ///     Sorted by real part, then imaginary part (as ``Controller.E``).
    fn poles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<Complex64>>> {
        eigenvalues(py, "closed loop", self.a.as_ref())
    }

    /// The closed loop as a python-control state space.
    ///
    /// An input ``w`` is added to the plant input (``u = -y_c + w``), the output is the plant
    /// output ``y``: ``B = [B; 0]``, ``C = [C, 0]``.
    ///
    /// Returns
    /// -------
    /// control.StateSpace
    ///     ``StateSpace(A, [B; 0], [C, 0], 0)``.
    ///
    /// Raises
    /// ------
    /// ImportError
    ///     python-control is not installed (``pip install control``).
    fn to_statespace<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (b, c) = self.io();
        let d = Mat::<f64>::zeros(c.nrows(), b.ncols());
        state_space(py, self.a.as_ref(), b.as_ref(), c.as_ref(), d.as_ref())
    }

    fn __repr__(&self) -> String {
        format!("ClosedLoop(n={})", self.a.nrows())
    }
}

/// `L` given as an array or as an `ObserverGain` (designed with the same `D_c`).
fn gain_of(l: &Bound<'_, PyAny>, dc: &Mat<f64>, n: usize, m: usize) -> PyResult<Mat<f64>> {
    let py = l.py();
    let Ok(g) = l.downcast::<PyObserverGain>() else {
        return matrix_of("L", l, n, m);
    };
    let g = g.get();
    check_shape(py, "L", &g.inner.l, n, m)?;
    if g.dc != *dc {
        return Err(param_err(
            py,
            format!(
                "L: the ObserverGain was designed with Dc = {:?}, this design uses Dc = {:?} \
                 (A_D = A − B D_c C differs); design the gain with the same Dc",
                rows(&g.dc),
                rows(dc)
            ),
        ));
    }
    Ok(g.inner.l.clone())
}

/// The rows of `m` (for messages).
fn rows(m: &Mat<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

/// Corollary 1 on the dual problem (Remark 2): an observer gain from LMIs.
///
/// Finds ``L`` such that ``A_D^T - C^T L^T = (J_d - R_d) Q_d`` with
/// ``Lambda1 < Q_d < Lambda2`` and the ``Xi``, ``gamma`` bounds of eq. (12)-(13), where
/// ``A_D = A - B D_c C``.
///
/// Parameters
/// ----------
/// plant : LinearPhs
///     The plant.
/// Lambda1, Lambda2 : float or array_like, shape (n, n)
///     Bounds ``Lambda1 < Q_d < Lambda2`` (a scalar ``c`` means ``c I``).
/// Xi1, Xi2 : float or array_like, shape (n - m, n - m)
///     Bounds on ``B_perp``'s block of eq. (13).
/// gamma : float
///     The ``gamma`` of eq. (13).
/// Dc : float or array_like, shape (m, m), optional
///     The feedthrough gain; default the plant's ``Dc``.
/// Bperp : array_like, shape (n - m, n), optional
///     The annihilator of ``C^T``; default orthonormal (SVD).
/// solver : {"clarabel", "structured"}, optional
///     The SDP backend. Default ``"clarabel"``.
///
/// Returns
/// -------
/// ObserverGain
///     ``L`` with the dual PHS, the certificate, the solver's report and ``E``.
///
/// Raises
/// ------
/// ShapeError, NonFiniteError, InputTypeError
///     An argument of the wrong shape, with NaN or infinity, or of the wrong type.
/// ParameterError
///     An invalid parameter (ordering, symmetry, ``Dc``, no ``Dc`` anywhere, the solver).
/// Infeasible
///     The LMIs have no solution.
/// SolverError, CertificateError
///     The solver stopped without an answer, or the certificate failed.
#[pyfunction]
#[pyo3(signature = (plant, *, Lambda1, Lambda2, Xi1, Xi2, gamma, Dc=None, Bperp=None, solver="clarabel"))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn observer_lmi(
    py: Python<'_>,
    plant: &PyLinearPhs,
    Lambda1: &Bound<'_, PyAny>,
    Lambda2: &Bound<'_, PyAny>,
    Xi1: &Bound<'_, PyAny>,
    Xi2: &Bound<'_, PyAny>,
    gamma: &Bound<'_, PyAny>,
    Dc: Option<&Bound<'_, PyAny>>,
    Bperp: Option<&Bound<'_, PyAny>>,
    solver: &str,
) -> PyResult<PyObserverGain> {
    let (n, m) = (plant.inner.n(), plant.inner.m());
    let k = n.saturating_sub(m);
    let (dc, a_d) = plant.dc_in_use(py, Dc)?;
    let params = Corollary1Params {
        lambda1: square_param("Lambda1", Lambda1, n)?,
        lambda2: square_param("Lambda2", Lambda2, n)?,
        xi1: square_param("Xi1", Xi1, k)?,
        xi2: square_param("Xi2", Xi2, k)?,
        gamma: real("gamma", gamma)?,
        b_perp: match Bperp {
            Some(b) if !b.is_none() => BPerp::Given(matrix_of("Bperp", b, k, n)?),
            _ => BPerp::Orthonormal,
        },
    };
    let opts = options(py, solver)?;
    let p = &plant.inner;
    let inner = released(py, || {
        phs_lmi::observer::observer_lmi(p, dc.as_ref(), &params, &opts)
    })?;
    Ok(PyObserverGain::new(plant, dc, &a_d, inner))
}

/// The LQE (Kalman-Bucy) observer gain.
///
/// ``L = (P C^T + Nbar) Rbar^-1`` with ``P`` the stabilizing solution of
/// ``A_D P + P A_D^T - (P C^T + Nbar) Rbar^-1 (C P + Nbar^T) + Qbar = 0``.
///
/// Parameters
/// ----------
/// plant : LinearPhs
///     The plant.
/// Qbar : float or array_like, shape (n, n)
///     The process-noise weight (symmetric positive semidefinite).
/// Rbar : float or array_like, shape (m, m)
///     The measurement-noise weight (symmetric positive definite).
/// Nbar : array_like, shape (n, m) or 0, optional
///     The cross weight; default none (0).
/// Dc : float or array_like, shape (m, m), optional
///     The feedthrough gain; default the plant's ``Dc``.
///
/// Returns
/// -------
/// ObserverGain
///     ``L`` with ``P``, the certificate and ``E``.
///
/// Raises
/// ------
/// ShapeError, NonFiniteError, InputTypeError
///     An argument of the wrong shape, with NaN or infinity, or of the wrong type.
/// ParameterError
///     An invalid weight or ``Dc`` (or no ``Dc`` anywhere).
/// CertificateError
///     The Riccati residual or the error dynamics failed the certificate.
#[pyfunction]
#[pyo3(signature = (plant, *, Qbar, Rbar, Nbar=None, Dc=None))]
#[allow(non_snake_case)]
pub fn observer_lqe(
    py: Python<'_>,
    plant: &PyLinearPhs,
    Qbar: &Bound<'_, PyAny>,
    Rbar: &Bound<'_, PyAny>,
    Nbar: Option<&Bound<'_, PyAny>>,
    Dc: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyObserverGain> {
    let (n, m) = (plant.inner.n(), plant.inner.m());
    let (dc, a_d) = plant.dc_in_use(py, Dc)?;
    let params = LqeParams {
        q_bar: square_param("Qbar", Qbar, n)?,
        r_bar: square_param("Rbar", Rbar, m)?,
        n_bar: match Nbar {
            Some(b) if !b.is_none() => Some(rect_param("Nbar", b, n, m)?),
            _ => None,
        },
    };
    let opts = DesignOptions::default();
    let p = &plant.inner;
    let inner = released(py, || {
        phs_lmi::observer::observer_lqe(p, dc.as_ref(), &params, &opts)
    })?;
    Ok(PyObserverGain::new(plant, dc, &a_d, inner))
}

/// The pole-placement observer gain: ``eig(A_D - L C)`` = ``poles``.
///
/// Kautsky-Nichols-Van Dooren robust eigenvector selection on the dual pair
/// ``(A_D^T, C^T)``, as ``scipy.signal.place_poles``.
///
/// Parameters
/// ----------
/// plant : LinearPhs
///     The plant.
/// poles : array_like of complex, shape (n,)
///     The requested poles, each with ``Re < 0``; a complex pole is listed with its
///     conjugate, and one pole at most m (the number of outputs) times.
/// Dc : float or array_like, shape (m, m), optional
///     The feedthrough gain; default the plant's ``Dc``.
/// max_iter : int, optional
///     KNV sweeps at most (default 30).
/// rtol : float, optional
///     KNV's relative stopping tolerance (default 1e-3).
/// pole_tol : float, optional
///     The largest accepted relative distance between achieved and requested poles in the
///     certificate (default 1e-6).
///
/// Returns
/// -------
/// ObserverGain
///     ``L`` with the certificate (its ``"placement"`` entry) and ``E``.
///
/// Raises
/// ------
/// ShapeError, NonFiniteError, InputTypeError
///     ``poles`` is not a 1-D list of numbers, or another argument is malformed.
/// ParameterError
///     An impossible request: wrong count, a missing conjugate, too many repeats, an
///     unstable pole, an unobservable ``(A_D, C)``; or an invalid ``Dc``.
/// CertificateError
///     The achieved poles are farther than ``pole_tol`` from the requested ones.
#[pyfunction]
#[pyo3(signature = (plant, poles, *, Dc=None, max_iter=None, rtol=None, pole_tol=None))]
#[allow(non_snake_case)]
pub fn observer_place(
    py: Python<'_>,
    plant: &PyLinearPhs,
    poles: &Bound<'_, PyAny>,
    Dc: Option<&Bound<'_, PyAny>>,
    max_iter: Option<usize>,
    rtol: Option<&Bound<'_, PyAny>>,
    pole_tol: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyObserverGain> {
    let (dc, a_d) = plant.dc_in_use(py, Dc)?;
    let mut params = PlaceParams::new(pole_list("poles", poles)?);
    let defaults = PlaceOptions::default();
    params.options = PlaceOptions {
        max_iter: max_iter.unwrap_or(defaults.max_iter),
        rtol: optional_real("rtol", rtol)?.unwrap_or(defaults.rtol),
    };
    if let Some(t) = optional_real("pole_tol", pole_tol)? {
        params.pole_tol = t;
    }
    let opts = DesignOptions::default();
    let p = &plant.inner;
    let inner = released(py, || {
        phs_lmi::observer::observer_place(p, dc.as_ref(), &params, &opts)
    })?;
    Ok(PyObserverGain::new(plant, dc, &a_d, inner))
}

/// `design` run with the GIL released; its error raised as the design layer's exception.
fn released<T: Send>(
    py: Python<'_>,
    design: impl FnOnce() -> Result<T, LmiError> + Send,
) -> PyResult<T> {
    py.allow_threads(design).map_err(|e| lmi_err(py, &e))
}

/// The Corollary 2 design `design` of the plant on its keyword arguments (``L``, the bounds
/// ``Gamma1 … Delta2``, in this order, and ``Dc``), run with the GIL released.
fn corollary2(
    py: Python<'_>,
    plant: &PyLinearPhs,
    [l, gamma1, gamma2, delta1, delta2]: [&Bound<'_, PyAny>; 5],
    dc: Option<&Bound<'_, PyAny>>,
    design: impl FnOnce(
            &LinearPhs,
            MatRef<'_, f64>,
            MatRef<'_, f64>,
            &Corollary2Params,
        ) -> Result<FeedbackDesign, LmiError>
        + Send,
) -> PyResult<PyController> {
    let (n, m) = (plant.inner.n(), plant.inner.m());
    let (dc, a_d) = plant.dc_in_use(py, dc)?;
    let l = gain_of(l, &dc, n, m)?;
    let params = Corollary2Params {
        gamma1: square_param("Gamma1", gamma1, n)?,
        gamma2: square_param("Gamma2", gamma2, n)?,
        delta1: square_param("Delta1", delta1, n)?,
        delta2: square_param("Delta2", delta2, n)?,
    };
    let p = &plant.inner;
    let d = released(py, || design(p, dc.as_ref(), l.as_ref(), &params))?;
    Ok(PyController::from_direct(p, a_d, d))
}

/// Corollary 2 by SDP (eq. (14)): the PH controller for an observer gain.
///
/// Finds ``(J_c, R_c, Q_c)`` with ``A_D - L C - B K = (J_c - R_c) Q_c``, ``K = L^T Q_c``,
/// ``Gamma1 <= R_c <= Gamma2`` and ``Delta1 <= Q_c <= Delta2``.
///
/// Parameters
/// ----------
/// plant : LinearPhs
///     The plant.
/// L : array_like, shape (n, m), or ObserverGain
///     The observer gain (``A_D - L C`` Hurwitz); an ``ObserverGain`` must have been
///     designed with the same ``Dc``.
/// Gamma1, Gamma2 : float or array_like, shape (n, n)
///     Bounds on ``R_c`` (a scalar ``c`` means ``c I``).
/// Delta1, Delta2 : float or array_like, shape (n, n)
///     Bounds on ``Q_c``.
/// Dc : float or array_like, shape (m, m), optional
///     The feedthrough gain; default the plant's ``Dc``.
/// solver : {"clarabel", "structured"}, optional
///     The SDP backend. Default ``"clarabel"``.
///
/// Returns
/// -------
/// Controller
///     The certified controller, with ``E`` and ``E_observer``.
///
/// Raises
/// ------
/// ShapeError, NonFiniteError, InputTypeError
///     An argument of the wrong shape, with NaN or infinity, or of the wrong type.
/// ParameterError
///     An invalid bound, ``Dc``, solver, or an ``ObserverGain`` of another ``Dc``.
/// DesignError
///     ``A_D - L C`` is not Hurwitz (or only marginally).
/// Infeasible
///     The LMIs have no solution (``max_margin`` holds the largest margin reached).
/// SolverError, CertificateError
///     The solver stopped without an answer, or the certificate failed.
#[pyfunction]
#[pyo3(signature = (plant, L, *, Gamma1, Gamma2, Delta1, Delta2, Dc=None, solver="clarabel"))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn feedback_lmi(
    py: Python<'_>,
    plant: &PyLinearPhs,
    L: &Bound<'_, PyAny>,
    Gamma1: &Bound<'_, PyAny>,
    Gamma2: &Bound<'_, PyAny>,
    Delta1: &Bound<'_, PyAny>,
    Delta2: &Bound<'_, PyAny>,
    Dc: Option<&Bound<'_, PyAny>>,
    solver: &str,
) -> PyResult<PyController> {
    let opts = options(py, solver)?;
    let args = [L, Gamma1, Gamma2, Delta1, Delta2];
    corollary2(py, plant, args, Dc, |p, dc, l, params| {
        phs_lmi::feedback::feedback_lmi(p, dc, l, params, &opts)
    })
}

/// The `alpha` argument of `feedback_constructive`: kept as given, parsed by
/// `alpha_choice` (so that a wrong value raises the package's exceptions, not the
/// argument parser's `TypeError`).
pub struct AlphaArg(Option<Py<PyAny>>);

impl<'py> FromPyObject<'py> for AlphaArg {
    fn extract_bound(ob: &Bound<'py, PyAny>) -> PyResult<Self> {
        Ok(Self(Some(ob.clone().unbind())))
    }
}

fn alpha_choice(py: Python<'_>, alpha: &AlphaArg) -> PyResult<AlphaChoice> {
    let Some(alpha) = &alpha.0 else {
        return Ok(AlphaChoice::GeometricCentre);
    };
    let alpha = alpha.bind(py);
    if let Ok(s) = alpha.downcast::<PyString>() {
        return match s.to_cow()?.as_ref() {
            "geometric" => Ok(AlphaChoice::GeometricCentre),
            "midpoint" => Ok(AlphaChoice::Midpoint),
            other => Err(param_err(
                py,
                format!("alpha = {other:?}: expected \"geometric\", \"midpoint\" or a number"),
            )),
        };
    }
    real("alpha", alpha).map(AlphaChoice::Value).map_err(|_| {
        type_err(
            py,
            "alpha: expected \"geometric\", \"midpoint\" or a number".into(),
        )
    })
}

/// The constructive design of the proof of Corollary 2 (two Lyapunov solves, no SDP).
///
/// ``R_c = alpha/2 I`` with ``alpha`` in the admissible interval.
///
/// Parameters
/// ----------
/// plant : LinearPhs
///     The plant.
/// L : array_like, shape (n, m), or ObserverGain
///     The observer gain (``A_D - L C`` Hurwitz); an ``ObserverGain`` must have been
///     designed with the same ``Dc``.
/// Gamma1, Gamma2 : float or array_like, shape (n, n)
///     Bounds on ``R_c``.
/// Delta1, Delta2 : float or array_like, shape (n, n)
///     Bounds on ``Q_c``.
/// Dc : float or array_like, shape (m, m), optional
///     The feedthrough gain; default the plant's ``Dc``.
/// alpha : {"geometric", "midpoint"} or float, optional
///     ``alpha``: the geometric centre of the admissible interval (default), its midpoint,
///     or a number inside it.
///
/// Returns
/// -------
/// Controller
///     The certified controller (``alpha`` set), with ``E`` and ``E_observer``.
///
/// Raises
/// ------
/// ShapeError, NonFiniteError, InputTypeError
///     An argument of the wrong shape, with NaN or infinity, or of the wrong type.
/// ParameterError
///     An invalid bound, ``Dc``, ``alpha`` outside the interval, or an ``ObserverGain`` of
///     another ``Dc``.
/// DesignError
///     ``A_D - L C`` is not Hurwitz (or only marginally).
/// Infeasible
///     The admissible interval of ``alpha`` is empty.
/// CertificateError
///     The certificate failed.
#[pyfunction]
#[pyo3(
    signature = (plant, L, *, Gamma1, Gamma2, Delta1, Delta2, Dc=None, alpha=AlphaArg(None)),
    text_signature = "(plant, L, *, Gamma1, Gamma2, Delta1, Delta2, Dc=None, alpha='geometric')"
)]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn feedback_constructive(
    py: Python<'_>,
    plant: &PyLinearPhs,
    L: &Bound<'_, PyAny>,
    Gamma1: &Bound<'_, PyAny>,
    Gamma2: &Bound<'_, PyAny>,
    Delta1: &Bound<'_, PyAny>,
    Delta2: &Bound<'_, PyAny>,
    Dc: Option<&Bound<'_, PyAny>>,
    alpha: AlphaArg,
) -> PyResult<PyController> {
    let choice = alpha_choice(py, &alpha)?;
    let opts = DesignOptions::default();
    let args = [L, Gamma1, Gamma2, Delta1, Delta2];
    corollary2(py, plant, args, Dc, |p, dc, l, params| {
        phs_lmi::feedback::feedback_constructive(p, dc, l, params, choice, &opts)
    })
}
