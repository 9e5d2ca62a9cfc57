//! What a grip a little off costs on the shaping benchmark: for each one-grip reachable goal
//! (seeds 0–3 of `--random-grips 1`), the gap closed ((IoU after − IoU before) / (1 − IoU
//! before), on the simulator's particles) by the goal's own grip offset in one parameter at a
//! time. It tells how close to the true grip a planner must land to close a given share of
//! the gap. Run (about six minutes, each grip is simulated):
//!
//! ```sh
//! cargo build --release --workspace --examples && target/release/examples/grip_offsets
//! ```
mod common;

use clayform_geom::GridSpec;
use clayform_loop::K;
use clayform_loop::goal::{particle_volume, random_reachable};
use clayform_loop::scores::{occupancy, shape_scores};
use clayform_sim::{Grip, Simulator};

/// The offsets tried: the parameter's index in `[x, y, z, rz, l]`, its name, the unit an
/// offset is given in (m or rad) and the offsets.
const SCANS: [(usize, &str, f64, [f64; 4]); 4] = [
    (4, "squeeze (mm)", 1e-3, [-4.0, -2.0, 2.0, 4.0]),
    (2, "height (mm)", 1e-3, [-4.0, -2.0, 2.0, 4.0]),
    (0, "x (mm)", 1e-3, [-4.0, -2.0, 2.0, 4.0]),
    (3, "angle (rad)", 1.0, [-0.1, -0.05, 0.05, 0.1]),
];

fn main() -> anyhow::Result<()> {
    let spec = common::scene_spec()?;
    let scene = spec.scene.clone();
    let cell = spec.render.render.surface_cell;
    let grid = GridSpec::occupancy();
    let volume = particle_volume(&scene);
    println!(
        "gap closed by the one-grip goals' own grips offset in one parameter (- where the grip cannot be made):"
    );
    for seed in 0..4 {
        let reached = random_reachable(&scene, &spec.generate, 1, seed, K, cell, &mut |_| {})?;
        let truth = reached.grips[0].to_array();
        let start = occupancy(&Simulator::new(scene.clone()).particles(), volume, cell);
        let before = shape_scores(&start, &reached.occupancy, &grid).iou_2mm;
        let mut line = format!("reach-1-s{seed} (IoU before {before:.3}):");
        for (axis, name, unit, offsets) in SCANS {
            line += &format!(" {name}");
            for d in offsets {
                let mut g = truth;
                g[axis] += d * unit;
                let mut sim = Simulator::new(scene.clone());
                let made = sim.execute_grip(&Grip::from_array(g), 0, &mut |_| {
                    std::ops::ControlFlow::Continue(())
                });
                if made.is_err() {
                    line += &format!(" {d:+}: -");
                    continue;
                }
                let after = occupancy(&sim.particles(), volume, cell);
                let iou = shape_scores(&after, &reached.occupancy, &grid).iou_2mm;
                line += &format!(" {d:+}: {:.2}", (iou - before) / (1.0 - before));
            }
        }
        println!("{line}");
    }
    Ok(())
}
