//! The random orders of a tick (SPEC 6.4's turn order, SPEC 8's service order): rand's
//! `SliceRandom::shuffle`, the same permutation from the same draws, with its divisions
//! made multiplications.
//!
//! rand 0.10 shuffles by Fisher-Yates with `IncreasingUniform`: step i (0-based) needs a
//! uniform index in [0, i], and one draw `random_range(..bound)` serves several steps,
//! `bound` being the product (i + 1)(i + 2)...(i + r) of as many factors as fit in a u32;
//! each step but the last of a chunk takes its index as the chunk's remainder by i + 1
//! and divides the chunk by it. Which steps draw, with which bound, and which divide
//! depends only on i, not on the slice's length, so [`Shuffle`] lays that plan out once,
//! with each divisor's reciprocal: a 32-bit division is some 26 cycles on this project's
//! hosts, and a 100-carrier turn order made a hundred of them every tick (half the
//! shuffle's time in the paper sweep's profile).

use crate::rng::SimRng;
use rand::seq::SliceRandom;
use rand::RngExt;

/// What step i of the shuffle does (see the module's doc).
#[derive(Debug, Clone, Copy)]
struct Step {
    /// Draw a new chunk `random_range(..bound)` first; 0 for no draw.
    bound: u32,
    /// ceil(2^64 / (i + 1)) if the step divides the chunk by i + 1; 0 if it takes the
    /// chunk itself as its index (the last step of a chunk).
    reciprocal: u64,
}

/// The shuffle plan for slices of up to `len` elements.
#[derive(Debug, Clone, Default)]
pub struct Shuffle {
    steps: Vec<Step>,
}

impl Shuffle {
    /// The plan for slices of at most `len` elements (longer ones are shuffled by rand).
    pub fn new(len: usize) -> Shuffle {
        let len = len.min(u32::MAX as usize - 1);
        let mut steps = Vec::with_capacity(len);
        // IncreasingUniform::new(rng, 0): the first step's index is 0, with no draw.
        let mut chunk_remaining: u8 = 1;
        for i in 0..len {
            let next_n = i as u32 + 1;
            let (bound, remaining) = if chunk_remaining == 0 {
                let (bound, count) = bound_u32(next_n);
                (bound, count - 1)
            } else {
                (0, chunk_remaining - 1)
            };
            let reciprocal = if remaining == 0 { 0 } else { u64::MAX / next_n as u64 + 1 };
            steps.push(Step { bound, reciprocal });
            chunk_remaining = remaining;
        }
        Shuffle { steps }
    }

    /// Shuffle `v` in place: exactly `v.shuffle(rng)`, the same permutation and the same
    /// draws from `rng` (tested against it).
    #[inline]
    pub fn shuffle<T>(&self, v: &mut [T], rng: &mut SimRng) {
        if v.len() <= 1 {
            return;
        }
        let Some(steps) = self.steps.get(..v.len()) else {
            v.shuffle(rng);
            return;
        };
        let mut chunk = 0u32;
        for (i, s) in steps.iter().enumerate() {
            if s.bound != 0 {
                chunk = rng.random_range(..s.bound);
            }
            let index = if s.reciprocal != 0 {
                // chunk / (i + 1) as the high half of chunk * ceil(2^64 / (i + 1)): exact for
                // every 32-bit chunk and divisor (Lemire, Kaser and Kurz 2019), as in
                // Torus::column_row.
                let q = ((chunk as u128 * s.reciprocal as u128) >> 64) as u32;
                let r = chunk - q * (i as u32 + 1);
                chunk = q;
                r
            } else {
                chunk
            };
            v.swap(i, index as usize);
        }
    }
}

/// rand's `calculate_bound_u32`: the product m (m + 1) ... (m + count - 1) of as many
/// factors as fit in a u32, and their count.
fn bound_u32(m: u32) -> (u32, u8) {
    let mut product = m;
    let mut current = m + 1;
    while let Some(p) = product.checked_mul(current) {
        product = p;
        current += 1;
    }
    (product, (current - m) as u8)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// `plan` and rand's shuffle on 0..len from the same seed, `times` in a row (each from
    /// the last permutation, as the turn order is): the same permutations, and the same
    /// draws taken (the next value of both streams).
    fn assert_same_as_rand(plan: &Shuffle, len: usize, seed: u64, times: usize) {
        let (mut a, mut b) = (SimRng::seed_from_u64(seed), SimRng::seed_from_u64(seed));
        let mut x: Vec<u32> = (0..len as u32).collect();
        let mut y = x.clone();
        for _ in 0..times {
            x.shuffle(&mut a);
            plan.shuffle(&mut y, &mut b);
            assert_eq!(x, y, "len {len}, seed {seed}");
        }
        assert_eq!(a.next_u64(), b.next_u64(), "the same draws: len {len}, seed {seed}");
    }

    #[test]
    fn the_same_permutations_and_draws_as_rands_shuffle() {
        let plan = Shuffle::new(300);
        for len in 0..=300usize {
            for seed in 0..20u64 {
                assert_same_as_rand(&plan, len, seed, 2);
            }
        }
    }

    #[test]
    fn longer_slices_than_planned_are_still_rands_shuffle() {
        assert_same_as_rand(&Shuffle::new(5), 50, 7, 1);
    }

    #[test]
    fn a_long_shuffle_matches_across_the_single_draw_steps() {
        // Past i = 65,535 a chunk holds one factor: every step draws and none divides.
        assert_same_as_rand(&Shuffle::new(70_000), 70_000, 3, 1);
    }

    #[test]
    fn the_reciprocal_quotient_is_the_division() {
        let mut rng = SimRng::seed_from_u64(11);
        for d in (2u32..70_000).chain([u32::MAX - 1, u32::MAX]) {
            let m = u64::MAX / d as u64 + 1;
            for x in [0, 1, d - 1, d, d.wrapping_add(1), u32::MAX, u32::MAX - 1, rng.next_u32(), rng.next_u32()] {
                assert_eq!(((x as u128 * m as u128) >> 64) as u32, x / d, "{x} / {d}");
            }
        }
    }
}
