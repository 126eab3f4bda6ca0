//! `phs_obsf.Config`: a config (a TOML file, a TOML string or a dict of the same tables) read
//! and made ready once — its design model, `D_c` and, for a nonlinear model, the plant at its
//! operating point — for `simulate(config, controller, …)`, `design`, `simulate` and `sweep`.

use std::path::{Path, PathBuf};

use numpy::PyArray1;
use phs_pipeline::load::{load_config, parse_config};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::vec_to_numpy;
use crate::errors::type_err;
use crate::model::PyLinearPhs;
pub use crate::source::PyConfig;
use crate::source::{label, ready};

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
