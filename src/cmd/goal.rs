//! `clayform goal`: a goal shape holding the scene's object volume, as points and a picture.

use anyhow::Context;
use clayform_geom::io::npy::write_points_f32;
use clayform_geom::io::png::read_rgb;
use clayform_geom::io::read_mesh;
use clayform_plan::goal::{Goal, Placement, Silhouette, extruded, stamp};

use crate::args::GoalArgs;
use crate::preview::{Panel, write_panels};
use crate::scenes;

/// Tallest goal the occupancy grid holds with a margin (its z range ends at 0.07 m).
const MAX_HEIGHT: f64 = 0.06;
/// Widest goal the 0.2 m workspace holds with a margin.
const MAX_SIZE: f64 = 0.19;

/// What a goal is made from.
pub(crate) enum Shape {
    Letter(char),
    Text(String),
    Png(std::path::PathBuf),
    /// A two-layer stamp of this height ratio.
    Stamp(f64),
    /// A closed mesh (.ply or .obj), scaled to the object's volume.
    Mesh(std::path::PathBuf),
}

/// The goal of `shape` holding the volume of `scene`'s object, `k` points: its name, the goal
/// and its size across.
pub(crate) fn make(
    scene: &clayform_sim::Scene,
    shape: &Shape,
    size: Option<f64>,
    height: Option<f64>,
    centre: [f64; 2],
    k: usize,
) -> anyhow::Result<(String, Goal, f64)> {
    let object = &scene.object.shape;
    let volume = object.area() * object.height();
    if let Shape::Mesh(p) = shape {
        // The volume fixes a mesh's scale: there is no size or height to choose.
        if size.is_some() || height.is_some() {
            anyhow::bail!(
                "--mesh {}: a mesh is scaled to the object's volume; --size and --height do not apply",
                p.display()
            );
        }
        let (vertices, faces) = read_mesh(p)?;
        let place = Placement {
            size: MAX_SIZE,
            centre,
            max_height: MAX_HEIGHT,
        };
        let (goal, size) = clayform_plan::goal::mesh(&vertices, &faces, place, volume, k)
            .with_context(|| p.display().to_string())?;
        return Ok((format!("mesh {}", p.display()), goal, size));
    }
    let (name, sil) = match shape {
        Shape::Letter(c) => (format!("letter {c}"), Some(Silhouette::letter(*c)?)),
        Shape::Text(t) => (format!("text {t}"), Some(Silhouette::text(t)?)),
        Shape::Png(p) => {
            let img = read_rgb(p)?;
            (
                format!("png {}", p.display()),
                Some(Silhouette::from_image(&img).with_context(|| p.display().to_string())?),
            )
        }
        Shape::Stamp(r) => (format!("stamp {r}"), None),
        Shape::Mesh(_) => unreachable!("handled above"),
    };
    let size = match (&sil, size, height) {
        (_, Some(s), _) => s,
        // The size at which the extrusion is `h` tall: filled·(size/side)²·h = volume.
        (Some(s), None, h) => {
            let h = h.unwrap_or(object.height());
            s.width.max(s.height) as f64 * (volume / (h * s.filled() as f64)).sqrt()
        }
        (None, None, _) => object.area().sqrt(),
    };
    if !(size > 0.0 && size <= MAX_SIZE) {
        anyhow::bail!(
            "{name}: {:.0} mm across does not fit the {:.0} mm workspace (give a smaller --size or a larger --height)",
            size * 1e3,
            MAX_SIZE * 1e3
        );
    }
    let place = Placement {
        size,
        centre,
        max_height: MAX_HEIGHT,
    };
    let goal = match (&sil, shape) {
        (Some(s), _) => extruded(s, place, volume, k),
        (None, Shape::Stamp(r)) => stamp(place, *r, volume, k),
        (None, _) => unreachable!("every other shape has a silhouette"),
    }
    .with_context(|| name.clone())?;
    Ok((name, goal, size))
}

/// Runs `clayform goal`.
pub fn run(args: GoalArgs) -> anyhow::Result<()> {
    let (scene, _) = scenes::load(&args.scene)?;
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
    let (name, goal, size) = make(&scene, &shape, args.size, args.height, centre, args.points)?;
    let tmp = args.out.with_extension("partial");
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
    }
    write_points_f32(&tmp, &goal.points)?;
    std::fs::rename(&tmp, &args.out).with_context(|| args.out.display().to_string())?;
    let preview = args.out.with_extension("png");
    let h = size / 2.0 + 0.005;
    write_panels(
        &preview,
        &[vec![
            Panel {
                points: &goal.points,
                axes: (0, 1),
                color: [40, 90, 220],
            },
            Panel {
                points: &goal.points,
                axes: (0, 2),
                color: [40, 90, 220],
            },
        ]],
        [centre[0] - h, centre[1] - h, -0.005],
        [centre[0] + h, centre[1] + h, 2.0 * h - 0.005],
        320,
    )?;
    eprintln!(
        "goal {name}: {} points, {:.0} mm across, {:.1} mm tall, {:.1} cm³ (the {} object's); wrote {} and {}",
        goal.points.len(),
        size * 1e3,
        goal.height * 1e3,
        volume * 1e6,
        scene.name,
        args.out.display(),
        preview.display()
    );
    println!(
        "{}",
        serde_json::json!({"goal": name, "points": goal.points.len(), "size": size,
            "height": goal.height, "volume": volume, "out": args.out, "preview": preview})
    );
    Ok(())
}
