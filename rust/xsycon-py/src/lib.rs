//! `xsycon_env._core`: the PyO3 binding of xsycon-core. Nothing here but conversion:
//! errors map to Python exceptions in one place (`to_py_err`), all real work runs with
//! the GIL released (`detached`), and buffers from Python are written in place after
//! their dtype, shape and layout are checked (`buffer_mut`).

use numpy::{
    dtype, Element, PyArray1, PyArray2, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyReadonlyArray2,
    PyReadwriteArrayDyn, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyKeyboardInterrupt, PyMemoryError, PyOSError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::ops::ControlFlow;
use std::path::PathBuf;
use xsycon_core::{env, reference, sweep, Config, Error, Simulation, Summary};

create_exception!(_core, ConfigError, PyValueError, "A config key is unknown, has the wrong type, or is out of range.");
create_exception!(
    _core,
    SetupError,
    PyRuntimeError,
    "The world could not be set up (for example, no room for the carriers)."
);
create_exception!(_core, TableError, PyValueError, "A CSV or reference table is malformed.");

/// The one place core errors become Python exceptions.
fn to_py_err(e: Error) -> PyErr {
    match e {
        Error::Config(m) => ConfigError::new_err(m),
        Error::Input(m) => PyValueError::new_err(m),
        Error::Setup(m) => SetupError::new_err(m),
        e @ Error::Io { .. } => PyOSError::new_err(e.to_string()),
        e @ Error::Table { .. } => TableError::new_err(e.to_string()),
        Error::Memory(m) => PyMemoryError::new_err(m),
        Error::Interrupted => PyKeyboardInterrupt::new_err("interrupted"),
    }
}

/// Run `f` with the GIL released (all simulation work goes through here).
fn detached<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> T {
    py.detach(f)
}

/// Borrow a caller's numpy array for writing, checking dtype, shape and C-contiguity
/// and naming the buffer and what was expected when one is wrong.
fn buffer_mut<'py, T: Element>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    shape: &[usize],
) -> PyResult<PyReadwriteArrayDyn<'py, T>> {
    let py = obj.py();
    let arr = obj
        .cast::<PyUntypedArray>()
        .map_err(|_| PyTypeError::new_err(format!("{name}: expected a numpy array, got {}", type_name(obj))))?;
    let want = dtype::<T>(py);
    if !arr.dtype().is_equiv_to(&want) {
        return Err(PyTypeError::new_err(format!("{name}: expected dtype {}, got {}", want, arr.dtype())));
    }
    if arr.shape() != shape {
        return Err(PyValueError::new_err(format!("{name}: expected shape {shape:?}, got {:?}", arr.shape())));
    }
    if !arr.is_c_contiguous() {
        return Err(PyValueError::new_err(format!("{name}: expected a C-contiguous array")));
    }
    let typed = obj.cast::<PyArrayDyn<T>>().map_err(|e| PyTypeError::new_err(format!("{name}: {e}")))?;
    typed.try_readwrite().map_err(|e| {
        PyValueError::new_err(format!(
            "{name}: cannot write into it ({e}); pass a writeable array not borrowed elsewhere"
        ))
    })
}

/// Read-only borrow of an action array (int64, given shape).
fn actions_of<'py>(obj: &Bound<'py, PyAny>, shape: &[usize]) -> PyResult<numpy::PyReadonlyArrayDyn<'py, i64>> {
    let arr = obj
        .cast::<PyUntypedArray>()
        .map_err(|_| PyTypeError::new_err(format!("actions: expected a numpy array, got {}", type_name(obj))))?;
    let want = dtype::<i64>(obj.py());
    if !arr.dtype().is_equiv_to(&want) {
        return Err(PyTypeError::new_err(format!("actions: expected dtype int64, got {}", arr.dtype())));
    }
    if arr.shape() != shape {
        return Err(PyValueError::new_err(format!("actions: expected shape {shape:?}, got {:?}", arr.shape())));
    }
    let typed = obj.cast::<PyArrayDyn<i64>>().map_err(|e| PyTypeError::new_err(format!("actions: {e}")))?;
    typed.try_readonly().map_err(|e| PyValueError::new_err(format!("actions: {e}")))
}

/// A whole number argument in `0..=max` (a seed, a count), named in every error:
/// bools, floats and strings are refused rather than silently converted.
fn whole_arg(obj: &Bound<'_, PyAny>, name: &str, min: u64, max: u64) -> PyResult<u64> {
    let is_int = obj.is_instance_of::<pyo3::types::PyInt>() || obj.hasattr("__index__")?;
    if obj.is_instance_of::<pyo3::types::PyBool>() || !is_int || obj.is_instance_of::<pyo3::types::PyFloat>() {
        return Err(PyTypeError::new_err(format!(
            "{name}: expected an integer, got {} {}",
            type_name(obj),
            obj.repr()?
        )));
    }
    let out_of_range =
        || PyValueError::new_err(format!("{name}: expected an integer from {min} to {max}, got {}", obj));
    let v: u64 = obj.call_method0("__index__")?.extract().map_err(|_| out_of_range())?;
    if v < min || v > max {
        return Err(out_of_range());
    }
    Ok(v)
}

fn seed_arg(obj: &Bound<'_, PyAny>) -> PyResult<u64> {
    whole_arg(obj, "seed", 0, u64::MAX)
}

fn optional_seed(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<u64>> {
    match obj {
        None => Ok(None),
        Some(o) if o.is_none() => Ok(None),
        Some(o) => seed_arg(o).map(Some),
    }
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "an unknown type".into())
}

fn slice_mut<'a, T: Element>(a: &'a mut PyReadwriteArrayDyn<'_, T>) -> &'a mut [T] {
    a.as_slice_mut().expect("checked C-contiguous")
}

// ---- config ------------------------------------------------------------------------

fn py_to_toml(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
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

fn toml_to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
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

fn overrides_from(overrides: Option<&Bound<'_, PyDict>>) -> PyResult<toml::Table> {
    let mut items = Vec::new();
    if let Some(d) = overrides {
        for (k, v) in d.iter() {
            let k: String = k.extract()?;
            let value = py_to_toml(&v, &k)?;
            items.push((k, value));
        }
    }
    Ok(xsycon_core::config::overrides_table(items))
}

/// A validated model configuration. Field names are SPEC's parameter names; read them
/// as attributes (`cfg.kappa`, `cfg.reward["team"]`).
#[pyclass(name = "Config", module = "xsycon_env._core", frozen, from_py_object)]
#[derive(Clone)]
struct PyConfig {
    inner: Config,
}

#[pymethods]
impl PyConfig {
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

    fn __repr__(&self) -> String {
        let d = Config::default();
        let a: toml::Table = self.inner.to_toml().parse().expect("toml");
        let b: toml::Table = d.to_toml().parse().expect("toml");
        let diff: Vec<String> =
            a.iter().filter(|(k, v)| b.get(*k) != Some(v)).map(|(k, v)| format!("{k}={v}")).collect();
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

fn config_of(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Config> {
    match obj {
        None => Ok(Config::default()),
        Some(o) if o.is_none() => Ok(Config::default()),
        Some(o) => o
            .extract::<PyConfig>()
            .map(|c| c.inner)
            .map_err(|_| PyTypeError::new_err(format!("config: expected an xsycon_env Config, got {}", type_name(o)))),
    }
}

// ---- shared read views ----------------------------------------------------------

fn summary_dict<'py>(py: Python<'py>, s: &Summary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("ticks", s.ticks)?;
    d.set_item("spawned", s.spawned)?;
    d.set_item("served", s.served)?;
    d.set_item("missed", s.missed)?;
    for (k, v) in Summary::METRICS.iter().zip(s.metric_values()) {
        d.set_item(*k, v)?;
    }
    Ok(d)
}

fn readonly<'py, T>(a: Bound<'py, T>) -> PyResult<Bound<'py, T>> {
    a.as_any().call_method1("setflags", (false,))?;
    Ok(a)
}

fn field<'py>(py: Python<'py>, sim: &Simulation, v: &[f64]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let t = sim.torus();
    readonly(PyArray1::from_slice(py, v).reshape([t.height, t.width])?)
}

/// The SPEC metrics of `sim` now, plus the counters of its scenario rules.
fn summary_of<'py>(py: Python<'py>, sim: &Simulation) -> PyResult<Bound<'py, PyDict>> {
    let d = summary_dict(py, &sim.summary())?;
    for (k, v) in sim.scenario_metrics() {
        d.set_item(k, v)?;
    }
    Ok(d)
}

/// Read accessors shared by Simulation and World, as free functions over &Simulation.
mod views {
    use super::*;
    /// What the scenario rules add to the world, for drawing (docs/scenarios.md): walls,
    /// stations, placed beacons, failed carriers, charge, the wind now, the hotspot map.
    pub fn scenario<'py>(py: Python<'py>, sim: &Simulation) -> PyResult<Bound<'py, PyDict>> {
        let t = sim.torus();
        let d = PyDict::new(py);
        let cfg = sim.config();
        let grid = |v: Vec<f64>| -> PyResult<Bound<'py, PyArray2<f64>>> {
            readonly(PyArray1::from_vec(py, v).reshape([t.height, t.width])?)
        };
        match sim.walls() {
            Some(w) => d.set_item("walls", readonly(PyArray1::from_slice(py, w).reshape([t.height, t.width])?)?)?,
            None => d.set_item("walls", py.None())?,
        }
        let xy = |p: usize| t.coords(p);
        d.set_item("stations", sim.stations().into_iter().map(xy).collect::<Vec<_>>())?;
        let beacons = PyList::empty(py);
        for b in sim.placed_beacons() {
            let (x, y) = xy(b.patch as usize);
            let active = (b.start..b.end).contains(&sim.ticks());
            beacons.append((x, y, b.strength, active))?;
        }
        d.set_item("beacons", beacons)?;
        let c = sim.carriers().len();
        d.set_item("failed", PyArray1::from_vec(py, (0..c).map(|i| sim.carrier_failed(i)).collect()))?;
        d.set_item("charge", PyArray1::from_vec(py, (0..c).map(|i| sim.carrier_charge(i)).collect()))?;
        match &cfg.wind {
            Some(w) => d.set_item("wind", w.velocity(sim.ticks()))?,
            None => d.set_item("wind", py.None())?,
        }
        match &cfg.hotspots {
            Some(h) => d.set_item(
                "intensity",
                grid((0..t.num_patches()).map(|p| xsycon_core::demands::intensity(h, t, p, sim.ticks())).collect())?,
            )?,
            None => d.set_item("intensity", py.None())?,
        }
        Ok(d)
    }
    pub fn blocked<'py>(py: Python<'py>, sim: &Simulation) -> PyResult<Bound<'py, PyArray2<bool>>> {
        let t = sim.torus();
        readonly(PyArray1::from_slice(py, sim.blocked()).reshape([t.height, t.width])?)
    }
    pub fn carriers<'py>(py: Python<'py>, sim: &Simulation) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<f64> = sim.carriers().iter().flat_map(|c| [c.x, c.y, c.heading(), c.energy as f64]).collect();
        readonly(PyArray1::from_vec(py, rows).reshape([sim.carriers().len(), 4])?)
    }
    pub fn demands<'py>(py: Python<'py>, sim: &Simulation) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let ds = sim.demands();
        d.set_item("id", readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.id as i64).collect()))?)?;
        d.set_item("pxcor", readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.pxcor as i64).collect()))?)?;
        d.set_item("pycor", readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.pycor as i64).collect()))?)?;
        d.set_item("t_create", readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.t_create as i64).collect()))?)?;
        d.set_item("t_first", readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.t_first).collect()))?)?;
        d.set_item(
            "required_time",
            readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.required_time as f64).collect()))?,
        )?;
        d.set_item("remaining", readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.remaining).collect()))?)?;
        d.set_item("urgency", readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.urgency).collect()))?)?;
        d.set_item("beacon", readonly(PyArray1::from_vec(py, ds.iter().map(|x| x.beacon).collect()))?)?;
        Ok(d)
    }
}

/// Step `sim` up to `n` ticks with the GIL released, in slices of about 50 ms, checking
/// for Ctrl-C between slices so that a long run stays interruptible.
fn advance(py: Python<'_>, sim: &mut Simulation, n: u64) -> PyResult<()> {
    let mut left = n;
    while left > 0 && sim.ended().is_none() {
        let done = detached(py, || {
            let start = std::time::Instant::now();
            let mut k = 0u64;
            while k < left && sim.ended().is_none() {
                sim.step();
                k += 1;
                if k.is_multiple_of(64) && start.elapsed() > std::time::Duration::from_millis(50) {
                    break;
                }
            }
            k
        });
        left -= done;
        py.check_signals()?;
    }
    Ok(())
}

// ---- Simulation --------------------------------------------------------------------

/// One seeded run of the reference model with the built-in greedy controller.
#[pyclass(name = "Simulation", module = "xsycon_env._core")]
struct PySimulation {
    sim: Simulation,
}

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (config=None, seed=None, record_events=false))]
    fn new(
        py: Python<'_>,
        config: Option<&Bound<'_, PyAny>>,
        seed: Option<&Bound<'_, PyAny>>,
        record_events: bool,
    ) -> PyResult<Self> {
        let cfg = config_of(config)?;
        let seed = optional_seed(seed)?.unwrap_or(0);
        detached(py, || Simulation::new(cfg, seed, record_events)).map(|sim| PySimulation { sim }).map_err(to_py_err)
    }

    /// Advance `n` ticks (fewer if the run ends); returns whether the run has ended.
    /// Ctrl-C stops it within a fraction of a second (KeyboardInterrupt; the ticks
    /// done so far stay done).
    #[pyo3(signature = (n=None))]
    fn step(&mut self, py: Python<'_>, n: Option<&Bound<'_, PyAny>>) -> PyResult<bool> {
        let n = n.map(|n| whole_arg(n, "n", 0, u64::MAX)).transpose()?.unwrap_or(1);
        advance(py, &mut self.sim, n)?;
        Ok(self.sim.ended().is_some())
    }

    /// Run to the end; returns the metrics (SPEC 10) and counts. Ctrl-C stops it
    /// (KeyboardInterrupt) within a fraction of a second.
    fn run<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        advance(py, &mut self.sim, u64::MAX)?;
        summary_of(py, &self.sim)
    }

    /// The metrics as of now (and the scenario rules' counters, if any).
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        summary_of(py, &self.sim)
    }

    /// What the scenario rules add to the world (walls, stations, beacons, failed
    /// carriers, charge, wind, hotspot intensity), as a dict; None/empty where unused.
    #[getter]
    fn scenario<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        views::scenario(py, &self.sim)
    }

    /// Place a human beacon (a virtual phi_de source of `strength` per tick, from now on)
    /// at patch (pxcor, pycor), replacing one there; strength 0 removes it.
    #[pyo3(signature = (pxcor, pycor, strength=3.0))]
    fn set_beacon(&mut self, pxcor: i32, pycor: i32, strength: f64) -> PyResult<()> {
        self.sim.set_placed_beacon(pxcor, pycor, strength).map_err(to_py_err)
    }

    /// The per-demand log (demands that ended), as a dict of arrays; needs record_events=True.
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let log = self
            .sim
            .events()
            .ok_or_else(|| PyValueError::new_err("events: create the Simulation with record_events=True"))?;
        let d = PyDict::new(py);
        let col = |f: &dyn Fn(&xsycon_core::DemandRecord) -> i64| PyArray1::from_vec(py, log.iter().map(f).collect());
        d.set_item("id", col(&|r| r.id as i64))?;
        d.set_item("pxcor", col(&|r| r.pxcor as i64))?;
        d.set_item("pycor", col(&|r| r.pycor as i64))?;
        d.set_item("required_time", col(&|r| r.required_time as i64))?;
        d.set_item("t_create", col(&|r| r.t_create as i64))?;
        d.set_item("t_first", col(&|r| r.t_first))?;
        d.set_item("t_done", col(&|r| r.t_done as i64))?;
        d.set_item("ttfr", col(&|r| r.ttfr))?;
        d.set_item("latency", col(&|r| r.latency as i64))?;
        d.set_item("missed", PyArray1::from_vec(py, log.iter().map(|r| r.missed).collect()))?;
        Ok(d)
    }

    #[getter]
    fn ticks(&self) -> u32 {
        self.sim.ticks()
    }
    #[getter]
    fn done(&self) -> bool {
        self.sim.ended().is_some()
    }
    #[getter]
    fn config(&self) -> PyConfig {
        PyConfig { inner: self.sim.config().clone() }
    }
    /// phi_de as a read-only (height, width) array; row r is pycor = min_pycor + r.
    #[getter]
    fn phi_de<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        field(py, &self.sim, self.sim.phi_de())
    }
    #[getter]
    fn phi_hz<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        field(py, &self.sim, self.sim.phi_hz())
    }
    #[getter]
    fn blocked<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<bool>>> {
        views::blocked(py, &self.sim)
    }
    /// Carriers as a read-only (C, 4) array of x, y, heading, energy.
    #[getter]
    fn carriers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        views::carriers(py, &self.sim)
    }
    /// Active demands as a dict of read-only arrays.
    #[getter]
    fn demands<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        views::demands(py, &self.sim)
    }
    /// Coverage counts as a read-only (16, 16) array (row = y bin).
    #[getter]
    fn coverage<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u64>>> {
        readonly(PyArray1::from_slice(py, self.sim.coverage()).reshape([16, 16])?)
    }
}

// ---- World (one environment) ------------------------------------------------------------

/// One world as a multi-agent environment: observations, actions, rewards.
#[pyclass(name = "World", module = "xsycon_env._core")]
struct PyWorld {
    world: env::EnvWorld,
}

#[pymethods]
impl PyWorld {
    #[new]
    #[pyo3(signature = (config=None, seed=None))]
    fn new(py: Python<'_>, config: Option<&Bound<'_, PyAny>>, seed: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let cfg = config_of(config)?;
        let seed = optional_seed(seed)?.unwrap_or(0);
        detached(py, || env::EnvWorld::new(cfg, seed)).map(|world| PyWorld { world }).map_err(to_py_err)
    }

    /// Start a new episode (`seed` None = the next seed of the chain) and write the
    /// observations into `obs` (float32, (C, observation_size)).
    #[pyo3(signature = (obs, seed=None))]
    fn reset(&mut self, py: Python<'_>, obs: &Bound<'_, PyAny>, seed: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let seed = optional_seed(seed)?;
        let shape = [self.world.num_carriers(), env::observation_size(self.world.config())];
        let mut o = buffer_mut::<f32>(obs, "obs", &shape)?;
        let (w, o) = (&mut self.world, slice_mut(&mut o));
        detached(py, || w.reset(seed).and_then(|_| w.write_observations(o))).map_err(to_py_err)
    }

    /// One tick with `actions` (int64, (C,)); writes `obs` and `rewards` (float32, (C,))
    /// in place and returns (terminated, truncated).
    fn step(
        &mut self,
        py: Python<'_>,
        actions: &Bound<'_, PyAny>,
        obs: &Bound<'_, PyAny>,
        rewards: &Bound<'_, PyAny>,
    ) -> PyResult<(bool, bool)> {
        let c = self.world.num_carriers();
        let a = actions_of(actions, &[c])?;
        let mut o = buffer_mut::<f32>(obs, "obs", &[c, env::observation_size(self.world.config())])?;
        let mut r = buffer_mut::<f32>(rewards, "rewards", &[c])?;
        let (w, a, o, r) = (&mut self.world, a.as_slice().expect("contiguous"), slice_mut(&mut o), slice_mut(&mut r));
        let end = detached(py, || {
            let end = w.step(a, r)?;
            w.write_observations(o)?;
            Ok::<_, Error>(end)
        })
        .map_err(to_py_err)?;
        Ok((end.terminated, end.truncated))
    }

    /// One tick in which `carrier` takes `action` and every other carrier is the built-in
    /// greedy controller; writes `obs` (float32, (C, observation_size)) and `rewards`
    /// (float32, (C,)) and returns (terminated, truncated).
    fn step_among_greedy(
        &mut self,
        py: Python<'_>,
        carrier: usize,
        action: i64,
        obs: &Bound<'_, PyAny>,
        rewards: &Bound<'_, PyAny>,
    ) -> PyResult<(bool, bool)> {
        let c = self.world.num_carriers();
        let mut o = buffer_mut::<f32>(obs, "obs", &[c, env::observation_size(self.world.config())])?;
        let mut r = buffer_mut::<f32>(rewards, "rewards", &[c])?;
        let (w, o, r) = (&mut self.world, slice_mut(&mut o), slice_mut(&mut r));
        let end = detached(py, || {
            let end = w.step_among_greedy(carrier, action, r)?;
            w.write_observations(o)?;
            Ok::<_, Error>(end)
        })
        .map_err(to_py_err)?;
        Ok((end.terminated, end.truncated))
    }

    /// Sequential mode (`env.turns = "sequential"`): the carrier whose turn it is.
    #[getter]
    fn acting(&self) -> PyResult<usize> {
        self.world.acting().map_err(to_py_err)
    }

    /// Write carrier `carrier`'s observation of the world as it is now into `out`
    /// (float32, (observation_size,)).
    fn observe(&mut self, carrier: usize, out: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut o = buffer_mut::<f32>(out, "out", &[env::observation_size(self.world.config())])?;
        self.world.write_observation(carrier, slice_mut(&mut o)).map_err(to_py_err)
    }

    /// Sequential mode: the acting carrier's turn with `action`. Returns (tick_done,
    /// terminated, truncated); when the tick is done, every carrier's reward for it has
    /// been written into `rewards` (float32, (C,)).
    fn turn(&mut self, py: Python<'_>, action: i64, rewards: &Bound<'_, PyAny>) -> PyResult<(bool, bool, bool)> {
        let mut r = buffer_mut::<f32>(rewards, "rewards", &[self.world.num_carriers()])?;
        let (w, r) = (&mut self.world, slice_mut(&mut r));
        let t = detached(py, || w.turn(action, r)).map_err(to_py_err)?;
        Ok((t.tick_done, t.end.terminated, t.end.truncated))
    }

    /// Write the global state (float32, (6, height, width)).
    fn state(&self, out: &Bound<'_, PyAny>) -> PyResult<()> {
        let t = self.world.simulation().torus();
        let mut o = buffer_mut::<f32>(out, "state", &[env::STATE_CHANNELS.len(), t.height, t.width])?;
        self.world.write_state(slice_mut(&mut o)).map_err(to_py_err)
    }

    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        summary_of(py, self.world.simulation())
    }

    /// An independent copy of this world as it is now (state, RNG streams and all):
    /// stepping the copy and the original with the same actions gives the same results.
    fn copy(&self) -> PyWorld {
        PyWorld { world: self.world.clone() }
    }

    #[getter]
    fn config(&self) -> PyConfig {
        PyConfig { inner: self.world.config().clone() }
    }
    #[getter]
    fn ticks(&self) -> u32 {
        self.world.simulation().ticks()
    }
    #[getter]
    fn episode_seed(&self) -> u64 {
        self.world.episode_seed()
    }
    #[getter]
    fn phi_de<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let s = self.world.simulation();
        field(py, s, s.phi_de())
    }
    #[getter]
    fn phi_hz<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let s = self.world.simulation();
        field(py, s, s.phi_hz())
    }
    #[getter]
    fn blocked<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<bool>>> {
        views::blocked(py, self.world.simulation())
    }
    #[getter]
    fn carriers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        views::carriers(py, self.world.simulation())
    }
    #[getter]
    fn demands<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        views::demands(py, self.world.simulation())
    }
    #[getter]
    fn scenario<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        views::scenario(py, self.world.simulation())
    }
    /// Place a human beacon at (pxcor, pycor) from now on; strength 0 removes it.
    #[pyo3(signature = (pxcor, pycor, strength=3.0))]
    fn set_beacon(&mut self, pxcor: i32, pycor: i32, strength: f64) -> PyResult<()> {
        self.world.set_placed_beacon(pxcor, pycor, strength).map_err(to_py_err)
    }
}

// ---- VecWorlds ---------------------------------------------------------------------------

/// N worlds x C carriers stepped as one flat batch of agents, in parallel.
#[pyclass(name = "VecWorlds", module = "xsycon_env._core")]
struct PyVecWorlds {
    worlds: env::VecWorlds,
}

#[pymethods]
impl PyVecWorlds {
    #[new]
    #[pyo3(signature = (config=None, num_worlds=None, seed=None, threads=None))]
    fn new(
        py: Python<'_>,
        config: Option<&Bound<'_, PyAny>>,
        num_worlds: Option<&Bound<'_, PyAny>>,
        seed: Option<&Bound<'_, PyAny>>,
        threads: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let cfg = config_of(config)?;
        let num_worlds = num_worlds.map(|n| whole_arg(n, "num_worlds", 1, u32::MAX as u64)).transpose()?.unwrap_or(1);
        let seed = optional_seed(seed)?.unwrap_or(0);
        let threads = threads.map(|n| whole_arg(n, "threads", 0, 4096)).transpose()?.unwrap_or(0);
        let (num_worlds, threads) = (num_worlds as usize, threads as usize);
        detached(py, || env::VecWorlds::new(cfg, num_worlds, seed, threads))
            .map(|worlds| PyVecWorlds { worlds })
            .map_err(to_py_err)
    }

    #[getter]
    fn num_worlds(&self) -> usize {
        self.worlds.num_worlds()
    }
    #[getter]
    fn num_carriers(&self) -> usize {
        self.worlds.num_carriers()
    }
    #[getter]
    fn num_agents(&self) -> usize {
        self.worlds.num_agents()
    }
    #[getter]
    fn observation_size(&self) -> usize {
        self.worlds.observation_size()
    }

    /// Reset every world and write `obs` (float32, (num_agents, observation_size)).
    #[pyo3(signature = (obs, seed=None))]
    fn reset(&mut self, py: Python<'_>, obs: &Bound<'_, PyAny>, seed: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let seed = optional_seed(seed)?;
        let mut o = buffer_mut::<f32>(obs, "obs", &[self.worlds.num_agents(), self.worlds.observation_size()])?;
        let (w, o) = (&mut self.worlds, slice_mut(&mut o));
        detached(py, || w.reset(seed, o)).map_err(to_py_err)
    }

    /// Step every world in place; returns the indices of worlds whose episode ended
    /// (they have already been reset).
    fn step(
        &mut self,
        py: Python<'_>,
        actions: &Bound<'_, PyAny>,
        obs: &Bound<'_, PyAny>,
        rewards: &Bound<'_, PyAny>,
        terminated: &Bound<'_, PyAny>,
        truncated: &Bound<'_, PyAny>,
    ) -> PyResult<Vec<usize>> {
        let n = self.worlds.num_agents();
        let a = actions_of(actions, &[n])?;
        let mut o = buffer_mut::<f32>(obs, "obs", &[n, self.worlds.observation_size()])?;
        let mut r = buffer_mut::<f32>(rewards, "rewards", &[n])?;
        let mut te = buffer_mut::<bool>(terminated, "terminated", &[n])?;
        let mut tr = buffer_mut::<bool>(truncated, "truncated", &[n])?;
        let (w, a) = (&mut self.worlds, a.as_slice().expect("contiguous"));
        let (o, r, te, tr) = (slice_mut(&mut o), slice_mut(&mut r), slice_mut(&mut te), slice_mut(&mut tr));
        detached(py, || w.step(a, o, r, te, tr)).map_err(to_py_err)?;
        Ok((0..self.worlds.num_worlds()).filter(|&i| self.worlds.finished(i).is_some()).collect())
    }

    /// Sequential mode: reset every world and write the first turn's observations
    /// (float32, (num_worlds, observation_size)) and acting carriers (int64, (num_worlds,)).
    #[pyo3(signature = (obs, acting, seed=None))]
    fn reset_turns(
        &mut self,
        py: Python<'_>,
        obs: &Bound<'_, PyAny>,
        acting: &Bound<'_, PyAny>,
        seed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let seed = optional_seed(seed)?;
        let n = self.worlds.num_worlds();
        let mut o = buffer_mut::<f32>(obs, "obs", &[n, self.worlds.observation_size()])?;
        let mut a = buffer_mut::<i64>(acting, "acting", &[n])?;
        let (w, o, a) = (&mut self.worlds, slice_mut(&mut o), slice_mut(&mut a));
        detached(py, || w.reset_turns(seed, o, a)).map_err(to_py_err)
    }

    /// Sequential mode: one turn in every world (`actions`: int64, (num_worlds,)); writes
    /// the next turn's `obs` and `acting`, and, on the tick's last turn, `rewards`,
    /// `terminated`, `truncated` (num_agents each). Returns (tick_done, ended worlds).
    #[allow(clippy::too_many_arguments)]
    fn turn_step(
        &mut self,
        py: Python<'_>,
        actions: &Bound<'_, PyAny>,
        obs: &Bound<'_, PyAny>,
        acting: &Bound<'_, PyAny>,
        rewards: &Bound<'_, PyAny>,
        terminated: &Bound<'_, PyAny>,
        truncated: &Bound<'_, PyAny>,
    ) -> PyResult<(bool, Vec<usize>)> {
        let (n, m) = (self.worlds.num_worlds(), self.worlds.num_agents());
        let act = actions_of(actions, &[n])?;
        let mut o = buffer_mut::<f32>(obs, "obs", &[n, self.worlds.observation_size()])?;
        let mut ac = buffer_mut::<i64>(acting, "acting", &[n])?;
        let mut r = buffer_mut::<f32>(rewards, "rewards", &[m])?;
        let mut te = buffer_mut::<bool>(terminated, "terminated", &[m])?;
        let mut tr = buffer_mut::<bool>(truncated, "truncated", &[m])?;
        let (w, act) = (&mut self.worlds, act.as_slice().expect("contiguous"));
        let (o, ac, r) = (slice_mut(&mut o), slice_mut(&mut ac), slice_mut(&mut r));
        let (te, tr) = (slice_mut(&mut te), slice_mut(&mut tr));
        let done = detached(py, || w.turn_step(act, o, ac, r, te, tr)).map_err(to_py_err)?;
        Ok((done, (0..n).filter(|&i| self.worlds.finished(i).is_some()).collect()))
    }

    /// For a world that ended in the last step: (metrics dict, terminated, truncated);
    /// its final observation is written into `out` (float32, (C, observation_size)).
    fn finished<'py>(
        &self,
        py: Python<'py>,
        world: usize,
        out: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyDict>, bool, bool)> {
        let (s, end) = self
            .worlds
            .finished(world)
            .ok_or_else(|| PyValueError::new_err(format!("world {world} did not end in the last step")))?;
        let mut o = buffer_mut::<f32>(out, "out", &[self.worlds.num_carriers(), self.worlds.observation_size()])?;
        slice_mut(&mut o).copy_from_slice(self.worlds.final_observation(world).expect("finished world"));
        Ok((summary_dict(py, s)?, end.terminated, end.truncated))
    }

    /// World `world`'s global view (as `World.state`) written into `out`, without copying
    /// the world: float32, (len(STATE_CHANNELS), world_height, world_width).
    fn state(&self, world: usize, out: &Bound<'_, PyAny>) -> PyResult<()> {
        let w = self
            .worlds
            .worlds()
            .get(world)
            .ok_or_else(|| PyValueError::new_err(format!("world {world} out of range")))?;
        let t = w.simulation().torus();
        let mut o = buffer_mut::<f32>(out, "state", &[env::STATE_CHANNELS.len(), t.height, t.width])?;
        w.write_state(slice_mut(&mut o)).map_err(to_py_err)
    }

    /// A copy of world `world` as it is now (to render or inspect it).
    fn snapshot(&self, world: usize) -> PyResult<PyWorld> {
        let w = self
            .worlds
            .worlds()
            .get(world)
            .ok_or_else(|| PyValueError::new_err(format!("world {world} out of range")))?;
        Ok(PyWorld { world: w.clone() })
    }

    /// The metrics so far of world `world`'s current episode.
    fn summary<'py>(&self, py: Python<'py>, world: usize) -> PyResult<Bound<'py, PyDict>> {
        let w = self
            .worlds
            .worlds()
            .get(world)
            .ok_or_else(|| PyValueError::new_err(format!("world {world} out of range")))?;
        summary_of(py, w.simulation())
    }
}

// ---- sweeps and validation ----------------------------------------------------------

/// Progress callback plumbing: call `progress(done, total)` with the GIL and check for
/// Ctrl-C; any Python error stops the work and is re-raised afterwards.
fn progress_hook<'a>(
    progress: Option<&'a Py<PyAny>>,
    error: &'a mut Option<PyErr>,
) -> impl FnMut(usize, usize) -> ControlFlow<()> + 'a {
    move |done, total| {
        Python::attach(|py| {
            let r = py.check_signals().and_then(|_| match progress {
                Some(p) => p.call1(py, (done, total)).map(|_| ()),
                None => Ok(()),
            });
            match r {
                Ok(()) => ControlFlow::Continue(()),
                Err(e) => {
                    *error = Some(e);
                    ControlFlow::Break(())
                }
            }
        })
    }
}

/// Run the sweep in `path` (see configs/paper_sweep.toml), writing rows to `out` as runs
/// finish. Returns a dict: total, skipped, written, failures, interrupted.
#[pyfunction]
#[pyo3(signature = (path, out, jobs=2, resume=false, seeds=None, progress=None, force=false))]
#[allow(clippy::too_many_arguments)]
fn run_sweep<'py>(
    py: Python<'py>,
    path: PathBuf,
    out: PathBuf,
    jobs: usize,
    resume: bool,
    seeds: Option<u64>,
    progress: Option<Py<PyAny>>,
    force: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let mut spec = sweep::SweepSpec::load(&path).map_err(to_py_err)?;
    if let Some(n) = seeds {
        spec = spec.with_seed_count(n).map_err(to_py_err)?;
    }
    let opts = sweep::SweepOptions { out, jobs, resume, force };
    let mut py_error = None;
    let report = {
        let hook = progress_hook(progress.as_ref(), &mut py_error);
        detached(py, move || sweep::run_sweep(&spec, &opts, hook))
    }
    .map_err(to_py_err)?;
    // Ctrl-C is an outcome of a sweep (its finished rows are kept, the report says
    // `interrupted`), not an error; any other exception of the progress callback is.
    if let Some(e) = py_error.filter(|e| !e.is_instance_of::<PyKeyboardInterrupt>(py)) {
        return Err(e);
    }
    report_dict(py, &report)
}

/// A sweep driven from Python (for executors other than local threads, e.g. Ray): the
/// plan of runs and the output file with every rule of `run_sweep` (fingerprint,
/// refusal of an existing file, resume, torn rows, append-only rows, final sort).
#[pyclass(name = "SweepRun", module = "xsycon_env._core")]
struct PySweepRun {
    plan: std::sync::Arc<sweep::SweepPlan>,
    file: Option<sweep::SweepFile>,
}

#[pymethods]
impl PySweepRun {
    #[new]
    #[pyo3(signature = (path, out, resume=false, force=false, seeds=None))]
    fn new(path: PathBuf, out: PathBuf, resume: bool, force: bool, seeds: Option<u64>) -> PyResult<Self> {
        let mut spec = sweep::SweepSpec::load(&path).map_err(to_py_err)?;
        if let Some(n) = seeds {
            spec = spec.with_seed_count(n).map_err(to_py_err)?;
        }
        let plan = std::sync::Arc::new(sweep::SweepPlan::new(&spec).map_err(to_py_err)?);
        let opts = sweep::SweepOptions { out, jobs: 1, resume, force };
        let file = sweep::SweepFile::open(plan.clone(), &opts).map_err(to_py_err)?;
        Ok(PySweepRun { plan, file: Some(file) })
    }

    /// The runs still to do (indices in grid order).
    fn todo(&mut self) -> PyResult<Vec<usize>> {
        Ok(self.file()?.todo().to_vec())
    }

    #[getter]
    fn total(&self) -> usize {
        self.plan.total()
    }

    /// Runs recorded so far (kept from before, written or failed).
    #[getter]
    fn done(&mut self) -> PyResult<usize> {
        Ok(self.file()?.done())
    }

    /// Run `i` as (its complete config as TOML, its seed), to run anywhere:
    /// `Simulation(Config.from_toml(text), seed).run()`.
    fn task(&self, i: usize) -> PyResult<(String, u64)> {
        if i >= self.plan.total() {
            return Err(PyValueError::new_err(format!("run {i}: the sweep has {} runs", self.plan.total())));
        }
        let t = self.plan.task(i);
        Ok((t.config.to_toml(), t.seed))
    }

    /// Record run `i`'s metrics (the dict `Simulation.run()` returns): its row is
    /// appended and flushed. A run recorded twice is kept once.
    fn record(&mut self, i: usize, summary: &Bound<'_, PyDict>) -> PyResult<()> {
        let s = summary_from_dict(summary)?;
        self.file()?.record(i, Ok(s)).map_err(to_py_err)
    }

    /// Record that run `i` failed with `message` (its row stays missing).
    fn fail(&mut self, i: usize, message: String) -> PyResult<()> {
        self.file()?.record(i, Err(Error::Setup(message))).map_err(to_py_err)
    }

    /// Close the file (sorted into grid order when every run is in); returns the report
    /// dict of `run_sweep`.
    #[pyo3(signature = (interrupted=false))]
    fn finish<'py>(&mut self, py: Python<'py>, interrupted: bool) -> PyResult<Bound<'py, PyDict>> {
        let file = self.file.take().ok_or_else(|| PyValueError::new_err("this sweep is finished"))?;
        report_dict(py, &file.finish(interrupted).map_err(to_py_err)?)
    }
}

impl PySweepRun {
    fn file(&mut self) -> PyResult<&mut sweep::SweepFile> {
        self.file.as_mut().ok_or_else(|| PyValueError::new_err("this sweep is finished"))
    }
}

fn summary_from_dict(d: &Bound<'_, PyDict>) -> PyResult<Summary> {
    let get = |k: &str| -> PyResult<Bound<'_, PyAny>> {
        d.get_item(k)?.ok_or_else(|| PyValueError::new_err(format!("summary: no key `{k}`")))
    };
    let mut s = Summary::empty();
    s.ticks = get("ticks")?.extract()?;
    s.spawned = get("spawned")?.extract()?;
    s.served = get("served")?.extract()?;
    s.missed = get("missed")?.extract()?;
    let values: Vec<f64> = Summary::METRICS.iter().map(|m| get(m)?.extract()).collect::<PyResult<_>>()?;
    (
        s.service_throughput,
        s.miss_rate,
        s.mean_ttfr,
        s.mean_latency,
        s.energy_per_task,
        s.coverage_entropy,
        s.field_mean,
        s.field_var,
    ) = (values[0], values[1], values[2], values[3], values[4], values[5], values[6], values[7]);
    Ok(s)
}

fn report_dict<'py>(py: Python<'py>, report: &sweep::SweepReport) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("total", report.total)?;
    d.set_item("skipped", report.skipped)?;
    d.set_item("written", report.written)?;
    d.set_item("failures", report.failures.clone())?;
    d.set_item("interrupted", report.interrupted)?;
    d.set_item("torn_rows_dropped", report.torn_rows_dropped)?;
    Ok(d)
}

/// The columns of a sweep file's CSV.
/// Steps (4-neighbour moves over patches not `obstructed`, on the torus) from every patch
/// to the nearest of `targets` (flat patch indices, row = pycor - min_pycor), -1 where none
/// is reachable: the grid distance around blocked cells and walls (map.rs).
#[pyfunction]
fn grid_distances<'py>(
    py: Python<'py>,
    obstructed: PyReadonlyArray2<'py, bool>,
    targets: Vec<i64>,
) -> PyResult<Bound<'py, PyArray2<i32>>> {
    let (height, width) = (obstructed.shape()[0], obstructed.shape()[1]);
    if height == 0 || width == 0 {
        return Err(PyValueError::new_err(format!(
            "obstructed: expected a non-empty 2-D array, got shape ({height}, {width})"
        )));
    }
    let n = height * width;
    let mask: Vec<bool> = obstructed.as_array().iter().copied().collect();
    let mut flat = Vec::with_capacity(targets.len());
    for &t in &targets {
        if t < 0 || t as usize >= n {
            return Err(PyValueError::new_err(format!("targets: patch index {t} is outside 0..{n}")));
        }
        flat.push(t as u32);
    }
    let torus = xsycon_core::torus::Torus::new(width, height);
    let dist = detached(py, || xsycon_core::map::Map::distances_to(Some(&mask), &torus, &flat));
    let out: Vec<i32> = dist.into_iter().map(|d| if d == u32::MAX { -1 } else { d as i32 }).collect();
    PyArray1::from_vec(py, out).reshape([height, width])
}

#[pyfunction]
fn sweep_columns(path: PathBuf) -> PyResult<Vec<String>> {
    sweep::SweepSpec::load(&path).map(|s| s.columns()).map_err(to_py_err)
}

/// Read a BehaviorSpace table: a dict of column arrays (our metric names).
#[pyfunction]
fn read_reference<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let runs = detached(py, || reference::read_behaviorspace(&path)).map_err(to_py_err)?;
    let d = PyDict::new(py);
    d.set_item("num_carriers", PyArray1::from_vec(py, runs.iter().map(|r| r.num_carriers as i64).collect()))?;
    d.set_item("p_new_de", PyArray1::from_vec(py, runs.iter().map(|r| r.p_new_de).collect()))?;
    d.set_item("hazard", PyArray1::from_vec(py, runs.iter().map(|r| r.hazard).collect()))?;
    d.set_item("kappa", PyArray1::from_vec(py, runs.iter().map(|r| r.kappa).collect()))?;
    d.set_item("seed", PyArray1::from_vec(py, runs.iter().map(|r| r.seed as i64).collect()))?;
    for (m, name) in reference::COMPARED.iter().enumerate() {
        d.set_item(*name, PyArray1::from_vec(py, runs.iter().map(|r| r.values[m]).collect()))?;
    }
    Ok(d)
}

/// Compare our runs with a reference table, setting by setting (Welch's t). Returns a
/// list of dicts: num_carriers, p_new_de, hazard, kappa, and per metric
/// `{metric: (ours_mean, reference_mean, t)}` under "metrics".
#[pyfunction]
#[pyo3(signature = (path, config=None, seeds=10, seed_start=1, jobs=2, progress=None))]
fn validate<'py>(
    py: Python<'py>,
    path: PathBuf,
    config: Option<&Bound<'py, PyAny>>,
    seeds: u64,
    seed_start: u64,
    jobs: usize,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyList>> {
    let cfg = config_of(config)?;
    if seeds < 2 {
        return Err(PyValueError::new_err("seeds: expected at least 2 (Welch's t needs a variance)"));
    }
    let runs = detached(py, || reference::read_behaviorspace(&path)).map_err(to_py_err)?;
    let seed_list = sweep::seed_range(seed_start, seeds).map_err(to_py_err)?;
    let mut py_error = None;
    let cmp = {
        let hook = progress_hook(progress.as_ref(), &mut py_error);
        detached(py, move || reference::validate(&runs, &cfg, &seed_list, jobs, hook))
    };
    if let Some(e) = py_error {
        return Err(e);
    }
    let cmp = cmp.map_err(to_py_err)?;
    let out = PyList::empty(py);
    for c in cmp {
        let d = PyDict::new(py);
        d.set_item("num_carriers", c.num_carriers)?;
        d.set_item("p_new_de", c.p_new_de)?;
        d.set_item("hazard", c.hazard)?;
        d.set_item("kappa", c.kappa)?;
        let m = PyDict::new(py);
        for (i, name) in reference::COMPARED.iter().enumerate() {
            m.set_item(*name, (c.ours_mean[i], c.reference_mean[i], c.t[i]))?;
        }
        d.set_item("metrics", m)?;
        out.append(d)?;
    }
    Ok(out)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyConfig>()?;
    m.add_class::<PySimulation>()?;
    m.add_class::<PyWorld>()?;
    m.add_class::<PyVecWorlds>()?;
    m.add_class::<PySweepRun>()?;
    m.add_function(wrap_pyfunction!(run_sweep, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_columns, m)?)?;
    m.add_function(wrap_pyfunction!(grid_distances, m)?)?;
    m.add_function(wrap_pyfunction!(read_reference, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add("ConfigError", m.py().get_type::<ConfigError>())?;
    m.add("SetupError", m.py().get_type::<SetupError>())?;
    m.add("TableError", m.py().get_type::<TableError>())?;
    m.add("PAPER_TOML", xsycon_core::config::PAPER_TOML)?;
    m.add("METRICS", Summary::METRICS.to_vec())?;
    m.add("STATE_CHANNELS", env::STATE_CHANNELS.to_vec())?;
    m.add("NUM_ACTIONS", xsycon_core::Action::COUNT)?;
    m.add("ACTION_EXPECTED", xsycon_core::Action::EXPECTED)?;
    Ok(())
}
