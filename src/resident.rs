//! Memory made resident when it is allocated, not on the first frame set that writes it.
//!
//! Every buffer of the real-time loop is sized at start-up, but the kernel maps a fresh
//! allocation's pages only when they are first written (and a zeroed allocation's first read
//! maps the shared zero page, which the first write then copies). The first frame set with a
//! subject in view writes masks, edge maps and distance fields no empty frame touched: on this
//! project's 2-core VM about 3000 page faults, and that set's segmentation took 4–7 ms instead
//! of 1.7 (BENCHMARKS.md, session 18). [`ResidentAllocator`] writes one byte of every page of each
//! large allocation as it is made, so start-up pays for the mapping and the loop does not.
//! The binary installs it as its global allocator; the library's users may do the same.

use std::alloc::{GlobalAlloc, Layout, System};

/// Allocations of at least this many bytes have their pages mapped when they are made:
/// smaller ones share pages the allocator has already handed out.
pub const RESIDENT_FROM_BYTES: usize = 16 * 1024;

/// Bytes between the writes that map an allocation's pages: the smallest page size of the
/// platforms the tracker runs on (larger pages are simply written more than once).
const PAGE_BYTES: usize = 4096;

/// The system allocator, with every allocation of [`RESIDENT_FROM_BYTES`] or more written
/// once per page as it is made (a zeroed allocation with zeros, so its contents stay zero).
#[derive(Debug, Default, Clone, Copy)]
pub struct ResidentAllocator;

/// Writes a zero into each page of the `len` bytes at `ptr` from byte `from` on.
///
/// # Safety
/// `ptr` must be valid for writes of `len` bytes, and the bytes from `from` on must hold no
/// value anyone reads before writing (fresh memory, or zeros that stay zeros).
unsafe fn map_pages(ptr: *mut u8, from: usize, len: usize) {
    let mut offset = from;
    while offset < len {
        // SAFETY: offset < len, and the caller guarantees the writes are allowed and harmless.
        // Volatile, so the compiler cannot drop a store it sees as dead or as writing a zero
        // the allocation already holds.
        unsafe { ptr.add(offset).write_volatile(0) };
        offset += PAGE_BYTES;
    }
}

// SAFETY: every call forwards to `System` with the caller's arguments unchanged, so the
// pointers returned obey GlobalAlloc's contract exactly as System's do; the only addition is
// writing zeros inside memory just allocated (or, after a realloc, beyond the old size), whose
// contents are either undefined (alloc, the tail of realloc) or zero (alloc_zeroed).
unsafe impl GlobalAlloc for ResidentAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded with the caller's valid layout.
        let ptr = unsafe { System.alloc(layout) };
        if !ptr.is_null() && layout.size() >= RESIDENT_FROM_BYTES {
            // SAFETY: `ptr` holds `layout.size()` fresh bytes no one has read.
            unsafe { map_pages(ptr, 0, layout.size()) };
        }
        ptr
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded with the caller's valid layout.
        let ptr = unsafe { System.alloc_zeroed(layout) };
        if !ptr.is_null() && layout.size() >= RESIDENT_FROM_BYTES {
            // SAFETY: `ptr` holds `layout.size()` zero bytes; writing zeros keeps them.
            unsafe { map_pages(ptr, 0, layout.size()) };
        }
        ptr
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: `ptr` came from this allocator (so from System) with `layout`.
        let grown = unsafe { System.realloc(ptr, layout, new_size) };
        if !grown.is_null() && new_size >= RESIDENT_FROM_BYTES && new_size > layout.size() {
            // SAFETY: the bytes past the old size are fresh (undefined until written).
            unsafe { map_pages(grown, layout.size(), new_size) };
        }
        grown
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from this allocator (so from System) with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Minor page faults of the calling thread so far.
    // The count is a C long: 32 bits on 32-bit targets, where the cast is not a no-op.
    #[allow(clippy::unnecessary_cast)]
    fn faults() -> i64 {
        use nix::sys::resource::{getrusage, UsageWho};
        getrusage(UsageWho::RUSAGE_THREAD)
            .map(|u| u.minor_page_faults() as i64)
            .expect("getrusage")
    }

    /// Page faults while every page of a fresh zeroed allocation from `alloc` is written.
    fn faults_writing(alloc: &dyn GlobalAlloc, layout: Layout) -> i64 {
        // SAFETY: a non-zero size and a valid alignment; every write is inside the allocation;
        // freed with the same layout.
        unsafe {
            let p = alloc.alloc_zeroed(layout);
            assert!(!p.is_null());
            let before = faults();
            for offset in (0..layout.size()).step_by(PAGE_BYTES) {
                p.add(offset).write_volatile(1);
            }
            let after = faults();
            alloc.dealloc(p, layout);
            after - before
        }
    }

    /// The system allocator's large allocation faults on each page's first write; this one's
    /// has been mapped already. (64 MiB: above glibc's largest mmap threshold, so each is a
    /// fresh mapping, never reused heap memory; a small alignment, as a larger one makes the
    /// system allocator zero the memory itself.)
    #[test]
    fn a_large_allocation_is_mapped_before_the_loop_writes_it() {
        let layout = Layout::from_size_align(64 << 20, 16).unwrap();
        let pages = (layout.size() / PAGE_BYTES) as i64;
        let system = faults_writing(&System, layout);
        let resident = faults_writing(&ResidentAllocator, layout);
        assert!(
            system >= pages / 2,
            "the system allocator's pages: {system} faults for {pages}"
        );
        assert!(
            resident <= pages / 100,
            "{resident} faults for {pages} pages already mapped"
        );
    }

    /// Large and small allocations, zeroed or not, grown and shrunk, come back usable, and a
    /// zeroed one reads zeros throughout (the mapping writes cannot show).
    #[test]
    fn allocations_stay_what_the_system_allocator_gives() {
        let a = ResidentAllocator;
        for size in [8, RESIDENT_FROM_BYTES - 1, RESIDENT_FROM_BYTES, 1 << 20] {
            let layout = Layout::from_size_align(size, 16).unwrap();
            // SAFETY: a non-zero size and a valid alignment; freed with the same layout.
            unsafe {
                let z = a.alloc_zeroed(layout);
                assert!(!z.is_null());
                assert!(std::slice::from_raw_parts(z, size).iter().all(|&b| b == 0));
                a.dealloc(z, layout);
                let p = a.alloc(layout);
                assert!(!p.is_null());
                p.write_bytes(7, size);
                let q = a.realloc(p, layout, size * 3);
                assert!(!q.is_null());
                assert!(std::slice::from_raw_parts(q, size).iter().all(|&b| b == 7));
                let r = a.realloc(
                    q,
                    Layout::from_size_align(size * 3, 16).unwrap(),
                    size / 2 + 1,
                );
                assert!(std::slice::from_raw_parts(r, size / 2 + 1)
                    .iter()
                    .all(|&b| b == 7));
                a.dealloc(r, Layout::from_size_align(size / 2 + 1, 16).unwrap());
            }
        }
    }
}
