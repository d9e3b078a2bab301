//! How the tap's heap hands memory back to the system.
//!
//! The tap builds a batch of columns per entity for `file_batch_s` (5 s), encodes it into
//! chunks and frees it: buffers of hundreds of kilobytes to megabytes, allocated and freed
//! over and over. glibc's malloc serves a request above its mmap threshold with its own
//! mapping, unmapped when freed, but it raises that threshold to the size of every such block
//! that is freed (up to 32 MiB), so the next batches' buffers come from the heap's arenas,
//! whose freed pages stay resident. A 600 s soak of the default pipeline showed it: the tap's
//! live heap was flat under heaptrack (about 40 MB), while its resident memory grew 15.7 %
//! (anonymous 80 to 94 MiB), and `malloc_trim` after each batch did not help.
//!
//! [`return_freed_memory`] fixes the threshold at [`MMAP_THRESHOLD_BYTES`], which also turns
//! the raising off: every large buffer is a mapping of its own and goes back to the system
//! when freed. (Set from outside with `GLIBC_TUNABLES=glibc.malloc.mmap_threshold=131072`,
//! the same 300 s soak kept the tap's resident memory flat: -0.2 %.) Other C libraries have
//! no such threshold to set; nothing is done there.

/// Requests at least this large get a mapping of their own, bytes (glibc's initial default,
/// 128 KiB, kept fixed).
pub const MMAP_THRESHOLD_BYTES: usize = 128 * 1024;

/// Fixes glibc's mmap threshold (module doc); returns whether it was set. Call it first, in
/// `main`, before the tap allocates its buffers.
pub fn return_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt changes a malloc parameter; it has no memory effects for callers.
        unsafe { libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES as libc::c_int) == 1 }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    #[test]
    fn glibc_accepts_the_threshold() {
        assert!(super::return_freed_memory());
    }
}
