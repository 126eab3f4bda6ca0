//! The sampled-data closed loop: a continuous plant integrated between samples, a discrete
//! controller ([`phs_core::discrete::DiscreteController`]) updated at `t_k = k h`, its output
//! held (zero-order hold) on the plant input.
//!
//! At `t_k` the plant output `y_k = y(t_k)` is sampled, the controller gives
//! `u_k = −(C_h x_{c,k} + D_h y_k)` and updates its state; `u_k` is applied on `[t_k, t_{k+1})`
//! (or, with a one-sample computation delay, on `[t_{k+1}, t_{k+2})`, `u = 0` on the first
//! interval). Between samples the plant runs the implicit midpoint rule of
//! [`crate::LinearClosedLoop`] with `h / Δt` steps of `Δt`.
//!
//! For a linear plant `ẋ = A x + B u`, `y = C x`, the loop over one period is the linear map
//! ([`one_period_map`], with `(Φ, Γ)` the exact zero-order-hold pair of the plant over `h`)
//!
//! ```text
//! ⎡x_{k+1}  ⎤   ⎡Φ − Γ D_h C   −Γ C_h⎤ ⎡x_k  ⎤
//! ⎣x_{c,k+1}⎦ = ⎣B_h C          A_h   ⎦ ⎣x_c,k⎦,
//! ```
//!
//! (with the delay the held input `u_{k−1}` is one more state), and the loop is stable iff its
//! spectral radius is below 1.

use faer::{Mat, MatRef};
use phs_core::dense::{check_rows, check_square, matmul};
use phs_core::discrete::{spectral_radius, DiscreteController};
use phs_core::expm::zoh_pair;

use crate::control::{ControlLaw, Observer};
use crate::error::{invalid, Result, SimError};
use crate::linear::LinearClosedLoop;
use crate::plant::SparseLinearPlant;
use crate::record::Trajectory;

/// A linear plant sampled by a discrete controller.
#[derive(Debug, Clone)]
pub struct SampledLoop {
    plant: SparseLinearPlant,
    open: LinearClosedLoop,
    ctrl: DiscreteController,
    substeps: usize,
    delay: bool,
}

/// Plant steps of `dt` in one sample time `h` (a whole number, within 1e−6).
pub fn substeps(h: f64, dt: f64) -> Result<usize> {
    if !(h > 0.0 && h.is_finite() && dt > 0.0 && dt.is_finite()) {
        return Err(invalid(
            "sample time / step",
            format!("h = {h:e}, dt = {dt:e} must be positive and finite"),
        ));
    }
    let k = (h / dt).round();
    if k < 1.0 || ((h / dt) - k).abs() > 1e-6 * k {
        return Err(invalid(
            "sample time",
            format!("h = {h:e} s is not a whole multiple of the plant step dt = {dt:e} s"),
        ));
    }
    Ok(k as usize)
}

impl SampledLoop {
    /// The loop of `plant` and `ctrl`, the plant integrated with step `dt` (`h/dt` whole), with
    /// or without a one-sample computation delay.
    pub fn new(
        plant: &SparseLinearPlant,
        ctrl: DiscreteController,
        dt: f64,
        delay: bool,
    ) -> Result<Self> {
        if ctrl.m() != plant.m() {
            return Err(invalid(
                "discrete controller",
                format!("has {} ports, the plant has m = {}", ctrl.m(), plant.m()),
            ));
        }
        let substeps = substeps(ctrl.h, dt)?;
        let open =
            LinearClosedLoop::new(plant, Observer::none(plant.m()), &ControlLaw::OpenLoop, dt)?;
        Ok(Self {
            plant: plant.clone(),
            open,
            ctrl,
            substeps,
            delay,
        })
    }

    /// Plant steps per sample.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// Simulates `n_samples` periods from `x(0) = x0`, `x_c(0) = xc0`, recording at every
    /// sample `t_k`: the plant energy `H`, the controller energy `Hc` (of `qc`), `u_i`, `y_i`,
    /// and each named output row `(name, row)` of the plant.
    pub fn simulate(
        &self,
        x0: &[f64],
        xc0: &[f64],
        qc: MatRef<'_, f64>,
        n_samples: usize,
        outputs: &[(String, Vec<f64>)],
    ) -> Result<Trajectory> {
        let (n, nc, m) = (self.plant.n(), self.ctrl.n(), self.ctrl.m());
        if x0.len() != n || xc0.len() != nc || qc.nrows() != nc || qc.ncols() != nc {
            return Err(invalid(
                "x0/xc0/Qc",
                format!("need {n} and {nc} entries and an {nc}×{nc} Qc"),
            ));
        }
        if let Some((name, _)) = outputs.iter().find(|(_, r)| r.len() != n) {
            return Err(invalid(name, format!("output row needs {n} entries")));
        }
        let mut names = vec!["H".to_string(), "Hc".to_string()];
        names.extend((0..m).map(|i| format!("u_{i}")));
        names.extend((0..m).map(|i| format!("y_{i}")));
        names.extend(outputs.iter().map(|(nm, _)| nm.clone()));
        let mut traj = Trajectory {
            t: Vec::with_capacity(n_samples + 1),
            signals: names
                .into_iter()
                .map(|nm| (nm, Vec::with_capacity(n_samples + 1)))
                .collect(),
            metrics: Vec::new(),
        };
        let (mut x, mut xc) = (x0.to_vec(), xc0.to_vec());
        let (mut y, mut u, mut held) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
        let mut none: Vec<f64> = Vec::new();
        for k in 0..=n_samples {
            self.plant.output(&x, &mut y);
            let hc: f64 = (0..nc)
                .map(|i| (0..nc).map(|j| xc[i] * qc[(i, j)] * xc[j]).sum::<f64>())
                .sum::<f64>()
                * 0.5;
            self.ctrl.step(&mut xc, &y, &mut u);
            let applied = if self.delay { held.clone() } else { u.clone() };
            held.copy_from_slice(&u);
            let mut row = vec![self.plant.hamiltonian(&x), hc];
            row.extend(&applied);
            row.extend(&y);
            row.extend(
                outputs
                    .iter()
                    .map(|(_, r)| r.iter().zip(&x).map(|(a, b)| a * b).sum::<f64>()),
            );
            traj.t.push(k as f64 * self.ctrl.h);
            for ((_, s), v) in traj.signals.iter_mut().zip(row) {
                s.push(v);
            }
            if k == n_samples {
                break;
            }
            self.open
                .advance_held(&mut x, &mut none, &applied, self.substeps)?;
            if !x.iter().all(|v| v.is_finite()) {
                return Err(SimError::InvalidState {
                    step: k,
                    time: k as f64 * self.ctrl.h,
                    detail: "non-finite plant state in the sampled-data loop".into(),
                });
            }
        }
        Ok(traj)
    }
}

/// The one-period map of the sampled-data loop of a linear plant `(A, B, C)` (dense) and `ctrl`
/// (module documentation); with `delay`, the state is `(x, x_c, u_held)`.
pub fn one_period_map(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
    ctrl: &DiscreteController,
    delay: bool,
) -> Result<Mat<f64>> {
    let n = check_square("A", a)?;
    let m = check_rows("B", b, n)?;
    if c.nrows() != m || c.ncols() != n || ctrl.m() != m {
        return Err(invalid(
            "C / controller",
            format!("C must be {m}×{n} and the controller have {m} ports"),
        ));
    }
    let nc = ctrl.n();
    let (phi, gamma) = zoh_pair(a, b, ctrl.h)?;
    let dcm = matmul(ctrl.d.as_ref(), c); // D_h C (m×n)
    let gdc = matmul(gamma.as_ref(), dcm.as_ref());
    let gch = matmul(gamma.as_ref(), ctrl.c.as_ref());
    let bhc = matmul(ctrl.b.as_ref(), c);
    if !delay {
        return Ok(Mat::from_fn(n + nc, n + nc, |i, j| match (i < n, j < n) {
            (true, true) => phi[(i, j)] - gdc[(i, j)],
            (true, false) => -gch[(i, j - n)],
            (false, true) => bhc[(i - n, j)],
            (false, false) => ctrl.a[(i - n, j - n)],
        }));
    }
    // x_{k+1} = Φx_k + Γu_held, x_c+ = A_h x_c + B_h C x, u_held+ = −(C_h x_c + D_h C x).
    let s = n + nc + m;
    Ok(Mat::from_fn(s, s, |i, j| {
        if i < n {
            if j < n {
                phi[(i, j)]
            } else if j < n + nc {
                0.0
            } else {
                gamma[(i, j - n - nc)]
            }
        } else if i < n + nc {
            let r = i - n;
            if j < n {
                bhc[(r, j)]
            } else if j < n + nc {
                ctrl.a[(r, j - n)]
            } else {
                0.0
            }
        } else {
            let r = i - n - nc;
            if j < n {
                -dcm[(r, j)]
            } else if j < n + nc {
                -ctrl.c[(r, j - n)]
            } else {
                0.0
            }
        }
    }))
}

/// `ρ` of [`one_period_map`]: below 1 iff the sampled-data loop is exponentially stable.
pub fn one_period_spectral_radius(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
    ctrl: &DiscreteController,
    delay: bool,
) -> Result<f64> {
    let map = one_period_map(a, b, c, ctrl, delay)?;
    Ok(spectral_radius("one-period map", map.as_ref())?)
}
