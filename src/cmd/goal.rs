//! `clayform goal`: a goal shape holding the scene's object volume, as points and a picture.

use anyhow::Context;
use std::path::Path;

use clayform_geom::io::npy::{write_array, write_points_f32};
use clayform_geom::{OCCUPANCY_DIMS, Point};
use clayform_loop::goal::object;
use clayform_loop::goal::{GoalRecord, Reached, parse_grips, sidecars, solid_occupancy};
use clayform_plan::goal::{Dims, Shape, SizedGoal, make};

use crate::args::GoalArgs;
use crate::preview::{Panel, write_panels};
use crate::{progress, scenes};

/// Whether `a` and `b` name one existing file (a path that does not exist names none).
fn same_file(a: &std::path::Path, b: &std::path::Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// The goal from above and from the side, over the box `lo`–`hi`.
fn write_preview(path: &Path, points: &[Point], lo: [f64; 3], hi: [f64; 3]) -> anyhow::Result<()> {
    let panel = |axes| Panel {
        points,
        axes,
        color: [40, 90, 220],
    };
    write_panels(path, &[vec![panel((0, 1)), panel((0, 2))]], lo, hi, 320)
}

/// Writes `path` through a temporary file beside it (nothing half-written looks complete).
fn write_atomic(
    path: &Path,
    write: impl FnOnce(&Path) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let tmp = path.with_extension("partial");
    write(&tmp)?;
    std::fs::rename(&tmp, path).with_context(|| path.display().to_string())
}

/// Runs `clayform goal`.
pub fn run(args: GoalArgs) -> anyhow::Result<()> {
    let (text, scene_path) = scenes::load_text(&args.scene)?;
    let scene = clayform_sim::Scene::from_toml(&text, &scene_path)?;
    let render = clayform_render::RenderSetup::from_toml(&text, &scene_path)?;
    let cell = render.render.surface_cell;
    if args.from_grips.is_some() || args.random_grips.is_some() {
        return reachable(&args, &text, &scene_path, &scene, cell);
    }
    let volume = scene.object.shape.area() * scene.object.shape.height();
    let centre = [args.centre[0], args.centre[1]];
    let shape = if let Some(c) = args.letter {
        Shape::Letter(c)
    } else if let Some(t) = &args.text {
        Shape::Text(t.clone())
    } else if let Some(p) = &args.png {
        Shape::Png(p.clone())
    } else if let Some(p) = &args.mesh {
        Shape::Mesh(p.clone())
    } else {
        Shape::Stamp(args.stamp.expect("clap: one shape"))
    };
    let preview = args.out.with_extension("png");
    if let Shape::Png(p) = &shape
        && same_file(p, &preview)
    {
        anyhow::bail!(
            "--out {}: its preview {} would overwrite the silhouette it is made from (give --out another name)",
            args.out.display(),
            preview.display()
        );
    }
    let dims = Dims {
        size: args.size,
        height: args.height,
        stroke: args.stroke,
    };
    let SizedGoal { name, goal, size } = make(object(&scene), &shape, dims, centre, args.points)?;
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
    }
    let (_, occ_path, record_path) = sidecars(&args.out);
    let occ = solid_occupancy(&goal, volume, cell);
    write_atomic(&occ_path, |p| Ok(write_array(p, &OCCUPANCY_DIMS, &occ)?))?;
    let record = GoalRecord {
        goal: name.clone(),
        scene: scene.name.clone(),
        grips: Vec::new(),
        seed: None,
        points: goal.points.len(),
        particles: 0,
    };
    write_atomic(&record_path, |p| {
        Ok(std::fs::write(p, serde_json::to_string_pretty(&record)?)?)
    })?;
    // The points last: a goal .npy with its sidecars beside it is complete.
    write_atomic(&args.out, |p| Ok(write_points_f32(p, &goal.points)?))?;
    let h = size / 2.0 + 0.005;
    write_preview(
        &preview,
        &goal.points,
        [centre[0] - h, centre[1] - h, -0.005],
        [centre[0] + h, centre[1] + h, 2.0 * h - 0.005],
    )?;
    eprintln!(
        "goal {name}: {} points, {:.0} mm across, {:.1} mm tall, {:.1} cm³ (the {} object's); wrote {} (and {}, {}, {})",
        goal.points.len(),
        size * 1e3,
        goal.height * 1e3,
        volume * 1e6,
        scene.name,
        args.out.display(),
        occ_path.display(),
        record_path.display(),
        preview.display()
    );
    println!(
        "{}",
        serde_json::json!({"goal": name, "points": goal.points.len(), "size": size,
            "height": goal.height, "volume": volume, "out": args.out, "preview": preview,
            "occupancy": occ_path, "record": record_path})
    );
    Ok(())
}

/// Writes a reachable goal `out` (the points last: a goal `.npy` with its sidecars beside it is
/// complete) and returns its record.
pub(crate) fn write_reachable(
    out: &Path,
    name: &str,
    reached: &Reached,
    seed: Option<u64>,
    scene: &clayform_sim::Scene,
) -> anyhow::Result<GoalRecord> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
    }
    let (particles_path, occ_path, record_path) = sidecars(out);
    write_atomic(&particles_path, |p| {
        Ok(write_points_f32(p, &reached.particles)?)
    })?;
    write_atomic(&occ_path, |p| {
        Ok(write_array(p, &OCCUPANCY_DIMS, &reached.occupancy)?)
    })?;
    let record = GoalRecord {
        goal: name.to_string(),
        scene: scene.name.clone(),
        grips: reached.grips.iter().map(|g| g.to_array()).collect(),
        seed,
        points: reached.points.len(),
        particles: reached.particles.len(),
    };
    write_atomic(&record_path, |p| {
        Ok(std::fs::write(p, serde_json::to_string_pretty(&record)?)?)
    })?;
    write_atomic(out, |p| Ok(write_points_f32(p, &reached.points)?))?;
    Ok(record)
}

/// `clayform goal --from-grips` / `--random-grips`: the simulator's result of the grips.
fn reachable(
    args: &GoalArgs,
    text: &str,
    scene_path: &Path,
    scene: &clayform_sim::Scene,
    cell: f64,
) -> anyhow::Result<()> {
    if args.size.is_some() || args.height.is_some() || args.stroke.is_some() {
        anyhow::bail!("--size, --height and --stroke do not apply to a goal made by grips");
    }
    if args.centre != [0.0, 0.0] {
        anyhow::bail!(
            "--centre does not apply to a goal made by grips (the object stays where it is)"
        );
    }
    let (name, grips) = match (&args.from_grips, args.random_grips) {
        (Some(g), _) => (
            "from grips".to_string(),
            Some(parse_grips(g).context("--from-grips")?),
        ),
        (None, Some(k)) => (format!("{k} random grips, seed {}", args.seed), None),
        (None, None) => unreachable!("clap: one shape"),
    };
    let n = grips
        .as_ref()
        .map_or(args.random_grips.unwrap_or(0) as usize, Vec::len);
    let pb = progress::bar(n as u64, "grips");
    let mut tick = |_| pb.inc(1);
    let reached = match grips {
        Some(g) => clayform_loop::goal::reachable(scene, &g, args.points, cell, &mut tick),
        None => {
            let generate = clayform_data::GenerateConfig::from_toml(text, scene_path)?;
            clayform_loop::goal::random_reachable(
                scene,
                &generate,
                n,
                args.seed,
                args.points,
                cell,
                &mut tick,
            )
        }
    }
    .with_context(|| format!("--out {}", args.out.display()))?;
    pb.finish_and_clear();
    let seed = args.random_grips.map(|_| args.seed);
    let record = write_reachable(&args.out, &name, &reached, seed, scene)?;
    let (particles_path, occ_path, record_path) = sidecars(&args.out);
    let preview = args.out.with_extension("png");
    write_preview(
        &preview,
        &reached.particles,
        [-0.06, -0.06, -0.005],
        [0.06, 0.06, 0.07],
    )?;
    let voxels = reached.occupancy.iter().filter(|&&v| v != 0).count();
    eprintln!(
        "goal {name}: {} grips, {} particles ({voxels} plasticine voxels); wrote {} (and {}, {}, {}, {})",
        reached.grips.len(),
        reached.particles.len(),
        args.out.display(),
        particles_path.display(),
        occ_path.display(),
        record_path.display(),
        preview.display()
    );
    println!(
        "{}",
        serde_json::json!({"goal": name, "points": reached.points.len(), "grips": record.grips,
            "particles": reached.particles.len(), "out": args.out, "preview": preview,
            "occupancy": occ_path, "record": record_path})
    );
    Ok(())
}
