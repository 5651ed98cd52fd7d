//! Sequential turns: the paper's turn order through the environment. In each tick the
//! carriers act one at a time in a fresh random order (SPEC 6.4), and each decides from
//! an observation written from the world as it is at its turn, after the moves of the
//! carriers before it. Service, statistics and the next tick's updates run after the
//! tick's last carrier; rewards are those of the simultaneous mode, per tick.

use super::{observation_size, world_seed, write_row, EnvWorld, ObservationScales, StepEnd, VecWorlds};
use crate::config::Turns;
use crate::error::{Error, Result};
use crate::sim::{Action, EndReason};

/// What one carrier's turn did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TurnEnd {
    /// The turn was the tick's last: the tick finished (service, statistics) and every
    /// carrier's reward for it was written.
    pub tick_done: bool,
    /// How the episode ended, if it ended with that tick.
    pub end: StepEnd,
}

impl EnvWorld {
    fn check_sequential(&self, what: &str) -> Result<()> {
        if self.sim.config().env.turns != Turns::Sequential {
            return Err(Error::Input(format!(
                "{what}: this world's carriers decide simultaneously; set env.turns = \"sequential\" for turns"
            )));
        }
        Ok(())
    }

    /// The carrier whose turn it is (sequential mode).
    pub fn acting(&self) -> Result<usize> {
        self.check_sequential("acting")?;
        self.sim.next_carrier().ok_or_else(|| Error::Input("the episode ended; call reset() first".into()))
    }

    /// Write carrier `i`'s observation of the world as it is now into `out`.
    pub fn write_observation(&mut self, i: usize, out: &mut [f32]) -> Result<()> {
        let d = observation_size(self.sim.config());
        if i >= self.actions.len() || out.len() != d {
            return Err(Error::Input(format!(
                "observation of carrier {i}: expected a carrier below {} and a buffer of {d} values, got {}",
                self.actions.len(),
                out.len()
            )));
        }
        let scales = ObservationScales::of(self.sim.config());
        write_row(&self.sim, i, out, &scales, &mut self.noise_rng);
        Ok(())
    }

    /// The acting carrier's turn with `action` (sequential mode). When it is the tick's
    /// last, the tick finishes and every carrier's reward for it is written into
    /// `rewards`; otherwise `rewards` is left alone. After an end the world is left as it
    /// ended (call [`EnvWorld::reset`]).
    pub fn turn(&mut self, action: i64, rewards: &mut [f32]) -> Result<TurnEnd> {
        self.check_sequential("turn")?;
        let c = self.actions.len();
        if rewards.len() != c {
            return Err(Error::Input(format!("expected {c} reward slots (one per carrier), got {}", rewards.len())));
        }
        if self.sim.ended().is_some() {
            return Err(Error::Input("turn() after the episode ended; call reset() first".into()));
        }
        let i = self.acting()?;
        let a = Action::from_index(action)
            .ok_or_else(|| Error::Input(format!("carrier {i}: action {action} is not {}", Action::EXPECTED)))?;
        self.sim.take_turn(a)?;
        if self.sim.next_carrier().is_some() {
            return Ok(TurnEnd::default());
        }
        self.sim.finish_tick();
        self.write_rewards(rewards);
        let end = match self.sim.ended() {
            Some(EndReason::Quota) => StepEnd { terminated: true, truncated: false },
            Some(EndReason::MaxTicks) => StepEnd { terminated: false, truncated: true },
            None => {
                self.sim.begin_tick();
                self.sim.begin_turns();
                StepEnd::default()
            }
        };
        Ok(TurnEnd { tick_done: true, end })
    }
}

impl VecWorlds {
    /// Sequential mode: write each world's acting carrier into `acting` and its
    /// observation into row `w` of `obs` (num_worlds x observation_size).
    pub fn write_turn_observations(&mut self, obs: &mut [f32], acting: &mut [i64]) -> Result<()> {
        let (n, d) = (self.num_worlds(), self.observation_size());
        self.check_len("observation", obs.len(), n * d)?;
        self.check_len("acting", acting.len(), n)?;
        for ((w, o), a) in self.worlds.iter_mut().zip(obs.chunks_exact_mut(d)).zip(acting.iter_mut()) {
            let i = w.acting()?;
            *a = i as i64;
            w.write_observation(i, o)?;
        }
        Ok(())
    }

    /// Reset every world (as [`VecWorlds::reset`]) in sequential mode and write the first
    /// turn's observations (see [`VecWorlds::write_turn_observations`]).
    pub fn reset_turns(&mut self, seed: Option<u64>, obs: &mut [f32], acting: &mut [i64]) -> Result<()> {
        for (i, w) in self.worlds.iter_mut().enumerate() {
            w.check_sequential("reset_turns")?;
            w.reset(seed.map(|s| world_seed(s, i)))?;
        }
        self.finished.iter_mut().for_each(|f| *f = None);
        self.write_turn_observations(obs, acting)
    }

    /// One turn in every world: world `w`'s acting carrier takes `actions[w]`. Every
    /// world has the same number of carriers, so all finish their tick at the same turn;
    /// the rewards and end flags (num_agents each) are then written, and zero / false on
    /// the other turns. A world whose episode ended is reset at once (final observation
    /// and metrics in [`VecWorlds::final_observation`] and [`VecWorlds::finished`]). Then
    /// the next turn's observations are written. Returns whether the tick finished.
    #[allow(clippy::too_many_arguments)]
    pub fn turn_step(
        &mut self,
        actions: &[i64],
        obs: &mut [f32],
        acting: &mut [i64],
        rewards: &mut [f32],
        terminated: &mut [bool],
        truncated: &mut [bool],
    ) -> Result<bool> {
        let (n, c) = (self.num_worlds(), self.num_carriers());
        self.check_len("action", actions.len(), n)?;
        self.check_len("reward", rewards.len(), n * c)?;
        self.check_len("terminated", terminated.len(), n * c)?;
        self.check_len("truncated", truncated.len(), n * c)?;
        rewards.fill(0.0);
        terminated.fill(false);
        truncated.fill(false);
        let mut tick_done = false;
        for (k, w) in self.worlds.iter_mut().enumerate() {
            let t = w.turn(actions[k], &mut rewards[k * c..(k + 1) * c]).map_err(|e| match e {
                Error::Input(m) => Error::Input(format!("world {k}: {m}")),
                e => e,
            })?;
            tick_done |= t.tick_done;
            self.finished[k] = None;
            if t.end.terminated || t.end.truncated {
                terminated[k * c..(k + 1) * c].fill(t.end.terminated);
                truncated[k * c..(k + 1) * c].fill(t.end.truncated);
                w.write_observations(&mut self.final_obs[k])?;
                self.finished[k] = Some((w.summary(), t.end));
                w.reset(None)?;
            }
        }
        self.write_turn_observations(obs, acting)?;
        Ok(tick_done)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn cfg(extra: &str) -> Config {
        Config::from_table(
            format!(
                "num_carriers = 2\nhazard = 0.0\ninitial_des = 0\np_new_de = 0.0\np_hazard_change = 0.0\ntie_noise = 0.0\n{extra}"
            )
            .parse()
            .unwrap(),
        )
        .unwrap()
    }

    #[test]
    fn the_second_carrier_sees_the_first_ones_move() {
        let mut w = EnvWorld::new(cfg("[env]\nturns = \"sequential\""), 3).unwrap();
        w.sim.place_for_test(0, 0.0, 0.0, 0.0);
        w.sim.place_for_test(1, 2.0, 0.0, 0.0);
        let d = observation_size(w.config());
        let (mut obs, mut rewards) = (vec![0.0f32; d], [0.0f32; 2]);
        // Both carriers head for the patch between them, (1, 0): east for 0, west for 1.
        let first = w.acting().unwrap();
        let second = 1 - first;
        let toward = |i: usize| if i == 0 { 2 } else { 4 }; // East, West
                                                            // The cell "east" of carrier 0 is feature block 2, "west" of carrier 1 is block 4.
        let carriers_there = |i: usize, o: &[f32]| if i == 0 { o[2 * 4 + 3] } else { o[4 * 4 + 3] };
        w.write_observation(second, &mut obs).unwrap();
        assert_eq!(carriers_there(second, &obs), 0.0, "before the first move, (1, 0) is empty");
        let t = w.turn(toward(first), &mut rewards).unwrap();
        assert!(!t.tick_done);
        assert_eq!(w.acting().unwrap(), second);
        w.write_observation(second, &mut obs).unwrap();
        assert_eq!(carriers_there(second, &obs), 1.0, "at its turn, the second carrier sees the first on (1, 0)");
        let t = w.turn(0, &mut rewards).unwrap();
        assert!(t.tick_done && !t.end.terminated && !t.end.truncated);
        assert_eq!(w.simulation().ticks(), 1);
    }

    #[test]
    fn turns_with_the_same_actions_are_the_simultaneous_tick() {
        // The random draws of both modes come in the same order, so the same action per
        // carrier gives the same world, tick by tick.
        let base = "num_carriers = 25\nmax_ticks = 300\n";
        let mut sim_w = EnvWorld::new(Config::from_table(base.parse().unwrap()).unwrap(), 11).unwrap();
        let seq_cfg = Config::from_table(format!("{base}[env]\nturns = \"sequential\"").parse().unwrap()).unwrap();
        let mut seq_w = EnvWorld::new(seq_cfg, 11).unwrap();
        let (mut ra, mut rb) = ([0.0f32; 25], [0.0f32; 25]);
        for tick in 0..300u64 {
            let actions: Vec<i64> = (0..25).map(|i| ((i * 7 + tick * 3) % 7) as i64).collect();
            let end = sim_w.step(&actions, &mut ra).unwrap();
            let mut last = TurnEnd::default();
            for _ in 0..25 {
                let i = seq_w.acting().unwrap();
                last = seq_w.turn(actions[i], &mut rb).unwrap();
            }
            assert!(last.tick_done);
            assert_eq!(last.end, end, "tick {tick}");
            assert_eq!(ra, rb, "tick {tick}");
            if end.truncated || end.terminated {
                break;
            }
        }
        assert_eq!(sim_w.summary(), seq_w.summary());
        assert_eq!(sim_w.simulation().carriers(), seq_w.simulation().carriers());
    }

    #[test]
    fn modes_refuse_each_others_calls() {
        let mut w = EnvWorld::new(cfg(""), 1).unwrap();
        assert!(w.turn(0, &mut [0.0; 2]).unwrap_err().to_string().contains("sequential"));
        let mut s = EnvWorld::new(cfg("[env]\nturns = \"sequential\""), 1).unwrap();
        assert!(s.step(&[0, 0], &mut [0.0; 2]).unwrap_err().to_string().contains("turn()"));
        assert!(s.turn(7, &mut [0.0; 2]).unwrap_err().to_string().contains("action 7"));
    }
}

#[cfg(test)]
mod among_greedy_tests {
    use super::*;
    use crate::config::Config;

    #[test]
    fn one_learner_among_greedy_carriers() {
        let mut w = EnvWorld::new(Config::from_table("max_ticks = 200".parse().unwrap()).unwrap(), 2).unwrap();
        let mut rewards = [0.0f32; 25];
        for _ in 0..200 {
            let end = w.step_among_greedy(3, 0, &mut rewards).unwrap();
            if end.truncated || end.terminated {
                break;
            }
        }
        let carriers = w.simulation().carriers();
        assert_eq!(carriers[3].energy, 0, "the learner stayed, as told");
        assert!(carriers.iter().enumerate().filter(|(i, _)| *i != 3).all(|(_, c)| c.energy > 0), "the others move");
        assert!(w.step_among_greedy(25, 0, &mut rewards).is_err());
    }
}
