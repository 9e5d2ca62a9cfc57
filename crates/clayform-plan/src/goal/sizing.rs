//! How large a goal is: a letter, word, silhouette, stamp or mesh sized to hold the object's
//! volume inside the workspace (what `clayform goal` and `clayform shape --goal` draw).

use std::path::PathBuf;

use clayform_geom::io::png::read_rgb;
use clayform_geom::io::read_mesh;

use super::{Goal, MAX_STROKE, Placement, Silhouette, extruded, stamp, stroke_for};
use crate::{PlanError, Result};

/// Tallest goal the occupancy grid holds with a margin (its z range ends at 0.07 m).
pub const MAX_HEIGHT: f64 = 0.06;
/// Widest goal the 0.2 m workspace holds with a margin.
pub const MAX_SIZE: f64 = 0.19;

/// How much taller than the object a letter stands by default: a gripper squeezes material in
/// and up, so a letter it can pinch out of the object fits the object's footprint and is
/// taller than it.
pub const LETTER_RISE: f64 = 1.5;

/// What a goal is made from.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A letter or digit (A–Z, 0–9).
    Letter(char),
    /// A short word, its letters side by side.
    Text(String),
    /// A silhouette: white shape on black, PNG.
    Png(PathBuf),
    /// A two-layer stamp of this height ratio H1/H2.
    Stamp(f64),
    /// A closed mesh (.ply or .obj), scaled to the object's volume.
    Mesh(PathBuf),
}

/// How large a goal is asked to be; what is not given follows from the object.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Dims {
    /// The longer side on the plane (m).
    pub size: Option<f64>,
    /// Extrusion height (m).
    pub height: Option<f64>,
    /// A letter's stroke width in glyph cells (1: the font's own).
    pub stroke: Option<f64>,
}

/// The object a goal is made of: its footprint's area (m²) and its height (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Object {
    /// Area of the footprint on the plane (m²).
    pub area: f64,
    /// Height (m).
    pub height: f64,
}

impl Object {
    /// The volume the goal must hold (m³).
    pub fn volume(&self) -> f64 {
        self.area * self.height
    }
}

/// A sized goal.
#[derive(Clone, Debug, PartialEq)]
pub struct SizedGoal {
    /// What it is, e.g. `letter X`.
    pub name: String,
    /// Its points and height.
    pub goal: Goal,
    /// Its longer side on the plane (m).
    pub size: f64,
}

fn input(m: String) -> PlanError {
    PlanError::Input(m)
}

/// The goal `shape` holding the volume of `object`, `k` points centred at `centre`.
///
/// A letter is as wide as the object's footprint (the side of a square of its area) and
/// [`LETTER_RISE`] times as tall, its strokes as thick as that takes (then taller, up to
/// [`MAX_HEIGHT`], where even the widest strokes do not hold the volume). Any two of `size`,
/// `height` and `stroke` fix the third. A word keeps the font's strokes and the object's
/// height (no word fits a slab's footprint); a PNG is drawn as given, as tall as the object by
/// default; a stamp is as wide as the object; a mesh is scaled by the volume alone.
pub fn make(
    object: Object,
    shape: &Shape,
    dims: Dims,
    centre: [f64; 2],
    k: usize,
) -> Result<SizedGoal> {
    let volume = object.volume();
    let footprint = object.area.sqrt();
    let given = |what: &str| input(format!("{what}: --stroke applies to --letter and --text"));
    if let Shape::Mesh(p) = shape {
        // The volume fixes a mesh's scale: there is no size or height to choose.
        if dims.size.is_some() || dims.height.is_some() || dims.stroke.is_some() {
            return Err(input(format!(
                "--mesh {}: a mesh is scaled to the object's volume; --size, --height and --stroke do not apply",
                p.display()
            )));
        }
        let (vertices, faces) = read_mesh(p)?;
        let place = Placement {
            size: MAX_SIZE,
            centre,
            max_height: MAX_HEIGHT,
        };
        let (goal, size) = super::mesh(&vertices, &faces, place, volume, k)
            .map_err(|e| input(format!("{}: {e}", p.display())))?;
        return Ok(SizedGoal {
            name: format!("mesh {}", p.display()),
            goal,
            size,
        });
    }
    let (name, sil) = match shape {
        Shape::Letter(c) => {
            let name = format!("letter {c}");
            let glyph = Silhouette::letter(*c)?;
            let sil = bold_letter(&glyph, dims, footprint, object.height, volume)
                .map_err(|e| input(format!("{name}: {e}")))?;
            (name, Some(sil))
        }
        Shape::Text(t) => {
            let name = format!("text {t}");
            let glyphs = Silhouette::text(t)?;
            let sil = match dims.stroke {
                Some(w) => glyphs.bold(w).map_err(|e| input(format!("{name}: {e}")))?,
                None => glyphs,
            };
            (name, Some(sil))
        }
        Shape::Png(p) => {
            if dims.stroke.is_some() {
                return Err(given(&format!("--png {}", p.display())));
            }
            let img = read_rgb(p)?;
            let sil =
                Silhouette::from_image(&img).map_err(|e| input(format!("{}: {e}", p.display())))?;
            (format!("png {}", p.display()), Some(sil))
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
        Shape::Stamp(_) if dims.height.is_some() => {
            return Err(input(format!(
                "{name}: a stamp's heights follow from its ratio and the object's volume; give --size, not --height"
            )));
        }
        Shape::Text(_) | Shape::Png(_) if dims.size.is_some() && dims.height.is_some() => {
            return Err(input(format!(
                "{name}: --size and --height: give one (the object's volume fixes the other)"
            )));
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
            let h = dims.height.unwrap_or(object.height);
            (volume / (h * s.area(1.0))).sqrt()
        }
    };
    if !(size > 0.0 && size <= MAX_SIZE) {
        return Err(input(format!(
            "{name}: {:.0} mm across does not fit the {:.0} mm workspace (give a smaller --size or a larger --height)",
            size * 1e3,
            MAX_SIZE * 1e3
        )));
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
    .map_err(|e| input(format!("{name}: {e}")))?;
    Ok(SizedGoal { name, goal, size })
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
) -> Result<Silhouette> {
    let stroke = match (dims.stroke, dims.size, dims.height) {
        (Some(_), Some(_), Some(_)) => {
            return Err(input(
                "--size, --height and --stroke: give at most two (the object's volume fixes the third)"
                    .into(),
            ));
        }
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
    glyph.bold(stroke)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SLAB: Object = Object {
        area: 0.07 * 0.07,
        height: 0.02,
    };

    #[test]
    fn a_letter_holds_the_volume_and_spans_the_footprint() {
        let g = make(SLAB, &Shape::Letter('X'), Dims::default(), [0.0; 2], 300).unwrap();
        assert_eq!(g.name, "letter X");
        assert!((g.size - 0.07).abs() < 1e-12);
        assert_eq!(g.goal.points.len(), 300);
        // LETTER_RISE times the slab's height, to the strokes' sub-cell steps.
        let rise = g.goal.height / (LETTER_RISE * SLAB.height);
        assert!((rise - 1.0).abs() < 0.03, "{}", g.goal.height);
    }

    #[test]
    fn too_many_dimensions_are_refused() {
        let dims = Dims {
            size: Some(0.05),
            height: Some(0.02),
            stroke: Some(1.0),
        };
        let e = make(SLAB, &Shape::Letter('X'), dims, [0.0; 2], 300).unwrap_err();
        assert!(e.to_string().contains("give at most two"), "{e}");
        let wide = Dims {
            size: Some(0.5),
            ..Dims::default()
        };
        let e = make(SLAB, &Shape::Stamp(0.5), wide, [0.0; 2], 300).unwrap_err();
        assert!(e.to_string().contains("does not fit"), "{e}");
    }
}
