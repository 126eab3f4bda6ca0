//! The model description of the class of the Appendix (eq. (Eq:PDE)):
//! `∂z/∂t = P₁ ∂(𝓗z)/∂ζ + P₀ 𝓗z (− 𝓡 𝓗z)` on `[a, b]`, with its boundary conditions.

use serde::{Deserialize, Serialize};

use crate::coefficient::{Coefficient, Sign};
use crate::error::{DiscretizeError, Result};

/// Which end of `[a, b]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum End {
    /// ζ = a.
    Left,
    /// ζ = b.
    Right,
}

impl End {
    /// The other end.
    pub fn opposite(self) -> End {
        match self {
            End::Left => End::Right,
            End::Right => End::Left,
        }
    }
    /// `"a"` or `"b"`.
    pub fn label(self) -> &'static str {
        match self {
            End::Left => "a",
            End::Right => "b",
        }
    }
}

/// Role of a state variable in the staggered grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VariableKind {
    /// Strain-like (e.g. shear strain, curvature, string slope): lives at the half points; its
    /// co-energy (a force) is imposed at the force end.
    Strain,
    /// Momentum-like (e.g. linear or angular momentum density): lives at the nodes; its co-energy
    /// (a velocity) is imposed at the velocity end.
    Momentum,
}

/// Boundary condition on the co-energy `(𝓗z)_k` of a variable at the end where it is imposed
/// (the velocity end for momentum variables, the force end for strain variables).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BoundaryCondition {
    /// `(𝓗z)_k = 0` there (clamped for a velocity, free for a force): no input column.
    #[default]
    Homogeneous,
    /// `(𝓗z)_k = u_j` there: an input column of `B` (and the collocated output `y_j`).
    Input,
}

/// One state variable `z_k` of the PDE.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariableSpec {
    /// Name used for output rows, sampling and error messages (e.g. `"z1"`).
    pub name: String,
    /// Strain-like or momentum-like.
    pub kind: VariableKind,
    /// The coefficient `c(ζ) > 0` defining `𝓗_kk(ζ) = c(ζ)` (or `1/c(ζ)` if `reciprocal`).
    pub coefficient: Coefficient,
    /// If true, `𝓗_kk = 1/coefficient` (e.g. `coefficient = ρ` for a momentum density).
    #[serde(default)]
    pub reciprocal: bool,
    /// Boundary condition at the end where this variable's co-energy is imposed.
    #[serde(default)]
    pub boundary: BoundaryCondition,
    /// Name of the input when `boundary = "input"` (default `"<name>@a"` / `"<name>@b"`).
    #[serde(default)]
    pub input_name: Option<String>,
    /// Optional distributed damping `d_k(ζ) ≥ 0`: adds `−d_k (𝓗z)_k` to `∂z_k/∂t`.
    #[serde(default)]
    pub damping: Option<Coefficient>,
}

/// A 1-D boundary-controlled PHS of the class
/// `∂z/∂t = P₁ ∂(𝓗z)/∂ζ + (P₀ − 𝓡) 𝓗z` on `[a, b]` with mixed boundary causality, and the
/// number of elements `n_d` of its staggered-grid discretization.
///
/// Requirements (checked by [`BcPhsSpec::validate`]): `P₁ = P₁ᵀ` couples strain variables only
/// with momentum variables (`P₁[strain, strain] = P₁[momentum, momentum] = 0`), the block
/// `K = P₁[strain, momentum]` is square and invertible; `P₀ = −P₀ᵀ`; `𝓗 = diag(…) > 0`.
/// Momentum co-energies are imposed at `velocity_end`, strain co-energies at the other end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BcPhsSpec {
    /// `[a, b]`.
    pub domain: [f64; 2],
    /// Number of elements per variable (`n_d ≥ 1`); `h = 2(b − a)/(2 n_d + 1)`.
    pub n_d: usize,
    /// The state variables, in the order of the state vector blocks.
    pub variables: Vec<VariableSpec>,
    /// `P₁` (n×n, row-major, indices in the order of `variables`).
    pub p1: Vec<Vec<f64>>,
    /// `P₀` (n×n skew, row-major); zero when absent.
    #[serde(default)]
    pub p0: Option<Vec<Vec<f64>>>,
    /// The end where the velocities (momentum co-energies) are imposed.
    pub velocity_end: End,
}

/// The validated, normalized form of a [`BcPhsSpec`] used by the scheme.
#[derive(Debug, Clone)]
pub(crate) struct Normalized {
    pub a: f64,
    pub b: f64,
    pub n_d: usize,
    /// Indices of the strain variables (order of `variables`).
    pub strain: Vec<usize>,
    /// Indices of the momentum variables.
    pub momentum: Vec<usize>,
    /// `P₁` and the exactly skew `P₀` (n×n).
    pub p1: Vec<Vec<f64>>,
    pub p0: Vec<Vec<f64>>,
}

fn check_matrix(field: &str, m: &[Vec<f64>], n: usize) -> Result<()> {
    if m.len() != n {
        return Err(DiscretizeError::Structure {
            field: field.into(),
            reason: format!("has {} rows, expected {n} (one per variable)", m.len()),
        });
    }
    for (i, row) in m.iter().enumerate() {
        if row.len() != n {
            return Err(DiscretizeError::Structure {
                field: format!("{field}[{i}]"),
                reason: format!("has {} entries, expected {n}", row.len()),
            });
        }
        for (j, v) in row.iter().enumerate() {
            if !v.is_finite() {
                return Err(DiscretizeError::NonFinite {
                    field: format!("{field}[{i}][{j}]"),
                    value: *v,
                });
            }
        }
    }
    Ok(())
}

/// Determinant by Gaussian elimination with partial pivoting, relative to the scale of `m`
/// (returns `|det| / max|m_ij|^k`).
#[allow(clippy::needless_range_loop)]
fn relative_det(m: &[Vec<f64>]) -> f64 {
    let k = m.len();
    let scale = m.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs()));
    if k == 0 {
        return 1.0;
    }
    if scale == 0.0 {
        return 0.0;
    }
    let mut a: Vec<Vec<f64>> = m
        .iter()
        .map(|r| r.iter().map(|v| v / scale).collect())
        .collect();
    let mut det = 1.0;
    for c in 0..k {
        let p = (c..k)
            .max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))
            .unwrap_or(c);
        if a[p][c] == 0.0 {
            return 0.0;
        }
        if p != c {
            a.swap(p, c);
            det = -det;
        }
        det *= a[c][c];
        for i in c + 1..k {
            let f = a[i][c] / a[c][c];
            for j in c..k {
                a[i][j] -= f * a[c][j];
            }
        }
    }
    det.abs()
}

impl BcPhsSpec {
    /// Number of state variables `n` of the PDE (not of the discretization).
    pub fn n_vars(&self) -> usize {
        self.variables.len()
    }

    /// Index of the variable called `name`.
    pub fn var_index(&self, name: &str) -> Option<usize> {
        self.variables.iter().position(|v| v.name == name)
    }

    /// Checks every requirement of the class; errors name the field.
    pub fn validate(&self) -> Result<()> {
        self.normalize().map(|_| ())
    }

    /// The validated class data (domain, variables, `P₁`, exactly skew `P₀`); errors name the
    /// field, checked in the order domain, `n_d`, variables, kinds, `P₁`, `P₀`.
    pub(crate) fn normalize(&self) -> Result<Normalized> {
        let [a, b] = self.check_domain()?;
        self.check_variables(a, b)?;
        let (strain, momentum) = self.kinds()?;
        self.check_p1(&strain, &momentum)?;
        let p0 = self.skew_p0()?;
        Ok(Normalized {
            a,
            b,
            n_d: self.n_d,
            strain,
            momentum,
            p1: self.p1.clone(),
            p0,
        })
    }

    /// A finite domain `a < b` and `n_d ≥ 1`.
    fn check_domain(&self) -> Result<[f64; 2]> {
        let [a, b] = self.domain;
        if !a.is_finite() {
            return Err(DiscretizeError::NonFinite {
                field: "domain[0]".into(),
                value: a,
            });
        }
        if !b.is_finite() {
            return Err(DiscretizeError::NonFinite {
                field: "domain[1]".into(),
                value: b,
            });
        }
        if a >= b {
            return Err(DiscretizeError::BadDomain {
                field: "domain".into(),
                a,
                b,
            });
        }
        if self.n_d < 1 {
            return Err(DiscretizeError::TooFewElements {
                field: "n_d".into(),
                value: self.n_d,
                min: 1,
            });
        }
        Ok([a, b])
    }

    /// At least one variable; unique non-empty names, valid coefficients and dampings on
    /// `[a, b]`, input names only on inputs, unique input names.
    fn check_variables(&self, a: f64, b: f64) -> Result<()> {
        if self.variables.is_empty() {
            return Err(DiscretizeError::Structure {
                field: "variables".into(),
                reason: "no variables".into(),
            });
        }
        let mut names = std::collections::BTreeSet::new();
        let mut inputs = std::collections::BTreeSet::new();
        for (k, v) in self.variables.iter().enumerate() {
            let f = format!("variables[{k}]");
            if v.name.is_empty() {
                return Err(DiscretizeError::Structure {
                    field: format!("{f}.name"),
                    reason: "empty name".into(),
                });
            }
            if !names.insert(v.name.clone()) {
                return Err(DiscretizeError::Structure {
                    field: format!("{f}.name"),
                    reason: format!("duplicate variable name {:?}", v.name),
                });
            }
            v.coefficient
                .validate(&format!("{f}.coefficient"), a, b, Sign::Positive)?;
            if let Some(d) = &v.damping {
                d.validate(&format!("{f}.damping"), a, b, Sign::NonNegative)?;
            }
            if v.boundary == BoundaryCondition::Homogeneous && v.input_name.is_some() {
                return Err(DiscretizeError::Structure {
                    field: format!("{f}.input_name"),
                    reason: "given but boundary is \"homogeneous\" (no input)".into(),
                });
            }
            if v.boundary == BoundaryCondition::Input {
                let end = match v.kind {
                    VariableKind::Momentum => self.velocity_end,
                    VariableKind::Strain => self.velocity_end.opposite(),
                };
                let name = self.input_name(k, end);
                if !inputs.insert(name.clone()) {
                    return Err(DiscretizeError::Structure {
                        field: format!("{f}.input_name"),
                        reason: format!("duplicate input name {name:?}"),
                    });
                }
            }
        }
        Ok(())
    }

    /// The indices of the strain-like and of the momentum-like variables (as many of each).
    fn kinds(&self) -> Result<(Vec<usize>, Vec<usize>)> {
        let n = self.variables.len();
        let strain: Vec<usize> = (0..n)
            .filter(|&k| self.variables[k].kind == VariableKind::Strain)
            .collect();
        let momentum: Vec<usize> = (0..n)
            .filter(|&k| self.variables[k].kind == VariableKind::Momentum)
            .collect();
        if strain.len() != momentum.len() {
            return Err(DiscretizeError::Structure {
                field: "variables".into(),
                reason: format!(
                    "{} strain-like and {} momentum-like variables: the staggered scheme needs \
                     as many of each",
                    strain.len(),
                    momentum.len()
                ),
            });
        }
        Ok((strain, momentum))
    }

    /// `P₁` symmetric, pairing only strain-like with momentum-like variables, with an
    /// invertible strain × momentum block.
    #[allow(clippy::needless_range_loop)]
    fn check_p1(&self, strain: &[usize], momentum: &[usize]) -> Result<()> {
        let n = self.variables.len();
        check_matrix("p1", &self.p1, n)?;
        for i in 0..n {
            for j in 0..n {
                if self.p1[i][j] != self.p1[j][i] {
                    return Err(DiscretizeError::Structure {
                        field: format!("p1[{i}][{j}]"),
                        reason: format!(
                            "P₁ must be symmetric: P₁[{i}][{j}] = {} ≠ P₁[{j}][{i}] = {}",
                            self.p1[i][j], self.p1[j][i]
                        ),
                    });
                }
                let same_kind = self.variables[i].kind == self.variables[j].kind;
                if same_kind && self.p1[i][j] != 0.0 {
                    return Err(DiscretizeError::Structure {
                        field: format!("p1[{i}][{j}]"),
                        reason: format!(
                            "P₁ may only pair strain-like with momentum-like variables, but it \
                             couples {:?} and {:?} (both {:?})",
                            self.variables[i].name, self.variables[j].name, self.variables[i].kind
                        ),
                    });
                }
            }
        }
        let kmat: Vec<Vec<f64>> = strain
            .iter()
            .map(|&s| momentum.iter().map(|&r| self.p1[s][r]).collect())
            .collect();
        if relative_det(&kmat) < 1e-12 {
            return Err(DiscretizeError::Structure {
                field: "p1".into(),
                reason: "the strain × momentum block of P₁ is singular (P₁ must be invertible)"
                    .into(),
            });
        }
        Ok(())
    }

    /// `P₀` (zero when absent), skew-symmetric to `10⁻¹²` of its scale, returned as its exact
    /// skew part (`P₀[i][j]` and `P₀[j][i]` exact negatives of each other).
    #[allow(clippy::needless_range_loop)]
    fn skew_p0(&self) -> Result<Vec<Vec<f64>>> {
        let n = self.variables.len();
        let Some(p0) = &self.p0 else {
            return Ok(vec![vec![0.0; n]; n]);
        };
        check_matrix("p0", p0, n)?;
        let scale = p0.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs()));
        for i in 0..n {
            for j in 0..n {
                let res = (p0[i][j] + p0[j][i]).abs();
                if res > 1e-12 * scale {
                    return Err(DiscretizeError::Structure {
                        field: format!("p0[{i}][{j}]"),
                        reason: format!(
                            "P₀ must be skew-symmetric: P₀[{i}][{j}] + P₀[{j}][{i}] = {res}"
                        ),
                    });
                }
            }
        }
        Ok((0..n)
            .map(|i| (0..n).map(|j| 0.5 * (p0[i][j] - p0[j][i])).collect())
            .collect())
    }

    /// The name of the input of variable `k` (imposed at `end`).
    pub(crate) fn input_name(&self, k: usize, end: End) -> String {
        let v = &self.variables[k];
        v.input_name
            .clone()
            .unwrap_or_else(|| format!("{}@{}", v.name, end.label()))
    }
}
