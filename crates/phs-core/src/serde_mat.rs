//! Serde for `faer::Mat<f64>` as row-major nested arrays (`[[a11, a12], [a21, a22]]`), the
//! format of every JSON file the workspace reads or writes.
//!
//! Use with `#[serde(with = "phs_core::serde_mat")]`, or `serde_mat::opt` for `Option<Mat>`.

use faer::Mat;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::dense::{from_rows, to_rows};

/// Serializes a matrix as row-major nested arrays.
pub fn serialize<S: Serializer>(m: &Mat<f64>, s: S) -> Result<S::Ok, S::Error> {
    to_rows(m.as_ref()).serialize(s)
}

/// Deserializes row-major nested arrays; rejects ragged rows.
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Mat<f64>, D::Error> {
    let rows = Vec::<Vec<f64>>::deserialize(d)?;
    from_rows("matrix", &rows).map_err(serde::de::Error::custom)
}

/// The same for `Option<Mat<f64>>`.
pub mod opt {
    use super::*;

    /// Serializes `Some(m)` as nested arrays and `None` as null.
    pub fn serialize<S: Serializer>(m: &Option<Mat<f64>>, s: S) -> Result<S::Ok, S::Error> {
        m.as_ref().map(|m| to_rows(m.as_ref())).serialize(s)
    }

    /// Deserializes nested arrays or null.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Mat<f64>>, D::Error> {
        let rows = Option::<Vec<Vec<f64>>>::deserialize(d)?;
        rows.map(|r| from_rows("matrix", &r).map_err(serde::de::Error::custom))
            .transpose()
    }
}
