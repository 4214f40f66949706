//! A copy of the hash table in memory the kernel may back with 2 MiB pages
//! (`madvise(MADV_HUGEPAGE)` on Linux, where transparent huge pages are commonly in
//! `madvise` mode). Lookups are random over the whole table (32 MiB at the reference
//! shapes); with 4 KiB pages nearly every fine-level corner also misses the TLB.
//! Elsewhere, or when the kernel ignores the advice, it is a plain copy: results never depend
//! on it. Besides `simd`, the only module allowed `unsafe` (one system call).
#![allow(unsafe_code)]

use std::fmt;

/// Bytes in a huge page on x86-64 Linux.
const HUGE_PAGE: usize = 2 << 20;

/// An immutable copy of a slice whose first element is huge-page aligned when the slice
/// spans at least one huge page.
pub(crate) struct HugeTable<T: Copy + Default> {
    buf: Vec<T>,
    start: usize,
}

impl<T: Copy + Default> HugeTable<T> {
    pub(crate) fn new(src: &[T]) -> HugeTable<T> {
        let size = std::mem::size_of::<T>().max(1);
        if src.len() * size < HUGE_PAGE {
            return HugeTable {
                buf: src.to_vec(),
                start: 0,
            };
        }
        let pad = HUGE_PAGE / size;
        let mut buf: Vec<T> = Vec::with_capacity(src.len() + pad);
        let addr = buf.as_ptr() as usize;
        // `addr` is aligned to `T`, so the distance to the next huge page is whole elements.
        let start = (addr.next_multiple_of(HUGE_PAGE) - addr) / size;
        advise_huge(
            addr + start * size,
            (src.len() * size) / HUGE_PAGE * HUGE_PAGE,
        );
        // Nothing is touched before the advice, so the faults below can take huge pages.
        buf.resize(start, T::default());
        buf.extend_from_slice(src);
        HugeTable { buf, start }
    }

    pub(crate) fn as_slice(&self) -> &[T] {
        &self.buf[self.start..]
    }
}

#[cfg(target_os = "linux")]
fn advise_huge(addr: usize, len: usize) {
    if len == 0 {
        return;
    }
    // SAFETY: `[addr, addr + len)` lies inside the live, unshared allocation of the caller's
    // `Vec` (start offset + table length <= capacity), `addr` is page aligned; MADV_HUGEPAGE
    // only changes how future faults are served, never the contents. Failure is harmless.
    unsafe {
        libc::madvise(addr as *mut libc::c_void, len, libc::MADV_HUGEPAGE);
    }
}

#[cfg(not(target_os = "linux"))]
fn advise_huge(_addr: usize, _len: usize) {}

impl<T: Copy + Default> Clone for HugeTable<T> {
    fn clone(&self) -> Self {
        HugeTable::new(self.as_slice())
    }
}

impl<T: Copy + Default> fmt::Debug for HugeTable<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "HugeTable({} values)", self.as_slice().len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copies_exactly_and_aligns_large_tables() {
        let small: Vec<u16> = (0..1000).collect();
        assert_eq!(HugeTable::new(&small).as_slice(), &small[..]);
        let large: Vec<u16> = (0..(3 << 20)).map(|i| (i * 7) as u16).collect();
        let t = HugeTable::new(&large);
        assert_eq!(t.as_slice(), &large[..]);
        assert_eq!(t.as_slice().as_ptr() as usize % HUGE_PAGE, 0);
        assert_eq!(t.clone().as_slice(), &large[..]);
    }
}
