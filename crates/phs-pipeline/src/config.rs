//! Typed configs: the only thing a user writes for a new system (documented key by key in
//! `docs/configs.md`).
//!
//! Every struct denies unknown fields, so a typo is an error that lists the allowed keys;
//! [`load_config`] reports parse errors with file, line and column, and [`LoadedConfig::error`]
//! reports validation errors with the field path (and its line when it can be located).

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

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
    Nonlinear(crate::nonlinear_plant::NonlinearConfig),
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

/// A config error: where, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line and column, when known.
    pub location: Option<(usize, usize)>,
    /// The dotted field path, when known.
    pub path: Option<String>,
    /// What is wrong (and what is allowed).
    pub message: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some((l, c)) = self.location {
            write!(f, ":{l}:{c}")?;
        }
        if let Some(p) = &self.path {
            write!(f, ": {}", crate::error::shown(p))?;
        }
        write!(f, ": {}", crate::error::capped(&self.message))
    }
}

impl std::error::Error for ConfigError {}

/// A parsed config with its source (for locating fields in error messages).
#[derive(Debug, Clone)]
pub struct LoadedConfig {
    /// The config.
    pub config: Config,
    /// The file it came from (or a label for embedded configs).
    pub file: PathBuf,
    /// Its text.
    pub source: String,
    /// Directory for relative file references.
    pub base_dir: PathBuf,
}

impl LoadedConfig {
    /// A semantic error at a field path, located in the source when possible.
    pub fn error(&self, path: &str, message: impl Into<String>) -> ConfigError {
        ConfigError {
            file: self.file.clone(),
            location: locate(&self.source, path),
            path: Some(path.to_string()),
            message: message.into(),
        }
    }
}

/// 1-based (line, column) of a byte offset.
pub fn line_col(src: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(src.len());
    let before = &src[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rfind('\n').map_or(offset, |p| offset - p - 1) + 1;
    (line, col)
}

/// Finds the (line, column) of a dotted path's value in TOML text (None if not written there).
pub fn locate(src: &str, path: &str) -> Option<(usize, usize)> {
    let doc = toml_edit::ImDocument::parse(src).ok()?;
    let mut item: &toml_edit::Item = doc.as_item();
    let mut span = None;
    for key in path.split('.') {
        let table = item.as_table_like()?;
        let (k, next) = table.get_key_value(key)?;
        span = next.span().or_else(|| k.span()).or(span);
        item = next;
    }
    span.map(|s| line_col(src, s.start))
}

/// Parses TOML text into a [`Config`], with file/line/column on errors.
pub fn parse_config(text: &str, file: &Path) -> Result<LoadedConfig, ConfigError> {
    let config: Config = toml::from_str(text).map_err(|e| parse_error(text, file, &e))?;
    let base_dir = file.parent().map(Path::to_path_buf).unwrap_or_default();
    let loaded = LoadedConfig {
        config,
        file: file.to_path_buf(),
        source: text.to_string(),
        base_dir,
    };
    crate::validate::check(&loaded)?;
    Ok(loaded)
}

/// A TOML/serde error located in `text`, with a clearer message where serde's is cryptic.
fn parse_error(text: &str, file: &Path, e: &toml::de::Error) -> ConfigError {
    let message = e.message().trim();
    if message.contains("wanted exactly 1 element") {
        if let Some((path, offset, msg)) = crate::validate::explain_enum_count(text) {
            return ConfigError {
                file: file.to_path_buf(),
                location: Some(line_col(text, offset)),
                path: Some(path),
                message: msg,
            };
        }
    }
    ConfigError {
        file: file.to_path_buf(),
        location: e.span().map(|s| line_col(text, s.start)),
        path: e
            .span()
            .and_then(|s| crate::validate::key_at(text, s.start)),
        message: message.to_string(),
    }
}

/// Reads and parses a config file.
pub fn load_config(file: &Path) -> Result<LoadedConfig, ConfigError> {
    let text = std::fs::read_to_string(file).map_err(|e| ConfigError {
        file: file.to_path_buf(),
        location: None,
        path: None,
        message: format!("cannot read: {e}"),
    })?;
    parse_config(&text, file)
}

/// The config with the number at the dotted `path` set to `value` (a sweep point or a tune
/// evaluation; paths as in [`crate::params`]), checked again.
///
/// The value is set on the parsed config and the source text is kept, so every error — a path
/// that names no number, a value out of range, a check the new value fails — cites the user's
/// file and the line of the key (or of the nearest enclosing key that is written).
pub fn with_param(
    loaded: &LoadedConfig,
    path: &str,
    value: f64,
) -> Result<LoadedConfig, ConfigError> {
    let mut out = loaded.clone();
    crate::params::set_number(&mut out.config, path, value).map_err(|e| ConfigError {
        location: locate(&loaded.source, path).or_else(|| locate(&loaded.source, &e.found)),
        ..loaded.error(path, e.reason)
    })?;
    crate::validate::check_value(&out, path, value)?;
    crate::validate::check_parsed(&out)?;
    Ok(out)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A minimal linear config (no simulation), shared by the crate's unit tests.
    pub(crate) const MINI: &str = r#"
name = "mini"
Dc = 1.0

[model.linear]
J = [[0, 1], [-1, 0]]
R = [[0, 0], [0, 1]]
Q = [[1, 0], [0, 1]]
B = [[0], [1]]

[observer.lqe]
method = "lqe"
Qbar = { identity = 1 }
Rbar = 1

[feedback.lmi]
Gamma1 = 0.001
Gamma2 = { identity = 1000 }
Delta1 = 0.002
Delta2 = 1
"#;

    #[test]
    fn parses_a_minimal_linear_config() {
        let c = parse_config(MINI, Path::new("mini.toml")).unwrap();
        assert!(matches!(c.config.model, ModelConfig::Linear(_)));
        assert_eq!(c.config.observer["lqe"].method, ObserverMethod::Lqe);
    }

    #[test]
    fn unknown_key_reports_line_column_and_allowed_keys() {
        let bad = MINI.replace("Delta2 = 1", "Delta3 = 1");
        let e = parse_config(&bad, Path::new("configs/x.toml")).unwrap_err();
        let s = e.to_string();
        let line = bad.lines().position(|l| l.starts_with("Delta3")).unwrap() + 1;
        assert!(s.starts_with(&format!("configs/x.toml:{line}:1")), "{s}");
        assert!(
            s.contains("unknown field `Delta3`") && s.contains("`Delta2`"),
            "{s}"
        );
        let bad = MINI.replace("[model.linear]", "[model.linaer]");
        let s = parse_config(&bad, Path::new("x.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            s.contains("unknown variant `linaer`") && s.contains("`timoshenko`"),
            "{s}"
        );
    }

    #[test]
    fn locates_fields_for_semantic_errors() {
        let c = parse_config(MINI, Path::new("m.toml")).unwrap();
        let e = c.error("feedback.lmi.Gamma2", "not positive definite");
        let line = MINI.lines().position(|l| l.starts_with("Gamma2")).unwrap() + 1;
        assert_eq!(e.location.map(|l| l.0), Some(line));
        assert_eq!(
            e.to_string(),
            format!("m.toml:{line}:10: feedback.lmi.Gamma2: not positive definite")
        );
        assert!(locate(MINI, "feedback.lmi.Gamma2.identity").is_some());
        assert!(locate(MINI, "feedback.nope").is_none());
    }

    #[test]
    fn with_param_sets_numbers_and_names_missing_keys() {
        let c = parse_config(MINI, Path::new("m.toml")).unwrap();
        let c2 = with_param(&c, "feedback.lmi.Gamma2.identity", 7.0).unwrap();
        let g = &c2.config.feedback["lmi"].gamma2;
        assert_eq!(g.describe(), "7 I");
        let c3 = with_param(&c, "feedback.lmi.Delta1", 0.5).unwrap();
        assert_eq!(c3.config.feedback["lmi"].delta1, MatExpr::Scalar(0.5));
        let e = with_param(&c, "feedback.lmi.Delta9", 0.5)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no key `Delta9`") && e.contains("`Delta1`"),
            "{e}"
        );
        let e = with_param(&c, "feedback.lmi.Gamma2", 0.5)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a number"), "{e}");
    }

    #[test]
    fn coefficient_tables_interpolate_and_validate() {
        let c = Coefficient::Table(vec![[0.0, 0.01], [1.0, 0.0]]);
        assert!((c.eval(0.25) - 0.0075).abs() < 1e-15);
        let pos = phs_discretize::Sign::Positive;
        assert!(c.validate("c", 0.0, 1.0, phs_discretize::Sign::Any).is_ok());
        assert!(c.validate("c", 0.0, 1.0, pos).is_err());
    }
}

#[cfg(test)]
mod locate_tests {
    use super::*;

    #[test]
    fn an_implicit_table_is_located_at_its_first_header_not_at_a_comment() {
        let src = "name = \"x\"\n# the tune `fast` was removed; see [tune.slow]\n\n[tune.slow]\nscenario = \"s\"\n";
        let at = locate(src, "tune");
        assert_eq!(at, Some((4, 2)), "{src}");
    }

    #[test]
    fn a_bad_name_is_located_at_its_key_not_at_a_comment() {
        let src = format!(
            "{}\n# [tune.\"a b\"] tunes Delta1\n[tune.\"a b\"]\nscenario = \"s\"\n\
             params = [{{ path = \"feedback.lmi.Delta1\", range = [1e-4, 1e-2] }}]\n",
            tests::MINI
        );
        let e = parse_config(&src, Path::new("m.toml")).unwrap_err();
        let line = src.lines().position(|l| l.starts_with("[tune")).unwrap() + 1;
        assert_eq!(e.location.map(|l| l.0), Some(line), "{e}");
    }

    #[test]
    fn a_range_takes_two_numbers() {
        let src = format!(
            "{}\n[tune.t]\nscenario = \"s\"\n\
             params = [{{ path = \"feedback.lmi.Delta1\", range = [1e-4, 5e-3, 1e-2] }}]\n",
            tests::MINI
        );
        let e = parse_config(&src, Path::new("m.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`range = [lo, hi]` takes 2 numbers, got 3"),
            "{e}"
        );
    }
}
