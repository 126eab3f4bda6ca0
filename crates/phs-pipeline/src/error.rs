//! The pipeline's errors, as plain data: [`PipelineError`] and the errors it wraps
//! ([`ConfigError`], [`GridError`], [`ShardError`], [`TuneError`], [`DesignFileError`], the limits' and the
//! numerical crates' errors). Every variant says where (the user's config file, line, column and
//! key path; or the other file read or written) and why.
//!
//! An error does not look its location up: lower stages report reasons that do not know the
//! config key they came from ([`PipelineError::Invalid`], the model, design and simulation errors
//! of the numerical crates), and the stage that evaluated a key places them there with
//! [`crate::loaded::located`], which leaves an error already located in the config as it is.

use std::fmt;
use std::path::PathBuf;
use std::sync::Arc;

use crate::limits::{BadLimitVar, OverLimit};
use crate::quote::{capped, shown};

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
    Grid(#[from] GridError),
    /// A shard specification or a set of shard files that do not fit together.
    #[error(transparent)]
    Shard(#[from] ShardError),
    /// A tune's search spec or its search.
    #[error(transparent)]
    Tune(#[from] TuneError),
    /// A design file that does not fit the config.
    #[error(transparent)]
    DesignFile(#[from] DesignFileError),
    /// A resource estimate over its limit.
    #[error("{0}")]
    OverLimit(OverLimit),
    /// A limit variable of the environment that is not a positive integer.
    #[error(transparent)]
    BadLimitVar(#[from] BadLimitVar),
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

impl From<OverLimit> for PipelineError {
    fn from(e: OverLimit) -> Self {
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

/// A config error: where, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line and column, when known.
    pub location: Option<(usize, usize)>,
    /// The dotted field path, when known.
    pub path: Option<String>,
    /// What is wrong (and what is allowed).
    pub message: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some((l, c)) = self.location {
            write!(f, ":{l}:{c}")?;
        }
        if let Some(p) = &self.path {
            write!(f, ": {}", shown(p))?;
        }
        write!(f, ": {}", capped(&self.message))
    }
}

impl std::error::Error for ConfigError {}

/// What is wrong with a sweep's points.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    /// A parameter has no values.
    #[error("parameter `{}` has no values", shown(.0))]
    NoValues(String),
    /// A value is NaN or infinite.
    #[error("value {index} of `{}` is not finite: {value}", shown(.param))]
    NotFinite {
        /// The parameter path.
        param: String,
        /// Position in its list (or row of the points file).
        index: usize,
        /// The value.
        value: f64,
    },
    /// A points file that cannot be read at all.
    #[error("cannot read the points file {}: {message}", file.display())]
    PointsRead {
        /// The file.
        file: PathBuf,
        /// The operating system's reason.
        message: String,
    },
    /// A points file whose content is malformed.
    #[error("{}:{line}: {message}", file.display())]
    PointsFile {
        /// The file.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The sweep table does not say which points to run.
    #[error("{0}")]
    Definition(String),
    /// More points or parameters than the limits allow (counted before any point is built).
    #[error("{0}")]
    OverLimit(OverLimit),
    /// A limit variable that is not a positive integer.
    #[error(transparent)]
    BadLimitVar(#[from] BadLimitVar),
}

/// Errors of a tune.
#[derive(Debug, Clone, thiserror::Error)]
pub enum TuneError {
    /// The search itself is ill-posed (range, scale, budget, constraint).
    #[error("{0}")]
    Spec(String),
    /// A key of the `[tune.NAME]` table is wrong (`key` relative to the table).
    #[error("{key}: {message}")]
    Key {
        /// The key, e.g. `neighbourhood.relative`.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// Reading or writing the evaluations failed.
    #[error("{0}")]
    Store(Box<PipelineError>),
    /// No evaluation of the first round gave a certified, simulated closed loop.
    #[error("all {evaluations} evaluations failed, so there is nothing to refine (no certified closed loop in the range); reasons:\n{}", list_reasons(.reasons))]
    AllFailed {
        /// Evaluations made.
        evaluations: usize,
        /// Distinct reasons: (reason, how many evaluations, the first point that gave it).
        reasons: Vec<(String, usize, Vec<f64>)>,
    },
    /// Certified loops were found, but none satisfies the constraints.
    #[error("none of {evaluations} evaluations satisfies the constraints; the closest, {point:?}, violates: {violation}")]
    NoAdmissible {
        /// Evaluations made.
        evaluations: usize,
        /// The least violating point.
        point: Vec<f64>,
        /// Its violated constraints.
        violation: String,
    },
}

fn list_reasons(reasons: &[(String, usize, Vec<f64>)]) -> String {
    reasons
        .iter()
        .map(|(r, n, p)| format!("  - {n} × (first at {p:?}): {r}"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// What is wrong with a shard specification or a set of shard files.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShardError {
    /// `--shard` (or the Slurm variables) could not be understood.
    #[error("shard `{spec}`: {reason}")]
    Spec {
        /// What was given.
        spec: String,
        /// Why it is wrong.
        reason: String,
    },
    /// A file cannot be read or parsed.
    #[error("{0}")]
    Io(String),
    /// The directory has no shard manifests (for the sweep asked for).
    #[error("no shard files (*.shard-K-of-N.json) {what} in {dir}")]
    NoShards {
        /// The directory.
        dir: PathBuf,
        /// Which sweep was looked for.
        what: String,
    },
    /// Shards of several sweeps are in the directory and none was chosen.
    #[error("{dir} holds shards of several sweeps ({stems}); choose one with --sweep SLUG")]
    SeveralSweeps {
        /// The directory.
        dir: PathBuf,
        /// Their stems.
        stems: String,
    },
    /// Manifests or records of different inputs.
    #[error("the shards were computed from different configs, refusing to merge them:\n{0}")]
    MixedConfigs(String),
    /// Points missing or present more than once.
    #[error("the shards do not hold every point exactly once:\n{0}")]
    Incomplete(String),
}

/// A design record that does not fit the config.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignFileError {
    /// The file is not a design file.
    #[error("{file}: {reason}")]
    Malformed {
        /// The file.
        file: String,
        /// Why.
        reason: String,
    },
    /// A matrix of the wrong shape.
    #[error(
        "{file}: designs.{design}.{field}: has shape {got_r}×{got_c}, the config's model needs \
         {want_r}×{want_c} (n = {n} states, m = {m} inputs)"
    )]
    Shape {
        /// The file.
        file: String,
        /// The record.
        design: String,
        /// The matrix.
        field: &'static str,
        /// Its rows and columns.
        got_r: usize,
        /// Its columns.
        got_c: usize,
        /// Expected rows.
        want_r: usize,
        /// Expected columns.
        want_c: usize,
        /// States of the config's model.
        n: usize,
        /// Inputs of the config's model.
        m: usize,
    },
    /// A recorded model matrix that differs from the config's.
    #[error(
        "{file}: designs.{design}.{field}: differs from the config's model by {diff:.3e} \
         (relative, tolerance {tolerance:e}): the design was made for another model or \
         parameters; run `design` again"
    )]
    Model {
        /// The file.
        file: String,
        /// The record.
        design: String,
        /// The matrix.
        field: &'static str,
        /// `max |X_rec − X| / max |X|`.
        diff: f64,
        /// The largest `diff` accepted.
        tolerance: f64,
    },
    /// The operating point of the record is not the config's.
    #[error("{file}: designs.{design}.params.operating_point: {reason}; run `design` again")]
    OperatingPoint {
        /// The file.
        file: String,
        /// The record.
        design: String,
        /// Why.
        reason: String,
    },
    /// The certificate recomputed from the record fails, or the stored one is stale.
    #[error("{file}: designs.{design}: {source}")]
    Certificate {
        /// The file.
        file: String,
        /// The record.
        design: String,
        /// What failed.
        source: phs_lmi::recheck::RecheckError,
    },
}
