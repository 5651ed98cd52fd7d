//! [`VecWorlds`]: a batch of [`EnvWorld`]s stepped in parallel as one flat batch of agents.

use super::{observation_size, world_seed, EnvWorld, StepEnd};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::sim::{Action, Summary};

/// A batch of worlds stepped as one flat batch of agents (world-major: agent
/// `w * C + i` is carrier `i` of world `w`). Worlds reset themselves when their
/// episode ends; the final observation and the episode's metrics are kept until the
/// next step.
#[derive(Debug)]
pub struct VecWorlds {
    pub(super) worlds: Vec<EnvWorld>,
    /// Final observation of each world whose episode ended in the last step.
    pub(super) final_obs: Vec<Vec<f32>>,
    /// Metrics and end kind of each world whose episode ended in the last step.
    pub(super) finished: Vec<Option<(Summary, StepEnd)>>,
    /// None when one thread is asked for or there is one world: then the worlds step on
    /// the caller's thread, with no pool to wake (many small batches, e.g. one per
    /// setting of a grid evaluation, would otherwise each keep a pool of idle threads).
    pub(super) pool: Option<rayon::ThreadPool>,
}

impl VecWorlds {
    /// `num_worlds` worlds, world `i` seeded [`world_seed`]`(seed, i)`, stepped on
    /// `threads` threads (0 = rayon's default). Results do not depend on `threads`.
    pub fn new(cfg: Config, num_worlds: usize, seed: u64, threads: usize) -> Result<VecWorlds> {
        if num_worlds == 0 {
            return Err(Error::Input("num_worlds must be at least 1".into()));
        }
        // Each world, plus its final-observation buffer and the caller's buffers.
        let obs_bytes = cfg.num_carriers as u128 * observation_size(&cfg) as u128 * 4 * 3;
        crate::memory::check_fits(
            num_worlds as u128 * (crate::memory::world_bytes(&cfg) as u128 + obs_bytes),
            &format!("a batch of {num_worlds} worlds"),
        )?;
        let pool = if threads == 1 || num_worlds == 1 {
            None
        } else {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .map_err(|e| Error::Setup(format!("thread pool: {e}")))?;
            Some(pool)
        };
        let make = |i: usize| EnvWorld::new(cfg.clone(), world_seed(seed, i));
        let worlds = match &pool {
            Some(pool) => pool.install(|| {
                use rayon::prelude::*;
                (0..num_worlds).into_par_iter().map(make).collect::<Result<Vec<_>>>()
            })?,
            None => (0..num_worlds).map(make).collect::<Result<Vec<_>>>()?,
        };
        let d = observation_size(&cfg);
        let c = cfg.num_carriers as usize;
        Ok(VecWorlds { worlds, final_obs: vec![vec![0.0; c * d]; num_worlds], finished: vec![None; num_worlds], pool })
    }

    pub fn num_worlds(&self) -> usize {
        self.worlds.len()
    }
    pub fn num_carriers(&self) -> usize {
        self.worlds[0].num_carriers()
    }
    pub fn num_agents(&self) -> usize {
        self.num_worlds() * self.num_carriers()
    }
    pub fn observation_size(&self) -> usize {
        observation_size(self.worlds[0].config())
    }
    pub fn worlds(&self) -> &[EnvWorld] {
        &self.worlds
    }

    /// Reset every world (world `i` with `world_seed(seed, i)`, or the next seed of its
    /// chain) and write the observations.
    pub fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<()> {
        self.check_len("observation", obs.len(), self.num_agents() * self.observation_size())?;
        let per = self.num_carriers() * self.observation_size();
        let (worlds, finished) = (&mut self.worlds, &mut self.finished);
        let reset = |(i, (w, o)): (usize, (&mut EnvWorld, &mut [f32]))| -> Result<()> {
            w.reset(seed.map(|s| world_seed(s, i)))?;
            w.write_observations(o)
        };
        match &self.pool {
            Some(pool) => pool.install(|| {
                use rayon::prelude::*;
                worlds.par_iter_mut().zip(obs.par_chunks_mut(per)).enumerate().try_for_each(reset)
            })?,
            None => worlds.iter_mut().zip(obs.chunks_mut(per)).enumerate().try_for_each(reset)?,
        }
        finished.iter_mut().for_each(|f| *f = None);
        Ok(())
    }

    pub(super) fn check_len(&self, what: &str, got: usize, want: usize) -> Result<()> {
        if got != want {
            return Err(Error::Input(format!("{what} buffer holds {got} values, expected {want}")));
        }
        Ok(())
    }

    /// Step every world with `actions` (one per agent) and write observations, rewards
    /// and end flags in place. A world whose episode ends is reset at once: its
    /// observation is then the new episode's first, the final one is in
    /// [`VecWorlds::final_observation`] and the metrics in [`VecWorlds::finished`].
    pub fn step(
        &mut self,
        actions: &[i64],
        obs: &mut [f32],
        rewards: &mut [f32],
        terminated: &mut [bool],
        truncated: &mut [bool],
    ) -> Result<()> {
        let (a, d, c) = (self.num_agents(), self.observation_size(), self.num_carriers());
        self.check_len("action", actions.len(), a)?;
        self.check_len("observation", obs.len(), a * d)?;
        self.check_len("reward", rewards.len(), a)?;
        self.check_len("terminated", terminated.len(), a)?;
        self.check_len("truncated", truncated.len(), a)?;
        if let Some((k, &bad)) = actions.iter().enumerate().find(|(_, &x)| !(0..Action::COUNT as i64).contains(&x)) {
            return Err(Error::Input(format!(
                "agent {k} (world {}, carrier {}): action {bad} is not {}",
                k / c,
                k % c,
                Action::EXPECTED
            )));
        }
        let (worlds, final_obs, finished) = (&mut self.worlds, &mut self.final_obs, &mut self.finished);
        type Lane<'a> = (
            (
                (
                    (
                        (((&'a mut EnvWorld, &'a mut Vec<f32>), &'a mut Option<(Summary, StepEnd)>), &'a [i64]),
                        &'a mut [f32],
                    ),
                    &'a mut [f32],
                ),
                &'a mut [bool],
            ),
            &'a mut [bool],
        );
        let step = |(((((((w, fo), fin), act), o), r), te), tr): Lane<'_>| -> Result<()> {
            let end = w.step(act, r)?;
            te.fill(end.terminated);
            tr.fill(end.truncated);
            if end.terminated || end.truncated {
                w.write_observations(fo)?;
                *fin = Some((w.summary(), end));
                w.reset(None)?;
            } else {
                *fin = None;
            }
            w.write_observations(o)
        };
        match &self.pool {
            Some(pool) => pool.install(|| {
                use rayon::prelude::*;
                worlds
                    .par_iter_mut()
                    .zip(final_obs.par_iter_mut())
                    .zip(finished.par_iter_mut())
                    .zip(actions.par_chunks(c))
                    .zip(obs.par_chunks_mut(c * d))
                    .zip(rewards.par_chunks_mut(c))
                    .zip(terminated.par_chunks_mut(c))
                    .zip(truncated.par_chunks_mut(c))
                    .try_for_each(step)
            }),
            None => worlds
                .iter_mut()
                .zip(final_obs.iter_mut())
                .zip(finished.iter_mut())
                .zip(actions.chunks(c))
                .zip(obs.chunks_mut(c * d))
                .zip(rewards.chunks_mut(c))
                .zip(terminated.chunks_mut(c))
                .zip(truncated.chunks_mut(c))
                .try_for_each(step),
        }
    }

    /// The final observation of world `w` if its episode ended in the last step.
    pub fn final_observation(&self, w: usize) -> Option<&[f32]> {
        self.finished.get(w)?.as_ref().map(|_| self.final_obs[w].as_slice())
    }
    /// The metrics and end kind of world `w` if its episode ended in the last step.
    pub fn finished(&self, w: usize) -> Option<&(Summary, StepEnd)> {
        self.finished.get(w)?.as_ref()
    }
}
