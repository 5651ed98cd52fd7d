//! Huge pages for a large world's arrays (docs/benchmarks.md, "Scale").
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
pub(crate) fn buffer_of_len(v: &mut Vec<f64>, n: usize) {
    if v.len() != n {
        *v = vec![0.0; n];
        advise_huge(v);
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
}
