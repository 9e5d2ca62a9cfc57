//! Command-line arguments: plain checked values, no heavy objects (those are built in `cmd`).

use std::path::PathBuf;

use clap::{Parser, Subcommand};

/// Shape elasto-plastic objects with a two-finger gripper: 3D occupancy, learned dynamics, MPC.
#[derive(Debug, Parser)]
#[command(name = "clayform", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// EMD, CD and DCD between two point sets (.npy float [N,3] or .ply); prints one JSON line.
    Metrics(MetricsArgs),
    /// Farthest point sampling of a point set to k points (written as float32 [k,3] .npy).
    Fps(FpsArgs),
    /// Simulate grips on a scene with the elasto-plastic MPM simulator.
    Sim(SimArgs),
    /// Benchmarks of the pipeline's stages.
    #[command(subcommand)]
    Bench(BenchCommand),
}

/// `clayform sim`.
#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// Scene: a TOML file, or the name of a built-in scene (tabletop, robocraft).
    #[arg(long, default_value = "tabletop")]
    pub scene: String,
    /// A grip X,Y,Z,RZ,L (metres, radians); repeat for a sequence. Default: the scene's
    /// standard grip (a squeeze across the middle of the object).
    #[arg(long = "grip", value_name = "X,Y,Z,RZ,L", allow_hyphen_values = true)]
    pub grips: Vec<String>,
    /// Frames of rest after the grips.
    #[arg(long, default_value_t = 0)]
    pub rest: usize,
    /// Write a particle snapshot every K frames (DIR/frames/NNNNNN/particles.npy).
    #[arg(long)]
    pub every: Option<usize>,
    /// Output directory.
    #[arg(long, default_value = "out/sim")]
    pub out: std::path::PathBuf,
}

/// `clayform bench ...`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Simulator throughput on the scene's standard grip; prints one JSON line.
    Sim(BenchSimArgs),
}

/// `clayform bench sim`.
#[derive(Debug, clap::Args)]
pub struct BenchSimArgs {
    /// Scene: a TOML file or a built-in name.
    #[arg(long, default_value = "robocraft")]
    pub scene: String,
    /// Frames to simulate (the standard grip is closing + opening frames; more frames rest).
    #[arg(long, default_value_t = 40)]
    pub frames: usize,
}

/// `clayform metrics A B`.
#[derive(Debug, clap::Args)]
pub struct MetricsArgs {
    /// First point set (.npy or .ply).
    pub a: PathBuf,
    /// Second point set (.npy or .ply).
    pub b: PathBuf,
    /// DCD temperature α (1/m²). The paper's evaluation value at its simulation scale.
    #[arg(long, default_value_t = 500.0)]
    pub alpha: f64,
    /// DCD density exponent λ.
    #[arg(long, default_value_t = 0.5)]
    pub lambda: f64,
}

/// `clayform fps INPUT --k K --out OUT.npy`.
#[derive(Debug, clap::Args)]
pub struct FpsArgs {
    /// Input point set (.npy or .ply).
    pub input: PathBuf,
    /// Number of points to keep.
    #[arg(long, default_value_t = 300)]
    pub k: usize,
    /// Index of the first sample (fixed for determinism).
    #[arg(long, default_value_t = 0)]
    pub start: usize,
    /// Output .npy (float32 [k,3]).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the chosen indices (int64 [k]) here.
    #[arg(long)]
    pub indices: Option<PathBuf>,
}
