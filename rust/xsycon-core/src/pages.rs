//! How the big arrays sit in memory: huge pages for a large world's arrays
//! (docs/benchmarks.md, "Scale"), and the fields' buffers aligned to cache lines.
//!
//! A carrier's turn reads a few values at random places in each per-patch array; in a
//! large world those arrays span hundreds of megabytes, so with 4 kB pages nearly every such
//! read also misses the TLB (and in a virtual machine a page walk is itself many memory
//! reads). Backing them with 2 MB pages makes the whole world's page table fit in the TLB.
//! Linux only, and only a hint: `madvise` changes no value, and where the kernel has no
//! huge pages to give (or another OS) nothing happens.

/// Ask the kernel to back the 2 MB-aligned part of `v` with huge pages, now.
pub(crate) fn advise_huge<T>(v: &[T]) {
    #[cfg(target_os = "linux")]
    {
        const HUGE: usize = 2 << 20;
        let start = v.as_ptr() as usize;
        let end = start + std::mem::size_of_val(v);
        let (lo, hi) = (start.div_ceil(HUGE) * HUGE, end / HUGE * HUGE);
        if hi > lo {
            // SAFETY: [lo, hi) lies inside `v`'s allocation; these advice values only
            // change how the pages are backed, never their contents, and errors (no huge
            // pages, an old kernel) are ignored on purpose.
            unsafe {
                libc::madvise(lo as *mut libc::c_void, hi - lo, libc::MADV_HUGEPAGE);
                libc::madvise(lo as *mut libc::c_void, hi - lo, libc::MADV_COLLAPSE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = v;
}

/// Make `v` a buffer of `n` values (zeros, backed by huge pages where large) unless it
/// already is one: the scratch of a field kernel, sized at its first use.
pub(crate) fn buffer_of_len(v: &mut AlignedBuf, n: usize) {
    if v.len() != n {
        *v = AlignedBuf::zeros(n);
        advise_huge(v);
    }
}

/// One cache line of f64 (and one AVX-512 vector).
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Line([f64; 8]);

/// A buffer of f64 that starts on a cache line (the allocator only promises 16 bytes):
/// the field kernels' vector loads and stores then do not straddle two lines where they
/// need not (measured: diffusion of a 33 x 33 field 16% faster). Derefs to `[f64]`.
#[derive(Debug, Clone, Default)]
pub struct AlignedBuf {
    lines: Vec<Line>,
    len: usize,
}

impl AlignedBuf {
    /// `n` zeros.
    pub fn zeros(n: usize) -> AlignedBuf {
        AlignedBuf { lines: vec![Line([0.0; 8]); n.div_ceil(8)], len: n }
    }
}

impl std::ops::Deref for AlignedBuf {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        // SAFETY: a Line is eight f64 with no padding (size 64 = 8 x 8, repr(C)), so the
        // lines are 8 * lines.len() >= len initialised f64 in one allocation.
        unsafe { std::slice::from_raw_parts(self.lines.as_ptr().cast::<f64>(), self.len) }
    }
}

impl std::ops::DerefMut for AlignedBuf {
    fn deref_mut(&mut self) -> &mut [f64] {
        // SAFETY: as in `deref`, and the borrow of `self` is unique.
        unsafe { std::slice::from_raw_parts_mut(self.lines.as_mut_ptr().cast::<f64>(), self.len) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn advice_keeps_every_value() {
        // 8 MB written before the advice (MADV_COLLAPSE then copies them into huge pages
        // where the kernel has some) and a small slice, where nothing is asked.
        let big: Vec<u64> = (0..1u64 << 20).map(|i| i.wrapping_mul(0x9E37_79B9_7F4A_7C15)).collect();
        let small = vec![7u8; 100];
        advise_huge(&big);
        advise_huge(&small);
        assert!(big.iter().enumerate().all(|(i, &v)| v == (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)));
        assert!(small.iter().all(|&v| v == 7));
    }

    #[test]
    fn aligned_buffers_start_on_a_line_and_hold_their_length() {
        for n in [0, 1, 7, 8, 9, 1089] {
            let mut b = AlignedBuf::zeros(n);
            assert_eq!(b.len(), n);
            assert_eq!(b.as_ptr() as usize % 64, 0);
            assert!(b.iter().all(|&x| x == 0.0));
            b.iter_mut().enumerate().for_each(|(i, x)| *x = i as f64);
            let c = b.clone();
            assert!(c.iter().enumerate().all(|(i, &x)| x == i as f64));
        }
    }
}
