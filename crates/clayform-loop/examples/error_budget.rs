//! Where the planner's occupancy score errs at a grip whose result is known: for the shaping
//! benchmark's one-grip reachable goals (seeds 0–3 of `--random-grips 1`), the score of the
//! goal's own grip — 0 in truth — as the observation, the carrying of voxels (their centres,
//! or each split into 2³ sub-points) and the model each add to it, and where the soft loss
//! L-BFGS follows and the score put their minima along the squeeze and the height. Run (a few
//! minutes, it simulates each grip again):
//!
//! ```sh
//! cargo build --release --workspace --examples && target/release/examples/error_budget
//! ```
mod common;

use anyhow::Context;
use clayform_geom::metrics::LossWeights;
use clayform_geom::{GridSpec, Point, Vector, farthest_points};
use clayform_loop::goal::{particle_volume, random_reachable};
use clayform_loop::observe::{Observer, OccGt, World};
use clayform_loop::scores::{occupancy, shape_scores};
use clayform_loop::search::bounds;
use clayform_loop::{K, ShapeLoop, finger_model, voxel_centres};
use clayform_plan::mpc::{GripParams, OccupancyTerm, Problem, Timing};
use clayform_plan::occupancy::{Carried, GoalVoxels, subdivide, threshold_iou_loss};
use clayform_robot::sim::SimWorld;
use clayform_robot::{Cameras, Robot};
use clayform_sim::{Grip, Simulator};

/// Offsets of the squeeze (final finger distance) and the height tried, mm.
const WIDTHS: [f64; 7] = [-8.0, -4.0, -2.0, 0.0, 2.0, 4.0, 8.0];
const HEIGHTS: [f64; 6] = [-1.5, 0.0, 2.0, 4.0, 6.0, 8.0];

/// Sub-points along each axis a split voxel is carried as (`occupancy::subdivide`; the loop
/// carries the centres, `occupancy::SUBDIVISION`).
const SPLIT: usize = 2;

fn main() -> anyhow::Result<()> {
    let common::Tabletop {
        spec,
        occgt,
        device,
        model,
    } = common::tabletop()?;
    let scene = spec.scene.clone();
    let cell = spec.render.render.surface_cell;
    let grid = GridSpec::occupancy();
    let start_width = |p: &GripParams, s: &[Point]| Grip::from_array(*p).start_width(&scene, s);
    println!(
        "score of the goal's own grip (1 − IoU of the carried voxels on the grid; truth 0):\n\
         seed | observed at rest | voxels moved by the particles: centres | split {SPLIT}³ | \
         then for 300 nodes and centres, 300 / 600 / 1200 nodes and split voxels: moved by the particles | by the model"
    );
    let mut landscapes = Vec::new();
    for seed in 0..4 {
        let reached = random_reachable(&scene, &spec.generate, 1, seed, K, cell, &mut |_| {})?;
        let truth = reached.grips[0].to_array();
        let goal = GoalVoxels::new(grid, &reached.occupancy)?;
        let mut world = SimWorld::new(Simulator::new(scene.clone()), spec.renderer()?, 0);
        let obs = OccGt { cfg: occgt.clone() }.observe(&world.capture()?, None, true)?;
        let observed = obs.occupancy.as_ref().context("the pipeline's occupancy")?;
        let before = world.particles().context("the simulator's particles")?;
        world.execute(&Grip::from_array(truth), 0)?;
        let after = world.particles().context("the simulator's particles")?;
        let at_rest = occupancy(&before, particle_volume(&scene), cell);
        let index = clayform_geom::kdtree::PointIndex::new(&before);
        // Points moved as the material around them moved (its 8 nearest particles).
        let by_particles = |points: &[Point]| -> Vec<Point> {
            points
                .iter()
                .map(|p| {
                    let near = index.k_nearest(p, 8);
                    let d: Vector = near.iter().map(|n| after[n.index] - before[n.index]).sum();
                    p + d / near.len() as f64
                })
                .collect()
        };
        let voxels = voxel_centres(observed);
        let split = subdivide(&voxels, grid.voxel, SPLIT);
        let mut row = vec![
            1.0 - shape_scores(observed, &at_rest, &grid).iou_2mm,
            threshold_iou_loss(&by_particles(&voxels), 1, &goal),
            threshold_iou_loss(&by_particles(&split), SPLIT, &goal),
        ];
        for (n, sub) in [(K, 1), (K, SPLIT), (600, SPLIT), (1200, SPLIT)] {
            let nodes = if n == K {
                obs.state.clone()
            } else {
                farthest_points(&voxels, n)?
            };
            let carried = Carried::new(&voxels, grid.voxel, sub, &nodes)?;
            let problem = Problem {
                model: &model,
                state: &nodes,
                features: match &obs.voxels {
                    Some(v) => model.voxel_features(v, &nodes, &grid, &device)?,
                    None => None,
                },
                goal: &reached.points,
                fingers: finger_model(&scene, &model),
                start_width: &start_width,
                bounds: bounds(&scene, &nodes, spec.generate.min_gap),
                dcd: ShapeLoop::planning_dcd(&scene),
                weights: LossWeights::PAPER,
                device: &device,
                occupancy: Some(OccupancyTerm {
                    carried: &carried,
                    goal: &goal,
                }),
            };
            row.push(carried.score(&nodes, &by_particles(&nodes), &goal)?);
            row.push(problem.score(&[truth], &mut Timing::default())?);
            let scan = |axis: usize, offsets: &[f64]| -> anyhow::Result<String> {
                let mut line = String::new();
                for d in offsets {
                    let mut g = truth;
                    g[axis] += d * 1e-3;
                    if problem.bounds.clamp(g) != g {
                        continue;
                    }
                    let soft = problem.loss(&[g], false, &mut Timing::default())?.0;
                    let hard = problem.score(&[g], &mut Timing::default())?;
                    line += &format!(" {d:+}: {soft:.4} / {hard:.4}");
                }
                Ok(line)
            };
            landscapes.push(format!(
                "seed {seed}, {n} nodes, voxels split {sub}, soft loss / score\n  squeeze (mm):{}\n  height (mm): {}",
                scan(4, &WIDTHS)?,
                scan(2, &HEIGHTS)?
            ));
        }
        let cells: Vec<String> = row.iter().map(|v| format!("{v:.4}")).collect();
        println!("{seed} | {}", cells.join(" | "));
    }
    println!("\nalong the goal's own grip, offset in one parameter:");
    for l in landscapes {
        println!("{l}");
    }
    Ok(())
}
