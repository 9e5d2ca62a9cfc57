//! The allocator setting the networks run under: the program sets it first thing, and the
//! benchmarks do too, so that they time what a user runs.

/// Keeps the memory the networks free for their next step. glibc maps every allocation over
/// its dynamic threshold (128 KiB at first) fresh from the kernel and unmaps it on free, and a
/// sparse convolution's gathered columns (13 000 voxels × 27 × 16 channels: 22 MB) are
/// allocated and freed several times a training step, a propagation network's edge tensors
/// (4 800 edges × 64: 1.2 MB) several times a rollout step: a page fault for every 4 KiB of
/// each. Measured on one-epoch `ours` runs: 2.0–2.3 million page faults → 0.52 million, system
/// time 11–13 s → 7–12 s, the epoch's wall time (29–32 s) unchanged beyond this machine's
/// noise; on one `[4800, 6] × [6, 64]` product, 2.1 ms → 0.35 ms (docs/BENCHMARKS.md).
///
/// Call it before any other thread starts. A no-op off glibc.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
pub fn keep_freed_memory() {
    // SAFETY: `mallopt` only sets the allocator's parameters; the caller runs it before any
    // other thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
        libc::mallopt(libc::M_TOP_PAD, 64 << 20);
    }
}

/// Keeps the memory the networks free for their next step (a no-op off glibc).
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
pub fn keep_freed_memory() {}
