//! What a run's outputs can reach: bounds on phi_de, the sensed fields and the rewards,
//! from the config alone, so a config (or a beacon placed during a run) whose float32
//! observations or rewards could overflow is refused before any tick.

use super::{num, Config, ObsScale};
use crate::error::{Error, Result};

/// Largest value an output written as float32 (observations, rewards) may reach.
const F32_LIMIT: f64 = f32::MAX as f64 / 16.0;

/// Whether an output bounded by `bound` stays within float32's range.
fn fits_f32(bound: f64) -> bool {
    bound.is_finite() && bound <= F32_LIMIT
}

impl Config {
    /// The largest source a demand writes in one tick (SPEC 4.4): s0 + alpha u_max + beacon_bonus.
    pub fn max_demand_source(&self) -> f64 {
        self.s0 + self.alpha * self.u_max + self.beacon_bonus
    }

    /// An upper bound on phi_de over a run: every active demand writes at most
    /// [`Config::max_demand_source`] per tick, diffusion conserves mass and decay removes
    /// a share `decay_de` per tick, so the total mass, and so any patch, stays below
    /// max_active_des * source * min(max_ticks + 1, 1 / decay_de).
    pub fn phi_de_bound(&self) -> f64 {
        self.phi_de_bound_with(self.placed_strength())
    }

    /// The summed strength of the config's placed beacons.
    fn placed_strength(&self) -> f64 {
        self.beacons.iter().flat_map(|b| &b.placed).map(|b| b.strength).sum()
    }

    /// [`Config::phi_de_bound`] with `placed` the summed strength of the placed beacons
    /// (those of the config, or those a person has placed during the run).
    fn phi_de_bound_with(&self, placed: f64) -> f64 {
        (self.max_active_des as f64 * self.max_demand_source() + placed) * self.mass_horizon()
    }

    /// The ticks' worth of sources the field's mass can hold: decay removes a share
    /// `decay_de` a tick, so at most 1 / decay_de, and never more than the run's ticks.
    fn mass_horizon(&self) -> f64 {
        let ticks = self.max_ticks as f64 + 1.0;
        if self.decay_de > 0.0 {
            ticks.min(1.0 / self.decay_de)
        } else {
            ticks
        }
    }

    /// The scales of the sensed phi_de and phi_hz in an observation.
    fn observation_scales(&self) -> (f64, f64) {
        match self.observation.scale {
            ObsScale::Raw => (1.0, 1.0),
            ObsScale::Normalized => (1.0 / self.max_demand_source(), 1.0 / self.hz_source),
        }
    }

    /// The most Gaussian noise can add to a sensed value: 40 sd of the observation's noise
    /// and of `[sensing]`'s, which add up (40 sd is beyond any draw a run will ever make,
    /// P < 1e-300).
    fn noise_bound(&self) -> f64 {
        40.0 * (self.observation.field_noise + self.sensing.as_ref().map_or(0.0, |s| s.noise))
    }

    /// The largest sensed phi_de (scaled, with noise) when the placed beacons sum to `placed`.
    fn sensed_phi_de_bound(&self, placed: f64) -> f64 {
        (self.phi_de_bound_with(placed) + self.noise_bound()) * self.observation_scales().0
    }

    /// Check that beacons placed during a run, summing to `placed`, keep phi_de within what
    /// float32 observations hold (the check [`Config::validate`] makes for the config's own).
    /// The error gives the largest total that fits.
    pub fn check_placed_strength(&self, placed: f64) -> std::result::Result<(), String> {
        let bound = self.sensed_phi_de_bound(placed);
        if fits_f32(bound) {
            return Ok(());
        }
        let fits = F32_LIMIT / self.observation_scales().0 - self.noise_bound();
        let most = (fits / self.mass_horizon() - self.max_active_des as f64 * self.max_demand_source()).max(0.0);
        // Three digits, rounded down, so the total named is one that fits.
        let digits = if most > 0.0 { 10f64.powi(most.log10().floor() as i32 - 2) } else { 1.0 };
        let most = (most / digits).floor() * digits;
        Err(format!(
            "the placed beacons would sum to {}: too large; phi_de could reach {bound:.3e}, beyond what float32 outputs hold (at most {most:.2e} in all)",
            num(placed),
        ))
    }

    /// Observations and rewards are float32: refuse configs whose outputs could leave
    /// its range (they would turn into inf and then NaN in a learner).
    pub(super) fn check_output_bounds(&self) -> Result<()> {
        // `key` names the value and any other it is multiplied by (`reward.work` = 1 with
        // service_rate = 1e308): the one a person changed is the one to name.
        let too_big_as = |key: &str, value: f64, with: &str, what: &str, bound: f64| -> Result<()> {
            if fits_f32(bound) {
                Ok(())
            } else {
                Err(Error::config(format!(
                    "key `{key}` = {}{with}: too large; {what} could reach {bound:.3e}, beyond what float32 outputs hold ({:.1e})",
                    num(value),
                    f32::MAX
                )))
            }
        };
        let too_big = |key: &str, value: f64, what: &str, bound: f64| too_big_as(key, value, "", what, bound);
        let (de_scale, hz_scale) = self.observation_scales();
        let noise = self.noise_bound();
        let sensing_noise = self.sensing.as_ref().map_or(0.0, |s| s.noise);
        let (key, value) = if sensing_noise > self.observation.field_noise {
            ("sensing.noise", sensing_noise)
        } else {
            ("observation.field_noise", self.observation.field_noise)
        };
        too_big(key, value, "sensed fields", noise * de_scale.max(hz_scale))?;
        too_big("hz_source", self.hz_source, "phi_hz", (self.hz_source + noise) * hz_scale)?;
        // The placed beacons are named when they alone take phi_de past the bound.
        let placed = self.placed_strength();
        if placed > 0.0 && self.check_placed_strength(0.0).is_ok() {
            self.check_placed_strength(placed).map_err(|m| Error::config(format!("key `beacons.placed`: {m}")))?;
        }
        // phi_de's bound grows with a demand's source, s0 + alpha u_max + beacon_bonus: the
        // largest of its terms is the key named.
        let alpha_with = format!(" (times u_max = {})", num(self.u_max));
        let terms = [
            ("s0", self.s0, String::new(), self.s0),
            ("alpha", self.alpha, alpha_with, self.alpha * self.u_max),
            ("beacon_bonus", self.beacon_bonus, String::new(), self.beacon_bonus),
        ];
        let (key, value, with, _) = terms.iter().fold(&terms[0], |a, b| if b.3 > a.3 { b } else { a });
        too_big_as(key, *value, with, "phi_de", self.sensed_phi_de_bound(placed))?;
        // A carrier's reward in one tick: work on every active demand, a share of each
        // completion and miss, one move; with `team`, summed over carriers.
        let demands = self.max_active_des as f64;
        let carriers = if self.reward.team { self.num_carriers as f64 } else { 1.0 };
        let r = &self.reward;
        let rate_with = format!(" with service_rate = {}", num(self.service_rate));
        for (key, weight, with, per_tick) in [
            ("reward.work", r.work, rate_with.as_str(), self.service_rate * demands),
            ("reward.completion", r.completion, "", demands),
            ("reward.miss", r.miss, "", demands),
            ("reward.energy", r.energy, "", 1.0),
        ] {
            too_big_as(key, weight, with, "rewards", weight.abs() * per_tick * carriers * 4.0)?;
        }
        Ok(())
    }
}
