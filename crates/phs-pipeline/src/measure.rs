//! What a closed loop measured for a tune: [`Measured`] (the `tune` of a point's record), the
//! [`Metric`]s that objectives and constraints name, and the measurements of a robust tune's
//! variants ([`VariantResult`]).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::config::TuneObjective;
use crate::simulation::SimOutcome;

/// A quantity of the closed loop that constraints can bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// Settling time \[s\] (the penalty `T·(1 + d)` if not settled).
    SettlingTime,
    /// Overshoot relative to the initial deviation.
    Overshoot,
    /// `∫|e| dt / |e(0)|` \[s\].
    Iae,
    /// `∫e² dt / e(0)²` \[s\].
    Ise,
    /// `∫t|e| dt / |e(0)|` \[s²\].
    Itae,
    /// Peak control effort `max_t |u − u*|` (over the inputs).
    PeakU,
    /// Certified Hurwitz margin of the closed loop `[[A_D, −BK], [LC, (J_c−R_c)Q_c]]` [1/s].
    ClosedLoopMargin,
    /// Certified Hurwitz margin of the error dynamics `A_D − LC` [1/s].
    ErrorDynamicsMargin,
    /// Smallest relative margin of the certified bounds (Γ₁ ⪯ R_c ⪯ Γ₂, Δ₁ ⪯ Q_c ⪯ Δ₂).
    MinRelativeBound,
}

impl Metric {
    /// All metrics with their names in constraints.
    pub const ALL: [(Metric, &'static str); 9] = [
        (Metric::SettlingTime, "settling_time"),
        (Metric::Overshoot, "overshoot"),
        (Metric::Iae, "iae"),
        (Metric::Ise, "ise"),
        (Metric::Itae, "itae"),
        (Metric::PeakU, "peak_u"),
        (Metric::ClosedLoopMargin, "closed_loop_margin"),
        (Metric::ErrorDynamicsMargin, "error_dynamics_margin"),
        (Metric::MinRelativeBound, "min_relative_bound"),
    ];

    /// The name used in constraints and tables.
    pub fn name(self) -> &'static str {
        Metric::ALL
            .iter()
            .find(|(m, _)| *m == self)
            .map_or("?", |(_, n)| n)
    }
}

impl From<TuneObjective> for Metric {
    fn from(o: TuneObjective) -> Self {
        match o {
            TuneObjective::SettlingTime => Metric::SettlingTime,
            TuneObjective::Overshoot => Metric::Overshoot,
            TuneObjective::Iae => Metric::Iae,
            TuneObjective::Ise => Metric::Ise,
            TuneObjective::Itae => Metric::Itae,
            TuneObjective::PeakU => Metric::PeakU,
        }
    }
}

/// What one evaluation measured (stored under `"tune"` in its JSON-lines record; a non-finite
/// number, written as `null`, reads back as NaN).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Measured {
    /// Settling time \[s\], if the loop settled within the horizon.
    pub settling_time: Option<f64>,
    /// `|s(T) − target| / |s(0) − target|`.
    #[serde(deserialize_with = "crate::json::number_or_nan")]
    pub final_deviation_rel: f64,
    /// Overshoot relative to the initial deviation (0 if none).
    #[serde(deserialize_with = "crate::json::number_or_nan")]
    pub overshoot: f64,
    /// `∫|e| dt / |e(0)|` \[s\].
    #[serde(deserialize_with = "crate::json::number_or_nan")]
    pub iae: f64,
    /// `∫e² dt / e(0)²` \[s\].
    #[serde(deserialize_with = "crate::json::number_or_nan")]
    pub ise: f64,
    /// `∫t|e| dt / |e(0)|` \[s²\].
    #[serde(default = "nan", deserialize_with = "crate::json::number_or_nan")]
    pub itae: f64,
    /// Peak control effort `max_t |u − u*|` over the inputs (`None` if not measured).
    #[serde(default)]
    pub peak_u: Option<f64>,
    /// Horizon \[s\].
    #[serde(deserialize_with = "crate::json::number_or_nan")]
    pub horizon: f64,
    /// Certified closed-loop Hurwitz margin (OBSF scenarios).
    pub closed_loop_margin: Option<f64>,
    /// Certified margin of the error dynamics.
    pub error_dynamics_margin: Option<f64>,
    /// Smallest relative margin of the certified bounds (OBSF scenarios).
    pub min_relative_bound: Option<f64>,
}

impl Measured {
    /// The value of a metric (`None` if the scenario does not have it, e.g. no closed-loop
    /// margin without an OBSF design).
    pub fn metric(&self, m: Metric) -> Option<f64> {
        match m {
            Metric::SettlingTime => Some(
                self.settling_time
                    .unwrap_or(self.horizon * (1.0 + self.final_deviation_rel)),
            ),
            Metric::Overshoot => Some(self.overshoot),
            Metric::Iae => Some(self.iae),
            Metric::Ise => Some(self.ise),
            Metric::Itae => Some(self.itae),
            Metric::PeakU => self.peak_u,
            Metric::ClosedLoopMargin => self.closed_loop_margin,
            Metric::ErrorDynamicsMargin => self.error_dynamics_margin,
            Metric::MinRelativeBound => self.min_relative_bound,
        }
    }
}

/// The measurements of one variant, stored in the point's record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VariantResult {
    /// The variant (`Robustness::name` of the tune).
    pub name: String,
    /// What was measured, if the variant was designed and simulated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tune: Option<Measured>,
    /// Why not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

fn nan() -> f64 {
    f64::NAN
}

/// What a tune measures on one simulated point.
pub fn measure(sim: &SimOutcome, margins: &BTreeMap<String, f64>) -> Measured {
    let m = &sim.metrics;
    // The error integrals and the effort come from the trackers: every integration step.
    let (iae, ise, itae) = m.relative_integrals().unwrap_or((0.0, 0.0, 0.0));
    let peak_u = sim
        .inputs
        .iter()
        .map(|u| u.max_abs_deviation)
        .reduce(f64::max);
    let dev0 = (m.initial - m.spec.target).abs();
    let final_deviation_rel = if dev0 > 0.0 {
        (m.final_value - m.spec.target).abs() / dev0
    } else {
        0.0
    };
    let closed_loop_margin = margins
        .iter()
        .find(|(k, _)| k.starts_with("margin.hurwitz.closed_loop"))
        .map(|(_, v)| *v);
    Measured {
        settling_time: m.settling.time(),
        final_deviation_rel,
        overshoot: m.overshoot_fraction.unwrap_or(0.0),
        iae,
        ise,
        itae,
        peak_u,
        horizon: sim.horizon,
        closed_loop_margin,
        error_dynamics_margin: margins.get("margin.error_dynamics").copied(),
        min_relative_bound: margins.get("margin.min_relative_bound").copied(),
    }
}
