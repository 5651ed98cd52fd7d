//! `VecWorlds`: N worlds x C carriers stepped as one flat batch of agents, in parallel.

use crate::config::config_of;
use crate::convert::{actions_of, buffer_mut, detached, optional_seed, optional_whole, slice_mut, to_py_err};
use crate::views::{summary_dict, summary_of};
use crate::world::PyWorld;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use xsycon_core::env;

/// N worlds x C carriers stepped as one flat batch of agents, in parallel.
#[pyclass(name = "VecWorlds", module = "xsycon_env._core")]
pub(crate) struct PyVecWorlds {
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
        let num_worlds = optional_whole(num_worlds, "num_worlds", 1, u32::MAX as u64)?.unwrap_or(1);
        let seed = optional_seed(seed)?.unwrap_or(0);
        let threads = optional_whole(threads, "threads", 0, 4096)?.unwrap_or(0);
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
        let mut o = buffer_mut::<f32>(out, "state", &[env::STATE_CHANNELS.len(), t.height(), t.width()])?;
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
