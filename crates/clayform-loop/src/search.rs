//! The planner's search over grips `[x, y, z, rz, l]`: the bounds it searches, the imprint
//! planner, the starts L-BFGS refines from (the shape-based initialization, a grip drawn from
//! the training distribution, and sequences of them for a horizon), RoboCraft's sampling
//! planner, and the executable grip nearest a plan.

use std::time::Instant;

use clayform_data::GenerateConfig;
use clayform_data::sample::sample_grip;
use clayform_geom::Point;
use clayform_plan::imprint::{FingerShape, Imprint, ImprintParams};
use clayform_plan::init::{InitParams, InitialGrip, around_centre, shape_based_candidates};
use clayform_plan::mpc::{Bounds, Cem, GripParams, Plan, Problem, Timing, cem, refine};
use clayform_plan::occupancy::GoalVoxels;
use clayform_sim::{Grip, Scene};
use rand::Rng;

use crate::LoopConfig;

/// The bounds the planner searches: the centre over the object's footprint, the finger tips
/// at 5–40 % of its height (the range the model was trained on), the fingers from `min_gap`
/// apart to 60 % of the open width.
pub fn bounds(scene: &Scene, state: &[Point], min_gap: f64) -> Bounds {
    let (lo, hi) = clayform_geom::math::bounds(state);
    let floor = scene.floor_z();
    let h = (hi[2] - floor).max(0.005);
    let half = 0.5 * scene.fingers.length;
    Bounds {
        lo: [
            lo[0],
            lo[1],
            floor + 0.05 * h + half,
            0.0,
            2.0 * scene.fingers.radius + min_gap,
        ],
        hi: [
            hi[0],
            hi[1],
            floor + 0.4 * h + half,
            0.0,
            scene.fingers.open_width * 0.6,
        ],
    }
}

/// The starts of the MPC: the shape-based initialization and variations of it (or random
/// grips with `random`).
///
/// Where most of the material outside the goal lies beside it (a letter cut from a slab),
/// the paper's slabs: their lines, z the middle of the bounds (the grips squeeze the whole
/// height), then variations of the first (squeezed harder and softer, turned a little).
/// Where most of it lies on top of the goal (a stamp's rim over its lower layer), the grip
/// across the goal's centre ([`around_centre`]): the finger tips a radius under the goal's
/// top below that material, where the rounded tip reaches its full width, then variations
/// of it (squeezed harder, the tips higher by half a radius, squeezed softer, the tips
/// lower). The slabs' lines are not offered there: they only line up at 0° and 90° on a
/// centred goal, and the model cannot tell a pinch across a fresh strip of the rim from one
/// across a strip already pinched (docs/HISTORY.md, "Two-layer stamp").
pub fn starts(
    fingers: &clayform_sim::scene::Fingers,
    state: &[Point],
    goal: &[Point],
    b: &Bounds,
    n: usize,
    random: bool,
    rng: &mut impl Rng,
) -> anyhow::Result<Vec<GripParams>> {
    let draw = |rng: &mut dyn rand::RngCore| -> GripParams {
        std::array::from_fn(|i| {
            if i == 3 {
                rng.gen_range(0.0..std::f64::consts::PI)
            } else {
                rng.gen_range(b.lo[i]..=b.hi[i])
            }
        })
    };
    if random {
        return Ok((0..n.max(1)).map(|_| draw(rng)).collect());
    }
    let params = InitParams {
        m: 4,
        near: 0.004,
        min_width: b.lo[4],
    };
    let mut out: Vec<GripParams> = Vec::new();
    if let Some(c) = around_centre(state, goal, params)?
        && c.above > 0.5
    {
        let g = c.grip;
        let z = c.tip - fingers.radius + 0.5 * fingers.length;
        let dz = 0.5 * fingers.radius;
        for (z, l) in [
            (z, g.l),
            (z, 0.8 * g.l),
            (z + dz, g.l),
            (z, 1.25 * g.l),
            (z - dz, g.l),
        ] {
            out.push(b.clamp([g.centre.x, g.centre.y, z, g.rz, l]));
        }
    } else {
        let init = shape_based_candidates(state, goal, params)?;
        let Some(first) = init.first() else {
            return Ok((0..n.max(1)).map(|_| draw(rng)).collect());
        };
        let mid_z = 0.5 * (b.lo[2] + b.hi[2]);
        let start = |g: &InitialGrip| b.clamp([g.centre.x, g.centre.y, mid_z, g.rz, g.l]);
        let base = start(first);
        out.extend(init.iter().map(start));
        let tweaks = [(0.0, 0.7), (0.0, 1.4), (0.3, 1.0), (-0.3, 1.0)];
        for &(drz, sl) in &tweaks {
            out.push(b.clamp([base[0], base[1], base[2], base[3] + drz, base[4] * sl]));
        }
    }
    out.truncate(n.max(1));
    Ok(out)
}

/// Tries a grip of [`drawn_start`] gets to meet the state on both sides (the datasets' number
/// is 500; the observed state is met by most).
const DRAW_TRIES: usize = 50;

/// The best by `problem`'s score ([`Problem::score`]) of `draws` grips drawn on its state from
/// the distribution the model was trained on (`generate`, as the datasets draw them:
/// [`sample_grip`]), no draw scored that would end after `deadline` (by the mean of those
/// before; the first always is); `None` where no draw meets the state on both sides. Once a
/// first grip has moved most of the material, the shape-based lines squeeze too hard or in the
/// wrong place, and L-BFGS from them can end on grips that touch almost nothing, while the
/// goal's own next grips score below not gripping (docs/HISTORY.md, "The later grips, as the
/// L-BFGS planner met them"): a draw that lands near such a grip gives L-BFGS a start in its
/// basin.
pub fn drawn_start(
    problem: &Problem<'_>,
    scene: &Scene,
    generate: &GenerateConfig,
    draws: usize,
    deadline: Instant,
    rng: &mut impl Rng,
    timing: &mut Timing,
) -> anyhow::Result<Option<GripParams>> {
    let mut best: Option<(f64, GripParams)> = None;
    let first = timing.evaluations;
    for _ in 0..draws {
        if timing.evaluations > first && Instant::now() + timing.mean() >= deadline {
            break;
        }
        let Some(g) = sample_grip(rng, problem.state, scene, generate, DRAW_TRIES) else {
            continue;
        };
        let p = problem.bounds.clamp(g.to_array());
        let score = problem.score(&[p], timing)?;
        if best.is_none_or(|(b, _)| score < b) {
            best = Some((score, p));
        }
    }
    Ok(best.map(|(_, p)| p))
}

/// Grips drawn from the training distribution as seeds of the imprint search, beside the
/// shape-based starts: scoring one costs a pass over the voxels (≈ 0.04 ms).
const IMPRINT_DRAWS: usize = 300;

/// Seeds of the imprint search climbed.
const IMPRINT_CLIMBS: usize = 8;

/// Centres closer than this are one imprint grip unless turned apart (m).
const IMPRINT_APART: f64 = 0.01;

/// The shape of `fingers` as the imprint search takes it: vertical capsules of their radius
/// and length.
pub fn finger_shape(fingers: &clayform_sim::scene::Fingers) -> FingerShape {
    FingerShape {
        radius: fingers.radius,
        half_axis: 0.5 * fingers.length - fingers.radius,
    }
}

/// The `count` best grips of the imprint search ([`Imprint::search`]) on the voxels `voxels`
/// of a state whose nodes are `state`, toward the goal's occupancy `goal`: the grips whose
/// fingers would sweep the material the goal lacks, where the goal's notches show them; none
/// that sweeps more the goal has than it lacks. Its seeds are the shape-based starts toward
/// the goal's points `goal_points` and grips drawn from `generate`'s distribution. The grips
/// that made a reachable goal left their notches in it: on the benchmark's one-grip goals the
/// search lands within 2.2 mm of the goal's grip along its line, 0.8 mm otherwise and 0.01 rad
/// (docs/RESULTS.md, "The imprint search").
#[allow(clippy::too_many_arguments)]
pub fn imprint_grips(
    scene: &Scene,
    generate: &GenerateConfig,
    state: &[Point],
    voxels: &[Point],
    goal_points: &[Point],
    goal: &GoalVoxels,
    b: &Bounds,
    count: usize,
    rng: &mut impl Rng,
) -> anyhow::Result<Vec<GripParams>> {
    if count == 0 || voxels.is_empty() {
        return Ok(Vec::new());
    }
    let f = &scene.fingers;
    let imprint = Imprint::new(voxels, goal, finger_shape(f), ImprintParams::default());
    let mut seeds = starts(f, state, goal_points, b, 8, false, rng)?;
    seeds.extend(
        (0..IMPRINT_DRAWS)
            .filter_map(|_| sample_grip(rng, state, scene, generate, DRAW_TRIES))
            .map(|g| g.to_array()),
    );
    Ok(imprint
        .search(&seeds, b, IMPRINT_CLIMBS, count, IMPRINT_APART)
        .into_iter()
        .filter(|(_, s)| *s > 0.0)
        .map(|(p, _)| p)
        .collect())
}

/// The imprint planner ([`crate::Init::Imprint`]): the `count` best grips of the imprint
/// search on the observed occupancy `occupancy` ([`imprint_grips`]), each scored by the model
/// ([`Problem::score`]) as it is, the best the plan. With `horizon` 2 or more each is scored
/// with the grips after it, each the imprint search's best on the voxels the model carries to
/// the end of the grips before ([`Carried::put_back`](clayform_plan::occupancy::Carried::put_back)),
/// and the sequence's score decides. Not refined: the model's score places a grip less
/// precisely than the goal's notches do (L-BFGS and the polish from these grips moved the
/// benchmark's one-grip plans 1–2 mm off and closed less of their gap; docs/RESULTS.md).
/// `None` without the occupancy term or the observation's occupancy, or where no grip's
/// imprint fits the goal.
#[allow(clippy::too_many_arguments)]
pub fn imprint_plan(
    problem: &Problem<'_>,
    rest_loss: f64,
    scene: &Scene,
    generate: &GenerateConfig,
    occupancy: Option<&[u8]>,
    count: usize,
    horizon: usize,
    rng: &mut impl Rng,
) -> anyhow::Result<Option<Plan>> {
    let t0 = Instant::now();
    let (Some(term), Some(occupancy)) = (problem.occupancy, occupancy) else {
        return Ok(None);
    };
    let voxels = crate::voxel_centres(occupancy);
    let b = &problem.bounds;
    let firsts = imprint_grips(
        scene,
        generate,
        problem.state,
        &voxels,
        problem.goal,
        term.goal,
        b,
        count,
        rng,
    )?;
    let mut timing = Timing::default();
    let mut best: Option<(f64, Vec<GripParams>)> = None;
    for first in &firsts {
        let mut seq = vec![*first];
        while seq.len() < horizon {
            let nodes = problem.predict_sequence(&seq)?;
            let after = term
                .carried
                .put_back(problem.state, &nodes, term.goal.spec())?;
            let next = imprint_grips(
                scene,
                generate,
                &nodes,
                &after,
                problem.goal,
                term.goal,
                b,
                1,
                rng,
            )?;
            let Some(next) = next.first() else { break };
            seq.push(*next);
        }
        let score = problem.score(&seq, &mut timing)?;
        if best.as_ref().is_none_or(|(s, _)| score < *s) {
            best = Some((score, seq));
        }
    }
    timing.close(t0);
    Ok(best.map(|(loss, sequence)| Plan {
        grip: sequence[0],
        sequence,
        loss,
        rest_loss,
        starts: firsts.len(),
        timing,
    }))
}

/// The grip of parameters `p`, its centre pulled toward the object's (in tenths of the way)
/// until the gripper can execute it: an off-centre grip across a long diagonal opens the
/// fingers wider than the open width, and that can put a finger outside the workspace, which
/// the model knows nothing about.
pub fn executable(
    scene: &Scene,
    particles: &[Point],
    state: &[Point],
    p: GripParams,
    index: usize,
) -> anyhow::Result<Grip> {
    let c = clayform_geom::math::centroid(state).unwrap_or_else(Point::origin);
    let (cx, cy) = (c.x, c.y);
    let mut last = None;
    for t in 0..=10 {
        let f = t as f64 / 10.0;
        let grip = Grip {
            x: p[0] + f * (cx - p[0]),
            y: p[1] + f * (cy - p[1]),
            z: p[2],
            rz: p[3].rem_euclid(std::f64::consts::PI),
            l: p[4],
        };
        let width = grip.start_width(scene, particles);
        match grip
            .check(scene, index)
            .and_then(|_| grip.check_start_width(scene, width, index))
        {
            Ok(()) => return Ok(grip),
            Err(e) => last = Some(e),
        }
    }
    Err(anyhow::anyhow!(
        "grip {}: no executable grip near the plan: {}",
        index + 1,
        last.expect("tried")
    ))
}

/// Grips RoboCraft's planner plans ahead (its paper: two of the five of a task).
pub const ROBOCRAFT_HORIZON: usize = 2;

/// RoboCraft's planner: sampling and CEM over the whole box, `horizon` grips a sample, then a
/// gradient refinement of the best sample, in the same budget.
#[allow(clippy::too_many_arguments)]
pub(crate) fn robocraft_plan(
    problem: &Problem<'_>,
    rest_loss: f64,
    b: &Bounds,
    cfg: &LoopConfig,
    horizon: usize,
    t0: Instant,
    rng: &mut impl Rng,
) -> anyhow::Result<Plan> {
    let mut timing = Timing::default();
    let end = t0 + std::time::Duration::from_secs_f64(cfg.plan_budget);
    let mean = [
        0.5 * (b.lo[0] + b.hi[0]),
        0.5 * (b.lo[1] + b.hi[1]),
        0.5 * (b.lo[2] + b.hi[2]),
        std::f64::consts::FRAC_PI_2,
        0.5 * (b.lo[4] + b.hi[4]),
    ];
    let spread = [
        0.35 * (b.hi[0] - b.lo[0]),
        0.35 * (b.hi[1] - b.lo[1]),
        0.35 * (b.hi[2] - b.lo[2]),
        1.0,
        0.35 * (b.hi[4] - b.lo[4]),
    ];
    let search = Cem {
        mean,
        spread,
        grips: horizon,
        samples: 16,
        elite: 4,
        rounds: 2,
    };
    let (best, _) = cem(problem, search, end, rng, &mut timing)?;
    let r = refine(problem, &best, rest_loss, cfg.iterations, end)?;
    timing.add(&r.timing);
    timing.close(t0);
    Ok(Plan {
        grip: r.sequence[0],
        sequence: r.sequence,
        loss: r.loss,
        rest_loss,
        starts: 1,
        timing,
    })
}

/// Each of `starts` as the first grip of a sequence of `horizon`: every later grip the
/// shape-based initialization's first start from the model's state after the grips before it
/// (a random grip with `random`).
pub(crate) fn sequences(
    problem: &Problem<'_>,
    starts: Vec<GripParams>,
    horizon: usize,
    fingers: &clayform_sim::scene::Fingers,
    random: bool,
    rng: &mut impl Rng,
) -> anyhow::Result<Vec<Vec<GripParams>>> {
    starts
        .into_iter()
        .map(|first| {
            let mut seq = vec![first];
            while seq.len() < horizon {
                let predicted = problem.predict_sequence(&seq)?;
                let next = crate::search::starts(
                    fingers,
                    &predicted,
                    problem.goal,
                    &problem.bounds,
                    1,
                    random,
                    rng,
                )?;
                seq.push(next[0]);
            }
            Ok(seq)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Device;
    use clayform_dynamics::{Dynamics, DynamicsConfig, Variant};
    use clayform_geom::metrics::{DcdParams, LossWeights};
    use clayform_plan::mpc::OccupancyTerm;
    use clayform_plan::occupancy::Carried;
    use rand::SeedableRng;

    /// The tabletop scene and its `[generate]`.
    fn tabletop() -> (Scene, GenerateConfig) {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/tabletop.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        (
            Scene::from_toml(&text, &path).unwrap(),
            GenerateConfig::from_toml(&text, &path).unwrap(),
        )
    }

    /// 300 nodes on a lattice in a 60 mm square block `height` tall on the plane at `floor`.
    fn block_nodes(floor: f64, height: f64) -> Vec<Point> {
        let at = |n: usize, size: f64| size * ((n as f64 + 0.5) / 10.0 - 0.5);
        (0..300)
            .map(|n| {
                let (i, j, k) = (n / 30, n / 3 % 10, n % 3);
                Point::new(
                    at(i, 0.06),
                    at(j, 0.06),
                    floor + height * (k as f64 + 0.5) / 3.0,
                )
            })
            .collect()
    }

    /// The drawn start is the best of the draws by the score: with the goal the model's own
    /// prediction for one of them (the paper's loss, which is 0 there), the same draws give
    /// that grip back, and each draw is scored once.
    #[test]
    fn the_drawn_start_is_the_draw_that_made_the_goal() {
        let (scene, generate) = tabletop();
        let state = block_nodes(scene.floor_z(), 0.024);
        let device = Device::flex().autodiff();
        // A fresh network predicts no motion: the rollout is the solid fingers' push alone.
        let model = Dynamics::new(DynamicsConfig::new(Variant::NoCnn, 16), &device);
        let start_width = |p: &GripParams, s: &[Point]| Grip::from_array(*p).start_width(&scene, s);
        let b = bounds(&scene, &state, generate.min_gap);
        let mut problem = Problem {
            model: &model,
            state: &state,
            features: None,
            goal: &state,
            fingers: crate::finger_model(&scene, &model),
            start_width: &start_width,
            bounds: b,
            dcd: DcdParams {
                alpha: 6378.0,
                lambda: 0.5,
            },
            weights: LossWeights::PAPER,
            device: &device,
            occupancy: None,
        };
        let draws = 6;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let drawn: Vec<GripParams> = (0..draws)
            .filter_map(|_| sample_grip(&mut rng, &state, &scene, &generate, DRAW_TRIES))
            .map(|g| b.clamp(g.to_array()))
            .collect();
        assert_eq!(drawn.len(), draws, "every draw meets the block");
        let goal = problem.predict(&drawn[3]).unwrap();
        assert_ne!(goal, state, "the goal's grip moves the block");
        problem.goal = &goal;
        let mut timing = Timing::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let later = Instant::now() + std::time::Duration::from_secs(600);
        let got = drawn_start(
            &problem,
            &scene,
            &generate,
            draws,
            later,
            &mut rng,
            &mut timing,
        )
        .unwrap();
        assert_eq!(got, Some(drawn[3]));
        assert_eq!(timing.evaluations, draws);
    }

    /// A block with the notches of a grip cut into its goal (the finger narrowed by the
    /// imprint's spring-back, its floor lifted, as the material keeps them): the imprint plan
    /// makes that grip, to within a millimetre and 0.03 rad, from the shape-based starts and
    /// the draws alone.
    #[test]
    fn the_imprint_plan_makes_the_grip_whose_notches_the_goal_has() {
        let (scene, generate) = tabletop();
        let floor = scene.floor_z();
        let spec = clayform_geom::GridSpec::occupancy();
        let height = 0.024;
        let block =
            |c: &Point| c.x.abs() < 0.03 && c.y.abs() < 0.03 && c.z > floor && c.z < floor + height;
        let f = &scene.fingers;
        let tip = floor + 0.25 * height;
        let truth: GripParams = [0.004, -0.003, tip + 0.5 * f.length, 0.4, 0.03];
        let notch = ImprintParams::default();
        let r = f.radius - notch.spring_back;
        let low = tip + notch.lift + r;
        let swept = |c: &Point| {
            let (sn, cs) = truth[3].sin_cos();
            let (dx, dy) = (c.x - truth[0], c.y - truth[1]);
            let short = (0.5 * truth[4] - (dx * cs + dy * sn).abs()).max(0.0);
            let across = -dx * sn + dy * cs;
            let below = (low - c.z).max(0.0);
            (short * short + across * across + below * below).sqrt() <= r
        };
        let observed: Vec<u8> = spec.centres().map(|c| u8::from(block(&c))).collect();
        let goal: Vec<u8> = spec
            .centres()
            .map(|c| u8::from(block(&c) && !swept(&c)))
            .collect();
        let voxels = crate::voxel_centres(&observed);
        let goal_points = crate::voxel_centres(&goal);
        assert!(
            voxels.len() - goal_points.len() > 300,
            "the grip cuts notches"
        );
        let state = block_nodes(floor, height);
        let device = Device::flex().autodiff();
        let model = Dynamics::new(DynamicsConfig::new(Variant::NoCnn, 16), &device);
        let start_width = |p: &GripParams, s: &[Point]| Grip::from_array(*p).start_width(&scene, s);
        let carried = Carried::new(&voxels, spec.voxel, 1, &state).unwrap();
        let goal_voxels = GoalVoxels::new(spec, &goal).unwrap();
        let problem = Problem {
            model: &model,
            state: &state,
            features: None,
            goal: &goal_points,
            fingers: crate::finger_model(&scene, &model),
            start_width: &start_width,
            bounds: bounds(&scene, &state, generate.min_gap),
            dcd: DcdParams {
                alpha: 6378.0,
                lambda: 0.5,
            },
            weights: LossWeights::PAPER,
            device: &device,
            occupancy: Some(OccupancyTerm {
                carried: &carried,
                goal: &goal_voxels,
            }),
        };
        let rest = problem.rest_loss().unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let plan = imprint_plan(
            &problem,
            rest,
            &scene,
            &generate,
            Some(&observed),
            3,
            1,
            &mut rng,
        )
        .unwrap()
        .expect("a grip fits the notches");
        let p = plan.grip;
        let turn = (p[3] - truth[3]).rem_euclid(std::f64::consts::PI);
        assert!((p[0] - truth[0]).hypot(p[1] - truth[1]) < 1e-3, "{p:?}");
        assert!(turn.min(std::f64::consts::PI - turn) < 0.03, "{p:?}");
        assert!(
            (p[4] - truth[4]).abs() < 1e-3 && (p[2] - truth[2]).abs() < 1.5e-3,
            "{p:?}"
        );
        assert_eq!(plan.sequence.len(), 1);
        assert!(plan.starts >= 1 && plan.loss.is_finite());
    }
}
