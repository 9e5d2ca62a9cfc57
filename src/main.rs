//! `clayform`: the command-line program. A thin shell over the library crates: parse arguments
//! (`args`), dispatch to one `run` per subcommand (`cmd`), print errors once as a chain behind a
//! `clayform:` prefix, and exit non-zero on failure.

mod args;
mod cmd;
mod figures;
mod preview;
mod progress;
mod record;
mod scenes;

use std::process::ExitCode;

use clap::Parser;
use clap::error::ErrorKind;

fn main() -> ExitCode {
    // Before any thread starts (see its docs for what it buys).
    clayform_nn::alloc::keep_freed_memory();
    let cli = match args::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return usage_error(e),
    };
    match cmd::run(cli.command, cli.device) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            // `{:#}` prints the context chain on one line: "reading a.npy: shape [3, 2], …".
            eprintln!("clayform: {err:#}");
            ExitCode::FAILURE
        }
    }
}

/// Help and version as clap prints them; a usage error as one line behind `clayform:` (what
/// was wrong, and the values that would do), exit status 2.
fn usage_error(e: clap::Error) -> ExitCode {
    match e.kind() {
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            let _ = e.print();
            return ExitCode::from(2);
        }
        _ => {}
    }
    let text = e.render().to_string();
    let parts: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| {
            !l.is_empty() && !l.starts_with("Usage:") && !l.starts_with("For more information")
        })
        .collect();
    let line = parts.join(" ");
    eprintln!(
        "clayform: {}",
        line.strip_prefix("error: ").unwrap_or(&line)
    );
    ExitCode::from(2)
}
