//! `clayform sim`: grips on a scene, particles and finger poses written for inspection.

use std::ops::ControlFlow;
use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use clayform_geom::Point;
use clayform_geom::io::npy::write_points_f32;
use clayform_geom::io::write_atomically;
use clayform_sim::{Grip, Simulator};
use serde_json::json;

use crate::args::SimArgs;
use crate::{preview, progress, scenes};

pub fn run(args: SimArgs) -> anyhow::Result<()> {
    let (scene, scene_path) = scenes::load(&args.scene)?;
    let grips: Vec<Grip> = if args.grips.is_empty() {
        vec![scene.standard_grip()]
    } else {
        args.grips
            .iter()
            .map(|g| Grip::parse(g).map_err(anyhow::Error::msg))
            .collect::<anyhow::Result<_>>()
            .context("--grip")?
    };
    // Refuse bad grips before anything is written.
    for (i, g) in grips.iter().enumerate() {
        g.check(&scene, i)?;
    }
    if args.every == Some(0) {
        anyhow::bail!("--every: must be ≥ 1");
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    // A summary from an earlier run must not vouch for this one until it finishes.
    let summary_path = args.out.join("summary.json");
    if summary_path.exists() {
        std::fs::remove_file(&summary_path)
            .with_context(|| format!("removing {}", summary_path.display()))?;
    }

    let mut sim = Simulator::new(scene.clone());
    let initial = sim.particles();
    let mass_initial = sim.total_mass();
    write_points_f32(&args.out.join("particles_initial.npy"), &initial)?;
    let frames_per_grip = scene.grip.closing_frames + scene.grip.opening_frames;
    let total = (grips.len() * frames_per_grip + args.rest) as u64;
    let pb = progress::bar(total, "sim");
    pb.set_message(format!("{} particles", sim.num_particles()));
    let mut io_error: Option<anyhow::Error> = None;
    let out = args.out.clone();
    let every = args.every;
    let mut on_frame = |s: &Simulator| {
        pb.inc(1);
        if let Some(k) = every
            && s.frame().is_multiple_of(k)
        {
            let dir = out.join("frames").join(format!("{:06}", s.frame()));
            let r = std::fs::create_dir_all(&dir)
                .with_context(|| format!("creating {}", dir.display()))
                .and_then(|_| {
                    Ok(write_points_f32(
                        &dir.join("particles.npy"),
                        &s.particles(),
                    )?)
                });
            if let Err(e) = r {
                io_error = Some(e);
                return ControlFlow::Break(());
            }
        }
        ControlFlow::Continue(())
    };
    let t0 = Instant::now();
    let mut stopped = false;
    for (i, g) in grips.iter().enumerate() {
        if sim.execute_grip(g, i, &mut on_frame)?.is_break() {
            stopped = true;
            break;
        }
    }
    if !stopped && args.rest > 0 {
        let _ = sim.rest(args.rest, &mut on_frame);
    }
    let wall = t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    if let Some(e) = io_error {
        return Err(e);
    }

    let final_pts = sim.particles();
    let nan = final_pts
        .iter()
        .filter(|p| !p.coords.iter().all(|c| c.is_finite()))
        .count();
    write_points_f32(&args.out.join("particles_final.npy"), &final_pts)?;
    let fingers = json!({
        "scene": scene.name,
        "finger_radius": scene.fingers.radius,
        "finger_length": scene.fingers.length,
        "grips": grips.iter().map(Grip::to_array).collect::<Vec<_>>(),
        "frames": sim.finger_log(),
    });
    write_json(&args.out.join("fingers.json"), &fingers)?;
    write_preview(&args.out.join("preview.png"), &scene, &initial, &final_pts)?;
    let c = sim.counters();
    let n = sim.num_particles();
    let summary = json!({
        "scene": scene_path.display().to_string(),
        "particles": n,
        "frames": sim.frame(),
        "substeps": c.substeps,
        "threads": rayon::current_num_threads(),
        "wall_s": wall,
        "particle_substeps_per_s": n as f64 * c.substeps as f64 / wall.max(1e-9),
        "nan": nan,
        "clamped": c.clamped,
        "projected": c.projected,
        "mass_initial": mass_initial,
        "mass_final": sim.total_mass(),
    });
    write_json(&summary_path, &summary)?;
    eprintln!(
        "sim: {} grips, {} frames, {} particles in {:.1} s ({:.2e} particle-substeps/s); wrote {}",
        grips.len(),
        sim.frame(),
        n,
        wall,
        summary["particle_substeps_per_s"].as_f64().unwrap_or(0.0),
        args.out.display()
    );
    if nan > 0 {
        anyhow::bail!(
            "{nan} particles became NaN (see {})",
            summary_path.display()
        );
    }
    Ok(())
}

fn write_json(path: &Path, value: &serde_json::Value) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    write_atomically(path, |w| {
        use std::io::Write;
        w.write_all(text.as_bytes())?;
        w.write_all(b"\n")
    })?;
    Ok(())
}

fn write_preview(
    path: &Path,
    scene: &clayform_sim::Scene,
    initial: &[Point],
    final_pts: &[Point],
) -> anyhow::Result<()> {
    // Frame the object (before and after) with a margin; side views stand on the plane.
    let (mut lo, mut hi) = clayform_geom::math::bounds(initial.iter().chain(final_pts));
    let span = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max).max(1e-6);
    for a in 0..3 {
        lo[a] -= 0.15 * span;
        hi[a] += 0.15 * span;
    }
    lo[2] = scene.floor_z();
    let color =
        clayform_sim::sampling::parse_color(&scene.material.color).map_err(anyhow::Error::msg)?;
    let grey = [120, 120, 120];
    let row = |pts, c| {
        vec![
            preview::Panel {
                points: pts,
                axes: (0, 1),
                color: c,
            },
            preview::Panel {
                points: pts,
                axes: (0, 2),
                color: c,
            },
        ]
    };
    preview::write_panels(
        path,
        &[row(initial, grey), row(final_pts, color)],
        lo,
        hi,
        320,
    )
}
