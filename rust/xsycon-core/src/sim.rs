//! The X-SYCON reference model (SPEC sections 3 to 10), tick by tick.
//!
//! A [`Simulation`] is one seeded run, made of components that own their state:
//! [`Fields`] (phi_de, phi_hz), [`Hazards`] (the blocked layer), [`Fleet`] (carriers and
//! their spatial index), [`Demands`] and [`Metrics`]; the tick is the explicit list of
//! phases of SPEC 6, in [`Simulation::step`]. The environment drives the same tick in
//! three parts ([`Simulation::begin_tick`], [`Simulation::move_with_actions`],
//! [`Simulation::finish_tick`]) so that every carrier can decide from one snapshot.

use crate::config::{Config, RunEnd};
use crate::demands::Demands;
use crate::error::{Error, Result};
use crate::fields::{Fields, LookAhead};
use crate::fleet::{Fleet, TurnContext};
use crate::hazards::Hazards;
use crate::map::Map;
use crate::metrics::Metrics;
use crate::torus::Torus;
use rand::RngExt;

pub use crate::demands::Demand;
pub use crate::fleet::{Action, Carrier};
pub use crate::hazards::round_half_up;
pub use crate::metrics::{DemandRecord, EndReason, Summary, TickCredit, COVERAGE_BINS};
pub use crate::rng::SimRng;

/// One seeded run of the model.
#[derive(Debug, Clone)]
pub struct Simulation {
    cfg: Config,
    torus: std::sync::Arc<Torus>,
    /// The dynamics stream: every draw of SPEC 3-8, in the reference model's order.
    rng: SimRng,
    ticks: u32,
    fields: Fields,
    hazards: Hazards,
    fleet: Fleet,
    demands: Demands,
    metrics: Metrics,
    /// Walls and edges (`[map]`), if any.
    map: Option<Map>,
    /// Turns taken in this tick's phase 4 when it runs one carrier at a time.
    turn: usize,
    ended: Option<EndReason>,
}

impl Simulation {
    /// Set up a run (SPEC 3): hazards, initial demands, carriers, then the setup's
    /// urgency and field update. `record_events` keeps the per-demand log.
    pub fn new(cfg: Config, seed: u64, record_events: bool) -> Result<Simulation> {
        cfg.validate()?;
        crate::memory::check_fits(crate::memory::world_bytes(&cfg) as u128, "one world of this config")?;
        let torus = Torus::shared(cfg.world_width as usize, cfg.world_height as usize);
        let n = torus.num_patches();
        let map = Map::of(&cfg, &torus)?;
        let mut stations: Vec<u32> =
            cfg.battery.iter().flat_map(|b| &b.stations).map(|s| torus.index(s[0], s[1]) as u32).collect();
        if cfg.battery.is_some() {
            stations.extend(map.iter().flat_map(|m| m.stations.iter().copied()));
        }
        let mut sim = Simulation {
            rng: crate::rng::dynamics(seed),
            ticks: 0,
            fields: Fields::new(n),
            hazards: Hazards::new(n),
            fleet: Fleet::new(&cfg, n, seed, stations),
            demands: Demands::new(&cfg, &torus, seed),
            metrics: Metrics::new(&torus, cfg.num_carriers as usize, record_events),
            map,
            turn: 0,
            ended: None,
            torus,
            cfg,
        };
        sim.setup()?;
        if crate::scale::is_large(n) {
            sim.advise_huge_pages();
        }
        Ok(sim)
    }

    /// Back a large world's arrays with huge pages (src/pages.rs): the carriers' turns
    /// read them at random places.
    fn advise_huge_pages(&self) {
        use crate::pages::advise_huge;
        self.fields.advise_huge_pages();
        self.fleet.advise_huge_pages();
        advise_huge(&self.hazards.blocked);
        advise_huge(&self.demands.has_demand);
        advise_huge(&self.metrics.coverage.bin_of_patch);
        advise_huge(&self.torus.neighbours4);
        advise_huge(&self.torus.block9);
        if let Some(m) = &self.map {
            advise_huge(&m.obstructed);
            advise_huge(&m.walls);
        }
    }

    /// SPEC 3.2-3.5.
    fn setup(&mut self) -> Result<()> {
        self.hazards.setup(&self.cfg, &mut self.fields.hz, &mut self.rng, self.map.as_ref());
        if let Some(m) = &mut self.map {
            m.refresh(&self.hazards.blocked);
        }
        for _ in 0..self.cfg.initial_des.min(self.cfg.max_active_des) {
            self.create_demand();
        }
        let obstructed = self.map.as_ref().map_or(&self.hazards.blocked, |m| &m.obstructed);
        self.fleet.place(&self.cfg, &self.torus, obstructed, &mut self.rng)?;
        self.fleet.set_obstructed(&self.torus, obstructed);
        self.update_urgency();
        self.update_fields(false);
        Ok(())
    }

    // ---- the phases of a tick (SPEC 6) ------------------------------------------------

    /// SPEC 5.2.
    fn update_urgency(&mut self) {
        self.demands.update_urgency(&self.cfg);
    }

    /// SPEC 4: decay and reseed, the sources (demands and placed beacons), transport.
    /// `use_look_ahead`: from what the last tick's moves computed ahead, if anything
    /// ([`Simulation::move_greedy_looking_ahead`]).
    fn update_fields(&mut self, use_look_ahead: bool) {
        let source_patches = if use_look_ahead { self.demands.source_patches() } else { Vec::new() };
        let (cfg, ticks, demands) = (&self.cfg, self.ticks, &mut self.demands);
        let sources = |de: &mut [f64]| demands.write_sources(cfg, ticks, de);
        let (map, blocked) = (self.map.as_ref(), &self.hazards.blocked);
        self.fields.update(cfg, &self.torus, ticks, map, blocked, &source_patches, sources, use_look_ahead);
    }

    /// SPEC 6.3: an arrival (if fewer than max_active_des are active), then a hazard
    /// event; then (3c, `[failures]`) failures and repairs.
    fn update_environment(&mut self) {
        if (self.demands.active.len() as u32) < self.cfg.max_active_des && self.rng.random::<f64>() < self.cfg.p_new_de
        {
            self.create_demand();
        }
        if self.rng.random::<f64>() < self.cfg.p_hazard_change {
            self.hazards.event(&self.cfg, &mut self.fields.hz, &mut self.rng, self.map.as_ref());
            self.fields.hz_changed();
            if let Some(m) = &mut self.map {
                m.refresh(&self.hazards.blocked);
            }
            let obstructed = self.map.as_ref().map_or(&self.hazards.blocked, |m| &m.obstructed);
            self.fleet.set_obstructed(&self.torus, obstructed);
        }
        self.fleet.update_failures();
    }

    /// SPEC 5.1.
    fn create_demand(&mut self) {
        let (cfg, torus) = (&self.cfg, &self.torus);
        let obstructed = self.map.as_ref().map_or(&self.hazards.blocked, |m| &m.obstructed);
        self.demands.create(cfg, torus, obstructed, self.ticks, &mut self.rng, &mut self.metrics);
    }

    /// What a carrier's turn needs besides the fleet, borrowed from the other components.
    fn turn_context(&mut self) -> (&mut Fleet, TurnContext<'_>) {
        let (fleet, cx, _) = self.turn_parts();
        (fleet, cx)
    }

    /// [`Simulation::turn_context`], and the work of computing the next tick's fields
    /// while the turns read them (fields/ahead.rs).
    fn turn_parts(&mut self) -> (&mut Fleet, TurnContext<'_>, LookAhead<'_>) {
        let (map, hazards) = (self.map.as_ref(), &self.hazards.blocked);
        let (phi_de, phi_hz, utility, look_ahead) =
            self.fields.look_ahead(&self.cfg, &self.torus, map, hazards, self.ticks);
        let cx = TurnContext {
            torus: &self.torus,
            ticks: self.ticks,
            cfg: &self.cfg,
            rng: &mut self.rng,
            phi_de,
            phi_hz,
            utility,
            coverage: &mut self.metrics.coverage,
            moves: &mut self.metrics.credit.moves,
        };
        (&mut self.fleet, cx, look_ahead)
    }

    /// SPEC 8.
    fn service(&mut self) {
        let (cfg, torus) = (&self.cfg, &self.torus);
        self.demands.service(cfg, torus, self.ticks, &mut self.rng, &self.fleet, &mut self.metrics);
        self.fleet.drain_service(&self.metrics.credit.work);
    }

    /// SPEC 9: the tick's mean and sample variance of phi_de.
    fn sample_statistics(&mut self) {
        self.metrics.sample_field(self.fields.de_sums, self.fields.de.len());
    }

    /// Phases 1-3 of a tick: urgency, field and environment updates. After this the
    /// world is what this tick's moves will see.
    pub fn begin_tick(&mut self) {
        self.begin_tick_with(false);
    }

    /// [`Simulation::begin_tick`], with the field update from what the last tick's moves
    /// computed ahead if `use_look_ahead` ([`Simulation::step`] in a large world).
    fn begin_tick_with(&mut self, use_look_ahead: bool) {
        self.update_urgency();
        self.update_fields(use_look_ahead);
        self.update_environment();
    }

    /// Phase 4 with the built-in greedy controller: carriers decide and move one at a
    /// time in a fresh random order, each seeing the moves already made.
    pub fn move_greedy(&mut self) {
        self.metrics.clear_credit();
        if crate::scale::is_large(self.torus.num_patches()) {
            let (fleet, mut cx) = self.turn_context();
            fleet.large_world_turns(&mut cx, || {});
        } else {
            self.fleet.shuffle_order(&mut self.rng);
            let (fleet, mut cx) = self.turn_context();
            fleet.greedy_turns(&mut cx, false);
        }
    }

    /// [`Simulation::move_greedy`] in a large world, while a second thread computes what of
    /// the next tick's field update does not depend on the moves (fields/ahead.rs): the
    /// moves only read the fields, and nothing else writes them before that update.
    /// The second thread first plans the turns (fleet/plan.rs), then looks ahead.
    fn move_greedy_looking_ahead(&mut self) {
        self.metrics.clear_credit();
        let next_tick = self.ticks + 1;
        let (fleet, mut cx, look_ahead) = self.turn_parts();
        fleet.large_world_turns(&mut cx, || look_ahead.run(next_tick));
    }

    /// Phase 4 with given actions (one per carrier, decided beforehand), carried out one
    /// carrier at a time in a fresh random order.
    pub fn move_with_actions(&mut self, actions: &[Action]) -> Result<()> {
        if actions.len() != self.fleet.carriers.len() {
            return Err(Error::Input(format!(
                "expected {} actions (one per carrier), got {}",
                self.fleet.carriers.len(),
                actions.len()
            )));
        }
        self.metrics.clear_credit();
        self.fleet.shuffle_order(&mut self.rng);
        let (fleet, mut cx) = self.turn_context();
        for k in 0..fleet.order.len() {
            let i = fleet.order[k] as usize;
            fleet.action_turn(i, actions[i], &mut cx);
        }
        Ok(())
    }

    /// Phase 4 with the built-in greedy controller for every carrier but `carrier`, which
    /// carries out `action` at its turn: one learner among the published controller.
    pub fn move_greedy_except(&mut self, carrier: usize, action: Action) -> Result<()> {
        if carrier >= self.fleet.carriers.len() {
            return Err(Error::Input(format!("carrier {carrier}: there are {} carriers", self.fleet.carriers.len())));
        }
        self.metrics.clear_credit();
        self.fleet.shuffle_order(&mut self.rng);
        let (fleet, mut cx) = self.turn_context();
        for k in 0..fleet.order.len() {
            let i = fleet.order[k] as usize;
            if i == carrier {
                fleet.action_turn(i, action, &mut cx);
            } else {
                fleet.greedy_turn(i, &mut cx);
            }
        }
        Ok(())
    }

    /// Phase 4 one carrier at a time, for a policy that decides at each carrier's turn
    /// (the sequential mode): start the tick's turns in a fresh random order. Then
    /// [`Simulation::next_carrier`] says whose turn it is and [`Simulation::take_turn`]
    /// carries out its action; the world each carrier sees includes the moves before it.
    /// The random draws are those of [`Simulation::move_with_actions`], in the same order.
    pub fn begin_turns(&mut self) {
        self.metrics.clear_credit();
        self.fleet.shuffle_order(&mut self.rng);
        self.turn = 0;
    }

    /// The carrier whose turn it is, or None once every carrier moved this tick.
    pub fn next_carrier(&self) -> Option<usize> {
        self.fleet.order.get(self.turn).map(|&i| i as usize)
    }

    /// Carry out `action` for the carrier whose turn it is (see [`Simulation::begin_turns`]).
    pub fn take_turn(&mut self, action: Action) -> Result<()> {
        let i = self
            .next_carrier()
            .ok_or_else(|| Error::Input("every carrier has moved this tick; finish the tick first".into()))?;
        let (fleet, mut cx) = self.turn_context();
        fleet.action_turn(i, action, &mut cx);
        self.turn += 1;
        Ok(())
    }

    /// Phases 5-7: service, statistics, ticks += 1, and the end-of-run check (SPEC 10).
    pub fn finish_tick(&mut self) {
        self.service();
        self.sample_statistics();
        self.ticks += 1;
        let m = &self.metrics;
        let quota = self.cfg.de_quota > 0 && m.served + m.missed >= self.cfg.de_quota;
        if quota || self.ticks >= self.cfg.max_ticks {
            self.ended = Some(if quota { EndReason::Quota } else { EndReason::MaxTicks });
            if self.cfg.run_end == RunEnd::MarkMissed {
                for k in 0..self.demands.active.len() {
                    self.demands.end(k, self.ticks, true, &mut self.metrics);
                }
                self.demands.active.clear();
            }
        }
    }

    /// One `go` with the built-in greedy controller (SPEC 6). Does nothing once the run ended.
    pub fn step(&mut self) {
        if self.ended.is_some() {
            return;
        }
        let large = crate::scale::is_large(self.torus.num_patches());
        self.begin_tick_with(large);
        if large {
            self.move_greedy_looking_ahead();
        } else {
            self.move_greedy();
        }
        self.finish_tick();
    }

    /// Run to the end and return the summary.
    pub fn run(&mut self) -> Summary {
        while self.ended.is_none() {
            self.step();
        }
        self.summary()
    }

    /// The metrics as of now (SPEC 10).
    pub fn summary(&self) -> Summary {
        let energy = match &self.fleet.battery {
            Some(b) => b.used,
            None => self.fleet.carriers.iter().map(|c| c.energy).sum::<u64>() as f64,
        };
        self.metrics.summary(self.ticks, energy)
    }

    /// The counters of the scenario rules in use, by name (docs/scenarios.md), in a
    /// fixed order; empty for SPEC's model.
    pub fn scenario_metrics(&self) -> Vec<(&'static str, f64)> {
        let mut out = Vec::new();
        if let Some(f) = &self.fleet.failures {
            out.push(("carrier_ticks_lost", f.ticks_lost as f64));
            out.push(("failed_now", f.failed.iter().filter(|&&x| x).count() as f64));
        }
        if let Some(b) = &self.fleet.battery {
            out.push(("charge_used", b.used));
            out.push(("recharges", b.recharges as f64));
            out.push(("stranded_ticks", b.stranded_ticks as f64));
            out.push(("mean_charge", b.charge.iter().sum::<f64>() / b.charge.len().max(1) as f64));
        }
        out
    }

    // ---- read access -------------------------------------------------------------------

    pub fn config(&self) -> &Config {
        &self.cfg
    }
    pub fn torus(&self) -> &Torus {
        &self.torus
    }
    pub fn ticks(&self) -> u32 {
        self.ticks
    }
    pub fn ended(&self) -> Option<EndReason> {
        self.ended
    }
    pub fn phi_de(&self) -> &[f64] {
        &self.fields.de
    }
    pub fn phi_hz(&self) -> &[f64] {
        &self.fields.hz
    }
    /// The hazard layer: patches blocked by hazards (SPEC 1), walls not included.
    pub fn blocked(&self) -> &[bool] {
        &self.hazards.blocked
    }
    /// What carriers cannot enter: blocked by a hazard or a wall.
    pub fn obstructed(&self) -> &[bool] {
        self.map.as_ref().map_or(&self.hazards.blocked, |m| &m.obstructed)
    }
    /// The walls (`[map]`), if any.
    pub fn walls(&self) -> Option<&[bool]> {
        self.map.as_ref().map(|m| m.walls.as_slice())
    }
    /// The patch each battery station is on (`[battery]`).
    pub fn stations(&self) -> Vec<usize> {
        let mut s: Vec<usize> = self.fleet.battery.iter().flat_map(|b| &b.stations).map(|&p| p as usize).collect();
        s.sort_unstable();
        s.dedup();
        s
    }
    /// The human-placed beacons, active or not.
    pub fn placed_beacons(&self) -> &[crate::demands::PlacedSource] {
        &self.demands.placed
    }
    /// Place a beacon at patch (pxcor, pycor) from now on (a person steering flow; the
    /// view's click), replacing any there; `strength` 0 removes it.
    pub fn set_placed_beacon(&mut self, pxcor: i32, pycor: i32, strength: f64) -> Result<()> {
        let what = format!("beacon at ({pxcor}, {pycor})");
        let patch = crate::map::patch_at(&self.torus, pxcor, pycor, "beacon").map_err(|e| match e {
            Error::Config(m) => Error::Input(m),
            e => e,
        })?;
        if self.walls().is_some_and(|w| w[patch]) {
            return Err(Error::Input(format!("{what} is on a wall; a beacon needs a free cell")));
        }
        if !(strength.is_finite() && strength >= 0.0) {
            return Err(Error::Input(format!("{what}: strength {strength}: expected a finite value >= 0")));
        }
        // The others and this one must keep phi_de within float32 observations.
        let others: f64 = self.demands.placed.iter().filter(|b| b.patch as usize != patch).map(|b| b.strength).sum();
        self.cfg.check_placed_strength(others + strength).map_err(|m| Error::Input(format!("{what}: {m}")))?;
        self.demands.placed.retain(|b| b.patch as usize != patch);
        if strength > 0.0 {
            self.demands.placed.push(crate::demands::PlacedSource {
                patch: patch as u32,
                strength,
                start: self.ticks,
                end: u32::MAX,
            });
        }
        Ok(())
    }
    /// Whether carrier `i` is failed now (`[failures]`).
    pub fn carrier_failed(&self, i: usize) -> bool {
        self.fleet.is_failed(i)
    }
    /// Carrier `i`'s charge as a share of capacity (1 without `[battery]`).
    pub fn carrier_charge(&self, i: usize) -> f64 {
        self.fleet.charge_share(i)
    }
    pub fn num_blocked(&self) -> usize {
        self.hazards.n_blocked
    }
    pub fn carriers(&self) -> &[Carrier] {
        &self.fleet.carriers
    }
    pub fn carrier_patch(&self, i: usize) -> usize {
        self.fleet.carriers[i].patch as usize
    }
    /// Number of carriers on patch `p` now.
    pub fn patch_count(&self, p: usize) -> u32 {
        self.fleet.patches[p].count()
    }
    pub fn demands(&self) -> &[Demand] {
        &self.demands.active
    }
    pub fn coverage(&self) -> &[u64] {
        &self.metrics.coverage.counts
    }
    /// The per-demand log, if it was requested.
    pub fn events(&self) -> Option<&[DemandRecord]> {
        self.metrics.log.as_deref()
    }
    /// What each carrier earned in the last tick.
    pub fn credit(&self) -> &TickCredit {
        &self.metrics.credit
    }
    /// Whether another carrier is within separation_radius of carrier `i`.
    pub fn crowded(&self, i: usize) -> bool {
        self.fleet.crowded(&self.torus, i, self.cfg.separation_radius)
    }
    /// Number of demands within service_radius of (x, y).
    pub fn demands_within(&self, x: f64, y: f64) -> usize {
        self.demands.within(&self.cfg, &self.torus, x, y)
    }
}

/// Test helpers for other modules' tests (the env's): put carrier `i` somewhere.
#[cfg(test)]
impl Simulation {
    pub(crate) fn place_for_test(&mut self, i: usize, x: f64, y: f64, heading: f64) {
        let (x, y) = self.torus.wrap_point(x, y);
        self.fleet.unlink(i);
        let (hx, hy) = heading.to_radians().sin_cos();
        self.fleet.carriers[i] = Carrier { x, y, hx, hy, ..self.fleet.carriers[i] };
        let p = self.torus.patch_of(x, y);
        self.fleet.link(i, p);
    }
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod move_tests;

#[cfg(test)]
impl Simulation {
    /// Carry out `action` for carrier `i` now, outside the tick's turn order.
    pub(crate) fn action_turn_for_test(&mut self, i: usize, action: Action) {
        self.metrics.clear_credit();
        let (fleet, mut cx) = self.turn_context();
        fleet.action_turn(i, action, &mut cx);
    }
}

#[cfg(test)]
mod scenario_tests;
