//! The fleet's spatial index (SPEC 7.2's separation check, 8.1's carriers near a demand):
//! per patch, a singly linked list of the carriers on it and their count; and, for large
//! worlds, the prefetch of what the coming turns will read from it (src/scale.rs).

use super::{Fleet, TurnContext, NONE};
use crate::torus::{floor_i32, Torus};

/// How many turns ahead the carrier's own data, then its neighbourhood, is prefetched.
const PREFETCH_FAR: usize = 16;
const PREFETCH_NEAR: usize = 8;
const PREFETCH_NEIGHBOURS: usize = 4;

/// Ask the CPU to bring the cache line of `v` closer. A hint only: it never faults and
/// changes no value, so results are the same with and without it.
#[inline(always)]
fn prefetch<T>(v: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: prefetching reads nothing architecturally; `v` is a valid reference anyway.
    unsafe {
        std::arch::x86_64::_mm_prefetch(v as *const T as *const i8, std::arch::x86_64::_MM_HINT_T0)
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = v;
}

impl Fleet {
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

    /// Whether a carrier other than `exclude` is within `radius` of (x, y) (distance <=).
    pub(super) fn any_carrier_within(&self, torus: &Torus, x: f64, y: f64, radius: f64, exclude: u32) -> bool {
        let r2 = radius * radius;
        let close = |j: u32| {
            let c = &self.carriers[j as usize];
            j != exclude && torus.distance_sq(x, y, c.x, c.y) <= r2
        };
        let on_patch = |p: u32| {
            let mut j = self.patch_head[p as usize];
            while j != NONE {
                if close(j) {
                    return true;
                }
                j = self.next_on_patch[j as usize];
            }
            false
        };
        match torus.patch_box(x, y, radius) {
            // The separation check: "any" does not depend on the order of the visits, so
            // the point's own patch, where a close carrier most likely is, comes first.
            Some((lo_x, hi_x, lo_y, hi_y))
                if hi_x - lo_x <= 2 && hi_y - lo_y <= 2 && torus.width >= 3 && torus.height >= 3 =>
            {
                let (px, py) = (floor_i32(x + 0.5), floor_i32(y + 0.5));
                let block = &torus.block9[torus.index(px, py)];
                if on_patch(block[4]) {
                    return true;
                }
                for dy in (lo_y - py)..=(hi_y - py) {
                    for dx in (lo_x - px)..=(hi_x - px) {
                        if (dx, dy) != (0, 0) && on_patch(block[((dy + 1) * 3 + dx + 1) as usize]) {
                            return true;
                        }
                    }
                }
                false
            }
            _ => self.visit_within(torus, x, y, radius, |j| j != exclude),
        }
    }

    /// Whether another carrier is within `radius` of carrier `i` (distance <=).
    pub fn crowded(&self, torus: &Torus, i: usize, radius: f64) -> bool {
        let c = &self.carriers[i];
        self.any_carrier_within(torus, c.x, c.y, radius, i as u32)
    }

    /// Before the `k`-th turn of this tick's order in a large world: prefetch the carrier
    /// of turn k + PREFETCH_FAR and the neighbourhood of the carrier of turn
    /// k + PREFETCH_NEAR (the rows above, at and below its patch in every per-patch array a
    /// turn reads). Those carriers have not moved yet, so the addresses are exact.
    #[inline]
    pub(crate) fn prefetch_turn(&self, k: usize, cx: &TurnContext<'_>) {
        if let Some(&j) = self.order.get(k + PREFETCH_FAR) {
            prefetch(&self.carrier_patch[j as usize]);
            prefetch(&self.carriers[j as usize]);
        }
        if let Some(&j) = self.order.get(k + PREFETCH_NEAR) {
            let p = self.carrier_patch[j as usize] as usize;
            let w = cx.torus.width;
            let n = self.patch_head.len();
            let rows = [if p >= w { p - w } else { p + n - w }, p, if p + w < n { p + w } else { p + w - n }];
            for r in rows {
                prefetch(&self.patch_head[r]);
                prefetch(&self.patch_count[r]);
                prefetch(&cx.phi_de[r]);
                prefetch(&cx.phi_hz[r]);
                prefetch(&cx.blocked[r]);
            }
            prefetch(&cx.torus.neighbours4[p]);
            prefetch(&cx.torus.block9[p]);
            prefetch(&cx.coverage.bin_of_patch[p]);
        }
        // Then the carriers the separation check of turn k + PREFETCH_NEIGHBOURS will read:
        // the first on each patch of its 3 x 3 block (whose heads are cached by now).
        if let Some(&j) = self.order.get(k + PREFETCH_NEIGHBOURS) {
            let p = self.carrier_patch[j as usize] as usize;
            for &q in &cx.torus.block9[p] {
                let head = self.patch_head[q as usize];
                if head != NONE {
                    prefetch(&self.carriers[head as usize]);
                    prefetch(&self.next_on_patch[head as usize]);
                }
            }
        }
    }
}
