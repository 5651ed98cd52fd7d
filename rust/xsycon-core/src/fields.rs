//! Field update kernels (SPEC 4): decay, leak, reseed and conservative diffusion on
//! the torus. Each field takes two passes over memory: a row pass that applies the
//! pointwise update (decay, leak, source, cap) and forms horizontal neighbour sums, and
//! a column pass that finishes the stencil (and, for phi_de, the statistics' sums).
//! Both are plain loops over contiguous rows, so they vectorise.

use crate::config::{Config, Diffusion};
use crate::map::Map;
use crate::pages::AlignedBuf;
use crate::torus::Torus;

mod ahead;
mod banded;
use banded::{decay_demand_diffuse_into_body, decay_hazard_diffuse_into_body};
mod sums;
mod transport;
use transport::{diffuse_walled_body, transport_wind_into_body};

pub use sums::sum_and_sumsq;

pub(crate) use ahead::LookAhead;

/// Define `pub fn $name` that runs `$body_fn` compiled for AVX-512 (eight f64 lanes) or
/// AVX2 (four) when the CPU has it, and for baseline x86-64 (SSE2, two) otherwise. All
/// compile the same element-wise IEEE operations in the same order (no FMA contraction),
/// so their results are bit for bit the same; only the vector width differs.
macro_rules! simd_dispatch {
    ($(#[$doc:meta])* $name:ident, $avx512:ident, $avx2:ident, $body_fn:ident, ($($arg:ident : $ty:ty),*) $(-> $ret:ty)?) => {
        $(#[$doc])*
        pub fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                if has_avx512() {
                    // SAFETY: the CPU supports these AVX-512 subsets, checked just above.
                    return unsafe { $avx512($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU supports AVX2, checked just above.
                    return unsafe { $avx2($($arg),*) };
                }
            }
            $body_fn($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl")]
        unsafe fn $avx512($($arg: $ty),*) $(-> $ret)? {
            $body_fn($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        unsafe fn $avx2($($arg: $ty),*) $(-> $ret)? {
            $body_fn($($arg),*)
        }
    };
}

/// Whether the CPU has the AVX-512 subsets the kernels are compiled for (foundation,
/// byte/word for the blocked mask's bytes, dq and the 256/128-bit forms).
#[cfg(target_arch = "x86_64")]
#[inline]
fn has_avx512() -> bool {
    std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512bw")
        && std::arch::is_x86_feature_detected!("avx512dq")
        && std::arch::is_x86_feature_detected!("avx512vl")
}

simd_dispatch!(
    /// phi_de's pointwise decay (SPEC 4.1-4.2): `v = max(0, v (1 - decay) - leak)`.
    decay_demand, decay_demand_avx512, decay_demand_avx2, decay_demand_body, (v: &mut [f64], keep: f64, leak: f64)
);
simd_dispatch!(
    /// phi_hz's pointwise decay and reseed (SPEC 4.1, 4.3): `v = v (1 - decay)`, then
    /// `v = hz_source` on blocked patches.
    decay_hazard, decay_hazard_avx512, decay_hazard_avx2, decay_hazard_body, (v: &mut [f64], keep: f64, blocked: &[bool], hz_source: f64)
);
simd_dispatch!(
    /// [`decay_demand`] from `src` into `dst`.
    decay_demand_into, decay_demand_into_avx512, decay_demand_into_avx2, decay_demand_into_body, (src: &[f64], dst: &mut [f64], keep: f64, leak: f64)
);
simd_dispatch!(
    /// [`decay_hazard`] from `src` into `dst`.
    decay_hazard_into, decay_hazard_into_avx512, decay_hazard_into_avx2, decay_hazard_into_body, (src: &[f64], dst: &mut [f64], keep: f64, blocked: &[bool], hz_source: f64)
);
simd_dispatch!(
    /// [`diffuse`] with moore8 and the new field's sums; see `diffuse_moore8_with_sums_body`.
    diffuse_moore8_with_sums, diffuse_moore8_with_sums_avx512, diffuse_moore8_with_sums_avx2, diffuse_moore8_with_sums_body, (v: &mut [f64], width: usize, d: f64, scratch: &mut DiffusionScratch) -> (f64, f64)
);
simd_dispatch!(
    /// Diffuse field `v` (row-major, `width` columns) in place with share `d` (SPEC 4.5);
    /// see `diffuse_body`.
    diffuse, diffuse_avx512, diffuse_avx2, diffuse_body, (v: &mut [f64], width: usize, d: f64, kind: Diffusion, scratch: &mut DiffusionScratch)
);
simd_dispatch!(
    /// [`diffuse`] with the no-flux rule at walls applied in its last pass
    /// (fields/transport.rs, [`Map::wall_class`]); see `diffuse_walled_body`.
    diffuse_walled, diffuse_walled_avx512, diffuse_walled_avx2, diffuse_walled_body, (v: &mut [f64], width: usize, d: f64, kind: Diffusion, scratch: &mut DiffusionScratch, wall_class: &[u8])
);

simd_dispatch!(
    /// Transport with wind (fields/transport.rs) of `src` into `dst`: the diffusion with
    /// share `d` (`stencil` = (d, kind)), the no-flux rule at walls (`wall_class`,
    /// [`Map::wall_class`], if there are walls) and the advection by the wind velocity
    /// `wind` (u_x, u_y), all in the diffusion's last pass; see `transport_wind_into_body`.
    transport_wind_into, transport_wind_into_avx512, transport_wind_into_avx2, transport_wind_into_body, (src: &[f64], dst: &mut [f64], width: usize, stencil: (f64, Diffusion), scratch: &mut DiffusionScratch, wall_class: Option<&[u8]>, wind: (f64, f64))
);

simd_dispatch!(
    /// phi_hz's [`decay_hazard_into`] then [`diffuse`] with moore8 (`cfg`'s rates), in one
    /// sweep over bands of rows (fields/banded.rs): the same values. For fields at least
    /// three rows high.
    decay_hazard_diffuse_into, decay_hazard_diffuse_into_avx512, decay_hazard_diffuse_into_avx2, decay_hazard_diffuse_into_body, (src: &[f64], dst: &mut [f64], blocked: &[bool], cfg: &Config, width: usize, scratch: &mut DiffusionScratch)
);
simd_dispatch!(
    /// phi_de's [`decay_demand_into`] then [`diffuse`] with moore8 (`cfg`'s rates), in one
    /// sweep over bands of rows (fields/banded.rs): the same values. For fields at least
    /// three rows high.
    decay_demand_diffuse_into, decay_demand_diffuse_into_avx512, decay_demand_diffuse_into_avx2, decay_demand_diffuse_into_body, (src: &[f64], dst: &mut [f64], cfg: &Config, width: usize, scratch: &mut DiffusionScratch)
);
simd_dispatch!(
    /// The greedy utility before its crowding and noise terms (SPEC 7.3), per patch:
    /// `u = de - kappa hz`, the turn's own two operations in its order.
    utility_into, utility_into_avx512, utility_into_avx2, utility_into_body, (de: &[f64], hz: &[f64], kappa: f64, u: &mut [f64])
);

/// The two fields (SPEC 1: phi_de and phi_hz on every patch, row-major) with the
/// scratch their update reuses and the sums of phi_de the statistics read.
#[derive(Debug, Clone)]
pub struct Fields {
    pub(crate) de: AlignedBuf,
    pub(crate) hz: AlignedBuf,
    scratch: DiffusionScratch,
    /// phi_hz's own scratch when the two fields are updated at once (large worlds).
    scratch_hz: DiffusionScratch,
    /// The buffer a field's transport with wind writes into and swaps with it, per field.
    spare: AlignedBuf,
    spare_hz: AlignedBuf,
    /// Sum and sum of squares of phi_de after the last update.
    pub(crate) de_sums: (f64, f64),
    /// The next tick's update, computed during this tick's moves (large worlds).
    ahead: ahead::Ahead,
    /// phi_de - kappa phi_hz of tick `utility_tick`, made with the look-ahead (large
    /// worlds without `[sensing]`): what a greedy turn reads of both fields, in one
    /// array, so a turn fetches half the lines of them from memory.
    utility: AlignedBuf,
    utility_tick: Option<u32>,
}

impl Fields {
    /// Both fields zero (SPEC 3.1).
    pub fn new(num_patches: usize) -> Fields {
        Fields {
            de: AlignedBuf::zeros(num_patches),
            hz: AlignedBuf::zeros(num_patches),
            scratch: DiffusionScratch::default(),
            scratch_hz: DiffusionScratch::default(),
            spare: AlignedBuf::default(),
            spare_hz: AlignedBuf::default(),
            de_sums: (0.0, 0.0),
            ahead: ahead::Ahead::default(),
            utility: AlignedBuf::default(),
            utility_tick: None,
        }
    }

    /// The field update of SPEC 4, in its order: decay and leak of phi_de, decay of
    /// phi_hz and its reseed on `hazard_sources` (the blocked patches), the demand sources
    /// (`write_sources`, owned by [`crate::demands`], which writes only on the patches
    /// `source_patches` lists), then transport of phi_de and of phi_hz (SPEC 4.5; with a
    /// map no flux through walls, with `[wind]` advection).
    ///
    /// The two fields never read each other here, so a large world updates them on two
    /// threads at once; each field's arithmetic is the same in the same order either way,
    /// so the result is bit for bit the same whatever the thread count.
    ///
    /// `use_look_ahead`: take what [`Fields::look_ahead`] computed for this tick during the
    /// last tick's moves, if anything, and leave phi_de's sums to this tick's look-ahead.
    /// Without it, whatever was computed ahead is dropped.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn update(
        &mut self,
        cfg: &Config,
        torus: &Torus,
        ticks: u32,
        map: Option<&Map>,
        hazard_sources: &[bool],
        source_patches: &[u32],
        write_sources: impl FnOnce(&mut [f64]) + Send,
        use_look_ahead: bool,
    ) {
        let medium = Medium::at(cfg, torus, map, ticks);
        let computed_ahead = self.ahead.take(ticks);
        self.utility_tick = None;
        if use_look_ahead && computed_ahead.fields {
            std::mem::swap(&mut self.hz, &mut self.ahead.hz);
            self.ahead.add_sources(&mut self.de, &medium, source_patches, write_sources);
            std::mem::swap(&mut self.de, &mut self.ahead.de);
            if computed_ahead.utility {
                self.ahead.utility_with_sources(&self.de, &self.hz, cfg.kappa);
                std::mem::swap(&mut self.utility, &mut self.ahead.utility);
                self.utility_tick = Some(ticks);
            }
            return;
        }
        let hazard = |hz: &mut AlignedBuf, scratch: &mut DiffusionScratch, spare: &mut AlignedBuf| {
            decay_hazard(hz, 1.0 - cfg.decay_hz, hazard_sources, cfg.hz_source);
            medium.transport(hz, cfg.diff_hz, scratch, spare);
        };
        if crate::scale::is_large(self.de.len()) {
            let (de, hz) = (&mut self.de, &mut self.hz);
            let (s_de, s_hz) = (&mut self.scratch, &mut self.scratch_hz);
            let (p_de, p_hz) = (&mut self.spare, &mut self.spare_hz);
            let demand = || update_demand(de, &medium, s_de, p_de, write_sources);
            (self.de_sums, ()) = rayon::join(demand, || hazard(hz, s_hz, p_hz));
        } else {
            // The same steps one field after the other (SPEC 4 lists phi_hz's decay before
            // phi_de's sources, but neither reads the other field, so no value changes).
            // phi_de does not change again before this tick's statistics are sampled.
            self.de_sums = update_demand(&mut self.de, &medium, &mut self.scratch, &mut self.spare, write_sources);
            hazard(&mut self.hz, &mut self.scratch, &mut self.spare);
        }
    }

    /// phi_hz was written after this tick's update (a hazard event, SPEC 6.3b): the
    /// utility made from it no longer holds.
    pub(crate) fn hz_changed(&mut self) {
        self.utility_tick = None;
    }

    /// See [`crate::pages`].
    pub(crate) fn advise_huge_pages(&self) {
        for v in [&self.de, &self.hz] {
            crate::pages::advise_huge(v);
        }
    }

    /// Split the fields into what this tick's moves read (phi_de, phi_hz) and the work of
    /// computing the next tick's update from them at the same time ([`LookAhead::run`],
    /// with the world, its walls and the blocked patches `hazard_sources`). Cheap: only
    /// `run` does any work. Also phi_de - kappa phi_hz if it was made for tick `ticks`.
    pub(crate) fn look_ahead<'a>(
        &'a mut self,
        cfg: &'a Config,
        torus: &'a Torus,
        map: Option<&'a Map>,
        hazard_sources: &'a [bool],
        ticks: u32,
    ) -> (&'a [f64], &'a [f64], Option<&'a [f64]>, LookAhead<'a>) {
        let work = LookAhead {
            cfg,
            torus,
            map,
            hazard_sources,
            de: &self.de,
            hz: &self.hz,
            ahead: &mut self.ahead,
            scratch_de: &mut self.scratch,
            scratch_hz: &mut self.scratch_hz,
            spare_de: &mut self.spare,
            spare_hz: &mut self.spare_hz,
            de_sums: &mut self.de_sums,
        };
        let utility = (self.utility_tick == Some(ticks)).then_some(&self.utility[..]);
        (&self.de, &self.hz, utility, work)
    }
}

/// phi_de's update (SPEC 4.1, 4.2, 4.4, 4.5), returning its sum and sum of squares after
/// it (phi_de does not change again before this tick's statistics are sampled).
fn update_demand(
    de: &mut AlignedBuf,
    medium: &Medium<'_>,
    scratch: &mut DiffusionScratch,
    spare: &mut AlignedBuf,
    write_sources: impl FnOnce(&mut [f64]),
) -> (f64, f64) {
    let cfg = medium.cfg;
    decay_demand(de, 1.0 - cfg.decay_de, cfg.leak_de);
    write_sources(de);
    medium.transport_with_sums(de, cfg.diff_de, scratch, spare)
}

/// What a field's transport at one tick depends on besides the field: the stencil, the
/// world, its walls and the wind at that tick.
struct Medium<'a> {
    cfg: &'a Config,
    torus: &'a Torus,
    map: Option<&'a Map>,
    wind: Option<(f64, f64)>,
}

impl<'a> Medium<'a> {
    fn at(cfg: &'a Config, torus: &'a Torus, map: Option<&'a Map>, ticks: u32) -> Medium<'a> {
        Medium { cfg, torus, map, wind: cfg.wind.as_ref().map(|w| w.velocity(ticks)) }
    }

    /// Walls and wind off: SPEC 4.5's diffusion alone.
    fn is_plain(&self) -> bool {
        self.map.is_none() && self.wind.is_none()
    }

    /// [`Medium::transport`], returning the new field's sum and sum of squares (from the
    /// diffusion's own pass where walls and wind are off and the stencil is moore8).
    fn transport_with_sums(
        &self,
        v: &mut AlignedBuf,
        d: f64,
        scratch: &mut DiffusionScratch,
        spare: &mut AlignedBuf,
    ) -> (f64, f64) {
        if self.is_plain() && matches!(self.cfg.diffusion, Diffusion::Moore8) {
            return diffuse_moore8_with_sums(v, self.torus.width, d, scratch);
        }
        self.transport(v, d, scratch, spare);
        sum_and_sumsq(v)
    }

    /// SPEC 4.5 for field `v` with share `d`, plus the wall and wind corrections. With wind
    /// the new field is written into `spare`, which then changes places with `v`.
    fn transport(&self, v: &mut AlignedBuf, d: f64, scratch: &mut DiffusionScratch, spare: &mut AlignedBuf) {
        let kind = self.cfg.diffusion;
        match (self.map, self.wind) {
            (None, None) => diffuse(v, self.torus.width, d, kind, scratch),
            // Walls without wind: the rule needs each patch's value before the diffusion
            // and after, both at hand in the diffusion's last pass, which applies it (a
            // copy of the field and two passes of the rule were a third of a large world's
            // time on a map).
            (Some(map), None) => diffuse_walled(v, self.torus.width, d, kind, scratch, &map.wall_class),
            // With wind the rule reads each patch's neighbours as they were before the
            // transport, so the new field goes into a second buffer that then changes
            // places with the field (no copy of the field, no pass of the rule's own).
            (map, Some(wind)) => {
                crate::pages::buffer_of_len(spare, v.len());
                let classes = map.map(|m| &m.wall_class[..]);
                transport_wind_into(v, spare, self.torus.width, (d, kind), scratch, classes, wind);
                std::mem::swap(v, spare);
            }
        }
    }
}

#[inline(always)]
pub(crate) fn decay_demand_one(x: f64, keep: f64, leak: f64) -> f64 {
    if leak > 0.0 {
        let y = x * keep - leak;
        // A comparison, not f64::max, so it compiles to one maxpd.
        if y > 0.0 {
            y
        } else {
            0.0
        }
    } else {
        x * keep
    }
}

#[inline(always)]
fn decay_demand_body(v: &mut [f64], keep: f64, leak: f64) {
    // The branch on leak taken once, outside the loop (with leak = 0 it folds away).
    if leak > 0.0 {
        v.iter_mut().for_each(|x| *x = decay_demand_one(*x, keep, leak));
    } else {
        v.iter_mut().for_each(|x| *x = decay_demand_one(*x, keep, 0.0));
    }
}

#[inline(always)]
fn utility_into_body(de: &[f64], hz: &[f64], kappa: f64, u: &mut [f64]) {
    for ((u, &d), &h) in u.iter_mut().zip(de).zip(hz) {
        *u = d - kappa * h;
    }
}

#[inline(always)]
fn decay_demand_into_body(src: &[f64], dst: &mut [f64], keep: f64, leak: f64) {
    if leak > 0.0 {
        dst.iter_mut().zip(src).for_each(|(y, &x)| *y = decay_demand_one(x, keep, leak));
    } else {
        dst.iter_mut().zip(src).for_each(|(y, &x)| *y = decay_demand_one(x, keep, 0.0));
    }
}

#[inline(always)]
fn decay_hazard_body(v: &mut [f64], keep: f64, blocked: &[bool], hz_source: f64) {
    for (x, &b) in v.iter_mut().zip(blocked) {
        *x = if b { hz_source } else { *x * keep };
    }
}

#[inline(always)]
fn decay_hazard_into_body(src: &[f64], dst: &mut [f64], keep: f64, blocked: &[bool], hz_source: f64) {
    for ((y, &x), &b) in dst.iter_mut().zip(src).zip(blocked) {
        *y = if b { hz_source } else { x * keep };
    }
}

/// Scratch buffers reused across ticks so the field update allocates nothing (after the
/// first).
#[derive(Debug, Clone, Default)]
pub struct DiffusionScratch {
    /// Horizontal neighbour sums of the updated field: for moore8, row y's at rows
    /// [(y + 1) w, (y + 2) w), with the last row's copied before the first and the first
    /// row's after the last, so that every patch's rows above, at and below are at i, i + w
    /// and i + 2 w (one flat loop, no wrapped rows).
    rows: AlignedBuf,
    /// One row of wall classes of a world without walls, all 0 ([`transport_wind_into`]).
    open_row: Vec<u8>,
}

/// [`DiffusionScratch::rows`] sized for a field of `n` patches, `width` wide.
fn row_sums_buffer(rows: &mut AlignedBuf, n: usize, width: usize) -> &mut [f64] {
    crate::pages::buffer_of_len(rows, n + 2 * width);
    rows
}

/// What a stencil's last pass reads besides each patch's own value: moore8's row sums
/// above, at and below each patch, or vonneumann4's sums of the four neighbours.
enum NeighbourSums<'a> {
    Moore8(sums::Rows<'a>),
    Vonneumann4(&'a [f64]),
}

/// The neighbour sums of field `v` (`w` wide) for stencil `kind`, in `rows` (a
/// [`DiffusionScratch`]'s), with the stencil's (keep, share) for share `d`: the first
/// passes every diffusion kernel shares.
#[inline(always)]
fn neighbour_sums<'a>(
    v: &[f64],
    w: usize,
    d: f64,
    kind: Diffusion,
    rows: &'a mut AlignedBuf,
) -> ((f64, f64), NeighbourSums<'a>) {
    let n = v.len();
    let rows = row_sums_buffer(rows, n, w);
    match kind {
        Diffusion::Moore8 => {
            moore8_padded_row_sums(v, rows, w);
            (moore8_weights(d), NeighbourSums::Moore8(padded_rows(rows, w, n)))
        }
        Diffusion::Vonneumann4 => {
            (vonneumann4_weights(d), NeighbourSums::Vonneumann4(vonneumann4_neighbour_sums(v, rows, w)))
        }
    }
}

/// Diffuse field `v` (row-major, `width` columns) in place with share `d` (SPEC 4.5).
///
/// moore8: each patch keeps (1 - d) a and gives d a / 8 to each of its 8 neighbours,
/// i.e. new = (1 - d) a + d/8 (box3x3(a) - a), with the 3x3 box sum done as a
/// horizontal then a vertical 3-sum. vonneumann4: new = (1 - d) a + d/4 (N + E + S + W).
/// Each step is one flat pass: with 33-wide rows, fusing decay, reseed and statistics
/// into per-row loops measured slower (more loop overhead than memory traffic saved).
#[inline(always)]
fn diffuse_body(v: &mut [f64], width: usize, d: f64, kind: Diffusion, scratch: &mut DiffusionScratch) {
    match neighbour_sums(v, width, d, kind, &mut scratch.rows) {
        ((keep, share), NeighbourSums::Moore8(r)) => {
            for (((c, u), m), dn) in v.iter_mut().zip(r.up).zip(r.mid).zip(r.down) {
                *c = moore8_combine(keep, share, *c, *u, *m, *dn);
            }
        }
        ((keep, share), NeighbourSums::Vonneumann4(sums)) => {
            for (c, p) in v.iter_mut().zip(sums) {
                *c = vonneumann4_combine(keep, share, *c, *p);
            }
        }
    }
}

/// vonneumann4's sums of the four neighbours of each patch of `v` into the first `v.len()`
/// of `rows`: left + right, then up + down added before `v` is overwritten.
#[inline(always)]
fn vonneumann4_neighbour_sums<'a>(v: &[f64], rows: &'a mut [f64], w: usize) -> &'a [f64] {
    let n = v.len();
    let h = n / w;
    let rows = &mut rows[..n];
    row_sums(v, rows, w, false);
    for y in 0..h {
        let (up, down) = (((y + h - 1) % h) * w, ((y + 1) % h) * w);
        for x in 0..w {
            rows[y * w + x] = vonneumann4_sum(rows[y * w + x], v[up + x], v[down + x]);
        }
    }
    rows
}

/// moore8's row sums into the padded layout of [`DiffusionScratch::rows`].
#[inline(always)]
fn moore8_padded_row_sums(v: &[f64], rows: &mut [f64], w: usize) {
    let n = v.len();
    row_sums(v, &mut rows[w..w + n], w, true);
    rows.copy_within(n..n + w, 0);
    rows.copy_within(w..2 * w, n + w);
}

/// [`diffuse`] with moore8, returning the sum and the sum of squares of the new field
/// (the statistics' sums, SPEC 9) from its last pass (fields/sums.rs), bit for bit the
/// same as the diffusion followed by [`sum_and_sumsq`].
#[inline(always)]
fn diffuse_moore8_with_sums_body(v: &mut [f64], width: usize, d: f64, scratch: &mut DiffusionScratch) -> (f64, f64) {
    let (w, n) = (width, v.len());
    let rows = row_sums_buffer(&mut scratch.rows, n, w);
    moore8_padded_row_sums(v, rows, w);
    let (keep, share) = moore8_weights(d);
    sums::moore8_combine_with_sums(v, padded_rows(rows, w, n), keep, share)
}

/// The row sums above, at and below each of the `n` patches in moore8's padded layout
/// ([`DiffusionScratch::rows`]).
#[inline(always)]
fn padded_rows(rows: &[f64], w: usize, n: usize) -> sums::Rows<'_> {
    sums::Rows { up: &rows[..n], mid: &rows[w..w + n], down: &rows[2 * w..2 * w + n] }
}

/// Horizontal 3-sums (or 2-sums without the centre) with wrap-around in x, as one flat
/// loop over the whole field and then a fix of each row's first and last element.
#[inline(always)]
fn row_sums(v: &[f64], out: &mut [f64], width: usize, include_centre: bool) {
    let c = if include_centre { 1.0 } else { 0.0 };
    let n = v.len();
    for (((o, l), m), r) in out[1..n - 1].iter_mut().zip(&v[..n - 2]).zip(&v[1..n - 1]).zip(&v[2..]) {
        *o = row3(*l, *m, *r, c);
    }
    for (src, dst) in v.chunks_exact(width).zip(out.chunks_exact_mut(width)) {
        dst[0] = row3(src[width - 1], src[0], src[1], c);
        dst[width - 1] = row3(src[width - 2], src[width - 1], src[0], c);
    }
}

// The stencils' arithmetic, one expression each, shared by the whole-field kernels and
// the look-ahead's recomputation around sources (fields/ahead.rs) so the two agree bit
// for bit. No FMA contraction: Rust does not fuse `a * b + c` unless asked.

/// A horizontal neighbour sum: left + c * centre + right (c = 1: moore8, 0: vonneumann4).
#[inline(always)]
pub(crate) fn row3(l: f64, m: f64, r: f64, c: f64) -> f64 {
    l + c * m + r
}

/// moore8's (keep, share): new = keep a + share (box3x3(a)), keep = 1 - d - d/8.
#[inline(always)]
pub(crate) fn moore8_weights(d: f64) -> (f64, f64) {
    (1.0 - d - d / 8.0, d / 8.0)
}

/// moore8's new value from the centre and the row sums above (y - 1), at and below (y + 1).
#[inline(always)]
pub(crate) fn moore8_combine(keep: f64, share: f64, c: f64, up: f64, mid: f64, down: f64) -> f64 {
    keep * c + share * (up + mid + down)
}

/// vonneumann4's sum of the four neighbours from the row sum (left + right) and the
/// patches above (y - 1) and below (y + 1).
#[inline(always)]
pub(crate) fn vonneumann4_sum(row: f64, up: f64, down: f64) -> f64 {
    row + (up + down)
}

/// vonneumann4's (keep, share) = (1 - d, d/4).
#[inline(always)]
pub(crate) fn vonneumann4_weights(d: f64) -> (f64, f64) {
    (1.0 - d, d / 4.0)
}

#[inline(always)]
pub(crate) fn vonneumann4_combine(keep: f64, share: f64, c: f64, sum: f64) -> f64 {
    keep * c + share * sum
}

#[cfg(test)]
mod tests;
