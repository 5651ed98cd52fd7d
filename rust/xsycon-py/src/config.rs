//! `Config`: a validated model configuration, and TOML values to and from Python.

use crate::convert::{to_py_err, type_name, ConfigError};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;
use xsycon_core::{env, Config};

pub(crate) fn py_to_toml(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    if let Ok(b) = obj.cast::<pyo3::types::PyBool>() {
        return Ok(toml::Value::Boolean(b.is_true()));
    }
    if let Ok(i) = obj.extract::<i64>() {
        if obj.is_instance_of::<pyo3::types::PyInt>() || obj.hasattr("__index__")? {
            return Ok(toml::Value::Integer(i));
        }
    }
    if let Ok(f) = obj.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    if let Ok(s) = obj.extract::<String>() {
        return Ok(toml::Value::String(s));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, v) in d.iter() {
            let k: String = k.extract()?;
            let sub = format!("{key}.{k}");
            t.insert(k, py_to_toml(&v, &sub)?);
        }
        return Ok(toml::Value::Table(t));
    }
    if let Ok(l) = obj.cast::<PyList>() {
        return Ok(toml::Value::Array(l.iter().map(|v| py_to_toml(&v, key)).collect::<PyResult<_>>()?));
    }
    Err(ConfigError::new_err(format!("key `{key}`: cannot use a value of type {} in a config", type_name(obj))))
}

pub(crate) fn toml_to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any(),
        toml::Value::Boolean(b) => pyo3::types::PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any(),
        toml::Value::Array(a) => {
            PyList::new(py, a.iter().map(|x| toml_to_py(py, x)).collect::<PyResult<Vec<_>>>()?)?.into_any()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, toml_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

pub(crate) fn overrides_from(overrides: Option<&Bound<'_, PyDict>>) -> PyResult<toml::Table> {
    let mut items = Vec::new();
    if let Some(d) = overrides {
        for (k, v) in d.iter() {
            let k: String = k.extract()?;
            let value = py_to_toml(&v, &k)?;
            items.push((k, value));
        }
    }
    xsycon_core::config::overrides_table(items).map_err(to_py_err)
}

/// A validated model configuration. Field names are SPEC's parameter names; read them
/// as attributes (`cfg.kappa`, `cfg.reward["team"]`). Made as `Config(kappa=1.6)` (the
/// paper defaults and those keys) or `load_config(path, **overrides)` (a file's keys too).
#[pyclass(name = "Config", module = "xsycon_env._core", frozen, from_py_object)]
#[derive(Clone)]
pub(crate) struct PyConfig {
    pub(crate) inner: Config,
}

#[pymethods]
impl PyConfig {
    /// The paper defaults with `overrides` (keyword arguments, as `load_config`'s):
    /// `Config(kappa=1.6)`, the form its repr shows.
    #[new]
    #[pyo3(signature = (**overrides))]
    fn new(overrides: Option<&Bound<'_, PyDict>>) -> PyResult<PyConfig> {
        Self::load(None, overrides)
    }

    /// Load `path` (a TOML file of overrides; None = the paper defaults) and apply
    /// `overrides` (a dict; nested dicts or dotted keys reach `observation`/`reward`).
    #[staticmethod]
    #[pyo3(signature = (path=None, overrides=None))]
    fn load(path: Option<PathBuf>, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<PyConfig> {
        let over = overrides_from(overrides)?;
        Config::load(path.as_deref(), over).map(|inner| PyConfig { inner }).map_err(to_py_err)
    }

    /// Parse a TOML document of overrides over the paper defaults.
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<PyConfig> {
        let t: toml::Table = text.parse().map_err(|e| ConfigError::new_err(format!("{e}")))?;
        Config::from_table(t).map(|inner| PyConfig { inner }).map_err(to_py_err)
    }

    /// A copy with some keys changed (validated).
    #[pyo3(signature = (**overrides))]
    fn replace(&self, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<PyConfig> {
        let mut t: toml::Table = self.inner.to_toml().parse().expect("own toml parses");
        xsycon_core::config::merge_tables(&mut t, overrides_from(overrides)?);
        Config::from_table(t).map(|inner| PyConfig { inner }).map_err(to_py_err)
    }

    /// Every key and value, as a dict (nested for `observation` and `reward`).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        toml_to_py(py, &toml::Value::try_from(&self.inner).expect("config serialises"))
    }

    /// Every key and value, as a TOML document that loads back to this config.
    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    fn __getattr__<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        let v = toml::Value::try_from(&self.inner).expect("config serialises");
        match v.get(name) {
            Some(x) => toml_to_py(py, x),
            None => Err(pyo3::exceptions::PyAttributeError::new_err(format!("Config has no key `{name}`"))),
        }
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.extract::<PyConfig>().map(|o| o.inner == self.inner).unwrap_or(false)
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let ctor = slf.get_type().getattr("from_toml")?;
        Ok((ctor, (slf.get().inner.to_toml(),)))
    }

    /// `Config(...)` with the keys that differ from the paper defaults (in a nested table,
    /// its keys that differ), as Python literals: the text evaluates to an equal config.
    pub(crate) fn __repr__(&self) -> String {
        let a: toml::Table = self.inner.to_toml().parse().expect("toml");
        let b: toml::Table = Config::default().to_toml().parse().expect("toml");
        let diff: Vec<String> = a
            .iter()
            .filter(|(k, v)| b.get(*k) != Some(v))
            .map(|(k, v)| {
                let shown = match (v, b.get(k)) {
                    (toml::Value::Table(t), Some(toml::Value::Table(default))) => toml::Value::Table(
                        t.iter()
                            .filter(|(k, v)| default.get(*k) != Some(v))
                            .map(|(k, v)| (k.clone(), v.clone()))
                            .collect(),
                    ),
                    _ => v.clone(),
                };
                format!("{k}={}", py_literal(&shown))
            })
            .collect();
        format!("Config({})", diff.join(", "))
    }

    #[getter]
    fn observation_size(&self) -> usize {
        env::observation_size(&self.inner)
    }
    #[getter]
    fn observation_names(&self) -> Vec<String> {
        env::observation_names(&self.inner)
    }
}

/// A TOML value as the Python literal of the value `py_to_toml` takes back to it. A
/// float is printed as Rust's shortest text that reads back to the same bits (`1e-300`,
/// not 300 digits), which Python reads the same way.
fn py_literal(v: &toml::Value) -> String {
    use toml::Value;
    let join = |items: Vec<String>| items.join(", ");
    match v {
        Value::String(s) => format!("{s:?}"),
        Value::Integer(i) => i.to_string(),
        Value::Float(f) => format!("{f:?}"),
        Value::Boolean(b) => (if *b { "True" } else { "False" }).to_string(),
        Value::Datetime(d) => format!("{:?}", d.to_string()),
        Value::Array(a) => format!("[{}]", join(a.iter().map(py_literal).collect())),
        Value::Table(t) => {
            format!("{{{}}}", join(t.iter().map(|(k, v)| format!("{k:?}: {}", py_literal(v))).collect()))
        }
    }
}

pub(crate) fn config_of(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Config> {
    match obj {
        None => Ok(Config::default()),
        Some(o) if o.is_none() => Ok(Config::default()),
        Some(o) => o
            .extract::<PyConfig>()
            .map(|c| c.inner)
            .map_err(|_| PyTypeError::new_err(format!("config: expected an xsycon_env Config, got {}", type_name(o)))),
    }
}

/// The text of the TOML file at `path` (xsycon_env.config.read_toml parses it), refused
/// in one line if it is not text or too long to be a config (such as /dev/zero).
#[pyfunction]
pub(crate) fn read_toml_text(py: Python<'_>, path: PathBuf) -> PyResult<String> {
    crate::convert::detached(py, || xsycon_core::config::read_toml_text(&path)).map_err(to_py_err)
}

/// Refuse, as a `MemoryError` naming `what`, a request for `bytes` of memory beyond what
/// this machine has available (the check every world's allocation makes; the training
/// code asks it for a policy's networks, whose size a config sets).
#[pyfunction]
pub(crate) fn check_memory(bytes: u128, what: &str) -> PyResult<()> {
    xsycon_core::memory::check_fits(bytes, what).map_err(to_py_err)
}
