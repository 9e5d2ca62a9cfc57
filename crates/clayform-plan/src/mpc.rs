//! Model predictive control (paper Sec. III-D): the learned dynamics rolled out through a
//! sequence of grips (the state at the end of one is where the next begins), the loss to the
//! goal at the end of the last, and L-BFGS over every grip's parameters `[x, y, z, rz, l]`
//! with gradients from burn's autodiff through the chained rollouts.
//!
//! Bounds are kept by a smooth change of variables: a bounded parameter is
//! `lo + (hi − lo)·σ(u)` of an unbounded `u` that L-BFGS moves freely (rz is periodic and stays
//! unbounded). The loss is divided by the goal loss of the state before the grips, so that
//! the line search starts at a sensible scale whatever the goal.
//!
//! The loss is the paper's 300-point EMD/DCD/CD, or, where the observation's voxels and the
//! goal's occupancy are known, the occupancy term of [`crate::occupancy`].

use std::cell::RefCell;
use std::time::{Duration, Instant};

use argmin::core::{CostFunction, Executor, Gradient, State};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use burn::tensor::{Device, Tensor, TensorData};
use clayform_dynamics::Dynamics;
use clayform_dynamics::model::points_tensor;
use clayform_geom::Point;
use clayform_geom::metrics::{DcdParams, LossWeights};
use clayform_nn::losses::{point_losses, to_points};

use crate::occupancy::{Carried, GoalVoxels, soft_iou_loss, surrogate};
use crate::trajectory::{FingerModel, finger_steps};
use crate::{PlanError, Result};

/// A grip's parameters `[x, y, z, rz, l]` (world m, rad).
pub type GripParams = [f64; 5];

/// Box bounds of the grip parameters; rz is never bounded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Lower bounds (rz's ignored).
    pub lo: GripParams,
    /// Upper bounds (rz's ignored).
    pub hi: GripParams,
}

const RZ: usize = 3;

impl Bounds {
    /// `p` moved inside the bounds.
    pub fn clamp(&self, mut p: GripParams) -> GripParams {
        for i in (0..5).filter(|&i| i != RZ) {
            p[i] = p[i].clamp(self.lo[i], self.hi[i]);
        }
        p
    }

    fn free_of(&self, p: &GripParams) -> Vec<f64> {
        (0..5)
            .map(|i| {
                if i == RZ {
                    p[i]
                } else {
                    let t = ((p[i] - self.lo[i]) / (self.hi[i] - self.lo[i])).clamp(0.02, 0.98);
                    (t / (1.0 - t)).ln()
                }
            })
            .collect()
    }

    /// The parameters of free variables `u`, and dp/du.
    fn params_of(&self, u: &[f64]) -> (GripParams, GripParams) {
        let mut p = [0.0; 5];
        let mut d = [1.0; 5];
        for i in 0..5 {
            if i == RZ {
                p[i] = u[i];
            } else {
                let s = 1.0 / (1.0 + (-u[i]).exp());
                p[i] = self.lo[i] + (self.hi[i] - self.lo[i]) * s;
                d[i] = (self.hi[i] - self.lo[i]) * s * (1.0 - s);
            }
        }
        (p, d)
    }
}

/// The occupancy term of a plan: the observed voxels carried by the nodes, and the goal's.
#[derive(Clone, Copy)]
pub struct OccupancyTerm<'a> {
    /// The observed plasticine voxels and the nodes each follows.
    pub carried: &'a Carried,
    /// The goal's occupied voxels.
    pub goal: &'a GoalVoxels,
}

/// What a plan is scored by: the model, the state before the grips, the goal.
pub struct Problem<'a> {
    /// The learned dynamics (its parameters frozen: only the grip is optimised).
    pub model: &'a Dynamics,
    /// The observed state.
    pub state: &'a [Point],
    /// The state's voxel features (CNN variants), computed once per plan.
    pub features: Option<Tensor<2>>,
    /// The goal's points.
    pub goal: &'a [Point],
    /// The gripper and the model's steps.
    pub fingers: FingerModel,
    /// The distance the fingers start apart for a grip on a state (the simulator opens wider
    /// where the object reaches past the open width).
    pub start_width: &'a dyn Fn(&GripParams, &[Point]) -> f64,
    /// Parameter bounds.
    pub bounds: Bounds,
    /// DCD parameters of the loss.
    pub dcd: DcdParams,
    /// Loss weights (the paper: 0.5·EMD + 0.4·DCD + 0.1·CD).
    pub weights: LossWeights,
    /// The autodiff device the model lives on.
    pub device: &'a Device,
    /// The occupancy term, which replaces the 300-point loss where given.
    pub occupancy: Option<OccupancyTerm<'a>>,
}

/// Where a plan's time went (s), summed over its loss evaluations.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Timing {
    /// Loss evaluations.
    pub evaluations: usize,
    /// Rollout forward (graph builds and the network), with the loss.
    pub forward: f64,
    /// Backward pass.
    pub backward: f64,
    /// Everything else: L-BFGS's updates and line search bookkeeping, sampling.
    pub other: f64,
    /// The whole plan.
    pub total: f64,
}

impl Timing {
    /// Adds `o`'s evaluations and their forward and backward time.
    pub fn add(&mut self, o: &Timing) {
        self.evaluations += o.evaluations;
        self.forward += o.forward;
        self.backward += o.backward;
    }

    /// The mean time of an evaluation so far (zero before the first).
    pub fn mean(&self) -> Duration {
        if self.evaluations == 0 {
            return Duration::ZERO;
        }
        Duration::from_secs_f64((self.forward + self.backward) / self.evaluations as f64)
    }

    /// Ends the account of a plan begun at `t0`: the total, and the rest of it as `other`.
    pub fn close(&mut self, t0: Instant) {
        self.total = t0.elapsed().as_secs_f64();
        self.other = (self.total - self.forward - self.backward).max(0.0);
    }
}

/// The planner's loss of `state` to `goal` (what [`Problem::rest_loss`] is of its state).
pub fn goal_loss(
    state: &[Point],
    goal: &[Point],
    dcd: DcdParams,
    weights: LossWeights,
    device: &Device,
) -> Result<f64> {
    let s = points_tensor(state, device);
    let g = points_tensor(goal, device);
    let l = point_losses(&s, &g, dcd)
        .map_err(|e| PlanError::Input(e.to_string()))?
        .total(weights);
    scalar(&l)
}

impl Problem<'_> {
    /// The goal loss of the state as it is (no grip): what a grip has to improve on.
    pub fn rest_loss(&self) -> Result<f64> {
        match self.occupancy {
            Some(o) => Ok(o.carried.loss(self.state, self.state, o.goal)?.0),
            None => goal_loss(self.state, self.goal, self.dcd, self.weights, self.device),
        }
    }

    /// The nodes at the end of the grips `grips` (host copies `hosts`), each grip starting
    /// from the end of the one before, at rest.
    fn rollout_end(&self, grips: &[Tensor<1>], hosts: &[GripParams]) -> Result<Tensor<2>> {
        let mut now = points_tensor(self.state, self.device);
        let mut now_host = self.state.to_vec();
        for (i, (grip, host)) in grips.iter().zip(hosts).enumerate() {
            let sw = (self.start_width)(host, &now_host);
            let steps = finger_steps(grip, sw, &self.fingers, self.device)?;
            let preds = self
                .model
                .rollout(self.model.at_rest(&now), &steps, self.features.as_ref())
                .map_err(|e| PlanError::Input(e.to_string()))?;
            now = preds.into_iter().last().expect("a grip has steps");
            if i + 1 < grips.len() {
                now_host = to_points(&now).map_err(|e| PlanError::Input(e.to_string()))?;
            }
        }
        Ok(now)
    }

    /// The model's state at the end of grip `p`.
    pub fn predict(&self, p: &GripParams) -> Result<Vec<Point>> {
        self.predict_sequence(std::slice::from_ref(p))
    }

    /// The model's state at the end of the grips `seq`, one after another.
    pub fn predict_sequence(&self, seq: &[GripParams]) -> Result<Vec<Point>> {
        let grips: Vec<Tensor<1>> = seq.iter().map(|p| grip_tensor(p, self.device)).collect();
        to_points(&self.rollout_end(&grips, seq)?).map_err(|e| PlanError::Input(e.to_string()))
    }

    /// The goal loss of a state the model predicts (its nodes' positions).
    pub fn loss_of(&self, predicted: &[Point]) -> Result<f64> {
        match self.occupancy {
            Some(o) => Ok(o.carried.loss(self.state, predicted, o.goal)?.0),
            None => goal_loss(predicted, self.goal, self.dcd, self.weights, self.device),
        }
    }

    /// What a plan of the grips `seq` is judged by against not gripping ([`Problem::rest_loss`])
    /// and against other plans: the loss itself, or with the occupancy term the carried voxels
    /// put back on the grid ([`Carried::score`]), which a smooth moved surface does not bias.
    pub fn score(&self, seq: &[GripParams], timing: &mut Timing) -> Result<f64> {
        match self.occupancy {
            Some(o) => {
                let t = Instant::now();
                let end = self.predict_sequence(seq)?;
                timing.forward += t.elapsed().as_secs_f64();
                timing.evaluations += 1;
                o.carried.score(self.state, &end, o.goal)
            }
            None => Ok(self.loss(seq, false, timing)?.0),
        }
    }

    /// The goal loss after the grips `seq`, with its gradient in every grip's parameters
    /// (five a grip, in order) if `gradient`.
    pub fn loss(
        &self,
        seq: &[GripParams],
        gradient: bool,
        timing: &mut Timing,
    ) -> Result<(f64, Option<Vec<f64>>)> {
        if seq.is_empty() {
            return Err(PlanError::Input("no grip to score".into()));
        }
        let t = Instant::now();
        let grips: Vec<Tensor<1>> = seq
            .iter()
            .map(|p| {
                let g = grip_tensor(p, self.device);
                if gradient { g.require_grad() } else { g }
            })
            .collect();
        let end = self.rollout_end(&grips, seq)?;
        let (value, loss) = match self.occupancy {
            Some(o) => {
                let host = to_points(&end).map_err(|e| PlanError::Input(e.to_string()))?;
                let (value, d_end) = o.carried.loss(self.state, &host, o.goal)?;
                (
                    value,
                    gradient.then(|| surrogate(&end, &d_end, self.device)),
                )
            }
            None => {
                let goal = points_tensor(self.goal, self.device);
                let loss = point_losses(&end, &goal, self.dcd)
                    .map_err(|e| PlanError::Input(e.to_string()))?
                    .total(self.weights);
                (scalar(&loss)?, Some(loss))
            }
        };
        timing.forward += t.elapsed().as_secs_f64();
        timing.evaluations += 1;
        let Some(loss) = loss.filter(|_| gradient) else {
            return Ok((value, None));
        };
        let t = Instant::now();
        let grads = loss.backward();
        let mut out = Vec::with_capacity(5 * seq.len());
        for grip in &grips {
            let g: Vec<f32> = grip
                .grad(&grads)
                .map(|g| {
                    g.into_data()
                        .convert::<f32>()
                        .try_to_vec::<f32>()
                        .unwrap_or_default()
                })
                .unwrap_or_default();
            out.extend((0..5).map(|i| g.get(i).map_or(0.0, |&v| v as f64)));
        }
        timing.backward += t.elapsed().as_secs_f64();
        Ok((value, Some(out)))
    }
}

/// The occupancy term's value of voxel centres `voxels` as they are (a state's observed
/// occupancy), toward `goal`: what [`Problem::rest_loss`] is with the term.
pub fn occupancy_loss(voxels: &[Point], goal: &GoalVoxels) -> f64 {
    soft_iou_loss(voxels, 1, goal).0
}

fn grip_tensor(p: &GripParams, device: &Device) -> Tensor<1> {
    let v: Vec<f32> = p.iter().map(|&x| x as f32).collect();
    Tensor::from_data(TensorData::new(v, [5]), device)
}

fn scalar(t: &Tensor<1>) -> Result<f64> {
    clayform_dynamics::train::scalar(t).map_err(|e| PlanError::Input(e.to_string()))
}

/// Free variables, their normalised loss and its gradient.
type Evaluated = (Vec<f64>, f64, Vec<f64>);

/// The best sequence seen and its loss.
type Best = Option<(f64, Vec<GripParams>)>;

/// The objective argmin sees: the normalised loss of the free variables (five a grip). Cost
/// and gradient come from one forward and backward pass, cached for the line search's paired
/// calls.
struct Objective<'p, 'a> {
    problem: &'p Problem<'a>,
    scale: f64,
    cache: RefCell<Option<Evaluated>>,
    // Outside the objective, which the executor owns and does not return from a failed run.
    timing: &'p RefCell<Timing>,
    best: &'p RefCell<Best>,
    /// No evaluation starts that would end after this, by the mean of this run's evaluations
    /// so far: a line search may need many, and argmin's own timeout is checked only between
    /// iterations.
    deadline: Instant,
}

/// The error an evaluation past the deadline ends the run with.
const BUDGET_SPENT: &str = "planning budget spent";

impl Objective<'_, '_> {
    fn eval(&self, u: &[f64]) -> std::result::Result<(f64, Vec<f64>), argmin::core::Error> {
        if let Some((cu, c, g)) = &*self.cache.borrow()
            && cu.as_slice() == u
        {
            return Ok((*c, g.clone()));
        }
        let mut timing = self.timing.borrow_mut();
        if self.best.borrow().is_some() && Instant::now() + timing.mean() >= self.deadline {
            return Err(argmin::core::Error::msg(BUDGET_SPENT));
        }
        let (seq, dp): (Vec<GripParams>, Vec<GripParams>) = u
            .chunks(5)
            .map(|c| self.problem.bounds.params_of(c))
            .unzip();
        let (value, grad) = self
            .problem
            .loss(&seq, true, &mut timing)
            .map_err(|e| argmin::core::Error::msg(e.to_string()))?;
        let grad = grad.expect("asked for");
        let c = value / self.scale;
        let g: Vec<f64> = (0..u.len())
            .map(|i| grad[i] * dp[i / 5][i % 5] / self.scale)
            .collect();
        let mut best = self.best.borrow_mut();
        if c.is_finite() && best.as_ref().is_none_or(|(b, _)| value < *b) {
            *best = Some((value, seq));
        }
        *self.cache.borrow_mut() = Some((u.to_vec(), c, g.clone()));
        Ok((c, g))
    }
}

impl CostFunction for Objective<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, u: &Vec<f64>) -> std::result::Result<f64, argmin::core::Error> {
        Ok(self.eval(u)?.0)
    }
}

impl Gradient for Objective<'_, '_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, u: &Vec<f64>) -> std::result::Result<Vec<f64>, argmin::core::Error> {
        Ok(self.eval(u)?.1)
    }
}

/// A refined sequence of grips.
#[derive(Clone, Debug, PartialEq)]
pub struct Refined {
    /// The best parameters seen, a grip each.
    pub sequence: Vec<GripParams>,
    /// Their goal loss.
    pub loss: f64,
    /// L-BFGS iterations run.
    pub iterations: u64,
    /// Where the time went.
    pub timing: Timing,
}

/// L-BFGS from the grips `start` for at most `iterations` iterations or until `deadline`,
/// through the chained rollouts of `problem`; the best parameters any evaluation saw (the line
/// search may end on a worse one). `rest_loss` is `problem`'s [`Problem::rest_loss`], which
/// scales the objective: the caller computes it once for all its starts (and its stop rule).
pub fn refine(
    problem: &Problem<'_>,
    start: &[GripParams],
    rest_loss: f64,
    iterations: u64,
    deadline: Instant,
) -> Result<Refined> {
    if start.is_empty() {
        return Err(PlanError::Input("a start of no grips".into()));
    }
    let t0 = Instant::now();
    let scale = rest_loss.max(1e-9);
    let timing = RefCell::new(Timing::default());
    let best = RefCell::new(None);
    let objective = Objective {
        problem,
        scale,
        cache: RefCell::new(None),
        timing: &timing,
        best: &best,
        deadline,
    };
    let init: Vec<f64> = start
        .iter()
        .flat_map(|p| problem.bounds.free_of(&problem.bounds.clamp(*p)))
        .collect();
    let left = deadline.saturating_duration_since(Instant::now());
    // The start's own loss first: a deadline that leaves no time still returns a plan.
    objective
        .eval(&init)
        .map_err(|e| PlanError::Input(e.to_string()))?;
    let mut iters = 0;
    if iterations > 0 && left > Duration::from_millis(1) {
        let solver = LBFGS::new(MoreThuenteLineSearch::new(), 5);
        let run = Executor::new(objective, solver)
            .configure(|s| s.param(init).max_iters(iterations))
            .timeout(left)
            .run();
        match run {
            Ok(r) => iters = r.state().get_iter(),
            // The budget spent, or a failed line search (a flat or kinked loss), ends the run,
            // not the plan: the best grip so far stands.
            Err(_) if best.borrow().is_some() => {}
            Err(e) => return Err(PlanError::Input(format!("L-BFGS: {e}"))),
        }
    }
    let (loss, sequence) = best.into_inner().expect("the start was evaluated");
    let mut timing = timing.into_inner();
    timing.close(t0);
    Ok(Refined {
        sequence,
        loss,
        iterations: iters,
        timing,
    })
}

/// How to plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanOptions {
    /// L-BFGS iterations per start.
    pub iterations: u64,
    /// Seconds for the whole plan (all starts).
    pub budget: f64,
}

/// A plan: the grips to make, of which the loop executes the first.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The first grip.
    pub grip: GripParams,
    /// Every grip of the plan, the first first.
    pub sequence: Vec<GripParams>,
    /// Its predicted goal loss after the whole sequence ([`Problem::score`]).
    pub loss: f64,
    /// The goal loss of not gripping.
    pub rest_loss: f64,
    /// Starts refined.
    pub starts: usize,
    /// Where the time went.
    pub timing: Timing,
}

/// Refines each of `starts` (sequences of grips, all of one length) in turn, each with an
/// equal share of what is left of the budget, and keeps the best by [`Problem::score`] (the
/// plan's `loss`). `rest_loss`: `problem`'s [`Problem::rest_loss`], as for [`refine`].
pub fn plan(
    problem: &Problem<'_>,
    rest_loss: f64,
    starts: &[Vec<GripParams>],
    opts: PlanOptions,
) -> Result<Plan> {
    if starts.is_empty() || starts.iter().any(Vec::is_empty) {
        return Err(PlanError::Input("no start to plan from".into()));
    }
    let t0 = Instant::now();
    let end = t0 + Duration::from_secs_f64(opts.budget.max(0.0));
    let mut best: Option<Refined> = None;
    let mut timing = Timing::default();
    for (i, s) in starts.iter().enumerate() {
        let now = Instant::now();
        let share = end.saturating_duration_since(now) / (starts.len() - i) as u32;
        let mut r = refine(problem, s, rest_loss, opts.iterations, now + share)?;
        timing.add(&r.timing);
        if problem.occupancy.is_some() {
            r.loss = problem.score(&r.sequence, &mut timing)?;
        }
        if best.as_ref().is_none_or(|b| r.loss < b.loss) {
            best = Some(r);
        }
    }
    let best = best.expect("at least one start");
    timing.close(t0);
    Ok(Plan {
        grip: best.sequence[0],
        sequence: best.sequence,
        loss: best.loss,
        rest_loss,
        starts: starts.len(),
        timing,
    })
}

/// A coordinate search on `problem`'s [`Problem::score`] around the first grip of `plan`
/// (the rest of its sequence kept), for at most four rounds or until `deadline`: each axis in
/// turn one step up and down, a better score kept, the steps halved after a round that kept
/// none. The score a plan is judged by is a threshold of the carried voxels, flat between
/// cells, which a gradient does not see; `problem` may carry more nodes than the one the plan
/// was refined through.
pub fn polish(problem: &Problem<'_>, plan: &Plan, deadline: Instant) -> Result<Plan> {
    let t0 = Instant::now();
    let mut timing = plan.timing;
    let mut seq = plan.sequence.clone();
    seq[0] = problem.bounds.clamp(seq[0]);
    let mut best = problem.score(&seq, &mut timing)?;
    // Height, width, angle, centre: the finger depth and squeeze first, where the plans erred.
    let mut steps = [(2usize, 2e-3), (4, 3e-3), (3, 0.08), (0, 2e-3), (1, 2e-3)];
    'rounds: for _ in 0..4 {
        let mut kept = false;
        for (axis, step) in &mut steps {
            for sign in [1.0, -1.0] {
                if Instant::now() >= deadline {
                    break 'rounds;
                }
                let mut trial = seq.clone();
                trial[0][*axis] += sign * *step;
                trial[0] = problem.bounds.clamp(trial[0]);
                if trial[0] == seq[0] {
                    continue;
                }
                let s = problem.score(&trial, &mut timing)?;
                if s < best {
                    (best, seq, kept) = (s, trial, true);
                    break;
                }
            }
        }
        if !kept {
            for (_, step) in &mut steps {
                *step *= 0.5;
            }
        }
    }
    timing.total += t0.elapsed().as_secs_f64();
    timing.other = (timing.total - timing.forward - timing.backward).max(0.0);
    Ok(Plan {
        grip: seq[0],
        sequence: seq,
        loss: best,
        rest_loss: plan.rest_loss,
        starts: plan.starts,
        timing,
    })
}

/// RoboCraft's cross-entropy search: `samples` sequences of `grips` grips a round from a
/// Gaussian (clamped to the bounds), the best `elite` refit it, `rounds` times; forward passes
/// only.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cem {
    /// The first round's mean, the same for every grip of a sequence.
    pub mean: GripParams,
    /// The first round's standard deviation per parameter.
    pub spread: GripParams,
    /// Grips a sequence (RoboCraft plans two ahead).
    pub grips: usize,
    /// Sequences sampled a round.
    pub samples: usize,
    /// The best kept to refit.
    pub elite: usize,
    /// Rounds.
    pub rounds: usize,
}

/// Runs the search of `c` on `problem`; the best sequence seen and its loss. No sample starts
/// that would end after `deadline` (by the mean of the samples so far), but the first is
/// always scored; the round it cuts short is refitted from what it scored.
pub fn cem(
    problem: &Problem<'_>,
    c: Cem,
    deadline: Instant,
    rng: &mut impl rand::Rng,
    timing: &mut Timing,
) -> Result<(Vec<GripParams>, f64)> {
    let n = c.grips.max(1);
    let mut mean = vec![problem.bounds.clamp(c.mean); n];
    let mut spread = vec![c.spread; n];
    let mut best: Option<(Vec<GripParams>, f64)> = None;
    let first = timing.evaluations;
    let mut spent = false;
    for _ in 0..c.rounds.max(1) {
        let mut scored = Vec::with_capacity(c.samples);
        for _ in 0..c.samples.max(1) {
            if timing.evaluations > first && Instant::now() + timing.mean() >= deadline {
                spent = true;
                break;
            }
            let seq: Vec<GripParams> = (0..n)
                .map(|g| {
                    let p = std::array::from_fn(|i| mean[g][i] + spread[g][i] * gaussian(rng));
                    problem.bounds.clamp(p)
                })
                .collect();
            let (l, _) = problem.loss(&seq, false, timing)?;
            if l.is_finite() {
                scored.push((seq, l));
            }
        }
        scored.sort_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((p, l)) = scored.first()
            && best.as_ref().is_none_or(|(_, b)| l < b)
        {
            best = Some((p.clone(), *l));
        }
        let top = &scored[..c.elite.clamp(1, scored.len().max(1)).min(scored.len())];
        if top.is_empty() {
            break;
        }
        for g in 0..n {
            for i in 0..5 {
                let column: Vec<f64> = top.iter().map(|(p, _)| p[g][i]).collect();
                let (m, s) = clayform_geom::math::mean_std(&column);
                mean[g][i] = m;
                spread[g][i] = s.max(1e-4);
            }
        }
        if spent {
            break;
        }
    }
    best.ok_or_else(|| PlanError::Input("every sampled grip had a non-finite loss".into()))
}

/// A standard normal draw (Box–Muller).
fn gaussian(rng: &mut impl rand::Rng) -> f64 {
    let u1: f64 = rng.gen_range(f64::EPSILON..1.0);
    let u2: f64 = rng.gen_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_evaluation_time() {
        assert_eq!(Timing::default().mean(), Duration::ZERO);
        let t = Timing {
            evaluations: 4,
            forward: 0.3,
            backward: 0.1,
            ..Timing::default()
        };
        assert!((t.mean().as_secs_f64() - 0.1).abs() < 1e-12);
    }
}
