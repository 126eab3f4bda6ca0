//! Output files that never look complete when they are not: everything is written to a
//! temporary file in the target directory and renamed into place. The edge of the crate: the
//! stages and studies hand back typed values and bytes, and these functions write them.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::codegen::{export_files, ControllerExport, Format, Precision};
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
    let mut text = crate::json::sorted_json(value)
        .and_then(|v| serde_json::to_string_pretty(&v))
        .map_err(|e| PipelineError::io("serialize", path, e))?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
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

/// Writes the files of a controller export into `dir` (created if needed), each atomically
/// ([`crate::codegen::export_files`]); returns their paths.
pub fn write_export(
    dir: &Path,
    e: &ControllerExport,
    format: Format,
    p: Precision,
) -> Result<Vec<PathBuf>, PipelineError> {
    let files = export_files(e, format, p)?;
    std::fs::create_dir_all(dir).map_err(|err| PipelineError::io("create directory", dir, err))?;
    let mut paths = Vec::new();
    for (name, bytes) in &files {
        let path = dir.join(name);
        write_atomic(&path, bytes)?;
        paths.push(path);
    }
    Ok(paths)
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
