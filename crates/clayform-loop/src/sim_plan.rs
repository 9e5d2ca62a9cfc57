//! The `sim` planner: MPC with the simulator itself as the model, on a copy of the true state —
//! the shape-based starts scored, then a cross-entropy search around the best, each candidate
//! grip simulated to its end and scored by the sampling-free occupancy IoU to the goal. It
//! separates what the learned model costs from what the search costs. In simulation only.

use std::time::Instant;

use clayform_geom::{GridSpec, Point, farthest_points};
use clayform_plan::mpc::{Bounds, GripParams, Timing};
use clayform_robot::sim::SimWorld;
use clayform_sim::{Grip, Scene};
use rand::Rng;

use crate::K;
use crate::goal::particle_volume;
use crate::scores::{occupancy, shape_scores};
use crate::search::{bounds, executable, starts};

/// What the planner chose.
#[derive(Clone, Debug)]
pub struct SimPlan {
    /// The grip (executable as it is).
    pub grip: Grip,
    /// 1 − the occupancy IoU after it, exactly (the simulator is the world).
    pub loss: f64,
    /// 1 − the IoU of not gripping.
    pub rest_loss: f64,
    /// Whether it beats not gripping.
    pub improves: bool,
    /// Candidates simulated.
    pub evaluations: usize,
    /// Where the time went.
    pub timing: Timing,
}

/// Candidates of one CEM round.
const SAMPLES: usize = 4;

/// Plans grip `index` on `world`'s true state toward `goal` (points and occupancy) within
/// `budget` seconds: no candidate starts that would end past it by the mean so far, but the
/// first start is always scored. `n_starts` shape-based starts, then CEM rounds around the
/// best (the spread shrinking by 0.7 a round).
#[allow(clippy::too_many_arguments)]
pub fn plan(
    world: &SimWorld,
    scene: &Scene,
    goal: &[Point],
    goal_occupancy: &[u8],
    min_gap: f64,
    n_starts: usize,
    budget: f64,
    index: usize,
    rng: &mut impl Rng,
) -> anyhow::Result<SimPlan> {
    let t0 = Instant::now();
    let spec = GridSpec::occupancy();
    let cell = world.renderer().config().surface_cell;
    let volume = particle_volume(scene);
    let particles = world.sim.particles();
    let state = farthest_points(&particles, K)?;
    let b: Bounds = bounds(scene, &state, min_gap);
    let iou_of =
        |p: &[Point]| shape_scores(&occupancy(p, volume, cell), goal_occupancy, &spec).iou_2mm;
    let rest = iou_of(&particles);
    let mut best: Option<(f64, Grip)> = None;
    let mut evaluations = 0usize;
    let mut spent = 0.0;
    let mut timing = Timing::default();
    let score = |p: GripParams,
                 best: &mut Option<(f64, Grip)>,
                 evaluations: &mut usize,
                 spent: &mut f64|
     -> anyhow::Result<bool> {
        let elapsed = t0.elapsed().as_secs_f64();
        let mean = if *evaluations > 0 {
            *spent / *evaluations as f64
        } else {
            0.0
        };
        if *evaluations > 0 && elapsed + mean > budget {
            return Ok(false);
        }
        let Ok(grip) = executable(scene, &particles, &state, b.clamp(p), index) else {
            return Ok(true);
        };
        let t = Instant::now();
        let mut copy = world.sim.clone();
        // The callback never stops the grip.
        let _ = copy.execute_grip(&grip, index, &mut |_| std::ops::ControlFlow::Continue(()))?;
        let iou = iou_of(&copy.particles());
        *spent += t.elapsed().as_secs_f64();
        *evaluations += 1;
        if best.as_ref().is_none_or(|(s, _)| iou > *s) {
            *best = Some((iou, grip));
        }
        Ok(true)
    };
    let first = starts(&scene.fingers, &state, goal, &b, n_starts, false, rng)?;
    for p in first {
        if !score(p, &mut best, &mut evaluations, &mut spent)? {
            break;
        }
    }
    let mut spread = [
        0.15 * (b.hi[0] - b.lo[0]),
        0.15 * (b.hi[1] - b.lo[1]),
        0.15 * (b.hi[2] - b.lo[2]),
        0.3,
        0.15 * (b.hi[4] - b.lo[4]),
    ];
    'search: while let Some((_, g)) = best {
        let centre = g.to_array();
        for _ in 0..SAMPLES {
            let p: GripParams = std::array::from_fn(|i| {
                // A sum of two uniforms: a cheap, bounded bell around the best.
                centre[i] + spread[i] * (rng.gen_range(-1.0..1.0) + rng.gen_range(-1.0..1.0))
            });
            if !score(p, &mut best, &mut evaluations, &mut spent)? {
                break 'search;
            }
        }
        spread = spread.map(|s| 0.7 * s);
    }
    timing.evaluations = evaluations;
    timing.forward = spent;
    timing.close(t0);
    let (iou, grip) = best.ok_or_else(|| {
        anyhow::anyhow!(
            "grip {}: the sim planner found no executable grip",
            index + 1
        )
    })?;
    Ok(SimPlan {
        grip,
        loss: 1.0 - iou,
        rest_loss: 1.0 - rest,
        improves: iou > rest,
        evaluations,
        timing,
    })
}
