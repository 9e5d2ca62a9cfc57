//! What the training commands share: the held-out split, checkpoint paths, the command line
//! recorded in a model file, Adam's state in checkpoints, and the loss curve.

use std::path::{Path, PathBuf};

use burn::optim::{AdamConfig, ModuleOptimizer};
use burn::tensor::Bytes;

/// Training episodes and held-out ones: the last `holdout` share.
pub(crate) fn split(episodes: &[usize], holdout: f64) -> anyhow::Result<(Vec<usize>, Vec<usize>)> {
    if !(0.0..1.0).contains(&holdout) {
        anyhow::bail!("--holdout {holdout}: must be in [0, 1)");
    }
    let held = ((episodes.len() as f64) * holdout).ceil() as usize;
    let train = episodes.len().saturating_sub(held);
    if train == 0 {
        anyhow::bail!(
            "{} episodes leave none to train on with --holdout {holdout}",
            episodes.len()
        );
    }
    Ok((episodes[..train].to_vec(), episodes[train..].to_vec()))
}

pub(crate) fn checkpoint_path(out: &Path) -> PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(".ckpt");
    PathBuf::from(s)
}

pub(crate) fn loss_png_path(out: &Path) -> PathBuf {
    out.with_extension("loss.png")
}

/// The command line, under the program's own name (not the path it was started from).
pub(crate) fn command_line() -> String {
    std::iter::once("clayform".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Adam's state for a checkpoint.
pub(crate) fn optimizer_state(optim: &ModuleOptimizer) -> anyhow::Result<Bytes> {
    optim
        .into_bytes()
        .map_err(|e| anyhow::anyhow!("optimizer state: {e:?}"))
}

/// Adam, with the state a checkpoint `ckpt` kept, if any.
pub(crate) fn resumed_optimizer(
    ckpt: &Path,
    state: Option<Bytes>,
) -> anyhow::Result<ModuleOptimizer> {
    let optim = AdamConfig::new().init();
    Ok(match state {
        Some(b) => optim
            .from_bytes(b)
            .map_err(|e| anyhow::anyhow!("{}: optimizer state: {e:?}", ckpt.display()))?,
        None => optim,
    })
}

/// A line plot of the loss per epoch.
pub(crate) fn write_loss_png(path: &Path, losses: &[f64]) -> anyhow::Result<()> {
    let (w, h, m) = (480u32, 300u32, 30u32);
    let mut img = clayform_geom::io::png::RgbImage {
        width: w,
        height: h,
        data: vec![255; (w * h * 3) as usize],
    };
    let mut put = |x: i64, y: i64, c: [u8; 3]| {
        if x >= 0 && y >= 0 && (x as u32) < w && (y as u32) < h {
            let o = ((y as u32 * w + x as u32) * 3) as usize;
            img.data[o..o + 3].copy_from_slice(&c);
        }
    };
    for t in m..w - m {
        put(t as i64, (h - m) as i64, [0, 0, 0]);
    }
    for t in m..h - m {
        put(m as i64, t as i64, [0, 0, 0]);
    }
    let finite: Vec<f64> = losses.iter().copied().filter(|v| v.is_finite()).collect();
    if !finite.is_empty() {
        let hi = finite.iter().cloned().fold(f64::MIN, f64::max);
        let lo = finite
            .iter()
            .cloned()
            .fold(f64::MAX, f64::min)
            .min(hi * 0.5);
        let n = losses.len().max(2) - 1;
        let at = |i: usize, v: f64| {
            let x = m as f64 + (w - 2 * m) as f64 * i as f64 / n as f64;
            let y = (h - m) as f64 - (h - 2 * m) as f64 * (v - lo) / (hi - lo).max(1e-12);
            (x, y)
        };
        for i in 0..losses.len() {
            let (x0, y0) = at(i, losses[i]);
            let (x1, y1) = if i + 1 < losses.len() {
                at(i + 1, losses[i + 1])
            } else {
                (x0, y0)
            };
            let steps = ((x1 - x0).abs().max((y1 - y0).abs()) as usize).max(1);
            for s in 0..=steps {
                let t = s as f64 / steps as f64;
                let (x, y) = (x0 + (x1 - x0) * t, y0 + (y1 - y0) * t);
                for d in -1..=1 {
                    put(x as i64, y as i64 + d, [30, 80, 200]);
                }
            }
            for dx in -2..=2 {
                for dy in -2..=2 {
                    put(x0 as i64 + dx, y0 as i64 + dy, [200, 40, 40]);
                }
            }
        }
    }
    Ok(clayform_geom::io::png::write_rgb(path, &img)?)
}
