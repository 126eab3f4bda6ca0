//! Matrices in configs: inline nested arrays or files (JSON, CSV, NPY).
//!
//! ```toml
//! J = [[0, 1], [-1, 0]]                       # inline, row-major
//! Q = { file = "Q.npy" }                      # NumPy .npy
//! R = { file = "model.npz", key = "R" }       # NumPy .npz archive (np.savez), array by name
//! B = { file = "B.csv" }                      # text: one row per line, `#` comments
//! D = { file = "model.json", key = "D" }      # JSON: a nested array, or an object and a key
//! ```
//!
//! * `.npy` / `.npz` are read with the `npyz` crate: float64, float32 and every integer dtype,
//!   either byte order, C or Fortran order, 1-D (a column) or 2-D; `.npz` archives may be stored
//!   (`np.savez`) or deflated (`np.savez_compressed`).
//! * `.csv` / `.txt`: entries separated by `,`, `;`, tabs or runs of spaces (what `np.savetxt`
//!   writes by default).
//! * Every entry must be finite, and a matrix has at most
//!   [`crate::limits::Limits::matrix_entries`] entries (checked from the header before reading).
//!
//! Relative paths are resolved against the directory of the config file.

use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};

use faer::Mat;
use serde::de::{self, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};

use crate::error::{invalid, PipelineError};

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
    pub fn load(&self, base_dir: &Path) -> Result<Mat<f64>, PipelineError> {
        match self {
            MatrixSource::Inline(rows) => {
                let m = rows_to_mat(rows)?;
                check_entries(&m)?;
                Ok(m)
            }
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

fn rows_to_mat(rows: &[Vec<f64>]) -> Result<Mat<f64>, PipelineError> {
    let nc = rows.first().map_or(0, |r| r.len());
    for (i, r) in rows.iter().enumerate() {
        if r.len() != nc {
            return Err(invalid(format!(
                "row {i} has {} entries, row 0 has {nc}",
                r.len()
            )));
        }
        if let Some(v) = r.iter().find(|v| !v.is_finite()) {
            return Err(invalid(format!("row {i} has a non-finite entry {v}")));
        }
    }
    Ok(Mat::from_fn(rows.len(), nc, |i, j| rows[i][j]))
}

/// Loads a matrix from a `.json`, `.csv`/`.txt`, `.npy` or `.npz` file (chosen by extension).
pub fn load_file(path: &Path, key: Option<&str>) -> Result<Mat<f64>, PipelineError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let shown = path.display();
    let no_key = || match key {
        Some(_) => Err(invalid(format!(
            "{shown}: `key` is only meaningful for .json objects and .npz archives"
        ))),
        None => Ok(()),
    };
    let m = match ext.as_str() {
        "json" => load_json(path, key)?,
        "csv" | "txt" => {
            no_key()?;
            let text = std::fs::read_to_string(path)
                .map_err(|e| invalid(format!("cannot read {shown}: {e}")))?;
            parse_text(&text).map_err(|e| invalid(format!("{shown}{e}")))?
        }
        "npy" => {
            no_key()?;
            let bytes =
                std::fs::read(path).map_err(|e| invalid(format!("cannot read {shown}: {e}")))?;
            parse_npy(&bytes).map_err(|e| invalid(format!("{shown}: {e}")))?
        }
        "npz" => {
            let key = key.ok_or_else(|| {
                invalid(format!(
                    "{shown}: an .npz archive needs `key = \"NAME\"` (the array's name)"
                ))
            })?;
            read_npz(path, key).map_err(|e| invalid(format!("{shown} key `{key}`: {e}")))?
        }
        other => {
            return Err(invalid(format!(
                "{shown}: unsupported extension `{other}`; allowed: .json, .csv, .txt, .npy, .npz"
            )))
        }
    };
    check_entries(&m).map_err(|e| invalid(format!("{shown}{}: {e}", key_suffix(key))))?;
    Ok(m)
}

/// Every entry finite and of a magnitude that keeps products finite.
fn check_entries(m: &Mat<f64>) -> Result<(), PipelineError> {
    let (_, hi) = crate::limits::MAGNITUDE_RANGE;
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            let v = m[(i, j)];
            if !v.is_finite() {
                return Err(invalid(format!("non-finite entry {v} at ({i}, {j})")));
            }
            if v.abs() > hi {
                return Err(invalid(format!(
                    "entry {v:e} at ({i}, {j}) exceeds {hi:e} in magnitude: products with it \
                     overflow f64; rescale the units"
                )));
            }
        }
    }
    Ok(())
}

fn load_json(path: &Path, key: Option<&str>) -> Result<Mat<f64>, PipelineError> {
    let shown = path.display();
    let text =
        std::fs::read_to_string(path).map_err(|e| invalid(format!("cannot read {shown}: {e}")))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| invalid(format!("{shown}: invalid JSON: {e}")))?;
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
            invalid(format!("{shown}: no key `{k}`; keys present: {keys}"))
        })?,
        None => v,
    };
    let rows: Vec<Vec<f64>> = serde_json::from_value(v).map_err(|e| {
        invalid(format!(
            "{shown}{}: expected a nested array of numbers: {e}",
            key_suffix(key)
        ))
    })?;
    rows_to_mat(&rows).map_err(|e| invalid(format!("{shown}{}: {e}", key_suffix(key))))
}

/// Parses delimited text: one row per line, `#` starts a comment, entries separated by `,`,
/// `;`, tabs or runs of spaces (one delimiter kind per file; spaces around `,`/`;` are allowed).
/// Errors start with `:LINE: ` (to follow the file name).
pub fn parse_text(text: &str) -> Result<Mat<f64>, PipelineError> {
    let mut rows = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = if line.contains([',', ';']) {
            line.split([',', ';']).map(str::trim).collect()
        } else {
            line.split_whitespace().collect()
        };
        let row: Result<Vec<f64>, PipelineError> = fields
            .iter()
            .map(|s| {
                s.parse::<f64>().map_err(|e| {
                    if s.is_empty() {
                        invalid(format!(
                            ":{}: empty entry (two separators in a row?)",
                            ln + 1
                        ))
                    } else {
                        invalid(format!(":{}: `{s}` is not a number ({e})", ln + 1))
                    }
                })
            })
            .collect();
        rows.push(row?);
        let limit = crate::limits::Limits::from_env()
            .map_err(|e| invalid(format!(": {e}")))?
            .matrix_entries;
        let entries: usize = rows.iter().map(Vec::len).sum();
        if entries as u64 > limit {
            return Err(invalid(format!(
                ":{}: more than {limit} entries (set {} to raise the limit)",
                ln + 1,
                crate::limits::Limit::MatrixEntries.env_var()
            )));
        }
    }
    rows_to_mat(&rows).map_err(|e| invalid(format!(": {e}")))
}

/// Reads array `key` of an `.npz` archive (a zip of `.npy` files, stored or deflated).
fn read_npz(path: &Path, key: &str) -> Result<Mat<f64>, PipelineError> {
    let file = std::fs::File::open(path).map_err(|e| invalid(format!("cannot read: {e}")))?;
    let mut zip = zip::ZipArchive::new(file)
        .map_err(|e| invalid(format!("not an .npz (zip) archive: {e}")))?;
    let name = npyz::npz::file_name_from_array_name(key);
    let names: Vec<String> = zip
        .file_names()
        .filter_map(npyz::npz::array_name_from_file_name)
        .map(|n| format!("`{n}`"))
        .collect();
    let mut entry = match zip.by_name(&name) {
        Ok(e) => e,
        Err(_) => {
            return Err(invalid(format!(
                "no array `{key}`; arrays present: {}",
                if names.is_empty() {
                    "(none)".to_string()
                } else {
                    names.join(", ")
                }
            )))
        }
    };
    let limit = crate::limits::Limits::from_env()
        .map_err(|e| invalid(e.to_string()))?
        .matrix_entries;
    // The member's declared size bounds what is read (an .npy of more entries than the limit
    // allows is rejected from its header anyway).
    let cap = limit.saturating_mul(8).saturating_add(1 << 16);
    if entry.size() > cap {
        return Err(invalid(format!(
            "the member is {} bytes, more than a matrix of {limit} entries (set {} to raise the \
             limit)",
            entry.size(),
            crate::limits::Limit::MatrixEntries.env_var()
        )));
    }
    let mut bytes = Vec::new();
    (&mut entry)
        .take(cap)
        .read_to_end(&mut bytes)
        .map_err(|e| invalid(format!("cannot decompress: {e}")))?;
    parse_npy(&bytes)
}

/// The shape of an `.npy` header, read with checked arithmetic before the `npyz` crate sees it
/// (a hostile shape such as `(2**40, 2**40)` must be an error, not an overflow).
fn npy_shape(bytes: &[u8]) -> Result<Vec<u64>, PipelineError> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(invalid("not a .npy file (bad magic)"));
    }
    let (hlen, start): (usize, usize) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(invalid(format!("unsupported .npy format version {v}"))),
    };
    let header = bytes
        .get(start..start.saturating_add(hlen))
        .ok_or_else(|| invalid("truncated .npy header"))?;
    let header = String::from_utf8_lossy(header);
    let at = header
        .find("'shape':")
        .ok_or_else(|| invalid("the .npy header has no 'shape'"))?;
    let shape = header[at + 8..].trim_start();
    let shape = shape
        .strip_prefix('(')
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| invalid("malformed shape in the .npy header"))?;
    shape
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.trim_end_matches('L')
                .parse::<u64>()
                .map_err(|_| invalid(format!("malformed shape ({shape}) in the .npy header")))
        })
        .collect()
}

/// Parses a NumPy `.npy` buffer holding a 1-D (a column) or 2-D array of float64, float32 or
/// any integer dtype, in either byte order and either memory order.
pub fn parse_npy(bytes: &[u8]) -> Result<Mat<f64>, PipelineError> {
    let dims = npy_shape(bytes)?;
    let (nr, nc) = match dims.as_slice() {
        [n] => (*n, 1),
        [r, c] => (*r, *c),
        _ => {
            return Err(invalid(format!(
                "a {}-dimensional array is not a matrix",
                dims.len()
            )))
        }
    };
    let limit = crate::limits::Limits::from_env()
        .map_err(|e| invalid(e.to_string()))?
        .matrix_entries;
    let entries = nr.checked_mul(nc).filter(|e| *e <= limit).ok_or_else(|| {
        invalid(format!(
            "a {nr}×{nc} array has more than {limit} entries (set {} to raise the limit)",
            crate::limits::Limit::MatrixEntries.env_var()
        ))
    })?;
    let npy =
        npyz::NpyFile::new(bytes).map_err(|e| invalid(format!("invalid .npy header: {e}")))?;
    let (nr, nc, entries) = (nr as usize, nc as usize, entries as usize);
    let dtype = npy.dtype();
    let item = dtype.num_bytes().unwrap_or(0).max(1);
    let data_len = bytes.len().saturating_sub(npy_data_offset(bytes));
    if data_len < entries.saturating_mul(item) {
        return Err(invalid(format!(
            "truncated data: {data_len} bytes for a {nr}×{nc} array of {} ({item} bytes each)",
            dtype.descr()
        )));
    }
    let fortran = npy.order() == npyz::Order::Fortran;
    let flat = read_as_f64(npy, &dtype)?;
    Ok(Mat::from_fn(nr, nc, |i, j| {
        if fortran {
            flat[j * nr + i]
        } else {
            flat[i * nc + j]
        }
    }))
}

/// Offset of the data after the header (validated by [`npy_shape`] before).
fn npy_data_offset(bytes: &[u8]) -> usize {
    match bytes.get(6) {
        Some(1) => 10 + u16::from_le_bytes([bytes[8], bytes[9]]) as usize,
        _ if bytes.len() >= 12 => {
            12 + u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize
        }
        _ => bytes.len(),
    }
}

/// The elements of an `.npy` file as f64 (integers above 2⁵³ lose precision, as in NumPy's
/// `astype(float)`).
fn read_as_f64(npy: npyz::NpyFile<&[u8]>, dtype: &npyz::DType) -> Result<Vec<f64>, PipelineError> {
    use npyz::TypeChar;
    let npyz::DType::Plain(ts) = dtype else {
        return Err(invalid(format!(
            "dtype {} is a structured type; save a plain numeric array",
            dtype.descr()
        )));
    };
    let rd = |e: std::io::Error| invalid(format!("cannot read the data: {e}"));
    fn conv<T: npyz::Deserialize + Copy>(
        npy: npyz::NpyFile<&[u8]>,
        f: impl Fn(T) -> f64,
    ) -> Result<Vec<f64>, std::io::Error> {
        Ok(npy.into_vec::<T>()?.into_iter().map(f).collect())
    }
    let v = match (ts.type_char(), ts.size_field()) {
        (TypeChar::Float, 8) => conv::<f64>(npy, |x| x),
        (TypeChar::Float, 4) => conv::<f32>(npy, f64::from),
        (TypeChar::Int, 1) => conv::<i8>(npy, f64::from),
        (TypeChar::Int, 2) => conv::<i16>(npy, f64::from),
        (TypeChar::Int, 4) => conv::<i32>(npy, f64::from),
        (TypeChar::Int, 8) => conv::<i64>(npy, |x| x as f64),
        (TypeChar::Uint, 1) => conv::<u8>(npy, f64::from),
        (TypeChar::Uint, 2) => conv::<u16>(npy, f64::from),
        (TypeChar::Uint, 4) => conv::<u32>(npy, f64::from),
        (TypeChar::Uint, 8) => conv::<u64>(npy, |x| x as f64),
        _ => {
            return Err(invalid(format!(
                "dtype {} is not supported; accepted: float64, float32 and integer arrays \
                 (either byte order)",
                ts
            )))
        }
    };
    v.map_err(rd)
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
        let dir = std::env::temp_dir().join(format!("phs-pipeline-src-{}", std::process::id()));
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
        .unwrap_err()
        .to_string();
        assert!(err.contains("no key `B`") && err.contains("`A`"), "{err}");
        std::fs::write(dir.join("bad.csv"), "1, 2\n3, x\n").unwrap();
        let err = load_file(&dir.join("bad.csv"), None)
            .unwrap_err()
            .to_string();
        assert!(err.contains("bad.csv:2") && err.contains("`x`"), "{err}");
        let err = load_file(&dir.join("m.mat"), None).unwrap_err().to_string();
        assert!(
            err.contains("allowed: .json, .csv, .txt, .npy, .npz"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    /// An .npy of `descr` with raw data bytes (NEP 1 layout, format version `v`).
    fn npy_bytes(descr: &str, fortran: bool, shape: &str, data: &[u8], v: u8) -> Vec<u8> {
        let f = if fortran { "True" } else { "False" };
        let mut h = format!("{{'descr': '{descr}', 'fortran_order': {f}, 'shape': {shape}, }}");
        let pre = if v == 1 { 10 } else { 12 };
        while (pre + h.len() + 1) % 64 != 0 {
            h.push(' ');
        }
        h.push('\n');
        let mut b = b"\x93NUMPY".to_vec();
        b.extend_from_slice(&[v, 0]);
        if v == 1 {
            b.extend_from_slice(&(h.len() as u16).to_le_bytes());
        } else {
            b.extend_from_slice(&(h.len() as u32).to_le_bytes());
        }
        b.extend_from_slice(h.as_bytes());
        b.extend_from_slice(data);
        b
    }

    fn expect_1234(m: &Mat<f64>, what: &str) {
        assert_eq!((m.nrows(), m.ncols()), (2, 2), "{what}");
        let got = [m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]];
        assert_eq!(got, [1.0, 2.0, 3.0, 4.0], "{what}");
    }

    #[test]
    fn reads_every_numpy_dtype_byte_order_and_memory_order() {
        let c_order = [1.0, 2.0, 3.0, 4.0];
        let f_order = [1.0, 3.0, 2.0, 4.0];
        let cases: Vec<(&str, Vec<u8>, bool)> = vec![
            (
                "<f8",
                c_order.iter().flat_map(|v: &f64| v.to_le_bytes()).collect(),
                false,
            ),
            (
                ">f8",
                c_order.iter().flat_map(|v: &f64| v.to_be_bytes()).collect(),
                false,
            ),
            (
                "<f8",
                f_order.iter().flat_map(|v: &f64| v.to_le_bytes()).collect(),
                true,
            ),
            (
                "<f4",
                c_order
                    .iter()
                    .flat_map(|v| (*v as f32).to_le_bytes())
                    .collect(),
                false,
            ),
            (
                ">f4",
                f_order
                    .iter()
                    .flat_map(|v| (*v as f32).to_be_bytes())
                    .collect(),
                true,
            ),
            (
                "<i8",
                c_order
                    .iter()
                    .flat_map(|v| (*v as i64).to_le_bytes())
                    .collect(),
                false,
            ),
            (
                ">i4",
                c_order
                    .iter()
                    .flat_map(|v| (*v as i32).to_be_bytes())
                    .collect(),
                false,
            ),
            (
                "<i2",
                c_order
                    .iter()
                    .flat_map(|v| (*v as i16).to_le_bytes())
                    .collect(),
                false,
            ),
            (
                "|i1",
                c_order.iter().map(|v| *v as i8 as u8).collect(),
                false,
            ),
            ("|u1", c_order.iter().map(|v| *v as u8).collect(), false),
            (
                "<u2",
                c_order
                    .iter()
                    .flat_map(|v| (*v as u16).to_le_bytes())
                    .collect(),
                false,
            ),
            (
                ">u8",
                c_order
                    .iter()
                    .flat_map(|v| (*v as u64).to_be_bytes())
                    .collect(),
                false,
            ),
        ];
        for (descr, data, fortran) in cases {
            for v in [1, 2] {
                let b = npy_bytes(descr, fortran, "(2, 2)", &data, v);
                let m = parse_npy(&b).unwrap_or_else(|e| panic!("{descr} v{v}: {e}"));
                expect_1234(&m, descr);
            }
        }
        let col = npy_bytes(
            "<i8",
            false,
            "(3,)",
            &[7i64, 8, 9].map(i64::to_le_bytes).concat(),
            1,
        );
        let m = parse_npy(&col).unwrap();
        assert_eq!((m.nrows(), m.ncols(), m[(2, 0)]), (3, 1, 9.0));
        let huge = npy_bytes("<f8", false, "(1099511627776, 1099511627776)", &[], 1);
        let e = parse_npy(&huge).unwrap_err().to_string();
        assert!(e.contains("PHS_OBSF_MAX_MATRIX_ENTRIES"), "{e}");
        let overflow = npy_bytes("<f8", false, "(18446744073709551615, 3)", &[], 1);
        assert!(parse_npy(&overflow).is_err());
    }

    #[test]
    fn reads_npz_archives_stored_and_deflated() {
        let dir = std::env::temp_dir().join(format!("phs-pipeline-npz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let data: Vec<u8> = [1.0f64, 2.0, 3.0, 4.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        for (name, method) in [
            ("stored.npz", zip::CompressionMethod::Stored),
            ("deflated.npz", zip::CompressionMethod::Deflated),
        ] {
            let f = std::fs::File::create(dir.join(name)).unwrap();
            let mut z = zip::ZipWriter::new(f);
            let opts = zip::write::SimpleFileOptions::default().compression_method(method);
            for key in ["Q", "R"] {
                z.start_file(format!("{key}.npy"), opts).unwrap();
                std::io::Write::write_all(&mut z, &npy_bytes("<f8", false, "(2, 2)", &data, 1))
                    .unwrap();
            }
            z.finish().unwrap();
            let m = load_file(&dir.join(name), Some("R")).unwrap();
            expect_1234(&m, name);
            let e = load_file(&dir.join(name), Some("B"))
                .unwrap_err()
                .to_string();
            assert!(e.contains("no array `B`; arrays present: `Q`, `R`"), "{e}");
            let e = load_file(&dir.join(name), None).unwrap_err().to_string();
            assert!(e.contains("needs `key"), "{e}");
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn text_matrices_accept_commas_semicolons_tabs_and_spaces() {
        for text in [
            "1, 2\n3, 4\n",
            "1;2\n3;4\n",
            "1\t2\n3\t4\n",
            "1 2\n3 4\n",
            "# np.savetxt\n1.000000000000000000e+00 2.000000000000000000e+00\n3e0    4e0\n",
            "  1 ,\t2\n3 ; 4  # comment\n",
        ] {
            let m = parse_text(text).unwrap_or_else(|e| panic!("{text:?}: {e}"));
            expect_1234(&m, text);
        }
        let e = parse_text("1,,2\n").unwrap_err().to_string();
        assert!(e.contains(":1: empty entry"), "{e}");
        let e = parse_text("1 2\n3\n").unwrap_err().to_string();
        assert!(e.contains("row 1 has 1 entries"), "{e}");
    }
}
