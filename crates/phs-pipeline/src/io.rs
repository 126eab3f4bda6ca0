//! Output files that never look complete when they are not: everything is written to a
//! temporary file in the target directory and renamed into place.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::error::PipelineError;

/// Writes `bytes` to `path` atomically (temporary sibling file, fsync, rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), PipelineError> {
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir)
                .map_err(|e| PipelineError::io("create directory", dir, e))?;
        }
    }
    let tmp = tmp_path(path);
    let res = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    res.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        PipelineError::io("write", path, e)
    })
}

/// The temporary sibling used by [`write_atomic`].
pub fn tmp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp{}", std::process::id()))
}

/// Writes `value` as pretty JSON with the keys of every object in sorted order (the form of
/// every JSON file the pipeline writes), atomically.
pub fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<(), PipelineError> {
    let mut text = sorted_json(value)
        .and_then(|v| serde_json::to_string_pretty(&v))
        .map_err(|e| PipelineError::io("serialize", path, e))?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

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
/// back as NaN (`#[serde(deserialize_with = "crate::io::number_or_nan")]`).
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

/// A CSV table: header and rows of numbers, written atomically.
pub fn write_csv(path: &Path, header: &[String], rows: &[Vec<f64>]) -> Result<(), PipelineError> {
    let mut s = header.join(",");
    s.push('\n');
    for r in rows {
        let cells: Vec<String> = r.iter().map(|v| format!("{v:.9e}")).collect();
        s.push_str(&cells.join(","));
        s.push('\n');
    }
    write_atomic(path, s.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("phs-pipeline-io-{}", std::process::id()));
        let p = dir.join("sub/out.txt");
        write_atomic(&p, b"hello").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "hello");
        assert!(!tmp_path(&p).exists());
        std::fs::remove_dir_all(&dir).ok();
    }
}
