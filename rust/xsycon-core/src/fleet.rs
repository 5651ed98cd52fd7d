//! The carriers (SPEC 3.4 and 7): their state, the spatial index that finds them by
//! patch, placement, motion, the greedy X-SYCON controller and the policy actions.

use crate::config::Config;
use crate::error::{Error, Result};
use crate::metrics::Coverage;
use crate::rng::{stream, SimRng, Stream};
use crate::sensing::Sensor;
use crate::shuffle::Shuffle;
use crate::torus::Torus;
use rand::RngExt;

mod index;
mod plan;
mod rules;

use index::Separation;
pub(crate) use plan::{turns_are_planned, BYTES_PER_PLANNED_CARRIER};
pub use rules::{Battery, Failures};

/// "No carrier": the end of a patch's list in the spatial index.
const NONE: u32 = u32::MAX;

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

/// A carrier: continuous position, heading, energy (and its entries in the spatial index).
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
    /// The spatial index's entries for the carrier: its patch, and the next carrier on
    /// that patch's list (fleet/index.rs). Kept in the carrier's own 48 bytes, which a
    /// turn reads anyway: in a large world its patch, and its link when it leaves the
    /// patch, then come from memory with its position instead of from arrays of their own.
    pub(crate) patch: u32,
    pub(crate) next: u32,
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

/// The fixed turns of SPEC 7, precomputed.
#[derive(Debug, Clone, Copy)]
struct Turns {
    sidestep_right: Turn,
    sidestep_left: Turn,
    wander: [Turn; 4],
}

/// SPEC 7.4's choice among the candidates, one at a time in N, E, S, W order.
#[derive(Debug, Clone, Copy)]
struct Choice {
    best: f64,
    /// The leading candidate's patch (`NONE` before the first).
    patch: u32,
    /// How many candidates tie for the lead.
    ties: u32,
}

impl Choice {
    #[inline(always)]
    fn new() -> Choice {
        Choice { best: f64::NEG_INFINITY, patch: NONE, ties: 0 }
    }

    /// Candidate `q`, with `field_part` = phi_de - kappa phi_hz there and `count`
    /// carriers on it: its utility with fresh noise, then the lead.
    #[inline(always)]
    fn consider(&mut self, field_part: f64, count: u32, q: u32, crowd: f64, noise: f64, rng: &mut SimRng) {
        let jitter = if noise > 0.0 { rng.random::<f64>() * noise } else { 0.0 };
        let u = field_part - crowd * count as f64 + jitter;
        // Which candidate leads is a coin flip to the branch predictor, so it is kept
        // by selects; only an exact tie (rare with tie noise) branches.
        if u == self.best {
            // Reservoir choice: each of the tied candidates ends up chosen with equal chance.
            self.ties += 1;
            if rng.random_range(0..self.ties) == 0 {
                self.patch = q;
            }
        }
        let better = u > self.best;
        self.best = if better { u } else { self.best };
        self.patch = if better { q } else { self.patch };
        self.ties = if better { 1 } else { self.ties };
    }
}

/// What a carrier's turn reads and writes besides the fleet: the world it senses and
/// moves on, the random stream, the coverage it bumps and the move credit it earns. Where
/// it may move is the fleet's own copy of the obstructed layer ([`PatchSlot`]).
pub(crate) struct TurnContext<'a> {
    pub torus: &'a Torus,
    pub ticks: u32,
    pub cfg: &'a Config,
    pub rng: &'a mut SimRng,
    pub phi_de: &'a [f64],
    pub phi_hz: &'a [f64],
    /// phi_de - kappa phi_hz, when the large-world look-ahead made it (fields/ahead.rs).
    pub utility: Option<&'a [f64]>,
    pub coverage: &'a mut Coverage,
    pub moves: &'a mut [u32],
}

impl TurnContext<'_> {
    /// What the greedy turns' unchecked reads rely on (fleet/index.rs): the world, the
    /// fleet's spatial index and the fields have the same number of patches. Every patch
    /// index a turn reads at comes from the world's tables or from a carrier's patch, all
    /// below that number ([`Torus`]). Checked once per call into the turns.
    fn check_sizes(&self, fleet: &Fleet) {
        fleet.check_world(self.torus);
        let n = self.torus.num_patches();
        let same = self.phi_de.len() == n && self.phi_hz.len() == n && self.utility.is_none_or(|u| u.len() == n);
        assert!(same, "the turns' world has {n} patches, its fields another size");
    }
}

/// A patch's entry in the spatial index: the head of the singly linked list of the
/// carriers on it, their count, and whether the patch is obstructed (blocked, or a wall),
/// side by side: a turn reads all three of the same patches, in a large world from one
/// line of memory instead of three arrays' lines.
#[derive(Debug, Clone, Copy)]
#[repr(C)]
pub(crate) struct PatchSlot {
    pub head: u32,
    /// The count of carriers on the patch, and [`PatchSlot::OBSTRUCTED`] (a count never
    /// reaches it: the memory check refuses 2^31 carriers long before).
    bits: u32,
}

impl PatchSlot {
    const OBSTRUCTED: u32 = 1 << 31;
    const EMPTY: PatchSlot = PatchSlot { head: NONE, bits: 0 };

    /// The number of carriers on the patch.
    #[inline(always)]
    pub fn count(self) -> u32 {
        self.bits & !Self::OBSTRUCTED
    }

    /// Whether a carrier may not enter the patch: the turn's copy of the obstructed layer
    /// ([`Fleet::set_obstructed`]).
    #[inline(always)]
    pub fn is_obstructed(self) -> bool {
        self.bits & Self::OBSTRUCTED != 0
    }
}

/// The carriers and their spatial index: per patch, the head of a singly linked list of
/// the carriers on it, and the count of them.
#[derive(Debug, Clone)]
pub struct Fleet {
    pub(crate) carriers: Vec<Carrier>,
    /// Per patch, the first carrier on it, the number of them and the obstructed bit.
    pub(crate) patches: Vec<PatchSlot>,
    /// This tick's turn order (SPEC 6.4).
    pub(crate) order: Vec<u32>,
    /// The plan of that order's shuffle, for this many carriers (src/shuffle.rs).
    order_shuffle: Shuffle,
    turns: Turns,
    /// `[failures]`: which carriers are down, their move periods, the failure stream.
    pub(crate) failures: Option<Failures>,
    /// `[battery]`: charge and the way home.
    pub(crate) battery: Option<Battery>,
    /// `[sensing]`: the controller's imperfect sensing and its stream.
    sensor: Option<(Sensor, SimRng)>,
    /// A large world's turn plans (fleet/plan.rs), reused from tick to tick.
    plans: plan::Plans,
}

impl Fleet {
    /// An empty fleet for `cfg` on a world of `num_patches` patches.
    /// The scenario state of `[failures]`, `[battery]` and `[sensing]` is set up for run
    /// `seed`; `stations` are the battery's station patches.
    pub fn new(cfg: &Config, num_patches: usize, seed: u64, stations: Vec<u32>) -> Fleet {
        let c = cfg.num_carriers as usize;
        let failures = cfg.failures.as_ref().map(|f| Failures::new(f, c, seed));
        let battery = cfg.battery.as_ref().map(|b| Battery::new(b, c, num_patches, stations));
        let sensor = Sensor::of(cfg).map(|s| (s, stream(seed, Stream::Sensing)));
        Fleet {
            failures,
            battery,
            sensor,
            plans: plan::Plans::default(),
            carriers: Vec::with_capacity(c),
            patches: vec![PatchSlot::EMPTY; num_patches],
            order: (0..c as u32).collect(),
            order_shuffle: Shuffle::new(c),
            turns: Turns {
                sidestep_right: Turn::degrees(cfg.sidestep_deg),
                sidestep_left: Turn::degrees(-cfg.sidestep_deg),
                wander: [-90.0, -45.0, 45.0, 90.0].map(Turn::degrees),
            },
        }
    }

    /// Place every carrier (SPEC 3.4): heading uniform in {0..359}, then a uniform point
    /// by rejection, on a free patch and more than 1.0 from every placed carrier (and,
    /// with `carriers_start_at_origin`, from the origin while others still wait there).
    pub fn place(&mut self, cfg: &Config, torus: &Torus, blocked: &[bool], rng: &mut SimRng) -> Result<()> {
        let c = cfg.num_carriers as usize;
        let (w, h) = (torus.width as f64, torus.height as f64);
        let (lo_x, lo_y) = (torus.min_pxcor as f64 - 0.5, torus.min_pycor as f64 - 0.5);
        const MAX_ATTEMPTS: u32 = 1_000_000;
        for k in 0..c {
            let (hx, hy) = (rng.random_range(0..360u32) as f64).to_radians().sin_cos();
            let unplaced_at_origin = cfg.carriers_start_at_origin && k + 1 < c;
            let mut attempts = 0;
            let (x, y) = loop {
                attempts += 1;
                if attempts > MAX_ATTEMPTS {
                    return Err(Error::Setup(format!(
                        "could not place carrier {k} of {c} on a free patch 1.0 away from the others after {MAX_ATTEMPTS} tries; lower num_carriers or hazard"
                    )));
                }
                let x = lo_x + rng.random::<f64>() * w;
                let y = lo_y + rng.random::<f64>() * h;
                if blocked[torus.patch_of(x, y)] {
                    continue;
                }
                if unplaced_at_origin && torus.distance(x, y, 0.0, 0.0) <= 1.0 {
                    continue;
                }
                if self.any_carrier_within(torus, x, y, 1.0, NONE) {
                    continue;
                }
                break (x, y);
            };
            self.carriers.push(Carrier { x, y, hx, hy, energy: 0, patch: NONE, next: NONE });
            self.link(k, torus.patch_of(x, y));
        }
        Ok(())
    }

    /// See [`crate::pages`].
    pub(crate) fn advise_huge_pages(&self) {
        use crate::pages::advise_huge;
        advise_huge(&self.carriers);
        advise_huge(&self.patches);
        advise_huge(&self.order);
    }

    /// A fresh random turn order (SPEC 6.4).
    pub(crate) fn shuffle_order(&mut self, rng: &mut SimRng) {
        self.order_shuffle.shuffle(&mut self.order, rng);
    }

    // ---- motion (SPEC 7) -------------------------------------------------------

    /// Advance carrier `i` one unit along its heading if the patch ahead is not blocked.
    /// Inlined into each turn: a call here cost the paper sweep 4% of its time on a Zen 3
    /// host, though inlining adds instructions (docs/benchmarks-history.md, fifteenth session).
    #[inline(always)]
    fn advance_if_free(&mut self, i: usize, cx: &mut TurnContext<'_>) {
        let c = self.carriers[i];
        let (nx, ny) = cx.torus.wrap_point(c.x + c.hx, c.y + c.hy);
        let p = cx.torus.patch_of(nx, ny);
        if self.patches[p].is_obstructed() {
            return;
        }
        let c = &mut self.carriers[i];
        c.x = nx;
        c.y = ny;
        c.energy += 1;
        cx.moves[i] += 1;
        if let Some(b) = &mut self.battery {
            b.spend_move(i);
        }
        if p as u32 != self.carriers[i].patch {
            self.unlink(i);
            self.link(i, p);
        }
    }

    fn turn(&mut self, i: usize, t: Turn) {
        let c = &mut self.carriers[i];
        (c.hx, c.hy) = t.apply(c.hx, c.hy);
    }

    fn sidestep(&mut self, i: usize, cx: &mut TurnContext<'_>) {
        let turn = if cx.rng.random::<bool>() { self.turns.sidestep_right } else { self.turns.sidestep_left };
        self.turn(i, turn);
        self.advance_if_free(i, cx);
    }

    /// Turn one of -90, -45, 45, 90 degrees at random and advance if free (SPEC 7.5).
    fn wander_move(&mut self, i: usize, cx: &mut TurnContext<'_>) {
        let t = self.turns.wander[cx.rng.random_range(0..4)];
        self.turn(i, t);
        self.advance_if_free(i, cx);
    }

    /// Face the centre of `patch` and advance one unit if the patch ahead is free (SPEC 7.4).
    fn move_toward(&mut self, i: usize, patch: usize, cx: &mut TurnContext<'_>) {
        let (px, py) = cx.torus.coords(patch);
        let c = &mut self.carriers[i];
        let (dx, dy) = cx.torus.displacement(c.x, c.y, px as f64, py as f64);
        let d2 = dx * dx + dy * dy;
        // At the centre itself NetLogo's `face` leaves the heading unchanged.
        if d2 > 0.0 {
            let inv = 1.0 / d2.sqrt();
            (c.hx, c.hy) = (dx * inv, dy * inv);
        }
        self.advance_if_free(i, cx);
    }

    /// Every carrier's greedy turn in this tick's order (SPEC 6.4, 7); in a large world
    /// (`prefetch`) each turn first prefetches what the coming turns will read.
    pub(crate) fn greedy_turns(&mut self, cx: &mut TurnContext<'_>, prefetch: bool) {
        cx.check_sizes(self);
        let sep = Separation::new(cx.torus, cx.cfg.separation_radius);
        if prefetch {
            if !self.has_turn_rules() {
                // SPEC 7.1's coverage bumps, all before the moves: each carrier's patch at
                // its turn is its patch now (only its own turn moves it), and the counts
                // do not depend on the order of the bumps. A turn then reads no table
                // for it, one line fewer from memory (Fleet::begin_turn skips the bump).
                cx.coverage.bump_each(cx.torus, self.carriers.iter().map(|c| c.patch));
            }
            let mut blocks = index::BlocksAhead::new(cx.torus, self);
            for k in 0..self.order.len() {
                // SAFETY: the sizes are checked above; the blocks are the world's blocks of
                // the carriers' patches (BlocksAhead).
                unsafe {
                    self.prefetch_turn(k, cx, &mut blocks);
                    self.greedy_turn_in(self.order[k] as usize, cx, &sep, Some(blocks.of(k)));
                }
            }
        } else {
            for k in 0..self.order.len() {
                // SAFETY: the sizes are checked above.
                unsafe { self.greedy_turn_in(self.order[k] as usize, cx, &sep, None) };
            }
        }
    }

    /// The greedy X-SYCON controller's turn for carrier `i` (SPEC 7).
    pub(crate) fn greedy_turn(&mut self, i: usize, cx: &mut TurnContext<'_>) {
        cx.check_sizes(self);
        let sep = Separation::new(cx.torus, cx.cfg.separation_radius);
        // SAFETY: the sizes are checked above.
        unsafe { self.greedy_turn_in(i, cx, &sep, None) };
    }

    /// [`Fleet::greedy_turn`], in a large world (src/scale.rs) with the carrier's 3 x 3
    /// block computed ahead (`block`, [`Fleet::greedy_turns`]) instead of looked up: its
    /// von Neumann neighbours are four of the block's patches, so the same patches either
    /// way. A large world's turns also had their coverage bumps made before the moves and
    /// read the utility the look-ahead made.
    ///
    /// # Safety
    ///
    /// `cx` passed [`TurnContext::check_sizes`] with this fleet, and `block`, if given, is
    /// the world's 3 x 3 block of carrier `i`'s patch (`Torus::block9_of`).
    #[inline(always)]
    unsafe fn greedy_turn_in(
        &mut self,
        i: usize,
        cx: &mut TurnContext<'_>,
        sep: &Separation,
        block: Option<&[u32; 9]>,
    ) {
        let large = block.is_some();
        if !self.begin_turn(i, cx, large) {
            return;
        }
        // SAFETY: as this function's.
        if unsafe { self.crowded_in(cx.torus, i, sep, block) } {
            self.sidestep(i, cx);
            return;
        }
        let here = self.carriers[i].patch as usize;
        let (kappa, crowd, noise) = (cx.cfg.kappa, cx.cfg.crowd_penalty, cx.cfg.tie_noise);
        let mut choice = Choice::new();
        let utility = if large { cx.utility } else { None };
        // North, east, south, west: rows y + 1, y, y - 1 of the block (Torus::block9_of).
        let neighbours = match block {
            Some(b) => [b[7], b[5], b[1], b[3]],
            None => cx.torus.neighbours4[here],
        };
        for q in neighbours {
            let patch = q as usize;
            // SAFETY: `patch` is a neighbour from the world's block or table, so below its
            // patch count, the length of the slots and the fields (`check_sizes`). These
            // reads without a bounds check save some 1.5% of the paper run's instructions.
            let slot = unsafe { *self.patches.get_unchecked(patch) };
            if slot.is_obstructed() {
                continue;
            }
            // SPEC 7.3's phi_de - kappa phi_hz, read from the utility the look-ahead made
            // (the same two operations) if there is one.
            let field_part = match (&mut self.sensor, utility) {
                (None, Some(u)) => unsafe { *u.get_unchecked(patch) },
                (None, None) => unsafe { *cx.phi_de.get_unchecked(patch) - kappa * *cx.phi_hz.get_unchecked(patch) },
                (Some((s, rng)), _) => {
                    let (de, hz) = s.sense(cx.phi_de[patch], cx.phi_hz[patch], rng);
                    de - kappa * hz
                }
            };
            choice.consider(field_part, slot.count(), q, crowd, noise, cx.rng);
        }
        self.greedy_move(i, choice.patch, cx);
    }

    /// SPEC 7.4 and 7.5 once the candidate is chosen (`NONE`: there was none).
    #[inline(always)]
    fn greedy_move(&mut self, i: usize, choice: u32, cx: &mut TurnContext<'_>) {
        match choice {
            NONE => {
                if cx.rng.random::<f64>() < cx.cfg.wander_prob {
                    self.wander_move(i, cx);
                }
            }
            q => self.move_toward(i, q as usize, cx),
        }
    }

    /// A policy's action for carrier `i` at its turn.
    pub(crate) fn action_turn(&mut self, i: usize, action: Action, cx: &mut TurnContext<'_>) {
        if !self.begin_turn(i, cx, false) {
            return;
        }
        let here = self.carriers[i].patch as usize;
        match action {
            Action::Stay => {}
            Action::North | Action::East | Action::South | Action::West => {
                let q = cx.torus.neighbours4[here][action as usize - 1] as usize;
                self.move_toward(i, q, cx);
            }
            Action::Sidestep => self.sidestep(i, cx),
            Action::Wander => self.wander_move(i, cx),
        }
    }

    // ---- scenario rules (docs/scenarios.md) -----------------------------------------

    /// The start of carrier `i`'s turn, before it decides: SPEC 7.1's coverage bump, and
    /// the scenario rules that take the turn away. Returns whether the carrier decides.
    /// A failed carrier does nothing (not even the coverage bump: it senses nothing);
    /// a slow carrier off its tick stays; a battery carrier may charge, go home or be
    /// stranded instead. Without those rules a large world's bumps were made before the
    /// moves (`bumped`, [`Fleet::greedy_turns`]).
    #[inline(always)]
    fn begin_turn(&mut self, i: usize, cx: &mut TurnContext<'_>, bumped: bool) -> bool {
        // Without those rules (the paper's model) the turn is only the bump, inlined into
        // every turn; the rules' checks stay out of line.
        if !self.has_turn_rules() {
            if !bumped {
                cx.coverage.bump(self.carriers[i].patch as usize);
            }
            return true;
        }
        self.begin_scenario_turn(i, cx)
    }

    /// Whether `[failures]` or `[battery]` can take a carrier's turn away (and then make
    /// its coverage bump, [`Fleet::begin_scenario_turn`]).
    #[inline(always)]
    fn has_turn_rules(&self) -> bool {
        self.failures.is_some() || self.battery.is_some()
    }

    /// What is `obstructed` now (walls and blocked patches), after the setup and each
    /// hazard event: the turns' copy of it in the spatial index, and (`[battery]`) the way
    /// home around it, where a station itself always counts as reachable.
    pub(crate) fn set_obstructed(&mut self, torus: &Torus, obstructed: &[bool]) {
        for (slot, &o) in self.patches.iter_mut().zip(obstructed) {
            slot.bits = slot.count() | if o { PatchSlot::OBSTRUCTED } else { 0 };
        }
        if let Some(b) = &mut self.battery {
            b.home = crate::map::Map::distances_to(Some(obstructed), torus, &b.stations);
        }
    }
}
