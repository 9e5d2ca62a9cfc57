//! Whether the planner's score sees the grips that made a multi-grip reachable goal: for
//! each of the shaping benchmark's two- and three-grip goals (seeds 0–3) and each grip after
//! the first, the simulator makes the goal's own grips before it, the RGB-D pipeline
//! observes, and the score (1 − IoU of the carried voxels; lower is better) and the true IoU
//! are printed for not gripping, the goal's remaining grips, the shape-based starts, the
//! grip drawn from the training distribution, and the plan refined from them. Run (about ten
//! minutes, it simulates each grip again):
//!
//! ```sh
//! cargo build --release --workspace --examples && target/release/examples/later_grips
//! ```
mod common;

use anyhow::Context;
use clayform_geom::GridSpec;
use clayform_geom::metrics::LossWeights;
use clayform_loop::config::DEFAULT_DRAWS;
use clayform_loop::goal::{particle_volume, random_reachable};
use clayform_loop::observe::{Observer, OccGt, World};
use clayform_loop::scores::{occupancy, shape_scores};
use clayform_loop::search::{bounds, drawn_start, starts};
use clayform_loop::{K, LoopConfig, ShapeLoop, finger_model, voxel_centres};
use clayform_plan::mpc::{GripParams, OccupancyTerm, PlanOptions, Problem, Timing, plan};
use clayform_plan::occupancy::{Carried, GoalVoxels};
use clayform_robot::sim::SimWorld;
use clayform_robot::{Cameras, Robot};
use clayform_sim::{Grip, Simulator};
use rand::SeedableRng;

fn main() -> anyhow::Result<()> {
    let common::Tabletop {
        spec,
        occgt,
        device,
        model,
    } = common::tabletop()?;
    let scene = spec.scene.clone();
    // L-BFGS's share of the loop's default budget (the polish, not run here, has the rest).
    let defaults = LoopConfig::new(spec.generate.clone());
    let lbfgs = (1.0 - defaults.polish) * defaults.plan_budget;
    let cell = spec.render.render.surface_cell;
    let grid = GridSpec::occupancy();
    let fingers = finger_model(&scene, &model);
    let start_width =
        |p: &GripParams, s: &[clayform_geom::Point]| Grip::from_array(*p).start_width(&scene, s);
    let fmt = |p: &GripParams| {
        format!(
            "[{:.4} {:.4} {:.4} {:.3} {:.4}]",
            p[0], p[1], p[2], p[3], p[4]
        )
    };
    for n in 2..=3 {
        for seed in 0..4 {
            let reached = random_reachable(&scene, &spec.generate, n, seed, K, cell, &mut |_| {})?;
            let goal = GoalVoxels::new(grid, &reached.occupancy)?;
            for k in 1..n {
                let mut world = SimWorld::new(Simulator::new(scene.clone()), spec.renderer()?, 0);
                for (i, gr) in reached.grips[..k].iter().enumerate() {
                    world.execute(gr, i)?;
                }
                let obs = OccGt { cfg: occgt.clone() }.observe(&world.capture()?, None, true)?;
                let observed = obs.occupancy.as_ref().context("occupancy")?;
                let voxels = voxel_centres(observed);
                let nodes = obs.state.clone();
                let carried = Carried::new(&voxels, grid.voxel, 1, &nodes)?;
                let b = bounds(&scene, &nodes, spec.generate.min_gap);
                let problem = Problem {
                    model: &model,
                    state: &nodes,
                    features: match &obs.voxels {
                        Some(v) => model.voxel_features(v, &nodes, &grid, &device)?,
                        None => None,
                    },
                    goal: &reached.points,
                    fingers,
                    start_width: &start_width,
                    bounds: b,
                    dcd: ShapeLoop::planning_dcd(&scene),
                    weights: LossWeights::PAPER,
                    device: &device,
                    occupancy: Some(OccupancyTerm {
                        carried: &carried,
                        goal: &goal,
                    }),
                };
                let rest = carried.score(&nodes, &nodes, &goal)?;
                let truth_iou = |grip: &GripParams| -> anyhow::Result<f64> {
                    let mut w = SimWorld::new(Simulator::new(scene.clone()), spec.renderer()?, 0);
                    for (i, gr) in reached.grips[..k].iter().enumerate() {
                        w.execute(gr, i)?;
                    }
                    w.execute(&Grip::from_array(*grip), k)?;
                    let p = w.particles().context("particles")?;
                    Ok(shape_scores(
                        &occupancy(&p, particle_volume(&scene), cell),
                        &reached.occupancy,
                        &grid,
                    )
                    .iou_2mm)
                };
                let now = world.particles().context("particles")?;
                let iou_now = shape_scores(
                    &occupancy(&now, particle_volume(&scene), cell),
                    &reached.occupancy,
                    &grid,
                )
                .iou_2mm;
                println!(
                    "reach-{n}-s{seed} before grip {}: rest score {rest:.4} (true IoU {iou_now:.3}) bounds {} {} top nodes {:.4} particles {:.4}",
                    k + 1,
                    fmt(&b.lo),
                    fmt(&b.hi),
                    nodes.iter().map(|p| p.z).fold(f64::MIN, f64::max),
                    now.iter().map(|p| p.z).fold(f64::MIN, f64::max)
                );
                for (j, gr) in reached.grips[k..].iter().enumerate() {
                    let p = gr.to_array();
                    let s = problem.score(&[p], &mut Timing::default())?;
                    let soft = problem.loss(&[p], false, &mut Timing::default())?.0;
                    println!(
                        "   goal's grip {} {}: score {s:.4} soft {soft:.4} in bounds {} true IoU {:.3}",
                        k + 1 + j,
                        fmt(&p),
                        b.clamp(p) == p,
                        truth_iou(&p)?
                    );
                }
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
                let mut s = starts(
                    &scene.fingers,
                    &nodes,
                    &reached.points,
                    &b,
                    3,
                    false,
                    &mut rng,
                )?;
                let rest_loss = problem.rest_loss()?;
                for st in &s {
                    let sc = problem.score(&[*st], &mut Timing::default())?;
                    println!("   start {}: score {sc:.4}", fmt(st));
                }
                let mut timing = Timing::default();
                if let Some(d) = drawn_start(
                    &problem,
                    &scene,
                    &spec.generate,
                    DEFAULT_DRAWS,
                    std::time::Instant::now() + std::time::Duration::from_secs(60),
                    &mut rng,
                    &mut timing,
                )? {
                    let sc = problem.score(&[d], &mut Timing::default())?;
                    println!(
                        "   drawn {}: score {sc:.4} true IoU {:.3}",
                        fmt(&d),
                        truth_iou(&d)?
                    );
                    s.push(d);
                }
                let seqs: Vec<Vec<GripParams>> = s.iter().map(|p| vec![*p]).collect();
                let pl = plan(
                    &problem,
                    rest_loss,
                    &seqs,
                    PlanOptions {
                        iterations: 15,
                        budget: lbfgs,
                    },
                )?;
                println!(
                    "   planned {}: score {:.4} true IoU {:.3}",
                    fmt(&pl.grip),
                    pl.loss,
                    truth_iou(&pl.grip)?
                );
            }
        }
    }
    Ok(())
}
