//! The pipeline's error: every variant says where (the user's config file, line, column and key
//! path; or the other file read or written) and why.
//!
//! Lower stages report reasons that do not know the config key they came from
//! ([`PipelineError::Invalid`], the model, design and simulation errors of the numerical
//! crates); the stage that evaluated a key places them there with [`PipelineError::at`], which
//! leaves an error already located in the config as it is.

use std::path::PathBuf;
use std::sync::Arc;

use crate::config::{ConfigError, LoadedConfig};

/// Why a config could not be read, built, designed, simulated, swept or written out.
#[derive(Debug, Clone, thiserror::Error)]
pub enum PipelineError {
    /// A config error located in the user's file (file, line and column, key path, reason).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A reason not yet tied to a config key (a value out of range, a malformed argument).
    #[error("{0}")]
    Invalid(String),
    /// A file other than the config that cannot be created, read or written.
    #[error("cannot {action} {}: {message}", path.display())]
    Io {
        /// What was attempted (`read`, `write`, `create directory`, …).
        action: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// The operating system's reason.
        message: String,
    },
    /// A file other than the config whose content is malformed (design files, baselines,
    /// sweep records, matrix files).
    #[error("{}: {message}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong in it.
        message: String,
    },
    /// A stage needs the result of an earlier one that failed.
    #[error("{stage} `{name}` failed: {source}")]
    Upstream {
        /// The earlier stage (`observer`, `design`).
        stage: &'static str,
        /// Its name in the config.
        name: String,
        /// Its error.
        source: Box<PipelineError>,
    },
    /// An error at one point of a sweep (each `(path, value)` set on the config).
    #[error("at {}: {source}", show_point(point))]
    AtPoint {
        /// The parameter paths and their values at the point.
        point: Vec<(String, f64)>,
        /// The point's error.
        source: Box<PipelineError>,
    },
    /// A model rejected by phs-core.
    #[error(transparent)]
    Model(#[from] phs_core::PhsError),
    /// A discretization rejected by phs-discretize.
    #[error(transparent)]
    Discretize(#[from] phs_discretize::DiscretizeError),
    /// A design that phs-lmi did not produce or certify.
    #[error(transparent)]
    Design(#[from] phs_lmi::LmiError),
    /// A simulation that phs-sim could not set up or carry out.
    #[error(transparent)]
    Simulation(Arc<phs_sim::SimError>),
    /// A sweep's points that are not well defined.
    #[error(transparent)]
    Grid(#[from] crate::grid::GridError),
    /// A shard specification or a set of shard files that do not fit together.
    #[error(transparent)]
    Shard(#[from] crate::shard::ShardError),
    /// A design file that does not fit the config.
    #[error(transparent)]
    DesignFile(#[from] crate::design_file::DesignFileError),
    /// A resource estimate over its limit.
    #[error("{0}")]
    OverLimit(crate::limits::OverLimit),
    /// A limit variable of the environment that is not a positive integer.
    #[error(transparent)]
    BadLimitVar(#[from] crate::limits::BadLimitVar),
}

fn show_point(point: &[(String, f64)]) -> String {
    let coords: Vec<String> = point.iter().map(|(p, v)| format!("{p} = {v:e}")).collect();
    coords.join(", ")
}

/// The pipeline's result.
pub type Result<T, E = PipelineError> = std::result::Result<T, E>;

impl From<phs_sim::SimError> for PipelineError {
    fn from(e: phs_sim::SimError) -> Self {
        PipelineError::Simulation(Arc::new(e))
    }
}

impl From<crate::limits::OverLimit> for PipelineError {
    fn from(e: crate::limits::OverLimit) -> Self {
        PipelineError::OverLimit(e)
    }
}

impl PipelineError {
    /// A reason not yet tied to a config key.
    pub fn invalid(reason: impl Into<String>) -> Self {
        PipelineError::Invalid(reason.into())
    }

    /// A malformed file other than the config.
    pub fn file(path: impl Into<PathBuf>, message: impl std::fmt::Display) -> Self {
        PipelineError::File {
            path: path.into(),
            message: message.to_string(),
        }
    }

    /// An I/O failure on a file other than the config.
    pub fn io(action: &'static str, path: impl Into<PathBuf>, e: impl std::fmt::Display) -> Self {
        PipelineError::Io {
            action,
            path: path.into(),
            message: e.to_string(),
        }
    }

    /// This error placed at the key `path` of `loaded` (an error already located in that
    /// config is kept as it is).
    pub fn at(self, loaded: &LoadedConfig, path: &str) -> Self {
        match self {
            PipelineError::Config(c) if c.file == loaded.file => PipelineError::Config(c),
            other => PipelineError::Config(loaded.error(path, other.to_string())),
        }
    }

    /// The located config error, if this is one.
    pub fn as_config(&self) -> Option<&ConfigError> {
        match self {
            PipelineError::Config(c) => Some(c),
            _ => None,
        }
    }
}

/// [`PipelineError::Invalid`]: a reason the caller places at the config key it evaluated.
pub(crate) fn invalid(reason: impl Into<String>) -> PipelineError {
    PipelineError::Invalid(reason.into())
}

/// At most this many characters of one value quoted in a message ([`shown`]).
pub const MAX_QUOTED_CHARS: usize = 200;

/// At most this many bytes of one message ([`capped`]).
pub const MAX_MESSAGE_BYTES: usize = 4000;

/// Whether `c` is invisible or moves the text around when printed: control characters, the
/// byte-order mark, zero-width characters, soft hyphens and the bidirectional controls.
fn invisible(c: char) -> bool {
    c.is_control()
        || matches!(
            c,
            '\u{00AD}'
                | '\u{034F}'
                | '\u{061C}'
                | '\u{180E}'
                | '\u{200B}'..='\u{200F}'
                | '\u{2028}'..='\u{202E}'
                | '\u{2060}'..='\u{2069}'
                | '\u{FEFF}'
                | '\u{FFF9}'..='\u{FFFB}'
        )
}

/// Pushes `c` to `out`, escaped as `\t`, `\r`, `\0` or `\u{XXXX}` when it is invisible.
fn push_visible(out: &mut String, c: char) {
    match c {
        '\t' => out.push_str("\\t"),
        '\r' => out.push_str("\\r"),
        '\n' => out.push_str("\\n"),
        '\0' => out.push_str("\\0"),
        c if invisible(c) => out.push_str(&format!("\\u{{{:04X}}}", c as u32)),
        c => out.push(c),
    }
}

/// A user's value as quoted in a message: invisible and control characters (newlines too)
/// escaped, and at most [`MAX_QUOTED_CHARS`] characters, the rest counted as
/// `… (N more bytes)`.
pub fn shown(s: &str) -> String {
    let mut out = String::new();
    for (n, (i, c)) in s.char_indices().enumerate() {
        if n == MAX_QUOTED_CHARS {
            out.push_str(&format!("… ({} more bytes)", s.len() - i));
            break;
        }
        push_visible(&mut out, c);
    }
    out
}

/// A whole message made safe to print: newlines kept, other invisible and control characters
/// escaped, at most [`MAX_MESSAGE_BYTES`] bytes (the rest counted as `… (N more bytes)`).
pub fn capped(s: &str) -> String {
    let mut out = String::new();
    for (i, c) in s.char_indices() {
        if out.len() >= MAX_MESSAGE_BYTES {
            out.push_str(&format!("… ({} more bytes)", s.len() - i));
            break;
        }
        if c == '\n' {
            out.push('\n');
        } else {
            push_visible(&mut out, c);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_in_messages_are_visible_and_short() {
        assert_eq!(shown("a\u{FEFF}b\n\t"), "a\\u{FEFF}b\\n\\t");
        let long = "x".repeat(10_000);
        let s = shown(&long);
        assert!(s.ends_with("… (9800 more bytes)"), "{s}");
        assert_eq!(s.chars().filter(|&c| c == 'x').count(), MAX_QUOTED_CHARS);
        assert_eq!(capped("one\ntwo\u{202E}"), "one\ntwo\\u{202E}");
        let c = capped(&"é".repeat(1_000_000));
        assert!(c.len() < MAX_MESSAGE_BYTES + 40, "{}", c.len());
        assert!(c.ends_with("more bytes)"), "{c}");
        assert_eq!(shown("plain `text`"), "plain `text`");
    }
}
