//! Goal shapes: a silhouette in the xy plane (a letter, a short word, a PNG), extruded from the
//! plane to the height that gives it the object's volume, sampled to k points; the paper's
//! two-layer stamps; and closed meshes scaled to the object's volume (`mesh.rs`).

use clayform_geom::io::png::RgbImage;
use clayform_geom::{Point, farthest_points};

use crate::{PlanError, Result};

mod mesh;
pub mod sizing;
pub use mesh::mesh;
pub use sizing::{Dims, Object, Shape, SizedGoal, make};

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

    /// This silhouette with strokes `stroke` cells wide (1: unchanged), drawn on a grid
    /// [`BOLD_RES`] times finer and cropped to its filled cells: every filled cell grows by a
    /// disk of radius (stroke − 1)/2 cells, so that a diagonal of cells touching at their
    /// corners becomes one solid band.
    pub fn bold(&self, stroke: f64) -> Result<Silhouette> {
        if !(stroke.is_finite() && stroke >= 1.0) {
            return Err(PlanError::Input(format!(
                "stroke {stroke}: must be at least 1 (the font's own width)"
            )));
        }
        let res = BOLD_RES as f64;
        let r = (stroke - 1.0) / 2.0 * res;
        let pad = ((stroke - 1.0) / 2.0).ceil() as usize;
        let (w, h) = (
            (self.width + 2 * pad) * BOLD_RES,
            (self.height + 2 * pad) * BOLD_RES,
        );
        let mut cells = vec![false; w * h];
        for row in 0..self.height {
            for col in 0..self.width {
                if !self.at(col, row) {
                    continue;
                }
                let (x0, y0) = (
                    ((col + pad) * BOLD_RES) as f64,
                    ((row + pad) * BOLD_RES) as f64,
                );
                let span = |a: f64, n: usize| {
                    ((a - r).floor().max(0.0) as usize)..((a + res + r).ceil() as usize).min(n)
                };
                for j in span(y0, h) {
                    for i in span(x0, w) {
                        let (x, y) = (i as f64 + 0.5, j as f64 + 0.5);
                        let dx = (x0 - x).max(x - x0 - res).max(0.0);
                        let dy = (y0 - y).max(y - y0 - res).max(0.0);
                        if dx * dx + dy * dy <= r * r {
                            cells[j * w + i] = true;
                        }
                    }
                }
            }
        }
        let rows: Vec<usize> = (0..h)
            .filter(|&j| cells[j * w..(j + 1) * w].contains(&true))
            .collect();
        let cols: Vec<usize> = (0..w)
            .filter(|&i| (0..h).any(|j| cells[j * w + i]))
            .collect();
        let (Some(&r0), Some(&r1), Some(&c0), Some(&c1)) =
            (rows.first(), rows.last(), cols.first(), cols.last())
        else {
            return Err(PlanError::Input("the silhouette is empty".into()));
        };
        let (cw, ch) = (c1 - c0 + 1, r1 - r0 + 1);
        Ok(Silhouette {
            width: cw,
            height: ch,
            cells: (r0..=r1)
                .flat_map(|j| (c0..=c1).map(move |i| (j, i)))
                .map(|(j, i)| cells[j * w + i])
                .collect(),
        })
    }

    /// The area this silhouette covers when its longer side is `size` long (m²).
    pub fn area(&self, size: f64) -> f64 {
        let cell = size / self.width.max(self.height) as f64;
        self.filled() as f64 * cell * cell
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

/// A goal: its points, the extrusion height that matched the volume, and the solid.
#[derive(Clone, Debug, PartialEq)]
pub struct Goal {
    /// `k` points, FPS of a dense lattice inside the shape.
    pub points: Vec<Point>,
    /// Extrusion height (m); for stamps the total height.
    pub height: f64,
    /// The dense lattice inside the shape (spacing at most 1 mm), each point standing for an
    /// equal share of the volume: what the goal's occupancy is made from.
    pub solid: Vec<Point>,
}

/// Lattice spacing of the dense sample the goal points are drawn from (m).
const LATTICE: f64 = 0.001;

/// Sub-cells per glyph cell of a [`Silhouette::bold`] silhouette.
pub const BOLD_RES: usize = 8;

/// The widest stroke [`stroke_for`] draws (glyph cells): past it a letter is a blob.
pub const MAX_STROKE: f64 = 4.0;

/// The stroke width (glyph cells, 1 to [`MAX_STROKE`]) at which `sil`, its longer side `size`
/// long, holds `volume` extruded to `height`: a letter a gripper can pinch out of the object
/// fits its footprint and stands taller than it (pinches squeeze material in and up; they
/// never spread it), so it is the strokes that must take up the volume. Bisection: the area
/// grows with the stroke.
pub fn stroke_for(sil: &Silhouette, size: f64, height: f64, volume: f64) -> Result<f64> {
    let want = volume / height;
    let area = |w: f64| sil.bold(w).map(|b| b.area(size));
    let (thin, thick) = (area(1.0)?, area(MAX_STROKE)?);
    if want < thin {
        return Err(PlanError::Input(format!(
            "the goal is far larger than the object ({:.1} cm³): {:.0} mm across and {:.1} mm tall, even the font's own strokes hold {:.1} cm³; make it smaller or lower",
            volume * 1e6,
            size * 1e3,
            height * 1e3,
            thin * height * 1e6
        )));
    }
    if want > thick {
        return Err(PlanError::Input(format!(
            "the goal is too small for the object ({:.1} cm³): {:.0} mm across and {:.1} mm tall, even {MAX_STROKE}-cell strokes hold only {:.1} cm³; make it larger or taller",
            volume * 1e6,
            size * 1e3,
            height * 1e3,
            thick * height * 1e6
        )));
    }
    let (mut lo, mut hi) = (1.0, MAX_STROKE);
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        if area(mid)? < want {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(hi)
}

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
    let (points, solid) = layered(&[(sil, cell, 0.0, height)], place, k)?;
    Ok(Goal {
        points,
        height,
        solid,
    })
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
/// placement, FPS to `k`, and the dense lattice they are drawn from.
fn layered(
    layers: &[(&Silhouette, f64, f64, f64)],
    place: Placement,
    k: usize,
) -> Result<(Vec<Point>, Vec<Point>)> {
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
    Ok((farthest_points(&dense, k)?, dense))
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
    let (points, solid) = layered(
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
        solid,
    })
}

/// The two layers of a stamp as a state shows them: the lower layer's height `h1` and the
/// upper one's `h2` above it (m), measured against the stamp goal's own layout.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StampHeights {
    /// The lower layer: the median column top over the goal's lower square outside its upper
    /// one, above the plane.
    pub h1: f64,
    /// The upper layer: the median column top over the goal's upper square, less `h1`.
    pub h2: f64,
}

impl StampHeights {
    /// H1/H2; `None` while there is no upper layer (`h2` ≤ 0: a flat slab).
    pub fn ratio(&self) -> Option<f64> {
        (self.h2 > 0.0).then(|| self.h1 / self.h2)
    }
}

/// Column width of [`stamp_heights`] (m): the simulator's grid cell, so that a column of
/// particles always holds some.
const COLUMN: f64 = 0.003;

/// The layer heights of `points` (a dense sample of the object: particles or voxel centres)
/// over the layout of [`stamp`] placed at `place` (its `size` the lower square's side), the
/// plane at `floor`. A column's top is its highest point; each layer's height is the median
/// over its columns, so that a few stray points or a dent do not move it. Errors when either
/// region holds no points.
pub fn stamp_heights(points: &[Point], place: &Placement, floor: f64) -> Result<StampHeights> {
    let half = place.size / 2.0;
    let n = (place.size / COLUMN).ceil() as usize;
    let mut tops = vec![f64::NEG_INFINITY; n * n];
    for p in points {
        let (u, v) = (
            (p.x - place.centre[0] + half) / COLUMN,
            (p.y - place.centre[1] + half) / COLUMN,
        );
        if u < 0.0 || v < 0.0 || u >= n as f64 || v >= n as f64 {
            continue;
        }
        let t = &mut tops[v as usize * n + u as usize];
        *t = t.max(p.z - floor);
    }
    let (mut lower, mut upper) = (Vec::new(), Vec::new());
    for (i, &t) in tops.iter().enumerate() {
        if t == f64::NEG_INFINITY {
            continue;
        }
        let c = |j: usize| ((j as f64 + 0.5) * COLUMN - half).abs();
        let (dx, dy) = (c(i % n), c(i / n));
        if dx.max(dy) < half / 2.0 {
            upper.push(t);
        } else {
            lower.push(t);
        }
    }
    let median = |mut v: Vec<f64>, what: &str| -> Result<f64> {
        if v.is_empty() {
            return Err(PlanError::Input(format!(
                "stamp heights: no points over the stamp's {what} layer"
            )));
        }
        v.sort_by(f64::total_cmp);
        Ok(v[v.len() / 2])
    };
    let h1 = median(lower, "lower")?;
    let top = median(upper, "upper")?;
    Ok(StampHeights { h1, h2: top - h1 })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bold_strokes_grow_the_glyph_and_keep_it_at_stroke_one() {
        let x = Silhouette::letter('X').unwrap();
        // Stroke 1 is the glyph itself, each cell BOLD_RES × BOLD_RES sub-cells.
        let b = x.bold(1.0).unwrap();
        assert_eq!((b.width, b.height), (5 * BOLD_RES, 7 * BOLD_RES));
        assert_eq!(b.filled(), x.filled() * BOLD_RES * BOLD_RES);
        for r in 0..b.height {
            for c in 0..b.width {
                assert_eq!(b.at(c, r), x.at(c / BOLD_RES, r / BOLD_RES));
            }
        }
        // A single cell at stroke 3 is a 1 × 1 square grown by a disk of radius 1: area
        // 1 + 4 + π cells (the sub-cell grid's error is under 2 %), 3 cells across.
        let dot = Silhouette {
            width: 1,
            height: 1,
            cells: vec![true],
        };
        let d = dot.bold(3.0).unwrap();
        assert_eq!((d.width, d.height), (3 * BOLD_RES, 3 * BOLD_RES));
        let cells = d.filled() as f64 / (BOLD_RES * BOLD_RES) as f64;
        assert!(
            (cells - (5.0 + std::f64::consts::PI)).abs() < 0.16,
            "{cells}"
        );
        // The stroke that holds a volume: the area it gives matches, the letter's longer side
        // stays `size`.
        let (size, h, v) = (0.07, 0.0375, 0.07 * 0.07 * 0.025);
        // (T needs more than MAX_STROKE at this height: its default goal stands taller.)
        for c in ['X', 'K', 'A', 'M'] {
            let sil = Silhouette::letter(c).unwrap();
            let w = stroke_for(&sil, size, h, v).unwrap();
            assert!(w > 1.0 && w < MAX_STROKE, "{c}: {w}");
            let area = sil.bold(w).unwrap().area(size);
            assert!((area * h / v - 1.0).abs() < 0.03, "{c}: {area}");
        }
        let sil = Silhouette::letter('T').unwrap();
        assert!(
            stroke_for(&sil, 0.03, h, v)
                .unwrap_err()
                .to_string()
                .contains("too small")
        );
        assert!(
            stroke_for(&sil, 0.19, h, v)
                .unwrap_err()
                .to_string()
                .contains("far larger")
        );
        assert!(sil.bold(0.5).is_err());
    }

    #[test]
    fn stamp_heights_read_back_the_stamps_layers() {
        let place = Placement {
            size: 0.07,
            centre: [0.01, -0.02],
            max_height: 0.06,
        };
        let volume = 0.07 * 0.07 * 0.025;
        for ratio in [0.5, 1.0, 2.0] {
            // The stamp's layers as `stamp` computes them: its tallest point is their sum.
            let goal = stamp(place, ratio, volume, 2000).unwrap();
            let h2 = volume / (0.07 * 0.07 * ratio + 0.07 * 0.07 / 4.0);
            let h1 = ratio * h2;
            let top = goal.points.iter().map(|p| p.z).fold(f64::MIN, f64::max);
            assert!((top - (h1 + h2)).abs() < 0.001, "{ratio}: {top}");
            // Columns every 1 mm over the layout, each a few points up to its layer's top:
            // measured exactly.
            let mut pts = Vec::new();
            for i in 0..70 {
                for j in 0..70 {
                    let (dx, dy) = (i as f64 * 0.001 - 0.0345, j as f64 * 0.001 - 0.0345);
                    let t = if dx.abs().max(dy.abs()) < 0.0175 {
                        h1 + h2
                    } else {
                        h1
                    };
                    for f in [0.0, 0.5, 1.0] {
                        pts.push(Point::new(
                            place.centre[0] + dx,
                            place.centre[1] + dy,
                            0.004 + f * t,
                        ));
                    }
                }
            }
            let m = stamp_heights(&pts, &place, 0.004).unwrap();
            assert!(
                (m.h1 - h1).abs() < 1e-12 && (m.h2 - h2).abs() < 1e-12,
                "{ratio}: {m:?}"
            );
            assert!((m.ratio().unwrap() - ratio).abs() < 1e-9, "{ratio}: {m:?}");
        }
        // A flat slab has no upper layer; nothing over the stamp is an error.
        let slab: Vec<Point> = (0..30)
            .flat_map(|i| (0..30).map(move |j| (i, j)))
            .map(|(i, j)| Point::new(i as f64 * 0.002 - 0.03, j as f64 * 0.002 - 0.03, 0.025))
            .collect();
        let flat = Placement {
            centre: [0.0, 0.0],
            ..place
        };
        let m = stamp_heights(&slab, &flat, 0.0).unwrap();
        assert_eq!((m.h1, m.h2, m.ratio()), (0.025, 0.0, None));
        let away = Placement {
            centre: [1.0, 1.0],
            ..place
        };
        assert!(stamp_heights(&slab, &away, 0.0).is_err());
    }
}
