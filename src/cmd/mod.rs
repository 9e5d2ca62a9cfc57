//! One `run` per subcommand.

mod bench;
mod data;
mod dynamics;
mod fps;
mod goal;
mod metrics;
mod occgt;
mod occnet;
mod predictor;
mod ranking;
mod rig;
mod shape;
mod sim;

use burn::tensor::Device;

use crate::args::{Command, DeviceChoice};

/// The device of `--device`: refuses a CUDA device in a build without CUDA.
pub fn device(choice: DeviceChoice) -> anyhow::Result<Device> {
    match choice {
        DeviceChoice::Cpu => Ok(Device::flex()),
        #[cfg(feature = "cuda")]
        DeviceChoice::Cuda(n) => Ok(Device::cuda(n)),
        #[cfg(not(feature = "cuda"))]
        DeviceChoice::Cuda(n) => anyhow::bail!(
            "--device cuda:{n}: this clayform was built without CUDA \
             (rebuild with `cargo build --release --features cuda`)"
        ),
    }
}

/// Dispatches a parsed command; the networks run on `device`.
pub fn run(command: Command, device: DeviceChoice) -> anyhow::Result<()> {
    match command {
        Command::Metrics(a) => metrics::run(a),
        Command::Fps(a) => fps::run(a),
        Command::Sim(a) => sim::run(a),
        Command::Generate(a) => data::generate(a),
        Command::Verify(a) => data::verify(a),
        Command::View(a) => data::view(a),
        Command::Occgt(a) => occgt::run(a),
        Command::Eval(crate::args::EvalCommand::Occgt(a)) => occgt::eval(a),
        Command::Eval(crate::args::EvalCommand::State(a)) => occgt::state(a, device),
        Command::Eval(crate::args::EvalCommand::Dynamics(a)) => dynamics::eval(a, device),
        Command::Eval(crate::args::EvalCommand::Ranking(a)) => ranking::run(a, device),
        Command::Train(crate::args::TrainCommand::Dynamics(a)) => dynamics::train(a, device),
        Command::Train(crate::args::TrainCommand::Occnet(a)) => occnet::train(a, device),
        Command::Eval(crate::args::EvalCommand::Occnet(a)) => occnet::eval(a, device),
        Command::Predict(a) => occnet::predict(a, device),
        Command::Goal(a) => goal::run(a),
        Command::Shape(a) => shape::run(a, device),
        Command::Rig(a) => rig::run(a),
        Command::Bench(crate::args::BenchCommand::Sim(a)) => bench::sim(a),
        Command::Bench(crate::args::BenchCommand::Shape(a)) => bench::shape(a, device),
    }
}
