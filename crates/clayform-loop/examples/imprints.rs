//! Whether the imprint score ([`clayform_plan::imprint`]) finds the grips that made the
//! shaping benchmark's reachable goals: for each goal (1–3 grips, seeds 0–3) and each of its
//! grips, the simulator makes the goal's grips before it, the RGB-D pipeline observes, the
//! imprint search runs as the planner runs it (`search::imprint_grips`: from the shape-based
//! starts and grips drawn from the training distribution), and each of its best grips is
//! printed with its offset from the nearest of the goal's grips still to make (along and
//! across that grip's line, height, angle, squeeze; mm and rad). Run (about five minutes, it
//! simulates each grip again):
//!
//! ```sh
//! cargo build --release --workspace --examples && target/release/examples/imprints
//! ```
//!
//! `N0`/`N1` (grips, 1 and 3) and `S0`/`S1` (seeds, from 0 to before 4) in the environment pick
//! other goals: `N0=1 N1=1 S0=10 S1=18` are the one-grip goals the notch's spring-back and lift
//! ([`ImprintParams`]' defaults) were calibrated on, which the benchmark does not score.
mod common;

use anyhow::Context;
use clayform_geom::GridSpec;
use clayform_loop::K;
use clayform_loop::goal::random_reachable;
use clayform_loop::observe::{Observer, OccGt};
use clayform_loop::search::{bounds, finger_shape, imprint_grips};
use clayform_loop::voxel_centres;
use clayform_plan::imprint::{Imprint, ImprintParams};
use clayform_plan::mpc::GripParams;
use clayform_plan::occupancy::GoalVoxels;
use clayform_robot::sim::SimWorld;
use clayform_robot::{Cameras, Robot};
use clayform_sim::Simulator;
use rand::SeedableRng;

/// `p`'s offset from `truth`: along and across the truth's line, height (mm), angle (rad),
/// squeeze (mm).
fn offset(p: &GripParams, truth: &GripParams) -> [f64; 5] {
    let (sn, cs) = truth[3].sin_cos();
    let (dx, dy) = (p[0] - truth[0], p[1] - truth[1]);
    let turn = (p[3] - truth[3] + std::f64::consts::FRAC_PI_2).rem_euclid(std::f64::consts::PI)
        - std::f64::consts::FRAC_PI_2;
    [
        1e3 * (dx * cs + dy * sn),
        1e3 * (-dx * sn + dy * cs),
        1e3 * (p[2] - truth[2]),
        turn,
        1e3 * (p[4] - truth[4]),
    ]
}

fn main() -> anyhow::Result<()> {
    let common::Tabletop { spec, occgt, .. } = common::tabletop()?;
    let scene = spec.scene.clone();
    let cell = spec.render.render.surface_cell;
    let grid = GridSpec::occupancy();
    let fingers = finger_shape(&scene.fingers);
    let params = ImprintParams::default();
    let env = |k: &str, d: u64| std::env::var(k).map_or(d, |v| v.parse::<u64>().unwrap());
    for n in env("N0", 1) as usize..=env("N1", 3) as usize {
        for seed in env("S0", 0)..env("S1", 4) {
            let reached = random_reachable(&scene, &spec.generate, n, seed, K, cell, &mut |_| {})?;
            let goal = GoalVoxels::new(grid, &reached.occupancy)?;
            let mut world = SimWorld::new(Simulator::new(scene.clone()), spec.renderer()?, 0);
            for k in 0..n {
                let obs = OccGt { cfg: occgt.clone() }.observe(&world.capture()?, None, true)?;
                let observed = obs.occupancy.as_ref().context("occupancy")?;
                let voxels = voxel_centres(observed);
                let b = bounds(&scene, &obs.state, spec.generate.min_gap);
                let imprint = Imprint::new(&voxels, &goal, fingers, params);
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
                let t = std::time::Instant::now();
                let found: Vec<(GripParams, f64)> = imprint_grips(
                    &scene,
                    &spec.generate,
                    &obs.state,
                    &voxels,
                    &reached.points,
                    &goal,
                    &b,
                    3,
                    &mut rng,
                )?
                .into_iter()
                .map(|p| (p, imprint.score(&p)))
                .collect();
                let ms = 1e3 * t.elapsed().as_secs_f64();
                let left: Vec<GripParams> =
                    reached.grips[k..].iter().map(|g| g.to_array()).collect();
                let truth_scores: Vec<String> = left
                    .iter()
                    .map(|p| format!("{:.0}", imprint.score(p)))
                    .collect();
                println!(
                    "reach-{n}-s{seed} grip {}: {} voxels, {} the goal lacks, the goal's grips left score {} ({ms:.0} ms)",
                    k + 1,
                    voxels.len(),
                    imprint.excess(),
                    truth_scores.join(" ")
                );
                for (p, s) in &found {
                    let (j, o) = left
                        .iter()
                        .enumerate()
                        .map(|(j, t)| (j, offset(p, t)))
                        .min_by(|a, b| {
                            (a.1[0].hypot(a.1[1]) + 20.0 * a.1[3].abs())
                                .total_cmp(&(b.1[0].hypot(b.1[1]) + 20.0 * b.1[3].abs()))
                        })
                        .expect("a grip left");
                    println!(
                        "   score {s:.0}: nearest goal grip {}: along {:+.1} across {:+.1} height {:+.1} angle {:+.3} squeeze {:+.1}",
                        k + 1 + j,
                        o[0],
                        o[1],
                        o[2],
                        o[3],
                        o[4]
                    );
                }
                world.execute(&reached.grips[k], k)?;
            }
        }
    }
    Ok(())
}
