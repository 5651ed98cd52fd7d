//! The statistics' sums of phi_de (SPEC 9): its sum and sum of squares after each field
//! update, with eight running sums (element i goes to sum i % 8) added up in lane order
//! at the end, so the result is one fixed order of additions on every CPU.
//!
//! Each running sum is a chain of dependent additions, so the loop is bound by the
//! addition's latency, not by its throughput: the two chains (sums and squares) must run
//! side by side in one pass. The autovectoriser does not manage that (in one loop it
//! pairs a sum with its square in one register and shuffles at every step; in two passes
//! each chain waits on its own), so the AVX-512 and AVX2 versions are written with
//! intrinsics: the same additions and multiplications in the same order as the plain
//! loop, hence the same bits (`tests::every_tier_sums_the_same_bits`).

/// How many running sums there are (element i goes to sum i % LANES).
const LANES: usize = 8;

/// Sum and sum of squares of `v` (see the module's notes on their order).
pub fn sum_and_sumsq(v: &[f64]) -> (f64, f64) {
    #[cfg(target_arch = "x86_64")]
    {
        if super::has_avx512() {
            // SAFETY: the CPU has AVX-512F, checked just above.
            return unsafe { sum_and_sumsq_avx512(v) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { sum_and_sumsq_avx2(v) };
        }
    }
    sum_and_sumsq_plain(v)
}

/// The reference order, one element at a time.
fn sum_and_sumsq_plain(v: &[f64]) -> (f64, f64) {
    let (mut s, mut q) = ([0.0f64; LANES], [0.0f64; LANES]);
    let chunks = v.chunks_exact(LANES);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..LANES {
            s[k] += c[k];
            q[k] += c[k] * c[k];
        }
    }
    finish(s, q, rest)
}

/// The running sums added up in lane order, then the elements past the last full chunk.
#[inline(always)]
fn finish(s: [f64; LANES], q: [f64; LANES], rest: &[f64]) -> (f64, f64) {
    let (mut sum, mut sumsq): (f64, f64) = (s.iter().sum(), q.iter().sum());
    for &x in rest {
        sum += x;
        sumsq += x * x;
    }
    (sum, sumsq)
}

/// A field's row sums above (y - 1), at and below (y + 1) each patch, in its order.
#[derive(Clone, Copy)]
pub(super) struct Rows<'a> {
    pub up: &'a [f64],
    pub mid: &'a [f64],
    pub down: &'a [f64],
}

/// moore8's last pass (SPEC 4.5), new = keep c + share (up + mid + down) from the row
/// sums above, at and below each patch ([`super::moore8_combine`]), written over `v`, with
/// the new field's sum and sum of squares taken in the same pass: the same bits as that
/// pass followed by [`sum_and_sumsq`]. Here too the two chains of additions set the pace,
/// and the combination runs in their shadow.
pub(super) fn moore8_combine_with_sums(v: &mut [f64], rows: Rows<'_>, keep: f64, share: f64) -> (f64, f64) {
    let n = v.len();
    let rows = Rows { up: &rows.up[..n], mid: &rows.mid[..n], down: &rows.down[..n] };
    #[cfg(target_arch = "x86_64")]
    {
        if super::has_avx512() {
            // SAFETY: the CPU has AVX-512F, checked just above; the rows hold n values.
            return unsafe { moore8_combine_with_sums_avx512(v, rows, keep, share) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above; the rows hold n values.
            return unsafe { moore8_combine_with_sums_avx2(v, rows, keep, share) };
        }
    }
    moore8_combine_with_sums_plain(v, rows, keep, share)
}

fn moore8_combine_with_sums_plain(v: &mut [f64], rows: Rows<'_>, keep: f64, share: f64) -> (f64, f64) {
    combine_from(v, rows, keep, share, 0);
    sum_and_sumsq_plain(v)
}

/// moore8's last pass one patch at a time, from patch `start` on.
#[inline(always)]
fn combine_from(v: &mut [f64], rows: Rows<'_>, keep: f64, share: f64, start: usize) {
    for (i, c) in v.iter_mut().enumerate().skip(start) {
        *c = super::moore8_combine(keep, share, *c, rows.up[i], rows.mid[i], rows.down[i]);
    }
}

/// Eight f64 lanes in registers: one AVX-512 register, or two AVX2 ones. The methods are
/// inlined into the functions compiled for that feature below, which alone call them.
/// SAFETY (every method): the CPU has the feature; a pointer addresses eight f64.
#[cfg(target_arch = "x86_64")]
trait Lanes: Copy {
    unsafe fn splat(x: f64) -> Self;
    unsafe fn load(p: *const f64) -> Self;
    unsafe fn store(self, p: *mut f64);
    unsafe fn add(self, other: Self) -> Self;
    unsafe fn mul(self, other: Self) -> Self;
}

#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct Avx512(std::arch::x86_64::__m512d);

#[cfg(target_arch = "x86_64")]
impl Lanes for Avx512 {
    #[inline(always)]
    unsafe fn splat(x: f64) -> Self {
        unsafe { Avx512(std::arch::x86_64::_mm512_set1_pd(x)) }
    }
    #[inline(always)]
    unsafe fn load(p: *const f64) -> Self {
        unsafe { Avx512(std::arch::x86_64::_mm512_loadu_pd(p)) }
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f64) {
        unsafe { std::arch::x86_64::_mm512_storeu_pd(p, self.0) }
    }
    #[inline(always)]
    unsafe fn add(self, other: Self) -> Self {
        unsafe { Avx512(std::arch::x86_64::_mm512_add_pd(self.0, other.0)) }
    }
    #[inline(always)]
    unsafe fn mul(self, other: Self) -> Self {
        unsafe { Avx512(std::arch::x86_64::_mm512_mul_pd(self.0, other.0)) }
    }
}

/// Lanes 0-3 and 4-7.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct Avx2([std::arch::x86_64::__m256d; 2]);

#[cfg(target_arch = "x86_64")]
impl Lanes for Avx2 {
    #[inline(always)]
    unsafe fn splat(x: f64) -> Self {
        unsafe { Avx2([std::arch::x86_64::_mm256_set1_pd(x); 2]) }
    }
    #[inline(always)]
    unsafe fn load(p: *const f64) -> Self {
        use std::arch::x86_64::_mm256_loadu_pd;
        unsafe { Avx2([_mm256_loadu_pd(p), _mm256_loadu_pd(p.add(4))]) }
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f64) {
        use std::arch::x86_64::_mm256_storeu_pd;
        unsafe {
            _mm256_storeu_pd(p, self.0[0]);
            _mm256_storeu_pd(p.add(4), self.0[1]);
        }
    }
    #[inline(always)]
    unsafe fn add(self, other: Self) -> Self {
        use std::arch::x86_64::_mm256_add_pd;
        unsafe { Avx2([_mm256_add_pd(self.0[0], other.0[0]), _mm256_add_pd(self.0[1], other.0[1])]) }
    }
    #[inline(always)]
    unsafe fn mul(self, other: Self) -> Self {
        use std::arch::x86_64::_mm256_mul_pd;
        unsafe { Avx2([_mm256_mul_pd(self.0[0], other.0[0]), _mm256_mul_pd(self.0[1], other.0[1])]) }
    }
}

/// The lanes as an array, lane k at index k.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn to_array<L: Lanes>(x: L) -> [f64; LANES] {
    let mut a = [0.0; LANES];
    // SAFETY: `a` holds eight f64; the caller has the feature.
    unsafe { x.store(a.as_mut_ptr()) };
    a
}

/// [`sum_and_sumsq`] with the running sums in registers `L`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn sums_in<L: Lanes>(v: &[f64]) -> (f64, f64) {
    let chunks = v.chunks_exact(LANES);
    let rest = chunks.remainder();
    // SAFETY: the caller has L's feature; each chunk holds eight f64.
    unsafe {
        let (mut s, mut q) = (L::splat(0.0), L::splat(0.0));
        for c in chunks {
            let x = L::load(c.as_ptr());
            s = s.add(x);
            q = q.add(x.mul(x));
        }
        finish(to_array(s), to_array(q), rest)
    }
}

/// [`moore8_combine_with_sums`] with the lanes in registers `L` (rows of v's length).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn combine_in<L: Lanes>(v: &mut [f64], rows: Rows<'_>, keep: f64, share: f64) -> (f64, f64) {
    let full = v.len() / LANES * LANES;
    // SAFETY: the caller has L's feature; i + 8 <= full <= the length of v and the rows.
    let (s, q) = unsafe {
        let (kv, sv) = (L::splat(keep), L::splat(share));
        let (mut s, mut q) = (L::splat(0.0), L::splat(0.0));
        for i in (0..full).step_by(LANES) {
            // keep c + share ((up + mid) + down): moore8_combine's order.
            let (up, mid, down) = (rows.up.as_ptr().add(i), rows.mid.as_ptr().add(i), rows.down.as_ptr().add(i));
            let near = L::load(up).add(L::load(mid)).add(L::load(down));
            let x = kv.mul(L::load(v.as_ptr().add(i))).add(sv.mul(near));
            x.store(v.as_mut_ptr().add(i));
            s = s.add(x);
            q = q.add(x.mul(x));
        }
        (to_array(s), to_array(q))
    };
    combine_from(v, rows, keep, share, full);
    finish(s, q, &v[full..])
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn sum_and_sumsq_avx512(v: &[f64]) -> (f64, f64) {
    unsafe { sums_in::<Avx512>(v) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sum_and_sumsq_avx2(v: &[f64]) -> (f64, f64) {
    unsafe { sums_in::<Avx2>(v) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn moore8_combine_with_sums_avx512(v: &mut [f64], rows: Rows<'_>, keep: f64, share: f64) -> (f64, f64) {
    unsafe { combine_in::<Avx512>(v, rows, keep, share) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn moore8_combine_with_sums_avx2(v: &mut [f64], rows: Rows<'_>, keep: f64, share: f64) -> (f64, f64) {
    unsafe { combine_in::<Avx2>(v, rows, keep, share) }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every tier this CPU has against the plain loop, bit for bit, on lengths with and
    /// without a remainder and on values of very different sizes (where the order of
    /// the additions shows in the last bits).
    /// Values of very different sizes (where the order of additions shows in the last
    /// bits), from a fixed xorshift stream.
    fn values(n: usize, seed: u64) -> Vec<f64> {
        let mut x = seed | 1;
        (0..n)
            .map(|i| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 11) as f64 / (1u64 << 53) as f64 * 10f64.powi((i % 9) as i32 - 4)
            })
            .collect()
    }

    const LENGTHS: [usize; 10] = [0, 1, 7, 8, 9, 15, 16, 1089, 1090, 4096];

    #[test]
    fn every_tier_sums_the_same_bits() {
        for n in LENGTHS {
            let v = values(n, 0x2545_F491_4F6C_DD1D);
            let want = sum_and_sumsq_plain(&v);
            let bits = |(a, b): (f64, f64)| (a.to_bits(), b.to_bits());
            assert_eq!(bits(sum_and_sumsq(&v)), bits(want), "dispatched, n = {n}");
            #[cfg(target_arch = "x86_64")]
            {
                if super::super::has_avx512() {
                    // SAFETY: checked just above.
                    assert_eq!(bits(unsafe { sum_and_sumsq_avx512(&v) }), bits(want), "AVX-512, n = {n}");
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: checked just above.
                    assert_eq!(bits(unsafe { sum_and_sumsq_avx2(&v) }), bits(want), "AVX2, n = {n}");
                }
            }
        }
    }

    /// The fused last pass of moore8 against the pass then the plain sums, bit for bit,
    /// in every tier this CPU has: the field written and both sums.
    #[test]
    fn every_tier_combines_and_sums_the_same_bits() {
        type Combine = unsafe fn(&mut [f64], Rows<'_>, f64, f64) -> (f64, f64);
        #[allow(unused_mut)]
        let mut tiers: Vec<(&str, Combine)> = vec![("dispatched", moore8_combine_with_sums)];
        #[cfg(target_arch = "x86_64")]
        {
            if super::super::has_avx512() {
                tiers.push(("AVX-512", moore8_combine_with_sums_avx512));
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                tiers.push(("AVX2", moore8_combine_with_sums_avx2));
            }
        }
        let (keep, share) = super::super::moore8_weights(0.2);
        for n in LENGTHS {
            let (up, mid, down) = (values(n, 3), values(n, 5), values(n, 7));
            let start = values(n, 11);
            let mut want_v = start.clone();
            for (i, c) in want_v.iter_mut().enumerate() {
                *c = super::super::moore8_combine(keep, share, *c, up[i], mid[i], down[i]);
            }
            let want = sum_and_sumsq_plain(&want_v);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
            for (name, f) in &tiers {
                let mut v = start.clone();
                // SAFETY: a tier is listed only where the CPU has its features.
                let got = unsafe { f(&mut v, Rows { up: &up, mid: &mid, down: &down }, keep, share) };
                assert_eq!(bits(&v), bits(&want_v), "{name}: field, n = {n}");
                assert_eq!(
                    (got.0.to_bits(), got.1.to_bits()),
                    (want.0.to_bits(), want.1.to_bits()),
                    "{name}: sums, n = {n}"
                );
            }
        }
    }
}
