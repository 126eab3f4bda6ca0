//! Matrices in configs: inline nested arrays or files (JSON, CSV, NPY).
//!
//! ```toml
//! J = [[0, 1], [-1, 0]]                       # inline, row-major
//! Q = { file = "Q.npy" }                      # NumPy .npy (f64, C or Fortran order)
//! B = { file = "B.csv" }                      # CSV: one row per line, `#` comments
//! R = { file = "model.json", key = "R" }      # JSON: a nested array, or an object and a key
//! ```
//!
//! Relative paths are resolved against the directory of the config file.

use std::fmt;
use std::path::{Path, PathBuf};

use faer::Mat;
use serde::de::{self, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};

/// Where a matrix comes from.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum MatrixSource {
    /// Row-major nested arrays.
    Inline(Vec<Vec<f64>>),
    /// A file.
    File(FileRef),
}

/// A matrix stored in a file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileRef {
    /// Path (relative to the config file's directory).
    pub file: PathBuf,
    /// For JSON objects: the key holding the matrix.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub key: Option<String>,
}

impl<'de> Deserialize<'de> for MatrixSource {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = MatrixSource;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(
                    "a row-major nested array [[…], …] or a table { file = \"…\", key = \"…\" }",
                )
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<MatrixSource, A::Error> {
                Vec::<Vec<f64>>::deserialize(de::value::SeqAccessDeserializer::new(seq))
                    .map(MatrixSource::Inline)
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<MatrixSource, A::Error> {
                FileRef::deserialize(de::value::MapAccessDeserializer::new(map))
                    .map(MatrixSource::File)
            }
        }
        d.deserialize_any(V)
    }
}

impl MatrixSource {
    /// Loads the matrix; errors are reasons naming the file and what is wrong.
    pub fn load(&self, base_dir: &Path) -> Result<Mat<f64>, String> {
        match self {
            MatrixSource::Inline(rows) => rows_to_mat(rows),
            MatrixSource::File(f) => {
                let path = if f.file.is_absolute() {
                    f.file.clone()
                } else {
                    base_dir.join(&f.file)
                };
                load_file(&path, f.key.as_deref())
            }
        }
    }
}

fn rows_to_mat(rows: &[Vec<f64>]) -> Result<Mat<f64>, String> {
    let nc = rows.first().map_or(0, |r| r.len());
    for (i, r) in rows.iter().enumerate() {
        if r.len() != nc {
            return Err(format!("row {i} has {} entries, row 0 has {nc}", r.len()));
        }
        if let Some(v) = r.iter().find(|v| !v.is_finite()) {
            return Err(format!("row {i} has a non-finite entry {v}"));
        }
    }
    Ok(Mat::from_fn(rows.len(), nc, |i, j| rows[i][j]))
}

/// Loads a matrix from a `.json`, `.csv` or `.npy` file (chosen by extension).
pub fn load_file(path: &Path, key: Option<&str>) -> Result<Mat<f64>, String> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let shown = path.display();
    match ext.as_str() {
        "json" => {
            let text =
                std::fs::read_to_string(path).map_err(|e| format!("cannot read {shown}: {e}"))?;
            let v: serde_json::Value =
                serde_json::from_str(&text).map_err(|e| format!("{shown}: invalid JSON: {e}"))?;
            let v = match key {
                Some(k) => v.get(k).cloned().ok_or_else(|| {
                    let keys = v
                        .as_object()
                        .map(|o| {
                            o.keys()
                                .map(|k| format!("`{k}`"))
                                .collect::<Vec<_>>()
                                .join(", ")
                        })
                        .unwrap_or_else(|| "(not an object)".into());
                    format!("{shown}: no key `{k}`; keys present: {keys}")
                })?,
                None => v,
            };
            let rows: Vec<Vec<f64>> = serde_json::from_value(v).map_err(|e| {
                format!(
                    "{shown}{}: expected a nested array of numbers: {e}",
                    key_suffix(key)
                )
            })?;
            rows_to_mat(&rows).map_err(|e| format!("{shown}{}: {e}", key_suffix(key)))
        }
        "csv" => {
            if key.is_some() {
                return Err(format!("{shown}: `key` is only meaningful for JSON files"));
            }
            let text =
                std::fs::read_to_string(path).map_err(|e| format!("cannot read {shown}: {e}"))?;
            let mut rows = Vec::new();
            for (ln, line) in text.lines().enumerate() {
                let line = line.split('#').next().unwrap_or("").trim();
                if line.is_empty() {
                    continue;
                }
                let row: Result<Vec<f64>, String> = line
                    .split([',', ';'])
                    .map(|s| {
                        s.trim().parse::<f64>().map_err(|e| {
                            format!("{shown}:{}: `{}` is not a number ({e})", ln + 1, s.trim())
                        })
                    })
                    .collect();
                rows.push(row?);
            }
            rows_to_mat(&rows).map_err(|e| format!("{shown}: {e}"))
        }
        "npy" => {
            if key.is_some() {
                return Err(format!("{shown}: `key` is only meaningful for JSON files"));
            }
            let bytes = std::fs::read(path).map_err(|e| format!("cannot read {shown}: {e}"))?;
            let m = parse_npy(&bytes).map_err(|e| format!("{shown}: {e}"))?;
            if let Some((i, j)) = (0..m.nrows())
                .flat_map(|i| (0..m.ncols()).map(move |j| (i, j)))
                .find(|&(i, j)| !m[(i, j)].is_finite())
            {
                return Err(format!("{shown}: non-finite entry at ({i}, {j})"));
            }
            Ok(m)
        }
        other => Err(format!(
            "{shown}: unsupported extension `{other}`; allowed: .json, .csv, .npy"
        )),
    }
}

/// Parses a NumPy `.npy` buffer holding a 1-D or 2-D little-endian float64 array (format
/// versions 1–3). Written here because faer 0.21.9's `io::npy` maps `<f8` to a complex type.
pub fn parse_npy(bytes: &[u8]) -> Result<Mat<f64>, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not a .npy file (bad magic)".into());
    }
    let (hlen, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(format!("unsupported .npy format version {v}")),
    };
    let header = bytes
        .get(start..start + hlen)
        .ok_or("truncated .npy header")?;
    let header = std::str::from_utf8(header).map_err(|_| "the .npy header is not text")?;
    let field = |name: &str| -> Result<&str, String> {
        let key = format!("'{name}':");
        let at = header
            .find(&key)
            .ok_or(format!("the .npy header has no '{name}'"))?;
        Ok(header[at + key.len()..].trim_start())
    };
    let descr = field("descr")?;
    if !(descr.starts_with("'<f8'") || descr.starts_with("'float64'")) {
        let shown: String = descr.chars().take_while(|c| *c != ',').collect();
        return Err(format!(
            "dtype {shown} is not supported; save the array as little-endian float64"
        ));
    }
    let fortran = field("fortran_order")?.starts_with("True");
    let shape = field("shape")?;
    let shape = shape
        .strip_prefix('(')
        .and_then(|s| s.split(')').next())
        .ok_or("malformed shape in the .npy header")?;
    let dims: Result<Vec<usize>, _> = shape
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(str::parse)
        .collect();
    let dims = dims.map_err(|_| format!("malformed shape ({shape})"))?;
    let (nr, nc) = match dims.as_slice() {
        [n] => (*n, 1),
        [r, c] => (*r, *c),
        _ => {
            return Err(format!(
                "a {}-dimensional array is not a matrix",
                dims.len()
            ))
        }
    };
    let data = &bytes[start + hlen..];
    if data.len() < nr * nc * 8 {
        return Err(format!(
            "truncated data: {} bytes for a {nr}×{nc} float64 array",
            data.len()
        ));
    }
    let at = |k: usize| f64::from_le_bytes(data[8 * k..8 * k + 8].try_into().unwrap_or([0; 8]));
    Ok(Mat::from_fn(nr, nc, |i, j| {
        if fortran {
            at(j * nr + i)
        } else {
            at(i * nc + j)
        }
    }))
}

fn key_suffix(key: Option<&str>) -> String {
    key.map(|k| format!(" key `{k}`")).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Writes a version-1.0 .npy file of a C-order f64 matrix (format spec of NumPy's NEP 1).
    fn write_npy(path: &Path, rows: usize, cols: usize, data: &[f64]) {
        let mut header =
            format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
        bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
        bytes.extend_from_slice(header.as_bytes());
        for v in data {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        std::fs::write(path, bytes).unwrap();
    }

    #[test]
    fn loads_json_csv_npy() {
        let dir = std::env::temp_dir().join(format!("phs-examples-src-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("m.json"), r#"{"A": [[1, 2], [3, 4]]}"#).unwrap();
        std::fs::write(dir.join("m.csv"), "# a matrix\n1, 2\n3, 4\n").unwrap();
        write_npy(&dir.join("m.npy"), 2, 2, &[1.0, 2.0, 3.0, 4.0]);
        for src in [
            MatrixSource::File(FileRef {
                file: "m.json".into(),
                key: Some("A".into()),
            }),
            MatrixSource::File(FileRef {
                file: "m.csv".into(),
                key: None,
            }),
            MatrixSource::File(FileRef {
                file: "m.npy".into(),
                key: None,
            }),
        ] {
            let m = src.load(&dir).unwrap();
            assert_eq!((m.nrows(), m.ncols()), (2, 2));
            assert_eq!((m[(0, 1)], m[(1, 0)]), (2.0, 3.0), "{src:?}");
        }
        let err = MatrixSource::File(FileRef {
            file: "m.json".into(),
            key: Some("B".into()),
        })
        .load(&dir)
        .unwrap_err();
        assert!(err.contains("no key `B`") && err.contains("`A`"), "{err}");
        std::fs::write(dir.join("bad.csv"), "1, 2\n3, x\n").unwrap();
        let err = load_file(&dir.join("bad.csv"), None).unwrap_err();
        assert!(err.contains("bad.csv:2") && err.contains("`x`"), "{err}");
        let err = load_file(&dir.join("m.txt"), None).unwrap_err();
        assert!(err.contains("allowed: .json, .csv, .npy"), "{err}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
