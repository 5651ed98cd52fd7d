//! The scenario rules that act on the carriers themselves (docs/scenarios.md):
//! `[failures]` (failed and slow carriers) and `[battery]` (charge, the way home,
//! stations). With neither table the paper's turn never reaches this module.

use super::{Fleet, TurnContext};
use crate::rng::{stream, SimRng, Stream};
use crate::scenario::{BatteryConfig, FailuresConfig};
use rand::RngExt;

/// The state of the `[failures]` rule (docs/scenarios.md "failures").
#[derive(Debug, Clone)]
pub struct Failures {
    pub failed: Vec<bool>,
    /// Carrier i moves only on ticks t with `(t + i) % period[i] == 0`.
    pub period: Vec<u32>,
    p_fail: f64,
    p_repair: f64,
    rng: SimRng,
    /// Carrier-ticks spent failed.
    pub ticks_lost: u64,
}

/// The state of the `[battery]` rule (docs/scenarios.md "battery").
#[derive(Debug, Clone)]
pub struct Battery {
    pub charge: Vec<f64>,
    pub returning: Vec<bool>,
    /// The station patches.
    pub stations: Vec<u32>,
    /// Steps from each patch to the nearest station around walls and blocked patches
    /// (u32::MAX: unreachable), recomputed whenever the hazard layer changes.
    pub home: Vec<u32>,
    cfg: BatteryConfig,
    /// Charge spent on moves and service.
    pub used: f64,
    /// Times a carrier charged back to full.
    pub recharges: u64,
    /// Carrier-ticks spent with an empty battery.
    pub stranded_ticks: u64,
}

impl Failures {
    /// The rule's state for `c` carriers in run `seed`: none failed, the speed classes'
    /// periods given to the carriers in order.
    pub(super) fn new(f: &FailuresConfig, c: usize, seed: u64) -> Failures {
        let mut period = vec![1u32; c];
        let mut k = 0usize;
        for class in &f.speed_classes {
            let count = crate::hazards::round_half_up(class.share * c as f64) as usize;
            for p in period.iter_mut().skip(k).take(count) {
                *p = class.period;
            }
            k = (k + count).min(c);
        }
        Failures {
            failed: vec![false; c],
            period,
            p_fail: f.p_fail,
            p_repair: f.p_repair,
            rng: stream(seed, Stream::Failures),
            ticks_lost: 0,
        }
    }
}

impl Battery {
    /// The rule's state for `c` carriers, full, on a world of `num_patches` patches (the
    /// way home is computed with the obstructed layer, [`Fleet::set_obstructed`]).
    pub(super) fn new(b: &BatteryConfig, c: usize, num_patches: usize, stations: Vec<u32>) -> Battery {
        Battery {
            charge: vec![b.capacity; c],
            returning: vec![false; c],
            stations,
            home: vec![u32::MAX; num_patches],
            cfg: b.clone(),
            used: 0.0,
            recharges: 0,
            stranded_ticks: 0,
        }
    }

    /// Carrier `i` moved: it spends move_cost (as far as its charge goes).
    #[inline]
    pub(super) fn spend_move(&mut self, i: usize) {
        let spent = self.cfg.move_cost.min(self.charge[i]);
        self.charge[i] -= spent;
        self.used += spent;
    }
}

impl Fleet {
    /// [`Fleet::begin_turn`] with `[failures]` or `[battery]` on.
    #[inline(never)]
    pub(super) fn begin_scenario_turn(&mut self, i: usize, cx: &mut TurnContext<'_>) -> bool {
        if let Some(f) = &self.failures {
            if f.failed[i] {
                return false;
            }
        }
        cx.coverage.bump(self.carriers[i].patch as usize);
        if let Some(f) = &self.failures {
            let period = f.period[i];
            if period > 1 && !(cx.ticks as usize + i).is_multiple_of(period as usize) {
                return false;
            }
        }
        if self.battery.is_some() {
            return self.battery_turn(i, cx);
        }
        true
    }

    /// The battery rule at carrier `i`'s turn; true when the carrier decides as usual.
    fn battery_turn(&mut self, i: usize, cx: &mut TurnContext<'_>) -> bool {
        let here = self.carriers[i].patch as usize;
        let b = self.battery.as_mut().expect("battery_turn with [battery]");
        let cap = b.cfg.capacity;
        if b.charge[i] <= 0.0 {
            b.stranded_ticks += 1;
            return false;
        }
        if b.home[here] == u32::MAX {
            return true; // no station reachable: nothing to return to
        }
        if !b.returning[i] && b.charge[i] < b.cfg.return_below * cap {
            b.returning[i] = true;
        }
        if !b.returning[i] {
            return true;
        }
        if b.home[here] == 0 {
            b.charge[i] = (b.charge[i] + b.cfg.charge_rate).min(cap);
            if b.charge[i] >= cap {
                b.returning[i] = false;
                b.recharges += 1;
            }
            return false;
        }
        // One step down the distance table, to the free neighbour nearest a station
        // (ties: the first in N, E, S, W order); stay if every such neighbour is blocked.
        let mut best = (b.home[here], None);
        for q in cx.torus.neighbours4[here] {
            let q = q as usize;
            if !self.patches[q].is_obstructed() && b.home[q] < best.0 {
                best = (b.home[q], Some(q));
            }
        }
        if let Some(q) = best.1 {
            self.move_toward(i, q, cx);
        }
        false
    }

    /// Whether carrier `i` can work on a demand: not failed and not out of charge.
    #[inline]
    pub(crate) fn can_serve(&self, i: usize) -> bool {
        !self.failures.as_ref().is_some_and(|f| f.failed[i])
            && !self.battery.as_ref().is_some_and(|b| b.charge[i] <= 0.0)
    }

    /// `[battery]`: each carrier that worked this tick spends service_cost.
    pub(crate) fn drain_service(&mut self, work: &[f64]) {
        if let Some(b) = &mut self.battery {
            for (i, &w) in work.iter().enumerate() {
                if w > 0.0 {
                    let spent = b.cfg.service_cost.min(b.charge[i]);
                    b.charge[i] -= spent;
                    b.used += spent;
                }
            }
        }
    }

    /// `[failures]` (phase 3c): in carrier order, a failed carrier is repaired with chance
    /// p_repair, a working one fails with chance p_fail (one draw each); then every failed
    /// carrier adds one lost carrier-tick.
    pub(crate) fn update_failures(&mut self) {
        if let Some(f) = &mut self.failures {
            for k in 0..f.failed.len() {
                let u = f.rng.random::<f64>();
                f.failed[k] = if f.failed[k] { u >= f.p_repair } else { u < f.p_fail };
            }
            f.ticks_lost += f.failed.iter().filter(|&&x| x).count() as u64;
        }
    }

    /// Whether carrier `i` is failed now.
    pub fn is_failed(&self, i: usize) -> bool {
        self.failures.as_ref().is_some_and(|f| f.failed[i])
    }

    /// Carrier `i`'s charge as a share of capacity (1 without `[battery]`).
    pub fn charge_share(&self, i: usize) -> f64 {
        self.battery.as_ref().map_or(1.0, |b| b.charge[i] / b.cfg.capacity)
    }
}
