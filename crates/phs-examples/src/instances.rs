//! Instances: the Timoshenko beam of Section III-A and the vibrating string (1-D wave equation).

use serde::{Deserialize, Serialize};

use phs_discretize::{
    discretize, BcPhsSpec, BoundaryCondition, Coefficient, DiscretizeError, Discretized, End,
    PointQuantity, Result, Sign, VariableKind, VariableSpec,
};

fn unit_domain() -> [f64; 2] {
    [0.0, 1.0]
}

fn check_domain(domain: [f64; 2], n_d: usize) -> Result<()> {
    let [a, b] = domain;
    for (i, v) in domain.iter().enumerate() {
        if !v.is_finite() {
            return Err(DiscretizeError::NonFinite {
                field: format!("domain[{i}]"),
                value: *v,
            });
        }
    }
    if a >= b {
        return Err(DiscretizeError::BadDomain {
            field: "domain".into(),
            a,
            b,
        });
    }
    if n_d < 1 {
        return Err(DiscretizeError::TooFewElements {
            field: "n_d".into(),
            value: n_d,
            min: 1,
        });
    }
    Ok(())
}

fn var(
    name: &str,
    kind: VariableKind,
    coefficient: Coefficient,
    reciprocal: bool,
    input: Option<&str>,
    damping: Option<Coefficient>,
) -> VariableSpec {
    VariableSpec {
        name: name.into(),
        kind,
        coefficient,
        reciprocal,
        boundary: if input.is_some() {
            BoundaryCondition::Input
        } else {
            BoundaryCondition::Homogeneous
        },
        input_name: input.map(str::to_string),
        damping,
    }
}

/// The Timoshenko beam of Section III-A: `z = (z₁, z₂, z₃, z₄)` = (shear strain `w_ζ − φ`,
/// transverse momentum `ρ w_t`, angular strain `φ_ζ`, angular momentum `I_ρ φ_t`),
/// `𝓗 = diag(T, 1/ρ, EI, 1/I_ρ)`, `P₁`, `P₀` as printed in the paper.
///
/// Left end (ζ = a) velocity-imposed: clamped (`w_t = φ_t = 0`) unless `left_actuated`, in
/// which case the transverse and angular velocities there are inputs `"velocity@a"`,
/// `"angular_velocity@a"` (the paper's `b₁₁, b₁₂, b₃₂` columns). Right end (ζ = b):
/// force and torque inputs `"force@b"` = `T z₁(b)`, `"torque@b"` = `EI z₃(b)` (columns
/// `(b₂₃; b₄₃)` and `b₄₄`). Optional viscous damping `damping_w`, `damping_phi` adds
/// `−d (𝓗z)` to `∂z₂/∂t`, `∂z₄/∂t`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimoshenkoParams {
    /// Shear modulus `T(ζ) > 0`.
    pub t: Coefficient,
    /// Mass per unit length `ρ(ζ) > 0`.
    pub rho: Coefficient,
    /// Bending stiffness `EI(ζ) > 0`.
    pub ei: Coefficient,
    /// Rotational inertia `I_ρ(ζ) > 0`.
    pub i_rho: Coefficient,
    /// `[a, b]` (default `[0, 1]`; alias `length`).
    #[serde(default = "unit_domain", alias = "length")]
    pub domain: [f64; 2],
    /// Elements per variable (state dimension `4 n_d`).
    pub n_d: usize,
    /// Actuate the left end (velocity inputs) instead of clamping it.
    #[serde(default)]
    pub left_actuated: bool,
    /// Transverse viscous damping `≥ 0`.
    #[serde(default)]
    pub damping_w: Option<Coefficient>,
    /// Angular viscous damping `≥ 0`.
    #[serde(default)]
    pub damping_phi: Option<Coefficient>,
}

impl TimoshenkoParams {
    /// The paper's beam: `T = ρ = EI = I_ρ = 1`, `[a, b] = [0, 1]`, left clamped.
    pub fn paper(n_d: usize) -> Self {
        Self {
            t: 1.0.into(),
            rho: 1.0.into(),
            ei: 1.0.into(),
            i_rho: 1.0.into(),
            domain: [0.0, 1.0],
            n_d,
            left_actuated: false,
            damping_w: None,
            damping_phi: None,
        }
    }

    /// Checks the parameters; errors name the field (`t`, `rho`, `ei`, `i_rho`, `domain`, …).
    pub fn validate(&self) -> Result<()> {
        check_domain(self.domain, self.n_d)?;
        let [a, b] = self.domain;
        for (name, c) in [
            ("t", &self.t),
            ("rho", &self.rho),
            ("ei", &self.ei),
            ("i_rho", &self.i_rho),
        ] {
            c.validate(name, a, b, Sign::Positive)?;
        }
        for (name, c) in [
            ("damping_w", &self.damping_w),
            ("damping_phi", &self.damping_phi),
        ] {
            if let Some(c) = c {
                c.validate(name, a, b, Sign::NonNegative)?;
            }
        }
        Ok(())
    }

    /// The general description of the beam.
    pub fn spec(&self) -> BcPhsSpec {
        use VariableKind::{Momentum, Strain};
        let left = self.left_actuated;
        BcPhsSpec {
            domain: self.domain,
            n_d: self.n_d,
            variables: vec![
                var("z1", Strain, self.t.clone(), false, Some("force@b"), None),
                var(
                    "z2",
                    Momentum,
                    self.rho.clone(),
                    true,
                    left.then_some("velocity@a"),
                    self.damping_w.clone(),
                ),
                var("z3", Strain, self.ei.clone(), false, Some("torque@b"), None),
                var(
                    "z4",
                    Momentum,
                    self.i_rho.clone(),
                    true,
                    left.then_some("angular_velocity@a"),
                    self.damping_phi.clone(),
                ),
            ],
            p1: vec![
                vec![0.0, 1.0, 0.0, 0.0],
                vec![1.0, 0.0, 0.0, 0.0],
                vec![0.0, 0.0, 0.0, 1.0],
                vec![0.0, 0.0, 1.0, 0.0],
            ],
            p0: Some(vec![
                vec![0.0, 0.0, 0.0, -1.0],
                vec![0.0, 0.0, 0.0, 0.0],
                vec![0.0, 0.0, 0.0, 0.0],
                vec![1.0, 0.0, 0.0, 0.0],
            ]),
            velocity_end: End::Left,
        }
    }

    /// Discretizes the beam and adds the output rows
    /// `C_1 ≈ ρ(b)⁻¹z₂(b)`, `C_2 ≈ I_ρ(b)⁻¹z₄(b)` (tip velocities) and, when the left end is
    /// clamped, `C_phi ≈ φ(b) = ∫ z₃ dζ` and `C_w ≈ w(b) = ∫ (z₁ + φ) dζ
    /// = ∫ z₁ dζ + ∫ (b − ζ) z₃ dζ` (tip angle and displacement).
    pub fn discretize(&self) -> Result<Discretized> {
        self.validate()?;
        let mut d = discretize(&self.spec())?;
        let b = self.domain[1];
        let c1 = d.point_row("z2", b, PointQuantity::CoEnergy)?;
        let c2 = d.point_row("z4", b, PointQuantity::CoEnergy)?;
        d.insert_output("C_1", c1)?;
        d.insert_output("C_2", c2)?;
        if !self.left_actuated {
            let cphi = d.integral_row("z3", &|_| 1.0)?;
            let w1 = d.integral_row("z1", &|_| 1.0)?;
            let w3 = d.integral_row("z3", &|z| b - z)?;
            let cw = w1.iter().zip(&w3).map(|(x, y)| x + y).collect();
            d.insert_output("C_phi", cphi)?;
            d.insert_output("C_w", cw)?;
        }
        Ok(d)
    }
}

/// The vibrating string / 1-D wave equation `ρ w_tt = (T w_ζ)_ζ` as a BC-PHS:
/// `z = (z₁, z₂) = (w_ζ, ρ w_t)`, `𝓗 = diag(T, 1/ρ)`, `P₁ = [[0, 1], [1, 0]]`, `P₀ = 0`.
///
/// Fixed (velocity-imposed) at `fixed_end`: `w_t = 0`, or the input `"velocity@a|b"` if
/// `fixed_end_actuated`. The other end is force-imposed with the input `"force@a|b"` =
/// `T w_ζ` there. Output rows: `C_1` (velocity at the force end) and, when the fixed end is
/// not actuated, `C_w` (displacement at the force end, `±∫ z₁ dζ`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StringParams {
    /// Tension `T(ζ) > 0`.
    pub t: Coefficient,
    /// Mass per unit length `ρ(ζ) > 0`.
    pub rho: Coefficient,
    /// `[a, b]` (default `[0, 1]`; alias `length`).
    #[serde(default = "unit_domain", alias = "length")]
    pub domain: [f64; 2],
    /// Elements per variable (state dimension `2 n_d`).
    pub n_d: usize,
    /// The fixed end (default `left`).
    #[serde(default = "default_left")]
    pub fixed_end: End,
    /// Make the fixed end's velocity an input instead of zero.
    #[serde(default)]
    pub fixed_end_actuated: bool,
    /// Viscous damping `≥ 0` (adds `−d w_t` to `∂(ρ w_t)/∂t`).
    #[serde(default)]
    pub damping: Option<Coefficient>,
}

fn default_left() -> End {
    End::Left
}

impl StringParams {
    /// Uniform string `T`, `ρ` on `[0, length]`, fixed at the left end.
    pub fn uniform(t: f64, rho: f64, length: f64, n_d: usize) -> Self {
        Self {
            t: t.into(),
            rho: rho.into(),
            domain: [0.0, length],
            n_d,
            fixed_end: End::Left,
            fixed_end_actuated: false,
            damping: None,
        }
    }

    /// Checks the parameters; errors name the field.
    pub fn validate(&self) -> Result<()> {
        check_domain(self.domain, self.n_d)?;
        let [a, b] = self.domain;
        self.t.validate("t", a, b, Sign::Positive)?;
        self.rho.validate("rho", a, b, Sign::Positive)?;
        if let Some(d) = &self.damping {
            d.validate("damping", a, b, Sign::NonNegative)?;
        }
        Ok(())
    }

    /// The general description of the string.
    pub fn spec(&self) -> BcPhsSpec {
        let fixed = self.fixed_end;
        let force_name = format!("force@{}", fixed.opposite().label());
        let vel_name = format!("velocity@{}", fixed.label());
        BcPhsSpec {
            domain: self.domain,
            n_d: self.n_d,
            variables: vec![
                var(
                    "z1",
                    VariableKind::Strain,
                    self.t.clone(),
                    false,
                    Some(&force_name),
                    None,
                ),
                var(
                    "z2",
                    VariableKind::Momentum,
                    self.rho.clone(),
                    true,
                    self.fixed_end_actuated.then_some(vel_name.as_str()),
                    self.damping.clone(),
                ),
            ],
            p1: vec![vec![0.0, 1.0], vec![1.0, 0.0]],
            p0: None,
            velocity_end: fixed,
        }
    }

    /// Discretizes the string and adds the output rows `C_1` and (fixed end clamped) `C_w`.
    pub fn discretize(&self) -> Result<Discretized> {
        self.validate()?;
        let mut d = discretize(&self.spec())?;
        let [a, b] = self.domain;
        let tip = match self.fixed_end {
            End::Left => b,
            End::Right => a,
        };
        let c1 = d.point_row("z2", tip, PointQuantity::CoEnergy)?;
        d.insert_output("C_1", c1)?;
        if !self.fixed_end_actuated {
            let sign = match self.fixed_end {
                End::Left => 1.0,
                End::Right => -1.0,
            };
            let cw = d
                .integral_row("z1", &|_| 1.0)?
                .into_iter()
                .map(|v| sign * v)
                .collect();
            d.insert_output("C_w", cw)?;
        }
        Ok(d)
    }
}

/// Any model this crate discretizes, as a tagged description for configs:
/// `type = "timoshenko" | "string" | "general"` next to the fields of
/// [`TimoshenkoParams`], [`StringParams`] or [`BcPhsSpec`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ModelDescription {
    /// The Timoshenko beam of Section III-A.
    Timoshenko(TimoshenkoParams),
    /// The vibrating string / wave equation.
    String(StringParams),
    /// Any model of the class.
    General(BcPhsSpec),
}

impl ModelDescription {
    /// Elements per variable.
    pub fn n_d(&self) -> usize {
        match self {
            ModelDescription::Timoshenko(p) => p.n_d,
            ModelDescription::String(p) => p.n_d,
            ModelDescription::General(p) => p.n_d,
        }
    }

    /// The same model with `n_d` elements (e.g. the design model and a finer simulation plant).
    pub fn with_n_d(&self, n_d: usize) -> Self {
        let mut m = self.clone();
        match &mut m {
            ModelDescription::Timoshenko(p) => p.n_d = n_d,
            ModelDescription::String(p) => p.n_d = n_d,
            ModelDescription::General(p) => p.n_d = n_d,
        }
        m
    }

    /// Validates and discretizes (with the instance's named output rows).
    pub fn discretize(&self) -> Result<Discretized> {
        match self {
            ModelDescription::Timoshenko(p) => p.discretize(),
            ModelDescription::String(p) => p.discretize(),
            ModelDescription::General(p) => discretize(p),
        }
    }
}
