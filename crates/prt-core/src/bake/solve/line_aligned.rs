//! The solve's vectors: zeroed, starting on a 64-byte cache line, and on huge pages where large.
//!
//! A bounce product reads one row of `x` per bounce entry, at random (`bounce/hits.rs`). A row of 16
//! f32 spans one cache line when the vector starts on one (a heap allocation's start is only
//! 16-byte aligned). The other cost of a random read is its page: on 4 KiB pages the f32 Krylov
//! vector of the 1.66M-vertex bake (2.28M rows x 16, 146 MB) spans 36k pages, far beyond the
//! ~1.5k entries of a core's second-level TLB, so nearly every read also walks the page table;
//! on 2 MiB pages it spans 70. Linux backs memory with transparent huge pages only where asked
//! when `/sys/kernel/mm/transparent_hugepage/enabled` is `madvise` (Debian's default), so a
//! vector of at least [`HUGE_MIN`] bytes is an anonymous mapping advised `MADV_HUGEPAGE`
//! (through memmap2's safe API). Where the kernel has no huge pages the advice fails and the
//! mapping stays on normal pages; a mapping that fails falls back to the heap. The contents
//! and results are the same in every case (zeroed memory, the same arithmetic).

/// Vectors of at least this many bytes are mapped on huge pages (two of 2 MiB: a smaller
/// vector gains little and would round up to a whole huge page).
pub(crate) const HUGE_MIN: usize = 4 << 20;

/// A zeroed vector of `len` elements whose data starts on a cache line (see the module docs).
pub(crate) struct LineAligned<T> {
    store: Store<T>,
    len: usize,
}

enum Store<T> {
    Heap {
        buf: Vec<T>,
        start: usize,
    },
    #[cfg_attr(not(target_os = "linux"), allow(dead_code))]
    Mapped(memmap2::MmapMut),
}

impl<T: bytemuck::Pod> LineAligned<T> {
    pub fn zeroed(len: usize) -> Self {
        let size = std::mem::size_of::<T>();
        let store = mapped(len * size).unwrap_or_else(|| {
            let buf = vec![T::zeroed(); len + 64 / size];
            let start = (64 - buf.as_ptr() as usize % 64) % 64 / size;
            Store::Heap { buf, start }
        });
        LineAligned { store, len }
    }

    /// True if the vector is a mapping advised for huge pages (whether the kernel granted them
    /// is its own choice).
    #[cfg(test)]
    pub fn is_mapped(&self) -> bool {
        matches!(self.store, Store::Mapped(_))
    }
}

/// A zeroed anonymous mapping of `bytes` advised `MADV_HUGEPAGE`, for `bytes >= HUGE_MIN`
/// on Linux; `None` otherwise or if the mapping fails. A page-aligned start is line-aligned.
fn mapped<T>(bytes: usize) -> Option<Store<T>> {
    #[cfg(target_os = "linux")]
    if bytes >= HUGE_MIN {
        let m = memmap2::MmapMut::map_anon(bytes).ok()?;
        // Refused where the kernel has no transparent huge pages: normal pages, same contents.
        let _ = m.advise(memmap2::Advice::HugePage);
        return Some(Store::Mapped(m));
    }
    let _ = bytes;
    None
}

impl<T: bytemuck::Pod> std::ops::Deref for LineAligned<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        match &self.store {
            Store::Heap { buf, start } => &buf[*start..*start + self.len],
            Store::Mapped(m) => &bytemuck::cast_slice(&m[..])[..self.len],
        }
    }
}

impl<T: bytemuck::Pod> std::ops::DerefMut for LineAligned<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        match &mut self.store {
            Store::Heap { buf, start } => &mut buf[*start..*start + self.len],
            Store::Mapped(m) => &mut bytemuck::cast_slice_mut(&mut m[..])[..self.len],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_on_a_cache_line_zeroed_on_the_heap_and_mapped() {
        // Heap sizes and mapped sizes (HUGE_MIN bytes and more, not a multiple of a page).
        let big = HUGE_MIN / 4 + 1001;
        for len in [0, 1, 15, 16, 1000, big] {
            let mut v = LineAligned::<f32>::zeroed(len);
            assert_eq!(v.as_ptr() as usize % 64, 0);
            assert_eq!(v.len(), len);
            assert!(v.iter().all(|&x| x == 0.0));
            // Every element is writable and reads back (the mapping's last, partial page too).
            for (i, x) in v.iter_mut().enumerate() {
                *x = i as f32;
            }
            assert!(v.iter().enumerate().all(|(i, &x)| x == i as f32));
            let w = LineAligned::<f64>::zeroed(len);
            assert_eq!(w.as_ptr() as usize % 64, 0);
            assert_eq!(w.len(), len);
            assert_eq!(
                v.is_mapped(),
                cfg!(target_os = "linux") && len * 4 >= HUGE_MIN
            );
        }
    }
}
