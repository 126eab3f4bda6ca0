//! Regression baselines: measured metrics (settling times, overshoot, certificate margins) per
//! config and scenario, compared with a committed `configs/baselines.toml` within stated
//! tolerances.
//!
//! ```toml
//! [tolerances]
//! default = { rel = 1e-3, abs = 1e-12 }
//! settling_time = { rel = 0.02, abs = 0.01 }
//!
//! [metrics.timoshenko.obsf_lmi]
//! settled = true
//! settling_time = 3.21
//! overshoot = 0.12
//! ```
//!
//! A metric's tolerance is the entry whose name is the longest prefix of the metric's name
//! (`margin.` matches `margin.Qc_minus_Delta1`), else `default`. A number passes when
//! `|measured − baseline| ≤ abs + rel·|baseline|`; other values must be equal.

use std::collections::BTreeMap;
use std::path::Path;

use phs_lmi::design::DesignOptions;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{invalid, PipelineError};
use crate::metrics::{design_metrics, sim_metrics, MetricSet, MetricValue};
use crate::setup::Setup;
use crate::simulation::{SimOutcome, TimeSettings};

/// A tolerance `|x − x₀| ≤ abs + rel·|x₀|`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerance {
    /// Relative part.
    pub rel: f64,
    /// Absolute part.
    pub abs: f64,
}

/// Measured metrics: config → scenario (or design) → metric → value.
pub type Metrics = BTreeMap<String, BTreeMap<String, MetricSet>>;

/// The baseline file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Baselines {
    /// Tolerances by metric-name prefix (must contain `default`).
    pub tolerances: BTreeMap<String, Tolerance>,
    /// The committed values.
    #[serde(default)]
    pub metrics: Metrics,
}

/// One disagreement.
#[derive(Debug, Clone, PartialEq)]
pub struct Drift {
    /// `config.scenario.metric`.
    pub key: String,
    /// Baseline value (None: missing from the baseline).
    pub baseline: Option<MetricValue>,
    /// Measured value (None: no longer measured).
    pub measured: Option<MetricValue>,
    /// Tolerance applied, if numeric.
    pub tolerance: Option<Tolerance>,
}

impl Baselines {
    /// Reads a baseline file.
    pub fn load(path: &Path) -> Result<Self, PipelineError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| PipelineError::io("read baseline", path, e))?;
        Self::parse(&text, path)
    }

    /// Parses a baseline file's text; errors name `origin`, line and column.
    pub fn parse(text: &str, origin: &Path) -> Result<Self, PipelineError> {
        let b: Baselines = toml::from_str(text).map_err(|e| {
            let loc = e
                .span()
                .map(|s| {
                    let (l, c) = crate::loaded::line_col(text, s.start);
                    format!(":{l}:{c}")
                })
                .unwrap_or_default();
            invalid(format!("{}{loc}: {}", origin.display(), e.message().trim()))
        })?;
        if !b.tolerances.contains_key("default") {
            return Err(invalid(format!(
                "{}: tolerances.default is required",
                origin.display()
            )));
        }
        Ok(b)
    }

    /// Serializes as TOML (for `--bless`).
    pub fn to_toml(&self) -> Result<String, PipelineError> {
        let body = toml::to_string(self)
            .map_err(|e| invalid(format!("cannot serialize baselines: {e}")))?;
        Ok(format!(
            "# Regression baselines of `cargo xtask regress` (rewritten by `cargo xtask regress --bless`).\n\
             # A metric passes when |measured − baseline| ≤ abs + rel·|baseline|, with the tolerance\n\
             # whose name is the longest prefix of the metric name (else `default`).\n\n{body}"
        ))
    }

    /// The tolerance for a metric name.
    pub fn tolerance_for(&self, metric: &str) -> Tolerance {
        self.tolerances
            .iter()
            .filter(|(k, _)| k.as_str() != "default" && metric.starts_with(k.as_str()))
            .max_by_key(|(k, _)| k.len())
            .map(|(_, t)| *t)
            .unwrap_or_else(|| self.tolerances["default"])
    }

    /// Compares measured metrics against the baseline (only the configs present in `measured`).
    pub fn compare(&self, measured: &Metrics) -> Vec<Drift> {
        let mut drifts = Vec::new();
        let empty = BTreeMap::new();
        for (cfg, scen) in measured {
            let base_cfg = self.metrics.get(cfg).unwrap_or(&empty);
            let names: std::collections::BTreeSet<&String> =
                scen.keys().chain(base_cfg.keys()).collect();
            for s in names {
                let m = scen.get(s);
                let b = base_cfg.get(s);
                let empty_m = BTreeMap::new();
                let (m, b) = (m.unwrap_or(&empty_m), b.unwrap_or(&empty_m));
                let keys: std::collections::BTreeSet<&String> = m.keys().chain(b.keys()).collect();
                for k in keys {
                    let key = format!("{cfg}.{s}.{k}");
                    match (b.get(k), m.get(k)) {
                        (Some(bv), Some(mv)) => {
                            let tol = self.tolerance_for(k);
                            let ok = match (as_f64(bv), as_f64(mv)) {
                                (Some(x0), Some(x)) => {
                                    (x - x0).abs() <= tol.abs + tol.rel * x0.abs()
                                        || (x.is_nan() && x0.is_nan())
                                }
                                _ => bv == mv,
                            };
                            if !ok {
                                drifts.push(Drift {
                                    key,
                                    baseline: Some(bv.clone()),
                                    measured: Some(mv.clone()),
                                    tolerance: as_f64(bv).map(|_| tol),
                                });
                            }
                        }
                        (bv, mv) => drifts.push(Drift {
                            key,
                            baseline: bv.cloned(),
                            measured: mv.cloned(),
                            tolerance: None,
                        }),
                    }
                }
            }
        }
        drifts
    }
}

fn as_f64(v: &MetricValue) -> Option<f64> {
    v.as_f64()
}

fn show(v: &Option<MetricValue>) -> String {
    match v {
        None => "(missing)".into(),
        Some(v) => v.to_string(),
    }
}

/// A readable diff table of drifts.
pub fn format_drifts(drifts: &[Drift]) -> String {
    let mut s = String::new();
    let w = drifts.iter().map(|d| d.key.len()).max().unwrap_or(6).max(6);
    s.push_str(&format!(
        "{:w$}  {:>14}  {:>14}  {:>12}  tolerance\n",
        "metric", "baseline", "measured", "diff"
    ));
    for d in drifts {
        let diff = match (&d.baseline, &d.measured) {
            (Some(b), Some(m)) => match (as_f64(b), as_f64(m)) {
                (Some(b), Some(m)) => format!("{:+.3e}", m - b),
                _ => "≠".into(),
            },
            _ => "—".into(),
        };
        let tol = d
            .tolerance
            .map(|t| format!("abs {:.1e} + rel {:.1e}", t.abs, t.rel))
            .unwrap_or_else(|| "exact".into());
        s.push_str(&format!(
            "{:w$}  {:>14}  {:>14}  {:>12}  {tol}\n",
            d.key,
            show(&d.baseline),
            show(&d.measured),
            diff
        ));
    }
    s
}

/// Recomputes the designs and closed loops of `[regress]` (fixed horizon, step and plant
/// resolution) and returns their flat metrics keyed by `scenario.NAME` / `design.NAME`. A failed
/// design or scenario is measured as `status = "failed"` and reported to `failed` (what failed,
/// e.g. ``design `obsf` ``, and why).
pub fn measure(
    setup: &Setup,
    opts: &DesignOptions,
    failed: &(dyn Fn(&str, &PipelineError) + Sync),
) -> Result<Metrics, PipelineError> {
    let loaded = &setup.loaded;
    let rc = loaded.config.regress.as_ref().ok_or_else(|| {
        PipelineError::from(loaded.error("regress", "the config has no [regress] table"))
    })?;
    let set = setup.design_for(&rc.scenarios, opts)?;
    let plant = setup.plant(rc.plant_n_d)?;
    let time = TimeSettings {
        horizon: rc.horizon,
        dt: rc.dt,
        record_every: 1,
    };
    let mut per = BTreeMap::new();
    // A failed design or scenario is a metric too (`status = "failed"`): if it starts (or
    // stops) failing, that is a drift.
    let status = |ok: bool| MetricValue::Text(if ok { "ok" } else { "failed" }.into());
    for (name, d) in &set.designs {
        let mut m = MetricSet::new();
        if let Ok(d) = d {
            m = design_metrics(d)
                .into_iter()
                .map(|(k, v)| (k, MetricValue::Number(v)))
                .collect();
        }
        if let Err(e) = d {
            failed(&format!("design `{name}`"), e);
        }
        m.insert("status".into(), status(d.is_ok()));
        per.insert(format!("design.{name}"), m);
    }
    let sims: Vec<(String, Result<SimOutcome, PipelineError>)> = rc
        .scenarios
        .par_iter()
        .map(|s| (s.clone(), setup.run_scenario(&plant, &set, s, Some(time))))
        .collect();
    for (s, r) in sims {
        let mut m = r.as_ref().map(sim_metrics).unwrap_or_default();
        if let Err(e) = &r {
            failed(&format!("scenario `{s}`"), e);
        }
        m.insert("status".into(), status(r.is_ok()));
        per.insert(format!("scenario.{s}"), m);
    }
    let mut out = BTreeMap::new();
    out.insert(loaded.config.name.clone(), per);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> Baselines {
        toml::from_str(
            r#"
[tolerances]
default = { rel = 1e-3, abs = 0.0 }
settling_time = { rel = 0.02, abs = 0.01 }
"margin." = { rel = 0.1, abs = 0.0 }

[metrics.beam.obsf]
settled = true
settling_time = 3.0
overshoot = 0.5
"margin.Qc" = 1.0
"#,
        )
        .unwrap()
    }

    fn measured(ts: f64, settled: bool) -> Metrics {
        let mut m = BTreeMap::new();
        m.insert("settled".to_string(), MetricValue::Flag(settled));
        m.insert("settling_time".to_string(), MetricValue::Number(ts));
        m.insert("overshoot".to_string(), MetricValue::Number(0.5));
        m.insert("margin.Qc".to_string(), MetricValue::Number(1.05));
        let mut s = BTreeMap::new();
        s.insert("obsf".to_string(), m);
        let mut c = BTreeMap::new();
        c.insert("beam".to_string(), s);
        c
    }

    #[test]
    fn within_tolerance_passes_and_drift_fails_readably() {
        let b = base();
        assert_eq!(b.tolerance_for("margin.Qc").rel, 0.1);
        assert!(b.compare(&measured(3.05, true)).is_empty());
        let d = b.compare(&measured(3.2, false));
        assert_eq!(d.len(), 2, "{d:?}");
        let txt = format_drifts(&d);
        assert!(
            txt.contains("beam.obsf.settling_time") && txt.contains("beam.obsf.settled"),
            "{txt}"
        );
        let round: Baselines = toml::from_str(&b.to_toml().unwrap()).unwrap();
        assert_eq!(round, b);
    }
}
