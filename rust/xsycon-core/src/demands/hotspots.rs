//! `[hotspots]` arrivals (docs/scenarios.md "hotspots"): the arrival intensity per patch
//! and the draw of an arrival's patch from it.
//!
//! The draw sums the intensity of every free patch, in patch order, and looks its uniform
//! draw up in the running sums: that sum's bits are the rule's, so every patch is summed.
//! But the intensity itself is the background almost everywhere: a bump's term
//! `weight exp(-r^2 / (2 sigma^2))` falls below half a unit in the last place of the
//! background a few tens of sigma from its centre, and adding it then leaves the sum's
//! running value as it was, bit for bit (round to nearest). So the intensity is kept from
//! one arrival to the next ([`Intensities`]): the background everywhere, and the exact
//! expression ([`intensity`]) on the boxes around the bumps where a term can count, which
//! are recomputed only when a bump has moved. At 1032 x 1032 with an arrival every tick,
//! computing every patch's intensity at every arrival made a run ten times slower.

use crate::scenario::{Bump, HotspotsConfig};
use crate::torus::Torus;

/// The arrival intensity of `[hotspots]` at patch `p` during tick `ticks`: background plus
/// each bump's weight exp(-r^2 / (2 sigma^2)), r the wrapped distance to the bump's centre
/// (x + vx ticks, y + vy ticks).
pub fn intensity(h: &HotspotsConfig, torus: &Torus, p: usize, ticks: u32) -> f64 {
    let (px, py) = torus.coords(p);
    let mut v = h.background;
    for b in &h.bumps {
        let (cx, cy) = centre(b, torus, ticks);
        let r2 = torus.distance_sq(px as f64, py as f64, cx, cy);
        v += b.weight * (-r2 / (2.0 * b.sigma * b.sigma)).exp();
    }
    v
}

/// Bump `b`'s centre during tick `ticks`, wrapped.
fn centre(b: &Bump, torus: &Torus, ticks: u32) -> (f64, f64) {
    torus.wrap_point(b.x + b.vx * ticks as f64, b.y + b.vy * ticks as f64)
}

/// Below this exponent `exp` is 0 in f64 (its smallest subnormal is exp(-744.4)), so a
/// bump's term is 0 whatever its weight (`exp_is_zero_below_the_cut` checks the library's
/// `exp`).
const EXP_IS_ZERO_BELOW: f64 = -800.0;

/// The half-width, in patches, of the box around a bump's centre outside which its term
/// leaves an intensity of at least `background` unchanged, bit for bit (`None`: no finite
/// box). Outside the box r >= R, so the exponent is at most -R^2 / (2 sigma^2) <= -(X + 1),
/// where X makes `weight exp(-X)` a quarter of the background's unit in the last place
/// (a term below half of it rounds away; the quarter and the 1 absorb the rounding of the
/// exponent, of `exp` and of the product), or makes `exp` 0 with no background.
fn box_half_width(b: &Bump, background: f64) -> Option<i64> {
    if b.weight == 0.0 {
        return Some(-1);
    }
    let x = if background > 0.0 {
        let ulp = f64::from_bits(background.to_bits() + 1) - background;
        (4.0 * b.weight / ulp).ln().clamp(0.0, -EXP_IS_ZERO_BELOW)
    } else {
        -EXP_IS_ZERO_BELOW
    };
    let r = (2.0 * b.sigma * b.sigma * (x + 1.0)).sqrt().ceil() + 1.0;
    (r < (1u64 << 31) as f64).then_some(r as i64)
}

/// The intensity of every patch at the last arrival's tick, and the scratch of the draw.
#[derive(Debug, Clone, Default)]
pub(crate) struct Intensities {
    /// Per patch; valid for the bump centres `centres`.
    lambda: Vec<f64>,
    centres: Vec<(f64, f64)>,
    /// The patches of the bumps' boxes when `lambda` was made (the others hold the
    /// background).
    boxed: Vec<u32>,
    /// The running sums of one draw.
    cumulative: Vec<f64>,
}

impl Intensities {
    /// [`intensity`] at every patch during tick `ticks`.
    fn at(&mut self, h: &HotspotsConfig, torus: &Torus, ticks: u32) -> &[f64] {
        let n = torus.num_patches();
        let centres: Vec<(f64, f64)> = h.bumps.iter().map(|b| centre(b, torus, ticks)).collect();
        if self.lambda.len() == n && centres == self.centres {
            return &self.lambda;
        }
        if self.lambda.len() != n {
            self.lambda = vec![h.background; n];
            self.boxed.clear();
        }
        for &p in &self.boxed {
            self.lambda[p as usize] = h.background;
        }
        self.boxed.clear();
        let (w, hgt) = (torus.width, torus.height());
        let mut whole = false;
        for (b, &(cx, cy)) in h.bumps.iter().zip(&centres) {
            let Some(r) = box_half_width(b, h.background) else {
                whole = true;
                break;
            };
            if r < 0 {
                continue;
            }
            // The columns and rows whose patch centres lie within r + 1 of the centre, on
            // the circle of each axis (all of them when the box spans it).
            let (x0, y0) = (cx - torus.min_pxcor as f64, cy - torus.min_pycor as f64);
            let span = |c: f64, len: usize| -> Vec<usize> {
                let (lo, hi) = ((c - r as f64).floor() as i64 - 1, (c + r as f64).ceil() as i64 + 1);
                if hi - lo + 1 >= len as i64 {
                    (0..len).collect()
                } else {
                    (lo..=hi).map(|i| i.rem_euclid(len as i64) as usize).collect()
                }
            };
            let (cols, rows) = (span(x0, w), span(y0, hgt));
            self.boxed.extend(rows.iter().flat_map(|&y| cols.iter().map(move |&x| (y * w + x) as u32)));
        }
        if whole {
            self.boxed.clear();
            self.boxed.extend(0..n as u32);
        } else {
            self.boxed.sort_unstable();
            self.boxed.dedup();
        }
        for &p in &self.boxed {
            self.lambda[p as usize] = intensity(h, torus, p as usize, ticks);
        }
        self.centres = centres;
        &self.lambda
    }

    /// A patch drawn with chance proportional to the intensity during tick `ticks` among
    /// the patches `free` accepts, from the uniform draw `u01` in [0, 1).
    pub(crate) fn draw(
        &mut self,
        h: &HotspotsConfig,
        torus: &Torus,
        ticks: u32,
        free: impl Fn(usize) -> bool,
        u01: impl FnOnce() -> f64,
    ) -> usize {
        let n = torus.num_patches();
        self.at(h, torus, ticks);
        let (lambda, cumulative) = (&self.lambda, &mut self.cumulative);
        cumulative.resize(n, 0.0);
        let mut total = 0.0;
        for (p, (c, &l)) in cumulative.iter_mut().zip(lambda).enumerate() {
            total += if free(p) { l } else { 0.0 };
            *c = total;
        }
        let u = u01() * total;
        // The first patch whose cumulative weight exceeds u (weights are non-decreasing).
        let k = cumulative.partition_point(|&c| c <= u).min(n - 1);
        // Rounding can land on a zero-weight patch at the end; step back to a free one.
        (0..=k).rev().find(|&p| free(p)).unwrap_or(k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_is_zero_below_the_cut() {
        for x in [EXP_IS_ZERO_BELOW, EXP_IS_ZERO_BELOW - 0.5, -1e4, -1e300, f64::MIN] {
            assert_eq!(x.exp().to_bits(), 0.0f64.to_bits(), "exp({x})");
        }
        assert!((-744.0f64).exp() > 0.0, "the cut is below the smallest subnormal's exponent");
    }

    /// The kept intensities against [`intensity`] at every patch, bit for bit, over ticks
    /// in which bumps drift across the world's edges: tiny and huge sigmas (a box of one
    /// patch, a box over the whole world), a weightless bump, no background (the box of
    /// `exp`'s underflow), and weights far above and below the background.
    #[test]
    fn kept_intensities_are_the_rule_everywhere() {
        let bump = |x: f64, y: f64, sigma: f64, weight: f64, vx: f64, vy: f64| Bump { x, y, sigma, weight, vx, vy };
        let cases = [
            (0.02, vec![bump(-8.0, -8.0, 3.0, 1.0, 0.0, 0.0), bump(8.0, 8.0, 2.5, 1.0, 0.7, -0.3)]),
            (0.0, vec![bump(3.0, -1.0, 0.8, 2.0, -1.3, 0.4)]),
            (1.0, vec![bump(0.0, 0.0, 0.05, 1e-30, 0.2, 0.2), bump(5.0, 2.0, 1.5, 1e12, 0.0, 1.1)]),
            (0.3, vec![bump(1.0, 1.0, 400.0, 1.0, 0.5, 0.5), bump(-4.0, 6.0, 1.0, 0.0, 0.0, 0.0)]),
        ];
        for (w, hgt) in [(33usize, 33usize), (97, 61), (5, 3)] {
            let torus = Torus::new(w, hgt);
            for (background, bumps) in &cases {
                let h = HotspotsConfig { background: *background, bumps: bumps.clone() };
                let mut kept = Intensities::default();
                for ticks in [0u32, 1, 2, 3, 40, 41, 200, 201, 202] {
                    let got: Vec<u64> = kept.at(&h, &torus, ticks).iter().map(|v| v.to_bits()).collect();
                    let want: Vec<u64> =
                        (0..torus.num_patches()).map(|p| intensity(&h, &torus, p, ticks).to_bits()).collect();
                    assert!(got == want, "{w} x {hgt}, background {background}, tick {ticks}");
                }
            }
        }
    }
}
