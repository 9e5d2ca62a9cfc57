//! The loop itself: observe → plan → grip → re-observe.

use std::time::Instant;

use anyhow::Context;
use burn::tensor::Device;
use clayform_dynamics::Dynamics;
use clayform_geom::metrics::{DcdParams, LossWeights, SetDistances, distances};
use clayform_geom::{GridSpec, Point, StateMethod, farthest_points};
use clayform_occgt::OccGtConfig;
use clayform_plan::mpc::{GripParams, OccupancyTerm, Problem, Timing, goal_loss, occupancy_loss};
use clayform_plan::occupancy::{Carried, GoalVoxels, SUBDIVISION};
use clayform_plan::trajectory::FingerModel;
use clayform_robot::{Capture, Executed};
use clayform_sim::{Grip, Scene};
use rand::SeedableRng;

use crate::goal::particle_volume;
use crate::observe::{Observation, Observer, World, top_camera};
use crate::rules;
use crate::scores::{ShapeScores, occupancy, shape_scores};
use crate::search::{ROBOCRAFT_HORIZON, bounds, executable, imprint_plan, robocraft_plan};
use crate::{Init, K, LoopConfig, LoopGoal, PlanLoss, Planner};

/// The fingers as `model` steps them through one of `scene`'s grips (its fingers, its frames
/// of closing and opening): what a [`Problem`](clayform_plan::mpc::Problem) on that scene
/// plans with.
pub fn finger_model(scene: &Scene, model: &Dynamics) -> FingerModel {
    FingerModel::new(
        scene.fingers.radius,
        scene.fingers.length,
        scene.grip.closing_frames,
        scene.grip.opening_frames,
        &model.config,
    )
}

/// One grip of a run, as `metrics.json` lists it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct GripRecord {
    /// The executed grip `[x, y, z, rz, l]`.
    pub grip: GripParams,
    /// The grip the planner chose, before it was made executable (clamped to the search box,
    /// its height fitted to the object); `None` where no planner chose it (replay).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub planned: Option<GripParams>,
    /// EMD to the goal after it (m).
    pub emd: f64,
    /// CD to the goal after it (m).
    pub cd: f64,
    /// DCD to the goal after it.
    pub dcd: f64,
    /// Seconds of planning.
    pub plan_seconds: f64,
    /// Seconds the robot (or simulator) took to execute it.
    pub robot_seconds: f64,
    /// The planner's loss of its plan (after every grip of it).
    pub predicted_loss: f64,
    /// The grips the plan had after this one (a horizon over one grip).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub planned_after: Vec<GripParams>,
    /// The planner's loss of not gripping.
    pub rest_loss: f64,
    /// Where the planning time went.
    pub timing: Timing,
    /// A stamp goal's layers after the grip, on the simulator's particles.
    #[serde(skip_serializing_if = "serde_json::Value::is_null")]
    pub stamp: serde_json::Value,
    /// The sampling-free scores after the grip (where the goal's occupancy is known).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scores: Option<ShapeScores>,
}

/// What the planner saw at one point of a run: before a grip, or at the end.
#[derive(Clone, Debug)]
pub struct Snapshot {
    /// Every camera's frame, and the fingers' capsules at capture time.
    pub capture: Capture,
    /// The state the planner saw (before a grip) or the run is scored on (at the end).
    pub state: Vec<Point>,
    /// The plasticine occupancy the run is scored on at that point (`GridSpec::occupancy()`):
    /// the simulator's particles', or the observed one on a rig; `None` where there is none.
    pub occupancy: Option<Vec<u8>>,
    /// The plasticine occupancy the planner's observation saw, where its method has one
    /// (occ-gt, occ-pred).
    pub observed: Option<Vec<u8>>,
}

impl Snapshot {
    /// A snapshot of `capture`, refused if no camera looks down at the object (the report's
    /// view of it).
    fn new(
        capture: Capture,
        state: Vec<Point>,
        occupancy: Option<Vec<u8>>,
        observed: Option<Vec<u8>>,
    ) -> anyhow::Result<Snapshot> {
        top_camera(&capture)?;
        Ok(Snapshot {
            capture,
            state,
            occupancy,
            observed,
        })
    }

    /// The top camera's frame (its image and calibration).
    pub fn top(&self) -> anyhow::Result<&clayform_robot::CameraFrame> {
        top_camera(&self.capture)
    }
}

/// What a run did.
#[derive(Clone, Debug)]
pub struct LoopResult {
    /// One record a grip made.
    pub records: Vec<GripRecord>,
    /// What the robot reported of each grip, with the grip.
    pub executed: Vec<(Grip, Executed)>,
    /// Before every grip, and at the end.
    pub snapshots: Vec<Snapshot>,
    /// The observation's noise in the planner's loss (standard deviation).
    pub noise: f64,
    /// The scores before the first grip.
    pub initial: SetDistances,
    /// The scores after the last grip (the initial ones if none was made).
    pub last: SetDistances,
    /// The sampling-free scores before the first grip (where the goal's occupancy is known).
    pub initial_scores: Option<ShapeScores>,
    /// The same after the last grip.
    pub last_scores: Option<ShapeScores>,
    /// The state they are of: the simulator's particles (FPS), or the observed state.
    pub final_state: Vec<Point>,
    /// Why the run ended.
    pub stop_reason: String,
    /// Seconds the run took.
    pub seconds: f64,
}

/// What [`ShapeLoop::scored`] finds of a capture.
struct Scored {
    /// The points the run is scored on.
    state: Vec<Point>,
    /// The planner's observation of the same capture, where it sees the object the same way.
    seen: Option<Observation>,
    /// The sampling-free scores against the goal.
    scores: Option<ShapeScores>,
    /// The plasticine occupancy the scores are of.
    occupancy: Option<Vec<u8>>,
}

/// Where a grip of a run is, for progress reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Observing the object before grip `n` (0-based).
    Observing(usize),
    /// Planning grip `n`.
    Planning(usize),
    /// Executing grip `n`.
    Executing(usize),
    /// Grip `n` is done.
    Done(usize),
}

/// The closed loop: a goal, the model the planner plans through, and how it plans.
pub struct ShapeLoop<'a> {
    /// How it plans and when it stops.
    pub config: LoopConfig,
    /// The scene: the fingers, the grip schedule, the floor.
    pub scene: &'a Scene,
    /// The goal.
    pub goal: &'a LoopGoal,
    /// The planner's model (`config.planner`'s variant), its weights without gradients.
    pub model: &'a Dynamics,
    /// The device it runs on (an autodiff one: the grip is optimised through it).
    pub device: &'a Device,
    /// The occupancy pipeline's settings: a real rig's run is scored on its state.
    pub occgt: &'a OccGtConfig,
    /// DCD of the scores (the paper's α = 500 scaled to the object).
    pub eval_dcd: DcdParams,
    /// DCD of the planner's loss (the paper's α = 20 scaled to the object).
    pub plan_dcd: DcdParams,
}

impl<'a> ShapeLoop<'a> {
    /// The loop toward `goal` on `scene`'s object, planning through `model` on `device` (an
    /// autodiff device), scored and planned with the paper's DCD (α = 500, λ = 0.5 and
    /// α = 20, λ = 0.1) scaled to the object's size.
    pub fn new(
        config: LoopConfig,
        scene: &'a Scene,
        goal: &'a LoopGoal,
        model: &'a Dynamics,
        device: &'a Device,
        occgt: &'a OccGtConfig,
    ) -> ShapeLoop<'a> {
        ShapeLoop {
            config,
            scene,
            goal,
            model,
            device,
            occgt,
            eval_dcd: DcdParams {
                alpha: scene.scaled_dcd_alpha(500.0),
                lambda: 0.5,
            },
            plan_dcd: Self::planning_dcd(scene),
        }
    }

    /// The planner's DCD on `scene`: the paper's α = 20, λ = 0.1, α scaled to the object.
    pub fn planning_dcd(scene: &Scene) -> DcdParams {
        DcdParams {
            alpha: scene.scaled_dcd_alpha(20.0),
            lambda: 0.1,
        }
    }

    /// The CNN's features at `nodes` of the observed state (CNN variants), computed once per
    /// plan.
    pub(crate) fn features(
        &self,
        obs: &Observation,
        nodes: &[Point],
    ) -> anyhow::Result<Option<burn::tensor::Tensor<2>>> {
        Ok(match &obs.voxels {
            Some(v) => self
                .model
                .voxel_features(v, nodes, &GridSpec::occupancy(), self.device)?,
            None => None,
        })
    }

    /// The nodes the polish moves from `obs`: with the occupancy term (`goal`),
    /// [`LoopConfig::nodes`] farthest points of the observed voxels (all of them where there
    /// are fewer), else the observed state.
    pub fn polish_nodes(
        &self,
        obs: &Observation,
        goal: Option<&GoalVoxels>,
    ) -> anyhow::Result<Vec<Point>> {
        match (goal, &obs.occupancy) {
            (Some(_), Some(occ)) if self.config.nodes > obs.state.len() => {
                let voxels = voxel_centres(occ);
                if voxels.len() <= self.config.nodes {
                    return Ok(voxels);
                }
                Ok(farthest_points(&voxels, self.config.nodes)?)
            }
            _ => Ok(obs.state.clone()),
        }
    }

    /// What the planner sees of the object now: a fresh capture through `observer` (with the
    /// CNN's voxels where the model has one).
    pub fn observation(
        &self,
        world: &mut impl World,
        observer: &dyn Observer,
    ) -> anyhow::Result<Observation> {
        let capture = world.capture().context("observing the object")?;
        self.observe(world, observer, &capture)
    }

    /// The model's state at the end of each of `grips` from `obs`, as the planner predicts it
    /// (the same finger motion, start widths and CNN features as a plan's loss).
    pub fn predict_grips(
        &self,
        obs: &Observation,
        grips: &[Grip],
    ) -> anyhow::Result<Vec<Vec<Point>>> {
        let start_width =
            |p: &GripParams, s: &[Point]| Grip::from_array(*p).start_width(self.scene, s);
        let problem = Problem {
            model: self.model,
            state: &obs.state,
            features: self.features(obs, &obs.state)?,
            goal: &self.goal.points,
            fingers: self.fingers(),
            start_width: &start_width,
            bounds: bounds(self.scene, &obs.state, self.config.generate.min_gap),
            dcd: self.plan_dcd,
            weights: LossWeights::PAPER,
            device: self.device,
            occupancy: None,
        };
        grips
            .iter()
            .map(|g| Ok(problem.predict(&g.to_array())?))
            .collect()
    }

    /// The goal's voxels for the occupancy term, where the planner uses it and the goal's
    /// occupancy is known.
    pub fn goal_voxels(&self) -> anyhow::Result<Option<GoalVoxels>> {
        if self.config.loss != PlanLoss::Occupancy || self.config.planner != Planner::Ours {
            return Ok(None);
        }
        match &self.goal.occupancy {
            Some(occ) => Ok(Some(GoalVoxels::new(GridSpec::occupancy(), occ)?)),
            None => Ok(None),
        }
    }

    /// The observed voxels of `obs` carried by `nodes` ([`ShapeLoop::polish_nodes`]), where
    /// the occupancy term applies (`goal`, from [`ShapeLoop::goal_voxels`]).
    pub fn carried(
        &self,
        obs: &Observation,
        nodes: &[Point],
        goal: Option<&GoalVoxels>,
    ) -> anyhow::Result<Option<Carried>> {
        match (goal, &obs.occupancy) {
            (Some(g), Some(occ)) => Ok(Some(Carried::new(
                &voxel_centres(occ),
                g.spec().voxel,
                SUBDIVISION,
                nodes,
            )?)),
            _ => Ok(None),
        }
    }

    /// The planner's loss of an observation as it is: the occupancy term's where it applies
    /// (`goal`), else the paper's.
    fn observed_loss(&self, obs: &Observation, goal: Option<&GoalVoxels>) -> anyhow::Result<f64> {
        Ok(match (goal, &obs.occupancy) {
            (Some(g), Some(occ)) => occupancy_loss(&voxel_centres(occ), g),
            _ => goal_loss(
                &obs.state,
                &self.goal.points,
                self.plan_dcd,
                LossWeights::PAPER,
                self.device,
            )?,
        })
    }

    /// A stamp goal's layers on the simulator's particles now (null for another goal: the
    /// particles are not copied for it).
    fn stamp_layers(&self, world: &impl World) -> serde_json::Value {
        match &self.goal.stamp {
            Some(_) => world.particles().map_or(serde_json::Value::Null, |p| {
                self.goal.layers(&p, self.scene)
            }),
            None => serde_json::Value::Null,
        }
    }

    /// The fingers' nodes of a grip at the model's steps.
    fn fingers(&self) -> FingerModel {
        finger_model(self.scene, self.model)
    }

    /// The points a run is scored on: the simulator's particles (FPS) where there is one, else
    /// the object as the RGB-D pipeline sees it in `capture` — and then, when the planner sees
    /// the object the same way, that observation too, so that the next plan does not run the
    /// pipeline on the same capture again.
    ///
    /// The sampling-free scores against the goal's occupancy come from the same truth: the
    /// particles' occupancy, or the pipeline's.
    fn scored(
        &self,
        world: &impl World,
        observer: &dyn Observer,
        capture: &Capture,
    ) -> anyhow::Result<Scored> {
        let goal = self.goal.occupancy.as_deref();
        let spec = GridSpec::occupancy();
        match world.particles() {
            Some(p) => {
                let occ = world.simulator().map(|w| {
                    let cell = w.renderer().config().surface_cell;
                    occupancy(&p, particle_volume(self.scene), cell)
                });
                let scores = match (goal, &occ) {
                    (Some(g), Some(o)) => Some(shape_scores(o, g, &spec)),
                    _ => None,
                };
                Ok(Scored {
                    state: farthest_points(&p, K)?,
                    seen: None,
                    scores,
                    occupancy: occ,
                })
            }
            None => {
                let reuse = observer.method() == StateMethod::OccGt;
                let voxels = reuse && self.uses_cnn();
                let occ = crate::observe::OccGt {
                    cfg: self.occgt.clone(),
                };
                let obs = occ.observe(capture, None, voxels)?;
                let scores = match (goal, &obs.occupancy) {
                    (Some(g), Some(o)) => Some(shape_scores(o, g, &spec)),
                    _ => None,
                };
                Ok(Scored {
                    state: obs.state.clone(),
                    occupancy: obs.occupancy.clone(),
                    seen: reuse.then_some(obs),
                    scores,
                })
            }
        }
    }

    /// Whether the planner's observations need the CNN's voxels.
    fn uses_cnn(&self) -> bool {
        self.config.planner == Planner::Ours && self.model.config.variant.uses_cnn()
    }

    /// What the planner sees of the object in `capture` (with the CNN's voxels where the model
    /// has one).
    fn observe(
        &self,
        world: &impl World,
        observer: &dyn Observer,
        capture: &Capture,
    ) -> anyhow::Result<Observation> {
        observer.observe(capture, world.simulator(), self.uses_cnn())
    }

    /// The noise of the observed state in the planner's loss over [`rules::NOISE_VIEWS`]
    /// observations of the object before the first grip (each capture draws fresh camera
    /// noise; the first observation is kept in `seen` for the first plan). Zero for an
    /// observer without noise.
    fn observation_noise(
        &self,
        world: &mut impl World,
        observer: &dyn Observer,
        capture: &Capture,
        seen: &mut Option<Observation>,
        goal_voxels: Option<&GoalVoxels>,
    ) -> anyhow::Result<f64> {
        // Replay and the sim planner see the truth, whatever the observations say.
        if !observer.noisy() || matches!(self.config.planner, Planner::Replay | Planner::Sim) {
            return Ok(0.0);
        }
        let first = match seen.take() {
            Some(o) => o,
            None => self.observe(world, observer, capture)?,
        };
        let loss = |o: &Observation| self.observed_loss(o, goal_voxels);
        let mut losses = vec![loss(&first)?];
        for _ in 1..rules::NOISE_VIEWS {
            let again = world
                .capture()
                .context("observing the object again (the observation's noise)")?;
            losses.push(loss(&self.observe(world, observer, &again)?)?);
        }
        *seen = Some(first);
        Ok(rules::observation_noise(&losses))
    }

    /// Runs the loop on `world`, the planner seeing the object through `observer`:
    /// observe → plan → grip → re-observe until the grips are spent or a grip no longer helps.
    /// `progress` hears where each grip is. The gripper is left open however the run ends.
    pub fn run<W: World>(
        &self,
        world: &mut W,
        observer: &dyn Observer,
        progress: &mut dyn FnMut(Phase),
    ) -> anyhow::Result<LoopResult> {
        self.config.check()?;
        let result = self.run_inner(world, observer, progress);
        let opened = world.open();
        match (result, opened) {
            (Ok(r), Ok(())) => Ok(r),
            (Ok(_), Err(e)) => Err(e).context("opening the gripper at the end"),
            (Err(e), Ok(())) => Err(e),
            (Err(e), Err(o)) => {
                anyhow::bail!("{e:#}; opening the gripper afterwards failed too: {o}")
            }
        }
    }

    fn run_inner<W: World>(
        &self,
        world: &mut W,
        observer: &dyn Observer,
        progress: &mut dyn FnMut(Phase),
    ) -> anyhow::Result<LoopResult> {
        let cfg = &self.config;
        let (scene, goal, model, device) =
            (self.scene, &self.goal.points[..], self.model, self.device);
        let fingers = self.fingers();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(cfg.seed);
        let replay = match (cfg.planner, &self.goal.grips) {
            (Planner::Replay, Some(g)) => Some(g.clone()),
            (Planner::Replay, None) => anyhow::bail!(
                "--planner replay: the goal `{}` has no grips of its own (make one with `clayform goal --from-grips` or `--random-grips`)",
                self.goal.name
            ),
            _ => None,
        };
        let grips = replay.as_ref().map_or(cfg.grips, Vec::len);
        let mut capture = world.capture().context("observing the object")?;
        let Scored {
            mut state,
            mut seen,
            scores: initial_scores,
            occupancy: mut scored_occupancy,
        } = self.scored(world, observer, &capture)?;
        let mut last_scores = initial_scores;
        let goal_voxels = self.goal_voxels()?;
        let noise =
            self.observation_noise(world, observer, &capture, &mut seen, goal_voxels.as_ref())?;
        let tolerance = rules::tolerance(noise);
        let initial = distances(&state, goal, self.eval_dcd)?;
        let mut last = initial;
        let mut records: Vec<GripRecord> = Vec::new();
        let mut snapshots: Vec<Snapshot> = Vec::new();
        let mut executed = Vec::new();
        let mut stop_reason = format!("{grips} grips done");
        // The planner's loss of each observation it planned from, the first before any grip.
        let mut observed_losses: Vec<f64> = Vec::new();
        let t_run = Instant::now();
        for k in 0..grips {
            progress(Phase::Observing(k));
            let obs = match seen.take() {
                Some(o) => o,
                None => self.observe(world, observer, &capture)?,
            };
            snapshots.push(Snapshot::new(
                capture.clone(),
                obs.state.clone(),
                scored_occupancy.clone(),
                obs.occupancy.clone(),
            )?);
            let mut planned_after = Vec::new();
            // Replay and the simulator planner choose the grip without the model.
            let direct = match (&replay, cfg.planner) {
                (Some(g), _) => Some((g[k], None, f64::NAN, f64::NAN, 0.0, Timing::default())),
                (None, Planner::Sim) => {
                    progress(Phase::Planning(k));
                    let t0 = Instant::now();
                    let (Some(w), Some(occ)) = (world.simulator(), self.goal.occupancy.as_deref())
                    else {
                        anyhow::bail!(
                            "--planner sim needs the simulator (--robot sim) and a goal whose occupancy is known"
                        );
                    };
                    let p = crate::sim_plan::plan(
                        w,
                        scene,
                        goal,
                        occ,
                        cfg.generate.min_gap,
                        cfg.starts,
                        cfg.plan_budget,
                        k,
                        &mut rng,
                    )?;
                    if !p.improves && k >= cfg.min_grips {
                        stop_reason = format!(
                            "grip {}: no grip the sim planner tried raises the occupancy IoU ({:.4}, not gripping {:.4})",
                            k + 1,
                            1.0 - p.loss,
                            1.0 - p.rest_loss
                        );
                        break;
                    }
                    let seconds = t0.elapsed().as_secs_f64();
                    Some((
                        p.grip,
                        Some(p.grip.to_array()),
                        p.loss,
                        p.rest_loss,
                        seconds,
                        p.timing,
                    ))
                }
                _ => None,
            };
            let (grip, planned_grip, predicted_loss, rest_loss, plan_seconds, timing) = match direct
            {
                Some(d) => d,
                None => {
                    progress(Phase::Planning(k));
                    let t0 = Instant::now();
                    let features = self.features(&obs, &obs.state)?;
                    let b = bounds(scene, &obs.state, cfg.generate.min_gap);
                    let start_width =
                        |p: &GripParams, s: &[Point]| Grip::from_array(*p).start_width(scene, s);
                    let carried = self.carried(&obs, &obs.state, goal_voxels.as_ref())?;
                    let problem = Problem {
                        model,
                        state: &obs.state,
                        features,
                        goal,
                        fingers,
                        start_width: &start_width,
                        bounds: b,
                        dcd: self.plan_dcd,
                        weights: LossWeights::PAPER,
                        device,
                        occupancy: occupancy_term(carried.as_ref(), goal_voxels.as_ref()),
                    };
                    // The planners reuse the loss (their objective's scale and what a grip must beat).
                    let observed = problem.rest_loss()?;
                    observed_losses.push(observed);
                    if let Some(best) = rules::stalled(&observed_losses, tolerance)
                        && k >= cfg.min_grips
                    {
                        let n = observed_losses.len();
                        let after: Vec<String> = observed_losses[n - rules::PATIENCE..]
                            .iter()
                            .map(|l| format!("{l:.5}"))
                            .collect();
                        stop_reason = format!(
                            "grips {}–{k} each left the observed state further from the goal than its best (loss {best:.5} → {}, noise {noise:.5})",
                            k + 1 - rules::PATIENCE,
                            after.join(", ")
                        );
                        break;
                    }
                    // The imprint planner where it applies and its grip helps, else L-BFGS from
                    // the starts: where the goal's notches show no grip the model expects to
                    // help, the search through the model may still find one.
                    let horizon = cfg.horizon.min(grips - k).max(1);
                    let imprinted = match (cfg.planner, cfg.init, obs.occupancy.as_deref()) {
                        (Planner::Robocraft, ..) | (_, Init::Shape | Init::Random, _) => None,
                        (_, Init::Imprint, occ) => imprint_plan(
                            &problem,
                            observed,
                            scene,
                            &cfg.generate,
                            occ,
                            cfg.imprints,
                            horizon,
                            &mut rng,
                        )?
                        .filter(|p| rules::helps(p.loss, p.rest_loss, noise)),
                    };
                    let planned = match (imprinted, cfg.planner) {
                        (Some(p), _) => p,
                        (None, Planner::Robocraft) => {
                            let horizon = ROBOCRAFT_HORIZON.min(grips - k);
                            robocraft_plan(&problem, observed, &b, cfg, horizon, t0, &mut rng)?
                        }
                        (None, Planner::Ours | Planner::Replay | Planner::Sim) => self.lbfgs_plan(
                            &problem,
                            observed,
                            &obs,
                            goal_voxels.as_ref(),
                            horizon,
                            t0,
                            &mut rng,
                        )?,
                    };
                    let plan_seconds = t0.elapsed().as_secs_f64();
                    if !rules::helps(planned.loss, planned.rest_loss, noise) && k >= cfg.min_grips {
                        stop_reason = format!(
                            "grip {}: the best plan ({:.5}) does not improve on not gripping ({:.5})",
                            k + 1,
                            planned.loss,
                            planned.rest_loss
                        );
                        break;
                    }
                    // The start width is the simulator's (from its particles) or, on a real
                    // rig, the planner's estimate from the observed state.
                    let width_points = world.particles().unwrap_or_else(|| obs.state.clone());
                    let grip =
                        executable(scene, &width_points, &obs.state, b.clamp(planned.grip), k)?;
                    planned_after = planned.sequence[1..].to_vec();
                    (
                        grip,
                        Some(planned.grip),
                        planned.loss,
                        planned.rest_loss,
                        plan_seconds,
                        planned.timing,
                    )
                }
            };
            progress(Phase::Executing(k));
            let done = world
                .execute(&grip, k)
                .with_context(|| format!("executing grip {}", k + 1))?;
            capture = world
                .capture()
                .with_context(|| format!("observing the object after grip {}", k + 1))?;
            let scored = self.scored(world, observer, &capture)?;
            let scores = scored.scores;
            (state, seen, scored_occupancy) = (scored.state, scored.seen, scored.occupancy);
            let d = distances(&state, goal, self.eval_dcd)?;
            last = d;
            last_scores = scores;
            records.push(GripRecord {
                grip: grip.to_array(),
                planned: planned_grip,
                emd: d.emd.unwrap_or(f64::NAN),
                cd: d.cd,
                dcd: d.dcd,
                plan_seconds,
                robot_seconds: done.seconds,
                predicted_loss,
                planned_after,
                rest_loss,
                timing,
                stamp: self.stamp_layers(world),
                scores,
            });
            executed.push((grip, done));
            progress(Phase::Done(k));
        }
        snapshots.push(Snapshot::new(
            capture,
            state.clone(),
            scored_occupancy,
            seen.and_then(|o| o.occupancy),
        )?);
        Ok(LoopResult {
            records,
            executed,
            snapshots,
            noise,
            initial,
            last,
            initial_scores,
            last_scores,
            final_state: state,
            stop_reason,
            seconds: t_run.elapsed().as_secs_f64(),
        })
    }
}

/// The occupancy term where both its sides are known.
pub(crate) fn occupancy_term<'t>(
    carried: Option<&'t Carried>,
    goal: Option<&'t GoalVoxels>,
) -> Option<OccupancyTerm<'t>> {
    carried
        .zip(goal)
        .map(|(carried, goal)| OccupancyTerm { carried, goal })
}

/// The centres of the occupied voxels of a plasticine occupancy on the occupancy grid.
pub fn voxel_centres(occupancy: &[u8]) -> Vec<Point> {
    let spec = GridSpec::occupancy();
    crate::scores::occupied(occupancy)
        .map(|i| spec.centre(spec.unlinear(i)))
        .collect()
}
