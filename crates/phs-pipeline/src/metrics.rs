//! Flat metrics: the measured values of a simulated scenario (settled, settling time,
//! overshoot, final deviation) and of a design (certificate margins, norms), as summaries,
//! sweep records and regression baselines hold them.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::design::DesignOutcome;
use crate::names::slug;
use crate::simulation::SimOutcome;

/// One measured value: a flag (`settled`), a number (times, margins) or a status word
/// (`status = "ok"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum MetricValue {
    /// A yes/no property.
    Flag(bool),
    /// A measured number (integers in a baseline file read as numbers; JSON's `null`, how a
    /// non-finite number is written, as NaN).
    Number(#[serde(deserialize_with = "crate::json::number_or_nan")] f64),
    /// A status word.
    Text(String),
}

impl MetricValue {
    /// The number, if this is one.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            MetricValue::Number(v) => Some(*v),
            _ => None,
        }
    }
}

impl std::fmt::Display for MetricValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MetricValue::Flag(b) => write!(f, "{b}"),
            MetricValue::Number(v) => write!(f, "{v:.6e}"),
            MetricValue::Text(s) => write!(f, "{s:?}"),
        }
    }
}

/// The metrics of one scenario or design: metric → value.
pub type MetricSet = BTreeMap<String, MetricValue>;

/// Flat metrics of a simulated scenario.
pub fn sim_metrics(s: &SimOutcome) -> MetricSet {
    let m = &s.metrics;
    let mut out = BTreeMap::new();
    let settled = m.settling.time();
    out.insert("settled".into(), MetricValue::Flag(settled.is_some()));
    if let Some(t) = settled {
        out.insert("settling_time".into(), MetricValue::Number(t));
    }
    if let Some(o) = m.overshoot_fraction {
        out.insert("overshoot".into(), MetricValue::Number(o));
    }
    let dev0 = (m.initial - m.spec.target).abs();
    if dev0 > 0.0 {
        out.insert(
            "final_deviation_rel".into(),
            MetricValue::Number((m.final_value - m.spec.target).abs() / dev0),
        );
    }
    out
}

/// Flat metrics of a design (certificate margins), for summaries and baselines.
pub fn design_metrics(d: &DesignOutcome) -> BTreeMap<String, f64> {
    let mut m = BTreeMap::new();
    let c = &d.record.certificate;
    m.insert(
        "margin.error_dynamics".into(),
        c.observer.error_dynamics.margin,
    );
    for h in &c.feedback.hurwitz {
        m.insert(format!("margin.hurwitz.{}", slug(&h.name)), h.margin);
    }
    let min_rel = c
        .feedback
        .bounds
        .iter()
        .map(|b| b.relative_margin)
        .fold(f64::INFINITY, f64::min);
    m.insert("margin.min_relative_bound".into(), min_rel);
    m.insert("matching_residual".into(), c.feedback.matching_residual);
    if let Some(r) = d.params.relax {
        m.insert("relax.t_used".into(), r.t_used);
    }
    let k = &d.record.k;
    m.insert("norm_K".into(), k.norm_l2());
    m.insert("norm_L".into(), d.record.l.norm_l2());
    m
}
