//! Stage 4 — records: design files (JSON) written and read back, and controllers rebuilt from
//! them.

use std::collections::BTreeMap;

use phs_core::dense::matmul;
use phs_core::PhController;
use phs_lmi::design::DesignRecord;
use phs_lmi::observer::ObserverGain;
use phs_lmi::observer_structure::ObserverStructure;
use serde::{Deserialize, Serialize};

use crate::design::{DesignOutcome, DesignParams, DesignSet, ObserverOutcome};
use crate::error::PipelineError;
use crate::setup::Setup;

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

/// One record of a design file: the design layer's record and what the design was made from
/// (its fields and `params` side by side in the JSON object).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignEntry {
    /// Both stages, certificates, solver summary.
    #[serde(flatten)]
    pub record: DesignRecord,
    /// The config entries and relax details.
    pub params: DesignParams,
}

impl DesignEntry {
    /// The record of a certified design.
    pub fn of(d: &DesignOutcome) -> Self {
        DesignEntry {
            record: d.record.clone(),
            params: d.params.clone(),
        }
    }
}

/// A design file (`cargo xtask design --out`): `{"designs": {NAME: record}, "failed": {NAME:
/// msg}}`, `failed` omitted when every design succeeded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignsFile {
    /// The certified designs.
    pub designs: BTreeMap<String, DesignEntry>,
    /// The designs that failed, with their errors.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub failed: BTreeMap<String, String>,
}

impl DesignsFile {
    /// The file of a design set.
    pub fn of(set: &DesignSet) -> Self {
        let mut file = DesignsFile {
            designs: BTreeMap::new(),
            failed: BTreeMap::new(),
        };
        for (k, d) in &set.designs {
            match d {
                Ok(d) => {
                    file.designs.insert(k.clone(), DesignEntry::of(d));
                }
                Err(e) => {
                    file.failed.insert(k.clone(), e.to_string());
                }
            }
        }
        file
    }

    /// The design set of the file's records (each record's controller is re-validated; the
    /// observer gains are taken from the records, see [`DesignSet::of_designs`]). `file` names
    /// the file in errors.
    pub fn into_set(self, file: &str) -> Result<DesignSet, PipelineError> {
        let mut designs = BTreeMap::new();
        for (name, DesignEntry { record, params }) in self.designs {
            let controller = controller_from_record(&record)
                .map_err(|e| PipelineError::file(file, format!("designs.{name}: {e}")))?;
            let outcome = DesignOutcome {
                record,
                params,
                controller,
                seconds: 0.0,
            };
            designs.insert(name, outcome);
        }
        Ok(DesignSet::of_designs(designs))
    }
}

impl DesignSet {
    /// The set of certified `designs` with the observer of each taken from its record, keyed by
    /// the observer's name (the first design of an observer gives its gain).
    pub fn of_designs(designs: BTreeMap<String, DesignOutcome>) -> Self {
        let mut set = DesignSet::default();
        for (name, d) in designs {
            set.observers
                .entry(d.params.observer.clone())
                .or_insert_with(|| {
                    let observer = &d.record.certificate.observer;
                    let lqe_weights = match &d.record.observer_structure {
                        Some(ObserverStructure::Lqe { weights, .. }) => weights.clone(),
                        _ => None,
                    };
                    let gain = ObserverGain {
                        l: d.record.l.clone(),
                        method: observer.method.clone(),
                        dual: None,
                        p: None,
                        certificate: observer.clone(),
                        solver: None,
                    };
                    Ok(ObserverOutcome {
                        gain,
                        lqe_weights,
                        seconds: 0.0,
                    })
                });
            set.designs.insert(name, Ok(d));
        }
        set
    }
}

/// Rebuilds a design set from the text of a design file (see [`DesignsFile::into_set`]), each
/// record's certificate recomputed from its matrices first ([`phs_lmi::recheck::recheck`]).
pub fn designs_from_json(text: &str, file: &str) -> Result<DesignSet, PipelineError> {
    let f: DesignsFile = serde_json::from_str(text).map_err(|e| PipelineError::file(file, e))?;
    for (name, entry) in &f.designs {
        phs_lmi::recheck::recheck(&entry.record)
            .map_err(|e| PipelineError::file(file, format!("designs.{name}: {e}")))?;
    }
    f.into_set(file)
}
