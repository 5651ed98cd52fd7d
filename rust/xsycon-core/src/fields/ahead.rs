//! The next tick's field update, computed while this tick's carriers move (large worlds,
//! src/scale.rs).
//!
//! From the end of a tick's environment phase (SPEC 6.3) to the next tick's field update,
//! nothing writes phi_hz or the blocked layer: the moves, the service and the statistics
//! only read them. The next update changes phi_de from its sources only, which it writes
//! after the decay and before the diffusion. So while one thread moves the carriers, a
//! second computes from the same, unchanging fields:
//!
//! * this tick's sums of phi_de for the statistics (SPEC 9);
//! * the next tick's phi_hz, in full;
//! * the next tick's phi_de without its sources, decayed and transported (diffusion, at
//!   walls their no-flux rule, and the wind's advection, with the next tick's wind);
//! * from those two, the next tick's phi_de - kappa phi_hz, the part of the greedy
//!   utility the turns read (without `[sensing]`).
//!
//! The next tick's update swaps those in; for phi_de it decays the patches within two of a
//! source in the old field, writes the sources there, and recomputes the transport (and
//! the utility) on the patches within one of a source (the diffusion and the advection of
//! a patch read only its 3 x 3 block). Each value comes from the same
//! expressions as the whole-field kernels (fields.rs) and the turn on the same inputs, so
//! both fields are bit for bit those of the plain update, and the utility that of the
//! turn's own arithmetic (tests/scale_paths.rs moves the large-world threshold to check
//! it). A hazard event writes phi_hz after the update; the utility is then not used that
//! tick (`Fields::hz_changed`).

use super::transport;
use super::{
    decay_demand_diffuse_into, decay_demand_into, decay_demand_one, decay_hazard_diffuse_into, decay_hazard_into,
    moore8_combine, moore8_weights, row3, sum_and_sumsq, utility_into, vonneumann4_combine, vonneumann4_sum,
    vonneumann4_weights, DiffusionScratch, Medium,
};
use crate::config::{Config, Diffusion};
use crate::map::Map;
use crate::pages::AlignedBuf;
use crate::torus::Torus;

/// The buffers of the next tick's update and the tick they are for.
#[derive(Debug, Clone, Default)]
pub(super) struct Ahead {
    /// The tick whose update `hz` and `de` hold.
    tick: Option<u32>,
    /// The next phi_hz, in full.
    pub(super) hz: AlignedBuf,
    /// The next phi_de without its sources.
    pub(super) de: AlignedBuf,
    /// phi_de - kappa phi_hz of those two (if `has_utility`), made exact near the sources
    /// by [`Ahead::utility_with_sources`].
    has_utility: bool,
    pub(super) utility: AlignedBuf,
    /// The patches within one (`near`) and two (`far`) of a source, reused.
    near: Vec<u32>,
    far: Vec<u32>,
}

/// What was computed ahead for a tick.
pub(super) struct Computed {
    /// Both fields' updates (phi_de's without its sources).
    pub fields: bool,
    pub utility: bool,
}

impl Ahead {
    /// What was computed for tick `ticks`; forgotten either way (it is used at most once).
    pub(super) fn take(&mut self, ticks: u32) -> Computed {
        let ready = self.tick.take() == Some(ticks);
        Computed { fields: ready, utility: ready && self.has_utility }
    }

    /// phi_de's update from `before` (the field before it, which this overwrites near the
    /// sources) and the sourceless update computed ahead (`self.de`, which becomes the
    /// update) through `medium` (the update's tick's): `write_sources` writes only on
    /// `source_patches`.
    pub(super) fn add_sources(
        &mut self,
        before: &mut [f64],
        medium: &Medium<'_>,
        source_patches: &[u32],
        write_sources: impl FnOnce(&mut [f64]),
    ) {
        let (cfg, torus, map) = (medium.cfg, medium.torus, medium.map);
        let (w, h) = (torus.width, before.len() / torus.width);
        around(source_patches, w, h, &mut self.near);
        around(&self.near, w, h, &mut self.far);
        let (keep, leak) = (1.0 - cfg.decay_de, cfg.leak_de);
        for &q in &self.far {
            before[q as usize] = decay_demand_one(before[q as usize], keep, leak);
        }
        write_sources(before);
        let (d, kind) = (cfg.diff_de, cfg.diffusion);
        let upwind = medium.wind.map(transport::Upwind::of);
        for &q in &self.near {
            let q = q as usize;
            let diffused = diffused_at(before, q, w, h, d, kind);
            // The whole-field transport's rules at the patch: with wind the advection and
            // the wall rule, which read only the patch's 3 x 3 block (decayed above);
            // with walls only the wall rule (a wall's `before` is 0, so the diffusion took
            // nothing from it).
            self.de[q] = match (upwind, map) {
                (Some(u), map) => u.at(diffused, before, q, torus, map.map(|m| &m.wall_class[..]), (d, kind)),
                (None, Some(m)) => transport::walled(diffused, before[q], m.wall_class[q], d, kind),
                (None, None) => diffused,
            };
        }
    }

    /// The utility computed ahead, made that of `de` (the update with its sources, from
    /// [`Ahead::add_sources`]) and `hz`: phi_de differs from the sourceless field only on
    /// the patches `add_sources` recomputed, so only those are recomputed here.
    pub(super) fn utility_with_sources(&mut self, de: &[f64], hz: &[f64], kappa: f64) {
        for &q in &self.near {
            let q = q as usize;
            self.utility[q] = de[q] - kappa * hz[q];
        }
    }
}

/// The patches of the 3 x 3 blocks around `patches` (row-major, `w` x `h`, wrapped), sorted
/// and without repeats, into `out`.
fn around(patches: &[u32], w: usize, h: usize, out: &mut Vec<u32>) {
    out.clear();
    for &p in patches {
        let (x, y) = (p as usize % w, p as usize / w);
        for dy in [h - 1, 0, 1] {
            for dx in [w - 1, 0, 1] {
                out.push((((y + dy) % h) * w + (x + dx) % w) as u32);
            }
        }
    }
    out.sort_unstable();
    out.dedup();
}

/// Patch `q`'s value after diffusing `v` with share `d`: the whole-field kernel's arithmetic
/// (fields.rs `diffuse_body` and `row_sums`) at one patch. "Up" is row y - 1, as there.
fn diffused_at(v: &[f64], q: usize, w: usize, h: usize, d: f64, kind: Diffusion) -> f64 {
    let (x, y) = (q % w, q / w);
    let (left, right) = ((x + w - 1) % w, (x + 1) % w);
    let (up, down) = ((y + h - 1) % h, (y + 1) % h);
    let at = |x: usize, y: usize| v[y * w + x];
    match kind {
        Diffusion::Moore8 => {
            let row = |y: usize| row3(at(left, y), at(x, y), at(right, y), 1.0);
            let (keep, share) = moore8_weights(d);
            moore8_combine(keep, share, at(x, y), row(up), row(y), row(down))
        }
        Diffusion::Vonneumann4 => {
            let row = row3(at(left, y), at(x, y), at(right, y), 0.0);
            let (keep, share) = vonneumann4_weights(d);
            vonneumann4_combine(keep, share, at(x, y), vonneumann4_sum(row, at(x, up), at(x, down)))
        }
    }
}

/// The fields this tick's moves read, and the buffers the next tick's update is computed
/// into at the same time (from [`super::Fields::look_ahead`]).
pub(crate) struct LookAhead<'a> {
    pub(super) cfg: &'a Config,
    pub(super) torus: &'a Torus,
    pub(super) map: Option<&'a Map>,
    /// The blocked patches, which do not change before the next tick's update.
    pub(super) hazard_sources: &'a [bool],
    pub(super) de: &'a [f64],
    pub(super) hz: &'a [f64],
    pub(super) ahead: &'a mut Ahead,
    pub(super) scratch_de: &'a mut DiffusionScratch,
    pub(super) scratch_hz: &'a mut DiffusionScratch,
    pub(super) spare_de: &'a mut AlignedBuf,
    pub(super) spare_hz: &'a mut AlignedBuf,
    pub(super) de_sums: &'a mut (f64, f64),
}

impl LookAhead<'_> {
    /// Compute this tick's phi_de sums and, for tick `next_tick`, phi_hz's update and
    /// phi_de's update without its sources. The two fields' updates are independent, and
    /// so are the halves of the utility: each pair is a `rayon::join`, so that the moving
    /// thread, once its turns are done and it waits for this, takes one of them (a thread
    /// waiting in a join runs the work queued on the other).
    pub(crate) fn run(self, next_tick: u32) {
        let cfg = self.cfg;
        let medium = Medium::at(cfg, self.torus, self.map, next_tick);
        let (a, n) = (self.ahead, self.de.len());
        let plain = medium.is_plain();
        let (de_now, hz_now, sources) = (self.de, self.hz, self.hazard_sources);
        let (scratch_de, scratch_hz, de_sums) = (self.scratch_de, self.scratch_hz, self.de_sums);
        let (spare_de, spare_hz) = (self.spare_de, self.spare_hz);
        let (next_hz, next_de) = (&mut a.hz, &mut a.de);
        // Plain moore8 transport on a field of three rows or more: decay and diffusion in
        // one sweep (fields/banded.rs), the same values as the two kernels one after the other.
        let w = self.torus.width;
        let banded = plain && cfg.diffusion == Diffusion::Moore8 && n >= 3 * w;
        rayon::join(
            || {
                *de_sums = sum_and_sumsq(de_now);
                crate::pages::buffer_of_len(next_hz, n);
                if banded {
                    decay_hazard_diffuse_into(hz_now, next_hz, sources, cfg, w, scratch_hz);
                } else {
                    decay_hazard_into(hz_now, next_hz, 1.0 - cfg.decay_hz, sources, cfg.hz_source);
                    medium.transport(next_hz, cfg.diff_hz, scratch_hz, spare_hz);
                }
            },
            || {
                crate::pages::buffer_of_len(next_de, n);
                if banded {
                    decay_demand_diffuse_into(de_now, next_de, cfg, w, scratch_de);
                } else {
                    decay_demand_into(de_now, next_de, 1.0 - cfg.decay_de, cfg.leak_de);
                    medium.transport(next_de, cfg.diff_de, scratch_de, spare_de);
                }
            },
        );
        a.has_utility = crate::scale::look_ahead_makes_utility(cfg);
        if a.has_utility {
            crate::pages::buffer_of_len(&mut a.utility, n);
            // Element by element: the halves give the same values as one pass.
            let half = n / 2;
            let (de, hz) = (&a.de[..], &a.hz[..]);
            let (lo, hi) = a.utility.split_at_mut(half);
            rayon::join(
                || utility_into(&de[..half], &hz[..half], cfg.kappa, lo),
                || utility_into(&de[half..], &hz[half..], cfg.kappa, hi),
            );
        }
        a.tick = Some(next_tick);
    }
}
