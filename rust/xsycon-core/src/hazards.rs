//! The dynamic hazard layer (SPEC 3.2 and 6.3b): which patches are blocked, the initial
//! blocking at setup and the mean-reverting hazard events.

use crate::config::Config;
use crate::map::Map;
use crate::rng::SimRng;
use rand::seq::index;

/// The blocked patches and their count.
#[derive(Debug, Clone)]
pub struct Hazards {
    pub(crate) blocked: Vec<bool>,
    pub(crate) n_blocked: usize,
}

impl Hazards {
    /// Nothing blocked (SPEC 3.1).
    pub fn new(num_patches: usize) -> Hazards {
        Hazards { blocked: vec![false; num_patches], n_blocked: 0 }
    }

    /// SPEC 3.2: block `round(N * clamp(initial_hazard_share * hazard, 0, 1))` distinct
    /// random patches and write hz_source on them.
    /// With a map, N is the number of open (non-wall) patches and hazards take only those.
    pub(crate) fn setup(&mut self, cfg: &Config, phi_hz: &mut [f64], rng: &mut SimRng, map: Option<&Map>) {
        let n = map.map_or(self.blocked.len(), |m| m.open.len());
        let share = (cfg.initial_hazard_share * cfg.hazard).clamp(0.0, 1.0);
        let k = round_half_up(n as f64 * share) as usize;
        for i in index::sample(rng, n, k.min(n)) {
            let i = map.map_or(i, |m| m.open[i] as usize);
            self.blocked[i] = true;
            phi_hz[i] = cfg.hz_source;
        }
        self.n_blocked = k.min(n);
    }

    /// One hazard event (SPEC 6.3b): mean reversion of the blocked fraction toward the
    /// target `hazard`, blocking or unblocking `max(1, round(|gap| share N))` patches.
    /// With a map, N and the patches that may flip are the open ones.
    pub(crate) fn event(&mut self, cfg: &Config, phi_hz: &mut [f64], rng: &mut SimRng, map: Option<&Map>) {
        let n = map.map_or(self.blocked.len(), |m| m.open.len());
        let gap = cfg.hazard - self.n_blocked as f64 / n as f64;
        let flips = (round_half_up(gap.abs() * cfg.hazard_gap_share * n as f64) as usize).max(1);
        let block = gap > 0.0;
        let walls = map.map(|m| m.walls.as_slice());
        let pool: Vec<usize> =
            (0..self.blocked.len()).filter(|&i| self.blocked[i] != block && !walls.is_some_and(|w| w[i])).collect();
        let take = flips.min(pool.len());
        for k in index::sample(rng, pool.len(), take) {
            let i = pool[k];
            self.blocked[i] = block;
            phi_hz[i] = if block { cfg.hz_source } else { 0.0 };
        }
        if block {
            self.n_blocked += take;
        } else {
            self.n_blocked -= take;
        }
    }
}

/// NetLogo's `round`: .5 rounds up.
pub fn round_half_up(x: f64) -> f64 {
    (x + 0.5).floor()
}
