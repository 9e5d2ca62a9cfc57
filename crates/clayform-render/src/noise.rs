//! Depth-sensor noise of an active-stereo camera (RealSense D435): depth error growing with z²,
//! no return at grazing incidence and, with some probability, on depth discontinuities (where
//! the stereo matcher fails in the real sensor), and a measurable range. Seeded: the same seed
//! gives the same image.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::NoiseConfig;

/// Standard deviation of the depth error at depth `z` (m): `z² · subpixel / (f · baseline)`.
pub fn depth_sigma(cfg: &NoiseConfig, focal_px: f64, z: f64) -> f64 {
    z * z * cfg.subpixel / (focal_px * cfg.baseline)
}

/// Turns a rendered depth map (camera z in m, `∞` or 0 = nothing) into sensor millimetres:
/// noise and dropouts when `seed` is given, then the range limits, rounding to whole
/// millimetres (0 = no return). `cos_incidence` is |cos| of the angle between the viewing ray
/// and the surface normal per pixel; `focal_px` the native focal length.
pub fn sensor_depth(
    depth: &[f32],
    cos_incidence: &[f32],
    width: usize,
    cfg: &NoiseConfig,
    focal_px: f64,
    seed: Option<u64>,
) -> Vec<u16> {
    let height = depth.len() / width.max(1);
    let valid = |z: f32| z.is_finite() && z > 0.0;
    let mut rng = seed.map(ChaCha8Rng::seed_from_u64);
    let cos_start = cfg.grazing_deg.to_radians().cos();
    let mut out = vec![0u16; depth.len()];
    for y in 0..height {
        for x in 0..width {
            let k = y * width + x;
            let z = depth[k];
            if !valid(z) {
                continue;
            }
            let mut zf = z as f64;
            if let Some(rng) = rng.as_mut() {
                // Draws happen in a fixed order whatever the outcome, so one pixel's fate does
                // not shift its neighbours' noise.
                let (u_edge, u_graze, g) = (rng.r#gen::<f64>(), rng.r#gen::<f64>(), gaussian(rng));
                let edge = [(0i64, -1i64), (0, 1), (-1, 0), (1, 0)]
                    .iter()
                    .any(|&(dx, dy)| {
                        let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                        if nx < 0 || ny < 0 || nx >= width as i64 || ny >= height as i64 {
                            return false;
                        }
                        let zn = depth[ny as usize * width + nx as usize];
                        !valid(zn) || (zn - z).abs() as f64 > cfg.edge_threshold
                    });
                if edge && u_edge < cfg.edge_dropout {
                    continue;
                }
                let c = cos_incidence[k].clamp(0.0, 1.0) as f64;
                if c < cos_start {
                    // Linear in angle from the start angle (kept) to 90° (always lost).
                    let theta = c.acos();
                    let start = cfg.grazing_deg.to_radians();
                    let p = (theta - start) / (std::f64::consts::FRAC_PI_2 - start).max(1e-9);
                    if u_graze < p {
                        continue;
                    }
                }
                zf += g * depth_sigma(cfg, focal_px, zf);
            }
            if zf < cfg.min_range || zf > cfg.max_range {
                continue;
            }
            out[k] = (zf * 1000.0).round().clamp(1.0, u16::MAX as f64) as u16;
        }
    }
    out
}

/// A standard normal sample (Box–Muller; one of the pair, for a fixed number of draws).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.r#gen::<f64>();
    let u2: f64 = rng.r#gen::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A seed for one image, mixed from the dataset seed, episode, frame and camera (SplitMix64).
pub fn image_seed(seed: u64, episode: u64, frame: u64, camera: u64) -> u64 {
    let mut s = seed;
    for v in [episode, frame, camera] {
        s = splitmix(s ^ splitmix(v.wrapping_add(0x9E37_79B9_7F4A_7C15)));
    }
    s
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(v: &[u16]) -> (f64, f64) {
        let v: Vec<f64> = v.iter().map(|&x| x as f64).collect();
        clayform_geom::math::mean_std(&v)
    }

    #[test]
    fn sigma_grows_with_z_squared_and_is_seeded() {
        let cfg = NoiseConfig {
            // Large enough to measure through the 1 mm quantisation.
            subpixel: 0.5,
            ..NoiseConfig::default()
        };
        let (w, h) = (200, 200);
        let cos = vec![1.0f32; w * h];
        let mut sig = Vec::new();
        for z in [0.5f32, 1.0] {
            let d = vec![z; w * h];
            let out = sensor_depth(&d, &cos, w, &cfg, 400.0, Some(7));
            let (m, s) = stats(&out);
            assert!((m - z as f64 * 1000.0).abs() < 0.2, "{m}");
            let want = depth_sigma(&cfg, 400.0, z as f64) * 1000.0;
            // Uniform rounding adds 1/12 mm² of variance.
            let got = (s * s - 1.0 / 12.0).max(0.0).sqrt();
            assert!((got / want - 1.0).abs() < 0.05, "z {z}: {got} vs {want}");
            sig.push(got);
            assert_eq!(out, sensor_depth(&d, &cos, w, &cfg, 400.0, Some(7)));
            assert_ne!(out, sensor_depth(&d, &cos, w, &cfg, 400.0, Some(8)));
        }
        assert!((sig[1] / sig[0] - 4.0).abs() < 0.3);
    }

    #[test]
    fn dropouts_at_grazing_angles_and_edges_and_range() {
        let cfg = NoiseConfig::default();
        let (w, h) = (100, 100);
        // Left half at 0.4 m seen head-on, right half at 0.6 m at 85° incidence.
        let mut d = vec![0.4f32; w * h];
        let mut cos = vec![1.0f32; w * h];
        for y in 0..h {
            for x in w / 2..w {
                d[y * w + x] = 0.6;
                cos[y * w + x] = 85f32.to_radians().cos();
            }
        }
        let out = sensor_depth(&d, &cos, w, &cfg, 380.0, Some(1));
        let lost = |x0: usize, x1: usize| {
            let mut n = 0;
            for y in 0..h {
                for x in x0..x1 {
                    n += (out[y * w + x] == 0) as usize;
                }
            }
            n as f64 / ((x1 - x0) * h) as f64
        };
        assert_eq!(lost(0, w / 2 - 1), 0.0);
        // (85 − 75) / (90 − 75) of the grazing pixels are lost.
        assert!((lost(w / 2 + 1, w) - 2.0 / 3.0).abs() < 0.05);
        // The edge column: half lost to the edge, the rest as before.
        assert!((lost(w / 2 - 1, w / 2) - 0.5).abs() < 0.2);
        // Without noise: exact millimetres, the range still applies.
        let d2 = vec![0.4004f32, 0.05, 3.5, f32::INFINITY];
        let out = sensor_depth(&d2, &[1.0; 4], 4, &cfg, 380.0, None);
        assert_eq!(out, vec![400, 0, 0, 0]);
    }
}
