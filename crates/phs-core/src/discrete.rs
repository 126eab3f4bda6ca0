//! The PH controller of eq. (11) in discrete time, for a sample time `h`, and its certificate.
//!
//! The continuous controller is the passive map `u_c ↦ y_c`
//!
//! ```text
//! x̂̇ = A_c x̂ + B_c u_c,   y_c = K x̂ + D_c u_c,   A_c = (J_c − R_c)Q_c,  K = B_cᵀQ_c,
//! ```
//!
//! interconnected with the plant by `u_c = y`, `u = −y_c` (eq. (10) with `r = 0`; it is the
//! closed loop `u = −K x̂ − D_c y` of `phs_sim::ControlLaw::Obsf`). Each realisation here is a
//! causal state space on the sampled plant output `y_k = y(kh)`:
//!
//! ```text
//! x_{k+1} = A_h x_k + B_h y_k,   y_{c,k} = C_h x_k + D_h y_k,   u(t) = −y_{c,k} on [kh, (k+1)h).
//! ```
//!
//! * **midpoint** (implicit midpoint, Gauss–Legendre order 2) with the input held over the
//!   step, `ū = y_k`: `x_{k+1} = x_k + h A_c x̄ + h B_c ū`, `x̄ = (x_k + x_{k+1})/2`, and the
//!   output taken at the midpoint, `ȳ = K x̄ + D_c ū`. With `M = I − (h/2)A_c`:
//!   `A_h = 2M⁻¹ − I` (the Cayley transform of `hA_c/2`), `B_h = hM⁻¹B_c`, `C_h = K M⁻¹`,
//!   `D_h = D_c + (h/2) K M⁻¹ B_c`. Its exact discrete energy balance, with `ē = Q_c x̄`:
//!
//!   ```text
//!   H_c(x_{k+1}) − H_c(x_k) = −h ēᵀR_c ē + h ūᵀ(ȳ − D_c ū) = −h ēᵀR_c ē − h ūᵀD_c ū + h ūᵀȳ.
//!   ```
//!
//!   The pairing that makes it exact is (held input `y_k`, midpoint output `ȳ`): the output the
//!   controller sends to the plant over the interval is the midpoint one.
//! * **tustin**: the bilinear transform in SciPy's `cont2discrete(method="bilinear")` form,
//!   computed by its own formulas (`(I − αhA)⁻¹` solves, `α = ½`). It is the same map as the
//!   midpoint realisation (a known identity, tested to rounding): the two differ by rounding only.
//! * **zoh**: the exact discretization of the controller with its input held,
//!   `A_h = e^{A_c h}`, `B_h = ∫₀ʰ e^{A_c s} ds B_c` ([`crate::expm::zoh_pair`]), `C_h = K`,
//!   `D_h = D_c`. A zero-order-hold discretization of a passive system is in general *not*
//!   passive; its certificate says whether this one is.
//!
//! The certificate ([`DiscreteCertificate`]): the energy balance above on a pseudo-random input
//! sequence, `D_h + D_hᵀ ⪰ 0`, the discrete dissipation inequality with storage `H_c`,
//!
//! ```text
//! Π = ⎡A_hᵀQ_cA_h − Q_c     A_hᵀQ_cB_h − hC_hᵀ    ⎤ ⪯ 0,
//!     ⎣B_hᵀQ_cA_h − hC_h    B_hᵀQ_cB_h − h(D_h + D_hᵀ)⎦
//! ```
//!
//! (`H_c(x_{k+1}) − H_c(x_k) ≤ h y_kᵀy_{c,k}` for every `x_k`, `y_k`), its closed form for the
//! midpoint map, `Π = −2h(GᵀR_cG + blkdiag(0, D_c))` with `G = [Q_cM⁻¹, (h/2)Q_cM⁻¹B_c]`
//! (`ē = G(x_k, y_k)`), and the eigenvalues of `A_h` inside the unit disc with the margin
//! `1 − ρ(A_h)`. The balance and dissipation checks hold "to rounding": to a relative
//! tolerance `max(1e−10, 10 ε κ₂(M))` that grows with the condition number of the solves.

// Index loops mirror the matrix formulas they implement (and the generated C code's order).
#![allow(clippy::needless_range_loop)]

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

use crate::controller::PhController;
use crate::dense::{eigenvalues, inverse, matmul, matmul3, max_abs, solve, sym_eig_range};
use crate::error::{PhsError, Result};

/// Relative tolerance of the energy balance and of the dissipation inequality for a
/// well-conditioned `M = I − (h/2)A_c`; the tolerance used is
/// `max(BALANCE_RTOL, ROUNDING_FACTOR · ε · κ₂(M))` (rounding of the solves with `M` grows with
/// its condition number: the MEMS controllers at `h ≥ 5 µs` have `κ₂(M)` of order 1e6).
pub const BALANCE_RTOL: f64 = 1e-10;

/// The factor of `ε · κ₂(M)` in the tolerance of the certificate (see [`BALANCE_RTOL`]).
pub const ROUNDING_FACTOR: f64 = 10.0;

/// Number of steps of the pseudo-random input sequence of the energy-balance check.
pub const BALANCE_STEPS: usize = 200;

/// The discretization of the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Implicit midpoint (energy-balanced).
    Midpoint,
    /// Zero-order hold (matrix exponential).
    Zoh,
    /// Bilinear (Tustin) transform.
    Tustin,
}

impl Method {
    /// Every method, in the order of reports.
    pub const ALL: [Method; 3] = [Method::Midpoint, Method::Tustin, Method::Zoh];

    /// `"midpoint"`, `"zoh"`, `"tustin"`.
    pub fn name(self) -> &'static str {
        match self {
            Method::Midpoint => "midpoint",
            Method::Zoh => "zoh",
            Method::Tustin => "tustin",
        }
    }

    /// Whether the method is passive by construction (so that its certificate must pass the
    /// passivity checks, not only report them).
    pub fn passive_by_construction(self) -> bool {
        !matches!(self, Method::Zoh)
    }
}

impl std::str::FromStr for Method {
    type Err = PhsError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "midpoint" => Ok(Method::Midpoint),
            "zoh" => Ok(Method::Zoh),
            "tustin" => Ok(Method::Tustin),
            other => Err(PhsError::Invalid {
                name: "discretization method".into(),
                reason: format!("`{other}` is not one of midpoint, zoh, tustin"),
            }),
        }
    }
}

/// A discrete controller `x_{k+1} = A x_k + B y_k`, `y_{c,k} = C x_k + D y_k`, plant input
/// `u_k = −y_{c,k}` held over `[kh, (k+1)h)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DiscreteController {
    /// The discretization.
    pub method: Method,
    /// Sample time `h` \[s\].
    pub h: f64,
    /// `A_h` (n_c×n_c).
    #[serde(rename = "A", with = "crate::serde_mat")]
    pub a: Mat<f64>,
    /// `B_h` (n_c×m).
    #[serde(rename = "B", with = "crate::serde_mat")]
    pub b: Mat<f64>,
    /// `C_h` (m×n_c).
    #[serde(rename = "C", with = "crate::serde_mat")]
    pub c: Mat<f64>,
    /// `D_h` (m×m).
    #[serde(rename = "D", with = "crate::serde_mat")]
    pub d: Mat<f64>,
}

impl DiscreteController {
    /// State dimension `n_c`.
    pub fn n(&self) -> usize {
        self.a.nrows()
    }
    /// Port dimension `m`.
    pub fn m(&self) -> usize {
        self.d.nrows()
    }

    /// One sample: `u = −(C x + D y)` from the current state, then `x ← A x + B y`.
    /// Slices of lengths `n_c`, `m`, `m` (checked by the caller; panics otherwise).
    pub fn step(&self, x: &mut [f64], y: &[f64], u: &mut [f64]) {
        let (n, m) = (self.n(), self.m());
        assert!(x.len() == n && y.len() == m && u.len() == m);
        for (i, ui) in u.iter_mut().enumerate() {
            let mut s = 0.0;
            for j in 0..n {
                s += self.c[(i, j)] * x[j];
            }
            for j in 0..m {
                s += self.d[(i, j)] * y[j];
            }
            *ui = -s;
        }
        let next: Vec<f64> = (0..n)
            .map(|i| {
                let mut s = 0.0;
                for j in 0..n {
                    s += self.a[(i, j)] * x[j];
                }
                for j in 0..m {
                    s += self.b[(i, j)] * y[j];
                }
                s
            })
            .collect();
        x.copy_from_slice(&next);
    }
}

fn check_h(h: f64) -> Result<()> {
    if h > 0.0 && h.is_finite() {
        Ok(())
    } else {
        Err(PhsError::Invalid {
            name: "sample time h".into(),
            reason: format!("{h:e} is not a positive finite number of seconds"),
        })
    }
}

/// `M = I − (h/2) A_c`.
fn midpoint_matrix(ctrl: &PhController, h: f64) -> Mat<f64> {
    let a = ctrl.a();
    let n = ctrl.n();
    Mat::from_fn(n, n, |i, j| {
        let id = if i == j { 1.0 } else { 0.0 };
        id - 0.5 * h * a[(i, j)]
    })
}

/// The realisation of `ctrl` for sample time `h` by `method` (see the module documentation);
/// not yet certified ([`certify`]).
pub fn discretize(ctrl: &PhController, h: f64, method: Method) -> Result<DiscreteController> {
    check_h(h)?;
    let (n, m) = (ctrl.n(), ctrl.m());
    let k = ctrl.k();
    let (a, b, c, d) = match method {
        Method::Midpoint => {
            let minv = inverse("I − (h/2)(Jc − Rc)Qc", midpoint_matrix(ctrl, h).as_ref())?;
            let a = Mat::from_fn(n, n, |i, j| {
                2.0 * minv[(i, j)] - if i == j { 1.0 } else { 0.0 }
            });
            let mb = matmul(minv.as_ref(), ctrl.bc());
            let b = Mat::from_fn(n, m, |i, j| h * mb[(i, j)]);
            let c = matmul(k.as_ref(), minv.as_ref());
            let kmb = matmul(k.as_ref(), mb.as_ref());
            let d = Mat::from_fn(m, m, |i, j| ctrl.dc()[(i, j)] + 0.5 * h * kmb[(i, j)]);
            (a, b, c, d)
        }
        Method::Tustin => {
            // scipy.signal.cont2discrete(method="bilinear"), alpha = 1/2.
            let ima = midpoint_matrix(ctrl, h);
            let ac = ctrl.a();
            let ipa = Mat::from_fn(n, n, |i, j| {
                (if i == j { 1.0 } else { 0.0 }) + 0.5 * h * ac[(i, j)]
            });
            let name = "I − (h/2)(Jc − Rc)Qc";
            let a = solve(name, ima.as_ref(), ipa.as_ref())?;
            let hb = Mat::from_fn(n, m, |i, j| h * ctrl.bc()[(i, j)]);
            let b = solve(name, ima.as_ref(), hb.as_ref())?;
            let ct = solve(name, ima.transpose(), k.transpose())?;
            let c = ct.transpose().to_owned();
            let cb = matmul(k.as_ref(), b.as_ref());
            let d = Mat::from_fn(m, m, |i, j| ctrl.dc()[(i, j)] + 0.5 * cb[(i, j)]);
            (a, b, c, d)
        }
        Method::Zoh => {
            let (a, b) = crate::expm::zoh_pair(ctrl.a().as_ref(), ctrl.bc(), h)?;
            (a, b, k, ctrl.dc().to_owned())
        }
    };
    Ok(DiscreteController {
        method,
        h,
        a,
        b,
        c,
        d,
    })
}

/// The discrete certificate of a realisation (module documentation); `pass` and `failures` as
/// in the continuous certificates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DiscreteCertificate {
    /// The discretization.
    pub method: Method,
    /// Sample time \[s\].
    pub h: f64,
    /// `ρ(A_h)`.
    pub spectral_radius: f64,
    /// `1 − ρ(A_h)` (positive: every eigenvalue inside the unit disc).
    pub unit_disc_margin: f64,
    /// `λ_min(D_h + D_hᵀ)`.
    pub feedthrough_sym_min_eig: f64,
    /// `λ_max(Π)` of the dissipation inequality, relative to its scale (≤ 0 up to rounding:
    /// passive with storage `H_c`).
    pub dissipation_max_eig: f64,
    /// `λ_min(Π)` relative to the same scale (how strictly the map dissipates).
    pub dissipation_min_eig: f64,
    /// The scale of `Π`: `max(‖A_hᵀQ_cA_h‖, ‖Q_c‖, h‖C_h‖, h‖D_h‖)` (max norms).
    pub dissipation_scale: f64,
    /// `‖Π − Π_closed‖_max / scale` for the closed form of the midpoint map (midpoint and
    /// tustin; none for zoh, which has no such closed form).
    pub dissipation_closed_form_residual: Option<f64>,
    /// Largest relative residual of the energy balance over the input sequence.
    pub energy_balance_residual: f64,
    /// Steps of the input sequence.
    pub energy_balance_steps: usize,
    /// `κ₂(M)`, `M = I − (h/2)A_c` (the solves of the midpoint and Tustin maps).
    pub midpoint_condition: f64,
    /// The relative tolerance of the balance and dissipation checks,
    /// `max(BALANCE_RTOL, ROUNDING_FACTOR · ε · κ₂(M))`.
    pub tolerance: f64,
    /// The dissipation inequality holds (to rounding) and `D_h + D_hᵀ ⪰ 0`.
    pub passive: bool,
    /// `ρ(A_h) < 1`.
    pub stable: bool,
    /// Every required check passed (stability for every method; for midpoint and tustin also
    /// passivity and the energy balance).
    pub pass: bool,
    /// What failed.
    pub failures: Vec<String>,
}

/// `ρ(A)`.
pub fn spectral_radius(name: &str, a: MatRef<'_, f64>) -> Result<f64> {
    Ok(eigenvalues(name, a)?
        .into_iter()
        .map(|(re, im)| re.hypot(im))
        .fold(0.0, f64::max))
}

/// `Π` of the dissipation inequality with storage `H_c` (module documentation) and its scale.
fn dissipation_matrix(ctrl: &PhController, dc: &DiscreteController) -> (Mat<f64>, f64) {
    let (n, m, h) = (dc.n(), dc.m(), dc.h);
    let q = ctrl.qc();
    let aqa = matmul3(dc.a.transpose(), q, dc.a.as_ref());
    let aqb = matmul3(dc.a.transpose(), q, dc.b.as_ref());
    let bqb = matmul3(dc.b.transpose(), q, dc.b.as_ref());
    let pi = Mat::from_fn(n + m, n + m, |i, j| match (i < n, j < n) {
        (true, true) => aqa[(i, j)] - q[(i, j)],
        (true, false) => aqb[(i, j - n)] - h * dc.c[(j - n, i)],
        (false, true) => aqb[(j, i - n)] - h * dc.c[(i - n, j)],
        (false, false) => {
            let (r, s) = (i - n, j - n);
            bqb[(r, s)] - h * (dc.d[(r, s)] + dc.d[(s, r)])
        }
    });
    let scale = max_abs(aqa.as_ref())
        .max(max_abs(q))
        .max(h * max_abs(dc.c.as_ref()))
        .max(h * max_abs(dc.d.as_ref()))
        .max(f64::MIN_POSITIVE);
    (pi, scale)
}

/// The closed form `−2h(GᵀR_cG + blkdiag(0, D_c))` of `Π` for the midpoint map.
fn dissipation_closed_form(ctrl: &PhController, h: f64) -> Result<Mat<f64>> {
    let (n, m) = (ctrl.n(), ctrl.m());
    let minv = inverse("I − (h/2)(Jc − Rc)Qc", midpoint_matrix(ctrl, h).as_ref())?;
    let qm = matmul(ctrl.qc(), minv.as_ref());
    let qmb = matmul(qm.as_ref(), ctrl.bc());
    let g = Mat::from_fn(n, n + m, |i, j| {
        if j < n {
            qm[(i, j)]
        } else {
            0.5 * h * qmb[(i, j - n)]
        }
    });
    let grg = matmul3(g.transpose(), ctrl.rc(), g.as_ref());
    Ok(Mat::from_fn(n + m, n + m, |i, j| {
        let dcij = if i >= n && j >= n {
            ctrl.dc()[(i - n, j - n)]
        } else {
            0.0
        };
        -2.0 * h * (grg[(i, j)] + dcij)
    }))
}

fn quad(q: MatRef<'_, f64>, x: &[f64], y: &[f64]) -> f64 {
    let mut s = 0.0;
    for i in 0..x.len() {
        for j in 0..y.len() {
            s += x[i] * q[(i, j)] * y[j];
        }
    }
    s
}

/// The largest relative residual of `H_c(x_{k+1}) − H_c(x_k) = −h ēᵀR_cē − h ūᵀD_cū + h ūᵀȳ`
/// over [`BALANCE_STEPS`] steps of a pseudo-random input from a pseudo-random state.
pub fn energy_balance_residual(ctrl: &PhController, dc: &DiscreteController) -> f64 {
    let (n, m, h) = (dc.n(), dc.m(), dc.h);
    let mut rng = crate::dense::SplitMix(0x5EED);
    let mut x: Vec<f64> = (0..n).map(|_| rng.next()).collect();
    let mut u = vec![0.0; m];
    let mut worst = 0.0f64;
    for _ in 0..BALANCE_STEPS {
        let y: Vec<f64> = (0..m).map(|_| rng.next()).collect();
        let x0 = x.clone();
        dc.step(&mut x, &y, &mut u);
        let xbar: Vec<f64> = x0.iter().zip(&x).map(|(a, b)| 0.5 * (a + b)).collect();
        let e: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| ctrl.qc()[(i, j)] * xbar[j]).sum())
            .collect();
        let h0 = 0.5 * quad(ctrl.qc(), &x0, &x0);
        let h1 = 0.5 * quad(ctrl.qc(), &x, &x);
        let diss = h * quad(ctrl.rc(), &e, &e);
        let feed = h * quad(ctrl.dc(), &y, &y);
        // u = −ȳ: the supplied power is ūᵀȳ = −yᵀu.
        let supply = -h * y.iter().zip(&u).map(|(a, b)| a * b).sum::<f64>();
        let res = (h1 - h0) - (-diss - feed + supply);
        let scale = h0.abs() + h1.abs() + diss.abs() + feed.abs() + supply.abs();
        worst = worst.max(res.abs() / scale.max(f64::MIN_POSITIVE));
    }
    worst
}

/// The certificate of `dc`, the realisation of `ctrl` (module documentation).
pub fn certify(ctrl: &PhController, dc: &DiscreteController) -> Result<DiscreteCertificate> {
    if (dc.n(), dc.m()) != (ctrl.n(), ctrl.m()) {
        return Err(PhsError::Invalid {
            name: "discrete controller".into(),
            reason: format!(
                "has n = {}, m = {}; the controller has n = {}, m = {}",
                dc.n(),
                dc.m(),
                ctrl.n(),
                ctrl.m()
            ),
        });
    }
    let rho = spectral_radius("A_h", dc.a.as_ref())?;
    let (dmin, _) = sym_eig_range("D_h + D_hᵀ", (&dc.d + dc.d.transpose()).as_ref())?;
    let (pi, scale) = dissipation_matrix(ctrl, dc);
    let (pmin, pmax) = sym_eig_range("Π", pi.as_ref())?;
    let closed = if dc.method.passive_by_construction() {
        let cf = dissipation_closed_form(ctrl, dc.h)?;
        Some(max_abs((&pi - &cf).as_ref()) / scale)
    } else {
        None
    };
    let balance = energy_balance_residual(ctrl, dc);
    let sv = crate::dense::singular_values(
        "I − (h/2)(Jc − Rc)Qc",
        midpoint_matrix(ctrl, dc.h).as_ref(),
    )?;
    let kappa = sv.first().copied().unwrap_or(1.0) / sv.last().copied().unwrap_or(1.0);
    let tol = BALANCE_RTOL.max(ROUNDING_FACTOR * f64::EPSILON * kappa);
    let dtol = tol * max_abs(dc.d.as_ref()).max(f64::MIN_POSITIVE);
    let passive = pmax / scale <= tol && dmin >= -dtol;
    let stable = rho < 1.0;
    let mut failures = Vec::new();
    if !stable {
        failures.push(format!(
            "A_h has an eigenvalue on or outside the unit circle: ρ(A_h) = {rho:.6e}"
        ));
    }
    if dc.method.passive_by_construction() {
        if !passive {
            failures.push(format!(
                "not passive: λ_max(Π)/scale = {:.3e}, λ_min(D_h + D_hᵀ) = {dmin:.3e}",
                pmax / scale
            ));
        }
        if !(balance <= tol) {
            failures.push(format!(
                "energy balance residual {balance:.3e} > {tol:.3e} (κ₂(M) = {kappa:.3e})"
            ));
        }
        if let Some(r) = closed {
            if !(r <= tol) {
                failures.push(format!(
                    "Π differs from its closed form by {r:.3e} > {tol:.3e} (κ₂(M) = {kappa:.3e})"
                ));
            }
        }
    }
    Ok(DiscreteCertificate {
        method: dc.method,
        h: dc.h,
        spectral_radius: rho,
        unit_disc_margin: 1.0 - rho,
        feedthrough_sym_min_eig: dmin,
        dissipation_max_eig: pmax / scale,
        dissipation_min_eig: pmin / scale,
        dissipation_scale: scale,
        dissipation_closed_form_residual: closed,
        energy_balance_residual: balance,
        energy_balance_steps: BALANCE_STEPS,
        midpoint_condition: kappa,
        tolerance: tol,
        passive,
        stable,
        pass: failures.is_empty(),
        failures,
    })
}

/// [`discretize`] and [`certify`]; a failing certificate is an error naming what failed.
pub fn discretize_certified(
    ctrl: &PhController,
    h: f64,
    method: Method,
) -> Result<(DiscreteController, DiscreteCertificate)> {
    let dc = discretize(ctrl, h, method)?;
    let cert = certify(ctrl, &dc)?;
    if !cert.pass {
        return Err(PhsError::Invalid {
            name: format!("{} discretization at h = {h:e} s", method.name()),
            reason: cert.failures.join("; "),
        });
    }
    Ok((dc, cert))
}
