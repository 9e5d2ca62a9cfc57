//! A contact sheet of one stored frame: the cameras' RGB views, their depth maps colour-mapped,
//! and orthographic renderings of the oracle occupancy (top, front, side) — beside them those of
//! `occ_gt.npy` when the RGB-D pipeline has run.

use std::path::Path;

use clayform_geom::io::npy::read_array_shaped;
use clayform_geom::io::png::{RgbImage, read_depth, read_rgb};

use crate::error::{DataError, Result};
use crate::layout::*;
use crate::manifest::{DatasetRecord, read_json};

/// Class colours of the oracle views (empty is the background).
const CLASS_COLORS: [[u8; 3]; 4] = [[0, 0, 0], [60, 110, 230], [200, 60, 50], [150, 150, 150]];
/// Sheet background.
const PAPER: [u8; 3] = [32, 32, 36];

/// The sheet of episode `episode`, frame `frame` of the dataset in `dir`.
pub fn contact_sheet(dir: &Path, episode: usize, frame: usize) -> Result<RgbImage> {
    let record: DatasetRecord = read_json(&dir.join(DATASET_JSON))?;
    let ep = dir.join(episode_name(episode));
    if !ep.join(EPISODE_JSON).is_file() {
        return Err(DataError::invalid(
            &ep,
            format!(
                "no such complete episode (the dataset has {})",
                record.episodes
            ),
        ));
    }
    if frame >= record.frames_per_episode {
        return Err(DataError::invalid(
            &ep,
            format!(
                "no frame {frame} (frames 0..{})",
                record.frames_per_episode - 1
            ),
        ));
    }
    let fdir = ep.join(frame_dir(frame));
    let [w, h] = record.resolution;
    let cams = record.cameras;
    let (tw, th) = (w as usize, h as usize);
    let cols = cams.max(3);
    let gap = 4;
    let (sw, sh) = (cols * (tw + gap) + gap, 3 * (th + gap) + gap);
    let mut sheet = vec![0u8; sw * sh * 3];
    for px in sheet.chunks_exact_mut(3) {
        px.copy_from_slice(&PAPER);
    }
    let mut blit = |col: usize, row: usize, img: &RgbImage| {
        let (x0, y0) = (gap + col * (tw + gap), gap + row * (th + gap));
        // Centred, never larger than a tile.
        let (iw, ih) = ((img.width as usize).min(tw), (img.height as usize).min(th));
        let (ox, oy) = ((tw - iw) / 2, (th - ih) / 2);
        for y in 0..ih {
            for x in 0..iw {
                let s = (y * img.width as usize + x) * 3;
                let d = ((y0 + oy + y) * sw + x0 + ox + x) * 3;
                sheet[d..d + 3].copy_from_slice(&img.data[s..s + 3]);
            }
        }
    };
    for c in 0..cams {
        blit(c, 0, &read_rgb(&fdir.join(rgb_name(c)))?);
        let depth = read_depth(&fdir.join(depth_name(c)))?;
        blit(
            c,
            1,
            &colorize_depth(&depth.data, depth.width, depth.height),
        );
    }
    // The oracle's occupancy, and the RGB-D pipeline's beside it once `clayform occgt` has run.
    for (name, first_col) in [(OCC_ORACLE, 0), (OCC_GT, 3)] {
        let path = fdir.join(name);
        if first_col > 0 && !(cols >= 6 && path.is_file()) {
            continue;
        }
        let occ = read_array_shaped::<u8>(&path, &[Some(100), Some(100), Some(40)])?;
        for (col, img) in occupancy_views(&occ.data, clayform_geom::OCCUPANCY_DIMS, tw, th)
            .iter()
            .enumerate()
        {
            blit(first_col + col, 2, img);
        }
    }
    Ok(RgbImage {
        width: sw as u32,
        height: sh as u32,
        data: sheet,
    })
}

/// Depth in a turbo-like ramp between the 2nd and 98th percentile of the returns; black where
/// there is none.
pub fn colorize_depth(depth: &[u16], width: u32, height: u32) -> RgbImage {
    let mut valid: Vec<u16> = depth.iter().copied().filter(|&d| d > 0).collect();
    valid.sort_unstable();
    let (lo, hi) = if valid.is_empty() {
        (0.0, 1.0)
    } else {
        let q = |f: f64| valid[((valid.len() - 1) as f64 * f) as usize] as f64;
        (q(0.02), q(0.98).max(q(0.02) + 1.0))
    };
    let mut data = Vec::with_capacity(depth.len() * 3);
    for &d in depth {
        if d == 0 {
            data.extend_from_slice(&[0, 0, 0]);
        } else {
            let t = ((d as f64 - lo) / (hi - lo)).clamp(0.0, 1.0);
            data.extend_from_slice(&ramp(t));
        }
    }
    RgbImage {
        width,
        height,
        data,
    }
}

/// Near (t = 0) red through yellow and green to far (t = 1) blue.
fn ramp(t: f64) -> [u8; 3] {
    let stops = [
        [180.0, 20.0, 20.0],
        [250.0, 200.0, 40.0],
        [60.0, 200.0, 90.0],
        [40.0, 120.0, 230.0],
        [30.0, 30.0, 120.0],
    ];
    let x = t * (stops.len() - 1) as f64;
    let i = (x.floor() as usize).min(stops.len() - 2);
    let f = x - i as f64;
    std::array::from_fn(|c| (stops[i][c] * (1.0 - f) + stops[i + 1][c] * f) as u8)
}

/// Top, front and side orthographic views of a class grid, each fitted into `tw × th`.
pub fn occupancy_views(occ: &[u8], dims: [usize; 3], tw: usize, th: usize) -> Vec<RgbImage> {
    [View::Top, View::Front, View::Side]
        .into_iter()
        .map(|v| oracle_view(occ, dims, v, tw, th))
        .collect()
}

#[derive(Clone, Copy)]
enum View {
    Top,
    Front,
    Side,
}

/// An orthographic view of the labelled voxels: the first non-empty voxel along the view ray,
/// in its class colour, darker with distance.
fn oracle_view(occ: &[u8], dims: [usize; 3], view: View, tw: usize, th: usize) -> RgbImage {
    let [nx, ny, nz] = dims;
    let at = |i: usize, j: usize, k: usize| occ[(i * ny + j) * nz + k];
    // (columns, rows, depth) extents and the voxel for (u, v, d).
    let (cu, cv, cd) = match view {
        View::Top => (nx, ny, nz),
        View::Front => (nx, nz, ny),
        View::Side => (ny, nz, nx),
    };
    let voxel = |u: usize, v: usize, d: usize| match view {
        // Looking down: rows run toward −y, nearest first from the top.
        View::Top => at(u, cv - 1 - v, cd - 1 - d),
        // Looking along +y from the front: rows from the top (z high).
        View::Front => at(u, d, cv - 1 - v),
        // Looking along −x from the +x side: columns run along y.
        View::Side => at(cd - 1 - d, u, cv - 1 - v),
    };
    let scale = (tw / cu).min(th / cv).max(1);
    let (iw, ih) = ((cu * scale).min(tw), (cv * scale).min(th));
    let mut data = vec![0u8; iw * ih * 3];
    for v in 0..cv {
        for u in 0..cu {
            let hit = (0..cd).find_map(|d| {
                let c = voxel(u, v, d);
                (c != 0 && c != 255).then_some((c, d))
            });
            let color = match hit {
                Some((c, d)) => {
                    let shade = 1.0 - 0.6 * d as f64 / cd as f64;
                    CLASS_COLORS[(c as usize).min(3)].map(|x| (x as f64 * shade) as u8)
                }
                None => [12, 12, 14],
            };
            for y in v * scale..((v + 1) * scale).min(ih) {
                for x in u * scale..((u + 1) * scale).min(iw) {
                    data[(y * iw + x) * 3..(y * iw + x) * 3 + 3].copy_from_slice(&color);
                }
            }
        }
    }
    RgbImage {
        width: iw as u32,
        height: ih as u32,
        data,
    }
}
