//! Command-line arguments: plain checked values, no heavy objects (those are built in `cmd`).

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use clayform_dynamics::Variant;
use clayform_geom::StateMethod;
use clayform_loop::goal::parse_ratio;
use clayform_loop::{Init, PlanLoss, Planner};

/// Shape elasto-plastic objects with a two-finger gripper: 3D occupancy, learned dynamics, MPC.
#[derive(Debug, Parser)]
#[command(name = "clayform", version, about, long_about = None)]
pub struct Cli {
    /// Where the networks run: cpu (burn's flex backend), or cuda / cuda:N (the N-th NVIDIA
    /// GPU) in a build with `--features cuda`.
    #[arg(
        long,
        global = true,
        default_value = "cpu",
        value_name = "cpu|cuda[:N]"
    )]
    pub device: DeviceChoice,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The device of `--device`, as written (checked against the build in `cmd::device`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DeviceChoice {
    /// burn's flex backend on the CPU's threads.
    Cpu,
    /// The given CUDA device.
    Cuda(usize),
}

impl std::str::FromStr for DeviceChoice {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "cpu" => Ok(DeviceChoice::Cpu),
            "cuda" => Ok(DeviceChoice::Cuda(0)),
            _ => s
                .strip_prefix("cuda:")
                .and_then(|n| n.parse().ok())
                .map(DeviceChoice::Cuda)
                .ok_or_else(|| format!("`{s}`: expected cpu, cuda or cuda:N")),
        }
    }
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// EMD, CD and DCD between two point sets (.npy float [N,3] or .ply), or the sampling-free
    /// shape scores of two occupancy grids or particle sets; prints one JSON line.
    Metrics(MetricsArgs),
    /// Farthest point sampling of a point set to k points (written as float32 [k,3] .npy).
    Fps(FpsArgs),
    /// Simulate grips on a scene with the elasto-plastic MPM simulator.
    Sim(SimArgs),
    /// Generate an episode dataset: random grips, six-camera RGB-D, particles and the occupancy
    /// oracle of every frame (resumable, shardable).
    Generate(GenerateArgs),
    /// Check a dataset's completeness and checksums; exits non-zero on any problem.
    Verify(VerifyArgs),
    /// One picture of a stored frame: RGB views, depth maps, oracle occupancy.
    View(ViewArgs),
    /// Occupancy ground truth from each frame's RGB-D views (the paper's Sec. IV pipeline):
    /// writes occ_gt.npy and occ_gt_rgb.npy next to every frame's images.
    Occgt(OccgtArgs),
    /// Scores against the simulator's truth.
    #[command(subcommand)]
    Eval(EvalCommand),
    /// Predict a frame's semantic occupancy from its four upper RGB views with the occupancy
    /// network.
    Predict(PredictArgs),
    /// Train the learned models.
    #[command(subcommand)]
    Train(TrainCommand),
    /// A goal shape as 300 points (.npy) with the object's volume, and a PNG preview.
    Goal(GoalArgs),
    /// Shape the object into a goal: observe, plan a grip by MPC through the learned dynamics,
    /// execute it (in the simulator, or on a robot over ROS 1), re-plan (writes metrics.json,
    /// report.html and pictures).
    Shape(ShapeArgs),
    /// Write a rig file for `shape --robot ros` with the scene's cameras as the calibration
    /// (a template for a real rig; the rig of a robot that replays a simulated dataset).
    Rig(RigArgs),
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
    /// The shaping benchmark: one planner on every goal of a suite (letters, stamps, reachable
    /// goals); writes DIR/summary.json and DIR/summary.html. Resumable.
    Shape(BenchShapeArgs),
}

/// `clayform bench shape --suite FILE.toml --planner P --out DIR`.
#[derive(Debug, clap::Args)]
pub struct BenchShapeArgs {
    /// The suite: `[[goal]]` tables, each with a `name` and one of `goal` (as `shape --goal`),
    /// `from_grips` (`X,Y,Z,RZ,L;…`) or `random_grips` (+ `seed`), and optionally `grips`
    /// (allowed; a reachable goal's default is as many as made it).
    #[arg(long, default_value = "configs/bench-shape.toml")]
    pub suite: PathBuf,
    /// The planner scored.
    #[arg(long, value_enum, default_value_t = Planner::Ours)]
    pub planner: Planner,
    /// Output directory: DIR/goals/ (the reachable goals), DIR/NAME/ (each run), DIR/summary.*.
    #[arg(long)]
    pub out: PathBuf,
    /// Seconds of planning per grip (default: shape's).
    #[arg(long)]
    pub plan_budget: Option<f64>,
    /// `ours`' horizon in grips (default: shape's).
    #[arg(long)]
    pub horizon: Option<usize>,
    /// `ours`' loss (default: shape's).
    #[arg(long, value_enum)]
    pub loss: Option<PlanLoss>,
    /// `ours`' share of the budget for the polish (default: shape's).
    #[arg(long)]
    pub polish: Option<f64>,
    /// `ours`' nodes of the polish (default: shape's).
    #[arg(long)]
    pub nodes: Option<usize>,
    /// Starts of the L-BFGS (default: shape's).
    #[arg(long)]
    pub starts: Option<usize>,
    /// `ours`' grips drawn from the training distribution for a start (default: shape's).
    #[arg(long)]
    pub draws: Option<usize>,
    /// `ours`' grips from the imprint search (default: shape's).
    #[arg(long)]
    pub imprints: Option<usize>,
    /// Where `ours`' grips come from (default: shape's).
    #[arg(long, value_enum)]
    pub init: Option<Init>,
    /// What the planner sees (default: the planner's own).
    #[arg(long, value_enum)]
    pub state: Option<StateMethod>,
    /// Seed of the camera noise and the planners' random draws.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Directory of the trained models.
    #[arg(long, default_value = "models")]
    pub models: PathBuf,
    /// A rerun recording of the runs made now, each goal under its name (cameras, occupancy, state, goal, fingers, grips, scores;
    /// open it with `rerun FILE.rrd`). Needs a build with `--features rerun`.
    #[arg(long, value_name = "FILE.rrd")]
    pub record: Option<PathBuf>,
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
    /// First point set (.npy or .ply) or occupancy grid (uint8 [100, 100, 40] .npy: a class
    /// grid or a goal's .occ.npy). Two grids, or two particle sets (2000 points or more), give
    /// the sampling-free scores (occupancy IoU at 2 and 4 mm, top-view IoU, heightmap error);
    /// two smaller point sets EMD, CD and DCD.
    pub a: PathBuf,
    /// Second point set or occupancy grid.
    pub b: PathBuf,
    /// The scene whose object two particle sets are of (each particle's share of the volume).
    #[arg(long, default_value = "tabletop")]
    pub scene: String,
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

/// `clayform generate`.
#[derive(Debug, clap::Args)]
pub struct GenerateArgs {
    /// Scene: a TOML file with [[cameras]], or a built-in name.
    #[arg(long, default_value = "tabletop")]
    pub scene: String,
    /// Episodes in the whole dataset (all shards).
    #[arg(long)]
    pub episodes: usize,
    /// Dataset directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Dataset seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Generate only shard I of N (episodes e with e mod N = I), e.g. 0/4.
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    pub shard: Option<(usize, usize)>,
    /// Rendered size WxH (default: the scene's [render] resolution).
    #[arg(long, value_name = "WxH", value_parser = parse_resolution)]
    pub resolution: Option<[u32; 2]>,
    /// Exact depth: no sensor noise or dropouts.
    #[arg(long)]
    pub no_noise: bool,
    /// A TOML file with a `[generate]` section that replaces the scene's: other grips on the
    /// same scene (e.g. configs/stamp-pinches.toml).
    #[arg(long, value_name = "FILE")]
    pub generate: Option<PathBuf>,
}

/// `clayform verify DIR`.
#[derive(Debug, clap::Args)]
pub struct VerifyArgs {
    /// Dataset directory.
    pub dir: PathBuf,
}

/// `clayform view DIR --episode E --frame F --out sheet.png`.
#[derive(Debug, clap::Args)]
pub struct ViewArgs {
    /// Dataset directory.
    pub dir: PathBuf,
    /// Episode number.
    #[arg(long, default_value_t = 0)]
    pub episode: usize,
    /// Frame number (0 = the initial state).
    #[arg(long, default_value_t = 0)]
    pub frame: usize,
    /// Output PNG.
    #[arg(long, default_value = "sheet.png")]
    pub out: PathBuf,
}

fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("'{s}' is not I/N with 0 ≤ I < N");
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if i < n { Ok((i, n)) } else { Err(bad()) }
}

fn parse_resolution(s: &str) -> Result<[u32; 2], String> {
    let bad = || format!("'{s}' is not WxH (e.g. 160x120)");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    if w == 0 || h == 0 || w > 8192 || h > 8192 {
        return Err(bad());
    }
    Ok([w, h])
}

fn non_negative(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("'{s}' is not a number ≥ 0")),
    }
}

/// `clayform occgt DIR`.
#[derive(Debug, clap::Args)]
pub struct OccgtArgs {
    /// Dataset directory.
    pub dir: PathBuf,
    /// Cameras to use (indices); a subset writes occ_gt_cams-0-1-2-3.npy etc. instead.
    #[arg(long, value_delimiter = ',', value_name = "I,J,...")]
    pub cameras: Option<Vec<usize>>,
    /// Scene file with the [occgt] section (default: the dataset's scene.toml).
    #[arg(long)]
    pub scene: Option<String>,
    /// Only this episode.
    #[arg(long)]
    pub episode: Option<usize>,
    /// Only this frame (of every selected episode).
    #[arg(long)]
    pub frame: Option<usize>,
    /// Only the frames that are multiples of N (the dynamics model's steps: 5; the states
    /// before the grips of three-grip episodes, all that training needs: 40).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub every: Option<u64>,
    /// Write every stage's cloud and mesh as PLY into the frame's occgt_debug/ directory.
    #[arg(long)]
    pub debug: bool,
    /// Recompute frames that already have their output.
    #[arg(long)]
    pub force: bool,
}

/// `clayform eval ...`.
#[derive(Debug, Subcommand)]
pub enum EvalCommand {
    /// IoU of the RGB-D occupancy (occ_gt.npy) against the simulator's oracle; one JSON line.
    Occgt(EvalOccgtArgs),
    /// A state representation (paper Table I) against FPS of the particles: EMD, DCD, CD.
    State(EvalStateArgs),
    /// The dynamics models of a directory on the held-out episodes (paper Tables II–III):
    /// one-step and full-grip rollout EMD, DCD, CD against FPS of the particles, each node's
    /// rollout error, and the share of the gap from no motion to the particles' own motion
    /// each rollout closes.
    Dynamics(EvalDynamicsArgs),
    /// What MPC needs of a model: on states no model saw and candidate grips drawn as the
    /// datasets draw them, Spearman's rank correlation between the model's predicted loss to
    /// each reachable goal of a suite and the simulator's.
    Ranking(EvalRankingArgs),
    /// The occupancy network on held-out frames: per-class IoU against the simulator's oracle
    /// and against occ_gt.npy; one JSON line.
    Occnet(EvalOccnetArgs),
}

/// `clayform train ...`.
#[derive(Debug, Subcommand)]
pub enum TrainCommand {
    /// The learned dynamics (paper Sec. III-C): one variant, by multi-step rollouts.
    Dynamics(TrainDynamicsArgs),
    /// The occupancy network (paper Sec. III-B): four RGB views → semantic occupancy,
    /// supervised by occ_gt.npy.
    Occnet(TrainOccnetArgs),
}

/// `clayform train occnet --data DIR --out FILE`.
#[derive(Debug, clap::Args)]
pub struct TrainOccnetArgs {
    /// Dataset directory (generated, with `clayform occgt` run on it).
    #[arg(long)]
    pub data: PathBuf,
    /// The network file to write (a checkpoint FILE.ckpt and FILE.loss.png beside it).
    #[arg(long, default_value = "models/occnet.mpk")]
    pub out: PathBuf,
    /// cpu: sized to train on two cores; gpu: wider, closer to the paper's.
    #[arg(long, value_enum, default_value_t = Preset::Cpu)]
    pub preset: Preset,
    /// Epochs (default: the preset's).
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Adam's peak learning rate (cosine decay to a tenth).
    #[arg(long, default_value_t = 2e-3)]
    pub learning_rate: f64,
    /// Share of the episodes held out for evaluation (the last ones).
    #[arg(long, default_value_t = 0.25)]
    pub holdout: f64,
    /// Colour jitter: brightness, contrast and saturation factors in 1 ± this.
    #[arg(long, default_value_t = 0.2)]
    pub jitter: f32,
    /// Seed of the initialisation, the shuffling and the jitter.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Continue from the checkpoint FILE.ckpt.
    #[arg(long, conflicts_with = "init")]
    pub resume: bool,
    /// Start from this network's weights (fine-tuning, e.g. on real data).
    #[arg(long, value_name = "FILE")]
    pub init: Option<PathBuf>,
    /// How the 4 mm queries sample the image features at their reference points: bilinear
    /// (the presets') or nearest (the networks trained before). Default: the preset's, or
    /// with --init the initial network's.
    #[arg(long, value_enum, conflicts_with = "resume")]
    pub sampling: Option<SamplingChoice>,
    /// The part of each view the network reads: the tabletop's workspace (the presets': the
    /// smallest window around the box where the plasticine can be) or the full image (the
    /// networks trained before). Default: the preset's, or with --init the initial network's.
    #[arg(long, value_enum, conflicts_with = "resume")]
    pub window: Option<WindowChoice>,
}

/// `clayform eval occnet --data DIR --model FILE`.
#[derive(Debug, clap::Args)]
pub struct EvalOccnetArgs {
    /// Dataset directory (with occ_gt.npy: `clayform occgt DIR`).
    #[arg(long)]
    pub data: PathBuf,
    /// The network.
    #[arg(long, default_value = "models/occnet.mpk")]
    pub model: PathBuf,
    /// Score every episode, also those the network was trained on (default: only the held-out
    /// ones when DIR is its training dataset, every episode otherwise).
    #[arg(long)]
    pub all: bool,
}

/// `clayform predict --data DIR --episode E --frame F --out occ.npy`.
#[derive(Debug, clap::Args)]
pub struct PredictArgs {
    /// Dataset directory.
    #[arg(long)]
    pub data: PathBuf,
    /// Episode number.
    #[arg(long)]
    pub episode: usize,
    /// Frame number.
    #[arg(long)]
    pub frame: usize,
    /// Classes (uint8 [100,100,40]); the occupancy probability goes to OUT's stem + .prob.npy
    /// (float32) and a picture to its stem + .png.
    #[arg(long)]
    pub out: PathBuf,
    /// The network.
    #[arg(long, default_value = "models/occnet.mpk")]
    pub model: PathBuf,
}

/// `clayform train dynamics --data DIR --variant V --out FILE`.
#[derive(Debug, clap::Args)]
pub struct TrainDynamicsArgs {
    /// Dataset directory (generated, with `clayform occgt` run on it); repeat to train on
    /// several of one scene, each split by `--holdout`.
    #[arg(long, required = true)]
    pub data: Vec<PathBuf>,
    /// ours (occupancy states, 3D CNN + GNN), no-cnn, no-dcd, robocraft (crop states, GNN),
    /// robocook (surface states, GNN).
    #[arg(long, value_enum)]
    pub variant: Variant,
    /// cpu: sized for two cores; gpu: the paper's widths and epochs.
    #[arg(long, value_enum, default_value_t = Preset::Cpu)]
    pub preset: Preset,
    /// Model file to write (e.g. models/dyn-ours.mpk); checkpoints go to FILE.ckpt.
    #[arg(long)]
    pub out: PathBuf,
    /// Continue from FILE.ckpt.
    #[arg(long)]
    pub resume: bool,
    /// Start from the weights of this trained model of the same variant (fine-tuning; a fresh
    /// optimizer, no GNN warm-up unless `--gnn-warmup` asks for one).
    #[arg(long, value_name = "FILE", conflicts_with = "resume")]
    pub init: Option<PathBuf>,
    /// Epochs (default: the preset's).
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Adam's learning rate (default: the preset's, 1e-3).
    #[arg(long)]
    pub learning_rate: Option<f64>,
    /// Model steps unrolled per training sample (default: the preset's, 1).
    #[arg(long)]
    pub horizon: Option<usize>,
    /// Samples per optimisation step, rolled out together as one disjoint graph (default: the
    /// preset's, 1). Each step follows the gradient of the batch's mean loss.
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub batch: Option<usize>,
    /// Share of the episodes held out for evaluation (the last ones).
    #[arg(long, default_value_t = 0.25)]
    pub holdout: f64,
    /// Weight of a correspondence term added to the variant's EMD/DCD/CD loss: the mean
    /// distance of every predicted node to its own target, where the particles carried its
    /// material (default: the preset's; 0 is the paper's loss alone).
    #[arg(long, value_parser = non_negative)]
    pub node_loss: Option<f64>,
    /// Training DCD temperature α (1/m²); default: the paper's 20 scaled to the object size.
    #[arg(long)]
    pub alpha: Option<f64>,
    /// Training DCD density exponent λ.
    #[arg(long, default_value_t = 0.1)]
    pub lambda: f64,
    /// Shuffling and initialisation seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Learning-rate schedule (default: the preset's): constant, or cosine (down to a
    /// twentieth at the last epoch).
    #[arg(long, value_enum)]
    pub schedule: Option<Schedule>,
    /// Epochs that train the propagation network alone, the CNN's features held at zero,
    /// before the whole model trains (default: the preset's; CNN variants only).
    #[arg(long)]
    pub gnn_warmup: Option<usize>,
}

/// `clayform eval dynamics --data DIR --models DIR`.
#[derive(Debug, clap::Args)]
pub struct EvalDynamicsArgs {
    /// Dataset directory.
    #[arg(long)]
    pub data: PathBuf,
    /// Directory of dyn-VARIANT.mpk files.
    #[arg(long)]
    pub models: PathBuf,
    /// One JSON line instead of the Markdown table.
    #[arg(long)]
    pub json: bool,
    /// Evaluation DCD temperature α (1/m²); default: the paper's 500 scaled to the object size.
    #[arg(long)]
    pub alpha: Option<f64>,
    /// Evaluation DCD density exponent λ.
    #[arg(long, default_value_t = 0.5)]
    pub lambda: f64,
}

/// `clayform eval ranking`.
#[derive(Debug, clap::Args)]
pub struct EvalRankingArgs {
    /// The suite whose reachable goals the grips are ranked toward (and its scene).
    #[arg(long, default_value = "configs/bench-shape.toml")]
    pub suite: PathBuf,
    /// Directory of dyn-VARIANT.mpk files.
    #[arg(long, default_value = "models")]
    pub models: PathBuf,
    /// The variants compared.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "ours,no-cnn,robocraft"
    )]
    pub variants: Vec<Variant>,
    /// States: the slab after 0, 1, 2, 0, … random grips.
    #[arg(long, default_value_t = 16)]
    pub states: usize,
    /// Candidate grips per state.
    #[arg(long, default_value_t = 16)]
    pub grips: usize,
    /// Seed of the states' and candidates' draws (the benchmark's goals use 0–3).
    #[arg(long, default_value_t = 1000)]
    pub seed: u64,
    /// Output directory: DIR/goals/ (the suite's reachable goals), DIR/ranking.json, and
    /// DIR/cases.json (the draws and the simulator's result of every candidate, which a later
    /// run with the same suite scene, seed and counts reuses instead of simulating again).
    #[arg(long, default_value = "runs/ranking")]
    pub out: PathBuf,
    /// The loss the grips are ranked by: occupancy (the truth the benchmark's sampling-free
    /// IoU of the simulator's result, the occ-gt models by the planner's occupancy term; the
    /// crop model by the paper's loss, as its planner plans) or paper (the 300-point
    /// 0.5·EMD + 0.4·DCD + 0.1·CD for the truth and every model).
    #[arg(long, value_enum, default_value_t = PlanLoss::Occupancy)]
    pub loss: PlanLoss,
    /// One JSON line instead of the Markdown table.
    #[arg(long)]
    pub json: bool,
}

/// `clayform eval state DIR --method M`.
#[derive(Debug, clap::Args)]
pub struct EvalStateArgs {
    /// Dataset directory.
    pub dir: PathBuf,
    /// occ-gt (FPS of occ_gt.npy's plasticine), occ-pred (FPS of the occupancy network's
    /// plasticine, from the four upper RGB views, less the volume the known fingers occupy and
    /// have swept through in the current grip), crop and patch (RoboCraft), surface
    /// (RoboCook); oracle (FPS of occ_oracle.npy's plasticine: the floor that voxels and
    /// sampling set).
    #[arg(long, value_enum)]
    pub method: StateMethod,
    /// The occupancy network of occ-pred.
    #[arg(long, default_value = "models/occnet.mpk")]
    pub model: PathBuf,
    /// DCD temperature α (1/m²); default: the paper's 500 scaled to the scene's object size.
    #[arg(long)]
    pub alpha: Option<f64>,
    /// DCD density exponent λ.
    #[arg(long, default_value_t = 0.5)]
    pub lambda: f64,
    /// Cameras of the point-cloud methods (default: the ones above the plane).
    #[arg(long, value_delimiter = ',', value_name = "I,J,...")]
    pub cameras: Option<Vec<usize>>,
    /// Scene file with the [occgt] section (default: the dataset's scene.toml).
    #[arg(long)]
    pub scene: Option<String>,
    /// Also write every frame's scores to this CSV (episode, frame, phase, emd_m, dcd, cd_m).
    #[arg(long, value_name = "FILE")]
    pub per_frame: Option<PathBuf>,
}

/// `clayform eval occgt DIR`.
#[derive(Debug, clap::Args)]
pub struct EvalOccgtArgs {
    /// Dataset directory.
    pub dir: PathBuf,
    /// Score the output of `occgt --cameras` with these cameras.
    #[arg(long, value_delimiter = ',', value_name = "I,J,...")]
    pub cameras: Option<Vec<usize>>,
}

/// `clayform goal (--letter C | --text T | --png FILE | --stamp H1/H2 | --mesh FILE |
/// --from-grips G | --random-grips K) --out goal.npy`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("shape").required(true).args(["letter", "text", "png", "stamp", "mesh", "from_grips", "random_grips"])))]
pub struct GoalArgs {
    /// A letter or digit (A–Z, 0–9).
    #[arg(long)]
    pub letter: Option<char>,
    /// A short word (its letters side by side).
    #[arg(long)]
    pub text: Option<String>,
    /// A silhouette: white shape on black, PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// A two-layer stamp with this ratio of the lower layer's height to the upper one's.
    #[arg(long, value_name = "H1/H2", value_parser = parse_ratio)]
    pub stamp: Option<f64>,
    /// A closed triangle mesh (.ply or .obj, z up), scaled to the object's volume and stood on
    /// the plane.
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// A reachable goal: the simulator's result of these grips on the scene's object
    /// (`X,Y,Z,RZ,L;X,Y,Z,RZ,L;…`, metres and radians, as `clayform sim --grip`).
    #[arg(long, value_name = "GRIPS", allow_hyphen_values = true)]
    pub from_grips: Option<String>,
    /// A reachable goal from K grips drawn from the scene's `[generate]` distribution (the
    /// datasets'), each on the object as the ones before left it.
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u64).range(1..=16))]
    pub random_grips: Option<u64>,
    /// Seed of `--random-grips`' draws.
    #[arg(long, default_value_t = 0, requires = "random_grips")]
    pub seed: u64,
    /// Output: float32 [N, 3] world metres. Beside it: the preview (.png), the goal's
    /// plasticine occupancy (.occ.npy, uint8 [100, 100, 40]: what the sampling-free scores
    /// compare with), a record (.json: what it is, the grips of a reachable goal) and, for a
    /// reachable goal, every particle (.particles.npy).
    #[arg(long)]
    pub out: PathBuf,
    /// Scene whose object's volume the goal holds.
    #[arg(long, default_value = "tabletop")]
    pub scene: String,
    /// The goal's longer side (m); default: a letter's or a stamp's the object's footprint
    /// side, a word's or a PNG's the size at which it is as tall as the object.
    #[arg(long)]
    pub size: Option<f64>,
    /// Extrusion height (m); default: a letter 1.5 × the object's height (its strokes as thick
    /// as the volume needs), a word or a PNG the object's. Without --size (or --stroke) the
    /// size of a word or a PNG follows from the volume.
    #[arg(long)]
    pub height: Option<f64>,
    /// A letter's or a word's stroke width in glyph cells (1: the font's own); default: a
    /// letter's follows from its size and height, a word's is 1. Any two of --size, --height
    /// and --stroke fix the third.
    #[arg(long)]
    pub stroke: Option<f64>,
    /// Centre on the plane (m).
    #[arg(long, value_delimiter = ',', num_args = 2, value_name = "X,Y", default_values_t = [0.0, 0.0])]
    pub centre: Vec<f64>,
    /// Points.
    #[arg(long, default_value_t = 300)]
    pub points: usize,
}

/// `clayform shape`.
#[derive(Debug, clap::Args)]
pub struct ShapeArgs {
    /// The goal: a letter or digit (A–Z, 0–9, as `clayform goal --letter` draws it),
    /// `stamp:H1/H2` (a two-layer stamp; metrics.json then measures the layers), a goal .npy
    /// from `clayform goal`, a silhouette .png, or a closed mesh .ply/.obj.
    #[arg(long)]
    pub goal: String,
    /// Scene: a TOML file, or a built-in name; its object is the starting shape.
    #[arg(long, default_value = "tabletop")]
    pub scene: String,
    /// Most grips.
    #[arg(long, default_value_t = clayform_loop::config::DEFAULT_GRIPS)]
    pub grips: usize,
    /// Grips made even where the model expects them not to help (the paper's initialization
    /// ablation scores the first grip: `--grips 1 --min-grips 1`); past them a grip is made
    /// only if the best plan beats not gripping.
    #[arg(long, default_value_t = 0)]
    pub min_grips: usize,
    /// What the planner sees (the state methods of `eval state --method`): occ-gt (alias gt:
    /// the RGB-D occupancy pipeline), occ-pred (alias pred: RGB → the occupancy network),
    /// crop and surface (RoboCraft's and RoboCook's points from RGB-D), oracle (the
    /// simulator's particles). Default: the planner's own (occ-gt for ours, crop for
    /// robocraft).
    #[arg(long, value_enum)]
    pub state: Option<StateMethod>,
    /// ours (L-BFGS through the `ours` model from the shape-based start), robocraft
    /// (RoboCraft's sampling + CEM + gradient refinement through its model), and the
    /// benchmark's references: replay (a reachable goal's own grips) and sim (the simulator as
    /// the model, on a copy of the true state; scored by the occupancy IoU; simulation only).
    #[arg(long, value_enum, default_value_t = Planner::Ours)]
    pub planner: Planner,
    /// Where `ours`' grips come from: imprint (the grips whose fingers sweep the observed
    /// material the goal lacks, each scored by the model, the best made; shape's plan where
    /// none is expected to help or the goal's occupancy is unknown), shape (L-BFGS from the
    /// shape-based initialization and a drawn grip, then the polish) or random (L-BFGS from
    /// random grips).
    #[arg(long, value_enum, default_value_t = clayform_loop::config::DEFAULT_INIT)]
    pub init: Init,
    /// Seed of the camera noise and of random starts.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory.
    #[arg(long, default_value = "runs/shape")]
    pub out: PathBuf,
    /// Directory of the trained models (dyn-VARIANT.mpk).
    #[arg(long, default_value = "models")]
    pub models: PathBuf,
    /// A rerun recording of the run (cameras, occupancy, state, goal, fingers, grips, scores;
    /// open it with `rerun FILE.rrd`). Needs a build with `--features rerun`.
    #[arg(long, value_name = "FILE.rrd")]
    pub record: Option<PathBuf>,
    /// Seconds of planning per grip, all of it (the voxel features, every start); no model
    /// evaluation starts that would end past it, by the mean of those before.
    #[arg(long, default_value_t = clayform_loop::config::DEFAULT_PLAN_BUDGET)]
    pub plan_budget: f64,
    /// Starts of the L-BFGS: the shape-based initialization's lines (the costliest two slabs,
    /// then those along x and along y) and variations of the first; where the material to
    /// move lies on top of the goal (a stamp), the grip across the goal's centre and
    /// variations of it.
    #[arg(long, default_value_t = clayform_loop::config::DEFAULT_STARTS)]
    pub starts: usize,
    /// L-BFGS iterations per start.
    #[arg(long, default_value_t = clayform_loop::config::DEFAULT_ITERATIONS)]
    pub iterations: u64,
    /// Grips `ours` plans ahead, receding (plan them through the chained rollouts, make the
    /// first, observe, plan again); fewer where fewer grips are left.
    #[arg(long, default_value_t = clayform_loop::config::DEFAULT_HORIZON)]
    pub horizon: usize,
    /// The loss `ours` plans by: paper (the 300-point 0.5·EMD + 0.4·DCD + 0.1·CD) or occupancy
    /// (every observed voxel carried by the predicted nodes against the goal's occupancy; the
    /// paper's where the goal's occupancy is unknown).
    #[arg(long, value_enum, default_value_t = clayform_loop::config::DEFAULT_LOSS)]
    pub loss: PlanLoss,
    /// Share of the budget `ours` spends after L-BFGS on a coordinate search of the plan's
    /// score (height, squeeze, angle, centre) through `--nodes` nodes; with the occupancy loss
    /// only; 0: none.
    #[arg(long, default_value_t = clayform_loop::config::DEFAULT_POLISH)]
    pub polish: f64,
    /// Nodes of that search: farthest points of the observed voxels, each voxel following those
    /// nearest it (L-BFGS moves the model's 300; more draw a finger's dent sharper, at a cost
    /// per evaluation about proportional).
    #[arg(long, default_value_t = clayform_loop::config::DEFAULT_NODES)]
    pub nodes: usize,
    /// Grips `ours` draws on the observed state from the scene's `[generate]` distribution
    /// (the grips the model was trained on); the best by the plan's score is refined beside
    /// the shape-based starts (with `--init shape`; 0: none); the draws take at most a fifth
    /// of `--plan-budget`.
    #[arg(long, default_value_t = clayform_loop::config::DEFAULT_DRAWS)]
    pub draws: usize,
    /// Grips of the imprint search (`--init imprint`) that the model scores: its best that lie
    /// apart.
    #[arg(long, default_value_t = clayform_loop::config::DEFAULT_IMPRINTS)]
    pub imprints: usize,
    /// The world: sim (the simulator and its rendered cameras) or ros (a real robot and
    /// cameras over ROS 1, docs/ROS.md).
    #[arg(long, value_enum, default_value_t = RobotKind::Sim)]
    pub robot: RobotKind,
    /// The ROS master of `--robot ros` (default: $ROS_MASTER_URI, else http://127.0.0.1:11311).
    #[arg(long)]
    pub ros_master: Option<String>,
    /// The rig of `--robot ros`: camera topics and extrinsics, grip topics (docs/ROS.md).
    #[arg(long, default_value = "configs/rig.toml")]
    pub rig: PathBuf,
}

/// A network preset: the sizes (and the epochs) it trains with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// Sized to train on two cores.
    Cpu,
    /// The paper's widths, for a machine with a GPU.
    Gpu,
}

impl Preset {
    /// Its name in the presets' tables and the model files.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Cpu => "cpu",
            Preset::Gpu => "gpu",
        }
    }
}

/// How the occupancy network's 4 mm queries sample the image features.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SamplingChoice {
    /// The nearest pixel.
    Nearest,
    /// Bilinear between the four pixels around the point.
    Bilinear,
}

/// The part of each view the occupancy network reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum WindowChoice {
    /// The smallest window around the tabletop's workspace.
    Workspace,
    /// The whole image.
    Full,
}

/// A learning-rate schedule.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Schedule {
    /// The same rate every epoch.
    Constant,
    /// Cosine decay to a twentieth at the last epoch.
    Cosine,
}

impl Schedule {
    /// Its name in the model file's training record.
    pub fn name(self) -> &'static str {
        match self {
            Schedule::Constant => "constant",
            Schedule::Cosine => "cosine",
        }
    }
}

/// The world of `shape --robot`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RobotKind {
    /// The simulator and its rendered cameras.
    Sim,
    /// A real robot and cameras over ROS 1.
    Ros,
}

/// `clayform rig`.
#[derive(Debug, clap::Args)]
pub struct RigArgs {
    /// Scene whose cameras the rig lists (a TOML file or a built-in name).
    #[arg(long, default_value = "tabletop")]
    pub scene: String,
    /// Output rig file.
    #[arg(long)]
    pub out: PathBuf,
}
