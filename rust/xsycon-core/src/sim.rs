//! The X-SYCON reference model (SPEC sections 3 to 10), tick by tick.
//!
//! One [`Simulation`] is one seeded run. [`Simulation::step`] is one `go` of the
//! reference model with the built-in greedy controller. The environment drives the
//! same tick in three phases instead ([`Simulation::begin_tick`],
//! [`Simulation::move_with_actions`], [`Simulation::finish_tick`]), so that every
//! carrier can decide from one snapshot before the moves are carried out.

use crate::config::{Config, RunEnd};
use crate::error::{Error, Result};
use crate::fields::{decay_demand, decay_hazard, diffuse, sum_and_sumsq, DiffusionScratch};
use crate::torus::{floor_i32, Torus};
use rand::seq::{index, SliceRandom};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

/// The PRNG of every run: PCG XSL RR 128/64 (`rand_pcg::Pcg64`), seeded with
/// `seed_from_u64(seed)`. The same config and seed give the same run, bit for bit.
pub type SimRng = Pcg64;

const NONE: u32 = u32::MAX;
/// Coverage histogram resolution (SPEC 9): 16 x 16 bins.
pub const COVERAGE_BINS: usize = 16;

/// A carrier's action in the environment (SPEC 7 moves, chosen by a policy).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Action {
    Stay = 0,
    North = 1,
    East = 2,
    South = 3,
    West = 4,
    Sidestep = 5,
    Wander = 6,
}

impl Action {
    pub const COUNT: usize = 7;
    /// How every error about a bad action names the valid ones.
    pub const EXPECTED: &'static str = "an integer from 0 to 6 (Discrete(7))";
    pub fn from_index(a: i64) -> Option<Action> {
        Some(match a {
            0 => Action::Stay,
            1 => Action::North,
            2 => Action::East,
            3 => Action::South,
            4 => Action::West,
            5 => Action::Sidestep,
            6 => Action::Wander,
            _ => return None,
        })
    }
}

/// A carrier: continuous position, heading, energy.
///
/// The heading is kept as the unit vector (sin h, cos h) of the NetLogo heading h
/// (0 = north, clockwise): a move is then `x += sin h, y += cos h` with no trigonometry,
/// facing a patch sets it to the normalised displacement, and turns by the fixed angles
/// of SPEC 7 are rotations by precomputed sines and cosines. [`Carrier::heading`] gives
/// the angle in degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Carrier {
    pub x: f64,
    pub y: f64,
    /// sin(heading): the x step of a unit move.
    pub hx: f64,
    /// cos(heading): the y step of a unit move.
    pub hy: f64,
    /// Unit moves made so far.
    pub energy: u64,
}

impl Carrier {
    /// Heading in degrees, in [0, 360).
    pub fn heading(&self) -> f64 {
        let h = self.hx.atan2(self.hy).to_degrees();
        if h < 0.0 {
            h + 360.0
        } else if h >= 360.0 {
            h - 360.0
        } else {
            h
        }
    }
}

/// A turn by a fixed angle, as the sine and cosine that rotate a heading vector.
#[derive(Debug, Clone, Copy)]
struct Turn {
    sin: f64,
    cos: f64,
}

impl Turn {
    fn degrees(d: f64) -> Turn {
        let (sin, cos) = d.to_radians().sin_cos();
        Turn { sin, cos }
    }
    /// Rotate (sin h, cos h) to (sin(h + d), cos(h + d)): clockwise by d degrees.
    #[inline]
    fn apply(self, hx: f64, hy: f64) -> (f64, f64) {
        (hx * self.cos + hy * self.sin, hy * self.cos - hx * self.sin)
    }
}

/// An active demand (SPEC 5.1).
#[derive(Debug, Clone, PartialEq)]
pub struct Demand {
    pub id: u32,
    pub patch: u32,
    pub pxcor: i32,
    pub pycor: i32,
    pub t_create: u32,
    /// Tick of first contact, or -1.
    pub t_first: i64,
    pub required_time: u32,
    pub remaining: f64,
    pub urgency: f64,
    pub beacon: bool,
}

/// One ended demand: the model's "DE log" row.
#[derive(Debug, Clone, PartialEq)]
pub struct DemandRecord {
    pub id: u32,
    pub pxcor: i32,
    pub pycor: i32,
    pub required_time: u32,
    pub t_create: u32,
    pub t_first: i64,
    pub t_done: u32,
    /// t_first - t_create, or -1 without contact.
    pub ttfr: i64,
    /// Time in system, t_done - t_create.
    pub latency: u32,
    pub missed: bool,
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndReason {
    /// served + missed reached de_quota.
    Quota,
    /// ticks reached max_ticks.
    MaxTicks,
}

/// The reported metrics of a run (SPEC 10) and its counts.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub ticks: u32,
    pub spawned: u32,
    pub served: u32,
    pub missed: u32,
    pub service_throughput: f64,
    pub miss_rate: f64,
    pub mean_ttfr: f64,
    pub mean_latency: f64,
    pub energy_per_task: f64,
    pub coverage_entropy: f64,
    pub field_mean: f64,
    pub field_var: f64,
}

impl Summary {
    /// An all-zero summary (the sweep formats a run's key cells with it before it runs).
    pub fn empty() -> Summary {
        Summary {
            ticks: 0,
            spawned: 0,
            served: 0,
            missed: 0,
            service_throughput: 0.0,
            miss_rate: 0.0,
            mean_ttfr: 0.0,
            mean_latency: 0.0,
            energy_per_task: 0.0,
            coverage_entropy: 0.0,
            field_mean: 0.0,
            field_var: 0.0,
        }
    }

    /// Metric names, in the sweep CSV's order.
    pub const METRICS: [&'static str; 8] = [
        "service_throughput",
        "miss_rate",
        "mean_ttfr",
        "mean_latency",
        "energy_per_task",
        "coverage_entropy",
        "field_mean",
        "field_var",
    ];
    /// Metric values in the order of [`Summary::METRICS`].
    pub fn metric_values(&self) -> [f64; 8] {
        [
            self.service_throughput,
            self.miss_rate,
            self.mean_ttfr,
            self.mean_latency,
            self.energy_per_task,
            self.coverage_entropy,
            self.field_mean,
            self.field_var,
        ]
    }
    /// A metric by name (the metrics, plus ticks, spawned, served, missed).
    pub fn get(&self, name: &str) -> Option<f64> {
        if let Some(i) = Self::METRICS.iter().position(|m| *m == name) {
            return Some(self.metric_values()[i]);
        }
        Some(match name {
            "ticks" => self.ticks as f64,
            "spawned" => self.spawned as f64,
            "served" => self.served as f64,
            "missed" => self.missed as f64,
            _ => return None,
        })
    }
}

/// What each carrier earned in the last tick; the environment's reward reads it.
#[derive(Debug, Clone, Default)]
pub struct TickCredit {
    /// Service work done by each carrier (a carrier near two demands works on both).
    pub work: Vec<f64>,
    /// Each carrier's share of the demands completed (1 / |nearby| per completion).
    pub completions: Vec<f64>,
    /// Unit moves made by each carrier (0 or 1).
    pub moves: Vec<u32>,
    /// Demands missed this tick.
    pub missed: u32,
    /// Demands served this tick.
    pub served: u32,
}

/// Running sums behind the metrics.
#[derive(Debug, Clone, Default)]
struct Tally {
    ttfr_sum: f64,
    ttfr_count: u64,
    latency_sum: f64,
    latency_count: u64,
    field_mean_sum: f64,
    field_var_sum: f64,
    field_samples: u64,
}

/// One seeded run of the model.
#[derive(Debug, Clone)]
pub struct Simulation {
    cfg: Config,
    torus: std::sync::Arc<Torus>,
    rng: SimRng,
    ticks: u32,
    phi_de: Vec<f64>,
    phi_hz: Vec<f64>,
    blocked: Vec<bool>,
    n_blocked: usize,
    carriers: Vec<Carrier>,
    /// Spatial index: per patch, the head of a singly linked list of carriers on it.
    patch_head: Vec<u32>,
    next_on_patch: Vec<u32>,
    carrier_patch: Vec<u32>,
    patch_count: Vec<u32>,
    demands: Vec<Demand>,
    has_demand: Vec<bool>,
    next_demand_id: u32,
    spawned: u32,
    served: u32,
    missed: u32,
    tally: Tally,
    coverage: Vec<u64>,
    coverage_bin: Vec<u16>,
    log: Option<Vec<DemandRecord>>,
    credit: TickCredit,
    /// Sums of phi_de and phi_de^2 after the last field update.
    de_sums: (f64, f64),
    scratch: DiffusionScratch,
    order: Vec<u32>,
    demand_order: Vec<u32>,
    nearby: Vec<u32>,
    turns: Turns,
    ended: Option<EndReason>,
}

/// The fixed turns of SPEC 7, precomputed.
#[derive(Debug, Clone, Copy)]
struct Turns {
    sidestep_right: Turn,
    sidestep_left: Turn,
    wander: [Turn; 4],
}

impl Simulation {
    /// Set up a run (SPEC 3): hazards, initial demands, carriers, then the setup's
    /// urgency and field update. `record_events` keeps the per-demand log.
    pub fn new(cfg: Config, seed: u64, record_events: bool) -> Result<Simulation> {
        cfg.validate()?;
        crate::memory::check_fits(crate::memory::world_bytes(&cfg) as u128, "one world of this config")?;
        let torus = Torus::shared(cfg.world_width as usize, cfg.world_height as usize);
        let n = torus.num_patches();
        let c = cfg.num_carriers as usize;
        let coverage_bin = (0..n)
            .map(|i| {
                let (px, py) = torus.coords(i);
                let bin = |p: i32, min: i32, size: usize| {
                    let w = size as f64 / COVERAGE_BINS as f64;
                    (((p - min) as f64 / w).floor() as i64).clamp(0, COVERAGE_BINS as i64 - 1) as u16
                };
                bin(py, torus.min_pycor, torus.height) * COVERAGE_BINS as u16 + bin(px, torus.min_pxcor, torus.width)
            })
            .collect();
        let mut sim = Simulation {
            torus,
            rng: SimRng::seed_from_u64(seed),
            ticks: 0,
            phi_de: vec![0.0; n],
            phi_hz: vec![0.0; n],
            blocked: vec![false; n],
            n_blocked: 0,
            carriers: Vec::with_capacity(c),
            patch_head: vec![NONE; n],
            next_on_patch: vec![NONE; c],
            carrier_patch: vec![NONE; c],
            patch_count: vec![0; n],
            demands: Vec::new(),
            has_demand: vec![false; n],
            next_demand_id: 0,
            spawned: 0,
            served: 0,
            missed: 0,
            tally: Tally::default(),
            coverage: vec![0; COVERAGE_BINS * COVERAGE_BINS],
            coverage_bin,
            log: record_events.then(Vec::new),
            credit: TickCredit {
                work: vec![0.0; c],
                completions: vec![0.0; c],
                moves: vec![0; c],
                missed: 0,
                served: 0,
            },
            de_sums: (0.0, 0.0),
            scratch: DiffusionScratch::new(n),
            order: (0..c as u32).collect(),
            demand_order: Vec::new(),
            nearby: Vec::new(),
            turns: Turns {
                sidestep_right: Turn::degrees(cfg.sidestep_deg),
                sidestep_left: Turn::degrees(-cfg.sidestep_deg),
                wander: [-90.0, -45.0, 45.0, 90.0].map(Turn::degrees),
            },
            ended: None,
            cfg,
        };
        sim.setup()?;
        Ok(sim)
    }

    fn setup(&mut self) -> Result<()> {
        let n = self.torus.num_patches();
        let share = (self.cfg.initial_hazard_share * self.cfg.hazard).clamp(0.0, 1.0);
        let k = round_half_up(n as f64 * share) as usize;
        for i in index::sample(&mut self.rng, n, k.min(n)) {
            self.blocked[i] = true;
            self.phi_hz[i] = self.cfg.hz_source;
        }
        self.n_blocked = k.min(n);
        for _ in 0..self.cfg.initial_des.min(self.cfg.max_active_des) {
            self.create_demand();
        }
        self.place_carriers()?;
        self.update_urgency();
        self.update_fields();
        Ok(())
    }

    fn place_carriers(&mut self) -> Result<()> {
        let c = self.cfg.num_carriers as usize;
        let (w, h) = (self.torus.width as f64, self.torus.height as f64);
        let (lo_x, lo_y) = (self.torus.min_pxcor as f64 - 0.5, self.torus.min_pycor as f64 - 0.5);
        const MAX_ATTEMPTS: u32 = 1_000_000;
        for k in 0..c {
            let (hx, hy) = (self.rng.random_range(0..360u32) as f64).to_radians().sin_cos();
            let unplaced_at_origin = self.cfg.carriers_start_at_origin && k + 1 < c;
            let mut attempts = 0;
            let (x, y) = loop {
                attempts += 1;
                if attempts > MAX_ATTEMPTS {
                    return Err(Error::Setup(format!(
                        "could not place carrier {k} of {c} on a free patch 1.0 away from the others after {MAX_ATTEMPTS} tries; lower num_carriers or hazard"
                    )));
                }
                let x = lo_x + self.rng.random::<f64>() * w;
                let y = lo_y + self.rng.random::<f64>() * h;
                if self.blocked[self.torus.patch_of(x, y)] {
                    continue;
                }
                if unplaced_at_origin && self.torus.distance(x, y, 0.0, 0.0) <= 1.0 {
                    continue;
                }
                if self.any_carrier_within(x, y, 1.0, NONE) {
                    continue;
                }
                break (x, y);
            };
            self.carriers.push(Carrier { x, y, hx, hy, energy: 0 });
            self.link(k, self.torus.patch_of(x, y));
        }
        Ok(())
    }

    // ---- spatial index -------------------------------------------------------

    fn link(&mut self, carrier: usize, patch: usize) {
        self.next_on_patch[carrier] = self.patch_head[patch];
        self.patch_head[patch] = carrier as u32;
        self.carrier_patch[carrier] = patch as u32;
        self.patch_count[patch] += 1;
    }

    fn unlink(&mut self, carrier: usize) {
        let patch = self.carrier_patch[carrier] as usize;
        let mut cur = self.patch_head[patch];
        let mut prev = NONE;
        while cur != carrier as u32 {
            prev = cur;
            cur = self.next_on_patch[cur as usize];
        }
        let next = self.next_on_patch[carrier];
        if prev == NONE {
            self.patch_head[patch] = next;
        } else {
            self.next_on_patch[prev as usize] = next;
        }
        self.patch_count[patch] -= 1;
    }

    /// Visit carriers within `radius` (distance <=) of (x, y) until `f` returns true.
    /// Returns whether some visit returned true.
    fn visit_within(&self, x: f64, y: f64, radius: f64, mut f: impl FnMut(u32) -> bool) -> bool {
        let r2 = radius * radius;
        let mut check = |j: u32| {
            let c = &self.carriers[j as usize];
            self.torus.distance_sq(x, y, c.x, c.y) <= r2 && f(j)
        };
        match self.torus.patch_box(x, y, radius) {
            // The common case (separation checks): the box lies within the 3 x 3 block
            // around the point's patch, whose indices are precomputed.
            Some((lo_x, hi_x, lo_y, hi_y))
                if hi_x - lo_x <= 2 && hi_y - lo_y <= 2 && self.torus.width >= 3 && self.torus.height >= 3 =>
            {
                let (px, py) = (floor_i32(x + 0.5), floor_i32(y + 0.5));
                let block = &self.torus.block9[self.torus.index(px, py)];
                for dy in (lo_y - py)..=(hi_y - py) {
                    for dx in (lo_x - px)..=(hi_x - px) {
                        let mut j = self.patch_head[block[((dy + 1) * 3 + dx + 1) as usize] as usize];
                        while j != NONE {
                            if check(j) {
                                return true;
                            }
                            j = self.next_on_patch[j as usize];
                        }
                    }
                }
                false
            }
            Some((lo_x, hi_x, lo_y, hi_y)) => {
                for py in lo_y..=hi_y {
                    for px in lo_x..=hi_x {
                        let mut j = self.patch_head[self.torus.index(px, py)];
                        while j != NONE {
                            if check(j) {
                                return true;
                            }
                            j = self.next_on_patch[j as usize];
                        }
                    }
                }
                false
            }
            None => (0..self.carriers.len() as u32).any(check),
        }
    }

    fn any_carrier_within(&self, x: f64, y: f64, radius: f64, exclude: u32) -> bool {
        self.visit_within(x, y, radius, |j| j != exclude)
    }

    // ---- demands (SPEC 5) ------------------------------------------------------

    fn create_demand(&mut self) {
        let n = self.torus.num_patches();
        let free = |s: &Self, i: usize| !s.blocked[i] && !s.has_demand[i];
        // Rejection sampling is uniform over the free patches; after a few misses fall
        // back to listing them (also uniform), which also detects "none exists".
        let mut patch = None;
        for _ in 0..16 {
            let i = self.rng.random_range(0..n);
            if free(self, i) {
                patch = Some(i);
                break;
            }
        }
        if patch.is_none() {
            let candidates: Vec<usize> = (0..n).filter(|&i| free(self, i)).collect();
            if candidates.is_empty() {
                return;
            }
            patch = Some(candidates[self.rng.random_range(0..candidates.len())]);
        }
        let patch = patch.expect("a free patch was chosen");
        let required_time = self.cfg.required_time_base + self.rng.random_range(0..self.cfg.required_time_spread);
        self.push_demand(patch, required_time);
    }

    /// Add a demand at `patch` now (SPEC 5.1 after the patch and work are drawn).
    fn push_demand(&mut self, patch: usize, required_time: u32) -> usize {
        let (pxcor, pycor) = self.torus.coords(patch);
        self.demands.push(Demand {
            id: self.next_demand_id,
            patch: patch as u32,
            pxcor,
            pycor,
            t_create: self.ticks,
            t_first: -1,
            required_time,
            remaining: required_time as f64,
            urgency: 0.0,
            beacon: false,
        });
        self.has_demand[patch] = true;
        self.next_demand_id += 1;
        self.spawned += 1;
        self.demands.len() - 1
    }

    fn update_urgency(&mut self) {
        for d in &mut self.demands {
            d.urgency = (d.urgency + self.cfg.u_growth).min(self.cfg.u_max);
        }
    }

    // ---- fields (SPEC 4) -------------------------------------------------------

    fn update_fields(&mut self) {
        let cfg = &self.cfg;
        decay_demand(&mut self.phi_de, 1.0 - cfg.decay_de, cfg.leak_de);
        decay_hazard(&mut self.phi_hz, 1.0 - cfg.decay_hz, &self.blocked, cfg.hz_source);
        for d in &self.demands {
            let p = d.patch as usize;
            let bonus = if d.beacon { cfg.beacon_bonus } else { 0.0 };
            self.phi_de[p] += cfg.s0 + cfg.alpha * d.urgency + bonus;
            if cfg.de_cap > 0.0 {
                self.phi_de[p] = self.phi_de[p].min(cfg.de_cap);
            }
        }
        let w = self.torus.width;
        diffuse(&mut self.phi_de, w, cfg.diff_de, cfg.diffusion, &mut self.scratch);
        diffuse(&mut self.phi_hz, w, cfg.diff_hz, cfg.diffusion, &mut self.scratch);
        // phi_de does not change again before this tick's statistics are sampled.
        self.de_sums = sum_and_sumsq(&self.phi_de);
    }

    // ---- environment (SPEC 6.3) -------------------------------------------------

    fn update_environment(&mut self) {
        if (self.demands.len() as u32) < self.cfg.max_active_des && self.rng.random::<f64>() < self.cfg.p_new_de {
            self.create_demand();
        }
        if self.rng.random::<f64>() < self.cfg.p_hazard_change {
            self.hazard_event();
        }
    }

    /// Mean reversion of the blocked fraction toward the target `hazard` (SPEC 6.3b).
    fn hazard_event(&mut self) {
        let n = self.torus.num_patches();
        let gap = self.cfg.hazard - self.n_blocked as f64 / n as f64;
        let flips = (round_half_up(gap.abs() * self.cfg.hazard_gap_share * n as f64) as usize).max(1);
        let block = gap > 0.0;
        let pool: Vec<usize> = (0..n).filter(|&i| self.blocked[i] != block).collect();
        let take = flips.min(pool.len());
        for k in index::sample(&mut self.rng, pool.len(), take) {
            let i = pool[k];
            self.blocked[i] = block;
            self.phi_hz[i] = if block { self.cfg.hz_source } else { 0.0 };
        }
        if block {
            self.n_blocked += take;
        } else {
            self.n_blocked -= take;
        }
    }

    // ---- carriers (SPEC 7) -------------------------------------------------------

    fn bump_coverage(&mut self, i: usize) {
        let bin = self.coverage_bin[self.carrier_patch[i] as usize] as usize;
        self.coverage[bin] += 1;
    }

    /// Advance carrier `i` one unit along its heading if the patch ahead is not blocked.
    fn advance_if_free(&mut self, i: usize) {
        let c = self.carriers[i];
        let (nx, ny) = self.torus.wrap_point(c.x + c.hx, c.y + c.hy);
        let p = self.torus.patch_of(nx, ny);
        if self.blocked[p] {
            return;
        }
        let c = &mut self.carriers[i];
        c.x = nx;
        c.y = ny;
        c.energy += 1;
        self.credit.moves[i] += 1;
        if p as u32 != self.carrier_patch[i] {
            self.unlink(i);
            self.link(i, p);
        }
    }

    fn turn(&mut self, i: usize, t: Turn) {
        let c = &mut self.carriers[i];
        (c.hx, c.hy) = t.apply(c.hx, c.hy);
    }

    fn sidestep(&mut self, i: usize) {
        let turn = if self.rng.random::<bool>() { self.turns.sidestep_right } else { self.turns.sidestep_left };
        self.turn(i, turn);
        self.advance_if_free(i);
    }

    /// Turn one of -90, -45, 45, 90 degrees at random and advance if free (SPEC 7.5).
    fn wander_move(&mut self, i: usize) {
        let t = self.turns.wander[self.rng.random_range(0..4)];
        self.turn(i, t);
        self.advance_if_free(i);
    }

    /// Face the centre of `patch` and advance one unit if the patch ahead is free (SPEC 7.4).
    fn move_toward(&mut self, i: usize, patch: usize) {
        let (px, py) = self.torus.coords(patch);
        let c = &mut self.carriers[i];
        let (dx, dy) = self.torus.displacement(c.x, c.y, px as f64, py as f64);
        let d2 = dx * dx + dy * dy;
        // At the centre itself NetLogo's `face` leaves the heading unchanged.
        if d2 > 0.0 {
            let inv = 1.0 / d2.sqrt();
            (c.hx, c.hy) = (dx * inv, dy * inv);
        }
        self.advance_if_free(i);
    }

    /// Whether another carrier is within separation_radius of carrier `i`.
    pub fn crowded(&self, i: usize) -> bool {
        let c = &self.carriers[i];
        self.any_carrier_within(c.x, c.y, self.cfg.separation_radius, i as u32)
    }

    /// The greedy X-SYCON controller's turn for carrier `i` (SPEC 7).
    fn greedy_turn(&mut self, i: usize) {
        self.bump_coverage(i);
        if self.crowded(i) {
            self.sidestep(i);
            return;
        }
        let here = self.carrier_patch[i] as usize;
        let (kappa, crowd, noise) = (self.cfg.kappa, self.cfg.crowd_penalty, self.cfg.tie_noise);
        let mut best = f64::NEG_INFINITY;
        let mut choice = None;
        let mut ties = 0u32;
        for q in self.torus.neighbours4[here] {
            let q = q as usize;
            if self.blocked[q] {
                continue;
            }
            let jitter = if noise > 0.0 { self.rng.random::<f64>() * noise } else { 0.0 };
            let u = self.phi_de[q] - kappa * self.phi_hz[q] - crowd * self.patch_count[q] as f64 + jitter;
            if u > best {
                best = u;
                choice = Some(q);
                ties = 1;
            } else if u == best {
                // Reservoir choice: each of the tied candidates ends up chosen with equal chance.
                ties += 1;
                if self.rng.random_range(0..ties) == 0 {
                    choice = Some(q);
                }
            }
        }
        match choice {
            Some(q) => self.move_toward(i, q),
            None => {
                if self.rng.random::<f64>() < self.cfg.wander_prob {
                    self.wander_move(i);
                }
            }
        }
    }

    /// A policy's action for carrier `i` at its turn.
    fn action_turn(&mut self, i: usize, action: Action) {
        self.bump_coverage(i);
        let here = self.carrier_patch[i] as usize;
        match action {
            Action::Stay => {}
            Action::North | Action::East | Action::South | Action::West => {
                let q = self.torus.neighbours4[here][action as usize - 1] as usize;
                self.move_toward(i, q);
            }
            Action::Sidestep => self.sidestep(i),
            Action::Wander => self.wander_move(i),
        }
    }

    fn clear_credit(&mut self) {
        self.credit.work.fill(0.0);
        self.credit.completions.fill(0.0);
        self.credit.moves.fill(0);
        self.credit.missed = 0;
        self.credit.served = 0;
    }

    fn shuffled_order(&mut self) {
        self.order.shuffle(&mut self.rng);
    }

    // ---- service (SPEC 8) ------------------------------------------------------------

    fn service(&mut self) {
        let mut order = std::mem::take(&mut self.demand_order);
        order.clear();
        order.extend(0..self.demands.len() as u32);
        order.shuffle(&mut self.rng);
        let mut nearby = std::mem::take(&mut self.nearby);
        let mut any_ended = false;
        for &k in &order {
            let d = &self.demands[k as usize];
            let (dx, dy) = (d.pxcor as f64, d.pycor as f64);
            nearby.clear();
            self.visit_within(dx, dy, self.cfg.service_radius, |j| {
                nearby.push(j);
                false
            });
            let ticks = self.ticks;
            let d = &mut self.demands[k as usize];
            if d.t_first < 0 && !nearby.is_empty() {
                d.t_first = ticks as i64;
                d.beacon = true;
            }
            let before = d.remaining;
            d.remaining = (d.remaining - nearby.len() as f64 * self.cfg.service_rate).max(0.0);
            if !nearby.is_empty() {
                let share = (before - d.remaining) / nearby.len() as f64;
                for &j in &nearby {
                    self.credit.work[j as usize] += share;
                }
            }
            let outcome = if d.remaining == 0.0 {
                Some(false)
            } else if ticks as i64 - d.t_create as i64 > self.cfg.miss_cutoff as i64 {
                Some(true)
            } else {
                None
            };
            if let Some(missed) = outcome {
                if !missed {
                    let share = 1.0 / nearby.len() as f64;
                    for &j in &nearby {
                        self.credit.completions[j as usize] += share;
                    }
                }
                self.end_demand(k as usize, missed);
                any_ended = true;
            }
        }
        self.nearby = nearby;
        self.demand_order = order;
        if any_ended {
            self.demands.retain(|d| d.t_create != u32::MAX);
        }
    }

    /// Record demand `k` as served or missed at the current tick; it is removed by the
    /// caller (marked here with t_create = u32::MAX).
    fn end_demand(&mut self, k: usize, missed: bool) {
        let ticks = self.ticks;
        let d = &mut self.demands[k];
        let latency = ticks - d.t_create;
        let ttfr = if d.t_first >= 0 { d.t_first - d.t_create as i64 } else { -1 };
        if ttfr >= 0 {
            self.tally.ttfr_sum += ttfr as f64;
            self.tally.ttfr_count += 1;
        }
        self.tally.latency_sum += latency as f64;
        self.tally.latency_count += 1;
        if missed {
            self.missed += 1;
            self.credit.missed += 1;
        } else {
            self.served += 1;
            self.credit.served += 1;
        }
        if let Some(log) = &mut self.log {
            log.push(DemandRecord {
                id: d.id,
                pxcor: d.pxcor,
                pycor: d.pycor,
                required_time: d.required_time,
                t_create: d.t_create,
                t_first: d.t_first,
                t_done: ticks,
                ttfr,
                latency,
                missed,
            });
        }
        self.has_demand[d.patch as usize] = false;
        d.t_create = u32::MAX;
    }

    fn sample_statistics(&mut self) {
        let n = self.phi_de.len() as f64;
        let (sum, sumsq) = self.de_sums;
        let mean = sum / n;
        let var = ((sumsq - sum * sum / n) / (n - 1.0)).max(0.0);
        self.tally.field_mean_sum += mean;
        self.tally.field_var_sum += var;
        self.tally.field_samples += 1;
    }

    // ---- the tick (SPEC 6) ---------------------------------------------------------

    /// Phases 1-3 of a tick: urgency, field and environment updates. After this the
    /// world is what this tick's moves will see.
    pub fn begin_tick(&mut self) {
        self.update_urgency();
        self.update_fields();
        self.update_environment();
    }

    /// Phase 4 with the built-in greedy controller: carriers decide and move one at a
    /// time in a fresh random order, each seeing the moves already made.
    pub fn move_greedy(&mut self) {
        self.clear_credit();
        self.shuffled_order();
        for k in 0..self.order.len() {
            let i = self.order[k] as usize;
            self.greedy_turn(i);
        }
    }

    /// Phase 4 with given actions (one per carrier, decided beforehand), carried out one
    /// carrier at a time in a fresh random order.
    pub fn move_with_actions(&mut self, actions: &[Action]) -> Result<()> {
        if actions.len() != self.carriers.len() {
            return Err(Error::Input(format!(
                "expected {} actions (one per carrier), got {}",
                self.carriers.len(),
                actions.len()
            )));
        }
        self.clear_credit();
        self.shuffled_order();
        for k in 0..self.order.len() {
            let i = self.order[k] as usize;
            self.action_turn(i, actions[i]);
        }
        Ok(())
    }

    /// Phases 5-7: service, statistics, ticks += 1, and the end-of-run check.
    pub fn finish_tick(&mut self) {
        self.service();
        self.sample_statistics();
        self.ticks += 1;
        let quota = self.cfg.de_quota > 0 && self.served + self.missed >= self.cfg.de_quota;
        if quota || self.ticks >= self.cfg.max_ticks {
            self.ended = Some(if quota { EndReason::Quota } else { EndReason::MaxTicks });
            if self.cfg.run_end == RunEnd::MarkMissed {
                for k in 0..self.demands.len() {
                    self.end_demand(k, true);
                }
                self.demands.clear();
            }
        }
    }

    /// One `go` with the built-in greedy controller. Does nothing once the run ended.
    pub fn step(&mut self) {
        if self.ended.is_some() {
            return;
        }
        self.begin_tick();
        self.move_greedy();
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
        let mean_or = |sum: f64, count: u64| if count > 0 { sum / count as f64 } else { -1.0 };
        let energy: u64 = self.carriers.iter().map(|c| c.energy).sum();
        let total: u64 = self.coverage.iter().sum();
        let coverage_entropy = if total == 0 {
            0.0
        } else {
            -self
                .coverage
                .iter()
                .filter(|&&c| c > 0)
                .map(|&c| {
                    let p = c as f64 / total as f64;
                    p * p.ln()
                })
                .sum::<f64>()
        };
        let samples = self.tally.field_samples.max(1) as f64;
        Summary {
            ticks: self.ticks,
            spawned: self.spawned,
            served: self.served,
            missed: self.missed,
            service_throughput: self.served as f64 / self.ticks.max(1) as f64,
            miss_rate: self.missed as f64 / self.spawned.max(1) as f64,
            mean_ttfr: mean_or(self.tally.ttfr_sum, self.tally.ttfr_count),
            mean_latency: mean_or(self.tally.latency_sum, self.tally.latency_count),
            energy_per_task: energy as f64 / self.served.max(1) as f64,
            coverage_entropy: coverage_entropy.max(0.0),
            field_mean: self.tally.field_mean_sum / samples,
            field_var: self.tally.field_var_sum / samples,
        }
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
        &self.phi_de
    }
    pub fn phi_hz(&self) -> &[f64] {
        &self.phi_hz
    }
    pub fn blocked(&self) -> &[bool] {
        &self.blocked
    }
    pub fn num_blocked(&self) -> usize {
        self.n_blocked
    }
    pub fn carriers(&self) -> &[Carrier] {
        &self.carriers
    }
    pub fn carrier_patch(&self, i: usize) -> usize {
        self.carrier_patch[i] as usize
    }
    /// Number of carriers on each patch now.
    pub fn patch_counts(&self) -> &[u32] {
        &self.patch_count
    }
    pub fn demands(&self) -> &[Demand] {
        &self.demands
    }
    pub fn coverage(&self) -> &[u64] {
        &self.coverage
    }
    /// The per-demand log, if it was requested.
    pub fn events(&self) -> Option<&[DemandRecord]> {
        self.log.as_deref()
    }
    /// What each carrier earned in the last tick.
    pub fn credit(&self) -> &TickCredit {
        &self.credit
    }
    /// Number of demands within service_radius of (x, y).
    pub fn demands_within(&self, x: f64, y: f64) -> usize {
        let r = self.cfg.service_radius;
        self.demands.iter().filter(|d| self.torus.distance(x, y, d.pxcor as f64, d.pycor as f64) <= r).count()
    }
}

/// NetLogo's `round`: .5 rounds up.
pub fn round_half_up(x: f64) -> f64 {
    (x + 0.5).floor()
}

#[cfg(test)]
mod tests;
