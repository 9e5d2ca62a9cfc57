//! Temporary: where the carried voxels' score errs with the material's true motion.
mod common;

use anyhow::Context;
use clayform_geom::{GridSpec, Point, Vector};
use clayform_loop::goal::{particle_volume, random_reachable};
use clayform_loop::observe::{Observer, OccGt, World};
use clayform_loop::scores::occupancy;
use clayform_loop::{K, voxel_centres};
use clayform_plan::occupancy::occupied_cells;
use clayform_robot::sim::SimWorld;
use clayform_robot::{Cameras, Robot};
use clayform_sim::{Grip, Simulator};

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
    let [_, ny, nz] = grid.dims;
    for seed in 0..4 {
        let reached = random_reachable(&scene, &spec.generate, 1, seed, K, cell, &mut |_| {})?;
        let truth = reached.grips[0].to_array();
        let mut world = SimWorld::new(Simulator::new(scene.clone()), spec.renderer()?, 0);
        let obs = OccGt { cfg: occgt.clone() }.observe(&world.capture()?, None, true)?;
        let observed = obs.occupancy.as_ref().context("occ")?.clone();
        let before = world.particles().context("p")?;
        world.execute(&Grip::from_array(truth), 0)?;
        let after = world.particles().context("p")?;
        let at_rest = occupancy(&before, particle_volume(&scene), cell);
        let goal_after = occupancy(&after, particle_volume(&scene), cell);
        let goal = &reached.occupancy;
        let index = clayform_geom::kdtree::PointIndex::new(&before);
        let by_particles = |points: &[Point], k: usize| -> Vec<Point> {
            points
                .iter()
                .map(|p| {
                    let near = index.k_nearest(p, k);
                    let d: Vector = near.iter().map(|n| after[n.index] - before[n.index]).sum();
                    p + d / near.len() as f64
                })
                .collect()
        };
        let report = |name: &str, cells: &[usize]| {
            let occ: Vec<bool> = (0..grid.len()).map(|_| false).collect();
            let mut occ = occ;
            for &c in cells {
                occ[c] = true;
            }
            let (mut fp, mut fn_, mut inter, mut g) = (0, 0, 0, 0);
            let mut fpz = vec![0usize; nz];
            let mut fnz = vec![0usize; nz];
            for i in 0..grid.len() {
                let a = occ[i];
                let b = goal[i] != 0;
                g += b as usize;
                if a && b {
                    inter += 1
                } else if a {
                    fp += 1;
                    fpz[i % nz] += 1;
                } else if b {
                    fn_ += 1;
                    fnz[i % nz] += 1;
                }
            }
            let _ = ny;
            let lo = fpz
                .iter()
                .chain(fnz.iter())
                .position(|&x| x > 0)
                .unwrap_or(0);
            let hi = nz
                - fpz
                    .iter()
                    .zip(&fnz)
                    .rev()
                    .position(|(a, b)| a + b > 0)
                    .unwrap_or(0);
            println!(
                "  {name:34} loss {:.4}  cells {}  goal {g}  fp {fp} fn {fn_}  fp/fn by z from {lo}: {:?} / {:?}",
                1.0 - inter as f64 / (cells.len() + g - inter) as f64,
                cells.len(),
                &fpz[lo..hi],
                &fnz[lo..hi]
            );
        };
        let cells_of = |o: &[u8]| -> Vec<usize> { (0..o.len()).filter(|&i| o[i] != 0).collect() };
        println!("seed {seed}");
        report("observed, unmoved", &cells_of(&observed));
        report("truth at rest, unmoved", &cells_of(&at_rest));
        report("truth after (recomputed)", &cells_of(&goal_after));
        let obs_v = voxel_centres(&observed);
        let rest_v = voxel_centres(&at_rest);
        report(
            "observed moved (8 particles)",
            &occupied_cells(&by_particles(&obs_v, 8), 1, &grid),
        );
        report(
            "truth at rest moved (8)",
            &occupied_cells(&by_particles(&rest_v, 8), 1, &grid),
        );
        report(
            "truth at rest moved (1)",
            &occupied_cells(&by_particles(&rest_v, 1), 1, &grid),
        );
        report(
            "truth at rest unmoved, splat",
            &occupied_cells(&rest_v, 1, &grid),
        );
        let surface =
            clayform_render::Surface::from_particles(&before, particle_volume(&scene), cell);
        let (lo, hi) = clayform_geom::math::bounds(&rest_v);
        let v = grid.voxel;
        let mut box_cells = Vec::new();
        let n = |a: usize| (((hi[a] - lo[a]) / v).round() as i64) + 3;
        for i in 0..n(0) {
            for j in 0..n(1) {
                for k in 0..n(2) {
                    box_cells.push(Point::new(
                        lo[0] + (i as f64 - 1.0) * v,
                        lo[1] + (j as f64 - 1.0) * v,
                        lo[2] + (k as f64 - 1.0) * v,
                    ));
                }
            }
        }
        let mat = obs.material.clone().context("material")?;
        report(
            "observed fine, moved (8)",
            &occupied_cells(&by_particles(&mat, 8), 2, &grid),
        );
        let goalv = clayform_plan::occupancy::GoalVoxels::new(grid, goal)?;
        let start_width = |p: &clayform_plan::mpc::GripParams, s: &[Point]| {
            Grip::from_array(*p).start_width(&scene, s)
        };
        let nodes = obs.state.clone();
        for (name, carried) in [
            (
                "centres",
                clayform_plan::occupancy::Carried::new(&obs_v, grid.voxel, 1, &nodes)?,
            ),
            (
                "fine",
                clayform_plan::occupancy::Carried::from_points(mat.clone(), 2, &nodes)?,
            ),
        ] {
            let problem = clayform_plan::mpc::Problem {
                model: &model,
                state: &nodes,
                features: match &obs.voxels {
                    Some(v) => model.voxel_features(v, &nodes, &grid, &device)?,
                    None => None,
                },
                goal: &reached.points,
                fingers: clayform_loop::finger_model(&scene, &model),
                start_width: &start_width,
                bounds: clayform_loop::search::bounds(&scene, &nodes, spec.generate.min_gap),
                dcd: clayform_loop::ShapeLoop::planning_dcd(&scene),
                weights: clayform_geom::metrics::LossWeights::PAPER,
                device: &device,
                occupancy: Some(clayform_plan::mpc::OccupancyTerm {
                    carried: &carried,
                    goal: &goalv,
                }),
            };
            let mut t = clayform_plan::mpc::Timing::default();
            let rest = problem.rest_loss()?;
            let at = problem.score(&[truth], &mut t)?;
            let mut line = format!("  model 300 nodes, {name}: rest {rest:.4} truth {at:.4} |");
            for (axis, offs) in [
                (4usize, [-8.0, -4.0, -2.0, 2.0, 4.0, 8.0]),
                (2, [-4.0, -2.0, 2.0, 4.0, 6.0, 8.0]),
            ] {
                line += if axis == 4 { " squeeze" } else { " height" };
                for d in offs {
                    let mut g = truth;
                    g[axis] += d * 1e-3;
                    line += &format!(" {d:+}:{:.4}", problem.score(&[g], &mut t)?);
                }
            }
            println!("{line}");
        }
        for sub in [2usize, 4] {
            let fine: Vec<Point> = clayform_plan::occupancy::subdivide(&box_cells, v, sub)
                .into_iter()
                .filter(|p| surface.contains(p))
                .collect();
            report(
                &format!("fine truth {sub}, unmoved"),
                &occupied_cells(&fine, sub, &grid),
            );
            report(
                &format!("fine truth {sub}, moved (8)"),
                &occupied_cells(&by_particles(&fine, 8), sub, &grid),
            );
        }
    }
    Ok(())
}
