//! What a run of the loop is asked to do: plain values, no command-line types.

use clayform_data::GenerateConfig;

/// Which planner chooses the grips.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Planner {
    /// L-BFGS through the `ours` model from the shape-based starts (the paper's).
    Ours,
    /// RoboCraft's: sampling + CEM over the whole grip box, then a gradient refinement of the
    /// best sample, through its own model.
    Robocraft,
    /// A reachable goal's own grips, executed as they were recorded (no model): the proof
    /// that the benchmark's top score is reachable.
    Replay,
    /// MPC with the simulator itself as the model, on a copy of the true state: the
    /// shape-based starts, then a cross-entropy search, each candidate scored by the occupancy
    /// IoU after it (simulation only; `--plan-budget` up to a minute).
    Sim,
}

impl Planner {
    /// Its command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Planner::Ours => "ours",
            Planner::Robocraft => "robocraft",
            Planner::Replay => "replay",
            Planner::Sim => "sim",
        }
    }

    /// The dynamics model it plans through (`replay` and `sim` plan through none; their runs
    /// still load `ours`' for the loop's observations).
    pub fn variant(self) -> clayform_dynamics::Variant {
        match self {
            Planner::Ours | Planner::Replay | Planner::Sim => clayform_dynamics::Variant::Ours,
            Planner::Robocraft => clayform_dynamics::Variant::Robocraft,
        }
    }
}

/// Where the `ours` planner's grips come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Init {
    /// The imprint search's grips (`clayform_plan::imprint`: the fingers sweep the observed
    /// material the goal lacks), each scored by the model as it is, the best made; where the
    /// model expects none of them to help, the goal's or the observation's occupancy is
    /// unknown, or no grip's imprint fits the goal, shape's plan.
    Imprint,
    /// L-BFGS through the model from the shape-based initialization (the paper's Fig. 6) and
    /// variations of it and from a grip drawn from the training distribution (`--draws`), then
    /// the polish (`--polish`).
    Shape,
    /// L-BFGS from grips drawn uniformly from the search box (the paper's Fig. 12b ablation).
    Random,
}

impl Init {
    /// Its command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Init::Imprint => "imprint",
            Init::Shape => "shape",
            Init::Random => "random",
        }
    }
}

/// What the `ours` planner's loss compares with the goal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum PlanLoss {
    /// The paper's: 0.5·EMD + 0.4·DCD + 0.1·CD of the 300 predicted points to 300 of the goal.
    Paper,
    /// Every observed plasticine voxel carried by the predicted nodes, against every voxel of
    /// the goal's occupancy (`clayform_plan::occupancy`); the paper's where the goal's
    /// occupancy or the observation's voxels are unknown.
    Occupancy,
}

impl PlanLoss {
    /// Its command-line name.
    pub fn name(self) -> &'static str {
        match self {
            PlanLoss::Paper => "paper",
            PlanLoss::Occupancy => "occupancy",
        }
    }
}

/// [`LoopConfig::grips`]' default.
pub const DEFAULT_GRIPS: usize = 16;

/// [`LoopConfig::plan_budget`]'s default, seconds a grip.
pub const DEFAULT_PLAN_BUDGET: f64 = 6.0;

/// [`LoopConfig::starts`]' default.
pub const DEFAULT_STARTS: usize = 3;

/// [`LoopConfig::iterations`]' default.
pub const DEFAULT_ITERATIONS: u64 = 15;

/// [`LoopConfig::horizon`]'s default.
pub const DEFAULT_HORIZON: usize = 1;

/// [`LoopConfig::loss`]' default.
pub const DEFAULT_LOSS: PlanLoss = PlanLoss::Occupancy;

/// [`LoopConfig::polish`]'s default.
pub const DEFAULT_POLISH: f64 = 0.3;

/// [`LoopConfig::nodes`]' default.
pub const DEFAULT_NODES: usize = 600;

/// [`LoopConfig::draws`]' default (with 6 s a grip the shaping benchmark's reachable goals
/// closed 0.034 ± 0.015 more of their gap than with none at 4 s, more on each of three seeds;
/// docs/RESULTS.md).
pub const DEFAULT_DRAWS: usize = 32;

/// [`LoopConfig::init`]'s default.
pub const DEFAULT_INIT: Init = Init::Imprint;

/// [`LoopConfig::imprints`]' default.
pub const DEFAULT_IMPRINTS: usize = 3;

/// How a run of [`ShapeLoop`](crate::ShapeLoop) plans and when it stops.
#[derive(Clone, Debug, PartialEq)]
pub struct LoopConfig {
    /// Most grips.
    pub grips: usize,
    /// Grips made even where the model expects them not to help; past them a grip is made only
    /// if the best plan beats not gripping.
    pub min_grips: usize,
    /// The planner.
    pub planner: Planner,
    /// Where the `ours` planner's grips come from.
    pub init: Init,
    /// Seed of the random starts and RoboCraft's sampling.
    pub seed: u64,
    /// Seconds of planning per grip, all of it (the voxel features, every start).
    pub plan_budget: f64,
    /// Starts of the L-BFGS.
    pub starts: usize,
    /// L-BFGS iterations per start.
    pub iterations: u64,
    /// Grips the `ours` planner plans ahead (receding: plan them, make the first, observe,
    /// plan again); fewer where fewer grips are left.
    pub horizon: usize,
    /// The `ours` planner's loss.
    pub loss: PlanLoss,
    /// Share of the planning budget that the `ours` planner spends, after L-BFGS, on a
    /// coordinate search of the plan's score with [`LoopConfig::nodes`] nodes
    /// ([`clayform_plan::mpc::polish`]; with the occupancy term only; 0: none).
    pub polish: f64,
    /// Nodes of that search: farthest points of the observed voxels, each voxel following the
    /// nodes nearest it (at least the model's 300, which L-BFGS uses: 300 nodes ≈ 6 mm apart
    /// blur a finger's dent; more cost an evaluation about proportionally more).
    pub nodes: usize,
    /// Grips drawn on the observed state from [`LoopConfig::generate`]'s distribution, the
    /// best of them by the plan's score a start beside the shape-based initialization's (with
    /// [`Init::Shape`], or [`Init::Imprint`] where it falls back to it; 0: none).
    pub draws: usize,
    /// Grips of the imprint search the model scores ([`Init::Imprint`]): its best that lie
    /// apart.
    pub imprints: usize,
    /// The scene's `[generate]`: the grips the model was trained on. The fingers close to its
    /// `min_gap` at narrowest, and the drawn start comes from its distribution.
    pub generate: GenerateConfig,
}

impl LoopConfig {
    /// `clayform shape`'s defaults for a scene whose model was trained on the grips of
    /// `generate`.
    pub fn new(generate: GenerateConfig) -> LoopConfig {
        LoopConfig {
            grips: DEFAULT_GRIPS,
            min_grips: 0,
            planner: Planner::Ours,
            init: DEFAULT_INIT,
            seed: 0,
            plan_budget: DEFAULT_PLAN_BUDGET,
            starts: DEFAULT_STARTS,
            iterations: DEFAULT_ITERATIONS,
            horizon: DEFAULT_HORIZON,
            loss: DEFAULT_LOSS,
            polish: DEFAULT_POLISH,
            nodes: DEFAULT_NODES,
            draws: DEFAULT_DRAWS,
            imprints: DEFAULT_IMPRINTS,
            generate,
        }
    }

    /// Refuses values no run can use, naming the field.
    pub fn check(&self) -> anyhow::Result<()> {
        if self.plan_budget.is_nan() || self.plan_budget <= 0.0 {
            anyhow::bail!("--plan-budget {}: must be > 0 seconds", self.plan_budget);
        }
        if self.horizon == 0 {
            anyhow::bail!("--horizon 0: plan at least one grip ahead");
        }
        if !(0.0..1.0).contains(&self.polish) {
            anyhow::bail!(
                "--polish {}: a share of the budget, at least 0 and under 1",
                self.polish
            );
        }
        if self.nodes < crate::K {
            anyhow::bail!(
                "--nodes {}: at least {} (the model's state)",
                self.nodes,
                crate::K
            );
        }
        let gap = self.generate.min_gap;
        if !(gap.is_finite() && gap >= 0.0) {
            anyhow::bail!("[generate] min_gap {gap}: must be ≥ 0 m");
        }
        Ok(())
    }
}
