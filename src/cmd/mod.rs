//! One `run` per subcommand.

mod fps;
mod metrics;

use crate::args::Command;

/// Dispatches a parsed command.
pub fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Metrics(a) => metrics::run(a),
        Command::Fps(a) => fps::run(a),
    }
}
