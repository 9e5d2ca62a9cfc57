//! `clayform bench ...`: stage benchmarks printing one JSON line each.

use std::ops::ControlFlow;
use std::time::Instant;

use clayform_sim::Simulator;
use serde_json::json;

use crate::args::BenchSimArgs;
use crate::{progress, scenes};

/// The scene's standard grip for `--frames` frames (resting after the grip if more).
pub fn sim(args: BenchSimArgs) -> anyhow::Result<()> {
    let (scene, _) = scenes::load(&args.scene)?;
    let grip = scene.standard_grip();
    let mut sim = Simulator::new(scene);
    let pb = progress::bar(args.frames as u64, "bench");
    let frames = args.frames;
    let mut on_frame = |s: &Simulator| {
        pb.inc(1);
        if s.frame() >= frames {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    };
    let t0 = Instant::now();
    if frames > 0 && sim.execute_grip(&grip, 0, &mut on_frame)?.is_continue() {
        let left = frames.saturating_sub(sim.frame());
        let _ = sim.rest(left, &mut on_frame);
    }
    let wall = t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    let c = sim.counters();
    let n = sim.num_particles();
    println!(
        "{}",
        json!({
            "particles": n,
            "substeps": c.substeps,
            "threads": rayon::current_num_threads(),
            "wall_s": wall,
            "particle_substeps_per_s": n as f64 * c.substeps as f64 / wall.max(1e-9),
            "stage_seconds": clayform_sim::solver::STAGES
                .iter()
                .zip(c.stage_seconds)
                .map(|(k, v)| (k.to_string(), json!(v)))
                .collect::<serde_json::Map<_, _>>(),
        })
    );
    Ok(())
}
