//! The design functions of the paper on NumPy arrays: the observer gain `L` (Corollary 1 on the
//! dual problem, or LQE) and the PH controller (Corollary 2 by SDP, or its constructive
//! design), each returned with its solver-independent certificate. The keyword arguments carry
//! the paper's names; a scalar `c` stands for `c·I`.
//!
//! Every call releases the GIL while the Rust design runs.

use faer::{Mat, MatRef};
use numpy::{PyArray1, PyArray2};
use phs_core::{LinearPhs, PhController};
use phs_lmi::design::{DesignOptions, Solver};
use phs_lmi::feedback::{AlphaChoice, Corollary2Params, FeedbackDesign};
use phs_lmi::observer::{BPerp, Corollary1Params, LqeParams, ObserverGain};
use phs_lmi::placement::{PlaceOptions, PlaceParams};
use phs_lmi::LmiError;
use phs_pipeline::design::DesignOutcome;
use phs_pipeline::records::DesignEntry;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyString;
use pythonize::pythonize;

use crate::convert::{matrix_of, poles as pole_list, real, rect_param, square_param, to_numpy};
use crate::errors::{lmi_err, model_err};
use crate::model::PyLinearPhs;
use crate::statespace::state_space;

fn options(solver: &str) -> PyResult<DesignOptions> {
    let solver = match solver {
        "clarabel" => Solver::Clarabel,
        "structured" => Solver::Structured,
        other => {
            return Err(PyValueError::new_err(format!(
                "solver = {other:?}: expected \"clarabel\" or \"structured\""
            )))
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

/// An observer gain ``L`` with its certificate (``observer_lmi`` / ``observer_lqe`` /
/// ``observer_place``).
#[pyclass(name = "ObserverGain", module = "phs_obsf", frozen)]
pub struct PyObserverGain {
    pub(crate) inner: ObserverGain,
}

#[pymethods]
impl PyObserverGain {
    /// ``L`` (n×m).
    #[getter(L)]
    fn l<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_numpy(py, self.inner.l.as_ref())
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

/// A certified PH controller ``(J_c, R_c, Q_c, B_c = L, D_c)`` with ``K = B_cᵀQ_c`` (eq. (11)),
/// designed for a plant (``feedback_lmi``, ``feedback_constructive``, ``design``).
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

    pub(crate) fn from_direct(plant: &LinearPhs, dc: MatRef<'_, f64>, d: FeedbackDesign) -> Self {
        let c = plant.c();
        let b = plant.b().to_owned();
        let a_d = plant.a() - phs_core::dense::matmul3(b.as_ref(), dc, c.as_ref());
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
    fn closed_loop(&self) -> PyClosedLoop {
        PyClosedLoop {
            a: self.closed_loop_matrix(),
            b: self.b.clone(),
            c: self.c.clone(),
        }
    }

    /// The controller as ``control.StateSpace(A_c, B_c, K, D_c)``: input the plant output
    /// ``y``, output ``y_c = K x_c + D_c y``; the plant input is ``u = −y_c``.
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

/// The linear closed loop of Proposition 2 in the coordinates ``(x, x̂)``:
/// ``A = [[A_D, −BK], [LC, A_c]]`` with ``A_D = A − BD_cC``.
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

    /// The eigenvalues of ``A`` (complex, in the order of the eigen-solver).
    fn poles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let ev = phs_core::dense::eigenvalues("closed loop", self.a.as_ref())
            .map_err(|e| model_err(py, &e))?;
        let re: Vec<f64> = ev.iter().map(|e| e.0).collect();
        let im: Vec<f64> = ev.iter().map(|e| e.1).collect();
        let re = PyArray1::from_vec(py, re).into_any();
        let im = PyArray1::from_vec(py, im).into_any();
        re.add(
            im.mul(
                py.import("builtins")?
                    .getattr("complex")?
                    .call1((0.0, 1.0))?,
            )?,
        )
    }

    /// ``control.StateSpace`` of the closed loop with an input ``w`` added to the plant input
    /// (``u = −y_c + w``) and the plant output ``y`` as output: ``B = [B; 0]``, ``C = [C, 0]``.
    fn to_statespace<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (b, c) = self.io();
        let d = Mat::<f64>::zeros(c.nrows(), b.ncols());
        state_space(py, self.a.as_ref(), b.as_ref(), c.as_ref(), d.as_ref())
    }

    fn __repr__(&self) -> String {
        format!("ClosedLoop(n={})", self.a.nrows())
    }
}

/// `L` given as an array or as an `ObserverGain`.
fn gain_of(l: &Bound<'_, PyAny>, n: usize, m: usize) -> PyResult<Mat<f64>> {
    match l.downcast::<PyObserverGain>() {
        Ok(g) => {
            let l = g.get().inner.l.clone();
            if (l.nrows(), l.ncols()) != (n, m) {
                return Err(PyValueError::new_err(format!(
                    "L (the ObserverGain) has shape ({}, {}), expected ({n}, {m})",
                    l.nrows(),
                    l.ncols()
                )));
            }
            Ok(l)
        }
        Err(_) => matrix_of("L", l, n, m),
    }
}

/// Corollary 1 on the dual problem (Remark 2): the observer gain ``L`` such that
/// ``A_Dᵀ − CᵀLᵀ = (J_d − R_d)Q_d`` with ``Λ₁ ≺ Q_d ≺ Λ₂`` and the ``Ξ``, ``γ`` bounds of
/// eq. (12)–(13). ``Bperp``: the annihilator of ``Cᵀ`` ((n−m)×n), default orthonormal (SVD).
#[pyfunction]
#[pyo3(signature = (plant, *, Dc, Lambda1, Lambda2, Xi1, Xi2, gamma, Bperp=None, solver="clarabel"))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn observer_lmi(
    py: Python<'_>,
    plant: &PyLinearPhs,
    Dc: &Bound<'_, PyAny>,
    Lambda1: &Bound<'_, PyAny>,
    Lambda2: &Bound<'_, PyAny>,
    Xi1: &Bound<'_, PyAny>,
    Xi2: &Bound<'_, PyAny>,
    gamma: &Bound<'_, PyAny>,
    Bperp: Option<&Bound<'_, PyAny>>,
    solver: &str,
) -> PyResult<PyObserverGain> {
    let (n, m) = (plant.inner.n(), plant.inner.m());
    let k = n.saturating_sub(m);
    let dc = square_param("Dc", Dc, m)?;
    let params = Corollary1Params {
        lambda1: square_param("Lambda1", Lambda1, n)?,
        lambda2: square_param("Lambda2", Lambda2, n)?,
        xi1: square_param("Xi1", Xi1, k)?,
        xi2: square_param("Xi2", Xi2, k)?,
        gamma: real("gamma", gamma)?,
        b_perp: match Bperp {
            None => BPerp::Orthonormal,
            Some(b) if b.is_none() => BPerp::Orthonormal,
            Some(b) => BPerp::Given(matrix_of("Bperp", b, k, n)?),
        },
    };
    let opts = options(solver)?;
    let p = &plant.inner;
    released(py, || {
        phs_lmi::observer::observer_lmi(p, dc.as_ref(), &params, &opts)
    })
    .map(|inner| PyObserverGain { inner })
}

/// The LQE observer: ``L = (PCᵀ + N̄)R̄⁻¹`` with ``P`` the stabilizing solution of
/// ``A_D P + P A_Dᵀ − (PCᵀ + N̄)R̄⁻¹(CP + N̄ᵀ) + Q̄ = 0``.
#[pyfunction]
#[pyo3(signature = (plant, *, Dc, Qbar, Rbar, Nbar=None))]
#[allow(non_snake_case)]
pub fn observer_lqe(
    py: Python<'_>,
    plant: &PyLinearPhs,
    Dc: &Bound<'_, PyAny>,
    Qbar: &Bound<'_, PyAny>,
    Rbar: &Bound<'_, PyAny>,
    Nbar: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyObserverGain> {
    let (n, m) = (plant.inner.n(), plant.inner.m());
    let dc = square_param("Dc", Dc, m)?;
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
    released(py, || {
        phs_lmi::observer::observer_lqe(p, dc.as_ref(), &params, &opts)
    })
    .map(|inner| PyObserverGain { inner })
}

/// The pole-placement observer: ``L`` with ``eig(A_D − LC)`` = ``poles`` (KNV robust
/// eigenvector selection on the dual pair ``(A_Dᵀ, Cᵀ)``, as ``scipy.signal.place_poles``).
/// ``poles``: n numbers, real or complex, each with ``Re < 0``; a complex pole is listed with
/// its conjugate, and one pole at most m (the number of outputs) times. ``max_iter``, ``rtol``:
/// the KNV sweeps; ``pole_tol``: the largest accepted relative distance between achieved and
/// requested poles in the certificate. An impossible request (wrong count, missing conjugate,
/// too many repeats, unstable pole, unobservable ``(A_D, C)``) raises ``ParameterError``.
#[pyfunction]
#[pyo3(signature = (plant, poles, *, Dc, max_iter=None, rtol=None, pole_tol=None))]
#[allow(non_snake_case)]
pub fn observer_place(
    py: Python<'_>,
    plant: &PyLinearPhs,
    poles: &Bound<'_, PyAny>,
    Dc: &Bound<'_, PyAny>,
    max_iter: Option<usize>,
    rtol: Option<&Bound<'_, PyAny>>,
    pole_tol: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyObserverGain> {
    let m = plant.inner.m();
    let dc = square_param("Dc", Dc, m)?;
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
    released(py, || {
        phs_lmi::observer::observer_place(p, dc.as_ref(), &params, &opts)
    })
    .map(|inner| PyObserverGain { inner })
}

/// `design` run with the GIL released; its error raised as the design layer's exception.
fn released<T: Send>(
    py: Python<'_>,
    design: impl FnOnce() -> Result<T, LmiError> + Send,
) -> PyResult<T> {
    py.allow_threads(design).map_err(|e| lmi_err(py, &e))
}

/// A real keyword argument that may be omitted or ``None``.
fn optional_real(name: &str, obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<f64>> {
    match obj {
        Some(v) if !v.is_none() => real(name, v).map(Some),
        _ => Ok(None),
    }
}

/// The Corollary 2 design `design` of the plant on its keyword arguments (``L``, ``Dc``, the
/// bounds ``Gamma1 … Delta2``, in this order), run with the GIL released.
fn corollary2(
    py: Python<'_>,
    plant: &PyLinearPhs,
    [l, dc, gamma1, gamma2, delta1, delta2]: [&Bound<'_, PyAny>; 6],
    design: impl FnOnce(
            &LinearPhs,
            MatRef<'_, f64>,
            MatRef<'_, f64>,
            &Corollary2Params,
        ) -> Result<FeedbackDesign, LmiError>
        + Send,
) -> PyResult<PyController> {
    let (n, m) = (plant.inner.n(), plant.inner.m());
    let dc = square_param("Dc", dc, m)?;
    let l = gain_of(l, n, m)?;
    let params = Corollary2Params {
        gamma1: square_param("Gamma1", gamma1, n)?,
        gamma2: square_param("Gamma2", gamma2, n)?,
        delta1: square_param("Delta1", delta1, n)?,
        delta2: square_param("Delta2", delta2, n)?,
    };
    let p = &plant.inner;
    let d = released(py, || design(p, dc.as_ref(), l.as_ref(), &params))?;
    Ok(PyController::from_direct(p, dc.as_ref(), d))
}

/// Corollary 2 by SDP (eq. (14)): the PH controller for the observer gain ``L`` (an array or
/// an ``ObserverGain``) with ``Γ₁ ⪯ R_c ⪯ Γ₂`` and ``Δ₁ ⪯ Q_c ⪯ Δ₂``. Raises ``Infeasible``
/// (with ``max_margin``) when the LMIs have no solution.
#[pyfunction]
#[pyo3(signature = (plant, L, *, Dc, Gamma1, Gamma2, Delta1, Delta2, solver="clarabel"))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn feedback_lmi(
    py: Python<'_>,
    plant: &PyLinearPhs,
    L: &Bound<'_, PyAny>,
    Dc: &Bound<'_, PyAny>,
    Gamma1: &Bound<'_, PyAny>,
    Gamma2: &Bound<'_, PyAny>,
    Delta1: &Bound<'_, PyAny>,
    Delta2: &Bound<'_, PyAny>,
    solver: &str,
) -> PyResult<PyController> {
    let opts = options(solver)?;
    let args = [L, Dc, Gamma1, Gamma2, Delta1, Delta2];
    corollary2(py, plant, args, |p, dc, l, params| {
        phs_lmi::feedback::feedback_lmi(p, dc, l, params, &opts)
    })
}

fn alpha_choice(alpha: &Bound<'_, PyAny>) -> PyResult<AlphaChoice> {
    if let Ok(s) = alpha.downcast::<PyString>() {
        return match s.to_cow()?.as_ref() {
            "geometric" => Ok(AlphaChoice::GeometricCentre),
            "midpoint" => Ok(AlphaChoice::Midpoint),
            other => Err(PyValueError::new_err(format!(
                "alpha = {other:?}: expected \"geometric\", \"midpoint\" or a number"
            ))),
        };
    }
    real("alpha", alpha).map(AlphaChoice::Value).map_err(|_| {
        PyTypeError::new_err("alpha: expected \"geometric\", \"midpoint\" or a number")
    })
}

/// The constructive design of the proof of Corollary 2 (two Lyapunov solves, no SDP):
/// ``R_c = α/2·I`` with ``α`` in the admissible interval (``alpha="geometric"``: its
/// geometric centre, ``"midpoint"``, or a number). Raises ``Infeasible`` when the interval is
/// empty.
#[pyfunction]
#[pyo3(
    signature = (plant, L, *, Dc, Gamma1, Gamma2, Delta1, Delta2, alpha=None),
    text_signature = "(plant, L, *, Dc, Gamma1, Gamma2, Delta1, Delta2, alpha='geometric')"
)]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn feedback_constructive(
    py: Python<'_>,
    plant: &PyLinearPhs,
    L: &Bound<'_, PyAny>,
    Dc: &Bound<'_, PyAny>,
    Gamma1: &Bound<'_, PyAny>,
    Gamma2: &Bound<'_, PyAny>,
    Delta1: &Bound<'_, PyAny>,
    Delta2: &Bound<'_, PyAny>,
    alpha: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyController> {
    let choice = match alpha {
        Some(a) if !a.is_none() => alpha_choice(a)?,
        _ => AlphaChoice::GeometricCentre,
    };
    let opts = DesignOptions::default();
    let args = [L, Dc, Gamma1, Gamma2, Delta1, Delta2];
    corollary2(py, plant, args, |p, dc, l, params| {
        phs_lmi::feedback::feedback_constructive(p, dc, l, params, choice, &opts)
    })
}
