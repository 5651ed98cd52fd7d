//! The carriers (SPEC 3.4 and 7): their state, the spatial index that finds them by
//! patch, placement, motion, the greedy X-SYCON controller and the policy actions.

use crate::config::Config;
use crate::error::{Error, Result};
use crate::metrics::Coverage;
use crate::rng::SimRng;
use crate::torus::{floor_i32, Torus};
use rand::RngExt;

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

/// The fixed turns of SPEC 7, precomputed.
#[derive(Debug, Clone, Copy)]
struct Turns {
    sidestep_right: Turn,
    sidestep_left: Turn,
    wander: [Turn; 4],
}

/// What a carrier's turn reads and writes besides the fleet: the world it senses and
/// moves on, the random stream, the coverage it bumps and the move credit it earns.
pub(crate) struct TurnContext<'a> {
    pub torus: &'a Torus,
    pub cfg: &'a Config,
    pub rng: &'a mut SimRng,
    pub phi_de: &'a [f64],
    pub phi_hz: &'a [f64],
    pub blocked: &'a [bool],
    pub coverage: &'a mut Coverage,
    pub moves: &'a mut [u32],
}

/// The carriers and their spatial index: per patch, the head of a singly linked list of
/// the carriers on it, and the count of them.
#[derive(Debug, Clone)]
pub struct Fleet {
    pub(crate) carriers: Vec<Carrier>,
    patch_head: Vec<u32>,
    next_on_patch: Vec<u32>,
    pub(crate) carrier_patch: Vec<u32>,
    pub(crate) patch_count: Vec<u32>,
    /// This tick's turn order (SPEC 6.4).
    pub(crate) order: Vec<u32>,
    turns: Turns,
}

impl Fleet {
    /// An empty fleet for `cfg` on a world of `num_patches` patches.
    pub fn new(cfg: &Config, num_patches: usize) -> Fleet {
        let c = cfg.num_carriers as usize;
        Fleet {
            carriers: Vec::with_capacity(c),
            patch_head: vec![NONE; num_patches],
            next_on_patch: vec![NONE; c],
            carrier_patch: vec![NONE; c],
            patch_count: vec![0; num_patches],
            order: (0..c as u32).collect(),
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
            self.carriers.push(Carrier { x, y, hx, hy, energy: 0 });
            self.link(k, torus.patch_of(x, y));
        }
        Ok(())
    }

    // ---- spatial index -------------------------------------------------------

    pub(crate) fn link(&mut self, carrier: usize, patch: usize) {
        self.next_on_patch[carrier] = self.patch_head[patch];
        self.patch_head[patch] = carrier as u32;
        self.carrier_patch[carrier] = patch as u32;
        self.patch_count[patch] += 1;
    }

    pub(crate) fn unlink(&mut self, carrier: usize) {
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
    pub(crate) fn visit_within(
        &self,
        torus: &Torus,
        x: f64,
        y: f64,
        radius: f64,
        mut f: impl FnMut(u32) -> bool,
    ) -> bool {
        let r2 = radius * radius;
        let mut check = |j: u32| {
            let c = &self.carriers[j as usize];
            torus.distance_sq(x, y, c.x, c.y) <= r2 && f(j)
        };
        match torus.patch_box(x, y, radius) {
            // The common case (separation checks): the box lies within the 3 x 3 block
            // around the point's patch, whose indices are precomputed.
            Some((lo_x, hi_x, lo_y, hi_y))
                if hi_x - lo_x <= 2 && hi_y - lo_y <= 2 && torus.width >= 3 && torus.height >= 3 =>
            {
                let (px, py) = (floor_i32(x + 0.5), floor_i32(y + 0.5));
                let block = &torus.block9[torus.index(px, py)];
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
                        let mut j = self.patch_head[torus.index(px, py)];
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

    fn any_carrier_within(&self, torus: &Torus, x: f64, y: f64, radius: f64, exclude: u32) -> bool {
        self.visit_within(torus, x, y, radius, |j| j != exclude)
    }

    /// Whether another carrier is within `radius` of carrier `i` (distance <=).
    pub fn crowded(&self, torus: &Torus, i: usize, radius: f64) -> bool {
        let c = &self.carriers[i];
        self.any_carrier_within(torus, c.x, c.y, radius, i as u32)
    }

    /// A fresh random turn order (SPEC 6.4).
    pub(crate) fn shuffle_order(&mut self, rng: &mut SimRng) {
        use rand::seq::SliceRandom;
        self.order.shuffle(rng);
    }

    // ---- motion (SPEC 7) -------------------------------------------------------

    /// Advance carrier `i` one unit along its heading if the patch ahead is not blocked.
    fn advance_if_free(&mut self, i: usize, cx: &mut TurnContext<'_>) {
        let c = self.carriers[i];
        let (nx, ny) = cx.torus.wrap_point(c.x + c.hx, c.y + c.hy);
        let p = cx.torus.patch_of(nx, ny);
        if cx.blocked[p] {
            return;
        }
        let c = &mut self.carriers[i];
        c.x = nx;
        c.y = ny;
        c.energy += 1;
        cx.moves[i] += 1;
        if p as u32 != self.carrier_patch[i] {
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

    /// The greedy X-SYCON controller's turn for carrier `i` (SPEC 7).
    pub(crate) fn greedy_turn(&mut self, i: usize, cx: &mut TurnContext<'_>) {
        cx.coverage.bump(self.carrier_patch[i] as usize);
        if self.crowded(cx.torus, i, cx.cfg.separation_radius) {
            self.sidestep(i, cx);
            return;
        }
        let here = self.carrier_patch[i] as usize;
        let (kappa, crowd, noise) = (cx.cfg.kappa, cx.cfg.crowd_penalty, cx.cfg.tie_noise);
        let mut best = f64::NEG_INFINITY;
        let mut choice = None;
        let mut ties = 0u32;
        for q in cx.torus.neighbours4[here] {
            let q = q as usize;
            if cx.blocked[q] {
                continue;
            }
            let jitter = if noise > 0.0 { cx.rng.random::<f64>() * noise } else { 0.0 };
            let u = cx.phi_de[q] - kappa * cx.phi_hz[q] - crowd * self.patch_count[q] as f64 + jitter;
            if u > best {
                best = u;
                choice = Some(q);
                ties = 1;
            } else if u == best {
                // Reservoir choice: each of the tied candidates ends up chosen with equal chance.
                ties += 1;
                if cx.rng.random_range(0..ties) == 0 {
                    choice = Some(q);
                }
            }
        }
        match choice {
            Some(q) => self.move_toward(i, q, cx),
            None => {
                if cx.rng.random::<f64>() < cx.cfg.wander_prob {
                    self.wander_move(i, cx);
                }
            }
        }
    }

    /// A policy's action for carrier `i` at its turn.
    pub(crate) fn action_turn(&mut self, i: usize, action: Action, cx: &mut TurnContext<'_>) {
        cx.coverage.bump(self.carrier_patch[i] as usize);
        let here = self.carrier_patch[i] as usize;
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
}
