//! The fleet's spatial index (SPEC 7.2's separation check, 8.1's carriers near a demand):
//! per patch, a singly linked list of the carriers on it and their count; and, for large
//! worlds, the prefetch of what the coming turns will read from it (src/scale.rs).

use super::{Carrier, Fleet, TurnContext, NONE};
use crate::torus::{floor_i32, Torus};

/// How many turns ahead the carrier's own data, then its neighbourhood, is prefetched.
pub(super) const PREFETCH_FAR: usize = 16;
pub(super) const PREFETCH_NEAR: usize = 8;
pub(super) const PREFETCH_NEIGHBOURS: usize = 4;

/// Ask the CPU to bring the cache line of `v[i]` closer. A hint only: it never faults and
/// changes no value, so results are the same with and without it. The address is formed,
/// never read, so it takes no bounds check (a turn makes some twenty prefetches).
#[inline(always)]
pub(super) fn prefetch<T>(v: &[T], i: usize) {
    prefetch_address(v.as_ptr().wrapping_add(i));
}

/// Prefetch the lines of `v[i - 1]` to `v[i + 1]` (a patch and its left and right
/// neighbours: every third to eighth such triple crosses a line). Only addresses are
/// formed, never read, so the ends may lie outside `v` (a prefetch never faults).
#[inline(always)]
pub(super) fn prefetch_triple<T>(v: &[T], i: usize) {
    let at = v.as_ptr().wrapping_add(i);
    prefetch_address(at.wrapping_sub(1));
    prefetch_address(at.wrapping_add(1));
}

/// Prefetch both lines `v[i]` may span (as [`prefetch`], no bounds check).
#[inline(always)]
fn prefetch_whole<T>(v: &[T], i: usize) {
    prefetch_whole_at(v.as_ptr().wrapping_add(i));
}

/// Prefetch both lines the `T` at `at` may span. Only the addresses are formed.
#[inline(always)]
pub(super) fn prefetch_whole_at<T>(at: *const T) {
    let at = at as *const u8;
    prefetch_address(at);
    prefetch_address(at.wrapping_add(std::mem::size_of::<T>() - 1));
}

#[inline(always)]
fn prefetch_address<T>(at: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch reads nothing architecturally and never faults, whatever the
    // address.
    unsafe {
        std::arch::x86_64::_mm_prefetch(at as *const i8, std::arch::x86_64::_MM_HINT_T0)
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = at;
}

/// SPEC 7.2's separation check for one radius in one world, with what does not depend on
/// the carrier computed once: a tick's turns share it instead of each recomputing it
/// (some ten instructions of every turn).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Separation {
    radius: f64,
    pub(super) r2: f64,
    /// For a radius below one patch (and worlds at least 3 wide and high): the offsets
    /// within a patch below and above which a point is within the radius of the left
    /// (lower) and right (upper) neighbour, see [`Separation::block_box`].
    sides: Option<(f64, f64)>,
}

impl Separation {
    pub(crate) fn new(torus: &Torus, radius: f64) -> Separation {
        // Taken a hair early, which can only add a patch whose carriers then fail the
        // distance test.
        const HAIR: f64 = 1e-9;
        let sides =
            Self::boxed(radius, torus.width, torus.height).then_some((radius - 0.5 + HAIR, 0.5 - radius - HAIR));
        Separation { radius, r2: radius * radius, sides }
    }

    /// Whether the check visits a box within the 3 x 3 block ([`Separation::block_box`]).
    pub(super) fn has_box(&self) -> bool {
        self.sides.is_some()
    }

    /// Whether the check for `radius` on a `width` x `height` world has a box: a radius
    /// below one patch, on a world at least 3 wide and high.
    pub(super) fn boxed(radius: f64, width: usize, height: usize) -> bool {
        (0.0..1.0).contains(&radius) && width >= 3 && height >= 3
    }

    /// For a radius below one patch: the columns and rows (bits 0, 1, 2 for offsets -1, 0,
    /// +1) of the 3 x 3 block around (x, y)'s patch that can hold a point within the radius
    /// of it: the patch and, on each axis, the neighbour on the side the point is within
    /// the radius of. None for larger radii and worlds narrower than 3.
    #[inline(always)]
    pub(super) fn block_box(&self, x: f64, y: f64) -> Option<(u32, u32)> {
        let (lo, hi) = self.sides?;
        // From the offset f within [-0.5, 0.5) of the patch centre.
        let side = |v: f64| {
            let f = v - floor_i32(v + 0.5) as f64;
            2 | (f < lo) as u32 | ((f > hi) as u32) << 2
        };
        Some((side(x), side(y)))
    }
}

/// The bits of a 3 x 3 block (bit (dy + 1) * 3 + dx + 1 for the patch at offset (dx, dy))
/// in the given `columns` and `rows` (bits dx + 1 and dy + 1, [`Separation::block_box`]):
/// the rows' bits spread to 0, 3 and 6 make `columns * rows` the box's bits.
#[inline(always)]
pub(super) fn box_bits(columns: u32, rows: u32) -> u32 {
    columns * ((rows & 1) | (rows & 2) << 2 | (rows & 4) << 4)
}

/// [`Fleet::occupancy_of`] as one AVX2 gather of the first eight heads (and a load of the
/// ninth): the same bits in a few instructions instead of some fifty.
///
/// # Safety
///
/// The CPU has AVX2, and every entry of `block` is below `patches.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(super) unsafe fn occupancy_avx2(patches: &[super::PatchSlot], block: &[u32; 9]) -> u32 {
    use std::arch::x86_64::*;
    // A slot is 8 bytes with the head first (`PatchSlot`, repr(C)): slot p's head is the
    // i32 at byte 8 p. Patch indices are below 2^24 (a world of at most 4096^2), so they
    // are positive as i32.
    const _: () = assert!(std::mem::size_of::<super::PatchSlot>() == 8);
    // SAFETY: the block's 36 bytes are readable (the first 32 loaded unaligned), and every
    // address gathered is a slot's head (this function's contract).
    unsafe {
        let at = _mm256_loadu_si256(block.as_ptr().cast());
        let heads = _mm256_i32gather_epi32::<8>(patches.as_ptr().cast::<i32>(), at);
        let none = _mm256_cmpeq_epi32(heads, _mm256_set1_epi32(NONE as i32));
        let empty = _mm256_movemask_ps(_mm256_castsi256_ps(none)) as u32;
        let last = (patches.get_unchecked(block[8] as usize).head != NONE) as u32;
        (!empty & 0xff) | last << 8
    }
}

impl Fleet {
    pub(crate) fn link(&mut self, carrier: usize, patch: usize) {
        self.carriers[carrier].next = self.patches[patch].head;
        self.patches[patch].head = carrier as u32;
        self.carriers[carrier].patch = patch as u32;
        self.patches[patch].bits += 1;
    }

    /// Which patches of `block` (a 3 x 3 block of `Torus::block9`) hold a carrier, as bit
    /// k for `block[k]`. Read from the list heads without a branch: whether a patch is
    /// empty is a coin flip to the branch predictor, and the heads are in cache anyway.
    /// And without bounds checks: with them this is a tenth of a turn's instructions
    /// (cachegrind: 4% of the paper's run, 5% of a large world's).
    ///
    /// # Safety
    ///
    /// Every entry of `block` is below `self.patches.len()`: it is a block of a world
    /// with as many patches as the fleet's index.
    #[inline]
    pub(super) unsafe fn occupancy_of(&self, block: &[u32; 9]) -> u32 {
        let mut m = 0;
        for (k, &p) in block.iter().enumerate() {
            debug_assert!((p as usize) < self.patches.len());
            // SAFETY: by this function's contract.
            let slot = unsafe { self.patches.get_unchecked(p as usize) };
            m |= ((slot.head != NONE) as u32) << k;
        }
        m
    }

    /// Carrier `j` of a patch's list, without a bounds check.
    ///
    /// # Safety
    ///
    /// `j` was read from the spatial index (a list head or link) and is not [`NONE`]:
    /// `link` and `unlink` only ever store there the index of a carrier (or NONE), and
    /// carriers are never removed.
    #[inline(always)]
    unsafe fn listed(&self, j: u32) -> &Carrier {
        debug_assert!((j as usize) < self.carriers.len());
        // SAFETY: by this function's contract.
        unsafe { self.carriers.get_unchecked(j as usize) }
    }

    pub(crate) fn unlink(&mut self, carrier: usize) {
        let patch = self.carriers[carrier].patch as usize;
        let mut cur = self.patches[patch].head;
        let mut prev = NONE;
        while cur != carrier as u32 {
            prev = cur;
            cur = self.carriers[cur as usize].next;
        }
        let next = self.carriers[carrier].next;
        if prev == NONE {
            self.patches[patch].head = next;
        } else {
            self.carriers[prev as usize].next = next;
        }
        self.patches[patch].bits -= 1;
    }

    /// Visit the carriers on `patch` (each index with the carrier) until `f` returns true;
    /// whether one did.
    #[inline]
    fn any_on_patch(&self, patch: usize, mut f: impl FnMut(u32, &Carrier) -> bool) -> bool {
        let mut j = self.patches[patch].head;
        while j != NONE {
            // SAFETY: j is a list entry, not NONE.
            let c = unsafe { self.listed(j) };
            if f(j, c) {
                return true;
            }
            j = c.next;
        }
        false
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
        let mut check = |j: u32, c: &Carrier| torus.distance_sq(x, y, c.x, c.y) <= r2 && f(j);
        let (px, py) = (floor_i32(x + 0.5), floor_i32(y + 0.5));
        match torus.patch_box(x, y, radius) {
            // The common case (service, SPEC 8.1: radius 2 around a patch centre): the box
            // lies within the 5 x 5 patches around the point's, which the 3 x 3 blocks of
            // its four diagonal neighbours tile. Only occupied patches are visited, in the
            // same row-major order as below.
            Some((lo_x, hi_x, lo_y, hi_y))
                if torus.width >= 5
                    && torus.height >= 5
                    && lo_x >= px - 2
                    && hi_x <= px + 2
                    && lo_y >= py - 2
                    && hi_y <= py + 2 =>
            {
                // Bit (dy + 2) * 5 + dx + 2 for the patch at offset (dx, dy), read from the
                // 25 list heads without a branch (the same occupancy the 3 x 3 blocks
                // would give, with fewer loads and no table).
                self.check_world(torus);
                let (cols, rows) = (torus.columns5(px), torus.rows5(py));
                let mut occupied = 0u32;
                for (r, &base) in rows.iter().enumerate() {
                    for (c, &col) in cols.iter().enumerate() {
                        // SAFETY: a row's first index plus a column of the world is one of
                        // its patches (Torus::rows5, columns5), below the index's length
                        // (checked above).
                        let slot = unsafe { self.patches.get_unchecked(base + col) };
                        occupied |= ((slot.head != NONE) as u32) << (5 * r + c);
                    }
                }
                let columns = ((1u32 << (hi_x - lo_x + 1)) - 1) << (lo_x - px + 2);
                let rows_in = (lo_y - py..=hi_y - py).fold(0u32, |m, dy| m | 1 << (5 * (dy + 2)));
                let mut mask = occupied & (columns * rows_in);
                while mask != 0 {
                    let b = mask.trailing_zeros() as usize;
                    if self.any_on_patch(rows[b / 5] + cols[b % 5], &mut check) {
                        return true;
                    }
                    mask &= mask - 1;
                }
                false
            }
            Some((lo_x, hi_x, lo_y, hi_y)) => {
                (lo_y..=hi_y).any(|py| (lo_x..=hi_x).any(|px| self.any_on_patch(torus.index(px, py), &mut check)))
            }
            None => self.carriers.iter().enumerate().any(|(j, c)| check(j as u32, c)),
        }
    }

    /// Whether a carrier other than `exclude` is within `radius` of (x, y) (distance <=).
    pub(super) fn any_carrier_within(&self, torus: &Torus, x: f64, y: f64, radius: f64, exclude: u32) -> bool {
        let sep = Separation::new(torus, radius);
        match sep.block_box(x, y) {
            Some((columns, rows)) => {
                self.check_world(torus);
                let here = torus.patch_of(x, y);
                // SAFETY: the world's own block, and its size is the index's (checked).
                unsafe { self.any_in_block(torus, here, &torus.block9[here], columns, rows, x, y, sep.r2, exclude) }
            }
            None => self.visit_within(torus, x, y, radius, |j| j != exclude),
        }
    }

    /// Whether another carrier is within `radius` of carrier `i` (distance <=): SPEC 7.2's
    /// separation check, once per turn (its patch is known: no index to compute).
    pub fn crowded(&self, torus: &Torus, i: usize, radius: f64) -> bool {
        self.check_world(torus);
        // SAFETY: the size is checked; no block is given.
        unsafe { self.crowded_in(torus, i, &Separation::new(torus, radius), None) }
    }

    /// That `torus` is the fleet's world: as many patches as its spatial index (what the
    /// separation check's unchecked reads rely on, with [`Torus`]'s own guarantee).
    pub(super) fn check_world(&self, torus: &Torus) {
        let n = torus.num_patches();
        assert!(n == self.patches.len(), "a world of {n} patches for a fleet on {}", self.patches.len());
    }

    /// [`Fleet::crowded`], with the carrier's 3 x 3 block as computed ahead (a large
    /// world's turn, [`Fleet::greedy_turns`]) or, without it, from the table.
    ///
    /// # Safety
    ///
    /// `torus` has as many patches as the spatial index, and `block`, if given, is its
    /// 3 x 3 block of carrier `i`'s patch.
    #[inline(always)]
    pub(super) unsafe fn crowded_in(
        &self,
        torus: &Torus,
        i: usize,
        sep: &Separation,
        block: Option<&[u32; 9]>,
    ) -> bool {
        let c = &self.carriers[i];
        match sep.block_box(c.x, c.y) {
            Some((columns, rows)) => {
                let here = self.carriers[i].patch as usize;
                // The table row's address is formed either way (never read when a block is
                // given): a select; a `match` here made a large world's turn 20 instructions
                // longer (cachegrind).
                let block = block.unwrap_or(&torus.block9[here]);
                // SAFETY: by this function's contract, either block is the world's.
                unsafe { self.any_in_block(torus, here, block, columns, rows, c.x, c.y, sep.r2, i as u32) }
            }
            None => self.any_carrier_within(torus, c.x, c.y, sep.radius, i as u32),
        }
    }

    /// Whether a carrier other than `exclude` within sqrt(`r2`) of (x, y) is on one of the
    /// patches of the 3 x 3 block around `here` in the `columns` and `rows` given (bit
    /// dx + 1 and dy + 1 for the offset (dx, dy)). Only patches that hold a carrier are
    /// visited, the point's own first (where a close carrier most likely is: "any" does
    /// not depend on the order of the visits).
    ///
    /// # Safety
    ///
    /// `block` is a 3 x 3 block of `torus`, which has as many patches as the spatial index.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) unsafe fn any_in_block(
        &self,
        torus: &Torus,
        here: usize,
        block: &[u32; 9],
        columns: u32,
        rows: u32,
        x: f64,
        y: f64,
        r2: f64,
        exclude: u32,
    ) -> bool {
        // SAFETY: the entries of a world's block are below its patch count (Torus), the
        // index's length by this function's contract.
        let occupied = unsafe { self.occupancy_of(block) } & box_bits(columns, rows);
        self.any_in_occupied(torus, here, block, occupied, x, y, r2, exclude)
    }

    /// [`Fleet::any_in_block`] with the patches to visit given: bit k for `block[k]`
    /// (those of the box that hold a carrier).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn any_in_occupied(
        &self,
        torus: &Torus,
        here: usize,
        block: &[u32; 9],
        occupied: u32,
        x: f64,
        y: f64,
        r2: f64,
        exclude: u32,
    ) -> bool {
        let close = |j: u32, c: &Carrier| j != exclude && torus.distance_sq(x, y, c.x, c.y) <= r2;
        let mut mask = occupied;
        if mask & 1 << 4 != 0 && self.any_on_patch(here, close) {
            return true;
        }
        mask &= !(1 << 4);
        while mask != 0 {
            if self.any_on_patch(block[mask.trailing_zeros() as usize] as usize, close) {
                return true;
            }
            mask &= mask - 1;
        }
        false
    }

    /// Before the `k`-th turn of this tick's order in a large world: prefetch the carrier
    /// of turn k + PREFETCH_FAR (its state with its patch and link, and its move counter,
    /// which a move increments: 400 kB at 100,000 carriers, evicted from L2 between two
    /// turns of the 16 carriers of a line) and the neighbourhood of the carrier of turn
    /// k + PREFETCH_NEAR (the rows above, at and below its patch in every per-patch array a
    /// turn reads). Those carriers have not moved yet, so the addresses are exact.
    ///
    /// # Safety
    ///
    /// `cx`'s world has as many patches as the spatial index (`TurnContext::check_sizes`).
    #[inline]
    pub(crate) unsafe fn prefetch_turn(&self, k: usize, cx: &TurnContext<'_>, blocks: &mut BlocksAhead) {
        if let Some(&j) = self.order.get(k + PREFETCH_FAR) {
            self.prefetch_carrier(j, cx.moves);
        }
        if let Some(&j) = self.order.get(k + PREFETCH_NEAR) {
            // Its 3 x 3 block, kept for the prefetch at k + PREFETCH_NEIGHBOURS and the turn.
            let block = blocks.compute(k + PREFETCH_NEAR, cx.torus, self.carriers[j as usize].patch);
            // Its patch, and the centres of its rows below, at and above (`Torus::block9_of`).
            let p = block[4] as usize;
            let rows = [block[1] as usize, p, block[7] as usize];
            // The separation check reads the heads of the 3 x 3 block; the greedy choice
            // the von Neumann neighbours' counts and obstructed flags (beside the heads)
            // and fields (or utility).
            self.prefetch_slot_rows(block);
            match cx.utility {
                Some(u) => {
                    prefetch(u, rows[0]);
                    prefetch(u, rows[2]);
                    prefetch_triple(u, p);
                }
                None => {
                    for v in [cx.phi_de, cx.phi_hz] {
                        prefetch(v, rows[0]);
                        prefetch(v, rows[2]);
                        prefetch_triple(v, p);
                    }
                }
            }
        }
        // Then the carriers the separation check of turn k + PREFETCH_NEIGHBOURS will read:
        // the first on each patch of its 3 x 3 block (whose heads are cached by now), with
        // the link to the next.
        if let Some(&j) = self.order.get(k + PREFETCH_NEIGHBOURS) {
            // SAFETY: a block of the world, whose size is the index's (the contract).
            unsafe { self.prefetch_listed(blocks.of(k + PREFETCH_NEIGHBOURS), j) };
        }
    }

    /// Prefetch carrier `j` (both lines it may span) and its move counter in `moves`.
    #[inline(always)]
    pub(super) fn prefetch_carrier(&self, j: u32, moves: &[u32]) {
        prefetch_whole(&self.carriers, j as usize);
        prefetch(moves, j as usize);
    }

    /// Prefetch the spatial index's rows below, at and above the centre of `block`
    /// (`Torus::block9_of`): the heads the separation check reads, the counts and
    /// obstructed bits of the von Neumann neighbours beside them.
    #[inline(always)]
    pub(super) fn prefetch_slot_rows(&self, block: &[u32; 9]) {
        for r in [block[1], block[4], block[7]] {
            prefetch_triple(&self.patches, r as usize);
        }
    }

    /// Prefetch the first carrier on each patch of `block`, with its link to the next: what
    /// the separation check of carrier `own`'s turn reads (its heads are cached by now).
    ///
    /// # Safety
    ///
    /// `block` is a block of a world with as many patches as the index.
    #[inline(always)]
    pub(super) unsafe fn prefetch_listed(&self, block: &[u32; 9], own: u32) {
        for &q in block {
            // SAFETY: by this function's contract.
            let head = unsafe { self.patches.get_unchecked(q as usize) }.head;
            // An empty patch prefetches the turn's own carrier instead (in cache by now): a
            // select, where a branch on emptiness was a coin flip to the predictor in each
            // of the nine (cachegrind: 2.6 of a turn's 5.4 mispredicts).
            let listed = if head != NONE { head } else { own };
            prefetch_whole(&self.carriers, listed as usize);
        }
    }
}

/// The 3 x 3 blocks (`Torus::block9_of`) of the carriers of the next turns, computed once
/// for a turn's first neighbourhood prefetch (k + PREFETCH_NEAR) and kept for the second
/// (k + PREFETCH_NEIGHBOURS) and the turn itself: the carrier of turn k does not move
/// before its turn (only its own turn moves it), so its block is still its block then.
pub(crate) struct BlocksAhead([[u32; 9]; BlocksAhead::RING]);

impl BlocksAhead {
    /// Turns k .. k + PREFETCH_NEAR are held at once.
    const RING: usize = (PREFETCH_NEAR + 1).next_power_of_two();

    /// The blocks of the carriers of the first turns, before any prefetch made them.
    pub(crate) fn new(torus: &Torus, fleet: &Fleet) -> BlocksAhead {
        let mut blocks = BlocksAhead([[0; 9]; Self::RING]);
        for (k, &j) in fleet.order.iter().take(PREFETCH_NEAR).enumerate() {
            blocks.compute(k, torus, fleet.carriers[j as usize].patch);
        }
        blocks
    }

    /// Compute and keep the block of `patch`, that of turn `k`'s carrier.
    #[inline(always)]
    fn compute(&mut self, k: usize, torus: &Torus, patch: u32) -> &[u32; 9] {
        let slot = &mut self.0[k % Self::RING];
        *slot = torus.block9_of(patch as usize);
        slot
    }

    /// The block of turn `k`'s carrier.
    #[inline(always)]
    pub(crate) fn of(&self, k: usize) -> &[u32; 9] {
        &self.0[k % Self::RING]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use rand::{RngExt, SeedableRng};

    /// The separation check refuses a world of another size than the fleet's (its reads
    /// of the spatial index rely on the sizes being the same).
    #[test]
    #[should_panic(expected = "a world of 1 patches for a fleet on 1089")]
    fn crowded_refuses_another_world() {
        let cfg = Config { num_carriers: 3, ..Default::default() };
        let torus = Torus::new(33, 33);
        let mut fleet = Fleet::new(&cfg, torus.num_patches(), 1, Vec::new());
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        fleet.place(&cfg, &torus, &vec![false; torus.num_patches()], &mut rng).unwrap();
        fleet.crowded(&Torus::new(1, 1), 0, 0.8);
    }

    /// The AVX2 gather gives the occupancy head by head: on random blocks of a fleet's
    /// index, empty and crowded patches, at both ends of the world.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn gathered_occupancy_is_read_occupancy() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        for (w, h, c) in [(33, 33, 100), (65, 40, 1000), (300, 7, 50)] {
            let cfg = Config { world_width: w, world_height: h, num_carriers: c, ..Default::default() };
            let torus = Torus::new(w as usize, h as usize);
            let mut fleet = Fleet::new(&cfg, torus.num_patches(), 1, Vec::new());
            fleet.place(&cfg, &torus, &vec![false; torus.num_patches()], &mut rng).unwrap();
            let mut seen = [false; 2];
            for p in (0..torus.num_patches()).step_by(3).chain([0, torus.num_patches() - 1]) {
                let block = torus.block9_of(p);
                // SAFETY: the CPU has AVX2 (checked), the block is the world's.
                let (gathered, read) = unsafe { (occupancy_avx2(&fleet.patches, &block), fleet.occupancy_of(&block)) };
                assert_eq!(gathered, read, "patch {p} of {w} x {h}");
                seen[(read != 0) as usize] = true;
            }
            assert!(seen[0] && seen[1], "{w} x {h}: both empty and occupied blocks");
        }
    }

    /// visit_within (the 5 x 5 path of the service, the general box, the whole world)
    /// visits exactly the carriers a scan of all of them finds within the radius, each
    /// once; any_carrier_within agrees with the same scan.
    #[test]
    fn visits_match_a_scan_of_every_carrier() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        for (w, h, c) in [(33, 33, 100), (5, 5, 8), (7, 12, 30), (4, 9, 10), (65, 40, 400)] {
            let cfg = Config { world_width: w, world_height: h, num_carriers: c, ..Default::default() };
            let torus = Torus::new(w as usize, h as usize);
            let mut fleet = Fleet::new(&cfg, torus.num_patches(), 1, Vec::new());
            fleet.place(&cfg, &torus, &vec![false; torus.num_patches()], &mut rng).unwrap();
            let (x0, y0) = (torus.min_pxcor as f64 - 0.5, torus.min_pycor as f64 - 0.5);
            for k in 0..2000 {
                let (x, y) = (x0 + rng.random::<f64>() * w as f64, y0 + rng.random::<f64>() * h as f64);
                // Demands sit on patch centres; half the points are centres.
                let (x, y) = if k % 2 == 0 { ((x + 0.5).floor(), (y + 0.5).floor()) } else { (x, y) };
                let (x, y) = torus.wrap_point(x, y);
                let radius = [0.5, 0.8, 1.0, 1.5, 2.0, 2.5, 4.0][k % 7];
                let mut want: Vec<u32> = (0..c)
                    .filter(|&j| {
                        let d = &fleet.carriers[j as usize];
                        let (dx, dy) = torus.displacement(x, y, d.x, d.y);
                        dx * dx + dy * dy <= radius * radius
                    })
                    .collect();
                let mut got = Vec::new();
                fleet.visit_within(&torus, x, y, radius, |j| {
                    got.push(j);
                    false
                });
                got.sort_unstable();
                want.sort_unstable();
                assert_eq!(got, want, "({x}, {y}) radius {radius} on {w} x {h}");
                assert_eq!(fleet.any_carrier_within(&torus, x, y, radius, NONE), !want.is_empty());
            }
        }
    }
}
