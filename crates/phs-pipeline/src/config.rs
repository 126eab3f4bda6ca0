//! Typed configs: the only thing a user writes for a new system (documented key by key in
//! `docs/configs.md`). This module is the schema only: data and simple accessors.
//!
//! Every struct denies unknown fields, so a typo is an error that lists the allowed keys;
//! [`crate::load::parse_config`] reads a config (parse errors with file, line and column, then
//! the checks of [`crate::validate`]) and [`crate::loaded::LoadedConfig`] locates later errors at
//! their key.

use std::collections::BTreeMap;
use std::fmt;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::matexpr::MatExpr;
use crate::sources::MatrixSource;

/// A whole config file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Short name (used in result file names and the summary).
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The system: exactly one of `[model.timoshenko]`, `[model.mems]`, `[model.linear]`,
    /// `[model.bcphs]`.
    pub model: ModelConfig,
    /// Feedthrough gain `D_c ≻ 0` (m×m) of the control law (eq. (2)).
    #[serde(rename = "Dc")]
    pub dc: MatExpr,
    /// Observer designs by name (`[observer.NAME]`).
    #[serde(default)]
    pub observer: BTreeMap<String, ObserverConfig>,
    /// Feedback (Corollary 2) parameter sets by name (`[feedback.NAME]`).
    #[serde(default)]
    pub feedback: BTreeMap<String, FeedbackConfig>,
    /// OBSF designs: an observer paired with a feedback parameter set (`[designs.NAME]`).
    #[serde(default)]
    pub designs: BTreeMap<String, DesignConfig>,
    /// Closed-loop simulation settings and scenarios.
    pub simulation: Option<SimulationConfig>,
    /// Parameter sweeps by name (`[sweep.NAME]`).
    #[serde(default)]
    pub sweep: BTreeMap<String, SweepConfig>,
    /// Searches of design parameters for the best closed loop (`[tune.NAME]`, `cargo xtask tune`).
    #[serde(default)]
    pub tune: BTreeMap<String, TuneConfig>,
    /// Figures by name (`[figures.NAME]`).
    #[serde(default)]
    pub figures: BTreeMap<String, FigureConfig>,
    /// The reduced, fixed settings of `cargo xtask regress`.
    pub regress: Option<RegressConfig>,
}

/// The system to design for and to simulate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelConfig {
    /// The Timoshenko beam of Section III-A (staggered-grid FD, clamped at `a`, force and torque
    /// at `b`).
    Timoshenko(TimoshenkoConfig),
    /// The MEMS optical switch of Section III-B (nonlinear plant, designed on its linearization).
    Mems(MemsConfig),
    /// Any linear PHS given by its matrices (design model = simulation plant).
    Linear(LinearConfig),
    /// The vibrating string (an instance of phs-discretize's class).
    String(StringConfig),
    /// Any 1-D boundary-controlled PHS of phs-discretize's class.
    Bcphs(BcPhsConfig),
    /// Any nonlinear PHS written as expressions (designed on its linearization at the given
    /// operating point, simulated on the nonlinear model).
    Nonlinear(NonlinearConfig),
}

pub use phs_discretize::Coefficient;

/// The Timoshenko beam (Section III-A).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimoshenkoConfig {
    /// Shear modulus T(ζ) \[Pa\].
    #[serde(rename = "T")]
    pub t: Coefficient,
    /// Mass per unit length ρ(ζ) [kg/m].
    pub rho: Coefficient,
    /// Bending stiffness EI(ζ) [Pa·m⁴].
    #[serde(rename = "EI")]
    pub ei: Coefficient,
    /// Rotational inertia I_ρ(ζ) [kg·m²].
    #[serde(rename = "I_rho")]
    pub i_rho: Coefficient,
    /// Left end a \[m\] (clamped).
    pub a: f64,
    /// Right end b \[m\] (force and torque inputs).
    pub b: f64,
    /// Elements per state variable of the design model.
    pub design_n_d: usize,
    /// Elements per state variable of the simulation plant.
    pub plant_n_d: usize,
}

/// The MEMS (Section III-B); parameters of Table III.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MemsConfig {
    /// k₁ [N/m].
    pub k1: f64,
    /// k₂ [N/m³].
    pub k2: f64,
    /// m \[kg\].
    pub m: f64,
    /// ε [F/m].
    pub epsilon: f64,
    /// A_s \[m²\].
    #[serde(rename = "A_s")]
    pub a_s: f64,
    /// q_max \[m\].
    pub q_max: f64,
    /// b [N·s/m].
    pub b: f64,
    /// r \[Ω\].
    pub r: f64,
    /// Linearization gap q* \[m\]; p* = 0 and (Q*, u*, y*) are computed from the model.
    pub q_eq: f64,
    /// Optional check of the computed equilibrium against printed values.
    pub expect: Option<MemsExpect>,
}

/// Printed equilibrium values to check the computed ones against.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MemsExpect {
    /// Q* \[C\].
    #[serde(rename = "Q_eq")]
    pub q_charge: Option<f64>,
    /// u* \[V\].
    pub u_eq: Option<f64>,
    /// y* \[A\].
    pub y_eq: Option<f64>,
    /// Relative tolerance of the check.
    pub rtol: f64,
}

/// A linear PHS `ẋ = (J − R)Qx + Bu`, `y = BᵀQx` given by its matrices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearConfig {
    /// J = −Jᵀ.
    #[serde(rename = "J")]
    pub j: MatrixSource,
    /// R = Rᵀ ⪰ 0.
    #[serde(rename = "R")]
    pub r: MatrixSource,
    /// Q = Qᵀ ≻ 0.
    #[serde(rename = "Q")]
    pub q: MatrixSource,
    /// B (n×m, rank m).
    #[serde(rename = "B")]
    pub b: MatrixSource,
    /// Named output rows (k×n each), usable in parameter expressions and as signals.
    #[serde(default)]
    pub outputs: BTreeMap<String, MatrixSource>,
}

/// The vibrating string (phs-examples' `StringParams`): fixed at `a`, force input at `b`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StringConfig {
    /// Tension T(ζ) \[N\].
    #[serde(rename = "T")]
    pub t: Coefficient,
    /// Mass per unit length ρ(ζ) [kg/m].
    pub rho: Coefficient,
    /// Left end a \[m\] (fixed).
    pub a: f64,
    /// Right end b \[m\] (force input).
    pub b: f64,
    /// Elements per state variable of the design model.
    pub design_n_d: usize,
    /// Elements per state variable of the simulation plant.
    pub plant_n_d: usize,
}

/// Any 1-D BC-PHS `∂z/∂t = P₁∂(𝓗z)/∂ζ + (P₀ − 𝓡)𝓗z` of phs-discretize's class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BcPhsConfig {
    /// phs-discretize's description (its `n_d` is the design model's).
    pub spec: phs_discretize::BcPhsSpec,
    /// Elements per state variable of the simulation plant.
    pub plant_n_d: usize,
    /// Named output rows, built on each grid.
    #[serde(default)]
    pub outputs: BTreeMap<String, OutputRowConfig>,
}

/// A named output row of a BC-PHS model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutputRowConfig {
    /// The value of `z_k` (or of its co-energy `(𝓗z)_k`) at a point.
    Point {
        /// Variable name.
        variable: String,
        /// Position ζ.
        at: f64,
        /// `state` (default) or `co_energy`.
        #[serde(default)]
        co_energy: bool,
    },
    /// `∫_a^b w(ζ) z_k(ζ) dζ`.
    Integral {
        /// Variable name.
        variable: String,
        /// Weight w(ζ) (default 1).
        #[serde(default)]
        weight: Option<Coefficient>,
    },
}

/// `[model.nonlinear]`: a nonlinear PHS written as expressions (docs/configs.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NonlinearConfig {
    /// State names, in order.
    pub states: Vec<String>,
    /// Parameters: numbers or expressions of other parameters (no cycles).
    #[serde(default)]
    pub parameters: BTreeMap<String, ValueConfig>,
    /// `H(x)`.
    pub hamiltonian: String,
    /// `J(x)` (n×n rows; numbers or expressions).
    #[serde(rename = "J")]
    pub j: Vec<Vec<ValueConfig>>,
    /// `R(x)` (n×n rows).
    #[serde(rename = "R")]
    pub r: Vec<Vec<ValueConfig>>,
    /// `g(x)` (n×m rows).
    pub g: Vec<Vec<ValueConfig>>,
    /// Named outputs (expressions of the state): rows of the design model and signals.
    #[serde(default)]
    pub outputs: BTreeMap<String, String>,
    /// Expressions that must stay > 0 (the model's domain).
    #[serde(default)]
    pub positive: Vec<String>,
    /// Typical magnitudes of the states (Newton scaling); default `|x*|`.
    pub scale: Option<Vec<f64>>,
    /// The operating point.
    pub equilibrium: EquilibriumConfig,
}

/// A number or an expression string.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ValueConfig {
    /// A number.
    Number(f64),
    /// An expression.
    Expr(String),
}

/// The operating point: one state given (`state`, `value`; the other states and the input are
/// solved for) or the whole state (`values`; the input is solved for).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EquilibriumConfig {
    /// Name of the prescribed state.
    pub state: Option<String>,
    /// Its value.
    pub value: Option<f64>,
    /// The whole state `x*`.
    pub values: Option<Vec<f64>>,
    /// Initial guess of the state for Newton's method (default zeros).
    pub guess: Option<Vec<f64>>,
    /// Initial guess of the input (default zeros).
    pub input_guess: Option<Vec<f64>>,
}

/// How the observer gain L is designed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObserverMethod {
    /// Corollary 1 (dual problem, Remark 2).
    Lmi,
    /// Linear quadratic estimator (Riccati).
    Lqe,
    /// Pole placement of `A_D − LC` (robust eigenvectors, Kautsky–Nichols–Van Dooren).
    Place,
}

/// One requested pole: a real number, or `[re, im]` for `re + i·im` (its conjugate
/// `[re, −im]` must be listed as well).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum PoleEntry {
    /// A real pole.
    Real(f64),
    /// `[re, im]`.
    Complex([f64; 2]),
}

/// What a pole entry may be, for messages.
const POLE_FORMS: &str =
    "a pole: a real number (`-2.0`) or a pair `[re, im]` for re + i·im (`[-1.0, 2.0]`)";

/// Hand-written so that a malformed entry says which forms are accepted (serde's untagged
/// enums only say "did not match any variant").
impl<'de> Deserialize<'de> for PoleEntry {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::{self, SeqAccess, Visitor};
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = PoleEntry;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(POLE_FORMS)
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<PoleEntry, E> {
                Ok(PoleEntry::Real(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<PoleEntry, E> {
                Ok(PoleEntry::Real(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<PoleEntry, E> {
                Ok(PoleEntry::Real(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<PoleEntry, A::Error> {
                let [re, im] = exact_numbers::<2, A>(seq, "a complex pole `[re, im]`")?;
                Ok(PoleEntry::Complex([re, im]))
            }
        }
        d.deserialize_any(V)
    }
}

/// Exactly `N` numbers from `seq`, else an error saying what `what` takes and how many were
/// given.
fn exact_numbers<'de, const N: usize, A: serde::de::SeqAccess<'de>>(
    mut seq: A,
    what: &str,
) -> Result<[f64; N], A::Error> {
    use serde::de::Error;
    let mut out = [0.0; N];
    let mut n = 0;
    while let Some(v) = seq.next_element::<NumberOnly>()? {
        if n < N {
            out[n] = v.0;
        }
        n += 1;
    }
    if n != N {
        return Err(A::Error::custom(format!(
            "{what} takes {N} numbers, got {n}"
        )));
    }
    Ok(out)
}

/// A number (integer or float) with a message naming what it must be.
struct NumberOnly(f64);

impl<'de> Deserialize<'de> for NumberOnly {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::{self, Visitor};
        struct V;
        impl Visitor<'_> for V {
            type Value = NumberOnly;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<NumberOnly, E> {
                Ok(NumberOnly(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<NumberOnly, E> {
                Ok(NumberOnly(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<NumberOnly, E> {
                Ok(NumberOnly(v as f64))
            }
        }
        d.deserialize_any(V)
    }
}

/// `range = [lo, hi]`: exactly two numbers.
fn range_pair<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
    use serde::de::{SeqAccess, Visitor};
    struct V;
    impl<'de> Visitor<'de> for V {
        type Value = [f64; 2];
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("`range = [lo, hi]`, two numbers")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<[f64; 2], A::Error> {
            exact_numbers::<2, A>(seq, "`range = [lo, hi]`")
        }
    }
    d.deserialize_seq(V)
}

impl PoleEntry {
    /// `(re, im)`.
    pub fn parts(self) -> (f64, f64) {
        match self {
            PoleEntry::Real(re) => (re, 0.0),
            PoleEntry::Complex([re, im]) => (re, im),
        }
    }
}

/// The choice of the annihilator B⊥ in Corollary 1 (of Cᵀ in the dual problem).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum BPerpChoice {
    /// `"orthonormal"` (SVD) or `"natural"` (rows eⱼ for zero entries of C and
    /// `c_k eᵢ − cᵢ e_k` for consecutive non-zero entries; m = 1 only).
    Named(BPerpNamed),
    /// An explicit (n−m)×n matrix.
    Matrix(MatrixSource),
}

/// Named annihilator choices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BPerpNamed {
    /// Orthonormal rows from the SVD.
    Orthonormal,
    /// The sparse "natural" annihilator (see [`BPerpChoice`]).
    Natural,
}

/// An observer design (Table I / Table IV).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverConfig {
    /// `"lmi"`, `"lqe"` or `"place"`.
    pub method: ObserverMethod,
    /// LMI: lower bound Λ₁ of Q_d (n×n).
    #[serde(rename = "Lambda1")]
    pub lambda1: Option<MatExpr>,
    /// LMI: upper bound Λ₂ of Q_d (n×n).
    #[serde(rename = "Lambda2")]
    pub lambda2: Option<MatExpr>,
    /// LMI: lower damping bound Ξ₁ ((n−m)×(n−m)).
    #[serde(rename = "Xi1")]
    pub xi1: Option<MatExpr>,
    /// LMI: upper damping bound Ξ₂ ((n−m)×(n−m)).
    #[serde(rename = "Xi2")]
    pub xi2: Option<MatExpr>,
    /// LMI: γ > 0 of eq. (8).
    pub gamma: Option<f64>,
    /// LMI: the annihilator (default `"orthonormal"`).
    #[serde(rename = "B_perp")]
    pub b_perp: Option<BPerpChoice>,
    /// LQE: state weight Q̄ (n×n).
    #[serde(rename = "Qbar")]
    pub qbar: Option<MatExpr>,
    /// LQE: output weight R̄ (m×m).
    #[serde(rename = "Rbar")]
    pub rbar: Option<MatExpr>,
    /// LQE: cross weight N̄ (n×m); only 0 is supported (the paper's value).
    #[serde(rename = "Nbar")]
    pub nbar: Option<f64>,
    /// Place: the n poles of `A_D − LC` (real numbers and `[re, im]` entries).
    pub poles: Option<Vec<PoleEntry>>,
    /// Solver backend for the LMI (`"clarabel"` default, or `"structured"`).
    pub solver: Option<SolverChoice>,
    /// Which feasible point the LMI design returns (default `"analytic"`).
    pub centering: Option<CenteringChoice>,
    /// How the analytic centring solves its Newton systems (default `"auto"`).
    pub newton: Option<NewtonChoice>,
}

/// How the analytic centring solves its Newton systems (phs-lmi's `NewtonPath`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NewtonChoice {
    /// Dense below phs-lmi's `MATRIX_FREE_FROM_N` states, matrix-free from there on.
    Auto,
    /// Max-margin start on the backend, assembled `m×m` Hessian.
    Dense,
    /// Phase 1 by the method of centres and CG on the matrix-free Hessian product (no SDP
    /// backend, nothing of size `m²`).
    MatrixFree,
}

/// Which feasible point of an LMI is returned (phs-lmi's `Centering`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum CenteringChoice {
    /// `{ max_margin = CAP }`: maximize the uniform relative margin τ of every block, τ ≤ CAP
    /// (unique optimum when the cap is not active).
    MaxMargin(f64),
    /// `{ feasibility = MARGIN }`: any point with relative margin ≥ MARGIN on every block.
    Feasibility(f64),
    /// `"analytic"` (default): the analytic centre of the LMIs (no margins, each block with
    /// weight one) — the same point on every backend.
    Analytic,
}

/// SDP backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolverChoice {
    /// Clarabel (interior point, PSD cones).
    Clarabel,
    /// phs-lmi's structured interior-point solver.
    Structured,
}

/// How K is designed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FeedbackMethod {
    /// Corollary 2 by SDP.
    #[default]
    Lmi,
    /// The Lyapunov construction of the proof of Corollary 2 (no SDP).
    Constructive,
}

/// A Corollary 2 parameter set (Table II / Table V).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedbackConfig {
    /// `"lmi"` (default) or `"constructive"`.
    #[serde(default)]
    pub method: FeedbackMethod,
    /// Γ₁ ⪯ R_c (n×n).
    #[serde(rename = "Gamma1")]
    pub gamma1: MatExpr,
    /// R_c ⪯ Γ₂ (n×n).
    #[serde(rename = "Gamma2")]
    pub gamma2: MatExpr,
    /// Δ₁ ⪯ Q_c (n×n).
    #[serde(rename = "Delta1")]
    pub delta1: MatExpr,
    /// Q_c ⪯ Δ₂ (n×n).
    #[serde(rename = "Delta2")]
    pub delta2: MatExpr,
    /// If the LMIs are infeasible, return the largest feasible scaling t·Δ₁ instead of an error.
    #[serde(default)]
    pub relax: bool,
    /// Solver backend (`"clarabel"` default, or `"structured"`).
    pub solver: Option<SolverChoice>,
    /// Which feasible point the SDP returns (default `"analytic"`).
    pub centering: Option<CenteringChoice>,
    /// How the analytic centring solves its Newton systems (default `"auto"`).
    pub newton: Option<NewtonChoice>,
}

/// An OBSF design: an observer and a feedback parameter set, both by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignConfig {
    /// Name of an `[observer.NAME]` table.
    pub observer: String,
    /// Name of a `[feedback.NAME]` table.
    pub feedback: String,
    /// Free text (e.g. "deviation from the paper").
    #[serde(default)]
    pub note: String,
}

/// Initial plant state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialState {
    /// Distributed profiles z₁(ζ, 0), …, one coefficient per state variable (BC-PHS models).
    Profile(Vec<Coefficient>),
    /// Componentwise multiples of the equilibrium x* (MEMS): x(0) = diag(s)·x*.
    EquilibriumScale(Vec<f64>),
    /// Explicit values (linear models).
    Values(Vec<f64>),
}

/// Initial observer state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ObserverInit {
    /// x̂(0) = 0 in the model's own (absolute) coordinates — the default; for a model designed
    /// on a linearization this is δx̂(0) = −x*, an estimate far from the equilibrium.
    #[default]
    Zero,
    /// x̂(0) = x* (models designed on a linearization; δx̂(0) = 0). Same as `zero` for linear models.
    Equilibrium,
}

/// The control law of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Law {
    /// u = −D_c y, the observer running alongside.
    Feedthrough,
    /// u = −K x̂ − D_c y (eq. (2)).
    Obsf,
}

/// Closed-loop simulation settings (shared by all scenarios).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationConfig {
    /// Horizon \[s\].
    pub horizon: f64,
    /// Time step \[s\] (implicit midpoint).
    pub dt: f64,
    /// Record every k-th step (default 1).
    #[serde(default = "one")]
    pub record_every: usize,
    /// Settling band, relative to the initial deviation of the settling signal (default 0.02).
    #[serde(default = "two_percent")]
    pub settle_band: f64,
    /// The signal whose settling time and overshoot are reported (e.g. `"C_w"`, `"q"`).
    pub settle_signal: String,
    /// The value the settling signal settles to (default: its value at the equilibrium, 0 for
    /// linear models).
    pub settle_target: Option<f64>,
    /// Initial plant state.
    pub initial_state: InitialState,
    /// Initial observer state.
    #[serde(default)]
    pub observer_initial: ObserverInit,
    /// Scenarios by name.
    #[serde(default)]
    pub scenarios: BTreeMap<String, ScenarioConfig>,
}

fn one() -> usize {
    1
}

fn two_percent() -> f64 {
    0.02
}

/// One closed-loop simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioConfig {
    /// The control law.
    pub law: Law,
    /// For `obsf`: the design (`[designs.NAME]`) providing K and L.
    pub design: Option<String>,
    /// For `feedthrough`: the observer (`[observer.NAME]`) running alongside.
    pub observer: Option<String>,
    /// Horizon override \[s\] (labelled a deviation in the summary when set).
    pub horizon: Option<f64>,
    /// Step override \[s\], for loops whose fastest mode the config's `dt` does not resolve (the
    /// midpoint rule is A-stable but not L-stable: a mode with `dt·|λ| ≫ 1` rings with factor
    /// `(1 + dtλ/2)/(1 − dtλ/2) ≈ −1` per step). The recording interval `dt·record_every` of
    /// `[simulation]` is kept, so it must be a whole multiple of this step.
    pub dt: Option<f64>,
    /// Legend label.
    pub label: Option<String>,
    /// Initial plant state of this scenario (nonlinear models; default `[simulation]`'s).
    pub initial_state: Option<InitialState>,
}

/// A parameter sweep: one scenario re-designed and re-simulated at each point. The points are
/// one of: `param` over `values`, the cartesian product `grid`, or the rows of `points` (see
/// [`crate::grid::SweepSpace`] for their order).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepConfig {
    /// Dotted path of a numeric config value (e.g. `feedback.lmi.Delta1.identity`).
    pub param: Option<String>,
    /// The values of `param`.
    #[serde(default)]
    pub values: Vec<f64>,
    /// Several parameters: path → values (cartesian product).
    #[serde(default)]
    pub grid: BTreeMap<String, Vec<f64>>,
    /// A CSV file (relative to the config) with one column per parameter path, one row per point.
    pub points: Option<PathBuf>,
    /// The scenario to run at each point.
    pub scenario: String,
    /// Label of the parameter in plots (e.g. `"Δ₁ = δ·I"`).
    pub label: Option<String>,
}

/// A search of design parameters for the best closed loop of one scenario (`cargo xtask tune`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TuneConfig {
    /// The scenario designed and simulated at each evaluation.
    pub scenario: String,
    /// The parameters searched (one or more).
    pub params: Vec<TuneParamConfig>,
    /// What is minimized (default `settling_time`).
    #[serde(default)]
    pub objective: TuneObjective,
    /// Constraints on the closed loop, e.g. `"overshoot <= 0.1"` or `"closed_loop_margin >= 0.05"`.
    #[serde(default)]
    pub constraints: Vec<String>,
    /// Maximum number of evaluations (default: 30 for one parameter, 49 for two; see
    /// [`crate::tune::default_budget`]).
    pub budget: Option<usize>,
    /// Two objectives minimized together (`["settling_time", "peak_u"]`): the tune returns the
    /// Pareto front of its evaluations; `objective` is then not given.
    #[serde(default)]
    pub objectives: Vec<TuneObjective>,
    /// Robustness: the objective also at each tuned parameter × (1 ± `relative`).
    pub neighbourhood: Option<TuneNeighbourhood>,
    /// Robustness: plant variants, each a table of config paths and values applied to the
    /// simulated plant only (the design stays the candidate's), e.g.
    /// `[{ "model.timoshenko.plant_n_d" = 50 }, { "model.timoshenko.plant_n_d" = 200 }]`.
    #[serde(default)]
    pub plants: Vec<BTreeMap<String, f64>>,
    /// With a robustness set, the score of a candidate: the `quantile` of its values over the
    /// nominal loop and every variant (default 1: the worst case).
    pub quantile: Option<f64>,
}

/// The neighbourhood of a robust tune.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TuneNeighbourhood {
    /// `ε`: each parameter is also evaluated at `value · (1 ± ε)`, one at a time.
    pub relative: f64,
}

/// One searched parameter: a numeric config path and its range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TuneParamConfig {
    /// Dotted path of a numeric config value (as for `[sweep.NAME]`).
    pub path: String,
    /// `[lo, hi]`, lo < hi (both > 0 on a log scale).
    #[serde(deserialize_with = "range_pair")]
    pub range: [f64; 2],
    /// `"log"` (default) or `"linear"`.
    #[serde(default)]
    pub scale: TuneScale,
    /// Label in tables and plots (default: the path).
    pub label: Option<String>,
}

/// How a parameter's range is searched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TuneScale {
    /// Uniform in log(value).
    #[default]
    Log,
    /// Uniform in value.
    Linear,
}

/// What a tune minimizes (measured on the scenario's settling signal).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TuneObjective {
    /// The settling time; a loop that does not settle within the horizon scores
    /// `horizon · (1 + final relative deviation)`.
    #[default]
    SettlingTime,
    /// The overshoot, relative to the initial deviation.
    Overshoot,
    /// `∫ |e(t)| dt / |e(0)|`, e the deviation of the settling signal from its target.
    Iae,
    /// `∫ e(t)² dt / e(0)²`.
    Ise,
    /// `∫ t·|e(t)| dt / |e(0)|`.
    Itae,
    /// The peak control effort `max_t |u(t) − u*|` (over the inputs), `u*` the equilibrium
    /// input (0 for a linear plant).
    PeakU,
}

/// What a figure shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FigureKind {
    /// Time series of chosen scenario signals.
    #[default]
    TimeSeries,
    /// The settling signal of every point of a sweep.
    SweepFamily,
    /// Settling time against the swept parameter.
    SweepSettling,
}

/// One curve of a time-series figure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeriesConfig {
    /// Scenario name.
    pub scenario: String,
    /// Signal name (a named output, or NAME_hat for its estimate).
    pub signal: String,
    /// Legend label.
    pub label: String,
}

/// A figure (SVG).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FigureConfig {
    /// Kind (default `time_series`).
    #[serde(default)]
    pub kind: FigureKind,
    /// Title.
    pub title: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// Time axis scale: seconds multiplied by this for display (1e3 for ms), default 1.
    pub time_scale: Option<f64>,
    /// x-axis label with unit (default "t \[s\]").
    pub x_label: Option<String>,
    /// Curves (time_series).
    #[serde(default)]
    pub series: Vec<SeriesConfig>,
    /// The sweep (sweep_family / sweep_settling).
    pub sweep: Option<String>,
}

/// The fixed reduced settings of `cargo xtask regress`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegressConfig {
    /// Scenarios to run.
    pub scenarios: Vec<String>,
    /// Horizon \[s\] used for every regress scenario.
    pub horizon: f64,
    /// Time step \[s\].
    pub dt: f64,
    /// Override of the simulation plant resolution (BC-PHS models), for speed.
    pub plant_n_d: Option<usize>,
}
