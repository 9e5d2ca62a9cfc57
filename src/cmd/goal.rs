//! `clayform goal`: a goal shape holding the scene's object volume, as points and a picture.

use anyhow::Context;
use clayform_geom::io::npy::write_points_f32;
use clayform_geom::io::png::read_rgb;
use clayform_geom::io::read_mesh;
use clayform_plan::goal::{Goal, MAX_STROKE, Placement, Silhouette, extruded, stamp, stroke_for};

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

/// How large a goal is asked to be; what is not given follows from the object.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Dims {
    /// The longer side on the plane (m).
    pub size: Option<f64>,
    /// Extrusion height (m).
    pub height: Option<f64>,
    /// A letter's stroke width in glyph cells (1: the font's own).
    pub stroke: Option<f64>,
}

/// How much taller than the object a letter stands by default: a gripper squeezes material in
/// and up, so a letter it can pinch out of the object fits the object's footprint and is
/// taller than it.
const LETTER_RISE: f64 = 1.5;

/// The goal of `shape` holding the volume of `scene`'s object, `k` points: its name, the goal
/// and its size across.
///
/// A letter is as wide as the object's footprint (the side of a square of its area) and
/// [`LETTER_RISE`] times as tall, its strokes as thick as that takes (then taller, up to
/// [`MAX_HEIGHT`], where even the widest strokes do not hold the volume). Any two of `--size`,
/// `--height` and `--stroke` fix the third. A word keeps the font's strokes and the object's
/// height (no word fits a slab's footprint); a PNG is drawn as given, as tall as the object by
/// default; a stamp is as wide as the object; a mesh is scaled by the volume alone.
pub(crate) fn make(
    scene: &clayform_sim::Scene,
    shape: &Shape,
    dims: Dims,
    centre: [f64; 2],
    k: usize,
) -> anyhow::Result<(String, Goal, f64)> {
    let object = &scene.object.shape;
    let volume = object.area() * object.height();
    let footprint = object.area().sqrt();
    let given = |what: &str| anyhow::anyhow!("{what}: --stroke applies to --letter and --text");
    if let Shape::Mesh(p) = shape {
        // The volume fixes a mesh's scale: there is no size or height to choose.
        if dims.size.is_some() || dims.height.is_some() || dims.stroke.is_some() {
            anyhow::bail!(
                "--mesh {}: a mesh is scaled to the object's volume; --size, --height and --stroke do not apply",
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
        Shape::Letter(c) => {
            let name = format!("letter {c}");
            let glyph = Silhouette::letter(*c)?;
            let sil = bold_letter(&glyph, dims, footprint, object.height(), volume)
                .with_context(|| name.clone())?;
            (name, Some(sil))
        }
        Shape::Text(t) => {
            let name = format!("text {t}");
            let glyphs = Silhouette::text(t)?;
            let sil = match dims.stroke {
                Some(w) => glyphs.bold(w).with_context(|| name.clone())?,
                None => glyphs,
            };
            (name, Some(sil))
        }
        Shape::Png(p) => {
            if dims.stroke.is_some() {
                return Err(given(&format!("--png {}", p.display())));
            }
            let img = read_rgb(p)?;
            (
                format!("png {}", p.display()),
                Some(Silhouette::from_image(&img).with_context(|| p.display().to_string())?),
            )
        }
        Shape::Stamp(r) => {
            if dims.stroke.is_some() {
                return Err(given(&format!("--stamp {r}")));
            }
            (format!("stamp {r}"), None)
        }
        Shape::Mesh(_) => unreachable!("handled above"),
    };
    match shape {
        Shape::Stamp(_) if dims.height.is_some() => anyhow::bail!(
            "{name}: a stamp's heights follow from its ratio and the object's volume; give --size, not --height"
        ),
        Shape::Text(_) | Shape::Png(_) if dims.size.is_some() && dims.height.is_some() => {
            anyhow::bail!(
                "{name}: --size and --height: give one (the object's volume fixes the other)"
            )
        }
        _ => {}
    }
    // A letter is as wide as the object unless its stroke and height fix its size.
    let letter =
        matches!(shape, Shape::Letter(_)) && !(dims.stroke.is_some() && dims.height.is_some());
    let size = match (&sil, dims.size) {
        (_, Some(s)) => s,
        (None, None) => footprint,
        (Some(_), None) if letter => footprint,
        // The size at which the extrusion is `h` tall: area(size) · h = volume, area ∝ size².
        (Some(s), None) => {
            let h = dims.height.unwrap_or(object.height());
            (volume / (h * s.area(1.0))).sqrt()
        }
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

/// A letter's glyph with the strokes `dims` asks for, or that hold `volume` at its size and
/// height (defaults: `footprint` across, [`LETTER_RISE`] × `height` tall, then as tall as the
/// widest strokes need, up to [`MAX_HEIGHT`]). With a stroke and a height but no size, the
/// size follows later (in [`make`]), as for any silhouette.
fn bold_letter(
    glyph: &Silhouette,
    dims: Dims,
    footprint: f64,
    height: f64,
    volume: f64,
) -> anyhow::Result<Silhouette> {
    let stroke = match (dims.stroke, dims.size, dims.height) {
        (Some(_), Some(_), Some(_)) => anyhow::bail!(
            "--size, --height and --stroke: give at most two (the object's volume fixes the third)"
        ),
        (Some(w), _, _) => w,
        (None, s, Some(h)) => stroke_for(glyph, s.unwrap_or(footprint), h, volume)?,
        (None, s, None) => {
            let size = s.unwrap_or(footprint);
            // Too little room at the usual height: as tall as the widest strokes need.
            let thick = volume / glyph.bold(MAX_STROKE)?.area(size);
            let h = (LETTER_RISE * height).max(thick.min(MAX_HEIGHT));
            stroke_for(glyph, size, h, volume)?
        }
    };
    Ok(glyph.bold(stroke)?)
}

/// Whether `a` and `b` name one existing file (a path that does not exist names none).
fn same_file(a: &std::path::Path, b: &std::path::Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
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
    let (name, goal, size) = make(&scene, &shape, dims, centre, args.points)?;
    let tmp = args.out.with_extension("partial");
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
    }
    write_points_f32(&tmp, &goal.points)?;
    std::fs::rename(&tmp, &args.out).with_context(|| args.out.display().to_string())?;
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
