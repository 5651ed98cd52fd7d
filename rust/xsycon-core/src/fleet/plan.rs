//! A large world's greedy turns, planned on the second core while the first moves the
//! carriers (src/scale.rs).
//!
//! Part of every greedy turn (SPEC 7) does not depend on the moves before it: a carrier
//! moves only at its own turn, so at its turn it still stands where the moves began, and
//! during the moves nothing writes the obstructed layer or the fields. What a turn reads
//! from those alone is its [`TurnPlan`]: the patches of its 3 x 3 block that the
//! separation check visits, its four von Neumann neighbours and their phi_de - kappa
//! phi_hz (whether a neighbour is open the turn reads beside its count). The tick's turn order is known when the moves begin
//! (SPEC 6.4), so a second thread computes the plans in that order, chunk by chunk, ahead
//! of the turns, which then read them from one sequential stream instead of computing
//! them (some sixty instructions) and fetching the fields' lines themselves.
//!
//! Each chunk of plans is computed by whichever thread claims it first ([`Board`]): the
//! helper, from the front, or the moving thread, when it reaches a chunk nobody claimed (a
//! pool of one thread, or a helper not started yet). A plan is a pure function of what
//! does not change during the moves, so which thread computed it changes no value, and
//! the moving thread never waits for a helper that is not running: it only waits for a
//! chunk the helper has claimed, which the helper finishes without waiting on anything.

use std::sync::atomic::{AtomicU8, Ordering};

use super::index::{
    box_bits, prefetch, prefetch_triple, prefetch_whole_at, Separation, PREFETCH_FAR, PREFETCH_NEAR,
    PREFETCH_NEIGHBOURS,
};
use super::{Choice, Fleet, TurnContext};
use crate::config::Config;
use crate::torus::Torus;

/// Whether a large world's greedy turns under `cfg` are planned: without `[sensing]` (whose
/// readings are drawn at the turn), for a separation radius below a patch on a world at
/// least 3 x 3 (a box within the block). Otherwise the turns prefetch on their own
/// ([`Fleet::greedy_turns`]). The scenario rules that act at a turn (`[failures]`,
/// `[battery]`) run first in a planned turn as in any other; a carrier that then decides
/// as usual reads its plan.
pub(crate) fn turns_are_planned(cfg: &Config) -> bool {
    let (w, h) = (cfg.world_width as usize, cfg.world_height as usize);
    cfg.sensing.is_none() && Separation::boxed(cfg.separation_radius, w, h)
}

/// Turns planned per chunk: a claim per chunk is an atomic operation, and the moving
/// thread waits at most one chunk's computing at the start.
const CHUNK: usize = 256;

/// How many turns ahead the moving thread prefetches a plan.
const PREFETCH_PLAN: usize = 32;

/// What a carrier's greedy turn reads from the world as the moves began.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct TurnPlan {
    /// The 3 x 3 block of the carrier's patch (`Torus::block9_of`): its patch is
    /// `block[4]`, its von Neumann neighbours N, E, S, W are `block[7]`, `[5]`, `[1]`, `[3]`.
    pub block: [u32; 9],
    /// The patches of the block that can hold a carrier within the separation radius of it
    /// ([`Separation::block_box`]), as bits of the block ([`box_bits`]).
    pub near: u16,
    /// phi_de - kappa phi_hz on each neighbour.
    pub utility: [f64; 4],
}

impl TurnPlan {
    /// Its von Neumann neighbours N, E, S, W.
    #[inline(always)]
    pub fn neighbours(&self) -> [u32; 4] {
        let b = &self.block;
        [b[7], b[5], b[1], b[3]]
    }
}

/// Bytes a large world holds per carrier for its turn's plan and where it stands
/// (src/memory.rs).
pub(crate) const BYTES_PER_PLANNED_CARRIER: usize = std::mem::size_of::<TurnPlan>() + std::mem::size_of::<Start>();

/// Where a carrier stands as the moves begin: what its plan is computed from.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Start {
    pub x: f64,
    pub y: f64,
    pub patch: u32,
}

/// The two fields a plan reads, and kappa (SPEC 7.3's phi_de - kappa phi_hz).
#[derive(Clone, Copy)]
pub(crate) struct FieldPart<'a> {
    phi_de: &'a [f64],
    phi_hz: &'a [f64],
    kappa: f64,
}

impl FieldPart<'_> {
    /// phi_de - kappa phi_hz at `patch`, the turn's own expression.
    ///
    /// # Safety
    ///
    /// `patch` is below the fields' length.
    #[inline(always)]
    unsafe fn at(&self, patch: usize) -> f64 {
        // SAFETY: by this function's contract.
        unsafe { *self.phi_de.get_unchecked(patch) - self.kappa * *self.phi_hz.get_unchecked(patch) }
    }

    /// Prefetch the field lines of `patch`'s row, and those of the patches above and below.
    #[inline(always)]
    fn prefetch_around(&self, patch: usize, south: usize, north: usize) {
        for v in [self.phi_de, self.phi_hz] {
            prefetch(v, south);
            prefetch(v, north);
            prefetch_triple(v, patch);
        }
    }
}

/// What the plans are computed from, unchanged during the moves.
#[derive(Clone, Copy)]
pub(crate) struct PlanInputs<'a> {
    torus: &'a Torus,
    sep: &'a Separation,
    order: &'a [u32],
    start: &'a [Start],
    field: FieldPart<'a>,
}

impl<'a> PlanInputs<'a> {
    /// The inputs of a tick's plans; checks that the fields are the world's size (what the
    /// plans' unchecked reads of them rely on).
    pub(crate) fn new(
        torus: &'a Torus,
        sep: &'a Separation,
        order: &'a [u32],
        start: &'a [Start],
        field: FieldPart<'a>,
    ) -> PlanInputs<'a> {
        let n = torus.num_patches();
        let sized = field.phi_de.len() == n && field.phi_hz.len() == n;
        assert!(sized, "the plans' world has {n} patches, its fields another size");
        PlanInputs { torus, sep, order, start, field }
    }

    /// The plans of turns `turns` into `out`, prefetching what the coming turns' plans read.
    /// Each block is computed once, for the prefetch eight turns ahead, and written into
    /// its plan then (the first turns' blocks before the loop; a prefetch past the chunk's
    /// end computes one the next chunk computes again).
    fn plan_into(&self, turns: std::ops::Range<usize>, out: &mut [TurnPlan]) {
        const FAR: usize = 16;
        const NEAR: usize = 8;
        let (order, start, end) = (self.order, self.start, self.order.len());
        let block_of = |k: usize| self.torus.block9_of(start[order[k] as usize].patch as usize);
        for (j, plan) in out.iter_mut().enumerate().take(NEAR) {
            plan.block = block_of(turns.start + j);
        }
        for (j, k) in turns.enumerate() {
            if k + FAR < end {
                prefetch(start, order[k + FAR] as usize);
            }
            if k + NEAR < end {
                let b = match out.get_mut(j + NEAR) {
                    Some(ahead) => {
                        ahead.block = block_of(k + NEAR);
                        &ahead.block
                    }
                    None => &block_of(k + NEAR),
                };
                self.field.prefetch_around(b[4] as usize, b[1] as usize, b[7] as usize);
            }
            let s = start[order[k] as usize];
            let plan = &mut out[j];
            let (columns, rows) = self.sep.block_box(s.x, s.y).expect("planned turns have a radius below one patch");
            plan.near = box_bits(columns, rows) as u16;
            let neighbours = plan.neighbours();
            for (u, q) in plan.utility.iter_mut().zip(neighbours) {
                // SAFETY: a patch of the world's block, below its patch count, the fields'
                // length (checked in PlanInputs::new).
                *u = unsafe { self.field.at(q as usize) };
            }
        }
    }
}

/// A chunk's state in the [`Board`]: free, being computed, done, or abandoned by a panic
/// (which the moving thread then raises instead of waiting for ever).
const FREE: u8 = 0;
const CLAIMED: u8 = 1;
const DONE: u8 = 2;
const POISONED: u8 = 3;

/// Marks a chunk abandoned if its computing unwinds.
struct PoisonOnPanic<'a>(&'a AtomicU8);

impl Drop for PoisonOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.store(POISONED, Ordering::Release);
        }
    }
}

/// The plans of a tick's turns and who computes which chunk of them.
#[derive(Debug, Default)]
pub(crate) struct Plans {
    /// Where each carrier stands as the moves begin, by carrier.
    pub start: Vec<Start>,
    /// The plan of each turn, in turn order.
    plans: Vec<TurnPlan>,
    /// Each chunk's state.
    states: Vec<AtomicU8>,
}

impl Clone for Plans {
    /// Scratch, refilled at every tick's moves: a copy starts empty.
    fn clone(&self) -> Plans {
        Plans::default()
    }
}

/// The plans of a tick's turns, shared by the moving thread and the helper: each chunk is
/// written by the one thread that claimed it, and read (by the moving thread) only once
/// it is done.
pub(crate) struct Board<'a> {
    plans: *mut TurnPlan,
    len: usize,
    states: &'a [AtomicU8],
    /// The board borrows the plans it points into.
    _plans: std::marker::PhantomData<&'a mut [TurnPlan]>,
}

// SAFETY: a chunk of `plans` is written only by the thread whose claim of it succeeded,
// and read only after its state is DONE (stored with Release after the writes, loaded
// with Acquire before the reads); `Plans` outlives the board, which borrows it.
unsafe impl Sync for Board<'_> {}
unsafe impl Send for Board<'_> {}

impl Board<'_> {
    /// The board of `turns` plans in `plans`, every chunk free (`states`, reused).
    fn new<'a>(plans: &'a mut Vec<TurnPlan>, states: &'a mut Vec<AtomicU8>, turns: usize) -> Board<'a> {
        plans.resize(turns, TurnPlan::default());
        let chunks = turns.div_ceil(CHUNK);
        states.resize_with(chunks, || AtomicU8::new(FREE));
        for s in &states[..chunks] {
            s.store(FREE, Ordering::Relaxed);
        }
        Board { plans: plans.as_mut_ptr(), len: turns, states: &states[..chunks], _plans: std::marker::PhantomData }
    }

    /// Claim chunk `c` for this thread; whether the claim succeeded.
    fn claim(&self, c: usize) -> bool {
        self.states[c].compare_exchange(FREE, CLAIMED, Ordering::Acquire, Ordering::Relaxed).is_ok()
    }

    /// Compute chunk `c` (claimed by this thread) and mark it done.
    fn compute(&self, c: usize, inputs: &PlanInputs<'_>) {
        let turns = c * CHUNK..((c + 1) * CHUNK).min(self.len);
        // SAFETY: the claim makes this thread the chunk's only writer, and nobody reads it
        // before it is DONE; the range lies within the `len` plans.
        let out = unsafe { std::slice::from_raw_parts_mut(self.plans.add(turns.start), turns.len()) };
        let _poison = PoisonOnPanic(&self.states[c]);
        inputs.plan_into(turns, out);
        self.states[c].store(DONE, Ordering::Release);
    }

    /// The helper: compute every chunk nobody claimed yet, from the front.
    pub(crate) fn produce(&self, inputs: &PlanInputs<'_>) {
        for c in 0..self.states.len() {
            if self.claim(c) {
                self.compute(c, inputs);
            }
        }
    }

    /// The moving thread, before it reads plans from turn `from` on (a chunk's start): make
    /// that chunk done, computing it here if nobody claimed it. Returns the end of the chunk.
    pub(crate) fn acquire(&self, from: usize, inputs: &PlanInputs<'_>) -> usize {
        let c = from / CHUNK;
        if self.claim(c) {
            self.compute(c, inputs);
        } else {
            // The helper claimed it and is computing it now (some microseconds), unless its
            // thread was descheduled: then give the core back now and then.
            let mut spins = 0u32;
            while self.states[c].load(Ordering::Acquire) != DONE {
                assert!(
                    self.states[c].load(Ordering::Relaxed) != POISONED,
                    "planning turns on the other thread panicked"
                );
                spins += 1;
                if spins.is_multiple_of(4096) {
                    std::thread::yield_now();
                } else {
                    std::hint::spin_loop();
                }
            }
        }
        ((c + 1) * CHUNK).min(self.len)
    }

    /// Prefetch the plan of turn `k` (both lines it may span), in a chunk that is done: the
    /// helper wrote it on the other core, whose cache the lines then come from (at the
    /// turn itself that transfer was a sixth of the moving thread's stalls on an Intel
    /// host, docs/benchmarks-history.md, seventeenth session).
    #[inline(always)]
    fn prefetch(&self, k: usize) {
        prefetch_whole_at(self.plans.wrapping_add(k));
    }

    /// The plan of turn `k`.
    ///
    /// # Safety
    ///
    /// `k` lies in a chunk [`Board::acquire`] returned past, so the chunk is done.
    #[inline(always)]
    pub(crate) unsafe fn get(&self, k: usize) -> &TurnPlan {
        debug_assert!(k < self.len);
        debug_assert!(self.states[k / CHUNK].load(Ordering::Relaxed) == DONE);
        // SAFETY: by the contract, written and no longer written.
        unsafe { &*self.plans.add(k) }
    }
}

impl Fleet {
    /// A fresh turn order (SPEC 6.4) and every carrier's greedy turn in it, in a large
    /// world, with `then` run on the second thread once it has planned them (if
    /// [`turns_are_planned`]; otherwise the turns prefetch on their own).
    pub(crate) fn large_world_turns(&mut self, cx: &mut TurnContext<'_>, then: impl FnOnce() + Send) {
        cx.check_sizes(self);
        let sep = Separation::new(cx.torus, cx.cfg.separation_radius);
        if !turns_are_planned(cx.cfg) {
            let moves = || {
                self.shuffle_order(cx.rng);
                self.greedy_turns(cx, true)
            };
            rayon::join(moves, then);
            return;
        }
        debug_assert!(sep.has_box());
        // The turn order (SPEC 6.4) and, at the same time, where each carrier stands (its
        // patch and position at its turn) and SPEC 7.1's coverage bumps, all before the
        // moves (as in Fleet::greedy_turns) unless a scenario rule can take a turn away
        // (then each turn makes its own, Fleet::begin_turn).
        let bump_ahead = !self.has_turn_rules();
        let mut plans = std::mem::take(&mut self.plans);
        let (torus, rng, coverage) = (cx.torus, &mut *cx.rng, &mut *cx.coverage);
        let (carriers, order, order_shuffle) = (&self.carriers, &mut self.order, &self.order_shuffle);
        let start = &mut plans.start;
        rayon::join(
            || order_shuffle.shuffle(order, rng),
            || {
                start.clear();
                start.extend(carriers.iter().map(|c| Start { x: c.x, y: c.y, patch: c.patch }));
                if bump_ahead {
                    coverage.bump_each(torus, start.iter().map(|s| s.patch));
                }
            },
        );
        // The order does not change during the moves: the second thread reads it too.
        let order = std::mem::take(&mut self.order);
        // The look-ahead makes no utility for planned turns (scale::look_ahead_makes_utility):
        // the plans read the two fields.
        debug_assert!(cx.utility.is_none());
        let field = FieldPart { phi_de: cx.phi_de, phi_hz: cx.phi_hz, kappa: cx.cfg.kappa };
        {
            let Plans { start, plans, states } = &mut plans;
            let inputs = PlanInputs::new(cx.torus, &sep, &order, start, field);
            let board = Board::new(plans, states, order.len());
            rayon::join(
                || self.planned_turns(cx, &inputs, &board),
                || {
                    board.produce(&inputs);
                    then();
                },
            );
        }
        self.order = order;
        self.plans = plans;
    }

    /// The turns of [`Fleet::large_world_turns`], reading their plans from `board`:
    /// compiled for AVX2 too, for a CPU that has it (the separation check's occupancy of a
    /// block as one gather, [`super::index::occupancy_avx2`]; the same bits either way).
    fn planned_turns(&mut self, cx: &mut TurnContext<'_>, inputs: &PlanInputs<'_>, board: &Board<'_>) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { self.planned_turns_avx2(cx, inputs, board) };
        }
        self.planned_turns_with::<false>(cx, inputs, board)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn planned_turns_avx2(&mut self, cx: &mut TurnContext<'_>, inputs: &PlanInputs<'_>, board: &Board<'_>) {
        self.planned_turns_with::<true>(cx, inputs, board)
    }

    /// [`Fleet::planned_turns`], with the occupancy gathered by AVX2 (`GATHER`, only on a CPU
    /// that has it) or read head by head.
    #[inline(always)]
    fn planned_turns_with<const GATHER: bool>(
        &mut self,
        cx: &mut TurnContext<'_>,
        inputs: &PlanInputs<'_>,
        board: &Board<'_>,
    ) {
        let order = inputs.order;
        let (sep, n) = (inputs.sep, order.len());
        // Plans of turns below `ready` are done.
        let mut ready = 0;
        for k in 0..n {
            if k + PREFETCH_PLAN >= ready && ready < n {
                ready = board.acquire(ready, inputs);
            }
            if k + PREFETCH_PLAN < n {
                board.prefetch(k + PREFETCH_PLAN);
            }
            // SAFETY: turns up to k + PREFETCH_PLAN (or the last) are below `ready`; the
            // sizes were checked (`TurnContext::check_sizes`).
            unsafe {
                self.prefetch_planned(k, order, board, cx);
                self.planned_turn::<GATHER>(order[k] as usize, board.get(k), cx, sep);
            }
        }
    }

    /// Before turn `k`: prefetch the carrier of turn k + PREFETCH_FAR with its move counter,
    /// the rows of the spatial index around the carrier of turn k + PREFETCH_NEAR (the
    /// heads its separation check reads, the counts and obstructed bits of its neighbours),
    /// and the first carrier on each patch of the block of turn k + PREFETCH_NEIGHBOURS.
    ///
    /// # Safety
    ///
    /// The plans of those turns are done; the world has as many patches as the index.
    #[inline(always)]
    unsafe fn prefetch_planned(&self, k: usize, order: &[u32], board: &Board<'_>, cx: &TurnContext<'_>) {
        if let Some(&j) = order.get(k + PREFETCH_FAR) {
            self.prefetch_carrier(j, cx.moves);
        }
        if k + PREFETCH_NEAR < order.len() {
            // SAFETY: by this function's contract.
            self.prefetch_slot_rows(&unsafe { board.get(k + PREFETCH_NEAR) }.block);
        }
        if let Some(&j) = order.get(k + PREFETCH_NEIGHBOURS) {
            // SAFETY: by this function's contract (a plan's block is the world's).
            unsafe { self.prefetch_listed(&board.get(k + PREFETCH_NEIGHBOURS).block, j) };
        }
    }

    /// [`Fleet::greedy_turn`] for carrier `i` with its plan: the same scenario rules first,
    /// then the same separation check on the same patches, the same candidates in the same
    /// order with the same utilities and draws. Without those rules its coverage bump was
    /// made before the moves.
    ///
    /// # Safety
    ///
    /// `plan` is carrier `i`'s, for this world, which has as many patches as the index;
    /// with `GATHER` the CPU has AVX2.
    #[inline(always)]
    unsafe fn planned_turn<const GATHER: bool>(
        &mut self,
        i: usize,
        plan: &TurnPlan,
        cx: &mut TurnContext<'_>,
        sep: &Separation,
    ) {
        if !self.begin_turn(i, cx, true) {
            return;
        }
        let c = &self.carriers[i];
        let here = plan.block[4] as usize;
        debug_assert_eq!(here, c.patch as usize);
        // SAFETY: the block is the world's (the contract), and with GATHER the CPU has AVX2.
        let occupancy = unsafe {
            #[cfg(target_arch = "x86_64")]
            if GATHER {
                super::index::occupancy_avx2(&self.patches, &plan.block)
            } else {
                self.occupancy_of(&plan.block)
            }
            #[cfg(not(target_arch = "x86_64"))]
            self.occupancy_of(&plan.block)
        };
        let occupied = occupancy & plan.near as u32;
        if self.any_in_occupied(cx.torus, here, &plan.block, occupied, c.x, c.y, sep.r2, i as u32) {
            self.sidestep(i, cx);
            return;
        }
        let (crowd, noise) = (cx.cfg.crowd_penalty, cx.cfg.tie_noise);
        let mut choice = Choice::new();
        for (q, u) in plan.neighbours().into_iter().zip(plan.utility) {
            // SAFETY: a neighbour from the world's block, below the index's length.
            let slot = unsafe { *self.patches.get_unchecked(q as usize) };
            if slot.is_obstructed() {
                continue;
            }
            choice.consider(u, slot.count(), q, crowd, noise, cx.rng);
        }
        self.greedy_move(i, choice.patch, cx);
    }
}
