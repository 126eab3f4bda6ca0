//! Nonlinear plants: any [`NonlinearPhs`] with named states through the pipeline.
//!
//! A [`NonlinearPlant`] is the model, its state names and its operating point `(x*, u*, y*)`.
//! From it come the design model (the linearization `(J(x*), R(x*), ∇²H(x*), g(x*))`, with one
//! output row `C_NAME` per state and one row per named output), the refusal when the energy is
//! not positive definite at `x*` ([`Refusal`]), the recorded signals of a closed-loop simulation
//! (each state by name, its estimate `NAME_hat`, `u`, `y`, `H`) and the settling target of each
//! signal, derived from the equilibrium (`x*_i`, `u*`, `y*`, `H(x*)`) unless the config gives
//! `settle_target`.
//!
//! Two sources build one: the built-in MEMS (`[model.mems]`, its equilibrium in closed form) and
//! an expression model (`[model.nonlinear]`, [`phs_expr::ExprPhs`], its equilibrium by Newton's
//! method with exact Jacobians, [`phs_core::nonlinear::equilibrium`]).

use std::collections::BTreeMap;
use std::fmt;
use std::sync::Arc;

use faer::Mat;
use phs_core::nonlinear::{
    energy_definiteness, equilibrium, linearize, EquilibriumSpec, NewtonOptions as EqOptions,
    NonlinearPhs,
};
use phs_expr::{ExprError, ExprPhs, ModelSpec, Value};
use phs_sim::{
    ControlLaw, NewtonOptions, NonlinearClosedLoop, Observer, OperatingPoint, Probe, ProbeKind,
    Recording, Reference, Trajectory,
};
use serde::{Deserialize, Serialize};

use crate::config::{
    InitialState, MemsConfig, NonlinearConfig, ObserverInit, SimulationConfig, ValueConfig,
};
use crate::error::{invalid, PipelineError};
use crate::loaded::{err, located, LoadedConfig};
use phs_examples::mems::{Mems, MemsParams};

/// The linear PHS of a nonlinear plant at its operating point and its named output rows (k×n
/// each).
#[derive(Debug, Clone)]
pub struct Linearization {
    /// `(J(x*), R(x*), ∇²H(x*), g(x*))`.
    pub phs: phs_core::LinearPhs,
    /// `C_NAME` per state, then the named outputs.
    pub outputs: BTreeMap<String, Mat<f64>>,
}

/// Why the paper's method does not apply at the operating point: `∇²H(x*)` is not positive
/// definite, so the linearization is not a PHS with `Q ≻ 0` and (by the inertia argument of
/// docs/reproduction.md) no passive controller can make it asymptotically stable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Refusal {
    /// The smallest eigenvalue of `∇²H(x*)`.
    pub eigenvalue: f64,
    /// Its unit eigenvector, by state name.
    pub direction: Vec<(String, f64)>,
    /// Every eigenvalue, ascending.
    pub eigenvalues: Vec<f64>,
    /// `x*` by state name.
    pub x: Vec<(String, f64)>,
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let dir: Vec<String> = self
            .direction
            .iter()
            .map(|(n, v)| format!("{v:+.4} {n}"))
            .collect();
        let at: Vec<String> = self
            .x
            .iter()
            .map(|(n, v)| format!("{n} = {v:.6e}"))
            .collect();
        let ev: Vec<String> = self
            .eigenvalues
            .iter()
            .map(|v| format!("{v:.4e}"))
            .collect();
        write!(
            f,
            "refused: the energy is not positive definite at the operating point ({}): \
             ∇²H(x*) has eigenvalue {:.4e} along the state direction ({}) (eigenvalues {}); \
             the paper's method needs a positive definite energy Q = ∇²H(x*) ≻ 0 at the \
             operating point (its controllers are passive PHS, and a closed loop with energy \
             blkdiag(Q, Q_c) of this inertia keeps an eigenvalue with Re ≥ 0), so no controller \
             is designed",
            at.join(", "),
            self.eigenvalue,
            dir.join(" "),
            ev.join(", ")
        )
    }
}

/// A nonlinear plant with named states at its operating point.
#[derive(Clone)]
pub struct NonlinearPlant {
    /// The model.
    pub model: Arc<dyn NonlinearPhs>,
    /// State names.
    pub states: Vec<String>,
    /// `x*`.
    pub x: Vec<f64>,
    /// `u*`.
    pub u: Vec<f64>,
    /// `y* = g(x*)ᵀ∇H(x*)`.
    pub y: Vec<f64>,
    /// State scales of the simulation's Newton steps.
    pub newton_scales: Vec<f64>,
    /// Named outputs: (name, gradient row at `x*`, value at `x*`).
    pub outputs: Vec<(String, Vec<f64>, f64)>,
    /// The expression model, whose named outputs are evaluated on the recorded states
    /// (`None` for the MEMS, which has none).
    pub expr: Option<Arc<ExprPhs>>,
    /// The config table of the model (`model.mems`, `model.nonlinear`).
    pub key: &'static str,
}

impl fmt::Debug for NonlinearPlant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("NonlinearPlant")
            .field("key", &self.key)
            .field("states", &self.states)
            .field("x", &self.x)
            .field("u", &self.u)
            .field("y", &self.y)
            .finish_non_exhaustive()
    }
}

/// `y* = g(x*)ᵀ∇H(x*)`.
fn output_at(model: &dyn NonlinearPhs, x: &[f64]) -> Vec<f64> {
    model.output(x)
}

impl NonlinearPlant {
    /// The built-in MEMS of `[model.mems]`: its closed-form equilibrium at `q*`, checked against
    /// the printed values of `expect`; Newton scales `(q*, √(m k₁) q*, Q*)`.
    pub fn from_mems(loaded: &LoadedConfig, c: &MemsConfig) -> Result<Self, PipelineError> {
        let params = MemsParams {
            k1: c.k1,
            k2: c.k2,
            m: c.m,
            epsilon: c.epsilon,
            a_s: c.a_s,
            q_max: c.q_max,
            b: c.b,
            r: c.r,
        };
        let mems = Mems::new(params).map_err(|e| err(loaded, "model.mems", e.to_string()))?;
        let eq = mems
            .equilibrium(c.q_eq)
            .map_err(|e| err(loaded, "model.mems.q_eq", e.to_string()))?;
        if let Some(x) = &c.expect {
            for (field, printed, got) in [
                ("Q_eq", x.q_charge, eq.x[2]),
                ("u_eq", x.u_eq, eq.u),
                ("y_eq", x.y_eq, eq.y),
            ] {
                if let Some(p) = printed {
                    if (got - p).abs() > x.rtol * p.abs() {
                        return Err(err(
                            loaded,
                            &format!("model.mems.expect.{field}"),
                            format!(
                                "the computed value {got:.6e} differs from {p:.6e} by more \
                                 than rtol = {:e}",
                                x.rtol
                            ),
                        ));
                    }
                }
            }
        }
        let newton_scales = vec![eq.x[0], (c.m * c.k1).sqrt() * eq.x[0], eq.x[2]];
        Ok(NonlinearPlant {
            model: Arc::new(mems),
            states: ["q", "p", "Q"].map(String::from).to_vec(),
            x: eq.x.to_vec(),
            u: vec![eq.u],
            y: vec![eq.y],
            newton_scales,
            outputs: Vec::new(),
            expr: None,
            key: "model.mems",
        })
    }

    /// An expression model of `[model.nonlinear]`: parsed and differentiated
    /// ([`ExprPhs::new`]), its equilibrium solved by Newton's method and checked (domain, `J`
    /// skew, `R ⪰ 0`) at `x*`.
    pub fn from_config(loaded: &LoadedConfig, c: &NonlinearConfig) -> Result<Self, PipelineError> {
        const KEY: &str = "model.nonlinear";
        let spec = model_spec(c);
        let model = ExprPhs::new(&spec).map_err(|e| expr_err(loaded, &e))?;
        let n = c.states.len();
        let (spec_eq, x0) = equilibrium_spec(loaded, c)?;
        model
            .check_at(&x0)
            .map_err(|e| expr_err_at(loaded, &e, "at the initial guess of the equilibrium"))?;
        let u0 = c.equilibrium.input_guess.clone();
        if let Some(u) = &u0 {
            if u.len() != model.m() {
                return Err(err(
                    loaded,
                    &format!("{KEY}.equilibrium.input_guess"),
                    format!("has {} entries, g has {} columns", u.len(), model.m()),
                ));
            }
        }
        let opts = EqOptions {
            state_scale: c.scale.clone(),
            ..EqOptions::default()
        };
        phs_expr::clear_fault();
        let eq = equilibrium(&model, &spec_eq, &x0, u0.as_deref(), &opts).map_err(|e| {
            let hints = equilibrium_hints(&model, &spec_eq, &x0, u0.as_deref());
            err(loaded, &format!("{KEY}.equilibrium"), format!("{e}{hints}"))
        })?;
        model
            .check_at(&eq.x)
            .map_err(|e| expr_err_at(loaded, &e, "at the equilibrium"))?;
        let newton_scales = match &c.scale {
            Some(s) => s.clone(),
            None => default_scales(loaded, &model, &c.states, &eq.x)?,
        };
        let values = model
            .outputs_at(&eq.x)
            .map_err(|e| expr_err_at(loaded, &e, "at the equilibrium"))?;
        let outputs = model
            .output_names()
            .into_iter()
            .zip(model.output_gradients(&eq.x))
            .zip(values)
            .map(|((name, row), v)| (name, row, v))
            .collect();
        let y = output_at(&model, &eq.x);
        debug_assert_eq!(eq.x.len(), n);
        let model = Arc::new(model);
        Ok(NonlinearPlant {
            expr: Some(model.clone()),
            model,
            states: c.states.clone(),
            x: eq.x,
            u: eq.u,
            y,
            newton_scales,
            outputs,
            key: KEY,
        })
    }

    /// `Some` when `∇²H(x*)` is not positive definite (the check of
    /// [`phs_core::nonlinear::linearize`], with the direction named by state).
    pub fn refusal(&self) -> Result<Option<Refusal>, PipelineError> {
        let d = energy_definiteness(self.model.as_ref(), &self.x)?;
        if d.is_positive_definite() {
            return Ok(None);
        }
        let named = |v: &[f64]| {
            self.states
                .iter()
                .cloned()
                .zip(v.iter().copied())
                .collect::<Vec<_>>()
        };
        Ok(Some(Refusal {
            eigenvalue: d.eigenvalues[0],
            direction: named(&d.min_direction),
            eigenvalues: d.eigenvalues,
            x: named(&self.x),
        }))
    }

    /// The linearization at `x*` with its output rows `C_NAME` (one per state) and one row per
    /// named output: the design model of [`crate::model`]. Refused (an error naming the
    /// direction) when `∇²H(x*)` is not positive definite.
    pub fn linearization(&self, loaded: &LoadedConfig) -> Result<Linearization, PipelineError> {
        if let Some(r) = self.refusal().map_err(|e| located(loaded, self.key, e))? {
            return Err(err(loaded, self.key, r.to_string()));
        }
        let phs = linearize(self.model.as_ref(), &self.x)
            .map_err(|e| err(loaded, self.key, e.to_string()))?;
        let n = self.states.len();
        let mut outputs = BTreeMap::new();
        for (i, name) in self.states.iter().enumerate() {
            outputs.insert(
                format!("C_{name}"),
                Mat::from_fn(1, n, |_, j| if i == j { 1.0 } else { 0.0 }),
            );
        }
        for (name, row, _) in &self.outputs {
            outputs.insert(name.clone(), Mat::from_fn(1, n, |_, j| row[j]));
        }
        Ok(Linearization { phs, outputs })
    }

    /// `x(0)` of `[simulation]` (see [`NonlinearPlant::initial_state_at`]).
    pub fn initial_state(
        &self,
        loaded: &LoadedConfig,
        sim: &SimulationConfig,
    ) -> Result<Vec<f64>, PipelineError> {
        self.initial_state_at(loaded, &sim.initial_state, "simulation.initial_state")
    }

    /// `x(0)` of the initial state `init` at config key `ipath`: `equilibrium_scale = [s…]`
    /// (`x(0) = diag(s) x*`) or `values = [...]`, inside the model's domain.
    pub fn initial_state_at(
        &self,
        loaded: &LoadedConfig,
        init: &InitialState,
        ipath: &str,
    ) -> Result<Vec<f64>, PipelineError> {
        let n = self.states.len();
        let x0: Vec<f64> = match init {
            InitialState::EquilibriumScale(sc) if sc.len() == n => {
                (0..n).map(|i| sc[i] * self.x[i]).collect()
            }
            InitialState::Values(v) if v.len() == n => v.clone(),
            _ => {
                return Err(err(
                    loaded,
                    ipath,
                    format!(
                        "a nonlinear model needs `equilibrium_scale = [...]` or `values = [...]` \
                         with {n} entries ({})",
                        self.states.join(", ")
                    ),
                ))
            }
        };
        self.model
            .check_state(&x0)
            .map_err(|e| err(loaded, ipath, e.to_string()))?;
        Ok(x0)
    }

    /// The recorded signals: each state, its estimate `NAME_hat` (`x̂ = x* + δx̂`), then the
    /// inputs, outputs and the energy (`io` adds them).
    pub fn recording(&self, every: usize, io: impl Fn(Recording, usize) -> Recording) -> Recording {
        let n = self.states.len();
        let mut rec = Recording::new(every);
        for (i, nm) in self.states.iter().enumerate() {
            rec = rec.with(Probe::new(nm.clone(), ProbeKind::PlantState(i)));
            let row: Vec<f64> = (0..n).map(|j| if i == j { 1.0 } else { 0.0 }).collect();
            rec = rec.with(Probe::observer(format!("{nm}_hat"), row, self.x[i]));
        }
        io(rec, self.u.len())
    }

    /// The value signal `name` settles to at the equilibrium: `x*_i` for a state or its estimate,
    /// `u*`, `y*` (`u`/`y`, or `u0`, `y1`, … for several ports), `H(x*)`; `explicit` wins.
    /// An unknown signal is an error (never a silent 0).
    pub fn settle_target(&self, name: &str, explicit: Option<f64>) -> Result<f64, PipelineError> {
        if let Some(t) = explicit {
            return Ok(t);
        }
        let base = name.strip_suffix("_hat").unwrap_or(name);
        if let Some(i) = self.states.iter().position(|s| s == base) {
            return Ok(self.x[i]);
        }
        let port = |prefix: &str, v: &[f64]| -> Option<f64> {
            let rest = name.strip_prefix(prefix)?;
            if rest.is_empty() && v.len() == 1 {
                return Some(v[0]);
            }
            rest.parse::<usize>().ok().and_then(|j| v.get(j).copied())
        };
        if let Some(v) = port("u", &self.u).or_else(|| port("y", &self.y)) {
            return Ok(v);
        }
        if name == "H" {
            return Ok(self.model.hamiltonian(&self.x));
        }
        Err(invalid(format!(
            "no equilibrium value for the signal `{name}` (states: {}; u, y, H): give \
             `settle_target = …` in [simulation]",
            self.states.join(", ")
        )))
    }

    /// The initial observer deviation: `δx̂(0) = 0` (`equilibrium`) or `−x*` (`zero`).
    pub fn observer_initial(&self, init: ObserverInit) -> Vec<f64> {
        match init {
            ObserverInit::Equilibrium => vec![0.0; self.states.len()],
            ObserverInit::Zero => self.x.iter().map(|v| -v).collect(),
        }
    }

    /// The nonlinear closed loop in deviation coordinates around `(x*, u*, y*)`, simulated.
    #[allow(clippy::too_many_arguments)]
    pub fn simulate(
        &self,
        observer: Observer,
        law: &ControlLaw,
        dt: f64,
        x0: &[f64],
        dxh0: &[f64],
        n_steps: usize,
        rec: &Recording,
    ) -> Result<Trajectory, PipelineError> {
        let model = self.model.as_ref();
        let op = OperatingPoint::from_model(model, self.x.clone(), self.u.clone())?;
        let opts = NewtonOptions {
            scales: Some(self.newton_scales.clone()),
            observer_scales: Some(self.newton_scales.clone()),
            ..Default::default()
        };
        let lp = NonlinearClosedLoop::new(model, observer, law, op, dt, opts)?;
        phs_expr::clear_fault();
        let mut traj = lp
            .simulate(x0, dxh0, n_steps, &Reference::Zero, rec)
            .map_err(|e| match phs_expr::take_fault() {
                // An expression evaluated to NaN or ∞ in the Newton steps: name it.
                Some(f) => invalid(format!(
                    "{e}; the last expression that could not be evaluated: {} ({f})",
                    expr_path(&f)
                )),
                None => e.into(),
            })?;
        self.add_named_outputs(&mut traj)?;
        Ok(traj)
    }

    /// Appends each named output `NAME` of an expression model, evaluated on the recorded
    /// plant states, and its estimate `NAME_hat`, evaluated on the recorded estimates `x̂`.
    fn add_named_outputs(&self, traj: &mut phs_sim::Trajectory) -> Result<(), PipelineError> {
        let Some(expr) = &self.expr else {
            return Ok(());
        };
        if self.outputs.is_empty() {
            return Ok(());
        }
        let columns = |suffix: &str| -> Option<Vec<&[f64]>> {
            self.states
                .iter()
                .map(|nm| traj.signal(&format!("{nm}{suffix}")))
                .collect()
        };
        let mut added = Vec::new();
        for suffix in ["", "_hat"] {
            let Some(cols) = columns(suffix) else {
                continue;
            };
            let len = cols.first().map_or(0, |c| c.len());
            let mut values = vec![Vec::with_capacity(len); self.outputs.len()];
            let mut x = vec![0.0; self.states.len()];
            for k in 0..len {
                for (xi, c) in x.iter_mut().zip(&cols) {
                    *xi = c[k];
                }
                let v = expr.outputs_at(&x).map_err(|e| {
                    invalid(format!(
                        "a named output at the recorded state{suffix} of sample {k}: {e}"
                    ))
                })?;
                for (col, v) in values.iter_mut().zip(v) {
                    col.push(v);
                }
            }
            for ((name, ..), col) in self.outputs.iter().zip(values) {
                added.push((format!("{name}{suffix}"), col));
            }
        }
        traj.signals.extend(added);
        Ok(())
    }
}

/// The [`Refusal`] of a config whose model is nonlinear and whose energy is not positive
/// definite at the operating point (`None` for every other config).
pub fn refusal_of(loaded: &LoadedConfig) -> Result<Option<Refusal>, PipelineError> {
    use crate::config::ModelConfig;
    let plant = match &loaded.config.model {
        ModelConfig::Mems(c) => NonlinearPlant::from_mems(loaded, c)?,
        ModelConfig::Nonlinear(c) => NonlinearPlant::from_config(loaded, c)?,
        _ => return Ok(None),
    };
    plant.refusal().map_err(|e| located(loaded, plant.key, e))
}

fn value(v: &ValueConfig) -> Value {
    match v {
        ValueConfig::Number(x) => Value::Number(*x),
        ValueConfig::Expr(s) => Value::Expr(s.clone()),
    }
}

fn rows(m: &[Vec<ValueConfig>]) -> Vec<Vec<Value>> {
    m.iter().map(|r| r.iter().map(value).collect()).collect()
}

fn model_spec(c: &NonlinearConfig) -> ModelSpec {
    ModelSpec {
        states: c.states.clone(),
        parameters: c
            .parameters
            .iter()
            .map(|(k, v)| (k.clone(), value(v)))
            .collect(),
        hamiltonian: c.hamiltonian.clone(),
        j: rows(&c.j),
        r: rows(&c.r),
        g: rows(&c.g),
        outputs: c
            .outputs
            .iter()
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect(),
        positive: c.positive.clone(),
        scale: c.scale.clone(),
        limits: phs_expr::Limits::DEFAULT,
    }
}

/// The config key of an expression error: `model.nonlinear.KEY` (`parameters.NAME`,
/// `outputs.NAME` for those tables).
fn expr_path(e: &ExprError) -> String {
    let item = e.item();
    match e.key() {
        k @ ("parameters" | "outputs") if item.starts_with(k) && !item.contains('[') => {
            format!("model.nonlinear.{item}")
        }
        k => format!("model.nonlinear.{k}"),
    }
}

fn expr_err(loaded: &LoadedConfig, e: &ExprError) -> PipelineError {
    err(loaded, &expr_path(e), e.to_string())
}

fn expr_err_at(loaded: &LoadedConfig, e: &ExprError, when: &str) -> PipelineError {
    err(loaded, &expr_path(e), format!("{e} ({when})"))
}

/// What the user can change when the equilibrium's Newton iteration fails, from the model at
/// the initial guess `(x0, u0)`: the last expression that could not be evaluated (NaN or ∞),
/// the unknowns that do not enter `f` (a zero column of `∂f/∂(x_free, u)`, e.g. an input whose
/// column of `g` is zero), the components of `f` that no unknown moves, the residual there,
/// and the parameters. One paragraph, starting with `"; "`.
fn equilibrium_hints(
    model: &ExprPhs,
    spec: &EquilibriumSpec,
    x0: &[f64],
    u0: Option<&[f64]>,
) -> String {
    let (n, m) = (model.n(), model.m());
    let states = model.state_names();
    let u0 = u0.map_or_else(|| vec![0.0; m], <[f64]>::to_vec);
    let mut hints = Vec::new();
    if let Some(f) = phs_expr::take_fault() {
        hints.push(format!(
            "the last expression that could not be evaluated: {} ({f})",
            expr_path(&f)
        ));
    }
    let fixed: Vec<usize> = match spec {
        EquilibriumSpec::PartialState(f) => f.iter().map(|p| p.0).collect(),
        _ => Vec::new(),
    };
    let f = model.rhs(x0, &u0);
    if let Some((jx, ju)) = model.rhs_jacobian(x0, &u0) {
        // Columns of the unknowns: free states, then inputs.
        let mut cols: Vec<(String, Vec<f64>)> = (0..n)
            .filter(|i| !fixed.contains(i))
            .map(|k| {
                (
                    format!("`{}`", states[k]),
                    (0..n).map(|i| jx[(i, k)]).collect(),
                )
            })
            .collect();
        cols.extend((0..m).map(|k| {
            (
                format!("the input u{k}"),
                (0..n).map(|i| ju[(i, k)]).collect(),
            )
        }));
        for (name, col) in &cols {
            if col.iter().all(|v| *v == 0.0) {
                let why = if name.starts_with("the input") {
                    " (its column of g is zero: model.nonlinear.g)"
                } else {
                    ""
                };
                hints.push(format!("{name} has no effect on ẋ{why}"));
            }
        }
        for i in 0..n {
            if f[i] != 0.0 && cols.iter().all(|(_, c)| c[i] == 0.0) {
                hints.push(format!(
                    "ẋ_{} = {:e} is not moved by any unknown (its row of J, R, g and ∇H)",
                    states[i], f[i]
                ));
            }
        }
    }
    let res: Vec<String> = (0..n)
        .map(|i| format!("ẋ_{} = {:e}", states[i], f[i]))
        .collect();
    hints.push(format!("f(x0, u0) = ({})", res.join(", ")));
    let params: Vec<String> = model
        .parameters()
        .iter()
        .take(20)
        .map(|(p, v)| format!("{p} = {v:e}"))
        .collect();
    if !params.is_empty() {
        let more = model.parameters().len().saturating_sub(20);
        let more = if more > 0 {
            format!(", … ({more} more)")
        } else {
            String::new()
        };
        hints.push(format!("parameters: {}{more}", params.join(", ")));
    }
    format!("; at the initial guess: {}", hints.join("; "))
}

/// The Newton problem of `equilibrium`: one state fixed (solve for the others and `u`) or the
/// whole state (solve for `u`), and the initial state guess.
fn equilibrium_spec(
    loaded: &LoadedConfig,
    c: &NonlinearConfig,
) -> Result<(EquilibriumSpec, Vec<f64>), PipelineError> {
    let path = "model.nonlinear.equilibrium";
    let n = c.states.len();
    let e = &c.equilibrium;
    let mut x0 = match &e.guess {
        Some(g) if g.len() == n => g.clone(),
        Some(g) => {
            return Err(err(
                loaded,
                &format!("{path}.guess"),
                format!("has {} entries, the model has {n} states", g.len()),
            ))
        }
        None => vec![0.0; n],
    };
    let fixed: Vec<(usize, f64)> = match (&e.state, e.value, &e.values) {
        (Some(s), Some(v), None) => {
            let i = c.states.iter().position(|x| x == s).ok_or_else(|| {
                err(
                    loaded,
                    &format!("{path}.state"),
                    format!("no state `{s}`; states: {}", c.states.join(", ")),
                )
            })?;
            vec![(i, v)]
        }
        (None, None, Some(vals)) if vals.len() == n => vals.iter().copied().enumerate().collect(),
        (None, None, Some(vals)) => {
            return Err(err(
                loaded,
                &format!("{path}.values"),
                format!("has {} entries, the model has {n} states", vals.len()),
            ))
        }
        _ => {
            return Err(err(
                loaded,
                path,
                "give either `state = NAME, value = …` (the other states and the input are \
                 solved for) or `values = [...]` (the whole state; the input is solved for)",
            ))
        }
    };
    for &(i, v) in &fixed {
        x0[i] = v;
    }
    Ok((EquilibriumSpec::PartialState(fixed), x0))
}

/// `|x*_i|` as the Newton scale of each state; an error naming the state where it is 0, with a
/// proposed `scale` (see [`proposed_scales`]).
fn default_scales(
    loaded: &LoadedConfig,
    model: &ExprPhs,
    states: &[String],
    x: &[f64],
) -> Result<Vec<f64>, PipelineError> {
    match x.iter().position(|v| *v == 0.0) {
        None => Ok(x.iter().map(|v| v.abs()).collect()),
        Some(i) => {
            let proposal = match proposed_scales(model, x) {
                Some(s) => format!(
                    "; the energy-equivalent magnitudes (each state carrying the energy \
                     ½·∂²H/∂x_i²·s_i² of the largest nonzero state) would be `scale = [{}]`",
                    s.iter()
                        .map(|v| format!("{v:.4e}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                None => String::new(),
            };
            Err(err(
                loaded,
                "model.nonlinear.scale",
                format!(
                    "the state `{}` is 0 at the equilibrium, so its typical magnitude is \
                     unknown: give `scale = [...]` ({} entries, one per state; see \
                     docs/configs.md for the rule){proposal}",
                    states[i],
                    states.len()
                ),
            ))
        }
    }
}

/// The scale rule of docs/configs.md: `s_i = |x*_i|` where it is nonzero; for a state that is 0
/// at `x*`, the magnitude at which it carries the same quadratic energy as the largest nonzero
/// state, `½ h_ii s_i² = E = max_j ½ h_jj x*_j²` (`h = ∇²H(x*)`), i.e. `s_i = √(2E/h_ii)`.
/// `None` when no state is nonzero, `E = 0` or some `h_ii ≤ 0` (no energy-based rule applies).
pub fn proposed_scales(model: &dyn NonlinearPhs, x: &[f64]) -> Option<Vec<f64>> {
    let (h, _) = phs_core::nonlinear::hessian_or_fd(model, x).ok()?;
    let e = (0..x.len())
        .filter(|&j| x[j] != 0.0)
        .map(|j| 0.5 * h[(j, j)] * x[j] * x[j])
        .fold(0.0_f64, f64::max);
    if !(e > 0.0 && e.is_finite()) {
        return None;
    }
    (0..x.len())
        .map(|i| {
            if x[i] != 0.0 {
                Some(x[i].abs())
            } else if h[(i, i)] > 0.0 {
                Some((2.0 * e / h[(i, i)]).sqrt())
            } else {
                None
            }
        })
        .collect()
}
