//! The MEMS optical switch of Section III-B, eq. (15):
//!
//! ```text
//! x = (q, p, Q),   H = p²/2m + k₁q²/2 + k₂q⁴/4 + Q²/(2C(q)),   C(q) = εA_s/(q_max − q)
//! ẋ = (J − R)∇H + g u,  J = [[0,1,0],[−1,0,0],[0,0,0]],  R = diag(0, b, 1/r),  g = (0, 0, 1/r)ᵀ
//! y = gᵀ∇H = (1/r) ∂H/∂Q
//! ```
//!
//! The equilibrium of Table III is computed from the model: for a given `q*`, `p* = 0`,
//! `∂H/∂q = 0` gives `Q*² = 2εA_s(k₁q* + k₂q*³)`, `u* = ∂H/∂Q = Q*(q_max − q*)/(εA_s)` and
//! `y* = u*/r`. With the table's parameters `y* ≈ 2.1654e−7 A`; the paper's table prints
//! `2.1654e−8` (a factor-10 typo).
//!
//! The linearization (eq. (16)) is the linear PHS `(J, R, ∇²H(x*), g)`, i.e. `A = (J − R)∇²H(x*)`,
//! `B = g`, `C = gᵀ∇²H(x*)`. Its third output entry is `C₃ = (q_max − q*)/(A_s ε r)`; the paper
//! prints `(−q* − q_max)/(A_s ε r)` (a sign typo).

use faer::Mat;
use phs_core::nonlinear::NonlinearPhs;
use phs_core::{LinearPhs, PhsError, Result};
use serde::{Deserialize, Serialize};

/// Plant parameters of Table III (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MemsParams {
    /// Linear spring coefficient k₁ [N/m].
    pub k1: f64,
    /// Cubic spring coefficient k₂ [N/m³].
    pub k2: f64,
    /// Moving mass m \[kg\].
    pub m: f64,
    /// Dielectric constant ε [F/m].
    pub epsilon: f64,
    /// Plate surface A_s \[m²\].
    #[serde(rename = "A_s")]
    pub a_s: f64,
    /// Gap limit q_max \[m\] (the model requires q < q_max).
    pub q_max: f64,
    /// Mechanical damping b [N·s/m].
    pub b: f64,
    /// Resistance r \[Ω\].
    pub r: f64,
}

impl MemsParams {
    /// The values of Table III.
    pub const fn paper() -> Self {
        Self {
            k1: 0.46,
            k2: 0.46,
            m: 2.4e-8,
            epsilon: 8.854e-12,
            a_s: 4e-4,
            q_max: 1e-5,
            b: 1e-7,
            r: 0.5e6,
        }
    }

    /// Checks positivity of every parameter; errors name the parameter.
    pub fn validate(&self) -> Result<()> {
        let fields = [
            ("k1", self.k1),
            ("m", self.m),
            ("epsilon", self.epsilon),
            ("A_s", self.a_s),
            ("q_max", self.q_max),
            ("b", self.b),
            ("r", self.r),
        ];
        for (name, v) in fields {
            if !(v.is_finite() && v > 0.0) {
                return Err(PhsError::Invalid {
                    name: name.into(),
                    reason: format!("must be finite and > 0, got {v}"),
                });
            }
        }
        if !(self.k2.is_finite() && self.k2 >= 0.0) {
            return Err(PhsError::Invalid {
                name: "k2".into(),
                reason: format!("must be finite and ≥ 0, got {}", self.k2),
            });
        }
        Ok(())
    }

    /// `εA_s`.
    pub fn eps_as(&self) -> f64 {
        self.epsilon * self.a_s
    }
}

/// The nonlinear MEMS model of eq. (15).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mems {
    /// The parameters.
    pub params: MemsParams,
}

/// An equilibrium `(x*, u*, y*)` of the MEMS for a chosen gap `q*`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MemsEquilibrium {
    /// `x* = (q*, p*, Q*)`.
    pub x: [f64; 3],
    /// Input voltage `u*` \[V\].
    pub u: f64,
    /// Output current `y* = u*/r` \[A\].
    pub y: f64,
}

impl Mems {
    /// The model with the parameters of Table III (valid, so no check is needed).
    pub const fn paper() -> Self {
        Self {
            params: MemsParams::paper(),
        }
    }

    /// Validates the parameters and builds the model.
    pub fn new(params: MemsParams) -> Result<Self> {
        params.validate()?;
        Ok(Self { params })
    }

    /// The equilibrium with gap `q*` (`0 ≤ q* < q_max`), `p* = 0`, `Q* > 0`.
    pub fn equilibrium(&self, q_eq: f64) -> Result<MemsEquilibrium> {
        let p = &self.params;
        if !(q_eq.is_finite() && q_eq >= 0.0 && q_eq < p.q_max) {
            return Err(PhsError::Invalid {
                name: "q_eq".into(),
                reason: format!("must satisfy 0 ≤ q* < q_max = {:e}, got {q_eq:e}", p.q_max),
            });
        }
        let q2 = 2.0 * p.eps_as() * (p.k1 * q_eq + p.k2 * q_eq.powi(3));
        let charge = q2.sqrt();
        let u = charge * (p.q_max - q_eq) / p.eps_as();
        Ok(MemsEquilibrium {
            x: [q_eq, 0.0, charge],
            u,
            y: u / p.r,
        })
    }

    /// Constant structure matrix J of eq. (15).
    fn j_const() -> Mat<f64> {
        let mut j = Mat::zeros(3, 3);
        j[(0, 1)] = 1.0;
        j[(1, 0)] = -1.0;
        j
    }

    /// Constant dissipation matrix R = diag(0, b, 1/r) of eq. (15).
    fn r_const(&self) -> Mat<f64> {
        let mut r = Mat::zeros(3, 3);
        r[(1, 1)] = self.params.b;
        r[(2, 2)] = 1.0 / self.params.r;
        r
    }

    /// Constant input map g = (0, 0, 1/r)ᵀ of eq. (15).
    fn g_const(&self) -> Mat<f64> {
        let mut g = Mat::zeros(3, 1);
        g[(2, 0)] = 1.0 / self.params.r;
        g
    }

    /// The linearization at an equilibrium: the linear PHS `(J, R, ∇²H(x*), g)` (eq. (16)).
    pub fn linearize(&self, eq: &MemsEquilibrium) -> Result<LinearPhs> {
        self.check_state(&eq.x)?;
        let hess = self.hessian_at(&eq.x);
        LinearPhs::new(Self::j_const(), self.r_const(), hess, self.g_const())
            .map_err(|e| e.in_context("mems linearization"))
    }

    /// `∇²H(x)`.
    pub fn hessian_at(&self, x: &[f64]) -> Mat<f64> {
        let p = &self.params;
        let (q, charge) = (x[0], x[2]);
        let mut h = Mat::zeros(3, 3);
        h[(0, 0)] = p.k1 + 3.0 * p.k2 * q * q;
        h[(1, 1)] = 1.0 / p.m;
        h[(0, 2)] = -charge / p.eps_as();
        h[(2, 0)] = -charge / p.eps_as();
        h[(2, 2)] = (p.q_max - q) / p.eps_as();
        h
    }

    /// The paper's printed `(A, B, C)` of eq. (16), typo included in `C₃` when
    /// `as_printed = true` (`(−q* − q_max)/(A_s ε r)`), corrected otherwise.
    pub fn paper_eq16(&self, eq: &MemsEquilibrium, as_printed: bool) -> [Mat<f64>; 3] {
        let p = &self.params;
        let (q, charge) = (eq.x[0], eq.x[2]);
        let ear = p.a_s * p.epsilon * p.r;
        let mut a = Mat::zeros(3, 3);
        a[(0, 1)] = 1.0 / p.m;
        a[(1, 0)] = -3.0 * p.k2 * q * q - p.k1;
        a[(1, 1)] = -p.b / p.m;
        a[(1, 2)] = charge / (p.a_s * p.epsilon);
        a[(2, 0)] = charge / ear;
        a[(2, 2)] = (q - p.q_max) / ear;
        let mut b = Mat::zeros(3, 1);
        b[(2, 0)] = 1.0 / p.r;
        let mut c = Mat::zeros(1, 3);
        c[(0, 0)] = -charge / ear;
        c[(0, 2)] = if as_printed {
            (-q - p.q_max) / ear
        } else {
            (p.q_max - q) / ear
        };
        [a, b, c]
    }
}

impl NonlinearPhs for Mems {
    fn n(&self) -> usize {
        3
    }

    fn m(&self) -> usize {
        1
    }

    fn check_state(&self, x: &[f64]) -> Result<()> {
        if x.len() != 3 {
            return Err(PhsError::Shape {
                name: "MEMS state".into(),
                got_rows: x.len(),
                got_cols: 1,
                expected: "3×1 (q, p, Q)".into(),
            });
        }
        if !x.iter().all(|v| v.is_finite()) {
            return Err(PhsError::Invalid {
                name: "MEMS state".into(),
                reason: format!("non-finite entry in {x:?}"),
            });
        }
        if x[0] >= self.params.q_max {
            return Err(PhsError::Invalid {
                name: "MEMS state q".into(),
                reason: format!(
                    "the gap must satisfy q < q_max = {:e}, got q = {:e}",
                    self.params.q_max, x[0]
                ),
            });
        }
        Ok(())
    }

    fn hamiltonian(&self, x: &[f64]) -> f64 {
        let p = &self.params;
        let (q, mom, charge) = (x[0], x[1], x[2]);
        mom * mom / (2.0 * p.m)
            + 0.5 * p.k1 * q * q
            + 0.25 * p.k2 * q.powi(4)
            + charge * charge * (p.q_max - q) / (2.0 * p.eps_as())
    }

    fn grad_hamiltonian(&self, x: &[f64], out: &mut [f64]) {
        let p = &self.params;
        let (q, mom, charge) = (x[0], x[1], x[2]);
        out[0] = p.k1 * q + p.k2 * q.powi(3) - charge * charge / (2.0 * p.eps_as());
        out[1] = mom / p.m;
        out[2] = charge * (p.q_max - q) / p.eps_as();
    }

    fn hessian(&self, x: &[f64]) -> Option<Mat<f64>> {
        Some(self.hessian_at(x))
    }

    fn constant_structure(&self) -> bool {
        true
    }

    /// Typical magnitudes near the paper's operating point: a gap of 1 µm, a momentum of
    /// 1e−12 kg·m/s (m = 2.4e−8 kg moving at ~40 µm/s), a charge of 1e−11 C (Q* ≈ 4e−11 C).
    fn state_scale(&self) -> Vec<f64> {
        vec![1e-6, 1e-12, 1e-11]
    }

    /// A typical input voltage (u* ≈ 0.1 V).
    fn input_scale(&self) -> Vec<f64> {
        vec![0.1]
    }

    fn j(&self, _x: &[f64]) -> Mat<f64> {
        Self::j_const()
    }

    fn r(&self, _x: &[f64]) -> Mat<f64> {
        self.r_const()
    }

    fn g(&self, _x: &[f64]) -> Mat<f64> {
        self.g_const()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use phs_core::dense::matmul;

    fn model() -> (Mems, MemsEquilibrium) {
        let m = Mems::new(MemsParams::paper()).unwrap();
        let eq = m.equilibrium(0.5e-6).unwrap();
        (m, eq)
    }

    /// Right-hand side f(x, u) = (J − R)∇H + g u.
    fn rhs(m: &Mems, x: &[f64], u: f64) -> [f64; 3] {
        let mut grad = [0.0; 3];
        m.grad_hamiltonian(x, &mut grad);
        let jr = &m.j(x) - &m.r(x);
        let g = m.g(x);
        let mut f = [0.0; 3];
        for (i, fi) in f.iter_mut().enumerate() {
            *fi = (0..3).map(|k| jr[(i, k)] * grad[k]).sum::<f64>() + g[(i, 0)] * u;
        }
        f
    }

    #[test]
    fn equilibrium_matches_table_iii() {
        let (m, eq) = model();
        // Table III: Q* = 4.0363e−11 C, u* = 0.1083 V; y* = u*/r (the table's 2.1654e−8 is 10× off).
        assert!(
            (eq.x[2] / 4.0363e-11 - 1.0).abs() < 1e-4,
            "Q* = {:e}",
            eq.x[2]
        );
        assert!((eq.u / 0.1083 - 1.0).abs() < 5e-4, "u* = {}", eq.u);
        assert!((eq.y / 2.1654e-7 - 1.0).abs() < 1e-4, "y* = {:e}", eq.y);
        // It is an equilibrium: f(x*, u*) = 0 relative to the scale of each row's terms.
        let f = rhs(&m, &eq.x, eq.u);
        let mut grad = [0.0; 3];
        m.grad_hamiltonian(&eq.x, &mut grad);
        assert!(f[0].abs() < 1e-30);
        assert!(f[1].abs() < 1e-12 * (m.params.k1 * eq.x[0]));
        assert!(f[2].abs() < 1e-12 * eq.u / m.params.r);
    }

    #[test]
    fn gradient_and_hessian_match_finite_differences() {
        let (m, eq) = model();
        let x = [eq.x[0] * 1.3, 2e-9, eq.x[2] * 0.8];
        let scale = [1e-6, 1e-9, 1e-11];
        let mut grad = [0.0; 3];
        m.grad_hamiltonian(&x, &mut grad);
        let hess = m.hessian_at(&x);
        for k in 0..3 {
            let hk = 1e-4 * scale[k];
            let mut xp = x;
            let mut xm = x;
            xp[k] += hk;
            xm[k] -= hk;
            let fd = (m.hamiltonian(&xp) - m.hamiltonian(&xm)) / (2.0 * hk);
            let tol = 1e-6 * grad[k].abs().max(1e-30);
            assert!(
                (fd - grad[k]).abs() < tol,
                "dH/dx{k}: fd {fd:e} vs {:e}",
                grad[k]
            );
            let (mut gp, mut gm) = ([0.0; 3], [0.0; 3]);
            m.grad_hamiltonian(&xp, &mut gp);
            m.grad_hamiltonian(&xm, &mut gm);
            for i in 0..3 {
                let fd = (gp[i] - gm[i]) / (2.0 * hk);
                let tol = 1e-6 * hess[(i, k)].abs() + 1e-9 * hess[(i, i)].abs();
                assert!(
                    (fd - hess[(i, k)]).abs() <= tol,
                    "H_{i}{k}: fd {fd:e} vs {:e}",
                    hess[(i, k)]
                );
            }
        }
    }

    #[test]
    fn linearization_matches_finite_differences_and_eq16() {
        let (m, eq) = model();
        let lin = m.linearize(&eq).unwrap();
        let a = lin.a();
        let c = lin.c();
        // Finite-difference Jacobian of f(x, u*) and of y(x) = gᵀ∇H(x).
        let scale = [1e-6, 1e-9, 1e-11];
        for k in 0..3 {
            let hk = 1e-5 * scale[k];
            let mut xp = eq.x;
            let mut xm = eq.x;
            xp[k] += hk;
            xm[k] -= hk;
            let (fp, fm) = (rhs(&m, &xp, eq.u), rhs(&m, &xm, eq.u));
            for i in 0..3 {
                let fd = (fp[i] - fm[i]) / (2.0 * hk);
                let row_scale = (0..3)
                    .map(|j| (a[(i, j)] * scale[j]).abs())
                    .fold(0.0, f64::max)
                    / scale[k];
                assert!(
                    (fd - a[(i, k)]).abs() <= 1e-6 * row_scale,
                    "A_{i}{k}: fd {fd:e} vs {:e}",
                    a[(i, k)]
                );
            }
            let (mut gp, mut gm) = ([0.0; 3], [0.0; 3]);
            m.grad_hamiltonian(&xp, &mut gp);
            m.grad_hamiltonian(&xm, &mut gm);
            let fd = (gp[2] - gm[2]) / (2.0 * hk) / m.params.r;
            let row_scale = (0..3)
                .map(|j| (c[(0, j)] * scale[j]).abs())
                .fold(0.0, f64::max)
                / scale[k];
            assert!(
                (fd - c[(0, k)]).abs() <= 1e-6 * row_scale,
                "C_{k}: fd {fd:e}"
            );
        }
        // The paper's eq. (16) with the corrected C₃ agrees entry by entry.
        let [pa, pb, pc] = m.paper_eq16(&eq, false);
        for i in 0..3 {
            for j in 0..3 {
                let tol = 1e-12 * a[(i, j)].abs().max(1e-300);
                assert!((pa[(i, j)] - a[(i, j)]).abs() <= tol, "A_{i}{j}");
            }
            assert!((pb[(i, 0)] - lin.b()[(i, 0)]).abs() <= 1e-20);
            assert!((pc[(0, i)] - c[(0, i)]).abs() <= 1e-12 * c[(0, i)].abs());
        }
        // As printed, C₃ = (−q* − q_max)/(A_s ε r) has the wrong sign and magnitude.
        let [_, _, printed] = m.paper_eq16(&eq, true);
        assert!(printed[(0, 2)] < 0.0 && c[(0, 2)] > 0.0);
        // Consistency: C = BᵀQ and A = (J − R)Q.
        let btq = matmul(lin.b().transpose(), lin.q());
        assert!((&btq - &c).norm_max() <= 1e-12 * c.norm_max());
    }

    #[test]
    fn check_state_rejects_collapsed_gap() {
        let (m, _) = model();
        let err = m.check_state(&[1e-5, 0.0, 0.0]).unwrap_err().to_string();
        assert!(err.contains("q < q_max"), "{err}");
        assert!(m.check_state(&[0.99e-5, 0.0, 0.0]).is_ok());
        assert!(m.equilibrium(2e-5).is_err());
    }
}
