//! `clayform goal`: a goal shape holding the scene's object volume, as points and a picture.

use anyhow::Context;
use clayform_geom::io::npy::write_points_f32;
use clayform_geom::io::png::read_rgb;
use clayform_plan::goal::{Placement, Silhouette, extruded, stamp};

use crate::args::GoalArgs;
use crate::preview::{Panel, write_panels};
use crate::scenes;

/// Tallest goal the occupancy grid holds with a margin (its z range ends at 0.07 m).
const MAX_HEIGHT: f64 = 0.06;
/// Widest goal the 0.2 m workspace holds with a margin.
const MAX_SIZE: f64 = 0.19;

/// Runs `clayform goal`.
pub fn run(args: GoalArgs) -> anyhow::Result<()> {
    let (scene, _) = scenes::load(&args.scene)?;
    let shape = &scene.object.shape;
    let volume = shape.area() * shape.height();
    let centre = [args.centre[0], args.centre[1]];
    let (name, sil) = if let Some(c) = args.letter {
        (format!("letter {c}"), Some(Silhouette::letter(c)?))
    } else if let Some(t) = &args.text {
        (format!("text {t}"), Some(Silhouette::text(t)?))
    } else if let Some(p) = &args.png {
        let img = read_rgb(p)?;
        (
            format!("png {}", p.display()),
            Some(Silhouette::from_image(&img).with_context(|| p.display().to_string())?),
        )
    } else {
        (
            format!("stamp {}", args.stamp.expect("clap: one shape")),
            None,
        )
    };
    let size = match (&sil, args.size, args.height) {
        (_, Some(s), _) => s,
        // The size at which the extrusion is `h` tall: filled·(size/side)²·h = volume.
        (Some(s), None, h) => {
            let h = h.unwrap_or(shape.height());
            s.width.max(s.height) as f64 * (volume / (h * s.filled() as f64)).sqrt()
        }
        (None, None, _) => shape.area().sqrt(),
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
    let goal = match (&sil, args.stamp) {
        (Some(s), _) => extruded(s, place, volume, args.points),
        (None, Some(r)) => stamp(place, r, volume, args.points),
        (None, None) => unreachable!("clap requires one shape"),
    }
    .with_context(|| name.clone())?;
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
