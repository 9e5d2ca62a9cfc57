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

fn main() -> ExitCode {
    // Before any thread starts (see its docs for what it buys).
    clayform_nn::alloc::keep_freed_memory();
    let cli = args::Cli::parse();
    match cmd::run(cli.command, cli.device) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            // `{:#}` prints the context chain on one line: "reading a.npy: shape [3, 2], …".
            eprintln!("clayform: {err:#}");
            ExitCode::FAILURE
        }
    }
}
