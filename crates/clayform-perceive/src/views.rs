//! The network's input: the views' RGB images checked against their cameras, resampled to the
//! network's input size (box filter), optionally colour-jittered, normalised.

use burn::tensor::{Device, Tensor, TensorData};
use clayform_geom::Camera;
use clayform_geom::io::png::RgbImage;
use rand::Rng;
use rayon::prelude::*;

use crate::error::{PerceiveError, Result};
use crate::model::OccNetConfig;

/// Views resampled to the network's size, 8-bit, `[V, 3, H, W]` flattened (planar per view).
#[derive(Clone, Debug, PartialEq)]
pub struct Views {
    /// `[width, height]`.
    pub size: [usize; 2],
    /// Number of views.
    pub count: usize,
    /// Planar RGB, view-major.
    pub data: Vec<u8>,
}

/// Random colour changes of one view (training augmentation), each factor around 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jitter {
    /// Brightness factor.
    pub brightness: f32,
    /// Contrast factor (about the view's mean grey).
    pub contrast: f32,
    /// Saturation factor (about each pixel's grey).
    pub saturation: f32,
}

impl Jitter {
    /// Factors uniform in `1 ± amount`.
    pub fn random(rng: &mut impl Rng, amount: f32) -> Jitter {
        let mut f = || 1.0 + rng.gen_range(-amount..=amount);
        Jitter {
            brightness: f(),
            contrast: f(),
            saturation: f(),
        }
    }
}

/// Box-filter resampling of the `window` (`[u0, v0, w, h]`, pixel-edge coordinates) of one
/// image to `[w, h]` (each output pixel the mean of the input pixels its footprint covers, in
/// proportion; where it reaches outside the image, of the part inside): planar RGB.
fn resample(img: &RgbImage, window: [f64; 4], w: usize, h: usize) -> Vec<u8> {
    let (iw, ih) = (img.width as usize, img.height as usize);
    let [u0, v0, ww, wh] = window;
    let (sx, sy) = (ww / w as f64, wh / h as f64);
    let mut out = vec![0u8; 3 * w * h];
    if window == [0.0, 0.0, iw as f64, ih as f64] && iw % w == 0 && ih % h == 0 {
        // Whole blocks (a camera at a multiple of the network's size): the same means, without
        // the fractional footprints.
        let (kx, ky) = (iw / w, ih / h);
        let n = (kx * ky) as f64;
        for oy in 0..h {
            for ox in 0..w {
                let mut acc = [0u32; 3];
                for y in oy * ky..(oy + 1) * ky {
                    let row = &img.data[(y * iw + ox * kx) * 3..(y * iw + (ox + 1) * kx) * 3];
                    for px in row.chunks_exact(3) {
                        for (a, &v) in acc.iter_mut().zip(px) {
                            *a += v as u32;
                        }
                    }
                }
                for (c, a) in acc.iter().enumerate() {
                    out[(c * h + oy) * w + ox] = (*a as f64 / n).round().clamp(0.0, 255.0) as u8;
                }
            }
        }
        return out;
    }
    // Overlap of [a, a + s) with [i, i + 1), for the pixels i inside the image.
    let spans = |n: usize, start: f64, s: f64, limit: usize| -> Vec<Vec<(usize, f64)>> {
        (0..n)
            .map(|o| {
                let (a, b) = (start + o as f64 * s, start + (o + 1) as f64 * s);
                let mut v = Vec::new();
                let mut i = a.max(0.0).floor() as usize;
                while (i as f64) < b && i < limit {
                    let cover = (b.min(i as f64 + 1.0) - a.max(i as f64)).max(0.0);
                    if cover > 0.0 {
                        v.push((i, cover));
                    }
                    i += 1;
                }
                v
            })
            .collect()
    };
    let xs = spans(w, u0, sx, iw);
    let ys = spans(h, v0, sy, ih);
    for (oy, yspan) in ys.iter().enumerate() {
        for (ox, xspan) in xs.iter().enumerate() {
            let mut acc = [0f64; 3];
            let mut total = 0.0;
            for &(y, wy) in yspan {
                for &(x, wx) in xspan {
                    let p = (y * iw + x) * 3;
                    for (a, &v) in acc.iter_mut().zip(&img.data[p..p + 3]) {
                        *a += v as f64 * wx * wy;
                    }
                    total += wx * wy;
                }
            }
            if total > 0.0 {
                for (c, a) in acc.iter().enumerate() {
                    out[(c * h + oy) * w + ox] = (a / total).round().clamp(0.0, 255.0) as u8;
                }
            }
        }
    }
    out
}

impl Views {
    /// Checks the views against their cameras — as many as the network takes, each the size its
    /// camera's intrinsics say, the network's aspect ratio — and resamples each one's window
    /// ([`crate::geometry::windows`] of the configuration's) to the network's input size.
    pub fn new(images: &[&RgbImage], cameras: &[Camera], config: &OccNetConfig) -> Result<Views> {
        let (views, size) = (config.views, config.image);
        if images.len() != views || cameras.len() != views {
            return Err(PerceiveError::Input(format!(
                "the occupancy network takes {views} views, got {} images and {} cameras",
                images.len(),
                cameras.len()
            )));
        }
        for (i, (img, cam)) in images.iter().zip(cameras).enumerate() {
            let k = &cam.intrinsics;
            if img.width != k.width || img.height != k.height {
                return Err(PerceiveError::Input(format!(
                    "view {i} is {}x{} but its camera's intrinsics are for {}x{}",
                    img.width, img.height, k.width, k.height
                )));
            }
            if img.data.len() != (img.width * img.height * 3) as usize {
                return Err(PerceiveError::Input(format!(
                    "view {i}: {} bytes for {}x{} RGB",
                    img.data.len(),
                    img.width,
                    img.height
                )));
            }
            let aspect = img.width as f64 / img.height as f64;
            let want = size[0] as f64 / size[1] as f64;
            if (aspect / want - 1.0).abs() > 0.02 {
                return Err(PerceiveError::Input(format!(
                    "view {i} is {}x{}: the network takes {}:{} images ({}x{})",
                    img.width, img.height, size[0], size[1], size[0], size[1]
                )));
            }
        }
        let windows = crate::geometry::windows(cameras, &config.window, size)?;
        let data = images
            .par_iter()
            .zip(windows)
            .flat_map_iter(|(img, win)| resample(img, win, size[0], size[1]))
            .collect();
        Ok(Views {
            size,
            count: views,
            data,
        })
    }

    /// The normalised tensor `[V, 3, H, W]` (`(x/255 − 0.5) / 0.25`), each view under its
    /// jitter if given.
    pub fn tensor(&self, jitter: Option<&[Jitter]>, device: &Device) -> Tensor<4> {
        let [w, h] = self.size;
        let n = w * h;
        let mut out = Vec::with_capacity(self.data.len());
        for v in 0..self.count {
            let px = &self.data[v * 3 * n..(v + 1) * 3 * n];
            let mut f: Vec<f32> = px.iter().map(|&b| b as f32 / 255.0).collect();
            if let Some(j) = jitter.and_then(|j| j.get(v)) {
                let mean = f.iter().sum::<f32>() / f.len() as f32;
                for p in 0..n {
                    let (r, g, b) = (f[p], f[n + p], f[2 * n + p]);
                    let grey = 0.299 * r + 0.587 * g + 0.114 * b;
                    for (c, x) in [r, g, b].into_iter().enumerate() {
                        let s = grey + (x - grey) * j.saturation;
                        let c2 = mean + (s - mean) * j.contrast;
                        f[c * n + p] = (c2 * j.brightness).clamp(0.0, 1.0);
                    }
                }
            }
            out.extend(f.into_iter().map(|x| (x - 0.5) / 0.25));
        }
        Tensor::from_data(TensorData::new(out, [self.count, 3, h, w]), device)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clayform_geom::camera::Intrinsics;
    use clayform_geom::{Point, Vector};

    fn cam(w: u32, h: u32) -> Camera {
        Camera::look_at(
            Intrinsics::from_fov(w, h, 1.0),
            Point::new(0.0, 0.0, 0.3),
            Point::origin(),
            Vector::new(0.0, 1.0, 0.0),
        )
        .unwrap()
    }

    /// A network configuration of `views` views of `size`, reading whole images.
    fn config(views: usize, size: [usize; 2]) -> OccNetConfig {
        OccNetConfig {
            views,
            image: size,
            window: crate::model::Window::Full,
            ..OccNetConfig::preset("cpu").unwrap()
        }
    }

    fn image(w: u32, h: u32, f: impl Fn(u32, u32) -> [u8; 3]) -> RgbImage {
        let mut data = Vec::new();
        for y in 0..h {
            for x in 0..w {
                data.extend(f(x, y));
            }
        }
        RgbImage {
            width: w,
            height: h,
            data,
        }
    }

    #[test]
    fn halving_averages_blocks() {
        // 4x2 → 2x1: each output pixel the mean of a 2x2 block.
        let img = image(4, 2, |x, y| [(10 * x + 100 * y) as u8, 0, 255]);
        let v = Views::new(&[&img], &[cam(4, 2)], &config(1, [2, 1])).unwrap();
        assert_eq!(v.data, vec![55, 75, 0, 0, 255, 255]);
    }

    #[test]
    fn whole_blocks_equal_fractional_footprints() {
        // 12x9 → 4x3: whole 3x3 blocks, each output the block's mean.
        let img = image(12, 9, |x, y| {
            [(x * 20 + y) as u8, (y * 25) as u8, (x * y) as u8]
        });
        let fast = resample(&img, [0.0, 0.0, 12.0, 9.0], 4, 3);
        for (oy, ox, c) in [(0, 0, 0), (2, 3, 1), (1, 2, 2)] {
            let mut sum = 0.0;
            for y in oy * 3..oy * 3 + 3 {
                for x in ox * 3..ox * 3 + 3 {
                    sum += img.data[(y * 12 + x) * 3 + c] as f64;
                }
            }
            assert_eq!(fast[(c * 3 + oy) * 4 + ox], (sum / 9.0).round() as u8);
        }
        // A non-integer factor goes through the footprints: 3 → 2 columns, 1 row.
        let strip = image(3, 2, |x, _| [(x * 90) as u8, 0, 0]);
        assert_eq!(resample(&strip, [0.0, 0.0, 3.0, 2.0], 2, 1)[..2], [30, 150]);
    }

    #[test]
    fn a_window_is_resampled_alone() {
        // The 6 × 4 window at (2, 1) of a 12 × 9 image → 3 × 2: each output pixel the mean of
        // the 2 × 2 block of the window it covers.
        let img = image(12, 9, |x, y| {
            [(x * 20 + y) as u8, (y * 25) as u8, (x * y) as u8]
        });
        let out = resample(&img, [2.0, 1.0, 6.0, 4.0], 3, 2);
        for oy in 0..2 {
            for ox in 0..3 {
                for c in 0..3 {
                    let mut sum = 0.0;
                    for y in 1 + 2 * oy..3 + 2 * oy {
                        for x in 2 + 2 * ox..4 + 2 * ox {
                            sum += img.data[(y * 12 + x) * 3 + c] as f64;
                        }
                    }
                    assert_eq!(out[(c * 2 + oy) * 3 + ox], (sum / 4.0).round() as u8);
                }
            }
        }
        // Half a pixel in: each output pixel straddles three columns, ¼ ½ ¼.
        let strip = image(4, 1, |x, _| [(x * 40) as u8, 0, 0]);
        assert_eq!(resample(&strip, [0.5, 0.0, 2.0, 1.0], 1, 1)[0], 40);
    }

    #[test]
    fn a_point_lands_where_the_network_cameras_project_it() {
        // A bright square around a world point's projection in each 320 × 240 view: in the
        // workspace windows resampled to 160 × 120, the bright square's centroid is where the network's
        // cameras (the windows' intrinsics, which the rig's reference points use) put it.
        use crate::geometry::{network_cameras, tabletop_like_cameras, windows};
        let cams = tabletop_like_cameras(320, 240);
        let cfg = OccNetConfig {
            views: 4,
            ..OccNetConfig::preset("cpu").unwrap()
        };
        let p = Point::new(0.031, -0.022, 0.012);
        let images: Vec<RgbImage> = cams
            .iter()
            .map(|c| {
                let q = c.project(&p).unwrap();
                image(320, 240, |x, y| {
                    let near = (x as f64 - q.u).abs() < 2.5 && (y as f64 - q.v).abs() < 2.5;
                    if near { [255, 255, 255] } else { [0, 0, 0] }
                })
            })
            .collect();
        let refs: Vec<&RgbImage> = images.iter().collect();
        let v = Views::new(&refs, &cams, &cfg).unwrap();
        let wins = windows(&cams, &cfg.window, cfg.image).unwrap();
        let net_cams = network_cameras(&cams, &wins, cfg.image);
        let (w, h) = (cfg.image[0], cfg.image[1]);
        for (i, c) in net_cams.iter().enumerate() {
            let q = c.project(&p).unwrap();
            let red = &v.data[i * 3 * w * h..i * 3 * w * h + w * h];
            let (mut sx, mut sy, mut sum) = (0.0, 0.0, 0.0);
            for (k, &r) in red.iter().enumerate() {
                sx += r as f64 * (k % w) as f64;
                sy += r as f64 * (k / w) as f64;
                sum += r as f64;
            }
            let (bx, by) = (sx / sum, sy / sum);
            // The square is centred on the nearest source pixel: half a source pixel off.
            let tol = 0.5 * 160.0 / wins[i][2] + 0.1;
            assert!(
                (bx - q.u).abs() <= tol && (by - q.v).abs() <= tol,
                "view {i}: {bx},{by} vs {q:?}"
            );
        }
    }

    #[test]
    fn refuses_wrong_counts_and_sizes() {
        let img = image(8, 6, |_, _| [0, 0, 0]);
        let e = Views::new(&[&img], &[cam(8, 6)], &config(4, [8, 6])).unwrap_err();
        assert!(e.to_string().contains("takes 4 views, got 1"), "{e}");
        let e = Views::new(&[&img], &[cam(16, 12)], &config(1, [8, 6])).unwrap_err();
        assert!(
            e.to_string().contains("view 0 is 8x6 but its camera"),
            "{e}"
        );
        let wide = image(16, 6, |_, _| [0, 0, 0]);
        let e = Views::new(&[&wide], &[cam(16, 6)], &config(1, [8, 6])).unwrap_err();
        assert!(e.to_string().contains("takes 8:6 images"), "{e}");
    }

    #[test]
    fn no_jitter_is_identity_jitter() {
        let img = image(8, 6, |x, y| [(x * 30) as u8, (y * 40) as u8, 90]);
        let v = Views::new(&[&img], &[cam(8, 6)], &config(1, [8, 6])).unwrap();
        let d = Device::flex();
        let one = Jitter {
            brightness: 1.0,
            contrast: 1.0,
            saturation: 1.0,
        };
        let a: Vec<f32> = v.tensor(None, &d).into_data().try_to_vec().unwrap();
        let b: Vec<f32> = v.tensor(Some(&[one]), &d).into_data().try_to_vec().unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-5);
        }
        assert!((a[0] - (0.0 / 255.0 - 0.5) / 0.25).abs() < 1e-6);
    }
}
