//! `World`: one world as a multi-agent environment (observations, actions, rewards).

use crate::config::{config_of, PyConfig};
use crate::convert::{actions_of, buffer_mut, detached, optional_seed, slice_mut, to_py_err};
use crate::views::{self, field, summary_of};
use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use xsycon_core::{env, Error};

/// One world as a multi-agent environment: observations, actions, rewards.
#[pyclass(name = "World", module = "xsycon_env._core")]
pub(crate) struct PyWorld {
    pub(crate) world: env::EnvWorld,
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
        let mut o = buffer_mut::<f32>(out, "state", &[env::STATE_CHANNELS.len(), t.height(), t.width()])?;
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
