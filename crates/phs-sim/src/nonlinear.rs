//! Nonlinear plant `ẋ = (J(x) − R(x))∇H(x) + g(x)u`, `y = g(x)ᵀ∇H(x)` in closed loop with a
//! linear observer-based controller designed on its linearization, in deviation coordinates
//! around an equilibrium `(x*, u*, y*)`:
//!
//! ```text
//! u = u* + r − K δx̂ − D (y − y*),    δx̂̇ = F δx̂ + G_u (u − u*) + G_y (y − y*).
//! ```
//!
//! ## Scheme: average-vector-field discrete gradient + midpoint (energy-consistent)
//!
//! The plant is advanced by the discrete-gradient method with the **average vector field**
//! (AVF) discrete gradient (Quispel & McLaren 2008; Celledoni et al. 2012)
//!
//! ```text
//! ∇̄H(x_k, x_{k+1}) = ∫₀¹ ∇H(x_k + τ(x_{k+1} − x_k)) dτ,
//! (x_{k+1} − x_k)/Δt = (J − R)(x_{k+½}) ∇̄H + g(x_{k+½}) u_{k+½},   y_{k+½} = g(x_{k+½})ᵀ∇̄H,
//! ```
//!
//! so that `∇̄Hᵀ(x_{k+1} − x_k) = H(x_{k+1}) − H(x_k)` and the **discrete power balance**
//! `H_{k+1} − H_k = Δt(−∇̄HᵀR∇̄H + u_{k+½}ᵀy_{k+½})` holds. The integral is evaluated by 4-point
//! Gauss–Legendre quadrature, exact whenever `H` restricted to a segment is a polynomial of
//! degree ≤ 8 (the electrostatic MEMS has degree 4), so for such Hamiltonians the balance is exact
//! to rounding; otherwise its defect is `O(|Δx|⁹)`. (A Gonzalez projection would make it exact
//! for every `H` but divides a cancellation-prone `O(|Δx|³)` difference by `|Δx|²`, which near an
//! equilibrium injects rounding noise; the AVF form is smooth and needs no state scaling.)
//! For quadratic `H` the scheme is the implicit midpoint rule. The linear controller is advanced
//! by the midpoint rule with the same `u_{k+½}`, `y_{k+½}`.
//!
//! The coupled implicit equations in `(x_{k+1}, δx̂_{k+1})` are solved by Newton's method
//! (the Jacobian reused across steps while it contracts well), on residuals scaled per component
//! (`|F_i| / s_i`): the MEMS states span `q ~ 1e-6`, `p ~ 1e-14`, `Q ~ 1e-11`. The Jacobian is
//! exact, from the model's Hessian at the quadrature nodes, when `J`, `R`, `g` are constant and
//! the model has an analytic [`NonlinearPhs::hessian`]; otherwise it is taken by forward
//! differences of the residual.

use faer::Mat;
use phs_core::dense::matmul;
use phs_core::nonlinear::NonlinearPhs;

use crate::control::{ControlLaw, Observer};
use crate::error::{invalid, Result, SimError};
use crate::record::{resolve, Node, Recording, Resolved, Trackers, Trajectory};
use crate::reference::Reference;

/// 4-point Gauss–Legendre nodes on [0, 1] and weights.
const GL_T: [f64; 4] = [
    0.069_431_844_202_973_71,
    0.330_009_478_207_571_87,
    0.669_990_521_792_428_1,
    0.930_568_155_797_026_3,
];
const GL_W: [f64; 4] = [
    0.173_927_422_568_726_93,
    0.326_072_577_431_273_07,
    0.326_072_577_431_273_07,
    0.173_927_422_568_726_93,
];

/// The AVF discrete gradient `∫₀¹ ∇H(x0 + τ(x1 − x0)) dτ` (4-point Gauss–Legendre), written
/// into `out`. Satisfies `out·(x1 − x0) = H(x1) − H(x0)` exactly for Hamiltonians that are
/// polynomials of degree ≤ 8 along the segment, and `out = ∇H(x0)` when `x1 = x0`.
pub fn discrete_gradient<P: NonlinearPhs + ?Sized>(
    plant: &P,
    x0: &[f64],
    x1: &[f64],
    out: &mut [f64],
) {
    let n = x0.len();
    let mut xs = vec![0.0; n];
    let mut g = vec![0.0; n];
    avf(plant, x0, x1, out, &mut xs, &mut g);
}

fn avf<P: NonlinearPhs + ?Sized>(
    plant: &P,
    x0: &[f64],
    x1: &[f64],
    out: &mut [f64],
    xs: &mut [f64],
    g: &mut [f64],
) {
    out.iter_mut().for_each(|v| *v = 0.0);
    for (&t, &w) in GL_T.iter().zip(&GL_W) {
        for i in 0..x0.len() {
            xs[i] = x0[i] + t * (x1[i] - x0[i]);
        }
        plant.grad_hamiltonian(xs, g);
        for (o, &gi) in out.iter_mut().zip(g.iter()) {
            *o += w * gi;
        }
    }
}

/// An equilibrium `(x*, u*, y*)` of the plant used as the origin of the deviation coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct OperatingPoint {
    /// `x*`.
    pub x: Vec<f64>,
    /// `u*`.
    pub u: Vec<f64>,
    /// `y* = g(x*)ᵀ∇H(x*)`.
    pub y: Vec<f64>,
}

impl OperatingPoint {
    /// The origin (`x* = 0`, `u* = 0`, `y* = 0`).
    pub fn zero(n: usize, m: usize) -> Self {
        Self {
            x: vec![0.0; n],
            u: vec![0.0; m],
            y: vec![0.0; m],
        }
    }

    /// `(x*, u*)` with `y* = g(x*)ᵀ∇H(x*)` computed from the model (never copied from a table:
    /// for the MEMS `y* = u*/r = 2.1654e−7 A`).
    pub fn from_model<P: NonlinearPhs + ?Sized>(
        plant: &P,
        x: Vec<f64>,
        u: Vec<f64>,
    ) -> Result<Self> {
        let (n, m) = (plant.n(), plant.m());
        if x.len() != n || u.len() != m {
            return Err(invalid(
                "operating_point",
                format!(
                    "x* needs {n} and u* {m} entries, got {} and {}",
                    x.len(),
                    u.len()
                ),
            ));
        }
        if x.iter().chain(&u).any(|v| !v.is_finite()) {
            return Err(invalid("operating_point", "non-finite entry"));
        }
        plant.check_state(&x)?;
        let mut gh = vec![0.0; n];
        plant.grad_hamiltonian(&x, &mut gh);
        let g = plant.g(&x);
        let y = (0..m)
            .map(|j| (0..n).map(|i| g[(i, j)] * gh[i]).sum())
            .collect();
        Ok(Self { x, u, y })
    }

    /// `ẋ` at `(x*, u*)`: `(J − R)∇H + g u*` (zero at an equilibrium).
    pub fn drift<P: NonlinearPhs + ?Sized>(&self, plant: &P) -> Vec<f64> {
        let n = plant.n();
        let mut gh = vec![0.0; n];
        plant.grad_hamiltonian(&self.x, &mut gh);
        let (j, r, g) = (plant.j(&self.x), plant.r(&self.x), plant.g(&self.x));
        (0..n)
            .map(|i| {
                (0..n).map(|k| (j[(i, k)] - r[(i, k)]) * gh[k]).sum::<f64>()
                    + (0..plant.m()).map(|l| g[(i, l)] * self.u[l]).sum::<f64>()
            })
            .collect()
    }
}

/// Newton controls. Residuals and updates are measured per component as `|v_i| / s_i`.
#[derive(Debug, Clone, PartialEq)]
pub struct NewtonOptions {
    /// Plant state scales `s_i > 0` (typical magnitudes). `None`: `max(|x0_i|, |x*_i|)`, an
    /// error if that is 0 for some component.
    pub scales: Option<Vec<f64>>,
    /// Observer (deviation) state scales. `None`: the plant scales when `n_c = n`.
    pub observer_scales: Option<Vec<f64>>,
    /// Convergence when `max_i |F_i|/s_i ≤ tol`.
    pub tol: f64,
    /// Maximum Newton iterations per step.
    pub max_iter: usize,
}

impl Default for NewtonOptions {
    fn default() -> Self {
        Self {
            scales: None,
            observer_scales: None,
            tol: 1e-12,
            max_iter: 30,
        }
    }
}

/// Newton statistics of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NewtonStats {
    /// Steps taken.
    pub steps: usize,
    /// Total Newton iterations.
    pub iterations: usize,
    /// Largest number of iterations in one step.
    pub max_iterations: usize,
    /// Jacobian evaluations (each costs `n + n_c` residual evaluations).
    pub jacobians: usize,
}

/// A nonlinear plant + linear observer + input law, in deviation coordinates.
pub struct NonlinearClosedLoop<'a, P: NonlinearPhs + ?Sized> {
    plant: &'a P,
    observer: Observer,
    k: Mat<f64>,
    d: Mat<f64>,
    op: OperatingPoint,
    dt: f64,
    opts: NewtonOptions,
    /// Newton Jacobian from the exact Hessian (see [`NonlinearClosedLoop::exact_jacobian`]).
    exact: bool,
}

/// Scratch space of one step.
struct Ws {
    xm: Vec<f64>,
    gbar: Vec<f64>,
    xs: Vec<f64>,
    g: Vec<f64>,
    xhm: Vec<f64>,
    du: Vec<f64>,
    dy: Vec<f64>,
    um: Vec<f64>,
}

impl<'a, P: NonlinearPhs + ?Sized> NonlinearClosedLoop<'a, P> {
    /// Builds the loop. `law` gains act on the deviations; `observer` must have `m` ports.
    pub fn new(
        plant: &'a P,
        observer: Observer,
        law: &ControlLaw,
        op: OperatingPoint,
        dt: f64,
        opts: NewtonOptions,
    ) -> Result<Self> {
        let (n, m) = (plant.n(), plant.m());
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(invalid("dt", format!("{dt} is not a positive finite step")));
        }
        if observer.m() != m {
            return Err(invalid(
                "observer",
                format!("has {} ports, plant m = {m}", observer.m()),
            ));
        }
        if op.x.len() != n || op.u.len() != m || op.y.len() != m {
            return Err(invalid(
                "operating_point",
                "dimensions do not match the plant",
            ));
        }
        if !(opts.tol > 0.0) || opts.max_iter == 0 {
            return Err(invalid("newton", "tol must be > 0 and max_iter ≥ 1"));
        }
        let (k, d) = law.gains(m, observer.n())?;
        let exact = plant.constant_structure() && plant.hessian(&op.x).is_some();
        Ok(Self {
            plant,
            observer,
            k,
            d,
            op,
            dt,
            opts,
            exact,
        })
    }

    fn scales(&self, x0: &[f64]) -> Result<Vec<f64>> {
        let (n, nc) = (self.plant.n(), self.observer.n());
        let s = match &self.opts.scales {
            Some(s) => given_scales("newton.scales", s, n)?,
            None => {
                let s: Vec<f64> = (0..n)
                    .map(|i| x0[i].abs().max(self.op.x[i].abs()))
                    .collect();
                if let Some(i) = s.iter().position(|v| *v == 0.0) {
                    return Err(invalid(
                        format!("newton.scales[{i}]"),
                        "state component is 0 in both x0 and x*: give explicit scales",
                    ));
                }
                s
            }
        };
        let so = match &self.opts.observer_scales {
            Some(so) => given_scales("newton.observer_scales", so, nc)?,
            None if nc == n => s.clone(),
            None if nc == 0 => Vec::new(),
            None => {
                return Err(invalid(
                    "newton.observer_scales",
                    format!("required when n_c = {nc} ≠ n = {n}"),
                ))
            }
        };
        Ok(s.into_iter().chain(so).collect())
    }

    /// Residual of the step `(x0, xh0) → w = (x1, xh1)`; fills the midpoint quantities in `ws`.
    fn residual(&self, x0: &[f64], xh0: &[f64], w: &[f64], rm: &[f64], ws: &mut Ws, f: &mut [f64]) {
        let (n, nc, m) = (self.plant.n(), self.observer.n(), self.plant.m());
        let (x1, xh1) = w.split_at(n);
        for i in 0..n {
            ws.xm[i] = 0.5 * (x0[i] + x1[i]);
        }
        for i in 0..nc {
            ws.xhm[i] = 0.5 * (xh0[i] + xh1[i]);
        }
        avf(self.plant, x0, x1, &mut ws.gbar, &mut ws.xs, &mut ws.g);
        let (jm, rmat, gm) = (
            self.plant.j(&ws.xm),
            self.plant.r(&ws.xm),
            self.plant.g(&ws.xm),
        );
        for j in 0..m {
            let y: f64 = (0..n).map(|i| gm[(i, j)] * ws.gbar[i]).sum();
            ws.dy[j] = y - self.op.y[j];
        }
        for i in 0..m {
            let mut v = rm[i];
            for j in 0..nc {
                v -= self.k[(i, j)] * ws.xhm[j];
            }
            for j in 0..m {
                v -= self.d[(i, j)] * ws.dy[j];
            }
            ws.du[i] = v;
            ws.um[i] = self.op.u[i] + v;
        }
        let dt = self.dt;
        for i in 0..n {
            let mut v = 0.0;
            for k in 0..n {
                v += (jm[(i, k)] - rmat[(i, k)]) * ws.gbar[k];
            }
            for l in 0..m {
                v += gm[(i, l)] * ws.um[l];
            }
            f[i] = x1[i] - x0[i] - dt * v;
        }
        let ob = &self.observer;
        for i in 0..nc {
            let mut v = 0.0;
            for k in 0..nc {
                v += ob.f[(i, k)] * ws.xhm[k];
            }
            for l in 0..m {
                v += ob.g_u[(i, l)] * ws.du[l] + ob.g_y[(i, l)] * ws.dy[l];
            }
            f[n + i] = xh1[i] - xh0[i] - dt * v;
        }
    }

    /// Simulates `n_steps` from `x(0) = x0` (absolute) and `δx̂(0) = dxhat0`; records `rec` at
    /// `t_k = k·Δt`, `k ≡ 0 mod every`. The reference is sampled at the midpoints.
    pub fn simulate(
        &self,
        x0: &[f64],
        dxhat0: &[f64],
        n_steps: usize,
        reference: &Reference,
        rec: &Recording,
    ) -> Result<Trajectory> {
        self.simulate_with_stats(x0, dxhat0, n_steps, reference, rec)
            .map(|(t, _)| t)
    }

    /// Whether the Newton Jacobian is built from the model's exact Hessian (constant `J`, `R`,
    /// `g` and an analytic [`NonlinearPhs::hessian`]) rather than by finite differences.
    pub fn exact_jacobian(&self) -> bool {
        self.exact
    }

    /// As [`Self::simulate`], also returning Newton statistics.
    pub fn simulate_with_stats(
        &self,
        x0: &[f64],
        dxhat0: &[f64],
        n_steps: usize,
        reference: &Reference,
        rec: &Recording,
    ) -> Result<(Trajectory, NewtonStats)> {
        let (n, nc, m) = (self.plant.n(), self.observer.n(), self.plant.m());
        self.check_start(x0, dxhat0, reference)?;
        let probes = resolve(rec, n, nc, m, self.observer.energy.is_some(), &|i| i)?;
        let need_balance = probes.iter().any(|p| matches!(p, Resolved::Balance));
        let mut solver = StepSolver::new(self.scales(x0)?, n, nc, m);
        let mut z: Vec<f64> = x0.iter().chain(dxhat0).copied().collect();
        let mut zprev = z.clone();
        let mut traj = Trajectory::with_names(
            rec.probes.iter().map(|p| p.name.clone()),
            n_steps / rec.every + 1,
        );
        let mut recorder = Recorder::new(n, m);
        let mut trackers = Trackers::new(rec, &probes)?;
        recorder.observe(
            self,
            reference,
            &probes,
            0,
            &z,
            0.0,
            Some(&mut traj),
            &mut trackers,
        );
        for k in 0..n_steps {
            let tk = k as f64 * self.dt;
            reference.eval(tk + 0.5 * self.dt, &mut solver.rm);
            // Predictor: linear extrapolation.
            for i in 0..n + nc {
                solver.w[i] = if k == 0 { z[i] } else { 2.0 * z[i] - zprev[i] };
            }
            self.solve_step(&mut solver, &z, k)?;
            zprev.copy_from_slice(&z);
            z.copy_from_slice(&solver.w);
            if let Err(e) = self.plant.check_state(&z[..n]) {
                return Err(SimError::InvalidState {
                    step: k,
                    time: tk,
                    detail: e.to_string(),
                });
            }
            if (k + 1) % rec.every == 0 {
                let bal = if need_balance {
                    self.power_balance(&solver.ws, &zprev[..n], &z[..n])
                } else {
                    0.0
                };
                recorder.observe(
                    self,
                    reference,
                    &probes,
                    k + 1,
                    &z,
                    bal,
                    Some(&mut traj),
                    &mut trackers,
                );
            } else if !trackers.is_empty() {
                recorder.observe(
                    self,
                    reference,
                    &probes,
                    k + 1,
                    &z,
                    0.0,
                    None,
                    &mut trackers,
                );
            }
        }
        traj.metrics = trackers.finish()?;
        solver.stats.steps = n_steps;
        Ok((traj, solver.stats))
    }

    /// Lengths, finiteness and the domain of the initial state; the reference's width.
    fn check_start(&self, x0: &[f64], dxhat0: &[f64], reference: &Reference) -> Result<()> {
        let (n, nc) = (self.plant.n(), self.observer.n());
        if x0.len() != n || x0.iter().any(|v| !v.is_finite()) {
            return Err(invalid(
                "x0",
                format!("needs {n} finite entries, got {}", x0.len()),
            ));
        }
        if dxhat0.len() != nc || dxhat0.iter().any(|v| !v.is_finite()) {
            return Err(invalid(
                "xhat0",
                format!("needs {nc} finite entries, got {}", dxhat0.len()),
            ));
        }
        self.plant.check_state(x0)?;
        reference.check(self.plant.m())
    }

    /// Newton's method on the step's residual, from the predictor in `s.w`, with a Jacobian
    /// reused across steps while it contracts well (a stale one that contracts poorly, by less
    /// than 4× per iteration, is refreshed at the current iterate).
    fn solve_step(&self, s: &mut StepSolver, z: &[f64], k: usize) -> Result<()> {
        let n = self.plant.n();
        let nn = s.w.len();
        let (x0k, xh0k) = z.split_at(n);
        let tk = k as f64 * self.dt;
        self.residual(x0k, xh0k, &s.w, &s.rm, &mut s.ws, &mut s.f);
        let mut res = s.norm(&s.f);
        let mut it = 0;
        let mut refreshed_here = false;
        let failed = |res: f64, it: usize| SimError::NewtonFailed {
            step: k,
            time: tk,
            residual: res,
            tol: self.opts.tol,
            iterations: it,
        };
        while !(res <= self.opts.tol) {
            if it >= self.opts.max_iter || !res.is_finite() {
                return Err(failed(res, it));
            }
            if !s.have_jac {
                self.jacobian(s, x0k, xh0k);
                if s.jac.factor().is_err() {
                    return Err(failed(res, it));
                }
                s.have_jac = true;
                refreshed_here = true;
                s.stats.jacobians += 1;
            }
            // δ̃ = −J̃⁻¹ F̃.
            let mut d: Vec<f64> = (0..nn).map(|i| -s.f[i] / s.scale[i]).collect();
            s.jac.solve(&mut d);
            for i in 0..nn {
                s.w[i] += d[i] * s.scale[i];
            }
            self.residual(x0k, xh0k, &s.w, &s.rm, &mut s.ws, &mut s.f);
            let new = s.norm(&s.f);
            it += 1;
            if !refreshed_here && !(new <= 0.25 * res) {
                s.have_jac = false;
            }
            res = new;
        }
        s.stats.iterations += it;
        s.stats.max_iterations = s.stats.max_iterations.max(it);
        Ok(())
    }

    /// The scaled Newton Jacobian `J̃_ij = ∂F_i/∂w_j · s_j / s_i` at `s.w`, exact
    /// ([`Self::exact_jacobian_into`]) or by forward differences.
    fn jacobian(&self, s: &mut StepSolver, x0k: &[f64], xh0k: &[f64]) {
        let nn = s.w.len();
        if self.exact {
            self.exact_jacobian_into(s, x0k);
        } else {
            let mut wp = s.w.clone();
            for j in 0..nn {
                let hstep = 1e-7 * s.scale[j].max(s.w[j].abs());
                wp[j] = s.w[j] + hstep;
                self.residual(x0k, xh0k, &wp, &s.rm, &mut s.ws, &mut s.f2);
                wp[j] = s.w[j];
                for i in 0..nn {
                    s.jac.a[i + j * nn] = (s.f2[i] - s.f[i]) / hstep * s.scale[j] / s.scale[i];
                }
            }
        }
    }

    /// The exact Jacobian of the step's residual for constant `J`, `R`, `g`:
    ///
    /// ```text
    /// ∂∇̄H/∂x₁ = H̄ = Σ_q w_q t_q ∇²H(x₀ + t_q(x₁ − x₀)),   ∂δy/∂x₁ = gᵀH̄,
    /// ∂δu/∂x₁ = −D gᵀH̄,   ∂δu/∂δx̂₁ = −½K,
    /// plant rows:    ∂/∂x₁ = I − Δt((J − R)H̄ + g ∂δu/∂x₁),   ∂/∂δx̂₁ = −Δt g ∂δu/∂δx̂₁,
    /// observer rows: ∂/∂x₁ = −Δt(G_u ∂δu/∂x₁ + G_y ∂δy/∂x₁),
    ///                ∂/∂δx̂₁ = I − Δt(½F + G_u ∂δu/∂δx̂₁).
    /// ```
    fn exact_jacobian_into(&self, s: &mut StepSolver, x0k: &[f64]) {
        let (n, nc) = (self.plant.n(), self.observer.n());
        let nn = n + nc;
        let x1 = &s.w[..n];
        let mut hbar = Mat::<f64>::zeros(n, n);
        let mut xs = vec![0.0; n];
        for (&t, &wq) in GL_T.iter().zip(&GL_W) {
            for i in 0..n {
                xs[i] = x0k[i] + t * (x1[i] - x0k[i]);
            }
            let h = self.plant.hessian(&xs).unwrap_or_else(|| Mat::zeros(n, n));
            hbar += h * faer::Scale(wq * t);
        }
        let xm = &s.ws.xm;
        let jr = &self.plant.j(xm) - &self.plant.r(xm);
        let g = self.plant.g(xm);
        let ob = &self.observer;
        let dt = self.dt;
        let dy_x = matmul(g.transpose(), hbar.as_ref());
        let du_x = -matmul(self.d.as_ref(), dy_x.as_ref());
        let du_xh = &self.k * faer::Scale(-0.5);
        let plant_x = Mat::<f64>::identity(n, n)
            - (matmul(jr.as_ref(), hbar.as_ref()) + matmul(g.as_ref(), du_x.as_ref()))
                * faer::Scale(dt);
        let plant_xh = matmul(g.as_ref(), du_xh.as_ref()) * faer::Scale(-dt);
        let obs_x = (matmul(ob.g_u.as_ref(), du_x.as_ref())
            + matmul(ob.g_y.as_ref(), dy_x.as_ref()))
            * faer::Scale(-dt);
        let obs_xh = Mat::<f64>::identity(nc, nc)
            - (&ob.f * faer::Scale(0.5) + matmul(ob.g_u.as_ref(), du_xh.as_ref()))
                * faer::Scale(dt);
        for j in 0..nn {
            for i in 0..nn {
                let v = match (i < n, j < n) {
                    (true, true) => plant_x[(i, j)],
                    (true, false) => plant_xh[(i, j - n)],
                    (false, true) => obs_x[(i - n, j)],
                    (false, false) => obs_xh[(i - n, j - n)],
                };
                s.jac.a[i + j * nn] = v * s.scale[j] / s.scale[i];
            }
        }
    }

    /// `H(x₁) − H(x₀) − Δt(u_{½}ᵀy_{½} − ∇̄HᵀR∇̄H)` of the step just taken (`ws` holds its
    /// midpoint quantities).
    fn power_balance(&self, ws: &Ws, x0: &[f64], x1: &[f64]) -> f64 {
        let (n, m) = (self.plant.n(), self.plant.m());
        let rmat = self.plant.r(&ws.xm);
        let mut diss = 0.0;
        for i in 0..n {
            for j in 0..n {
                diss += ws.gbar[i] * rmat[(i, j)] * ws.gbar[j];
            }
        }
        let gm = self.plant.g(&ws.xm);
        let mut sup = 0.0;
        for j in 0..m {
            let yj: f64 = (0..n).map(|i| gm[(i, j)] * ws.gbar[i]).sum();
            sup += ws.um[j] * yj;
        }
        self.plant.hamiltonian(x1) - self.plant.hamiltonian(x0) - self.dt * (sup - diss)
    }
}

/// The state of the Newton iteration carried from step to step.
struct StepSolver {
    ws: Ws,
    /// Scales of `(x, δx̂)`.
    scale: Vec<f64>,
    /// The iterate `(x₁, δx̂₁)`.
    w: Vec<f64>,
    f: Vec<f64>,
    f2: Vec<f64>,
    /// The reference at the step's midpoint.
    rm: Vec<f64>,
    jac: DenseLu,
    have_jac: bool,
    stats: NewtonStats,
}

impl StepSolver {
    fn new(scale: Vec<f64>, n: usize, nc: usize, m: usize) -> Self {
        let nn = n + nc;
        StepSolver {
            ws: Ws {
                xm: vec![0.0; n],
                gbar: vec![0.0; n],
                xs: vec![0.0; n],
                g: vec![0.0; n],
                xhm: vec![0.0; nc],
                du: vec![0.0; m],
                dy: vec![0.0; m],
                um: vec![0.0; m],
            },
            scale,
            w: vec![0.0; nn],
            f: vec![0.0; nn],
            f2: vec![0.0; nn],
            rm: vec![0.0; m],
            jac: DenseLu::new(nn),
            have_jac: false,
            stats: NewtonStats::default(),
        }
    }

    /// `max_i |v_i|/s_i`, NaN-propagating: a residual with NaN must never count as converged.
    fn norm(&self, v: &[f64]) -> f64 {
        phs_core::dense::scaled_max_abs(v, Some(&self.scale))
    }
}

/// Buffers of the recorded quantities at a node.
struct Recorder {
    r: Vec<f64>,
    u: Vec<f64>,
    y: Vec<f64>,
    gh: Vec<f64>,
}

impl Recorder {
    fn new(n: usize, m: usize) -> Self {
        Recorder {
            r: vec![0.0; m],
            u: vec![0.0; m],
            y: vec![0.0; m],
            gh: vec![0.0; n],
        }
    }

    /// Evaluates node `k` (state `z = (x, δx̂)`): `y = gᵀ∇H(x)`,
    /// `u = u* + r − Kδx̂ − D(y − y*)`; records it into `traj` when given and feeds the
    /// trackers (what neither reads is not computed).
    #[allow(clippy::too_many_arguments)]
    fn observe<P: NonlinearPhs + ?Sized>(
        &mut self,
        lp: &NonlinearClosedLoop<'_, P>,
        reference: &Reference,
        probes: &[Resolved],
        k: usize,
        z: &[f64],
        bal: f64,
        traj: Option<&mut Trajectory>,
        trackers: &mut Trackers,
    ) {
        let (n, nc, m) = (lp.plant.n(), lp.observer.n(), lp.plant.m());
        let t = k as f64 * lp.dt;
        let full = traj.is_some();
        let (x, xh) = z.split_at(n);
        if full || trackers.needs_io {
            reference.eval(t, &mut self.r);
            lp.plant.grad_hamiltonian(x, &mut self.gh);
            let g = lp.plant.g(x);
            for j in 0..m {
                self.y[j] = (0..n).map(|i| g[(i, j)] * self.gh[i]).sum();
            }
            for i in 0..m {
                let mut v = lp.op.u[i] + self.r[i];
                for j in 0..nc {
                    v -= lp.k[(i, j)] * xh[j];
                }
                for j in 0..m {
                    v -= lp.d[(i, j)] * (self.y[j] - lp.op.y[j]);
                }
                self.u[i] = v;
            }
        }
        let energy = full || trackers.needs_energy;
        let nd = Node {
            x,
            xh,
            u: &self.u,
            y: &self.y,
            r: &self.r,
            h: if energy {
                lp.plant.hamiltonian(x)
            } else {
                f64::NAN
            },
            hc: if energy {
                lp.observer.energy_of(xh).unwrap_or(f64::NAN)
            } else {
                f64::NAN
            },
            balance: bal,
        };
        if let Some(traj) = traj {
            traj.push(t, probes, &nd);
        }
        trackers.push(t, probes, &nd);
    }
}

/// Newton scales given in the options: `len` positive finite entries, else an error naming
/// `name`.
fn given_scales(name: &str, s: &[f64], len: usize) -> Result<Vec<f64>> {
    if s.len() != len || s.iter().any(|v| !(*v > 0.0 && v.is_finite())) {
        return Err(invalid(name, format!("needs {len} positive entries")));
    }
    Ok(s.to_vec())
}

/// Small dense LU with partial pivoting (column-major, allocation-free solves).
struct DenseLu {
    n: usize,
    a: Vec<f64>,
    piv: Vec<usize>,
}

impl DenseLu {
    fn new(n: usize) -> Self {
        Self {
            n,
            a: vec![0.0; n * n],
            piv: vec![0; n],
        }
    }
    fn factor(&mut self) -> std::result::Result<(), ()> {
        let n = self.n;
        let a = &mut self.a;
        for k in 0..n {
            let mut p = k;
            for i in k + 1..n {
                if a[i + k * n].abs() > a[p + k * n].abs() {
                    p = i;
                }
            }
            self.piv[k] = p;
            if !(a[p + k * n].abs() > 0.0) || !a[p + k * n].is_finite() {
                return Err(());
            }
            if p != k {
                for j in 0..n {
                    a.swap(k + j * n, p + j * n);
                }
            }
            let d = a[k + k * n];
            for i in k + 1..n {
                a[i + k * n] /= d;
            }
            for j in k + 1..n {
                let akj = a[k + j * n];
                for i in k + 1..n {
                    a[i + j * n] -= a[i + k * n] * akj;
                }
            }
        }
        Ok(())
    }
    fn solve(&self, b: &mut [f64]) {
        let n = self.n;
        let a = &self.a;
        // `factor` swaps whole rows (LAPACK storage: the multipliers of earlier columns move
        // with later pivots), so every interchange is applied to `b` before the forward
        // substitution. Interleaving them (LINPACK order) is only right when the earlier
        // multipliers are left in place.
        for k in 0..n {
            b.swap(k, self.piv[k]);
        }
        for k in 0..n {
            for i in k + 1..n {
                b[i] -= a[i + k * n] * b[k];
            }
        }
        for k in (0..n).rev() {
            b[k] /= a[k + k * n];
            for i in 0..k {
                b[i] -= a[i + k * n] * b[k];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::DenseLu;

    /// `A x = b` with interchanges in every column (entries below the diagonal dominate, as in
    /// the MEMS Jacobian whose observer rows carry `Δt·L·∂y/∂x ≈ 200`): the solve must apply the
    /// row interchanges of later columns to the earlier multipliers' rows.
    #[test]
    fn dense_lu_solves_systems_that_pivot_in_every_column() {
        let n = 7;
        let mut lu = DenseLu::new(n);
        let mut a = vec![0.0; n * n];
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        for (idx, v) in a.iter_mut().enumerate() {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let (i, j) = (idx % n, idx / n);
            let u = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            *v = if i > j { 100.0 * (i - j) as f64 * u } else { u };
        }
        lu.a.copy_from_slice(&a);
        lu.factor().expect("nonsingular");
        assert!(
            lu.piv.iter().enumerate().filter(|(k, &p)| p != *k).count() >= 3,
            "the test matrix must pivot"
        );
        let x: Vec<f64> = (0..n).map(|i| 1.0 + i as f64).collect();
        let mut b: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| a[i + j * n] * x[j]).sum())
            .collect();
        lu.solve(&mut b);
        for (xi, bi) in x.iter().zip(&b) {
            assert!((xi - bi).abs() <= 1e-10 * xi.abs(), "{xi} vs {bi}");
        }
    }
}
