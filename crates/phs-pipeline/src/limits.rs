//! Resource limits, checked before any model is built, any matrix is allocated or any time loop
//! starts.
//!
//! A config can ask for more than the machine has (`design_n_d = 100000` is a dense 400 000-state
//! LMI; `horizon = 1e7` with `dt = 1e-3` is 10¹⁰ steps). Each quantity below is estimated from
//! the config alone and compared with a limit; the error names the key, the estimate and the
//! environment variable that raises the limit:
//!
//! | limit | default | environment variable |
//! |---|---|---|
//! | states of the design model (dense n×n matrices, LMIs) | 4 000 | `PHS_OBSF_MAX_DESIGN_STATES` |
//! | states of the simulation plant (sparse) | 2 000 000 | `PHS_OBSF_MAX_PLANT_STATES` |
//! | time steps of one simulation | 100 000 000 | `PHS_OBSF_MAX_STEPS` |
//! | recorded values of one simulation (samples × signals, 8 bytes each) | 250 000 000 | `PHS_OBSF_MAX_RECORDED` |
//! | entries of one matrix read from a file | 16 000 000 | `PHS_OBSF_MAX_MATRIX_ENTRIES` |
//! | points of one sweep (a grid's product, a points file's rows) or evaluations of one tune | 1 000 000 | `PHS_OBSF_MAX_SWEEP_POINTS` |
//! | parameters of one sweep or tune (grid keys, points-file columns, `--param`s) | 64 | `PHS_OBSF_MAX_SWEEP_PARAMS` |
//!
//! The variable holds a positive integer (`1e9` notation is accepted too).

use std::fmt;

/// Every number of a config (and every matrix entry) must be 0 or have a magnitude in this
/// range: the discretization and the LMIs multiply a few of them together (`A = (J − R)Q`,
/// `QᵀΛQ`, `1/h²`), and `(1e100)³` is still a finite f64.
pub const MAGNITUDE_RANGE: (f64, f64) = (1e-100, 1e100);

/// The limits in force.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Largest design model (states).
    pub design_states: u64,
    /// Largest simulation plant (states).
    pub plant_states: u64,
    /// Most time steps of one simulation.
    pub steps: u64,
    /// Most recorded values (samples × signals) of one simulation.
    pub recorded: u64,
    /// Most entries of one matrix file.
    pub matrix_entries: u64,
    /// Most points of one sweep, or evaluations of one tune.
    pub sweep_points: u64,
    /// Most parameters of one sweep or tune.
    pub sweep_params: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            design_states: 4_000,
            plant_states: 2_000_000,
            steps: 100_000_000,
            recorded: 250_000_000,
            matrix_entries: 16_000_000,
            sweep_points: 1_000_000,
            sweep_params: 64,
        }
    }
}

/// Which limit was exceeded (and how to raise it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limit {
    /// [`Limits::design_states`].
    DesignStates,
    /// [`Limits::plant_states`].
    PlantStates,
    /// [`Limits::steps`].
    Steps,
    /// [`Limits::recorded`].
    Recorded,
    /// [`Limits::matrix_entries`].
    MatrixEntries,
    /// [`Limits::sweep_points`].
    SweepPoints,
    /// [`Limits::sweep_params`].
    SweepParams,
}

impl Limit {
    /// The environment variable that sets this limit.
    pub fn env_var(self) -> &'static str {
        match self {
            Limit::DesignStates => "PHS_OBSF_MAX_DESIGN_STATES",
            Limit::PlantStates => "PHS_OBSF_MAX_PLANT_STATES",
            Limit::Steps => "PHS_OBSF_MAX_STEPS",
            Limit::Recorded => "PHS_OBSF_MAX_RECORDED",
            Limit::MatrixEntries => "PHS_OBSF_MAX_MATRIX_ENTRIES",
            Limit::SweepPoints => "PHS_OBSF_MAX_SWEEP_POINTS",
            Limit::SweepParams => "PHS_OBSF_MAX_SWEEP_PARAMS",
        }
    }

    fn what(self) -> &'static str {
        match self {
            Limit::DesignStates => "design-model states",
            Limit::PlantStates => "plant states",
            Limit::Steps => "time steps",
            Limit::Recorded => "recorded values",
            Limit::MatrixEntries => "matrix entries",
            Limit::SweepPoints => "points",
            Limit::SweepParams => "parameters",
        }
    }

    const ALL: [Limit; 7] = [
        Limit::DesignStates,
        Limit::PlantStates,
        Limit::Steps,
        Limit::Recorded,
        Limit::MatrixEntries,
        Limit::SweepPoints,
        Limit::SweepParams,
    ];
}

/// An estimate over a limit.
#[derive(Debug, Clone, PartialEq)]
pub struct OverLimit {
    /// The limit.
    pub limit: Limit,
    /// The estimate (may be astronomically large, hence f64).
    pub estimate: f64,
    /// The limit in force.
    pub max: u64,
    /// How the estimate was formed (e.g. "4 variables × 100000 elements").
    pub how: String,
}

impl fmt::Display for OverLimit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} = {} {}, over the limit of {} (set {} to raise it)",
            self.how,
            show_count(self.estimate),
            self.limit.what(),
            self.max,
            self.limit.env_var()
        )
    }
}

/// A count for messages: an integer when it is one of reasonable size, else `1.0e10` notation.
pub fn show_count(v: f64) -> String {
    if v.is_finite() && v.abs() < 1e15 && v.fract() == 0.0 {
        format!("{}", v as i64)
    } else {
        format!("{v:.3e}")
    }
}

/// A limit variable that is set but not a positive number.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("environment variable {var} = `{}` is not a positive integer", crate::quote::shown(.value))]
pub struct BadLimitVar {
    /// The variable.
    pub var: &'static str,
    /// Its value.
    pub value: String,
}

impl Limits {
    /// The defaults, overridden by the `PHS_OBSF_MAX_*` environment variables that are set.
    pub fn from_env() -> Result<Self, BadLimitVar> {
        let mut l = Limits::default();
        for limit in Limit::ALL {
            let var = limit.env_var();
            if let Ok(value) = std::env::var(var) {
                let v = parse_limit(&value).ok_or(BadLimitVar {
                    var,
                    value: value.clone(),
                })?;
                *l.slot(limit) = v;
            }
        }
        Ok(l)
    }

    fn slot(&mut self, limit: Limit) -> &mut u64 {
        match limit {
            Limit::DesignStates => &mut self.design_states,
            Limit::PlantStates => &mut self.plant_states,
            Limit::Steps => &mut self.steps,
            Limit::Recorded => &mut self.recorded,
            Limit::MatrixEntries => &mut self.matrix_entries,
            Limit::SweepPoints => &mut self.sweep_points,
            Limit::SweepParams => &mut self.sweep_params,
        }
    }

    /// The limit value of `limit`.
    pub fn get(&self, limit: Limit) -> u64 {
        let mut c = *self;
        *c.slot(limit)
    }

    /// `Err` when `estimate` (described by `how`) exceeds `limit`, or is not a finite number.
    pub fn check(
        &self,
        limit: Limit,
        estimate: f64,
        how: impl Into<String>,
    ) -> Result<(), OverLimit> {
        let max = self.get(limit);
        if estimate.is_finite() && estimate <= max as f64 {
            Ok(())
        } else {
            Err(OverLimit {
                limit,
                estimate,
                max,
                how: how.into(),
            })
        }
    }
}

fn parse_limit(s: &str) -> Option<u64> {
    let s = s.trim().replace('_', "");
    if let Ok(v) = s.parse::<u64>() {
        return (v > 0).then_some(v);
    }
    let f: f64 = s.parse().ok()?;
    (f >= 1.0 && f.is_finite() && f.fract() == 0.0 && f < u64::MAX as f64).then_some(f as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_limits_and_reports_estimates() {
        assert_eq!(parse_limit("5000"), Some(5000));
        assert_eq!(parse_limit("1e9"), Some(1_000_000_000));
        assert_eq!(parse_limit("1_000"), Some(1000));
        assert_eq!(parse_limit("0"), None);
        assert_eq!(parse_limit("-3"), None);
        assert_eq!(parse_limit("lots"), None);
        let l = Limits::default();
        assert!(l.check(Limit::Steps, 1e8, "x").is_ok());
        let e = l.check(Limit::Steps, 1e10, "horizon / dt").unwrap_err();
        let s = e.to_string();
        assert!(
            s.contains("horizon / dt = 10000000000 time steps")
                && s.contains("limit of 100000000")
                && s.contains("PHS_OBSF_MAX_STEPS"),
            "{s}"
        );
        assert!(l.check(Limit::Steps, f64::INFINITY, "x").is_err());
        assert!(l.check(Limit::Steps, f64::NAN, "x").is_err());
        assert_eq!(show_count(1e300), "1.000e300");
    }
}
