//! World geometry (SPEC 1): a W x H lattice of patches wrapping in both axes, with
//! NetLogo coordinates (odd sizes centred on 0) and continuous carrier positions.

/// Patch lattice and the continuous plane over it. Patches are stored row-major,
/// index = (pycor - min_pycor) * width + (pxcor - min_pxcor).
///
/// Made only by [`Torus::new`] and never changed after (the size and the tables are not
/// writable outside this crate): every patch index its tables hold or its methods return
/// is below [`Torus::num_patches`], which the carriers' turns rely on to read the spatial
/// index without bounds checks (fleet/index.rs).
#[derive(Debug, Clone)]
pub struct Torus {
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub min_pxcor: i32,
    pub min_pycor: i32,
    /// The four von Neumann neighbours of each patch, in the order N, E, S, W.
    pub(crate) neighbours4: Vec<[u32; 4]>,
    /// The 3 x 3 block around each patch, row-major from (-1, -1) to (+1, +1).
    pub(crate) block9: Vec<[u32; 9]>,
    /// width and height as f64, and the low edges min_pxcor - 0.5 and min_pycor - 0.5 of
    /// the plane: kept because converting a usize to f64 takes several instructions on
    /// x86-64, and the moves and distances use them all the time.
    size_x: f64,
    size_y: f64,
    lo_x: f64,
    lo_y: f64,
    /// ceil(2^64 / width): index / width as one multiply ([`Torus::coords`]).
    width_reciprocal: u64,
}

/// floor(x) as i32 without a libm call (baseline x86-64 has no rounding instruction).
/// Exact for |x| < 2^31, which covers every coordinate of a world of at most 4096 cells.
#[inline]
pub fn floor_i32(x: f64) -> i32 {
    let i = truncate_i32(x);
    i.wrapping_sub(((i as f64) > x) as i32)
}

/// x rounded toward zero, for |x| < 2^31 (outside: i32::MIN on x86-64, saturated
/// elsewhere). On x86-64 the one instruction `cvttsd2si`: `x as i32` adds the clamps and
/// the NaN test of Rust's saturating cast, which every position's patch would pay.
#[inline(always)]
fn truncate_i32(x: f64) -> i32 {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_cvttsd_si32, _mm_set_sd};
        // SAFETY: SSE2 is part of the x86-64 baseline, so every x86-64 CPU has it.
        unsafe { _mm_cvttsd_si32(_mm_set_sd(x)) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        x as i32
    }
}

/// `v` modulo `n`, fast for the common case of `v` within one period of [0, n).
#[inline]
fn wrap_index(v: i32, n: i32) -> usize {
    if v < 0 {
        if v >= -n {
            (v + n) as usize
        } else {
            v.rem_euclid(n) as usize
        }
    } else if v >= n {
        if v < 2 * n {
            (v - n) as usize
        } else {
            (v % n) as usize
        }
    } else {
        v as usize
    }
}

/// Direction offsets in the order of the von Neumann neighbours (`Torus::neighbours4`):
/// N (+y), E (+x), S, W.
pub const DIRECTIONS: [(i32, i32); 4] = [(0, 1), (1, 0), (0, -1), (-1, 0)];

impl Torus {
    /// The torus of this size, shared: its lookup tables (about 56 KB at 33 x 33) are
    /// built once per size and process, so a batch of worlds keeps one copy in cache
    /// instead of one per world.
    pub fn shared(width: usize, height: usize) -> std::sync::Arc<Torus> {
        use std::collections::HashMap;
        use std::sync::{Arc, Mutex, OnceLock};
        type Cache = Mutex<HashMap<(usize, usize), Arc<Torus>>>;
        static CACHE: OnceLock<Cache> = OnceLock::new();
        let mut cache = CACHE.get_or_init(Default::default).lock().unwrap_or_else(|e| e.into_inner());
        cache.entry((width, height)).or_insert_with(|| Arc::new(Torus::new(width, height))).clone()
    }

    pub fn new(width: usize, height: usize) -> Torus {
        // NetLogo centres odd sizes on 0 (-16..16 for 33); an even size gets the extra
        // patch on the negative side (-2..1 for 4).
        let min_pxcor = -((width / 2) as i32);
        let min_pycor = -((height / 2) as i32);
        let mut t = Torus {
            width,
            height,
            min_pxcor,
            min_pycor,
            neighbours4: Vec::new(),
            block9: Vec::new(),
            size_x: width as f64,
            size_y: height as f64,
            lo_x: min_pxcor as f64 - 0.5,
            lo_y: min_pycor as f64 - 0.5,
            width_reciprocal: (u64::MAX / width.max(1) as u64).wrapping_add(1),
        };
        t.neighbours4 = (0..width * height)
            .map(|i| {
                let (px, py) = t.coords(i);
                DIRECTIONS.map(|(dx, dy)| t.index(px + dx, py + dy) as u32)
            })
            .collect();
        t.block9 = (0..width * height)
            .map(|i| {
                let (px, py) = t.coords(i);
                std::array::from_fn(|k| t.index(px + (k % 3) as i32 - 1, py + (k / 3) as i32 - 1) as u32)
            })
            .collect();
        t
    }

    /// Patches per row.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Rows.
    pub fn height(&self) -> usize {
        self.height
    }
    pub fn num_patches(&self) -> usize {
        self.width * self.height
    }
    pub fn max_pxcor(&self) -> i32 {
        self.min_pxcor + self.width as i32 - 1
    }
    pub fn max_pycor(&self) -> i32 {
        self.min_pycor + self.height as i32 - 1
    }

    /// Patch index of (pxcor, pycor), wrapping coordinates outside the world.
    #[inline]
    pub fn index(&self, pxcor: i32, pycor: i32) -> usize {
        let ix = wrap_index(pxcor - self.min_pxcor, self.width as i32);
        let iy = wrap_index(pycor - self.min_pycor, self.height as i32);
        iy * self.width + ix
    }

    /// (pxcor, pycor) of a patch index.
    #[inline]
    pub fn coords(&self, index: usize) -> (i32, i32) {
        let (x, y) = self.column_row(index);
        (x as i32 + self.min_pxcor, y as i32 + self.min_pycor)
    }

    /// The column and row of a patch index (index % width, index / width).
    #[inline]
    pub fn column_row(&self, index: usize) -> (usize, usize) {
        // index / width as the high half of index * ceil(2^64 / width), exact for every
        // 32-bit index (Lemire, Kaser and Kurz 2019, "Faster remainder by direct
        // computation"): a move's target patch is on the path of every move, and a
        // division is some 15 cycles. A width of 1 (reciprocal 0) is the exception.
        if index <= u32::MAX as usize && self.width > 1 {
            let y = ((index as u128 * self.width_reciprocal as u128) >> 64) as usize;
            (index - y * self.width, y)
        } else {
            (index % self.width, index / self.width)
        }
    }

    /// `block9[patch]`, computed: the same nine indices (tested) without the table, whose
    /// 36 bytes per patch a turn in a large world would fetch from memory. Its entries 7,
    /// 5, 1 and 3 are the von Neumann neighbours, `neighbours4[patch]`'s north, east,
    /// south and west.
    #[inline]
    pub fn block9_of(&self, patch: usize) -> [u32; 9] {
        let (p, w, n) = (patch, self.width, self.width * self.height);
        let x = self.column_row(p).0;
        let south = if p >= w { p - w } else { p + n - w };
        let north = if p + w >= n { p + w - n } else { p + w };
        // Column offsets as wrapping additions: -1 (or +w - 1 at x = 0) and +1 (or 1 - w).
        let left = if x == 0 { w - 1 } else { usize::MAX };
        let right = if x + 1 == w { 1usize.wrapping_sub(w) } else { 1 };
        let row = |r: usize| [r.wrapping_add(left) as u32, r as u32, r.wrapping_add(right) as u32];
        let [a, b, c] = [row(south), row(p), row(north)];
        [a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2]]
    }

    /// The patch a point belongs to: (round(x), round(y)) with .5 rounding up.
    #[inline(always)]
    pub fn patch_of(&self, x: f64, y: f64) -> usize {
        self.index(floor_i32(x + 0.5), floor_i32(y + 0.5))
    }

    #[inline]
    fn wrap(v: f64, lo: f64, size: f64) -> f64 {
        // Positions move at most one unit per step, so one add or subtract almost always
        // suffices; the general case falls back to rem_euclid.
        let hi = lo + size;
        let r = if v >= hi {
            v - size
        } else if v < lo {
            v + size
        } else {
            return v;
        };
        if r >= lo && r < hi {
            return r;
        }
        let r = (v - lo).rem_euclid(size);
        // rem_euclid can return `size` itself for a tiny negative input.
        if r >= size {
            lo
        } else {
            lo + r
        }
    }

    /// Wrap a point into [min - 0.5, max + 0.5) on both axes.
    #[inline]
    pub fn wrap_point(&self, x: f64, y: f64) -> (f64, f64) {
        (Self::wrap(x, self.lo_x, self.size_x), Self::wrap(y, self.lo_y, self.size_y))
    }

    /// The shortest representative of a displacement `d` with |d| < 1.5 size (always the
    /// case between wrapped points) on an axis of length `size`.
    #[inline]
    fn shortest(d: f64, size: f64) -> f64 {
        let half = 0.5 * size;
        if d > half {
            d - size
        } else if d < -half {
            d + size
        } else {
            d
        }
    }

    /// Shortest wrapped displacement from (x1, y1) to (x2, y2).
    #[inline]
    pub fn displacement(&self, x1: f64, y1: f64, x2: f64, y2: f64) -> (f64, f64) {
        (Self::shortest(x2 - x1, self.size_x), Self::shortest(y2 - y1, self.size_y))
    }

    /// Euclidean distance along the shortest wrapped displacement.
    #[inline]
    pub fn distance(&self, x1: f64, y1: f64, x2: f64, y2: f64) -> f64 {
        self.distance_sq(x1, y1, x2, y2).sqrt()
    }

    /// Squared distance along the shortest wrapped displacement.
    #[inline]
    pub fn distance_sq(&self, x1: f64, y1: f64, x2: f64, y2: f64) -> f64 {
        // |shortest(d)| without a branch: for |d| > size / 2 it is size - |d|, which is
        // then the smaller of the two (and d - size or d + size is exactly -(size - |d|)),
        // so the square is the same bit for bit as that of [`Torus::displacement`].
        let short = |d: f64, size: f64| {
            let a = d.abs();
            a.min(size - a)
        };
        let (dx, dy) = (short(x2 - x1, self.size_x), short(y2 - y1, self.size_y));
        dx * dx + dy * dy
    }

    /// The column indices of pxcor - 2 ..= pxcor + 2, wrapped (the world at least 5 wide).
    #[inline]
    pub fn columns5(&self, pxcor: i32) -> [usize; 5] {
        let (c, n) = (pxcor - self.min_pxcor, self.width as i32);
        // Written out: array::from_fn and array::map are not inlined here.
        let w = |v| wrap_index(v, n);
        [w(c - 2), w(c - 1), w(c), w(c + 1), w(c + 2)]
    }

    /// The first patch index of the rows of pycor - 2 ..= pycor + 2, wrapped (the world at
    /// least 5 high).
    #[inline]
    pub fn rows5(&self, pycor: i32) -> [usize; 5] {
        let (r, n) = (pycor - self.min_pycor, self.height as i32);
        let w = |v| wrap_index(v, n) * self.width;
        [w(r - 2), w(r - 1), w(r), w(r + 1), w(r + 2)]
    }

    /// The distinct patch indices whose area can hold a point within `radius` of (x, y),
    /// or `None` when that box covers a whole axis (then the caller scans everything).
    pub fn patch_box(&self, x: f64, y: f64, radius: f64) -> Option<(i32, i32, i32, i32)> {
        // Decide "whole axis" in floating point first: a huge radius would saturate the
        // integer bounds below and make their difference overflow.
        if radius.is_nan() || 2.0 * radius + 2.0 >= self.width.min(self.height) as f64 {
            return None;
        }
        let lo_x = floor_i32(x - radius + 0.5);
        let hi_x = floor_i32(x + radius + 0.5);
        let lo_y = floor_i32(y - radius + 0.5);
        let hi_y = floor_i32(y + radius + 0.5);
        if (hi_x - lo_x + 1) as usize >= self.width || (hi_y - lo_y + 1) as usize >= self.height {
            None
        } else {
            Some((lo_x, hi_x, lo_y, hi_y))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coordinates_are_netlogo_centred() {
        let t = Torus::new(33, 33);
        assert_eq!((t.min_pxcor, t.max_pxcor()), (-16, 16));
        assert_eq!(t.coords(t.index(-16, -16)), (-16, -16));
        assert_eq!(t.index(17, 0), t.index(-16, 0));
        assert_eq!(t.index(0, -17), t.index(0, 16));
        let e = Torus::new(4, 6);
        assert_eq!((e.min_pxcor, e.max_pxcor(), e.min_pycor, e.max_pycor()), (-2, 1, -3, 2));
    }

    #[test]
    fn floor_i32_is_floor() {
        for &x in &[-2.5, -2.0, -1.0000001, -0.5, -0.0, 0.0, 0.49999, 0.5, 1.0, 15.999, 16.5, -16.5] {
            assert_eq!(floor_i32(x), x.floor() as i32, "{x}");
        }
    }

    /// coords' multiply is index / width and index % width, for every patch of many
    /// widths and for indices at the top of the 32-bit range.
    #[test]
    fn coords_is_the_division() {
        for w in (1..=70).chain([127, 128, 129, 1000, 1025, 2049, 4096, 65_535]) {
            let t = Torus::new(w, 3);
            let check = |i: usize| {
                let want = ((i % w) as i32 + t.min_pxcor, (i / w) as i32 + t.min_pycor);
                assert_eq!(t.coords(i), want, "index {i}, width {w}");
            };
            (0..(w * 3).max(5000)).for_each(check);
            (0..5000).for_each(|k| check(u32::MAX as usize - k));
        }
    }

    #[test]
    fn patch_rounding_half_up() {
        let t = Torus::new(33, 33);
        assert_eq!(t.patch_of(0.49, 0.0), t.index(0, 0));
        assert_eq!(t.patch_of(0.5, 0.0), t.index(1, 0));
        assert_eq!(t.patch_of(-0.5, 0.0), t.index(0, 0));
        assert_eq!(t.patch_of(-0.51, -1.5), t.index(-1, -1));
        assert_eq!(t.patch_of(16.49, 0.0), t.index(16, 0));
    }

    /// distance_sq takes |shortest(d)| without a branch; its square must be that of the
    /// displacement's, bit for bit, or the separation checks would change.
    #[test]
    fn distance_sq_is_the_displacement_squared_bit_for_bit() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        for (w, h) in [(33, 33), (3, 5), (4, 4), (1025, 257)] {
            let t = Torus::new(w, h);
            let (x0, y0) = (t.min_pxcor as f64 - 0.5, t.min_pycor as f64 - 0.5);
            let point =
                |rng: &mut rand_pcg::Pcg64| (x0 + rng.random::<f64>() * w as f64, y0 + rng.random::<f64>() * h as f64);
            for k in 0..200_000 {
                let (x1, y1) = point(&mut rng);
                // Half of the pairs at exactly half the axis apart, the case of the tie.
                let (x2, y2) =
                    if k % 2 == 0 { point(&mut rng) } else { t.wrap_point(x1 + 0.5 * w as f64, y1 - 0.5 * h as f64) };
                let (dx, dy) = t.displacement(x1, y1, x2, y2);
                let d2 = t.distance_sq(x1, y1, x2, y2);
                assert_eq!(d2.to_bits(), (dx * dx + dy * dy).to_bits(), "({x1}, {y1}) to ({x2}, {y2}) on {w} x {h}");
            }
        }
    }

    #[test]
    fn wrap_into_half_open_interval() {
        let t = Torus::new(33, 33);
        assert_eq!(t.wrap_point(16.5, 0.0).0, -16.5);
        assert!((t.wrap_point(17.0, -17.0).0 - (-16.0)).abs() < 1e-12);
        assert!((t.wrap_point(0.0, -17.0).1 - 16.0).abs() < 1e-12);
        let (x, _) = t.wrap_point(-16.5 - 1e-18, 0.0);
        assert!((-16.5..16.5).contains(&x));
    }

    #[test]
    fn wrapped_distance_takes_the_short_way() {
        let t = Torus::new(33, 33);
        assert!((t.distance(-16.0, 0.0, 16.0, 0.0) - 1.0).abs() < 1e-12);
        assert!((t.distance(0.0, 16.0, 0.0, -16.0) - 1.0).abs() < 1e-12);
        assert!((t.distance(-16.0, -16.0, 16.0, 16.0) - 2f64.sqrt()).abs() < 1e-12);
        assert!((t.distance(0.0, 0.0, 3.0, 4.0) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn neighbours_are_n_e_s_w_and_wrap() {
        let t = Torus::new(33, 33);
        let n = t.neighbours4[t.index(16, 16)];
        assert_eq!(n, [t.index(16, -16), t.index(-16, 16), t.index(16, 15), t.index(15, 16)].map(|i| i as u32));
    }

    /// The computed neighbourhoods are the tables' for every patch of small, odd, even,
    /// one-wide and long worlds, and every patch they name is in the world (what the turns'
    /// unchecked reads rely on, fleet/index.rs).
    #[test]
    fn computed_neighbourhoods_are_the_tables() {
        let sizes = (1..=9).flat_map(|w| (1..=9).map(move |h| (w, h)));
        for (w, h) in sizes.chain([(33, 33), (64, 3), (3, 64), (1025, 5), (257, 257)]) {
            let t = Torus::new(w, h);
            for p in 0..t.num_patches() {
                let b = t.block9_of(p);
                assert!(b.iter().all(|&q| (q as usize) < t.num_patches()), "block9 of {p} on {w} x {h}: {b:?}");
                assert_eq!(b, t.block9[p], "block9 of {p} on {w} x {h}");
                assert_eq!([b[7], b[5], b[1], b[3]], t.neighbours4[p], "neighbours4 of {p} on {w} x {h}");
            }
        }
    }
}
