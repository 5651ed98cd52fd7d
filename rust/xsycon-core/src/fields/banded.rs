//! A field's decay and moore8 diffusion in one sweep over bands of rows, for the large
//! worlds' look-ahead (fields/ahead.rs).
//!
//! The whole-field kernels make three passes over memory: the pointwise decay into the
//! next field, its row sums, then the combination of each patch with the row sums above,
//! at and below. On a 1025 x 1025 field (8 MB) each pass goes to memory, and the second
//! core computing them while the first moves the carriers waits on it. Here each band of
//! rows is decayed, summed and combined while it is in cache: a row is combined once the
//! row below it has its sums, and the first and last rows, whose neighbours wrap around,
//! at the end. Every value comes from the same expressions on the same inputs as the
//! three passes (the decay, `row_sums`, `moore8_combine`), so the field is the same bit
//! for bit; only the order in which patches are visited changes.

use crate::config::Config;

use super::{
    decay_demand_into_body, decay_hazard_into_body, moore8_combine, moore8_weights, row_sums, DiffusionScratch,
};

/// Rows per band: 16 rows of 1025 patches are 131 kB per array, and a band touches three
/// (the field before, the next field, the row sums) and the blocked flags: well inside a
/// 1 MB L2.
const BAND: usize = 16;

/// Decay `src` into `dst` band by band with `decay` (given a range of patches), then
/// diffuse `dst` with moore8 and share `d`, as `decay` followed by `diffuse` would.
#[inline(always)]
fn decay_then_diffuse(
    dst: &mut [f64],
    width: usize,
    d: f64,
    scratch: &mut DiffusionScratch,
    mut decay: impl FnMut(std::ops::Range<usize>, &mut [f64]),
) {
    let (w, n) = (width, dst.len());
    let h = n / w;
    let rows = super::row_sums_buffer(&mut scratch.rows, n, w);
    let (keep, share) = moore8_weights(d);
    // Row y's sums are at rows[(y + 1) w ..]: padded by a row on each side (DiffusionScratch).
    let combine = |dst: &mut [f64], rows: &[f64], ys: std::ops::Range<usize>| {
        let (a, b) = (ys.start * w, ys.end * w);
        let (up, mid, down) = (&rows[a..b], &rows[a + w..b + w], &rows[a + 2 * w..b + 2 * w]);
        for (((c, u), m), dn) in dst[a..b].iter_mut().zip(up).zip(mid).zip(down) {
            *c = moore8_combine(keep, share, *c, *u, *m, *dn);
        }
    };
    let mut y0 = 0;
    while y0 < h {
        let y1 = (y0 + BAND).min(h);
        let (a, b) = (y0 * w, y1 * w);
        decay(a..b, &mut dst[a..b]);
        row_sums(&dst[a..b], &mut rows[a + w..b + w], w, true);
        // Rows 1 .. h - 2 once the row below has its sums: y0 - 1 .. y1 - 1 now.
        let first = y0.saturating_sub(1).max(1);
        if first < y1 - 1 {
            combine(dst, rows, first..y1 - 1);
        }
        y0 = y1;
    }
    // The pads (the last row's sums before the first, the first's after the last), then
    // the two rows whose neighbours wrap.
    rows.copy_within(n..n + w, 0);
    rows.copy_within(w..2 * w, n + w);
    combine(dst, rows, 0..1);
    if h > 1 {
        combine(dst, rows, h - 1..h);
    }
}

/// phi_hz's `decay_hazard_into(src, dst, ..)` then `diffuse(dst, .., Moore8, ..)` with the
/// rates of `cfg`, in one sweep. For fields at least three rows high.
#[inline(always)]
pub(super) fn decay_hazard_diffuse_into_body(
    src: &[f64],
    dst: &mut [f64],
    blocked: &[bool],
    cfg: &Config,
    width: usize,
    scratch: &mut DiffusionScratch,
) {
    assert!(src.len() == dst.len() && blocked.len() == dst.len() && dst.len() >= 3 * width);
    let (keep, hz_source) = (1.0 - cfg.decay_hz, cfg.hz_source);
    decay_then_diffuse(dst, width, cfg.diff_hz, scratch, |r, out| {
        decay_hazard_into_body(&src[r.clone()], out, keep, &blocked[r], hz_source)
    });
}

/// phi_de's `decay_demand_into(src, dst, ..)` then `diffuse(dst, .., Moore8, ..)` with the
/// rates of `cfg`, in one sweep. For fields at least three rows high.
#[inline(always)]
pub(super) fn decay_demand_diffuse_into_body(
    src: &[f64],
    dst: &mut [f64],
    cfg: &Config,
    width: usize,
    scratch: &mut DiffusionScratch,
) {
    assert!(src.len() == dst.len() && dst.len() >= 3 * width);
    let (keep, leak) = (1.0 - cfg.decay_de, cfg.leak_de);
    decay_then_diffuse(dst, width, cfg.diff_de, scratch, |r, out| decay_demand_into_body(&src[r], out, keep, leak));
}
