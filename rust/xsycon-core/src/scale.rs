//! When the large-world paths switch on (docs/benchmarks.md, "Scale"): from this many
//! patches, a tick's greedy turns are planned on a second thread ahead of the moves
//! (fleet/plan.rs) and prefetch what the coming turns read, phi_de and phi_hz are updated
//! on two threads, and (in [`crate::Simulation::step`]) the next tick's fields are computed
//! during the moves (fields/ahead.rs); a large world's arrays get huge pages (pages.rs).
//! All give bit for bit the results of the plain paths (a plan is computed from what the
//! moves do not change, a prefetch is only a hint, each field's arithmetic is unchanged),
//! which the tests check by moving the threshold; below it the arrays fit in the caches
//! and the plain paths are faster.

use std::sync::atomic::{AtomicUsize, Ordering};

static LARGE_WORLD_PATCHES: AtomicUsize = AtomicUsize::new(1 << 16);

/// Whether a world of `num_patches` takes the large-world paths.
#[inline]
pub fn is_large(num_patches: usize) -> bool {
    num_patches >= LARGE_WORLD_PATCHES.load(Ordering::Relaxed)
}

/// Take the large-world paths from `num_patches` patches on (0: always; usize::MAX:
/// never). For tests and benchmarks; results do not depend on it.
pub fn set_large_world_patches(num_patches: usize) {
    LARGE_WORLD_PATCHES.store(num_patches, Ordering::Relaxed);
}

/// Whether the large-world look-ahead also makes phi_de - kappa phi_hz for the turns
/// (fields/ahead.rs): it saves each turn a line from memory but costs the second thread a
/// pass over the fields, which pays when that thread waits for the moves: from about one
/// carrier per 20 patches (at 1025 x 1025, 100,000 carriers +15% ticks/s, 25,600 -18%;
/// docs/benchmarks.md "Scale"). Either way every value is the same.
#[inline]
pub fn utility_pays(num_patches: usize, num_carriers: usize) -> bool {
    num_carriers.saturating_mul(20) >= num_patches
}

/// Whether the look-ahead of a world of `cfg` makes phi_de - kappa phi_hz for the next
/// tick's turns: when it pays ([`utility_pays`]), for turns that read the fields directly
/// (without `[sensing]`, whose turns read each field through the sensor) and are not
/// planned (fleet/plan.rs: the plans read the two fields on the second core, and one pass
/// less over memory there measured 1.03x at 1025^2 with 100,000 carriers).
pub(crate) fn look_ahead_makes_utility(cfg: &crate::Config) -> bool {
    utility_pays(cfg.num_patches(), cfg.num_carriers as usize)
        && cfg.sensing.is_none()
        && !crate::fleet::turns_are_planned(cfg)
}

/// The current threshold.
pub fn large_world_patches() -> usize {
    LARGE_WORLD_PATCHES.load(Ordering::Relaxed)
}
