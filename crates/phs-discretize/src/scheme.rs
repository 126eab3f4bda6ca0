//! The staggered-grid structure-preserving finite-difference scheme (Trenchant, Ramirez,
//! Le Gorrec, Kotyczka, JCP 373, 2018) for the class of [`BcPhsSpec`].
//!
//! With `h = 2(b − a)/(2n_d + 1)`, and the velocity end at `a` (the mirror case is analogous):
//!
//! * momentum variables `p_r` live at the nodes `ζ = a + k h`, `k = 1..n_d` (node 0 is the
//!   velocity end, where `e_p(a)` is imposed);
//! * strain variables `q_s` live at the half points `ζ = a + (i − ½) h`, `i = 1..n_d`
//!   (half point `n_d + ½` is `b`, where `e_q(b)` is imposed).
//!
//! With co-energies `e = 𝓗 z` at the points, `K = P₁[q, p]`, `P₀ = [[P_qq, P_qp], [P_pq, P_pp]]`,
//!
//! ```text
//! ż_q,i = K (e_p,i − e_p,i−1)/h + P_qp (e_p,i + e_p,i−1)/2 + P_qq e_q,i  − d_q e_q,i
//! ż_p,k = Kᵀ(e_q,k+½ − e_q,k−½)/h + P_pq (e_q,k−½ + e_q,k+½)/2 + P_pp e_p,k − d_p e_p,k
//! ```
//!
//! i.e. `ẋ = 𝒥 e + B u` with `𝒥` skew (the p-rows are minus the transpose of the q-rows, and
//! `P_pq = −P_qpᵀ`). With the state `x` = point values of `z` and `Q = h·diag(𝓗(ζ_i))`
//! (so that `½ xᵀQx` is the midpoint quadrature of `H = ½∫ zᵀ𝓗z`), `e = Qx/h`, hence
//! `J = 𝒥/h`, `R = diag(d(ζ_i))/h`, and `B` collects the coefficients of the imposed boundary
//! co-energies. Then `dH/dt = −(Qx)ᵀR(Qx) + uᵀy` with `y = BᵀQx`, exactly.

use std::collections::BTreeMap;

use crate::discretized::{Discretized, GridVariable, InputInfo};
use crate::error::{DiscretizeError, Result};
use crate::sparse::sparse_from_triplets;
use crate::spec::{BcPhsSpec, BoundaryCondition, End, Normalized, VariableKind};

/// A neighbour of a grid point on the other (staggered) grid.
#[derive(Clone, Copy)]
enum Nbr {
    Interior(usize),
    Boundary,
}

/// The two staggered grids. Velocity end at `a`: `p_k` at `a + (k+1)h`, `q_i` at `a + (i+½)h`;
/// velocity end at `b`: `q_i` at `a + (i+1)h`, `p_k` at `a + (k+½)h` (indices 0-based).
struct Grid {
    nd: usize,
    h: f64,
    vel: End,
    p_points: Vec<f64>,
    q_points: Vec<f64>,
}

impl Grid {
    /// The grids of `[a, b]` with `n_d` points each, `h = 2(b − a)/(2n_d + 1)`.
    fn new(a: f64, b: f64, nd: usize, vel: End) -> Result<Self> {
        let h = 2.0 * (b - a) / (2.0 * nd as f64 + 1.0);
        if h <= 0.0 || !h.is_finite() {
            return Err(DiscretizeError::BadDomain {
                field: "domain".into(),
                a,
                b,
            });
        }
        let (p_points, q_points): (Vec<f64>, Vec<f64>) = match vel {
            End::Left => (
                (0..nd).map(|k| a + (k as f64 + 1.0) * h).collect(),
                (0..nd).map(|i| a + (i as f64 + 0.5) * h).collect(),
            ),
            End::Right => (
                (0..nd).map(|k| a + (k as f64 + 0.5) * h).collect(),
                (0..nd).map(|i| a + (i as f64 + 1.0) * h).collect(),
            ),
        };
        Ok(Grid {
            nd,
            h,
            vel,
            p_points,
            q_points,
        })
    }

    /// `(left, right)` p-neighbours of `q_i`.
    fn q_nbrs(&self, i: usize) -> (Nbr, Nbr) {
        match self.vel {
            End::Left => (
                if i == 0 {
                    Nbr::Boundary
                } else {
                    Nbr::Interior(i - 1)
                },
                Nbr::Interior(i),
            ),
            End::Right => (
                Nbr::Interior(i),
                if i + 1 == self.nd {
                    Nbr::Boundary
                } else {
                    Nbr::Interior(i + 1)
                },
            ),
        }
    }

    /// `(left, right)` q-neighbours of `p_k`.
    fn p_nbrs(&self, k: usize) -> (Nbr, Nbr) {
        match self.vel {
            End::Left => (
                Nbr::Interior(k),
                if k + 1 == self.nd {
                    Nbr::Boundary
                } else {
                    Nbr::Interior(k + 1)
                },
            ),
            End::Right => (
                if k == 0 {
                    Nbr::Boundary
                } else {
                    Nbr::Interior(k - 1)
                },
                Nbr::Interior(k),
            ),
        }
    }

    /// State index of point `i` of variable `var`.
    fn idx(&self, var: usize, i: usize) -> usize {
        var * self.nd + i
    }
}

/// The state's variables on their grids, with the end where each co-energy is imposed.
fn grid_variables(spec: &BcPhsSpec, grid: &Grid) -> Vec<GridVariable> {
    spec.variables
        .iter()
        .enumerate()
        .map(|(k, v)| GridVariable {
            name: v.name.clone(),
            kind: v.kind,
            points: match v.kind {
                VariableKind::Momentum => grid.p_points.clone(),
                VariableKind::Strain => grid.q_points.clone(),
            },
            offset: k * grid.nd,
            imposed_end: match v.kind {
                VariableKind::Momentum => grid.vel,
                VariableKind::Strain => grid.vel.opposite(),
            },
        })
        .collect()
}

/// The inputs (end `a` first, then end `b`, each in variable order) and the input column of
/// each variable whose imposed co-energy is an input.
fn boundary_inputs(
    spec: &BcPhsSpec,
    variables: &[GridVariable],
) -> (Vec<InputInfo>, BTreeMap<usize, usize>) {
    let mut inputs: Vec<InputInfo> = Vec::new();
    let mut input_col: BTreeMap<usize, usize> = BTreeMap::new();
    for end in [End::Left, End::Right] {
        for (k, v) in spec.variables.iter().enumerate() {
            if v.boundary == BoundaryCondition::Input && variables[k].imposed_end == end {
                input_col.insert(k, inputs.len());
                inputs.push(InputInfo {
                    name: spec.input_name(k, end),
                    variable: v.name.clone(),
                    end,
                });
            }
        }
    }
    (inputs, input_col)
}

/// `(row, column, value)` entries of a sparse matrix.
type Triplets = Vec<(usize, usize, f64)>;

/// Triplets of `J = 𝒥/h` and `B`.
struct Interconnection {
    jt: Triplets,
    bt: Triplets,
}

/// The q-rows' coupling to the p-grid (`K (e_p,i − e_p,i−1)/h + P_qp (e_p,i + e_p,i−1)/2`);
/// the p-rows get minus the transpose (exact skew symmetry), and a boundary neighbour that
/// is an input contributes to `B`.
fn staggered_couplings(
    nz: &Normalized,
    grid: &Grid,
    input_col: &BTreeMap<usize, usize>,
    out: &mut Interconnection,
) {
    let inv_h = 1.0 / grid.h;
    for &s in &nz.strain {
        for &r in &nz.momentum {
            let kk = nz.p1[s][r];
            let pqp = nz.p0[s][r];
            if kk == 0.0 && pqp == 0.0 {
                continue;
            }
            // coefficient of e_p at the left / right neighbour of q_i in ż_q,i
            let c_left = -kk * inv_h + 0.5 * pqp;
            let c_right = kk * inv_h + 0.5 * pqp;
            for i in 0..grid.nd {
                let (l, rr) = grid.q_nbrs(i);
                for (nbr, c) in [(l, c_left), (rr, c_right)] {
                    match nbr {
                        Nbr::Interior(k) => {
                            let v = c * inv_h;
                            out.jt.push((grid.idx(s, i), grid.idx(r, k), v));
                            out.jt.push((grid.idx(r, k), grid.idx(s, i), -v));
                        }
                        Nbr::Boundary => {
                            if let Some(&col) = input_col.get(&r) {
                                out.bt.push((grid.idx(s, i), col, c));
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Boundary terms of the p-rows: the imposed strain co-energies at the force end.
fn force_end_inputs(
    nz: &Normalized,
    grid: &Grid,
    input_col: &BTreeMap<usize, usize>,
    out: &mut Interconnection,
) {
    let inv_h = 1.0 / grid.h;
    for &r in &nz.momentum {
        for &s in &nz.strain {
            let Some(&col) = input_col.get(&s) else {
                continue;
            };
            let kk = nz.p1[s][r];
            let ppq = nz.p0[r][s];
            let c_left = -kk * inv_h + 0.5 * ppq;
            let c_right = kk * inv_h + 0.5 * ppq;
            for k in 0..grid.nd {
                let (l, rr) = grid.p_nbrs(k);
                if let Nbr::Boundary = l {
                    out.bt.push((grid.idx(r, k), col, c_left));
                }
                if let Nbr::Boundary = rr {
                    out.bt.push((grid.idx(r, k), col, c_right));
                }
            }
        }
    }
}

/// Same-grid couplings `P_qq`, `P_pp` (diagonal in space).
fn same_grid_couplings(nz: &Normalized, grid: &Grid, out: &mut Interconnection) {
    let inv_h = 1.0 / grid.h;
    for group in [&nz.strain, &nz.momentum] {
        for &s in group {
            for &s2 in group {
                let c = nz.p0[s][s2];
                if s != s2 && c != 0.0 {
                    for i in 0..grid.nd {
                        out.jt.push((grid.idx(s, i), grid.idx(s2, i), c * inv_h));
                    }
                }
            }
        }
    }
}

/// `Q = h·diag(𝓗(ζ_i))` and the triplets of `R = diag(d(ζ_i))/h`; errors on a non-positive or
/// non-finite `𝓗` entry, naming the variable and the point.
fn energy_and_damping(
    spec: &BcPhsSpec,
    variables: &[GridVariable],
    grid: &Grid,
) -> Result<(Vec<f64>, Triplets)> {
    let (h, nd) = (grid.h, grid.nd);
    let inv_h = 1.0 / h;
    let mut q_diag = vec![0.0; spec.variables.len() * nd];
    let mut rt: Triplets = Vec::new();
    for (k, v) in spec.variables.iter().enumerate() {
        for (i, &z) in variables[k].points.iter().enumerate() {
            let c = v.coefficient.eval(z);
            let hk = if v.reciprocal { 1.0 / c } else { c };
            q_diag[grid.idx(k, i)] = h * hk;
            if let Some(d) = &v.damping {
                let dv = d.eval(z);
                if dv != 0.0 {
                    rt.push((grid.idx(k, i), grid.idx(k, i), dv * inv_h));
                }
            }
        }
    }
    for (i, q) in q_diag.iter().enumerate() {
        if !(q.is_finite() && *q > 0.0) {
            return Err(DiscretizeError::OutOfRange {
                field: format!("variables[{}].coefficient", i / nd),
                value: *q / h,
                zeta: variables[i / nd].points[i % nd],
                requirement: "positive and finite (as 𝓗 entry)",
            });
        }
    }
    Ok((q_diag, rt))
}

/// Discretizes a validated-on-the-fly [`BcPhsSpec`]: the grids, the variables and inputs, the
/// interconnection `J` and input `B`, then `Q` and `R` from the coefficients.
pub fn discretize(spec: &BcPhsSpec) -> Result<Discretized> {
    let nz = spec.normalize()?;
    let grid = Grid::new(nz.a, nz.b, nz.n_d, spec.velocity_end)?;
    let n = spec.variables.len() * grid.nd;
    let variables = grid_variables(spec, &grid);
    let (inputs, input_col) = boundary_inputs(spec, &variables);
    let m = inputs.len();
    let nv = spec.variables.len();
    let mut ic = Interconnection {
        jt: Vec::with_capacity(nv * nv * grid.nd * 4),
        bt: Vec::new(),
    };
    staggered_couplings(&nz, &grid, &input_col, &mut ic);
    force_end_inputs(&nz, &grid, &input_col, &mut ic);
    same_grid_couplings(&nz, &grid, &mut ic);
    let (q_diag, rt) = energy_and_damping(spec, &variables, &grid)?;
    Ok(Discretized {
        n_d: grid.nd,
        h: grid.h,
        domain: (nz.a, nz.b),
        velocity_end: grid.vel,
        variables,
        inputs,
        j: sparse_from_triplets(n, n, ic.jt),
        r: sparse_from_triplets(n, n, rt),
        q_diag,
        b: sparse_from_triplets(n, m, ic.bt),
        outputs: BTreeMap::new(),
    })
}
