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

/// Lanes 0-7 in one register for the sums and one for the squares.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn sum_and_sumsq_avx512(v: &[f64]) -> (f64, f64) {
    use std::arch::x86_64::*;
    let chunks = v.chunks_exact(LANES);
    let rest = chunks.remainder();
    let (mut s, mut q) = (_mm512_setzero_pd(), _mm512_setzero_pd());
    for c in chunks {
        // SAFETY: `c` holds LANES = 8 f64; unaligned loads are allowed.
        let x = unsafe { _mm512_loadu_pd(c.as_ptr()) };
        s = _mm512_add_pd(s, x);
        q = _mm512_add_pd(q, _mm512_mul_pd(x, x));
    }
    let (mut sl, mut ql) = ([0.0f64; LANES], [0.0f64; LANES]);
    // SAFETY: each array holds 8 f64.
    unsafe {
        _mm512_storeu_pd(sl.as_mut_ptr(), s);
        _mm512_storeu_pd(ql.as_mut_ptr(), q);
    }
    finish(sl, ql, rest)
}

/// Lanes 0-3 and 4-7 in two registers each for the sums and the squares.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sum_and_sumsq_avx2(v: &[f64]) -> (f64, f64) {
    use std::arch::x86_64::*;
    let chunks = v.chunks_exact(LANES);
    let rest = chunks.remainder();
    let (mut s0, mut s1, mut q0, mut q1) =
        (_mm256_setzero_pd(), _mm256_setzero_pd(), _mm256_setzero_pd(), _mm256_setzero_pd());
    for c in chunks {
        // SAFETY: `c` holds 8 f64: two loads of four.
        let (x0, x1) = unsafe { (_mm256_loadu_pd(c.as_ptr()), _mm256_loadu_pd(c.as_ptr().add(4))) };
        s0 = _mm256_add_pd(s0, x0);
        s1 = _mm256_add_pd(s1, x1);
        q0 = _mm256_add_pd(q0, _mm256_mul_pd(x0, x0));
        q1 = _mm256_add_pd(q1, _mm256_mul_pd(x1, x1));
    }
    let (mut sl, mut ql) = ([0.0f64; LANES], [0.0f64; LANES]);
    // SAFETY: each array holds 8 f64: two stores of four.
    unsafe {
        _mm256_storeu_pd(sl.as_mut_ptr(), s0);
        _mm256_storeu_pd(sl.as_mut_ptr().add(4), s1);
        _mm256_storeu_pd(ql.as_mut_ptr(), q0);
        _mm256_storeu_pd(ql.as_mut_ptr().add(4), q1);
    }
    finish(sl, ql, rest)
}

/// moore8's last pass (SPEC 4.5), new = keep c + share (up + mid + down) from the row
/// sums above, at and below each patch ([`super::moore8_combine`]), written over `v`, with
/// the new field's sum and sum of squares taken in the same pass: the same bits as that
/// pass followed by [`sum_and_sumsq`]. Here too the two chains of additions set the pace,
/// and the combination runs in their shadow.
pub(super) fn moore8_combine_with_sums(
    v: &mut [f64],
    up: &[f64],
    mid: &[f64],
    down: &[f64],
    keep: f64,
    share: f64,
) -> (f64, f64) {
    let n = v.len();
    let (up, mid, down) = (&up[..n], &mid[..n], &down[..n]);
    #[cfg(target_arch = "x86_64")]
    {
        if super::has_avx512() {
            // SAFETY: the CPU has AVX-512F, checked just above; the rows hold n values.
            return unsafe { moore8_combine_with_sums_avx512(v, up, mid, down, keep, share) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above; the rows hold n values.
            return unsafe { moore8_combine_with_sums_avx2(v, up, mid, down, keep, share) };
        }
    }
    moore8_combine_with_sums_plain(v, up, mid, down, keep, share)
}

fn moore8_combine_with_sums_plain(
    v: &mut [f64],
    up: &[f64],
    mid: &[f64],
    down: &[f64],
    keep: f64,
    share: f64,
) -> (f64, f64) {
    for (i, c) in v.iter_mut().enumerate() {
        *c = super::moore8_combine(keep, share, *c, up[i], mid[i], down[i]);
    }
    sum_and_sumsq_plain(v)
}

/// The elements past the last full chunk of eight: combined one at a time, then summed
/// in order after the lanes (as in [`finish`]).
#[inline(always)]
fn combine_rest(v: &mut [f64], up: &[f64], mid: &[f64], down: &[f64], keep: f64, share: f64, full: usize) {
    for i in full..v.len() {
        v[i] = super::moore8_combine(keep, share, v[i], up[i], mid[i], down[i]);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn moore8_combine_with_sums_avx512(
    v: &mut [f64],
    up: &[f64],
    mid: &[f64],
    down: &[f64],
    keep: f64,
    share: f64,
) -> (f64, f64) {
    use std::arch::x86_64::*;
    let full = v.len() / LANES * LANES;
    let (kv, sv) = (_mm512_set1_pd(keep), _mm512_set1_pd(share));
    let (mut s, mut q) = (_mm512_setzero_pd(), _mm512_setzero_pd());
    for i in (0..full).step_by(LANES) {
        // SAFETY: i + 8 <= full <= the length of v and of each row.
        unsafe {
            let rows = _mm512_add_pd(
                _mm512_add_pd(_mm512_loadu_pd(up.as_ptr().add(i)), _mm512_loadu_pd(mid.as_ptr().add(i))),
                _mm512_loadu_pd(down.as_ptr().add(i)),
            );
            let x = _mm512_add_pd(_mm512_mul_pd(kv, _mm512_loadu_pd(v.as_ptr().add(i))), _mm512_mul_pd(sv, rows));
            _mm512_storeu_pd(v.as_mut_ptr().add(i), x);
            s = _mm512_add_pd(s, x);
            q = _mm512_add_pd(q, _mm512_mul_pd(x, x));
        }
    }
    combine_rest(v, up, mid, down, keep, share, full);
    let (mut sl, mut ql) = ([0.0f64; LANES], [0.0f64; LANES]);
    // SAFETY: each array holds 8 f64.
    unsafe {
        _mm512_storeu_pd(sl.as_mut_ptr(), s);
        _mm512_storeu_pd(ql.as_mut_ptr(), q);
    }
    finish(sl, ql, &v[full..])
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn moore8_combine_with_sums_avx2(
    v: &mut [f64],
    up: &[f64],
    mid: &[f64],
    down: &[f64],
    keep: f64,
    share: f64,
) -> (f64, f64) {
    use std::arch::x86_64::*;
    let full = v.len() / LANES * LANES;
    let (kv, sv) = (_mm256_set1_pd(keep), _mm256_set1_pd(share));
    let zero = _mm256_setzero_pd();
    let (mut s, mut q) = ([zero; 2], [zero; 2]);
    for i in (0..full).step_by(LANES) {
        for h in 0..2 {
            let j = i + 4 * h;
            // SAFETY: j + 4 <= full <= the length of v and of each row.
            unsafe {
                let rows = _mm256_add_pd(
                    _mm256_add_pd(_mm256_loadu_pd(up.as_ptr().add(j)), _mm256_loadu_pd(mid.as_ptr().add(j))),
                    _mm256_loadu_pd(down.as_ptr().add(j)),
                );
                let x = _mm256_add_pd(_mm256_mul_pd(kv, _mm256_loadu_pd(v.as_ptr().add(j))), _mm256_mul_pd(sv, rows));
                _mm256_storeu_pd(v.as_mut_ptr().add(j), x);
                s[h] = _mm256_add_pd(s[h], x);
                q[h] = _mm256_add_pd(q[h], _mm256_mul_pd(x, x));
            }
        }
    }
    combine_rest(v, up, mid, down, keep, share, full);
    let (mut sl, mut ql) = ([0.0f64; LANES], [0.0f64; LANES]);
    // SAFETY: each array holds 8 f64: two stores of four.
    unsafe {
        for h in 0..2 {
            _mm256_storeu_pd(sl.as_mut_ptr().add(4 * h), s[h]);
            _mm256_storeu_pd(ql.as_mut_ptr().add(4 * h), q[h]);
        }
    }
    finish(sl, ql, &v[full..])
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
        type Combine = unsafe fn(&mut [f64], &[f64], &[f64], &[f64], f64, f64) -> (f64, f64);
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
                let got = unsafe { f(&mut v, &up, &mid, &down, keep, share) };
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
