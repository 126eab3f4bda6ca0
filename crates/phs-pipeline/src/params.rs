//! Numeric config values addressed by a dotted key path — what a sweep point or a tune
//! evaluation sets, e.g. `feedback.lmi.Delta1.identity = 0.02`.
//!
//! A path names keys as the config file writes them (`Gamma1`, `plant_n_d`), names of tables
//! (`observer.lqe`, `simulation.scenarios.obsf`) and positions in arrays (`diag.2`,
//! `initial_state.values.0`, `T.1.1` for the value of a coefficient table's second point).
//! [`set_number`] writes the value into the parsed [`Config`]: the user's text is not rewritten,
//! so the config is checked again as it is and an error at a point cites the user's file and
//! the key's line. A key the schema allows but the file leaves out (`observer.lmi.gamma`,
//! `simulation.settle_target`, a term `identity` of a matrix table) is set as if written.
//!
//! ```
//! use phs_pipeline::load::parse_config;
//! use phs_pipeline::matexpr::MatExpr;
//! use phs_pipeline::params::set_number;
//!
//! let text = r#"
//! name = "p"
//! Dc = 1.0
//! [model.linear]
//! J = [[0, 1], [-1, 0]]
//! R = [[0, 0], [0, 1]]
//! Q = [[1, 0], [0, 1]]
//! B = [[0], [1]]
//! [feedback.lmi]
//! Gamma1 = 0.001
//! Gamma2 = { identity = 1000 }
//! Delta1 = 0.002
//! Delta2 = 1
//! "#;
//! let mut config = parse_config(text, "p.toml".as_ref())?.config;
//! set_number(&mut config, "feedback.lmi.Delta1", 0.5)?;
//! assert_eq!(config.feedback["lmi"].delta1, MatExpr::Scalar(0.5));
//! let e = set_number(&mut config, "feedback.lmi.Delta9", 0.5).unwrap_err();
//! assert!(e.to_string().contains("no key `Delta9`"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::collections::BTreeMap;
use std::fmt;

use phs_discretize::{BcPhsSpec, Coefficient, VariableSpec};

use crate::config::{
    BPerpChoice, CenteringChoice, Config, FeedbackConfig, InitialState, LinearConfig, MemsConfig,
    MemsExpect, ModelConfig, ObserverConfig, OutputRowConfig, PoleEntry, RegressConfig,
    ScenarioConfig, SimulationConfig, StringConfig, TimoshenkoConfig,
};
use crate::config::{EquilibriumConfig, NonlinearConfig, ValueConfig};
use crate::matexpr::{MatExpr, MatTerms};
use crate::sources::MatrixSource;

/// Why a dotted path does not name a number of the config.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamPathError {
    /// The longest prefix of the path that exists in the config (where the error is located).
    pub found: String,
    /// What is wrong there.
    pub reason: String,
}

impl fmt::Display for ParamPathError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.reason)
    }
}

impl std::error::Error for ParamPathError {}

/// Sets the number at the dotted `path` of `config` to `value`.
///
/// Counts (`plant_n_d`, `record_every`) take whole non-negative values only. The value itself is
/// not checked here (the caller runs the config's checks on the result).
pub fn set_number(config: &mut Config, path: &str, value: f64) -> Result<(), ParamPathError> {
    let keys: Vec<&str> = path.split('.').collect();
    if keys.iter().any(|k| k.is_empty()) {
        return Err(ParamPathError {
            found: String::new(),
            reason: "empty component in the parameter path".into(),
        });
    }
    config.set(&keys, value).map_err(|miss| {
        let depth = keys.len() - miss.remaining;
        let here = keys[..depth].join(".");
        let reason = miss.kind.explain(&keys, depth);
        ParamPathError {
            found: here,
            reason,
        }
    })
}

/// A path that stops matching the config: what was found and how many keys were left.
#[derive(Debug)]
struct Miss {
    /// Keys of the path not consumed when the walk stopped (the failing key included).
    remaining: usize,
    kind: MissKind,
}

#[derive(Debug)]
enum MissKind {
    /// The key does not name a numeric value here; `known` are the keys that do.
    NoKey { known: Vec<String> },
    /// The path goes on below a value that has no keys.
    Leaf { what: &'static str },
    /// The path ends at something that is not a number.
    NotNumber {
        what: &'static str,
        hint: &'static str,
    },
    /// The path names a key that exists but holds no number that can be set.
    NotSettable { what: &'static str },
    /// A count set to a value that is not a whole non-negative number.
    NotWhole { value: f64 },
    /// The path continues below a table the config leaves out.
    Unset,
}

impl MissKind {
    /// The message for a walk of `keys` that stopped at `keys[depth]` (or at the end).
    fn explain(&self, keys: &[&str], depth: usize) -> String {
        let key = keys.get(depth).copied().unwrap_or("");
        let last = keys.get(depth.saturating_sub(1)).copied().unwrap_or("");
        match self {
            MissKind::NoKey { known } => {
                let list: Vec<String> = known.iter().map(|k| format!("`{k}`")).collect();
                let list = if list.is_empty() {
                    "(none)".to_string()
                } else {
                    list.join(", ")
                };
                format!("no key `{key}` here; keys present: {list}")
            }
            MissKind::Leaf { what } => {
                format!("`{last}` is {what}, which has no key `{key}`")
            }
            MissKind::NotNumber { what, hint } => format!("`{last}` is {what}, not a number{hint}"),
            MissKind::NotSettable { what } => format!(
                "`{last}` is {what}, not a number: a parameter path must end at a numeric value"
            ),
            MissKind::NotWhole { value } => {
                format!("`{last}` is a count; {value} is not a whole non-negative number")
            }
            MissKind::Unset => format!(
                "`{last}` is not written in the config (it takes its default); write it to set \
                 a value below it"
            ),
        }
    }
}

fn miss(keys: &[&str], kind: MissKind) -> Miss {
    Miss {
        remaining: keys.len(),
        kind,
    }
}

/// A value of the config that may hold numbers.
trait Numeric {
    /// Sets the number at `keys` (relative to this value) to `value`.
    fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss>;

    /// The value a key left out of the config takes when the path sets a number into it;
    /// `Unset` for values that cannot be made from one number.
    fn create(keys: &[&str], _value: f64) -> Result<Self, Miss>
    where
        Self: Sized,
    {
        Err(miss(keys, MissKind::Unset))
    }
}

/// The first key of `keys` and the rest, or `what` is not a table of keys.
fn split<'k, 'a>(
    keys: &'k [&'a str],
    what: &'static str,
    hint: &'static str,
) -> Result<(&'a str, &'k [&'a str]), Miss> {
    keys.split_first()
        .map(|(k, rest)| (*k, rest))
        .ok_or_else(|| miss(keys, MissKind::NotNumber { what, hint }))
}

fn no_key(keys: &[&str], known: &[&str]) -> Miss {
    miss(
        keys,
        MissKind::NoKey {
            known: known.iter().map(|k| k.to_string()).collect(),
        },
    )
}

impl Numeric for f64 {
    fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss> {
        *self = Self::create(keys, value)?;
        Ok(())
    }

    fn create(keys: &[&str], value: f64) -> Result<Self, Miss> {
        match keys {
            [] => Ok(value),
            _ => Err(miss(keys, MissKind::Leaf { what: "a number" })),
        }
    }
}

impl Numeric for usize {
    fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss> {
        *self = Self::create(keys, value)?;
        Ok(())
    }

    fn create(keys: &[&str], value: f64) -> Result<Self, Miss> {
        if !keys.is_empty() {
            return Err(miss(keys, MissKind::Leaf { what: "a count" }));
        }
        let whole = value.is_finite() && value >= 0.0 && value.fract() == 0.0;
        if !whole || value > u32::MAX as f64 {
            return Err(miss(keys, MissKind::NotWhole { value }));
        }
        Ok(value as usize)
    }
}

impl<T: Numeric> Numeric for Option<T> {
    fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss> {
        match self {
            Some(v) => v.set(keys, value),
            None => {
                *self = Some(T::create(keys, value)?);
                Ok(())
            }
        }
    }
}

impl<T: Numeric> Numeric for Vec<T> {
    fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss> {
        let (key, rest) = split(
            keys,
            "an array",
            " (name an entry by its position, e.g. `.0`)",
        )?;
        let len = self.len();
        match key.parse::<usize>().ok().and_then(|i| self.get_mut(i)) {
            Some(v) => v.set(rest, value),
            None => Err(miss(
                keys,
                MissKind::NoKey {
                    known: positions(len),
                },
            )),
        }
    }
}

/// The positions of an array of `len` entries, as keys (the middle elided past ten).
fn positions(len: usize) -> Vec<String> {
    match len {
        0..=10 => (0..len).map(|i| i.to_string()).collect(),
        _ => vec!["0".into(), "1".into(), "…".into(), (len - 1).to_string()],
    }
}

impl Numeric for [f64; 2] {
    fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss> {
        let (key, rest) = split(keys, "a pair", " (name an entry: `.0` or `.1`)")?;
        match key {
            "0" => self[0].set(rest, value),
            "1" => self[1].set(rest, value),
            _ => Err(no_key(keys, &["0", "1"])),
        }
    }
}

impl<T: Numeric> Numeric for BTreeMap<String, T> {
    fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss> {
        let (key, rest) = split(keys, "a table", "")?;
        let known: Vec<String> = self.keys().cloned().collect();
        match self.get_mut(key) {
            Some(v) => v.set(rest, value),
            None => Err(miss(keys, MissKind::NoKey { known })),
        }
    }
}

/// `impl Numeric` for a config struct: its keys as the file writes them, and the fields they
/// name (the fields that may hold numbers; the others are not settable).
macro_rules! numeric_keys {
    ($ty:ty { $($key:literal => $field:ident),+ $(,)? }) => {
        impl Numeric for $ty {
            fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss> {
                let (key, rest) = split(keys, "a table", "")?;
                match key {
                    $($key => self.$field.set(rest, value),)+
                    _ => Err(other_key(&*self, keys, &[$($key),+])),
                }
            }
        }
    };
}

/// The miss of `keys[0]` in a struct whose numeric keys are `known`: a key the struct has but
/// that holds no number (a string such as `method`, a flag, a list of names) is named as such;
/// any other is absent. The struct is serialized only on this error path, to see its keys as
/// the file writes them.
fn other_key<T: serde::Serialize>(value: &T, keys: &[&str], known: &[&str]) -> Miss {
    let found = serde_json::to_value(value).ok().and_then(|v| match v {
        serde_json::Value::Object(mut m) => m.remove(keys[0]),
        _ => None,
    });
    let what = match found {
        None | Some(serde_json::Value::Null) => return no_key(keys, known),
        Some(serde_json::Value::String(_)) => "a string",
        Some(serde_json::Value::Bool(_)) => "a flag (true/false)",
        Some(serde_json::Value::Array(_)) => "a list that holds no settable number",
        Some(serde_json::Value::Object(_)) => "a table that holds no settable number",
        Some(serde_json::Value::Number(_)) => "a number that cannot be swept",
    };
    Miss {
        remaining: keys.len() - 1,
        kind: MissKind::NotSettable { what },
    }
}

numeric_keys!(Config {
    "Dc" => dc,
    "model" => model,
    "observer" => observer,
    "feedback" => feedback,
    "simulation" => simulation,
    "regress" => regress,
});

impl Numeric for ModelConfig {
    fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss> {
        let (key, rest) = split(keys, "a table", "")?;
        let (kind, inner): (&str, &mut dyn Numeric) = match self {
            ModelConfig::Timoshenko(c) => ("timoshenko", c),
            ModelConfig::Mems(c) => ("mems", c),
            ModelConfig::Linear(c) => ("linear", c),
            ModelConfig::String(c) => ("string", c),
            ModelConfig::Bcphs(c) => ("bcphs", c),
            ModelConfig::Nonlinear(c) => ("nonlinear", c),
        };
        if key == kind {
            inner.set(rest, value)
        } else {
            Err(no_key(keys, &[kind]))
        }
    }
}

numeric_keys!(TimoshenkoConfig {
    "T" => t, "rho" => rho, "EI" => ei, "I_rho" => i_rho, "a" => a, "b" => b,
    "design_n_d" => design_n_d, "plant_n_d" => plant_n_d,
});

numeric_keys!(MemsConfig {
    "k1" => k1, "k2" => k2, "m" => m, "epsilon" => epsilon, "A_s" => a_s, "q_max" => q_max,
    "b" => b, "r" => r, "q_eq" => q_eq, "expect" => expect,
});

numeric_keys!(MemsExpect { "Q_eq" => q_charge, "u_eq" => u_eq, "y_eq" => y_eq, "rtol" => rtol });

numeric_keys!(LinearConfig { "J" => j, "R" => r, "Q" => q, "B" => b, "outputs" => outputs });

numeric_keys!(StringConfig {
    "T" => t, "rho" => rho, "a" => a, "b" => b, "design_n_d" => design_n_d,
    "plant_n_d" => plant_n_d,
});

numeric_keys!(crate::config::BcPhsConfig {
    "spec" => spec, "plant_n_d" => plant_n_d, "outputs" => outputs,
});

numeric_keys!(BcPhsSpec { "domain" => domain, "n_d" => n_d, "variables" => variables, "p1" => p1, "p0" => p0 });

numeric_keys!(VariableSpec { "coefficient" => coefficient, "damping" => damping });

numeric_keys!(NonlinearConfig {
    "parameters" => parameters, "scale" => scale, "equilibrium" => equilibrium,
});

numeric_keys!(EquilibriumConfig {
    "value" => value, "values" => values, "guess" => guess, "input_guess" => input_guess,
});

numeric_keys!(ObserverConfig {
    "Lambda1" => lambda1, "Lambda2" => lambda2, "Xi1" => xi1, "Xi2" => xi2, "gamma" => gamma,
    "B_perp" => b_perp, "Qbar" => qbar, "Rbar" => rbar, "Nbar" => nbar, "poles" => poles,
    "centering" => centering,
});

numeric_keys!(FeedbackConfig {
    "Gamma1" => gamma1, "Gamma2" => gamma2, "Delta1" => delta1, "Delta2" => delta2,
    "centering" => centering,
});

numeric_keys!(SimulationConfig {
    "horizon" => horizon, "dt" => dt, "record_every" => record_every,
    "settle_band" => settle_band, "settle_target" => settle_target,
    "initial_state" => initial_state, "scenarios" => scenarios,
});

numeric_keys!(ScenarioConfig { "horizon" => horizon, "dt" => dt, "initial_state" => initial_state });

numeric_keys!(RegressConfig { "horizon" => horizon, "dt" => dt, "plant_n_d" => plant_n_d });

numeric_keys!(MatTerms {
    "scale" => scale, "identity" => identity, "diag" => diag, "CtC" => ctc,
    "outputs" => outputs, "matrix" => matrix,
});

/// `c` (meaning c·I) is set as a number; a table of terms by its keys.
impl Numeric for MatExpr {
    fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss> {
        match self {
            MatExpr::Scalar(c) if keys.is_empty() => {
                *c = value;
                Ok(())
            }
            MatExpr::Scalar(_) => Err(miss(
                keys,
                MissKind::Leaf {
                    what: "a number c (meaning c·I; set the number itself)",
                },
            )),
            MatExpr::Terms(_) if keys.is_empty() => Err(miss(
                keys,
                MissKind::NotNumber {
                    what: "a table",
                    hint: MATRIX_TABLE_HINT,
                },
            )),
            MatExpr::Terms(t) => t.set(keys, value),
        }
    }

    fn create(keys: &[&str], value: f64) -> Result<Self, Miss> {
        f64::create(keys, value).map(MatExpr::Scalar)
    }
}

const MATRIX_TABLE_HINT: &str = " (a matrix written as a number `c` is c·I; to sweep a table \
                                 entry name it, e.g. `….identity`)";

impl Numeric for Coefficient {
    fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss> {
        match self {
            Coefficient::Constant(c) => c.set(keys, value),
            Coefficient::Table(points) => points.set(keys, value),
        }
    }
}

/// Inline rows are arrays (`M.0.1`); a file is not settable.
impl Numeric for MatrixSource {
    fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss> {
        match self {
            MatrixSource::Inline(rows) => rows.set(keys, value),
            MatrixSource::File(_) => Err(miss(
                keys,
                MissKind::NotNumber {
                    what: "a matrix file",
                    hint: "",
                },
            )),
        }
    }
}

impl Numeric for BPerpChoice {
    fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss> {
        match self {
            BPerpChoice::Matrix(m) => m.set(keys, value),
            BPerpChoice::Named(_) => Err(miss(
                keys,
                MissKind::NotNumber {
                    what: "a named annihilator",
                    hint: "",
                },
            )),
        }
    }
}

impl Numeric for CenteringChoice {
    fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss> {
        let (key, rest) = split(keys, "a table", "")?;
        match (key, self) {
            ("max_margin", CenteringChoice::MaxMargin(c))
            | ("feasibility", CenteringChoice::Feasibility(c)) => c.set(rest, value),
            (_, CenteringChoice::MaxMargin(_)) => Err(no_key(keys, &["max_margin"])),
            (_, CenteringChoice::Feasibility(_)) => Err(no_key(keys, &["feasibility"])),
            (_, CenteringChoice::Analytic) => Err(no_key(keys, &[])),
        }
    }
}

impl Numeric for PoleEntry {
    fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss> {
        match self {
            PoleEntry::Real(re) => re.set(keys, value),
            PoleEntry::Complex(pair) => pair.set(keys, value),
        }
    }
}

impl Numeric for InitialState {
    fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss> {
        let (key, rest) = split(keys, "a table", "")?;
        match (key, self) {
            ("profile", InitialState::Profile(p)) => p.set(rest, value),
            ("equilibrium_scale", InitialState::EquilibriumScale(s)) => s.set(rest, value),
            ("values", InitialState::Values(v)) => v.set(rest, value),
            (_, InitialState::Profile(_)) => Err(no_key(keys, &["profile"])),
            (_, InitialState::EquilibriumScale(_)) => Err(no_key(keys, &["equilibrium_scale"])),
            (_, InitialState::Values(_)) => Err(no_key(keys, &["values"])),
        }
    }
}

impl Numeric for OutputRowConfig {
    fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss> {
        let (key, rest) = split(keys, "a table", "")?;
        match (key, self) {
            ("at", OutputRowConfig::Point { at, .. }) => at.set(rest, value),
            ("weight", OutputRowConfig::Integral { weight, .. }) => weight.set(rest, value),
            (_, OutputRowConfig::Point { .. }) => Err(no_key(keys, &["at"])),
            (_, OutputRowConfig::Integral { .. }) => Err(no_key(keys, &["weight"])),
        }
    }
}

/// A parameter given as a number is set; one given as an expression is not a number.
impl Numeric for ValueConfig {
    fn set(&mut self, keys: &[&str], value: f64) -> Result<(), Miss> {
        match self {
            ValueConfig::Number(v) => v.set(keys, value),
            ValueConfig::Expr(_) => Err(miss(
                keys,
                MissKind::NotNumber {
                    what: "an expression",
                    hint: " (write the parameter as a number to sweep it, and the expression \
                           in terms of it)",
                },
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::load::parse_config;
    use std::path::Path;

    fn parsed(text: &str) -> Config {
        parse_config(text, Path::new("t.toml")).unwrap().config
    }

    fn pendulum() -> Config {
        parsed(include_str!("../../../configs/pendulum.toml"))
    }

    fn error(config: &mut Config, path: &str, value: f64) -> String {
        set_number(config, path, value).unwrap_err().to_string()
    }

    #[test]
    fn sets_numbers_terms_and_array_entries() {
        let mut c = parsed(crate::load::tests::MINI);
        set_number(&mut c, "feedback.lmi.Gamma2.identity", 7.0).unwrap();
        // A term the table leaves out is set as if written.
        set_number(&mut c, "feedback.lmi.Gamma2.CtC", 3.0).unwrap();
        let MatExpr::Terms(t) = &c.feedback["lmi"].gamma2 else {
            panic!("Gamma2 is a table of terms")
        };
        assert_eq!((t.identity, t.ctc), (Some(7.0), Some(3.0)));
        set_number(&mut c, "model.linear.J.0.1", 2.0).unwrap();
        let ModelConfig::Linear(l) = &c.model else {
            panic!("a linear model")
        };
        assert_eq!(
            l.j,
            MatrixSource::Inline(vec![vec![0.0, 2.0], vec![-1.0, 0.0]])
        );
        // An absent option of a known table: Dc·I stays, the observer's γ appears.
        set_number(&mut c, "observer.lqe.gamma", 0.5).unwrap();
        assert_eq!(c.observer["lqe"].gamma, Some(0.5));
    }

    #[test]
    fn counts_take_whole_values_only() {
        let mut c = parsed(include_str!("../../../configs/timoshenko.toml"));
        set_number(&mut c, "model.timoshenko.plant_n_d", 30.0).unwrap();
        let ModelConfig::Timoshenko(t) = &c.model else {
            panic!("the beam")
        };
        assert_eq!(t.plant_n_d, 30);
        let e = error(&mut c, "model.timoshenko.plant_n_d", 30.5);
        assert!(e.contains("`plant_n_d` is a count; 30.5"), "{e}");
        let e = error(&mut c, "simulation.record_every", -1.0);
        assert!(e.contains("whole non-negative"), "{e}");
    }

    #[test]
    fn nonlinear_parameters_given_as_numbers_are_settable() {
        let mut c = pendulum();
        set_number(&mut c, "model.nonlinear.parameters.m", 2.0).unwrap();
        set_number(&mut c, "model.nonlinear.equilibrium.value", 0.4).unwrap();
        let ModelConfig::Nonlinear(n) = &c.model else {
            panic!("a nonlinear model")
        };
        assert_eq!(n.parameters["m"], ValueConfig::Number(2.0));
        assert_eq!(n.equilibrium.value, Some(0.4));
        let e = error(&mut c, "model.nonlinear.parameters.I", 2.0);
        assert!(e.contains("`I` is an expression, not a number"), "{e}");
    }

    #[test]
    fn errors_name_the_missing_key_and_what_is_there() {
        let mut c = parsed(crate::load::tests::MINI);
        let cases = [
            (
                "feedback.lmi.Delta9",
                "no key `Delta9` here; keys present: `Gamma1`",
            ),
            (
                "feedback.lqr.Delta1",
                "no key `lqr` here; keys present: `lmi`",
            ),
            (
                "model.mems.k1",
                "no key `mems` here; keys present: `linear`",
            ),
            ("feedback.lmi.Gamma2", "`Gamma2` is a table, not a number"),
            (
                "feedback.lmi.Delta1.identity",
                "`Delta1` is a number c (meaning c·I",
            ),
            (
                "model.linear.J.2.0",
                "no key `2` here; keys present: `0`, `1`",
            ),
            ("model.linear.J", "`J` is an array, not a number"),
            (
                "simulation.horizon",
                "`simulation` is not written in the config",
            ),
            ("name", "`name` is a string, not a number"),
            ("observer.lqe.method", "`method` is a string, not a number"),
            ("feedback..Delta1", "empty component"),
        ];
        for (path, expected) in cases {
            let e = error(&mut c, path, 1.0);
            assert!(e.contains(expected), "{path}: {e}");
        }
        // The error is located at the longest prefix the config has.
        let e = set_number(&mut c, "feedback.lmi.Delta9", 1.0).unwrap_err();
        assert_eq!(e.found, "feedback.lmi");
        // A failed set leaves the config as it was.
        assert_eq!(c, parsed(crate::load::tests::MINI));
    }
}
