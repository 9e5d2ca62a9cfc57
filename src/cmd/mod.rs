//! One `run` per subcommand.

mod bench;
mod data;
mod dynamics;
mod fps;
mod goal;
mod metrics;
mod occgt;
mod occnet;
mod rig;
mod shape;
mod sim;
mod training;

use crate::args::Command;

/// Dispatches a parsed command.
pub fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Metrics(a) => metrics::run(a),
        Command::Fps(a) => fps::run(a),
        Command::Sim(a) => sim::run(a),
        Command::Generate(a) => data::generate(a),
        Command::Verify(a) => data::verify(a),
        Command::View(a) => data::view(a),
        Command::Occgt(a) => occgt::run(a),
        Command::Eval(crate::args::EvalCommand::Occgt(a)) => occgt::eval(a),
        Command::Eval(crate::args::EvalCommand::State(a)) => occgt::state(a),
        Command::Eval(crate::args::EvalCommand::Dynamics(a)) => dynamics::eval(a),
        Command::Train(crate::args::TrainCommand::Dynamics(a)) => dynamics::train(a),
        Command::Train(crate::args::TrainCommand::Occnet(a)) => occnet::train(a),
        Command::Eval(crate::args::EvalCommand::Occnet(a)) => occnet::eval(a),
        Command::Predict(a) => occnet::predict(a),
        Command::Goal(a) => goal::run(a),
        Command::Shape(a) => shape::run(a),
        Command::Rig(a) => rig::run(a),
        Command::Bench(crate::args::BenchCommand::Sim(a)) => bench::sim(a),
    }
}
