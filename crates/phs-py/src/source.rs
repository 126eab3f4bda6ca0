//! What a `config` argument can be — a path to a config file or a `phs_obsf.Config` — and the
//! `Config` object itself (its methods are in [`crate::config`]): a config read and made ready
//! once.

use std::path::PathBuf;

use phs_pipeline::error::ConfigError;
use phs_pipeline::load::load_config;
use phs_pipeline::loaded::LoadedConfig;
use phs_pipeline::setup::Setup;
use phs_pipeline::PipelineError;
use pyo3::prelude::*;

use crate::errors::{config_err, type_err};

/// A config read and made ready: its design model, ``D_c`` and, for a nonlinear model
/// (``[model.mems]``, ``[model.nonlinear]``), the plant at its operating point.
///
/// ``Config(path)`` reads a TOML file; ``Config.from_toml`` and ``Config.from_dict`` take the
/// same tables without a file. Every function that takes a config path also takes a
/// ``Config``.
///
/// Parameters
/// ----------
/// path : str or os.PathLike
///     The config file (TOML); relative matrix files are read from its directory.
///
/// Raises
/// ------
/// ConfigError
///     The file cannot be read or the config is invalid (file, line, key and reason).
#[pyclass(name = "Config", module = "phs_obsf", frozen)]
pub struct PyConfig {
    pub(crate) setup: Setup,
}

/// The setup of `config`: a `Config` (its setup, copied) or a path to a config file.
pub fn setup_of(py: Python<'_>, config: &Bound<'_, PyAny>) -> PyResult<Setup> {
    if let Ok(c) = config.downcast::<PyConfig>() {
        return Ok(c.get().setup.clone());
    }
    let path: PathBuf = config.extract().map_err(|_| {
        type_err(
            py,
            format!(
                "config: expected a path to a config file or a phs_obsf.Config, got {}",
                type_name(config)
            ),
        )
    })?;
    ready(py, || load_config(&path))
}

/// The type name of `obj`, for messages.
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "an object".into())
}

/// A config read by `read` and made ready, with the GIL released; errors as `ConfigError`.
pub(crate) fn ready(
    py: Python<'_>,
    read: impl FnOnce() -> Result<LoadedConfig, ConfigError> + Send,
) -> PyResult<Setup> {
    py.allow_threads(|| -> Result<Setup, PipelineError> { Setup::new(read()?) })
        .map_err(|m| config_err(py, m))
}

/// The label of a config without a file (`path`, default `<string>` in the current directory).
pub(crate) fn label(path: Option<PathBuf>) -> PathBuf {
    path.unwrap_or_else(|| PathBuf::from("<string>"))
}
