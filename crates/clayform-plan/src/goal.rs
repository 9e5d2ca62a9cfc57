//! Goal shapes: a silhouette in the xy plane (a letter, a short word, a PNG), extruded from the
//! plane to the height that gives it the object's volume, sampled to k points; and the paper's
//! two-layer stamps.

use clayform_geom::io::png::RgbImage;
use clayform_geom::{Point, farthest_points};

use crate::{PlanError, Result};

/// The embedded 5 × 7 glyphs: rows top to bottom, bit 4 the leftmost column.
const GLYPHS: [(char, [u8; 7]); 36] = [
    ('A', [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11]),
    ('B', [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E]),
    ('C', [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E]),
    ('D', [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C]),
    ('E', [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F]),
    ('F', [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10]),
    ('G', [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F]),
    ('H', [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11]),
    ('I', [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E]),
    ('J', [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C]),
    ('K', [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11]),
    ('L', [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F]),
    ('M', [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11]),
    ('N', [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11]),
    ('O', [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E]),
    ('P', [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10]),
    ('Q', [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D]),
    ('R', [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11]),
    ('S', [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E]),
    ('T', [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04]),
    ('U', [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E]),
    ('V', [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04]),
    ('W', [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A]),
    ('X', [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11]),
    ('Y', [0x11, 0x11, 0x0A, 0x04, 0x04, 0x04, 0x04]),
    ('Z', [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F]),
    ('0', [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E]),
    ('1', [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E]),
    ('2', [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F]),
    ('3', [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E]),
    ('4', [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02]),
    ('5', [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E]),
    ('6', [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E]),
    ('7', [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08]),
    ('8', [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E]),
    ('9', [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C]),
];

/// A filled region of a grid of square cells; row 0 is the top (largest y).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Silhouette {
    /// Cells per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Row-major, `true` inside.
    pub cells: Vec<bool>,
}

impl Silhouette {
    /// The glyph of `c` (A–Z, a–z as capitals, 0–9).
    pub fn letter(c: char) -> Result<Silhouette> {
        let up = c.to_ascii_uppercase();
        let rows = GLYPHS
            .iter()
            .find(|(g, _)| *g == up)
            .map(|(_, r)| r)
            .ok_or_else(|| PlanError::Input(format!("unknown letter `{c}` (known: A–Z, 0–9)")))?;
        let cells = rows
            .iter()
            .flat_map(|r| (0..5).map(move |col| r & (0x10 >> col) != 0))
            .collect();
        Ok(Silhouette {
            width: 5,
            height: 7,
            cells,
        })
    }

    /// Glyphs side by side, one empty column between them.
    pub fn text(text: &str) -> Result<Silhouette> {
        let glyphs: Vec<Silhouette> = text
            .chars()
            .filter(|c| !c.is_whitespace())
            .map(Silhouette::letter)
            .collect::<Result<_>>()?;
        if glyphs.is_empty() {
            return Err(PlanError::Input("empty text".into()));
        }
        let width = glyphs.len() * 6 - 1;
        let mut cells = vec![false; width * 7];
        for (g, s) in glyphs.iter().enumerate() {
            for r in 0..7 {
                for c in 0..5 {
                    cells[r * width + g * 6 + c] = s.cells[r * 5 + c];
                }
            }
        }
        Ok(Silhouette {
            width,
            height: 7,
            cells,
        })
    }

    /// The bright pixels (mean channel ≥ 128) of a white-on-black image.
    pub fn from_image(img: &RgbImage) -> Result<Silhouette> {
        let cells: Vec<bool> = img
            .data
            .chunks_exact(3)
            .map(|p| (p[0] as u32 + p[1] as u32 + p[2] as u32) >= 3 * 128)
            .collect();
        let s = Silhouette {
            width: img.width as usize,
            height: img.height as usize,
            cells,
        };
        if s.filled() == 0 {
            return Err(PlanError::Input(
                "the silhouette is empty (no white pixels on the black background)".into(),
            ));
        }
        Ok(s)
    }

    /// Filled cells.
    pub fn filled(&self) -> usize {
        self.cells.iter().filter(|&&c| c).count()
    }

    /// Whether the cell at column `c`, row `r` is filled.
    pub fn at(&self, c: usize, r: usize) -> bool {
        self.cells[r * self.width + c]
    }
}

/// Where a goal goes and how big it is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    /// The silhouette's longer side (m).
    pub size: f64,
    /// Its centre on the plane (m).
    pub centre: [f64; 2],
    /// Tallest acceptable goal (m); beyond it the object cannot fill the shape.
    pub max_height: f64,
}

/// A goal: its points and the extrusion height that matched the volume.
#[derive(Clone, Debug, PartialEq)]
pub struct Goal {
    /// `k` points, FPS of a dense lattice inside the shape.
    pub points: Vec<Point>,
    /// Extrusion height (m); for stamps the total height.
    pub height: f64,
}

/// Lattice spacing of the dense sample the goal points are drawn from (m).
const LATTICE: f64 = 0.001;

/// The silhouette extruded from z = 0 to the height at which it holds `volume` (m³), sampled
/// to `k` points.
pub fn extruded(sil: &Silhouette, place: Placement, volume: f64, k: usize) -> Result<Goal> {
    let n = sil.filled();
    if n == 0 {
        return Err(PlanError::Input("the silhouette is empty".into()));
    }
    let cell = place.size / sil.width.max(sil.height) as f64;
    let area = n as f64 * cell * cell;
    let height = volume / area;
    check_height(height, place.max_height, volume)?;
    layered(&[(sil, cell, 0.0, height)], place, k).map(|points| Goal { points, height })
}

fn check_height(height: f64, max: f64, volume: f64) -> Result<()> {
    if height > max {
        return Err(PlanError::Input(format!(
            "the goal is too small for the object ({:.1} cm³): it would be {:.1} mm tall (at most {:.1} mm); make it larger",
            volume * 1e6,
            height * 1e3,
            max * 1e3
        )));
    }
    if height < LATTICE * 2.0 {
        return Err(PlanError::Input(format!(
            "the goal is far larger than the object ({:.1} cm³): it would be {:.2} mm thin; make it smaller",
            volume * 1e6,
            height * 1e3
        )));
    }
    Ok(())
}

/// Points of stacked extrusions `(silhouette, cell size, z from, z to)`, centred on the
/// placement, FPS to `k`.
fn layered(
    layers: &[(&Silhouette, f64, f64, f64)],
    place: Placement,
    k: usize,
) -> Result<Vec<Point>> {
    let mut dense = Vec::new();
    for &(sil, cell, z0, z1) in layers {
        let (w, h) = (sil.width as f64 * cell, sil.height as f64 * cell);
        let per = (cell / LATTICE).ceil().max(1.0) as usize;
        let step = cell / per as f64;
        let nz = ((z1 - z0) / LATTICE).ceil().max(1.0) as usize;
        let dz = (z1 - z0) / nz as f64;
        for r in 0..sil.height {
            for c in 0..sil.width {
                if !sil.at(c, r) {
                    continue;
                }
                for i in 0..per {
                    for j in 0..per {
                        let x =
                            place.centre[0] - w / 2.0 + (c as f64) * cell + (i as f64 + 0.5) * step;
                        let y =
                            place.centre[1] + h / 2.0 - (r as f64) * cell - (j as f64 + 0.5) * step;
                        for l in 0..nz {
                            dense.push(Point::new(x, y, z0 + (l as f64 + 0.5) * dz));
                        }
                    }
                }
            }
        }
    }
    if dense.len() < k {
        return Err(PlanError::Input(format!(
            "only {} lattice points for a {k}-point goal",
            dense.len()
        )));
    }
    Ok(farthest_points(&dense, k)?)
}

/// The paper's two-layer stamp: a square of side `place.size` from the plane to `h1`, and on
/// it a centred square of half the side from `h1` to `h1 + h2`, with `h1 / h2 = ratio` and the
/// object's `volume`.
pub fn stamp(place: Placement, ratio: f64, volume: f64, k: usize) -> Result<Goal> {
    if !(ratio.is_finite() && ratio > 0.0) {
        return Err(PlanError::Input(format!(
            "stamp ratio H1/H2 = {ratio}: must be positive"
        )));
    }
    let full = Silhouette {
        width: 2,
        height: 2,
        cells: vec![true; 4],
    };
    let upper = Silhouette {
        width: 1,
        height: 1,
        cells: vec![true],
    };
    let (a1, a2) = (place.size * place.size, place.size * place.size / 4.0);
    let h2 = volume / (a1 * ratio + a2);
    let h1 = ratio * h2;
    check_height(h1 + h2, place.max_height, volume)?;
    let points = layered(
        &[
            (&full, place.size / 2.0, 0.0, h1),
            (&upper, place.size / 2.0, h1, h1 + h2),
        ],
        place,
        k,
    )?;
    Ok(Goal {
        points,
        height: h1 + h2,
    })
}
