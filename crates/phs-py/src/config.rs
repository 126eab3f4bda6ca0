//! `phs_obsf.Config`: a config (a TOML file, a TOML string or a dict of the same tables) read
//! and made ready once — its design model, `D_c` and, for a nonlinear model, the plant at its
//! operating point — for `simulate(config, controller, …)`, `design`, `simulate` and `sweep`.

use std::path::{Path, PathBuf};

use numpy::PyArray1;
use phs_pipeline::config::{load_config, parse_config, ConfigError, LoadedConfig};
use phs_pipeline::pipeline::Setup;
use phs_pipeline::PipelineError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::vec_to_numpy;
use crate::errors::{config_err, type_err};
use crate::model::PyLinearPhs;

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
fn ready(
    py: Python<'_>,
    read: impl FnOnce() -> Result<LoadedConfig, ConfigError> + Send,
) -> PyResult<Setup> {
    py.allow_threads(|| -> Result<Setup, PipelineError> { Setup::new(read()?) })
        .map_err(|m| config_err(py, m))
}

/// The label of a config without a file (`path`, default `<string>` in the current directory).
fn label(path: Option<PathBuf>) -> PathBuf {
    path.unwrap_or_else(|| PathBuf::from("<string>"))
}

#[pymethods]
impl PyConfig {
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        Ok(Self {
            setup: ready(py, || load_config(&path))?,
        })
    }

    /// A config from TOML text.
    ///
    /// Parameters
    /// ----------
    /// text : str
    ///     The config, as a TOML document.
    /// path : str or os.PathLike, optional
    ///     The name used in error messages; relative matrix files are read from its
    ///     directory. Default ``"<string>"`` (the current directory).
    ///
    /// Returns
    /// -------
    /// Config
    ///
    /// Raises
    /// ------
    /// ConfigError
    ///     The config is invalid (line, key and reason).
    #[staticmethod]
    #[pyo3(signature = (text, path=None))]
    fn from_toml(py: Python<'_>, text: &str, path: Option<PathBuf>) -> PyResult<Self> {
        let file = label(path);
        Ok(Self {
            setup: ready(py, || parse_config(text, &file))?,
        })
    }

    /// A config from a dict of the TOML tables (``{"name": ..., "Dc": ..., "model":
    /// {"nonlinear": {...}}, ...}``), as ``tomllib.load`` would return it.
    ///
    /// Parameters
    /// ----------
    /// tables : dict
    ///     The config's tables and keys (str keys; numbers, strings, lists and dicts as
    ///     values).
    /// path : str or os.PathLike, optional
    ///     The name used in error messages; relative matrix files are read from its
    ///     directory. Default ``"<string>"`` (the current directory).
    ///
    /// Returns
    /// -------
    /// Config
    ///
    /// Raises
    /// ------
    /// ConfigError
    ///     The config is invalid (key and reason; the line refers to the dict written as
    ///     TOML, ``Config.toml``).
    /// InputTypeError
    ///     ``tables`` holds a value TOML cannot represent (``None``, a non-str key, …).
    #[staticmethod]
    #[pyo3(signature = (tables, path=None))]
    fn from_dict(
        py: Python<'_>,
        tables: &Bound<'_, PyDict>,
        path: Option<PathBuf>,
    ) -> PyResult<Self> {
        let value: toml::Value = pythonize::depythonize(tables.as_any())
            .map_err(|e| type_err(py, format!("tables: not a TOML document: {e}")))?;
        let text = toml::to_string(&value)
            .map_err(|e| type_err(py, format!("tables: not a TOML document: {e}")))?;
        let file = label(path);
        Ok(Self {
            setup: ready(py, || parse_config(&text, &file))?,
        })
    }

    /// The config's ``name``.
    #[getter]
    fn name(&self) -> &str {
        &self.setup.loaded.config.name
    }

    /// The file the config came from (or the label given to ``from_toml``/``from_dict``).
    #[getter]
    fn path(&self) -> &Path {
        &self.setup.loaded.file
    }

    /// The config's text (TOML; for ``from_dict``, the dict written as TOML).
    #[getter]
    fn toml(&self) -> &str {
        &self.setup.loaded.source
    }

    /// The design model as a ``LinearPhs`` (the linearization at the operating point for a
    /// nonlinear model), with the config's ``Dc`` and named ``outputs``.
    #[getter]
    fn plant(&self) -> PyLinearPhs {
        PyLinearPhs::of_setup(&self.setup)
    }

    /// ``True`` for a nonlinear model (``[model.mems]``, ``[model.nonlinear]``).
    #[getter]
    fn nonlinear(&self) -> bool {
        self.setup.nonlinear.is_some()
    }

    /// The operating point of a nonlinear model, ``{"states": [names], "x": x*, "u": u*,
    /// "y": y*}`` (NumPy vectors), else ``None``.
    #[getter]
    fn equilibrium<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(p) = &self.setup.nonlinear else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("states", p.states.clone())?;
        let v = |x: &[f64]| -> Bound<'py, PyArray1<f64>> { vec_to_numpy(py, x) };
        d.set_item("x", v(&p.x))?;
        d.set_item("u", v(&p.u))?;
        d.set_item("y", v(&p.y))?;
        Ok(Some(d))
    }

    fn __repr__(&self) -> String {
        format!(
            "Config(name={:?}, path={:?}, n={}, m={}{})",
            self.setup.loaded.config.name,
            self.setup.loaded.file.display().to_string(),
            self.setup.design.phs.n(),
            self.setup.design.phs.m(),
            if self.setup.nonlinear.is_some() {
                ", nonlinear"
            } else {
                ""
            }
        )
    }
}
