//! Stage 4 — records: design files (JSON) written and read back, controllers rebuilt from
//! them, and the flat design metrics of summaries and baselines.

use std::collections::BTreeMap;

use phs_core::dense::matmul;
use phs_core::PhController;
use phs_lmi::design::DesignRecord;
use phs_lmi::observer::ObserverGain;
use serde::Deserialize;

use crate::design::{DesignOutcome, DesignSet, ObserverOutcome};
use crate::error::PipelineError;
use crate::pipeline::Setup;

/// Rebuilds a controller from a saved design record.
pub fn controller_from_record(rec: &DesignRecord) -> Result<PhController, PipelineError> {
    PhController::new(
        rec.jc.clone(),
        rec.rc.clone(),
        rec.qc.clone(),
        rec.bc.clone(),
        rec.dc.clone(),
    )
    .map_err(PipelineError::from)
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
    if let Some(r) = d.relax {
        m.insert("relax.t_used".into(), r.t_used);
    }
    let k = &d.record.k;
    m.insert("norm_K".into(), k.norm_l2());
    m.insert("norm_L".into(), d.record.l.norm_l2());
    m
}

/// A compact ASCII identifier (`closed loop (A_D − BK, …)` → `closed_loop_A_D_BK`): runs of
/// other characters become one `_`, trimmed at both ends.
pub fn slug(s: &str) -> String {
    let mut out = String::new();
    for c in s.chars() {
        if c.is_ascii_alphanumeric() || c == '.' {
            out.push(c);
        } else if !out.ends_with('_') {
            out.push('_');
        }
    }
    out.trim_matches('_').to_string()
}

/// Sanity helper for tests: `‖A_D − LC − BK − (J_c − R_c)Q_c‖ / ‖A_D‖` recomputed here.
pub fn matching_residual(s: &Setup, d: &DesignOutcome) -> f64 {
    let phs = &s.design.phs;
    let a = phs.a();
    let b = phs.b();
    let c = phs.c();
    let ad = &a - &matmul(matmul(b, s.dc.as_ref()).as_ref(), c.as_ref());
    let lhs = &(&ad - &matmul(d.record.l.as_ref(), c.as_ref())) - &matmul(b, d.record.k.as_ref());
    let rhs = d.controller.a();
    (&lhs - &rhs).norm_l2() / ad.norm_l2()
}

/// The JSON written by `cargo xtask design`: `{"designs": {NAME: record}, "failed": {NAME: msg}}`.
pub fn designs_to_json(set: &DesignSet) -> serde_json::Value {
    let mut designs = serde_json::Map::new();
    let mut failed = serde_json::Map::new();
    for (k, d) in &set.designs {
        match d {
            Ok(d) => {
                designs.insert(
                    k.clone(),
                    serde_json::to_value(&d.record).unwrap_or_default(),
                );
            }
            Err(e) => {
                failed.insert(k.clone(), serde_json::Value::String(e.to_string()));
            }
        }
    }
    let mut v = serde_json::json!({ "designs": designs });
    if !failed.is_empty() {
        v["failed"] = serde_json::Value::Object(failed);
    }
    v
}

/// Rebuilds a design set from the JSON of [`designs_to_json`] (each record's controller is
/// re-validated; the observer gains are taken from the records, keyed by their observer name).
pub fn designs_from_json(text: &str, file: &str) -> Result<DesignSet, PipelineError> {
    #[derive(Deserialize)]
    struct File {
        designs: BTreeMap<String, DesignRecord>,
    }
    let f: File = serde_json::from_str(text).map_err(|e| PipelineError::file(file, e))?;
    let mut set = DesignSet::default();
    for (name, rec) in f.designs {
        let controller = controller_from_record(&rec)
            .map_err(|e| PipelineError::file(file, format!("designs.{name}: {e}")))?;
        if let Some(obs) = rec.params.get("observer").and_then(|v| v.as_str()) {
            let gain = ObserverGain {
                l: rec.l.clone(),
                method: rec.certificate.observer.method.clone(),
                dual: None,
                p: None,
                certificate: rec.certificate.observer.clone(),
                solver: None,
            };
            set.observers
                .entry(obs.to_string())
                .or_insert(Ok(ObserverOutcome { gain, seconds: 0.0 }));
        }
        let relax = rec
            .params
            .get("relax")
            .and_then(|v| serde_json::from_value(v.clone()).ok())
            .flatten();
        set.designs.insert(
            name,
            Ok(DesignOutcome {
                record: rec,
                controller,
                relax,
                seconds: 0.0,
            }),
        );
    }
    Ok(set)
}
