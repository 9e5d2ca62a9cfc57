//! `clayform`: the command-line program. A thin shell over the library crates: parse arguments
//! (`args`), dispatch to one `run` per subcommand (`cmd`), print errors once as a chain behind a
//! `clayform:` prefix, and exit non-zero on failure.

mod args;
mod cmd;
mod preview;
mod progress;
mod scenes;

use std::process::ExitCode;

use clap::Parser;

/// Keeps the memory the networks free for their next step. glibc maps every allocation over
/// its dynamic threshold (128 KiB at first) fresh from the kernel and unmaps it on free, and a
/// sparse convolution's gathered columns (13 000 voxels × 27 × 16 channels: 22 MB) are
/// allocated and freed several times a training step: a page fault for every 4 KiB of each.
/// Measured on one-epoch `ours` runs: 2.0–2.3 million page faults → 0.52 million, system time
/// 11–13 s → 7–12 s; the epoch's wall time (29–32 s) did not change beyond this machine's noise.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn keep_freed_memory() {
    // SAFETY: `mallopt` only sets the allocator's parameters; it runs before any other
    // thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
        libc::mallopt(libc::M_TOP_PAD, 64 << 20);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn keep_freed_memory() {}

fn main() -> ExitCode {
    keep_freed_memory();
    let cli = args::Cli::parse();
    match cmd::run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            // `{:#}` prints the context chain on one line: "reading a.npy: shape [3, 2], …".
            eprintln!("clayform: {err:#}");
            ExitCode::FAILURE
        }
    }
}
