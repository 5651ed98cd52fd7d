//! Demands (SPEC 5 and 8): the active ones, arrivals, urgency, and service.

use crate::config::Config;
use crate::fleet::Fleet;
use crate::metrics::Metrics;
use crate::rng::{stream, SimRng, Stream};
use crate::shuffle::Shuffle;
use crate::torus::Torus;
use rand::RngExt;

mod hotspots;
pub use hotspots::intensity;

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

/// A human-placed beacon (`[beacons] placed`): a virtual source of phi_de.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacedSource {
    pub patch: u32,
    pub strength: f64,
    /// Active on ticks in [start, end).
    pub start: u32,
    pub end: u32,
}

/// The active demands, which patches hold one, the service phase's scratch, and the
/// scenario rules demands own: placed beacons, intermittent beacons, hotspot arrivals.
#[derive(Debug, Clone)]
pub struct Demands {
    pub(crate) active: Vec<Demand>,
    pub(crate) has_demand: Vec<bool>,
    next_id: u32,
    order: Vec<u32>,
    /// The service order's shuffle, planned for max_active_des demands.
    order_shuffle: Shuffle,
    nearby: Vec<u32>,
    pub(crate) placed: Vec<PlacedSource>,
    /// Draws of the intermittent beacons (`[beacons] fire_prob < 1`).
    beacon_rng: Option<SimRng>,
    /// Draws of hotspot arrivals (`[hotspots]`).
    hotspot_rng: Option<SimRng>,
    /// The hotspot intensity per patch, kept between arrivals.
    intensities: hotspots::Intensities,
}

impl Demands {
    /// No demands, and the scenario state of `cfg` for run `seed` (validated config).
    pub fn new(cfg: &Config, torus: &Torus, seed: u64) -> Demands {
        let placed = cfg
            .beacons
            .iter()
            .flat_map(|b| &b.placed)
            .map(|b| PlacedSource {
                patch: torus.index(b.x, b.y) as u32,
                strength: b.strength,
                start: b.start,
                end: b.end,
            })
            .collect();
        Demands {
            active: Vec::new(),
            has_demand: vec![false; torus.num_patches()],
            next_id: 0,
            order: Vec::new(),
            order_shuffle: Shuffle::new(cfg.max_active_des as usize),
            nearby: Vec::new(),
            placed,
            beacon_rng: cfg.beacons.as_ref().map(|_| stream(seed, Stream::Beacons)),
            hotspot_rng: cfg.hotspots.as_ref().map(|_| stream(seed, Stream::Hotspots)),
            intensities: Default::default(),
        }
    }

    /// Every patch [`Demands::write_sources`] may write on: the active demands' and the
    /// placed beacons'.
    pub(crate) fn source_patches(&self) -> Vec<u32> {
        self.active.iter().map(|d| d.patch).chain(self.placed.iter().map(|b| b.patch)).collect()
    }

    /// SPEC 4.4: each active demand's source at its patch (capped), then the placed
    /// beacons active at `ticks`. With `[beacons]`, a demand's beacon bonus is written
    /// only on ticks that are multiples of `period`, and then with chance `fire_prob`.
    pub(crate) fn write_sources(&mut self, cfg: &Config, ticks: u32, phi_de: &mut [f64]) {
        let rate = cfg.beacons.as_ref().map(|b| (b.period, b.fire_prob));
        for d in &self.active {
            let p = d.patch as usize;
            let fires = d.beacon
                && match (rate, self.beacon_rng.as_mut()) {
                    (Some((period, prob)), Some(rng)) => {
                        ticks.is_multiple_of(period) && (prob >= 1.0 || rng.random::<f64>() < prob)
                    }
                    _ => true,
                };
            let bonus = if fires { cfg.beacon_bonus } else { 0.0 };
            phi_de[p] += cfg.s0 + cfg.alpha * d.urgency + bonus;
            if cfg.de_cap > 0.0 {
                phi_de[p] = phi_de[p].min(cfg.de_cap);
            }
        }
        for b in &self.placed {
            if (b.start..b.end).contains(&ticks) {
                phi_de[b.patch as usize] += b.strength;
            }
        }
    }

    /// With `[hotspots]`: a patch drawn from the hotspot stream with chance proportional
    /// to the intensity at tick `ticks` among the patches `free` accepts.
    fn hotspot_patch(&mut self, cfg: &Config, torus: &Torus, ticks: u32, free: impl Fn(usize) -> bool) -> usize {
        let h = cfg.hotspots.as_ref().expect("called with [hotspots]");
        let rng = self.hotspot_rng.as_mut().expect("a hotspot stream with [hotspots]");
        self.intensities.draw(h, torus, ticks, free, || rng.random::<f64>())
    }

    /// Create one demand (SPEC 5.1) at a uniform random patch that is not blocked and
    /// holds no demand; if none exists, nothing happens.
    pub(crate) fn create(
        &mut self,
        cfg: &Config,
        torus: &Torus,
        blocked: &[bool],
        ticks: u32,
        rng: &mut SimRng,
        metrics: &mut Metrics,
    ) {
        let n = torus.num_patches();
        let free = |s: &Self, i: usize| !blocked[i] && !s.has_demand[i];
        // Rejection sampling is uniform over the free patches; after a few misses fall
        // back to listing them (also uniform), which also detects "none exists".
        let mut patch = None;
        for _ in 0..16 {
            let i = rng.random_range(0..n);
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
            patch = Some(candidates[rng.random_range(0..candidates.len())]);
        }
        let mut patch = patch.expect("a free patch was chosen");
        if cfg.hotspots.is_some() {
            // The uniform draw above keeps the dynamics stream as without hotspots; the
            // location itself comes from the hotspot stream.
            let taken = std::mem::take(&mut self.has_demand);
            patch = self.hotspot_patch(cfg, torus, ticks, |i| !blocked[i] && !taken[i]);
            self.has_demand = taken;
        }
        let required_time = cfg.required_time_base + rng.random_range(0..cfg.required_time_spread);
        self.push(torus, patch, required_time, ticks, metrics);
    }

    /// Add a demand at `patch` now (SPEC 5.1 after the patch and work are drawn).
    pub(crate) fn push(
        &mut self,
        torus: &Torus,
        patch: usize,
        required_time: u32,
        ticks: u32,
        metrics: &mut Metrics,
    ) -> usize {
        let (pxcor, pycor) = torus.coords(patch);
        self.active.push(Demand {
            id: self.next_id,
            patch: patch as u32,
            pxcor,
            pycor,
            t_create: ticks,
            t_first: -1,
            required_time,
            remaining: required_time as f64,
            urgency: 0.0,
            beacon: false,
        });
        self.has_demand[patch] = true;
        self.next_id += 1;
        metrics.spawned += 1;
        self.active.len() - 1
    }

    /// SPEC 5.2: every active demand's urgency grows by u_growth, up to u_max.
    pub(crate) fn update_urgency(&mut self, cfg: &Config) {
        for d in &mut self.active {
            d.urgency = (d.urgency + cfg.u_growth).min(cfg.u_max);
        }
    }

    /// Service (SPEC 8), demands in a fresh random order: carriers within service_radius
    /// work on each; first contact turns the beacon on; done or too old, a demand ends.
    pub(crate) fn service(
        &mut self,
        cfg: &Config,
        torus: &Torus,
        ticks: u32,
        rng: &mut SimRng,
        fleet: &Fleet,
        metrics: &mut Metrics,
    ) {
        let mut order = std::mem::take(&mut self.order);
        order.clear();
        order.extend(0..self.active.len() as u32);
        self.order_shuffle.shuffle(&mut order, rng);
        let mut nearby = std::mem::take(&mut self.nearby);
        let mut any_ended = false;
        for &k in &order {
            let d = &self.active[k as usize];
            let (dx, dy) = (d.pxcor as f64, d.pycor as f64);
            nearby.clear();
            fleet.visit_within(torus, dx, dy, cfg.service_radius, |j| {
                if fleet.can_serve(j as usize) {
                    nearby.push(j);
                }
                false
            });
            let d = &mut self.active[k as usize];
            if d.t_first < 0 && !nearby.is_empty() {
                d.t_first = ticks as i64;
                d.beacon = true;
            }
            let before = d.remaining;
            d.remaining = (d.remaining - nearby.len() as f64 * cfg.service_rate).max(0.0);
            if !nearby.is_empty() {
                let share = (before - d.remaining) / nearby.len() as f64;
                for &j in &nearby {
                    metrics.credit.work[j as usize] += share;
                }
            }
            let outcome = if d.remaining == 0.0 {
                Some(false)
            } else if ticks as i64 - d.t_create as i64 > cfg.miss_cutoff as i64 {
                Some(true)
            } else {
                None
            };
            if let Some(missed) = outcome {
                if !missed {
                    let share = 1.0 / nearby.len() as f64;
                    for &j in &nearby {
                        metrics.credit.completions[j as usize] += share;
                    }
                }
                self.end(k as usize, ticks, missed, metrics);
                any_ended = true;
            }
        }
        self.nearby = nearby;
        self.order = order;
        if any_ended {
            self.remove_ended();
        }
    }

    /// Record demand `k` as served or missed at `ticks`; it is removed by
    /// [`Demands::remove_ended`] (marked here with t_create = u32::MAX, so that the indices
    /// of the demands still to be served this tick do not move).
    pub(crate) fn end(&mut self, k: usize, ticks: u32, missed: bool, metrics: &mut Metrics) {
        let d = &mut self.active[k];
        metrics.record_end(d, ticks, missed);
        self.has_demand[d.patch as usize] = false;
        d.t_create = u32::MAX;
    }

    pub(crate) fn remove_ended(&mut self) {
        self.active.retain(|d| d.t_create != u32::MAX);
    }

    /// Number of demands within service_radius of (x, y).
    pub fn within(&self, cfg: &Config, torus: &Torus, x: f64, y: f64) -> usize {
        let r = cfg.service_radius;
        self.active.iter().filter(|d| torus.distance(x, y, d.pxcor as f64, d.pycor as f64) <= r).count()
    }
}
