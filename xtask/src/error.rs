//! The command line's error: what the pipeline reported, a bad argument, a figure that cannot
//! be drawn, a Slurm submission that failed. `main` prints it after `error: `.

use std::fmt::Display;

use phs_pipeline::error::ConfigError;
use phs_pipeline::tune::TuneError;
use phs_pipeline::PipelineError;

/// Why a command failed.
#[derive(Debug, thiserror::Error)]
pub(crate) enum CliError {
    /// The pipeline's error (located in the config where it comes from one).
    #[error(transparent)]
    Pipeline(Box<PipelineError>),
    /// The pipeline's error in one of several configs of the command (regress, reproduce).
    #[error("{name}: {source}")]
    InConfig {
        /// The config's name.
        name: String,
        /// Its error.
        source: Box<PipelineError>,
    },
    /// A command-line argument that is missing, malformed or out of range.
    #[error("{0}")]
    Usage(String),
    /// A figure that plotters cannot draw or write.
    #[error("{0}")]
    Figure(String),
    /// A Slurm job array that cannot be prepared or submitted.
    #[error("{0}")]
    Slurm(String),
    /// A value of `slurm` that cannot go into a job script (the option, what is wrong, what the
    /// option accepts).
    #[error(transparent)]
    ScriptValue(#[from] crate::script_values::BadValue),
}

impl From<PipelineError> for CliError {
    fn from(e: PipelineError) -> Self {
        CliError::Pipeline(Box::new(e))
    }
}

impl From<ConfigError> for CliError {
    fn from(e: ConfigError) -> Self {
        PipelineError::Config(e).into()
    }
}

impl From<TuneError> for CliError {
    fn from(e: TuneError) -> Self {
        PipelineError::Tune(e).into()
    }
}

/// [`CliError::Usage`].
pub(crate) fn usage(reason: impl Into<String>) -> CliError {
    CliError::Usage(reason.into())
}

/// [`CliError::Figure`] of plotters' error (or of a reason).
pub(crate) fn figure(e: impl Display) -> CliError {
    CliError::Figure(e.to_string())
}

/// [`CliError::Slurm`].
pub(crate) fn slurm(reason: impl Into<String>) -> CliError {
    CliError::Slurm(reason.into())
}
