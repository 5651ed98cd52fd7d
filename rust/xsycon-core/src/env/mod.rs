//! The multi-agent environment over the simulator: per-carrier observations, actions,
//! rewards and episode ends, for one world ([`EnvWorld`]) and for a batch of worlds
//! stepped in parallel ([`VecWorlds`], in `vec_worlds`). Both the PettingZoo ParallelEnv and the
//! vector env use these, so they agree by construction.
//!
//! Sequential turns (the paper's turn order, one carrier at a time) are in `turns`.
//!
//! Tick order: `reset` = setup plus the next tick's urgency, field and environment
//! updates; `step` = moves (from the actions), service, statistics, ticks += 1, then
//! the next tick's urgency, field and environment updates. So each observation shows
//! exactly the world the next moves will see, the same sequence as SPEC section 6.

use crate::config::{Config, ObsScale, RewardConfig, Turns};
use crate::error::{Error, Result};
use crate::sim::{Action, EndReason, Simulation, Summary, TickCredit};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;

mod turns;
mod vec_worlds;
pub use turns::TurnEnd;
pub use vec_worlds::VecWorlds;

/// Cells of the von Neumann sample, in observation order.
pub const CELLS: [&str; 5] = ["here", "north", "east", "south", "west"];
/// Features per cell, in observation order.
pub const CELL_FEATURES: [&str; 4] = ["phi_de", "phi_hz", "blocked", "carriers"];
/// State channels of [`EnvWorld::write_state`].
pub const STATE_CHANNELS: [&str; 6] = ["phi_de", "phi_hz", "blocked", "carriers", "demand_remaining", "demand_beacon"];

/// Names of the observation features for `cfg`, in order.
pub fn observation_names(cfg: &Config) -> Vec<String> {
    let mut names: Vec<String> =
        CELLS.iter().flat_map(|c| CELL_FEATURES.iter().map(move |f| format!("{c}.{f}"))).collect();
    names.push("crowded".into());
    if cfg.observation.heading {
        names.push("heading_sin".into());
        names.push("heading_cos".into());
    }
    if cfg.observation.demands_nearby {
        names.push("demands_nearby".into());
    }
    if cfg.observation.battery {
        names.push("battery".into());
    }
    names
}

/// Length of one carrier's observation vector.
pub fn observation_size(cfg: &Config) -> usize {
    21 + 2 * cfg.observation.heading as usize
        + cfg.observation.demands_nearby as usize
        + cfg.observation.battery as usize
}

/// The seed of episode `k` of an env created or reset with `seed` (episode 0 uses
/// `seed` itself; later episodes, from `reset()` without a seed or from auto-reset,
/// use a SplitMix64 hash of (seed, k)).
pub fn episode_seed(seed: u64, k: u64) -> u64 {
    if k == 0 {
        return seed;
    }
    let mut z = seed.wrapping_add(k.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of world `i` of a vector env seeded `seed`: `seed + i` (wrapping).
pub fn world_seed(seed: u64, i: usize) -> u64 {
    seed.wrapping_add(i as u64)
}

/// How one step ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepEnd {
    /// The de_quota was reached.
    pub terminated: bool,
    /// max_ticks was reached.
    pub truncated: bool,
}

/// One world as a multi-agent environment.
#[derive(Debug, Clone)]
pub struct EnvWorld {
    sim: Simulation,
    base_seed: u64,
    episode: u64,
    noise_rng: Pcg64,
    actions: Vec<Action>,
}

impl EnvWorld {
    /// Create the world and reset it with `seed`.
    pub fn new(cfg: Config, seed: u64) -> Result<EnvWorld> {
        let sim = Self::start(cfg, seed)?;
        let c = sim.carriers().len();
        Ok(EnvWorld { sim, base_seed: seed, episode: 0, noise_rng: noise_rng(seed), actions: vec![Action::Stay; c] })
    }

    fn start(cfg: Config, seed: u64) -> Result<Simulation> {
        let mut sim = Simulation::new(cfg, seed, false)?;
        sim.begin_tick();
        if sim.config().env.turns == Turns::Sequential {
            sim.begin_turns();
        }
        Ok(sim)
    }

    /// Start a new episode: with `Some(seed)` that seed (and the episode counter
    /// restarts), with `None` the next seed of the current chain ([`episode_seed`]).
    pub fn reset(&mut self, seed: Option<u64>) -> Result<()> {
        let s = match seed {
            Some(s) => {
                self.base_seed = s;
                self.episode = 0;
                s
            }
            None => {
                self.episode += 1;
                episode_seed(self.base_seed, self.episode)
            }
        };
        self.sim = Self::start(self.sim.config().clone(), s)?;
        self.noise_rng = noise_rng(s);
        Ok(())
    }

    pub fn num_carriers(&self) -> usize {
        self.actions.len()
    }
    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }
    pub fn config(&self) -> &Config {
        self.sim.config()
    }
    /// Place a human beacon now (see [`Simulation::set_placed_beacon`]).
    pub fn set_placed_beacon(&mut self, pxcor: i32, pycor: i32, strength: f64) -> Result<()> {
        self.sim.set_placed_beacon(pxcor, pycor, strength)
    }
    /// The seed the current episode started from.
    pub fn episode_seed(&self) -> u64 {
        episode_seed(self.base_seed, self.episode)
    }

    /// Carry out one tick with `actions` (one per carrier, values 0..7), write each
    /// carrier's reward into `rewards`, and say whether the episode ended. After an
    /// end the world is left as it ended (call [`EnvWorld::reset`]).
    pub fn step(&mut self, actions: &[i64], rewards: &mut [f32]) -> Result<StepEnd> {
        let c = self.actions.len();
        if actions.len() != c {
            return Err(Error::Input(format!("expected {c} actions (one per carrier), got {}", actions.len())));
        }
        self.check_whole_tick(rewards)?;
        for (i, (&a, slot)) in actions.iter().zip(self.actions.iter_mut()).enumerate() {
            *slot = Action::from_index(a)
                .ok_or_else(|| Error::Input(format!("carrier {i}: action {a} is not {}", Action::EXPECTED)))?;
        }
        self.sim.move_with_actions(&self.actions)?;
        Ok(self.finish_step(rewards))
    }

    /// One tick in which carrier `carrier` takes `action` and every other carrier is the
    /// built-in greedy controller, at its turn in the tick's random order (the single-agent
    /// view among greedy teammates). Rewards and the end as in [`EnvWorld::step`].
    pub fn step_among_greedy(&mut self, carrier: usize, action: i64, rewards: &mut [f32]) -> Result<StepEnd> {
        self.check_whole_tick(rewards)?;
        let a = Action::from_index(action)
            .ok_or_else(|| Error::Input(format!("carrier {carrier}: action {action} is not {}", Action::EXPECTED)))?;
        self.sim.move_greedy_except(carrier, a)?;
        Ok(self.finish_step(rewards))
    }

    /// What a whole-tick step needs: one reward slot per carrier, an episode still
    /// running, and the simultaneous mode (a sequential world takes turns).
    fn check_whole_tick(&self, rewards: &[f32]) -> Result<()> {
        let c = self.actions.len();
        if rewards.len() != c {
            return Err(Error::Input(format!("expected {c} reward slots (one per carrier), got {}", rewards.len())));
        }
        if self.sim.ended().is_some() {
            return Err(Error::Input("step() after the episode ended; call reset() first".into()));
        }
        if self.sim.config().env.turns == Turns::Sequential {
            return Err(Error::Input(
                "this world takes turns (env.turns = \"sequential\"): one carrier's action at a time, with turn()"
                    .into(),
            ));
        }
        Ok(())
    }

    /// After the moves: service, statistics, rewards, and the next tick's updates (or the end).
    fn finish_step(&mut self, rewards: &mut [f32]) -> StepEnd {
        self.sim.finish_tick();
        self.write_rewards(rewards);
        match self.sim.ended() {
            Some(EndReason::Quota) => StepEnd { terminated: true, truncated: false },
            Some(EndReason::MaxTicks) => StepEnd { terminated: false, truncated: true },
            None => {
                self.sim.begin_tick();
                StepEnd::default()
            }
        }
    }

    fn write_rewards(&self, rewards: &mut [f32]) {
        rewards_from_credit(&self.sim.config().reward, self.sim.credit(), rewards);
    }

    /// Write every carrier's observation, row-major (carriers x observation_size).
    pub fn write_observations(&mut self, out: &mut [f32]) -> Result<()> {
        let d = observation_size(self.sim.config());
        let c = self.actions.len();
        if out.len() != c * d {
            return Err(Error::Input(format!("observation buffer holds {} values, expected {c} x {d}", out.len())));
        }
        let scales = ObservationScales::of(self.sim.config());
        if scales.noise.is_none() && scales.sensor.is_none() && c >= PARALLEL_OBS_CARRIERS {
            // No sensor draws: the rows are independent, so a large swarm writes them on
            // all threads (the same values as one at a time).
            use rayon::prelude::*;
            let sim = &self.sim;
            out.par_chunks_exact_mut(d).enumerate().for_each(|(i, row)| {
                let mut unused = noise_rng(0);
                write_row(sim, i, row, &scales, &mut unused);
            });
        } else {
            for (i, row) in out.chunks_exact_mut(d).enumerate() {
                write_row(&self.sim, i, row, &scales, &mut self.noise_rng);
            }
        }
        Ok(())
    }

    /// The global state for centralised critics: [`STATE_CHANNELS`] x height x width.
    pub fn write_state(&self, out: &mut [f32]) -> Result<()> {
        let sim = &self.sim;
        let n = sim.torus().num_patches();
        if out.len() != STATE_CHANNELS.len() * n {
            return Err(Error::Input(format!(
                "state buffer holds {} values, expected {}",
                out.len(),
                STATE_CHANNELS.len() * n
            )));
        }
        out.fill(0.0);
        let (de, rest) = out.split_at_mut(n);
        let (hz, rest) = rest.split_at_mut(n);
        let (bl, rest) = rest.split_at_mut(n);
        let (cc, rest) = rest.split_at_mut(n);
        let (rem, beacon) = rest.split_at_mut(n);
        for p in 0..n {
            de[p] = sim.phi_de()[p] as f32;
            hz[p] = sim.phi_hz()[p] as f32;
            bl[p] = sim.obstructed()[p] as u8 as f32;
            cc[p] = sim.patch_count(p) as f32;
        }
        for d in sim.demands() {
            rem[d.patch as usize] = (d.remaining / d.required_time as f64) as f32;
            beacon[d.patch as usize] = d.beacon as u8 as f32;
        }
        Ok(())
    }

    /// The episode's metrics so far (SPEC 10).
    pub fn summary(&self) -> Summary {
        self.sim.summary()
    }
}

/// The reward of each carrier for one tick (see the `[reward]` config table): work done,
/// its share of completions, minus its share of the misses (split over all carriers)
/// and an energy cost per unit move; with `team`, every carrier gets the sum over carriers.
pub fn rewards_from_credit(w: &RewardConfig, credit: &TickCredit, rewards: &mut [f32]) {
    let c = rewards.len() as f64;
    let miss_share = w.miss * credit.missed as f64 / c;
    let mut total = 0.0;
    for (i, r) in rewards.iter_mut().enumerate() {
        let v = w.work * credit.work[i] + w.completion * credit.completions[i]
            - miss_share
            - w.energy * credit.moves[i] as f64;
        total += v;
        *r = v as f32;
    }
    if w.team {
        rewards.fill(total as f32);
    }
}

/// The observation's scale factors and sensor noise for a config (see `[observation]`).
struct ObservationScales {
    de: f64,
    hz: f64,
    count: f64,
    noise: Option<Normal<f64>>,
    /// `[sensing]`: the same rule as the built-in controller's, applied first.
    sensor: Option<crate::sensing::Sensor>,
}

impl ObservationScales {
    fn of(cfg: &Config) -> ObservationScales {
        let (de, hz, count) = match cfg.observation.scale {
            ObsScale::Raw => (1.0, 1.0, 1.0),
            ObsScale::Normalized => (
                1.0 / (cfg.s0 + cfg.alpha * cfg.u_max + cfg.beacon_bonus).max(1e-9),
                1.0 / cfg.hz_source.max(1e-9),
                0.25,
            ),
        };
        let noise = (cfg.observation.field_noise > 0.0)
            .then(|| Normal::new(0.0, cfg.observation.field_noise).expect("sd >= 0"));
        ObservationScales { de, hz, count, noise, sensor: crate::sensing::Sensor::of(cfg) }
    }
}

/// Write carrier `i`'s observation into `row` (observation_size values): the von
/// Neumann sample of its patch and neighbours, crowded, and the optional features.
/// A failed carrier (`[failures]`) senses nothing: its row is all zeros.
fn write_row(sim: &Simulation, i: usize, row: &mut [f32], scales: &ObservationScales, rng: &mut Pcg64) {
    let cfg = sim.config();
    if sim.carrier_failed(i) {
        row.fill(0.0);
        return;
    }
    let (phi_de, phi_hz, blocked) = (sim.phi_de(), sim.phi_hz(), sim.obstructed());
    let torus = sim.torus();
    let here = sim.carrier_patch(i);
    let nb = torus.neighbours4[here];
    let cells = [here, nb[0] as usize, nb[1] as usize, nb[2] as usize, nb[3] as usize];
    for (k, &p) in cells.iter().enumerate() {
        let (mut de, mut hz) = (phi_de[p], phi_hz[p]);
        if let Some(s) = &scales.sensor {
            (de, hz) = s.sense(de, hz, rng);
        }
        if let Some(n) = &scales.noise {
            de = (de + n.sample(rng)).max(0.0);
            hz = (hz + n.sample(rng)).max(0.0);
        }
        let others = sim.patch_count(p) - (k == 0) as u32;
        row[4 * k] = (de * scales.de) as f32;
        row[4 * k + 1] = (hz * scales.hz) as f32;
        row[4 * k + 2] = blocked[p] as u8 as f32;
        row[4 * k + 3] = (others as f64 * scales.count) as f32;
    }
    row[20] = sim.crowded(i) as u8 as f32;
    let mut j = 21;
    if cfg.observation.heading {
        let c = &sim.carriers()[i];
        row[j] = c.hx as f32;
        row[j + 1] = c.hy as f32;
        j += 2;
    }
    if cfg.observation.demands_nearby {
        let c = &sim.carriers()[i];
        row[j] = sim.demands_within(c.x, c.y) as f32;
        j += 1;
    }
    if cfg.observation.battery {
        row[j] = sim.carrier_charge(i) as f32;
    }
}

/// Swarms at least this large write their observations on all threads (without sensor noise).
const PARALLEL_OBS_CARRIERS: usize = 2048;

fn noise_rng(seed: u64) -> Pcg64 {
    // A stream of its own, so sensor noise never changes the dynamics.
    crate::rng::stream(seed, crate::rng::Stream::SensorNoise)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_large_swarm_writes_its_observations_in_parallel_with_the_same_values() {
        let cfg: toml::Table =
            "world_width = 101\nworld_height = 101\nnum_carriers = 2500\nhazard = 0.1".parse().unwrap();
        let mut w = EnvWorld::new(Config::from_table(cfg).unwrap(), 3).unwrap();
        let (c, d) = (w.num_carriers(), observation_size(w.config()));
        assert!(c >= PARALLEL_OBS_CARRIERS);
        let mut rewards = vec![0.0; c];
        for _ in 0..20 {
            w.step(&vec![1; c], &mut rewards).unwrap();
        }
        let mut parallel = vec![0.0f32; c * d];
        w.write_observations(&mut parallel).unwrap();
        let scales = ObservationScales::of(w.config());
        let mut one_by_one = vec![0.0f32; c * d];
        for (i, row) in one_by_one.chunks_exact_mut(d).enumerate() {
            write_row(&w.sim, i, row, &scales, &mut noise_rng(0));
        }
        assert_eq!(parallel, one_by_one);
        assert!(parallel.iter().any(|&v| v > 0.0));
    }

    #[test]
    fn rewards_are_the_weighted_credit_by_hand() {
        let w = RewardConfig { work: 0.1, completion: 10.0, miss: 20.0, energy: 0.01, team: false };
        // Carrier 0 did 2 units of work and finished half a demand; carrier 1 moved once;
        // carrier 2 idled. One demand was missed: 20 / 4 carriers each.
        let credit = TickCredit {
            work: vec![2.0, 0.0, 0.0, 0.0],
            completions: vec![0.5, 0.0, 0.0, 0.0],
            moves: vec![0, 1, 0, 1],
            missed: 1,
            served: 1,
        };
        let mut r = [0.0f32; 4];
        rewards_from_credit(&w, &credit, &mut r);
        assert_eq!(r, [(0.2 + 5.0 - 5.0) as f32, (-5.0 - 0.01) as f32, -5.0, (-5.0 - 0.01) as f32]);
        let mut t = [0.0f32; 4];
        rewards_from_credit(&RewardConfig { team: true, ..w }, &credit, &mut t);
        assert_eq!(t, [(0.2 + 5.0 - 20.0 - 0.02) as f32; 4]);
    }
}
