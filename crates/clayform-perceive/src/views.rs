//! The network's input: the views' RGB images checked against their cameras, resampled to the
//! network's input size (box filter), optionally colour-jittered, normalised.

use burn::tensor::{Device, Tensor, TensorData};
use clayform_geom::Camera;
use clayform_geom::io::png::RgbImage;
use rand::Rng;
use rayon::prelude::*;

use crate::error::{PerceiveError, Result};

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

/// Box-filter resampling of one image to `[w, h]` (each output pixel the mean of the input
/// pixels its footprint covers, in proportion): planar RGB.
fn resample(img: &RgbImage, w: usize, h: usize) -> Vec<u8> {
    let (iw, ih) = (img.width as usize, img.height as usize);
    let (sx, sy) = (iw as f64 / w as f64, ih as f64 / h as f64);
    let mut out = vec![0u8; 3 * w * h];
    if iw % w == 0 && ih % h == 0 {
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
    // Overlap of [a, a + s) with [i, i + 1).
    let spans = |n: usize, s: f64, limit: usize| -> Vec<Vec<(usize, f64)>> {
        (0..n)
            .map(|o| {
                let (a, b) = (o as f64 * s, (o + 1) as f64 * s);
                let mut v = Vec::new();
                let mut i = a.floor() as usize;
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
    let xs = spans(w, sx, iw);
    let ys = spans(h, sy, ih);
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
            for (c, a) in acc.iter().enumerate() {
                out[(c * h + oy) * w + ox] = (a / total).round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    out
}

impl Views {
    /// Checks the views against their cameras — as many as the network takes, each the size its
    /// camera's intrinsics say, the network's aspect ratio — and resamples them to `size`.
    pub fn new(
        images: &[&RgbImage],
        cameras: &[Camera],
        views: usize,
        size: [usize; 2],
    ) -> Result<Views> {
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
        let data = images
            .par_iter()
            .flat_map_iter(|img| resample(img, size[0], size[1]))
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
        let v = Views::new(&[&img], &[cam(4, 2)], 1, [2, 1]).unwrap();
        assert_eq!(v.data, vec![55, 75, 0, 0, 255, 255]);
    }

    #[test]
    fn whole_blocks_equal_fractional_footprints() {
        // 12x9 → 4x3: whole 3x3 blocks, each output the block's mean.
        let img = image(12, 9, |x, y| {
            [(x * 20 + y) as u8, (y * 25) as u8, (x * y) as u8]
        });
        let fast = resample(&img, 4, 3);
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
        assert_eq!(resample(&strip, 2, 1)[..2], [30, 150]);
    }

    #[test]
    fn refuses_wrong_counts_and_sizes() {
        let img = image(8, 6, |_, _| [0, 0, 0]);
        let e = Views::new(&[&img], &[cam(8, 6)], 4, [8, 6]).unwrap_err();
        assert!(e.to_string().contains("takes 4 views, got 1"), "{e}");
        let e = Views::new(&[&img], &[cam(16, 12)], 1, [8, 6]).unwrap_err();
        assert!(
            e.to_string().contains("view 0 is 8x6 but its camera"),
            "{e}"
        );
        let wide = image(16, 6, |_, _| [0, 0, 0]);
        let e = Views::new(&[&wide], &[cam(16, 6)], 1, [8, 6]).unwrap_err();
        assert!(e.to_string().contains("takes 8:6 images"), "{e}");
    }

    #[test]
    fn no_jitter_is_identity_jitter() {
        let img = image(8, 6, |x, y| [(x * 30) as u8, (y * 40) as u8, 90]);
        let v = Views::new(&[&img], &[cam(8, 6)], 1, [8, 6]).unwrap();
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
