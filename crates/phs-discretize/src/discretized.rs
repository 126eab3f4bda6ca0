//! The finite-dimensional PHS produced by the scheme, its output rows, sampling and export.

use std::collections::BTreeMap;

use faer::sparse::SparseColMat;
use faer::Mat;
use phs_core::LinearPhs;
use serde::{Deserialize, Serialize};

use crate::coefficient::{Profile, Sign};
use crate::error::{DiscretizeError, Result};
use crate::sparse::{sparse_entries, sparse_from_triplets, sparse_matvec};
use crate::spec::{End, VariableKind};

/// One PDE variable on its grid: block `offset .. offset + n_d` of the state vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridVariable {
    /// Variable name.
    pub name: String,
    /// Strain-like (half points) or momentum-like (nodes).
    pub kind: VariableKind,
    /// The `n_d` positions ζ_i, increasing.
    pub points: Vec<f64>,
    /// Index of its first state.
    pub offset: usize,
    /// The end where its co-energy is imposed (no grid point there).
    pub imposed_end: End,
}

/// One input (column of `B`): the co-energy of `variable` imposed at `end`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputInfo {
    /// Input name (e.g. `"force@b"`).
    pub name: String,
    /// The variable whose co-energy `(𝓗z)_k(end)` is the input.
    pub variable: String,
    /// Where it is imposed.
    pub end: End,
}

/// What a point-value row evaluates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PointQuantity {
    /// The state density `z_k(ζ)`.
    State,
    /// The co-energy `(𝓗z)_k(ζ)` (a velocity for momentum variables, a force for strains).
    CoEnergy,
}

/// A discretized BC-PHS `ẋ = (J − R)Qx + Bu`, `y = BᵀQx`, `H = ½ xᵀQx` (sparse storage),
/// with the grid layout and named output rows.
///
/// State layout: one block of `n_d` point values per PDE variable, in the variable order of the
/// description (for the beam `x = (x₁ᵈ, x₂ᵈ, x₃ᵈ, x₄ᵈ)` as in the paper, Section III-A).
#[derive(Debug, Clone)]
pub struct Discretized {
    pub(crate) n_d: usize,
    pub(crate) h: f64,
    pub(crate) domain: (f64, f64),
    pub(crate) velocity_end: End,
    pub(crate) variables: Vec<GridVariable>,
    pub(crate) inputs: Vec<InputInfo>,
    pub(crate) j: SparseColMat<usize, f64>,
    pub(crate) r: SparseColMat<usize, f64>,
    pub(crate) q_diag: Vec<f64>,
    pub(crate) b: SparseColMat<usize, f64>,
    pub(crate) outputs: BTreeMap<String, Vec<f64>>,
}

impl Discretized {
    /// Number of elements per variable.
    pub fn n_d(&self) -> usize {
        self.n_d
    }
    /// Grid step `h = 2(b − a)/(2 n_d + 1)`.
    pub fn h(&self) -> f64 {
        self.h
    }
    /// `(a, b)`.
    pub fn domain(&self) -> (f64, f64) {
        self.domain
    }
    /// The end where momentum co-energies (velocities) are imposed.
    pub fn velocity_end(&self) -> End {
        self.velocity_end
    }
    /// State dimension `n = n_vars · n_d`.
    pub fn n(&self) -> usize {
        self.q_diag.len()
    }
    /// Input dimension `m`.
    pub fn m(&self) -> usize {
        self.inputs.len()
    }
    /// The variables and their grids.
    pub fn variables(&self) -> &[GridVariable] {
        &self.variables
    }
    /// The variable called `name`.
    pub fn variable(&self, name: &str) -> Result<&GridVariable> {
        self.variables
            .iter()
            .find(|v| v.name == name)
            .ok_or_else(|| DiscretizeError::UnknownVariable {
                field: "variable".into(),
                name: name.into(),
                known: self
                    .variables
                    .iter()
                    .map(|v| v.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }
    /// The inputs (columns of `B`), in order.
    pub fn inputs(&self) -> &[InputInfo] {
        &self.inputs
    }
    /// Names of the inputs, in column order.
    pub fn input_names(&self) -> Vec<String> {
        self.inputs.iter().map(|i| i.name.clone()).collect()
    }
    /// Structure matrix `J = −Jᵀ` (sparse).
    pub fn j(&self) -> &SparseColMat<usize, f64> {
        &self.j
    }
    /// Dissipation `R = Rᵀ ⪰ 0` (sparse, diagonal).
    pub fn r(&self) -> &SparseColMat<usize, f64> {
        &self.r
    }
    /// Input matrix `B` (sparse).
    pub fn b(&self) -> &SparseColMat<usize, f64> {
        &self.b
    }
    /// Diagonal of `Q = h·diag(𝓗(ζ_i))`.
    pub fn q_diag(&self) -> &[f64] {
        &self.q_diag
    }
    /// `Q` as a sparse diagonal matrix.
    pub fn q(&self) -> SparseColMat<usize, f64> {
        let n = self.n();
        sparse_from_triplets(n, n, (0..n).map(|i| (i, i, self.q_diag[i])).collect())
    }
    /// `A = (J − R)Q` (sparse; `Q` diagonal so no product is formed).
    pub fn a(&self) -> SparseColMat<usize, f64> {
        let n = self.n();
        let mut t = sparse_entries(&self.j);
        t.extend(
            sparse_entries(&self.r)
                .into_iter()
                .map(|(i, j, v)| (i, j, -v)),
        );
        for e in t.iter_mut() {
            e.2 *= self.q_diag[e.1];
        }
        sparse_from_triplets(n, n, t)
    }
    /// `C = BᵀQ`, the collocated output `y = Cx` (sparse, `m × n`).
    pub fn c(&self) -> SparseColMat<usize, f64> {
        let t = sparse_entries(&self.b)
            .into_iter()
            .map(|(i, j, v)| (j, i, v * self.q_diag[i]))
            .collect();
        sparse_from_triplets(self.m(), self.n(), t)
    }
    /// Dense `J`.
    pub fn j_dense(&self) -> Mat<f64> {
        self.j.to_dense()
    }
    /// Dense `R`.
    pub fn r_dense(&self) -> Mat<f64> {
        self.r.to_dense()
    }
    /// Dense `Q`.
    pub fn q_dense(&self) -> Mat<f64> {
        let n = self.n();
        Mat::from_fn(n, n, |i, j| if i == j { self.q_diag[i] } else { 0.0 })
    }
    /// Dense `B`.
    pub fn b_dense(&self) -> Mat<f64> {
        self.b.to_dense()
    }
    /// Dense `A = (J − R)Q`.
    pub fn a_dense(&self) -> Mat<f64> {
        self.a().to_dense()
    }
    /// Dense `C = BᵀQ`.
    pub fn c_dense(&self) -> Mat<f64> {
        self.c().to_dense()
    }
    /// The dense, validated [`LinearPhs`] `(J, R, Q, B)`. Requires at least one input.
    pub fn to_linear_phs(&self) -> Result<LinearPhs> {
        Ok(LinearPhs::new(
            self.j_dense(),
            self.r_dense(),
            self.q_dense(),
            self.b_dense(),
        )?)
    }

    /// `ẋ = (J − R)Qx + Bu` (sparse products).
    ///
    /// # Panics
    /// If `x.len() != n` or `u.len() != m` (a programming error, not user input).
    pub fn rhs(&self, x: &[f64], u: &[f64]) -> Vec<f64> {
        assert_eq!(x.len(), self.n(), "state length");
        assert_eq!(u.len(), self.m(), "input length");
        let e: Vec<f64> = x.iter().zip(&self.q_diag).map(|(x, q)| x * q).collect();
        let mut dx = vec![0.0; self.n()];
        sparse_matvec(&self.j, &e, &mut dx);
        let mut re = vec![0.0; self.n()];
        sparse_matvec(&self.r, &e, &mut re);
        for (d, r) in dx.iter_mut().zip(&re) {
            *d -= r;
        }
        sparse_matvec(&self.b, u, &mut dx);
        dx
    }
    /// Collocated output `y = BᵀQx`.
    ///
    /// # Panics
    /// If `x.len() != n`.
    pub fn output(&self, x: &[f64]) -> Vec<f64> {
        assert_eq!(x.len(), self.n(), "state length");
        let mut y = vec![0.0; self.m()];
        for (i, j, v) in sparse_entries(&self.b) {
            y[j] += v * self.q_diag[i] * x[i];
        }
        y
    }
    /// `H(x) = ½ xᵀQx`.
    pub fn hamiltonian(&self, x: &[f64]) -> f64 {
        0.5 * x
            .iter()
            .zip(&self.q_diag)
            .map(|(x, q)| q * x * x)
            .sum::<f64>()
    }

    /// Energy-density factor `𝓗_k(ζ_i) = Q_ii / h` of state `i`.
    fn hk(&self, i: usize) -> f64 {
        self.q_diag[i] / self.h
    }

    /// Row `c` with `c·x ≈ z_k(ζ)` (or `(𝓗z)_k(ζ)`), by linear interpolation between the two
    /// nearest grid points of the variable (linear extrapolation within the half cell next to
    /// the end where the variable is imposed): second order in `h`.
    pub fn point_row(&self, var: &str, zeta: f64, what: PointQuantity) -> Result<Vec<f64>> {
        let v = self.variable(var)?;
        let (a, b) = self.domain;
        if !zeta.is_finite() || zeta < a - 1e-12 * (b - a) || zeta > b + 1e-12 * (b - a) {
            return Err(DiscretizeError::OutOfRange {
                field: "zeta".into(),
                value: zeta,
                zeta,
                requirement: "inside the domain",
            });
        }
        let mut row = vec![0.0; self.n()];
        let pts = &v.points;
        let nd = pts.len();
        let mut put = |i: usize, w: f64| {
            let s = v.offset + i;
            row[s] += match what {
                PointQuantity::State => w,
                PointQuantity::CoEnergy => w * self.hk(s),
            };
        };
        if nd == 1 {
            put(0, 1.0);
        } else {
            let j = pts
                .partition_point(|&p| p <= zeta)
                .saturating_sub(1)
                .min(nd - 2);
            let t = (zeta - pts[j]) / (pts[j + 1] - pts[j]);
            put(j, 1.0 - t);
            put(j + 1, t);
        }
        Ok(row)
    }

    /// Row `c` with `c·x ≈ ∫_a^b w(ζ) z_k(ζ) dζ`: midpoint rule on the `n_d` cells of width `h`
    /// centred at the grid points, plus the half cell next to the imposed end, evaluated at
    /// its midpoint by linear extrapolation. Exact for linear `w·z_k`; second order in `h`.
    pub fn integral_row(&self, var: &str, weight: &dyn Fn(f64) -> f64) -> Result<Vec<f64>> {
        let v = self.variable(var)?;
        let h = self.h;
        let mut row = vec![0.0; self.n()];
        for (i, &z) in v.points.iter().enumerate() {
            row[v.offset + i] += h * weight(z);
        }
        let nd = v.points.len();
        let (a, b) = self.domain;
        // nearest and next-nearest points to the imposed end, and the half-cell midpoint
        let (near, next, mid) = match v.imposed_end {
            End::Left => (0, 1, a + 0.25 * h),
            End::Right => (nd - 1, nd.wrapping_sub(2), b - 0.25 * h),
        };
        let wm = 0.5 * h * weight(mid);
        if nd == 1 {
            row[v.offset + near] += wm;
        } else {
            row[v.offset + near] += 1.75 * wm;
            row[v.offset + next] -= 0.75 * wm;
        }
        Ok(row)
    }

    /// Samples `z(ζ, 0)` onto the grid: `x_{k,i} = f(name_k, ζ_{k,i})`.
    pub fn sample(&self, f: impl Fn(&str, f64) -> f64) -> Vec<f64> {
        let mut x = vec![0.0; self.n()];
        for v in &self.variables {
            for (i, &z) in v.points.iter().enumerate() {
                x[v.offset + i] = f(&v.name, z);
            }
        }
        x
    }

    /// Samples profiles given by variable name (missing variables are zero). Errors on unknown
    /// names and invalid tables.
    pub fn sample_profiles(&self, profiles: &BTreeMap<String, Profile>) -> Result<Vec<f64>> {
        let (a, b) = self.domain;
        for (name, p) in profiles {
            self.variable(name).map_err(|e| match e {
                DiscretizeError::UnknownVariable { name, known, .. } => {
                    DiscretizeError::UnknownVariable {
                        field: "initial".into(),
                        name,
                        known,
                    }
                }
                other => other,
            })?;
            p.validate(&format!("initial.{name}"), a, b, Sign::Any)?;
        }
        Ok(self.sample(|name, z| profiles.get(name).map_or(0.0, |p| p.eval(z))))
    }

    /// Named output rows (`C_w`, `C_phi`, `C_1`, `C_2`, … depending on the instance).
    pub fn outputs(&self) -> &BTreeMap<String, Vec<f64>> {
        &self.outputs
    }
    /// The output row called `name`.
    pub fn output_row(&self, name: &str) -> Option<&[f64]> {
        self.outputs.get(name).map(|v| v.as_slice())
    }
    /// Adds (or replaces) a named output row; errors if its length is not `n`.
    pub fn insert_output(&mut self, name: &str, row: Vec<f64>) -> Result<()> {
        if row.len() != self.n() {
            return Err(DiscretizeError::Structure {
                field: format!("outputs.{name}"),
                reason: format!("row has {} entries, expected {}", row.len(), self.n()),
            });
        }
        self.outputs.insert(name.to_string(), row);
        Ok(())
    }
}

/// The JSON export of a [`Discretized`] model: every matrix as a row-major nested array.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExportedModel {
    /// `J`.
    #[serde(rename = "J")]
    pub j: Vec<Vec<f64>>,
    /// `R`.
    #[serde(rename = "R")]
    pub r: Vec<Vec<f64>>,
    /// `Q`.
    #[serde(rename = "Q")]
    pub q: Vec<Vec<f64>>,
    /// `B`.
    #[serde(rename = "B")]
    pub b: Vec<Vec<f64>>,
    /// `A = (J − R)Q`.
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    /// `C = BᵀQ`.
    #[serde(rename = "C")]
    pub c: Vec<Vec<f64>>,
    /// Elements per variable.
    pub n_d: usize,
    /// Grid step.
    pub h: f64,
    /// `[a, b]`.
    pub domain: [f64; 2],
    /// Input names (columns of `B`).
    pub inputs: Vec<String>,
    /// Variable names, in state-block order.
    pub variables: Vec<String>,
    /// Named output rows, each a `1 × n` nested array (e.g. `"C_w"`).
    #[serde(flatten)]
    pub outputs: BTreeMap<String, Vec<Vec<f64>>>,
}

impl ExportedModel {
    /// Builds the export (dense copies of every matrix).
    pub fn new(d: &Discretized) -> Self {
        let rows = |m: Mat<f64>| phs_core::dense::to_rows(m.as_ref());
        Self {
            j: rows(d.j_dense()),
            r: rows(d.r_dense()),
            q: rows(d.q_dense()),
            b: rows(d.b_dense()),
            a: rows(d.a_dense()),
            c: rows(d.c_dense()),
            n_d: d.n_d(),
            h: d.h(),
            domain: [d.domain().0, d.domain().1],
            inputs: d.input_names(),
            variables: d.variables().iter().map(|v| v.name.clone()).collect(),
            outputs: d
                .outputs()
                .iter()
                .map(|(k, v)| (k.clone(), vec![v.clone()]))
                .collect(),
        }
    }
}
