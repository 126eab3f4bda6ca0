//! A parsed config with its source text, and the helpers that place an error at a key of it
//! (file, line and column of the key, the key path, the reason).

use std::collections::BTreeMap;
use std::path::PathBuf;

use crate::config::Config;
use crate::error::{ConfigError, PipelineError};

/// A parsed config with its source (for locating fields in error messages).
#[derive(Debug, Clone)]
pub struct LoadedConfig {
    /// The config.
    pub config: Config,
    /// The file it came from (or a label for embedded configs).
    pub file: PathBuf,
    /// Its text.
    pub source: String,
    /// Directory for relative file references.
    pub base_dir: PathBuf,
}

impl LoadedConfig {
    /// A semantic error at a field path, located in the source when possible.
    pub fn error(&self, path: &str, message: impl Into<String>) -> ConfigError {
        ConfigError {
            file: self.file.clone(),
            location: locate(&self.source, path),
            path: Some(path.to_string()),
            message: message.into(),
        }
    }
}

/// 1-based (line, column) of a byte offset.
pub fn line_col(src: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(src.len());
    let before = &src[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rfind('\n').map_or(offset, |p| offset - p - 1) + 1;
    (line, col)
}

/// Finds the (line, column) of a dotted path's value in TOML text (None if not written there).
pub fn locate(src: &str, path: &str) -> Option<(usize, usize)> {
    let doc = toml_edit::ImDocument::parse(src).ok()?;
    let mut item: &toml_edit::Item = doc.as_item();
    let mut span = None;
    for key in path.split('.') {
        let table = item.as_table_like()?;
        let (k, next) = table.get_key_value(key)?;
        span = next.span().or_else(|| k.span()).or(span);
        item = next;
    }
    span.map(|s| line_col(src, s.start))
}

/// A config error at the key `path` of `loaded`.
pub(crate) fn err(loaded: &LoadedConfig, path: &str, msg: impl Into<String>) -> PipelineError {
    PipelineError::Config(loaded.error(path, msg))
}

/// `e` placed at the key `path` of `loaded`: an error already located in that config's file is
/// kept as it is, any other becomes a config error at `path` with `e`'s message.
pub fn located(loaded: &LoadedConfig, path: &str, e: impl Into<PipelineError>) -> PipelineError {
    match e.into() {
        PipelineError::Config(c) if c.file == loaded.file => PipelineError::Config(c),
        other => err(loaded, path, other.to_string()),
    }
}

/// The entry `name` of `map` (the `what`s of the config, or the designs made of them), or an
/// error located at `key`: "no WHAT `NAME`; defined: `a`, `b`" (or "(none)").
pub fn named<'a, T>(
    loaded: &LoadedConfig,
    map: &'a BTreeMap<String, T>,
    name: &str,
    key: &str,
    what: &str,
) -> Result<&'a T, PipelineError> {
    map.get(name).ok_or_else(|| {
        err(
            loaded,
            key,
            format!("no {what} `{name}`; defined: {}", keys(map)),
        )
    })
}

/// The names of `m`, each in backticks, comma-separated; "(none)" for none.
fn keys<V>(m: &BTreeMap<String, V>) -> String {
    if m.is_empty() {
        return "(none)".into();
    }
    m.keys()
        .map(|k| format!("`{k}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_implicit_table_is_located_at_its_first_header_not_at_a_comment() {
        let src = "name = \"x\"\n# the tune `fast` was removed; see [tune.slow]\n\n[tune.slow]\nscenario = \"s\"\n";
        let at = locate(src, "tune");
        assert_eq!(at, Some((4, 2)), "{src}");
    }
}
