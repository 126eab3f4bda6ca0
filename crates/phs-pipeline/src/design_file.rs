//! Reading a `design --out` file back for `simulate --design`, checked against the config's
//! model: a design made for another model (or a stale one) is an error, not a simulation.
//!
//! For every record `designs.NAME`:
//!
//! * every matrix has the shape the config's model implies (n states, m inputs):
//!   `A, Jc, Rc, Qc` n×n, `B, L, Bc` n×m, `C, K` m×n, `Dc` m×m;
//! * the recorded plant `A, B, C` and `Dc` equal the config's within [`MODEL_RTOL`]
//!   (`max |X_rec − X| ≤ MODEL_RTOL · max(max |X|, f64::MIN_POSITIVE)`).
//!
//! Errors name the file, the record, the field and the measured discrepancy.

use std::collections::BTreeMap;

use faer::{Mat, MatRef};
use phs_lmi::design::DesignRecord;

use crate::design::{DesignSet, OperatingPoint};
use crate::error::{DesignFileError, PipelineError};
use crate::records::{DesignEntry, DesignsFile};
use crate::setup::Setup;

/// Relative tolerance of the recorded model matrices against the config's (the JSON round trip
/// of f64 is exact; the slack covers a model rebuilt on another machine).
pub const MODEL_RTOL: f64 = 1e-9;

/// Parses a design file and checks every record against `setup`'s model.
pub fn read_designs(setup: &Setup, text: &str, file: &str) -> Result<DesignSet, PipelineError> {
    read_checked(setup, text, file)?.into_set(file)
}

/// The checks of [`read_designs`] alone.
pub fn check_designs(setup: &Setup, text: &str, file: &str) -> Result<(), DesignFileError> {
    read_checked(setup, text, file).map(|_| ())
}

/// The design file in `text`, every record checked against `setup`'s model (its `failed`
/// section is not read).
fn read_checked(setup: &Setup, text: &str, file: &str) -> Result<DesignsFile, DesignFileError> {
    let malformed = |reason: String| DesignFileError::Malformed {
        file: file.to_string(),
        reason,
    };
    let v: serde_json::Value =
        serde_json::from_str(text).map_err(|e| malformed(format!("invalid JSON: {e}")))?;
    let designs = v
        .get("designs")
        .and_then(|d| d.as_object())
        .ok_or_else(|| malformed("no `designs` object (not a `design --out` file)".into()))?;
    let mut out = DesignsFile {
        designs: BTreeMap::new(),
        failed: BTreeMap::new(),
    };
    for (name, rec) in designs {
        let entry: DesignEntry = serde_json::from_value(rec.clone())
            .map_err(|e| malformed(format!("designs.{name}: {e}")))?;
        check_record(setup, &entry.record, name, file)?;
        check_operating_point(setup, entry.params.operating_point.as_ref(), name, file)?;
        phs_lmi::recheck::recheck(&entry.record).map_err(|source| {
            DesignFileError::Certificate {
                file: file.to_string(),
                design: name.clone(),
                source,
            }
        })?;
        out.designs.insert(name.clone(), entry);
    }
    Ok(out)
}

fn check_record(
    setup: &Setup,
    rec: &DesignRecord,
    design: &str,
    file: &str,
) -> Result<(), DesignFileError> {
    let phs = &setup.design.phs;
    let (n, m) = (phs.n(), phs.m());
    let shapes: [(&'static str, &Mat<f64>, usize, usize); 10] = [
        ("A", &rec.a, n, n),
        ("B", &rec.b, n, m),
        ("C", &rec.c, m, n),
        ("Dc", &rec.dc, m, m),
        ("L", &rec.l, n, m),
        ("K", &rec.k, m, n),
        ("Jc", &rec.jc, n, n),
        ("Rc", &rec.rc, n, n),
        ("Qc", &rec.qc, n, n),
        ("Bc", &rec.bc, n, m),
    ];
    for (field, x, want_r, want_c) in shapes {
        if (x.nrows(), x.ncols()) != (want_r, want_c) {
            return Err(DesignFileError::Shape {
                file: file.to_string(),
                design: design.to_string(),
                field,
                got_r: x.nrows(),
                got_c: x.ncols(),
                want_r,
                want_c,
                n,
                m,
            });
        }
    }
    let a = phs.a();
    let c = phs.c();
    let model: [(&'static str, &Mat<f64>, MatRef<'_, f64>); 4] = [
        ("A", &rec.a, a.as_ref()),
        ("B", &rec.b, phs.b()),
        ("C", &rec.c, c.as_ref()),
        ("Dc", &rec.dc, setup.dc.as_ref()),
    ];
    for (field, x, want) in model {
        let diff = relative_max_diff(x.as_ref(), want);
        if diff.is_nan() || diff > MODEL_RTOL {
            return Err(DesignFileError::Model {
                file: file.to_string(),
                design: design.to_string(),
                field,
                diff,
                tolerance: MODEL_RTOL,
            });
        }
    }
    Ok(())
}

/// The recorded operating point against the config's nonlinear model (none for a linear one).
fn check_operating_point(
    setup: &Setup,
    op: Option<&OperatingPoint>,
    design: &str,
    file: &str,
) -> Result<(), DesignFileError> {
    let fail = |reason: String| DesignFileError::OperatingPoint {
        file: file.to_string(),
        design: design.to_string(),
        reason,
    };
    let (plant, op) = match (&setup.nonlinear, op) {
        (None, None) => return Ok(()),
        (None, Some(_)) => {
            return Err(fail(
                "recorded, but the config's model is linear (the design was made for a \
                 nonlinear model)"
                    .into(),
            ))
        }
        (Some(_), None) => {
            return Err(fail(
                "missing: the config's model is nonlinear and the design does not record the \
                 equilibrium it was linearized at"
                    .into(),
            ))
        }
        (Some(p), Some(op)) => (p, op),
    };
    if op.states != plant.states {
        return Err(fail(format!(
            "states {:?}, the config's model has {:?}",
            op.states, plant.states
        )));
    }
    for (field, got, want) in [
        ("x_star", &op.x_star, &plant.x),
        ("u_star", &op.u_star, &plant.u),
        ("y_star", &op.y_star, &plant.y),
    ] {
        let as_col = |v: &[f64]| Mat::from_fn(v.len(), 1, |i, _| v[i]);
        let diff = if got.len() == want.len() {
            relative_max_diff(as_col(got).as_ref(), as_col(want).as_ref())
        } else {
            f64::NAN
        };
        if diff.is_nan() || diff > MODEL_RTOL {
            return Err(fail(format!(
                "{field} = {got:?} differs from the config's {want:?} (relative {diff:.3e}, \
                 tolerance {MODEL_RTOL:e})"
            )));
        }
    }
    Ok(())
}

/// `max |x − y| / max(max |y|, f64::MIN_POSITIVE)` (same shapes; NaN propagates as a failure).
fn relative_max_diff(x: MatRef<'_, f64>, y: MatRef<'_, f64>) -> f64 {
    let mut diff = 0.0_f64;
    let mut scale = f64::MIN_POSITIVE;
    for j in 0..y.ncols() {
        for i in 0..y.nrows() {
            let d = (x[(i, j)] - y[(i, j)]).abs();
            if d.is_nan() {
                return f64::NAN;
            }
            diff = diff.max(d);
            scale = scale.max(y[(i, j)].abs());
        }
    }
    diff / scale
}
