//! Quick-look pictures of particle sets: orthographic top and side views, depth-shaded, for the
//! files a person opens after a run (the full renderer lives in clayform-render).

use std::path::Path;

use clayform_geom::Point;
use clayform_geom::io::png::{RgbImage, write_rgb};

/// One panel: points projected along an axis onto the plane of the other two.
pub struct Panel<'a> {
    /// The points.
    pub points: &'a [Point],
    /// Axes shown as (horizontal, vertical); the remaining one is depth.
    pub axes: (usize, usize),
    /// Colour.
    pub color: [u8; 3],
}

/// Draws panels side by side over the world box `lo..hi` and writes a PNG.
pub fn write_panels(
    path: &Path,
    rows: &[Vec<Panel<'_>>],
    lo: [f64; 3],
    hi: [f64; 3],
    px: u32,
) -> anyhow::Result<()> {
    let cols = rows.iter().map(Vec::len).max().unwrap_or(1) as u32;
    let (w, h) = (cols * px, rows.len() as u32 * px);
    let mut data = vec![245u8; (w * h * 3) as usize];
    for (r, row) in rows.iter().enumerate() {
        for (c, panel) in row.iter().enumerate() {
            let (a, b) = panel.axes;
            let d = 3 - a - b;
            let span = (hi[a] - lo[a]).max(hi[b] - lo[b]);
            let mut depth = vec![f64::NEG_INFINITY; (px * px) as usize];
            // Frame.
            for t in 0..px {
                for (x, y) in [(t, 0), (t, px - 1), (0, t), (px - 1, t)] {
                    let o = (((r as u32 * px + y) * w + c as u32 * px + x) * 3) as usize;
                    data[o..o + 3].copy_from_slice(&[180, 180, 180]);
                }
            }
            for p in panel.points {
                let u = ((p[a] - lo[a]) / span * (px - 1) as f64).round();
                // The bottom of the box at the bottom of the panel (the plane in side views).
                let v = ((lo[b] + span - p[b]) / span * (px - 1) as f64).round();
                if !(0.0..px as f64).contains(&u) || !(0.0..px as f64).contains(&v) {
                    continue;
                }
                let k = (v as u32 * px + u as u32) as usize;
                // Nearest to the viewer wins and is brightest: the top view looks down z, the
                // side view along +y.
                let t = ((p[d] - lo[d]) / (hi[d] - lo[d]).max(1e-9)).clamp(0.0, 1.0);
                let near = if d == 1 { 1.0 - t } else { t };
                if near > depth[k] {
                    depth[k] = near;
                    let shade = 0.45 + 0.55 * near;
                    let o =
                        (((r as u32 * px + v as u32) * w + c as u32 * px + u as u32) * 3) as usize;
                    for ch in 0..3 {
                        data[o + ch] = (panel.color[ch] as f64 * shade).min(255.0) as u8;
                    }
                }
            }
        }
    }
    write_rgb(
        path,
        &RgbImage {
            width: w,
            height: h,
            data,
        },
    )?;
    Ok(())
}
