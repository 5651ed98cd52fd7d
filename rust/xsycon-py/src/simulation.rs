//! `Simulation`: one seeded run with the built-in greedy controller.

use crate::config::{config_of, PyConfig};
use crate::convert::{detached, optional_seed, optional_whole, to_py_err};
use crate::views::{self, advance, field, readonly, summary_of};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use xsycon_core::Simulation;

/// One seeded run of the reference model with the built-in greedy controller.
#[pyclass(name = "Simulation", module = "xsycon_env._core")]
pub(crate) struct PySimulation {
    sim: Simulation,
    /// The seed it was made with, for its repr.
    seed: u64,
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
        detached(py, || Simulation::new(cfg, seed, record_events))
            .map(|sim| PySimulation { sim, seed })
            .map_err(to_py_err)
    }

    fn __repr__(&self) -> String {
        let config = PyConfig { inner: self.sim.config().clone() };
        let (tick, of) = (self.sim.ticks(), self.sim.config().max_ticks);
        format!("<Simulation at tick {tick} of {of}: {}, seed {}>", config.__repr__(), self.seed)
    }

    /// Advance `n` ticks (fewer if the run ends); returns whether the run has ended.
    /// Ctrl-C stops it within a fraction of a second (KeyboardInterrupt; the ticks
    /// done so far stay done).
    #[pyo3(signature = (n=None))]
    fn step(&mut self, py: Python<'_>, n: Option<&Bound<'_, PyAny>>) -> PyResult<bool> {
        let n = optional_whole(n, "n", 0, u64::MAX)?.unwrap_or(1);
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
