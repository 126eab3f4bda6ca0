//! Nonlinear port-Hamiltonian systems (the `(ii)` case of Theorem 1, eq. (23) of the Appendix
//! written in PH form):
//!
//! ```text
//! ẋ = (J(x) − R(x)) ∇H(x) + g(x) u,    y = g(x)ᵀ ∇H(x)
//! ```
//!
//! with `J(x) = −J(x)ᵀ`, `R(x) = R(x)ᵀ ⪰ 0`, so that `dH/dt = −∇Hᵀ R ∇H + uᵀy ≤ uᵀy`.
//!
//! This module adds, on top of the [`NonlinearPhs`] trait:
//!
//! * [`fd_hessian`] / [`fd_jacobian`] — central finite differences with per-coordinate steps
//!   `h_j = ε^{1/3} (|x_j| + s_j)`, `s` a vector of typical magnitudes (the MEMS state spans
//!   `q ~ 1e−6 m`, `Q ~ 1e−11 C`, so one absolute step cannot serve all coordinates);
//! * [`equilibrium`] — Newton's method with a backtracking (Armijo) line search on
//!   `f(x, u) = 0`, in scaled coordinates, for a given input or a given partial state;
//! * [`energy_definiteness`] — the spectrum of `∇²H` at a point, with the direction of its
//!   smallest eigenvalue (the energy must be positive definite at the operating point);
//! * [`linearize`] — the linear PHS of eq. (1) at an equilibrium `x*`:
//!   `J = J(x*)`, `R = R(x*)`, `Q = ∇²H(x*)`, `B = g(x*)`, hence `A = (J − R)∇²H(x*)` and
//!   `C = Bᵀ∇²H(x*)` (the MEMS linearization, eq. (22)).

use faer::Mat;
use serde::{Deserialize, Serialize};

use crate::dense::{check_finite, sym_part, sym_residual};
use crate::error::{PhsError, Result};
use crate::linear::LinearPhs;

/// A nonlinear PHS given by its Hamiltonian and structure maps.
pub trait NonlinearPhs: Send + Sync {
    /// State dimension.
    fn n(&self) -> usize;
    /// Input dimension.
    fn m(&self) -> usize;
    /// Errors if `x` lies outside the model's domain (e.g. a MEMS gap `q ≥ q_max`).
    fn check_state(&self, _x: &[f64]) -> Result<()> {
        Ok(())
    }
    /// `H(x)`.
    fn hamiltonian(&self, x: &[f64]) -> f64;
    /// `∇H(x)` written into `out` (length n).
    fn grad_hamiltonian(&self, x: &[f64], out: &mut [f64]);
    /// `∇²H(x)` if known analytically; `None` selects a finite-difference Hessian.
    fn hessian(&self, _x: &[f64]) -> Option<Mat<f64>> {
        None
    }
    /// `J(x) = −J(x)ᵀ`.
    fn j(&self, x: &[f64]) -> Mat<f64>;
    /// `R(x) = R(x)ᵀ ⪰ 0`.
    fn r(&self, x: &[f64]) -> Mat<f64>;
    /// `g(x)`, n×m.
    fn g(&self, x: &[f64]) -> Mat<f64>;

    /// Whether `J`, `R` and `g` do not depend on `x`. Then `∂f/∂x = (J − R)∇²H(x)` and
    /// `∂f/∂u = g` exactly, which the default [`NonlinearPhs::rhs_jacobian`] and the nonlinear
    /// simulation's Newton steps use with [`NonlinearPhs::hessian`].
    fn constant_structure(&self) -> bool {
        false
    }
    /// Exact Jacobians `(∂f/∂x, ∂f/∂u)` of the vector field at `(x, u)`, if known; `None`
    /// selects finite differences ([`fd_rhs_jacobians`]). The default is exact when
    /// [`NonlinearPhs::constant_structure`] holds and [`NonlinearPhs::hessian`] is analytic.
    fn rhs_jacobian(&self, x: &[f64], _u: &[f64]) -> Option<(Mat<f64>, Mat<f64>)> {
        if !self.constant_structure() {
            return None;
        }
        let h = self.hessian(x)?;
        let jr = &self.j(x) - &self.r(x);
        Some((crate::dense::matmul(jr.as_ref(), h.as_ref()), self.g(x)))
    }
    /// Typical magnitudes `s_i > 0` of the state components, used for finite-difference steps
    /// and Newton scaling (default all ones). Override for badly scaled models.
    fn state_scale(&self) -> Vec<f64> {
        vec![1.0; self.n()]
    }
    /// Typical magnitudes of the inputs (default all ones).
    fn input_scale(&self) -> Vec<f64> {
        vec![1.0; self.m()]
    }
    /// The power-conjugate output `y = g(x)ᵀ ∇H(x)`.
    ///
    /// `x` must have length `n` (the checked entry points of this module verify it).
    fn output(&self, x: &[f64]) -> Vec<f64> {
        let n = self.n();
        let mut e = vec![0.0; n];
        self.grad_hamiltonian(x, &mut e);
        let g = self.g(x);
        (0..g.ncols())
            .map(|k| (0..n).map(|i| g[(i, k)] * e[i]).sum())
            .collect()
    }
    /// The vector field `f(x, u) = (J(x) − R(x)) ∇H(x) + g(x) u`.
    ///
    /// `x` must have length `n` and `u` length `m`.
    fn rhs(&self, x: &[f64], u: &[f64]) -> Vec<f64> {
        let n = self.n();
        let mut e = vec![0.0; n];
        self.grad_hamiltonian(x, &mut e);
        let j = self.j(x);
        let r = self.r(x);
        let g = self.g(x);
        (0..n)
            .map(|i| {
                let mut s = 0.0;
                for k in 0..n {
                    s += (j[(i, k)] - r[(i, k)]) * e[k];
                }
                for (k, uk) in u.iter().enumerate().take(g.ncols()) {
                    s += g[(i, k)] * uk;
                }
                s
            })
            .collect()
    }
}

/// `ε_mach^{1/3}`, the optimal relative step of a central difference.
const CBRT_EPS: f64 = 6.055454452393343e-6;

fn check_len(name: &str, v: &[f64], n: usize) -> Result<()> {
    if v.len() != n {
        return Err(PhsError::Invalid {
            name: name.into(),
            reason: format!("has length {}, expected {n}", v.len()),
        });
    }
    if let Some((i, val)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(PhsError::Invalid {
            name: name.into(),
            reason: format!("entry {i} is not finite ({val})"),
        });
    }
    Ok(())
}

fn check_scale(name: &str, s: &[f64], n: usize) -> Result<()> {
    check_len(name, s, n)?;
    if let Some((i, v)) = s.iter().enumerate().find(|(_, v)| !(**v > 0.0)) {
        return Err(PhsError::Invalid {
            name: name.into(),
            reason: format!("entry {i} must be > 0, got {v}"),
        });
    }
    Ok(())
}

/// Central-difference Jacobian of `f: ℝⁿ → ℝᵖ` at `x`, column `j` with step
/// `h_j = ε^{1/3} (|x_j| + scale_j)`:
///
/// ```text
/// ∂f/∂x_j ≈ (f(x + h_j e_j) − f(x − h_j e_j)) / (2 h_j)      (error O(h²) + O(ε/h))
/// ```
///
/// `f` returns `Err` outside its domain; then a one-sided difference is used (error O(h)).
/// Errors if neither side is evaluable, on length mismatch, or on non-finite values.
pub fn fd_jacobian<F>(mut f: F, x: &[f64], scale: &[f64]) -> Result<Mat<f64>>
where
    F: FnMut(&[f64]) -> Result<Vec<f64>>,
{
    let n = x.len();
    check_len("x", x, n)?;
    check_scale("scale", scale, n)?;
    let f0 = f(x)?;
    let p = f0.len();
    let mut jac = Mat::zeros(p, n);
    let mut xp = x.to_vec();
    let eval = |f: &mut F, xv: &[f64]| -> Option<Vec<f64>> {
        match f(xv) {
            Ok(v) if v.len() == p && v.iter().all(|e| e.is_finite()) => Some(v),
            _ => None,
        }
    };
    for j in 0..n {
        let h = CBRT_EPS * (x[j].abs() + scale[j]);
        let (xplus, xminus) = (x[j] + h, x[j] - h);
        xp[j] = xplus;
        let fp = eval(&mut f, &xp);
        xp[j] = xminus;
        let fm = eval(&mut f, &xp);
        xp[j] = x[j];
        let (a, b, den) = match (fp, fm) {
            (Some(a), Some(b)) => (a, b, xplus - xminus),
            (Some(a), None) => (a, f0.clone(), xplus - x[j]),
            (None, Some(b)) => (f0.clone(), b, x[j] - xminus),
            (None, None) => {
                return Err(PhsError::Invalid {
                    name: format!("x[{j}]"),
                    reason: format!(
                        "cannot difference coordinate {j}: both x ± {h:.3e} e_{j} are outside \
                         the domain (or give non-finite values)"
                    ),
                })
            }
        };
        for i in 0..p {
            jac[(i, j)] = (a[i] - b[i]) / den;
        }
    }
    check_finite("finite-difference Jacobian", jac.as_ref())?;
    Ok(jac)
}

/// Finite-difference Hessian `∇²H(x)` from central differences of the gradient
/// ([`fd_jacobian`] of `∇H` with steps `ε^{1/3}(|x_j| + scale_j)`), symmetrized:
/// `(D + Dᵀ)/2`. Relative error ≈ `ε^{2/3}` ≈ 4e−11 for smooth `H` and well chosen `scale`.
pub fn fd_hessian<S: NonlinearPhs + ?Sized>(sys: &S, x: &[f64], scale: &[f64]) -> Result<Mat<f64>> {
    let n = sys.n();
    check_len("x", x, n)?;
    sys.check_state(x)?;
    let d = fd_jacobian(
        |xv| {
            sys.check_state(xv)?;
            let mut g = vec![0.0; n];
            sys.grad_hamiltonian(xv, &mut g);
            Ok(g)
        },
        x,
        scale,
    )?;
    Ok(sym_part(d.as_ref()))
}

/// `∇²H(x)`: the analytic [`NonlinearPhs::hessian`] if provided (shape- and finiteness-checked),
/// otherwise [`fd_hessian`] with [`NonlinearPhs::state_scale`]. The flag is `true` when analytic.
pub fn hessian_or_fd<S: NonlinearPhs + ?Sized>(sys: &S, x: &[f64]) -> Result<(Mat<f64>, bool)> {
    let n = sys.n();
    check_len("x", x, n)?;
    sys.check_state(x)?;
    match sys.hessian(x) {
        Some(h) => {
            crate::dense::check_shape("∇²H(x)", h.as_ref(), n, n)?;
            check_finite("∇²H(x)", h.as_ref())?;
            Ok((h, true))
        }
        None => Ok((fd_hessian(sys, x, &sys.state_scale())?, false)),
    }
}

/// `f(x, u)` with lengths, domain and finiteness checked.
pub fn checked_rhs<S: NonlinearPhs + ?Sized>(sys: &S, x: &[f64], u: &[f64]) -> Result<Vec<f64>> {
    check_len("x", x, sys.n())?;
    check_len("u", u, sys.m())?;
    sys.check_state(x)?;
    let f = sys.rhs(x, u);
    if f.len() != sys.n() {
        return Err(PhsError::Invalid {
            name: "rhs".into(),
            reason: format!("returned {} components, expected {}", f.len(), sys.n()),
        });
    }
    if let Some((i, v)) = f.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(PhsError::Invalid {
            name: "rhs".into(),
            reason: format!("component {i} is not finite ({v}) at x = {x:?}, u = {u:?}"),
        });
    }
    Ok(f)
}

/// Finite-difference Jacobians `(∂f/∂x, ∂f/∂u)` of the vector field at `(x, u)`, steps
/// relative to [`NonlinearPhs::state_scale`] and [`NonlinearPhs::input_scale`].
pub fn fd_rhs_jacobians<S: NonlinearPhs + ?Sized>(
    sys: &S,
    x: &[f64],
    u: &[f64],
) -> Result<(Mat<f64>, Mat<f64>)> {
    checked_rhs(sys, x, u)?;
    let jx = fd_jacobian(|xv| checked_rhs(sys, xv, u), x, &sys.state_scale())?;
    let ju = fd_jacobian(|uv| checked_rhs(sys, x, uv), u, &sys.input_scale())?;
    Ok((jx, ju))
}

/// What is prescribed when solving `f(x, u) = 0` ([`equilibrium`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum EquilibriumSpec {
    /// The input `u` (length m) is given; solve for all of `x`.
    Input(Vec<f64>),
    /// The listed state components `(index, value)` are given; solve for the remaining states
    /// and the input. Square (Newton) when the number of fixed components equals `m`; otherwise
    /// the Gauss–Newton minimum-norm step is used.
    PartialState(Vec<(usize, f64)>),
}

/// Options of the equilibrium solver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewtonOptions {
    /// Maximum Newton iterations.
    pub max_iter: usize,
    /// Convergence when the scaled residual `‖D_f⁻¹ f‖_∞ ≤ ftol` (see [`equilibrium`]).
    pub ftol: f64,
    /// State scales `s` (default [`NonlinearPhs::state_scale`]).
    pub state_scale: Option<Vec<f64>>,
    /// Input scales (default [`NonlinearPhs::input_scale`]).
    pub input_scale: Option<Vec<f64>>,
}

impl Default for NewtonOptions {
    fn default() -> Self {
        Self {
            max_iter: 100,
            ftol: 1e-11,
            state_scale: None,
            input_scale: None,
        }
    }
}

/// A computed equilibrium `f(x, u) = 0`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Equilibrium {
    /// The state `x*`.
    pub x: Vec<f64>,
    /// The input `u*`.
    pub u: Vec<f64>,
    /// Scaled residual `‖D_f⁻¹ f(x*, u*)‖_∞` reached.
    pub residual: f64,
    /// Unscaled residual `‖f(x*, u*)‖_∞`.
    pub residual_abs: f64,
    /// Newton iterations taken.
    pub iterations: usize,
}

/// Maps the scaled unknowns `w` to `(x, u)`.
struct Unknowns {
    x0: Vec<f64>,
    u0: Vec<f64>,
    free_x: Vec<usize>,
    solve_u: bool,
    sx: Vec<f64>,
    su: Vec<f64>,
}

impl Unknowns {
    /// The unknowns of `spec`, with scales validated and capped by the initial guess.
    fn new<S: NonlinearPhs + ?Sized>(
        sys: &S,
        spec: &EquilibriumSpec,
        x0: &[f64],
        u0: Option<&[f64]>,
        opts: &NewtonOptions,
    ) -> Result<Self> {
        let (n, m) = (sys.n(), sys.m());
        check_len("x0", x0, n)?;
        let sx = opts
            .state_scale
            .clone()
            .unwrap_or_else(|| sys.state_scale());
        let su = opts
            .input_scale
            .clone()
            .unwrap_or_else(|| sys.input_scale());
        check_scale("state_scale", &sx, n)?;
        check_scale("input_scale", &su, m)?;
        if !(opts.ftol > 0.0) {
            return Err(PhsError::Invalid {
                name: "NewtonOptions.ftol".into(),
                reason: format!("must be > 0, got {}", opts.ftol),
            });
        }
        let mut unk = match spec {
            EquilibriumSpec::Input(u) => {
                check_len("u", u, m)?;
                Unknowns {
                    x0: x0.to_vec(),
                    u0: u.clone(),
                    free_x: (0..n).collect(),
                    solve_u: false,
                    sx,
                    su,
                }
            }
            EquilibriumSpec::PartialState(fixed) => {
                let (x_init, free_x) = fix_states(fixed, x0)?;
                let u_init = match u0 {
                    Some(u) => {
                        check_len("u0", u, m)?;
                        u.to_vec()
                    }
                    None => vec![0.0; m],
                };
                Unknowns {
                    x0: x_init,
                    u0: u_init,
                    free_x,
                    solve_u: true,
                    sx,
                    su,
                }
            }
        };
        unk.cap_scales();
        if unk.dim() == 0 {
            return Err(PhsError::Invalid {
                name: "EquilibriumSpec".into(),
                reason: "no unknowns left to solve for".into(),
            });
        }
        Ok(unk)
    }

    /// Caps the scales by the magnitudes of the (nonzero) initial guess: an over-large scale
    /// (e.g. the default 1 for a state of size 1e−6) would make a poor guess look converged.
    fn cap_scales(&mut self) {
        for &i in &self.free_x {
            let g = self.x0[i].abs();
            if g > 0.0 && g < self.sx[i] {
                self.sx[i] = g;
            }
        }
        if self.solve_u {
            for k in 0..self.u0.len() {
                let g = self.u0[k].abs();
                if g > 0.0 && g < self.su[k] {
                    self.su[k] = g;
                }
            }
        }
    }

    fn dim(&self) -> usize {
        self.free_x.len() + if self.solve_u { self.u0.len() } else { 0 }
    }
    fn to_w(&self) -> Vec<f64> {
        let mut w: Vec<f64> = self
            .free_x
            .iter()
            .map(|&i| self.x0[i] / self.sx[i])
            .collect();
        if self.solve_u {
            w.extend(self.u0.iter().zip(&self.su).map(|(u, s)| u / s));
        }
        w
    }
    fn to_xu(&self, w: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let mut x = self.x0.clone();
        for (k, &i) in self.free_x.iter().enumerate() {
            x[i] = w[k] * self.sx[i];
        }
        let mut u = self.u0.clone();
        if self.solve_u {
            let nf = self.free_x.len();
            for (k, uk) in u.iter_mut().enumerate() {
                *uk = w[nf + k] * self.su[k];
            }
        }
        (x, u)
    }
}

/// The initial state with the fixed components of a [`EquilibriumSpec::PartialState`] written
/// in, and the indices left free.
fn fix_states(fixed: &[(usize, f64)], x0: &[f64]) -> Result<(Vec<f64>, Vec<usize>)> {
    let n = x0.len();
    let mut x_init = x0.to_vec();
    let mut is_fixed = vec![false; n];
    for &(i, v) in fixed {
        let bad = |reason: String| PhsError::Invalid {
            name: "PartialState".into(),
            reason,
        };
        if i >= n {
            return Err(bad(format!("index {i} out of range (n = {n})")));
        }
        if is_fixed[i] {
            return Err(bad(format!("index {i} fixed twice")));
        }
        if !v.is_finite() {
            return Err(bad(format!("value of x[{i}] is not finite ({v})")));
        }
        is_fixed[i] = true;
        x_init[i] = v;
    }
    Ok((x_init, (0..n).filter(|&i| !is_fixed[i]).collect()))
}

/// One Newton solve of `f(x(w), u(w)) = 0` in the scaled unknowns `w`.
struct NewtonSolve<'a, S: NonlinearPhs + ?Sized> {
    sys: &'a S,
    unk: Unknowns,
    ftol: f64,
    /// Equation scales `D_f`.
    rho: Vec<f64>,
    w: Vec<f64>,
    /// `f` and `D_f⁻¹ f` at `w`.
    f: Vec<f64>,
    r: Vec<f64>,
}

impl<'a, S: NonlinearPhs + ?Sized> NewtonSolve<'a, S> {
    /// Evaluates the initial guess and the equation scales `D_f = diag(max_j |∂f_i/∂w_j|)`.
    fn start(sys: &'a S, unk: Unknowns, ftol: f64) -> Result<(Self, Mat<f64>)> {
        let w = unk.to_w();
        let mut solve = NewtonSolve {
            sys,
            unk,
            ftol,
            rho: Vec::new(),
            w,
            f: Vec::new(),
            r: Vec::new(),
        };
        solve.f = solve.residual(&solve.w).map_err(|e| PhsError::Invalid {
            name: "initial guess".into(),
            reason: format!("f(x0, u0) cannot be evaluated: {e}"),
        })?;
        let jac0 = solve.jacobian(&solve.w)?;
        let n = sys.n();
        let raw: Vec<f64> = (0..n)
            .map(|i| {
                (0..jac0.ncols())
                    .map(|j| jac0[(i, j)].abs())
                    .fold(0.0, f64::max)
            })
            .collect();
        let big = raw.iter().cloned().fold(0.0, f64::max);
        solve.rho = raw
            .iter()
            .map(|&r| match (r > 0.0, big > 0.0) {
                (true, _) => r,
                (false, true) => big,
                (false, false) => 1.0,
            })
            .collect();
        solve.r = solve.scaled(&solve.f);
        Ok((solve, jac0))
    }

    fn residual(&self, w: &[f64]) -> Result<Vec<f64>> {
        let (x, u) = self.unk.to_xu(w);
        checked_rhs(self.sys, &x, &u)
    }

    fn scaled(&self, f: &[f64]) -> Vec<f64> {
        f.iter().zip(&self.rho).map(|(a, b)| a / b).collect()
    }

    /// `∂f/∂w`: from the model's exact [`NonlinearPhs::rhs_jacobian`] when it has one,
    /// otherwise by central differences ([`fd_jacobian`]).
    fn jacobian(&self, w: &[f64]) -> Result<Mat<f64>> {
        let (x, u) = self.unk.to_xu(w);
        let Some((jx, ju)) = self.sys.rhs_jacobian(&x, &u) else {
            return fd_jacobian(|wv| self.residual(wv), w, &vec![1.0; w.len()]);
        };
        let unk = &self.unk;
        let nf = unk.free_x.len();
        let jac = Mat::from_fn(self.sys.n(), unk.dim(), |i, j| {
            if j < nf {
                jx[(i, unk.free_x[j])] * unk.sx[unk.free_x[j]]
            } else {
                ju[(i, j - nf)] * unk.su[j - nf]
            }
        });
        check_finite("∂f/∂(x, u)", jac.as_ref())?;
        Ok(jac)
    }

    fn norms(&self) -> (f64, f64) {
        let inf = |v: &[f64]| crate::dense::scaled_max_abs(v, None);
        (inf(&self.r), inf(&self.f))
    }

    fn failure(&self, what: String) -> PhsError {
        let (x, u) = self.unk.to_xu(&self.w);
        let (rn, fabs) = self.norms();
        PhsError::NoConvergence {
            method: "equilibrium Newton".into(),
            detail: format!(
                "{what}: scaled residual {rn:.3e} (‖f‖_∞ = {fabs:.3e}, target {:.1e}) at \
                 x = {x:?}, u = {u:?}",
                self.ftol
            ),
        }
    }

    fn result(&self, iterations: usize) -> Equilibrium {
        let (x, u) = self.unk.to_xu(&self.w);
        let (residual, residual_abs) = self.norms();
        Equilibrium {
            x,
            u,
            residual,
            residual_abs,
            iterations,
        }
    }

    /// The Gauss–Newton direction `δ = −(D_f⁻¹ ∂f/∂w)⁺ D_f⁻¹ f`, and `D_f⁻¹ ∂f/∂w · δ`.
    fn direction(&self, jac: &Mat<f64>, it: usize) -> Result<(Vec<f64>, Vec<f64>)> {
        let (n, nu) = (jac.nrows(), jac.ncols());
        let js = Mat::from_fn(n, nu, |i, j| jac[(i, j)] / self.rho[i]);
        let Some(delta) = pinv_step(&js, &self.r)? else {
            return Err(self.failure(format!(
                "the Jacobian of f with respect to the unknowns vanished at iteration {it}"
            )));
        };
        let jd = (0..n)
            .map(|i| (0..nu).map(|j| js[(i, j)] * delta[j]).sum())
            .collect();
        Ok((delta, jd))
    }

    /// Backtracking: `α = 1, ½, ¼, …` until `φ(w + αδ) ≤ φ(w) + 10⁻⁴ α ∇φᵀδ`,
    /// `φ = ½‖D_f⁻¹ f‖²`; trial points outside the domain are rejected.
    fn line_search(&mut self, delta: &[f64], jd: &[f64], it: usize) -> Result<()> {
        let slope: f64 = self.r.iter().zip(jd).map(|(a, b)| a * b).sum();
        let phi = 0.5 * self.r.iter().map(|v| v * v).sum::<f64>();
        let mut alpha = 1.0;
        while alpha > 1e-10 {
            let wt: Vec<f64> = self
                .w
                .iter()
                .zip(delta)
                .map(|(a, d)| a + alpha * d)
                .collect();
            if let Ok(ft) = self.residual(&wt) {
                let rt = self.scaled(&ft);
                let phit = 0.5 * rt.iter().map(|v| v * v).sum::<f64>();
                if phit <= phi + 1e-4 * alpha * slope.min(0.0) && phit < phi {
                    (self.w, self.f, self.r) = (wt, ft, rt);
                    return Ok(());
                }
            }
            alpha *= 0.5;
        }
        Err(self.failure(format!("line search failed at iteration {it}")))
    }
}

/// Solves `f(x, u) = (J(x) − R(x))∇H(x) + g(x)u = 0` by Newton's method with a backtracking
/// line search, in scaled coordinates.
///
/// * Unknowns are scaled, `w_i = x_i / s_i` (and `u_k / s_{u,k}`), with the scales of
///   [`NewtonOptions`] (default: the model's [`NonlinearPhs::state_scale`]), each capped by
///   the magnitude of its initial guess when that is nonzero. `ftol` is measured in these
///   units, so the scales must reflect the magnitudes of the solution (for the MEMS with all
///   scales 1 and a zero guess for `p`, "converged" would mean `|δp| ≲ 1e−11 kg·m/s`).
/// * Equations are scaled by `D_f = diag(max_j |∂f_i/∂w_j|)` evaluated at the initial guess,
///   so the scaled residual `D_f⁻¹ f` is measured in units of the scaled unknowns; with both
///   scalings a model whose entries span 1e−11 … 1e10 (the MEMS) is as easy as an O(1) one.
/// * Step: `δ = −(D_f⁻¹ ∂f/∂w)⁺ D_f⁻¹ f` (SVD pseudo-inverse, singular values below
///   `1e−13 σ_max` dropped). The Jacobian is the model's exact
///   [`NonlinearPhs::rhs_jacobian`] when it provides one, else central differences
///   ([`fd_jacobian`]).
/// * Line search: `α = 1, ½, ¼, …` until `φ(w + αδ) ≤ φ(w) + 10⁻⁴ α ∇φᵀδ`, `φ = ½‖D_f⁻¹ f‖²`;
///   trial points outside the domain ([`NonlinearPhs::check_state`]) are rejected.
///
/// `x0` is the initial state guess (its fixed components are overwritten for
/// [`EquilibriumSpec::PartialState`]); `u0` the initial input guess (ignored for
/// [`EquilibriumSpec::Input`]; zeros if `None`).
///
/// Errors: [`PhsError::NoConvergence`] with the residual reached when the line search stalls or
/// `max_iter` is exhausted; [`PhsError::Invalid`] on bad lengths / indices / scales.
pub fn equilibrium<S: NonlinearPhs + ?Sized>(
    sys: &S,
    spec: &EquilibriumSpec,
    x0: &[f64],
    u0: Option<&[f64]>,
    opts: &NewtonOptions,
) -> Result<Equilibrium> {
    let unk = Unknowns::new(sys, spec, x0, u0, opts)?;
    let (mut solve, mut jac) = NewtonSolve::start(sys, unk, opts.ftol)?;
    for it in 0..=opts.max_iter {
        if solve.norms().0 <= opts.ftol {
            return Ok(solve.result(it));
        }
        if it == opts.max_iter {
            break;
        }
        if it > 0 {
            jac = solve.jacobian(&solve.w)?;
        }
        let (delta, jd) = solve.direction(&jac, it)?;
        solve.line_search(&delta, &jd, it)?;
    }
    Err(solve.failure(format!("{} iterations", opts.max_iter)))
}

/// `δ = −J⁺ r` by a thin SVD, dropping singular values below `1e−13 σ_max`; `None` if `J = 0`.
fn pinv_step(js: &Mat<f64>, r: &[f64]) -> Result<Option<Vec<f64>>> {
    let svd = js.thin_svd().map_err(|e| PhsError::Decomposition {
        what: "SVD of the Newton Jacobian".into(),
        detail: format!("{e:?}"),
    })?;
    let s = svd.S().column_vector();
    let (u, v) = (svd.U(), svd.V());
    let smax = (0..s.nrows()).map(|i| s[i]).fold(0.0, f64::max);
    if !(smax > 0.0) {
        return Ok(None);
    }
    let mut delta = vec![0.0; v.nrows()];
    for k in 0..s.nrows() {
        if s[k] > 1e-13 * smax {
            let c: f64 = (0..u.nrows()).map(|i| u[(i, k)] * r[i]).sum::<f64>() / s[k];
            for (j, d) in delta.iter_mut().enumerate() {
                *d -= c * v[(j, k)];
            }
        }
    }
    Ok(Some(delta))
}

/// [`equilibrium`] for a given input `u`, default options.
pub fn equilibrium_for_input<S: NonlinearPhs + ?Sized>(
    sys: &S,
    u: &[f64],
    x0: &[f64],
) -> Result<Equilibrium> {
    equilibrium(
        sys,
        &EquilibriumSpec::Input(u.to_vec()),
        x0,
        None,
        &NewtonOptions::default(),
    )
}

/// [`equilibrium`] for given state components `(index, value)`, default options.
pub fn equilibrium_for_partial_state<S: NonlinearPhs + ?Sized>(
    sys: &S,
    fixed: &[(usize, f64)],
    x0: &[f64],
    u0: &[f64],
) -> Result<Equilibrium> {
    equilibrium(
        sys,
        &EquilibriumSpec::PartialState(fixed.to_vec()),
        x0,
        Some(u0),
        &NewtonOptions::default(),
    )
}

/// Linearization at `x*`: the linear PHS `(J(x*), R(x*), ∇²H(x*), g(x*))` of eq. (1), so that
/// `A = (J − R)(x*) ∇²H(x*)` and `C = g(x*)ᵀ ∇²H(x*)` (eq. (22) for the MEMS).
///
/// `∇²H` is analytic if [`NonlinearPhs::hessian`] returns `Some`, otherwise [`fd_hessian`]
/// with [`NonlinearPhs::state_scale`]. At an equilibrium `(x*, u*)` with constant `J`, `R`, `g`
/// this `A` is exactly `∂f/∂x(x*, u*)`; when they depend on `x` the terms
/// `∂_x(J − R)·∇H(x*) + ∂_x g·u*` are not part of the PH linearization (see
/// [`linearization_defect`]).
///
/// Errors: [`PhsError::NotPd`] named `Q = ∇²H(x*)` if the Hessian is not positive definite (the
/// point is not a strict local minimum of `H`, so no linear PHS with `Q ≻ 0` exists there); any
/// [`LinearPhs::new`] error (prefixed `linearization.`) if `J(x*)`, `R(x*)` or `g(x*)` violate
/// the PHS structure.
pub fn linearize<S: NonlinearPhs + ?Sized>(sys: &S, x_star: &[f64]) -> Result<LinearPhs> {
    let (h, _) = hessian_or_fd(sys, x_star)?;
    let q = symmetric_hessian(h)?;
    let def = definiteness_of(q.as_ref())?;
    if !def.is_positive_definite() {
        return Err(PhsError::NotPd {
            name: "Q = ∇²H(x*)".into(),
            eig: def.eigenvalues[0],
            tol: def.tol,
        });
    }
    let j = sys.j(x_star);
    let r = sys.r(x_star);
    let g = sys.g(x_star);
    LinearPhs::new(j, r, q, g).map_err(|e| e.in_context("linearization"))
}

/// The symmetric part of a Hessian, after checking it is symmetric to `1e−8` relative.
fn symmetric_hessian(h: Mat<f64>) -> Result<Mat<f64>> {
    let sres = sym_residual(h.as_ref());
    let hmax = crate::dense::max_abs(h.as_ref());
    if sres > 1e-8 * hmax.max(f64::MIN_POSITIVE) {
        return Err(PhsError::NotSymmetric {
            name: "Q = ∇²H(x*)".into(),
            residual: sres,
            tol: 1e-8 * hmax,
        });
    }
    Ok(sym_part(h.as_ref()))
}

/// The spectrum of `∇²H` at a point: whether the point is a strict local minimum of `H`, and
/// if not, along which state direction the energy fails to grow.
#[derive(Debug, Clone, PartialEq)]
pub struct EnergyDefiniteness {
    /// Eigenvalues of `∇²H(x)`, ascending.
    pub eigenvalues: Vec<f64>,
    /// Unit eigenvector of the smallest eigenvalue, signed so that its largest entry in
    /// magnitude is positive.
    pub min_direction: Vec<f64>,
    /// `∇²H(x)` counts as positive definite when its smallest eigenvalue exceeds this
    /// (`StructureTol::pd · |λ_max|`, the threshold of [`LinearPhs::new`]).
    pub tol: f64,
}

impl EnergyDefiniteness {
    /// `λ_min > tol`.
    pub fn is_positive_definite(&self) -> bool {
        self.eigenvalues.first().is_none_or(|&l| l > self.tol)
    }
}

/// [`EnergyDefiniteness`] of `∇²H(x)` (analytic Hessian if the model has one, else finite
/// differences): the check [`linearize`] applies before building the linear PHS, with the
/// eigenvector that names the offending direction.
pub fn energy_definiteness<S: NonlinearPhs + ?Sized>(
    sys: &S,
    x: &[f64],
) -> Result<EnergyDefiniteness> {
    let (h, _) = hessian_or_fd(sys, x)?;
    definiteness_of(symmetric_hessian(h)?.as_ref())
}

fn definiteness_of(q: faer::MatRef<'_, f64>) -> Result<EnergyDefiniteness> {
    let n = q.nrows();
    if n == 0 {
        return Ok(EnergyDefiniteness {
            eigenvalues: Vec::new(),
            min_direction: Vec::new(),
            tol: 0.0,
        });
    }
    check_finite("Q = ∇²H(x*)", q)?;
    let evd = q
        .self_adjoint_eigen(faer::Side::Lower)
        .map_err(|e| PhsError::Decomposition {
            what: "symmetric eigen-decomposition of Q = ∇²H(x*)".into(),
            detail: format!("{e:?}"),
        })?;
    let s = evd.S().column_vector();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| s[a].total_cmp(&s[b]));
    let eigenvalues: Vec<f64> = order.iter().map(|&k| s[k]).collect();
    let u = evd.U();
    let mut dir: Vec<f64> = (0..n).map(|i| u[(i, order[0])]).collect();
    let big = dir
        .iter()
        .cloned()
        .fold(0.0, |a: f64, b| if b.abs() > a.abs() { b } else { a });
    if big < 0.0 {
        dir.iter_mut().for_each(|v| *v = -*v);
    }
    let lmax = eigenvalues[n - 1];
    Ok(EnergyDefiniteness {
        eigenvalues,
        min_direction: dir,
        tol: crate::linear::StructureTol::default().pd * lmax.abs(),
    })
}

/// Relative defect `‖∂f/∂x(x*, u*) − A‖_max / ‖A‖_max` of the PH linearization
/// `A = (J − R)(x*)∇²H(x*)` against the finite-difference Jacobian of the vector field
/// ([`fd_rhs_jacobians`]); ≈ `1e−8` or less when `J`, `R`, `g` are constant and `(x*, u*)` is an
/// equilibrium.
pub fn linearization_defect<S: NonlinearPhs + ?Sized>(
    sys: &S,
    lin: &LinearPhs,
    x_star: &[f64],
    u_star: &[f64],
) -> Result<f64> {
    let (jx, _) = fd_rhs_jacobians(sys, x_star, u_star)?;
    let a = lin.a();
    crate::dense::check_shape("∂f/∂x", jx.as_ref(), a.nrows(), a.ncols())?;
    let diff = &jx - &a;
    let amax = crate::dense::max_abs(a.as_ref());
    Ok(crate::dense::max_abs(diff.as_ref()) / amax.max(f64::MIN_POSITIVE))
}
