//! The JSON form of the pipeline's records: objects with their keys in sorted order, and numbers
//! that read back as NaN where serde_json wrote a non-finite number as `null`.

use std::collections::BTreeMap;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// `value` as a JSON value: the keys of every object in sorted order, non-finite numbers `null`.
pub fn sorted_json<T: Serialize + ?Sized>(
    value: &T,
) -> Result<serde_json::Value, serde_json::Error> {
    serde_json::to_value(value)
}

/// Serializes a field through [`sorted_json`] (`#[serde(serialize_with = …)]`), so a typed
/// record is stored exactly as its JSON value.
pub fn serialize_sorted<T: Serialize, S: Serializer>(value: &T, s: S) -> Result<S::Ok, S::Error> {
    sorted_json(value)
        .map_err(serde::ser::Error::custom)?
        .serialize(s)
}

/// A number as the JSON files store it: serde_json writes NaN and ±∞ as `null`, which reads
/// back as NaN (`#[serde(deserialize_with = "crate::json::number_or_nan")]`).
pub fn number_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// One number of a list or map, read by [`number_or_nan`].
#[derive(Deserialize)]
struct Number(#[serde(deserialize_with = "number_or_nan")] f64);

/// [`number_or_nan`] for each number of a list.
pub fn numbers_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    let v = Vec::<Number>::deserialize(d)?;
    Ok(v.into_iter().map(|Number(x)| x).collect())
}

/// [`number_or_nan`] for each value of a map.
pub fn named_numbers_or_nan<'de, D: Deserializer<'de>>(
    d: D,
) -> Result<BTreeMap<String, f64>, D::Error> {
    let m = BTreeMap::<String, Number>::deserialize(d)?;
    Ok(m.into_iter().map(|(k, Number(x))| (k, x)).collect())
}
