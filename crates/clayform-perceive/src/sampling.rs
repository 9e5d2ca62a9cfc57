//! Sampling image features at projected points, as row gathers.
//!
//! burn's `grid_sample_2d` computes the same bilinear samples (test: equal to it), but under
//! autodiff on the CPU backend it is decomposed into gathers over `[N, C, H·W]`: 3.0 s forward +
//! backward for one frame's 1.6 M samples × 16 channels here, against 0.63 s for the row gathers
//! below (`cargo bench -p clayform-perceive --bench ops`). Gathering channels-last rows
//! (`select` on `[V·H·W, C]`, whose gradient is a row scatter-add) does all four corners of
//! every sample in one operation. The corner indices and the in-image mask are integers,
//! computed on the host from the (detached) positions; the bilinear weights stay tensor
//! operations of the positions, so gradients reach the learned offsets.

use burn::tensor::{Int, Tensor, TensorData};
use rayon::prelude::*;

/// The four bilinear corners of pixel position `(x, y)` in a `w × h` map, in the order
/// (x0, y0), (x1, y0), (x0, y1), (x1, y1): each corner's pixel index (`None` outside the
/// map: zeros padding) and bilinear weight.
pub fn corners(x: f32, y: f32, w: usize, h: usize) -> [(Option<usize>, f32); 4] {
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let at = |dx: i64, dy: i64| {
        let (xi, yi) = (x0 as i64 + dx, y0 as i64 + dy);
        (x.is_finite()
            && y.is_finite()
            && xi >= 0
            && yi >= 0
            && (xi as usize) < w
            && (yi as usize) < h)
            .then(|| yi as usize * w + xi as usize)
    };
    [
        (at(0, 0), (1.0 - fx) * (1.0 - fy)),
        (at(1, 0), fx * (1.0 - fy)),
        (at(0, 1), (1.0 - fx) * fy),
        (at(1, 1), fx * fy),
    ]
}

/// The pixel nearest to normalised position `(u, v)` (`grid_sample`'s convention) in a
/// `w × h` map, if inside it.
pub fn nearest(u: f32, v: f32, w: usize, h: usize) -> Option<usize> {
    let x = ((u + 1.0) * w as f32 / 2.0 - 0.5).round();
    let y = ((v + 1.0) * h as f32 / 2.0 - 0.5).round();
    (x >= 0.0 && y >= 0.0 && (x as usize) < w && (y as usize) < h)
        .then(|| y as usize * w + x as usize)
}

/// Host copy of `[V, C, H, W]` features, channels last: `[V·H·W, C]` flattened.
pub struct HostFeatures {
    /// Views, channels, height, width.
    pub dims: [usize; 4],
    /// Row `(v·H + y)·W + x` holds that pixel's channels.
    pub rows: Vec<f32>,
}

impl HostFeatures {
    /// From a tensor.
    pub fn new(features: Tensor<4>) -> HostFeatures {
        let [v, c, h, w] = features.dims();
        let rows = features
            .permute([0, 2, 3, 1])
            .into_data()
            .convert::<f32>()
            .try_to_vec::<f32>()
            .expect("float features");
        HostFeatures {
            dims: [v, c, h, w],
            rows,
        }
    }

    /// Σ over views and `taps(view sample, map size)`'s (pixel, weight) pairs of
    /// `weight · tap weight · row`, for each of the `weight.len() / V` outputs.
    fn gather<T>(&self, weight: &[f32], taps: impl Fn(usize) -> T + Sync) -> Vec<f32>
    where
        T: IntoIterator<Item = (Option<usize>, f32)>,
    {
        let [v, c, h, w] = self.dims;
        let m = weight.len() / v;
        let mut out = vec![0f32; m * c];
        out.par_chunks_mut(c).enumerate().for_each(|(i, acc)| {
            for view in 0..v {
                let s = view * m + i;
                if weight[s] == 0.0 {
                    continue;
                }
                for (p, tw) in taps(s) {
                    if let Some(p) = p {
                        let row = &self.rows[(view * h * w + p) * c..][..c];
                        let f = weight[s] * tw;
                        for (a, r) in acc.iter_mut().zip(row) {
                            *a += f * r;
                        }
                    }
                }
            }
        });
        out
    }

    /// [`bilinear_sum`] on the host (inference: no gradients).
    pub fn bilinear_sum(&self, pos: &[f32], weight: &[f32]) -> Vec<f32> {
        let [_, _, h, w] = self.dims;
        self.gather(weight, |s| corners(pos[2 * s], pos[2 * s + 1], w, h))
    }

    /// [`nearest_sum`] on the host.
    pub fn nearest_sum(&self, uv: &[f32], weight: &[f32]) -> Vec<f32> {
        let [_, _, h, w] = self.dims;
        self.gather(weight, |s| [(nearest(uv[2 * s], uv[2 * s + 1], w, h), 1.0)])
    }
}

/// `[V, C, H, W]` → `[V·H·W, C]`.
pub fn rows(features: Tensor<4>) -> Tensor<2> {
    let [v, c, h, w] = features.dims();
    features.permute([0, 2, 3, 1]).reshape([v * h * w, c])
}

/// Bilinear samples of `features` `[V, C, H, W]` at pixel positions `pos` `[V, M, 2]` (x, y;
/// pixel centres at integers, `grid_sample`'s `align_corners = false` convention), zero outside
/// the image, each multiplied by `weight` `[V, M]`, summed over the views: `[M, C]`.
pub fn bilinear_sum(features: Tensor<4>, pos: Tensor<3>, weight: Tensor<2>) -> Tensor<2> {
    let [v, c, h, w] = features.dims();
    let [_, m, _] = pos.dims();
    let device = pos.device();
    let host: Vec<f32> = pos
        .clone()
        .detach()
        .into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("float positions");
    // Corner order: (x0, y0), (x1, y0), (x0, y1), (x1, y1).
    let k = v * m;
    let mut idx = vec![0i64; 4 * k];
    let mut inside = vec![0f32; 4 * k];
    let mut floor = vec![0f32; 2 * k];
    for s in 0..k {
        let (x, y) = (host[2 * s], host[2 * s + 1]);
        floor[2 * s] = x.floor();
        floor[2 * s + 1] = y.floor();
        let view = (s / m) * h * w;
        for (corner, (p, _)) in corners(x, y, w, h).into_iter().enumerate() {
            if let Some(p) = p {
                idx[corner * k + s] = (view + p) as i64;
                inside[corner * k + s] = 1.0;
            }
        }
    }
    let floor = Tensor::<3>::from_data(TensorData::new(floor, [v, m, 2]), &device);
    let frac = pos - floor; // [V, M, 2], tracked through `pos`
    let fx = frac.clone().slice([0..v, 0..m, 0..1]).reshape([k]);
    let fy = frac.slice([0..v, 0..m, 1..2]).reshape([k]);
    let gx = fx.clone().neg() + 1.0;
    let gy = fy.clone().neg() + 1.0;
    let weight = weight.reshape([k]);
    let bilinear = Tensor::cat(
        vec![
            gx.clone() * gy.clone(),
            fx.clone() * gy,
            gx * fy.clone(),
            fx * fy,
        ],
        0,
    );
    let inside = Tensor::<1>::from_data(TensorData::new(inside, [4 * k]), &device);
    let wts = bilinear
        * inside
        * Tensor::cat(
            vec![weight.clone(), weight.clone(), weight.clone(), weight],
            0,
        );
    let idx = Tensor::<1, Int>::from_data(TensorData::new(idx, [4 * k]), &device);
    let g = rows(features).select(0, idx) * wts.reshape([4 * k, 1]);
    g.reshape([4 * v, m, c]).sum_dim(0).reshape([m, c])
}

/// Nearest-pixel samples of `features` `[V, C, H, W]` at normalised positions `uv` (host,
/// `[V, M, 2]` flattened, `grid_sample`'s convention), each multiplied by `weight` (host,
/// `[V, M]`), summed over the views: `[M, C]`. Positions and weights are constants: the
/// gradient flows to the features only.
pub fn nearest_sum(features: Tensor<4>, uv: &[f32], weight: &[f32]) -> Tensor<2> {
    let [v, c, h, w] = features.dims();
    let k = weight.len();
    let m = k / v;
    let device = features.device();
    let mut idx = vec![0i64; k];
    let mut wts = vec![0f32; k];
    for s in 0..k {
        if let Some(p) = nearest(uv[2 * s], uv[2 * s + 1], w, h) {
            idx[s] = ((s / m) * h * w + p) as i64;
            wts[s] = weight[s];
        }
    }
    let idx = Tensor::<1, Int>::from_data(TensorData::new(idx, [k]), &device);
    let wts = Tensor::<2>::from_data(TensorData::new(wts, [k, 1]), &device);
    (rows(features).select(0, idx) * wts)
        .reshape([v, m, c])
        .sum_dim(0)
        .reshape([m, c])
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::ops::{GridSampleOptions, GridSamplePaddingMode, InterpolateMode};
    use burn::tensor::{Device, Distribution};

    fn host(t: Tensor<2>) -> Vec<f32> {
        t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
    }

    #[test]
    fn bilinear_equals_grid_sample() {
        let d = Device::flex();
        let (v, c, h, w, m) = (2, 3, 5, 7, 40);
        let f = Tensor::<4>::random([v, c, h, w], Distribution::Default, &d);
        // Normalised positions, some outside the image (zeros padding).
        let grid = Tensor::<4>::random([v, m, 1, 2], Distribution::Uniform(-1.3, 1.3), &d);
        let reference = f
            .clone()
            .grid_sample_2d(
                grid.clone(),
                GridSampleOptions::new(InterpolateMode::Bilinear)
                    .with_padding_mode(GridSamplePaddingMode::Zeros)
                    .with_align_corners(false),
            ) // [V, C, M, 1]
            .sum_dim(0)
            .reshape([c, m])
            .transpose();
        let scale = Tensor::<4>::from_data(
            TensorData::new(vec![w as f32 / 2.0, h as f32 / 2.0], [1, 1, 1, 2]),
            &d,
        );
        let pos = ((grid + 1.0) * scale - 0.5).reshape([v, m, 2]);
        let ours = bilinear_sum(f, pos, Tensor::ones([v, m], &d));
        for (a, b) in host(ours).iter().zip(host(reference)) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
    }

    #[test]
    fn bilinear_gradient_matches_differences() {
        // d(sample)/d(position) by central differences, inside a cell.
        let d = Device::flex().autodiff();
        let f = Tensor::<4>::random([1, 2, 4, 4], Distribution::Default, &d);
        let at = |x: f32, y: f32| {
            Tensor::<3>::from_data(TensorData::new(vec![x, y], [1, 1, 2]), &d).require_grad()
        };
        let pos = at(1.3, 2.6);
        let out = bilinear_sum(f.clone(), pos.clone(), Tensor::ones([1, 1], &d)).sum();
        let g = out.backward();
        let grad: Vec<f32> = pos
            .grad(&g)
            .unwrap()
            .into_data()
            .convert::<f32>()
            .try_to_vec()
            .unwrap();
        let e = 1e-2;
        let val = |x: f32, y: f32| {
            let t = bilinear_sum(f.clone(), at(x, y), Tensor::ones([1, 1], &d)).sum();
            host(t.reshape([1, 1]))[0]
        };
        let gx = (val(1.3 + e, 2.6) - val(1.3 - e, 2.6)) / (2.0 * e);
        let gy = (val(1.3, 2.6 + e) - val(1.3, 2.6 - e)) / (2.0 * e);
        assert!(
            (grad[0] - gx).abs() < 1e-3 && (grad[1] - gy).abs() < 1e-3,
            "{grad:?} vs {gx} {gy}"
        );
    }

    #[test]
    fn host_sampling_equals_the_tensor_ops() {
        let d = Device::flex();
        let (v, c, h, w, m) = (2, 3, 5, 7, 40);
        let f = Tensor::<4>::random([v, c, h, w], Distribution::Default, &d);
        let pos = Tensor::<3>::random([v, m, 2], Distribution::Uniform(-1.5, 8.0), &d);
        let weight = Tensor::<2>::random([v, m], Distribution::Default, &d);
        let hp: Vec<f32> = pos.clone().into_data().try_to_vec().unwrap();
        let hw: Vec<f32> = weight.clone().into_data().try_to_vec().unwrap();
        let hf = HostFeatures::new(f.clone());
        let a = hf.bilinear_sum(&hp, &hw);
        let b = host(bilinear_sum(f.clone(), pos, weight));
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-5, "{x} vs {y}");
        }
        let uv: Vec<f32> = hp.iter().map(|p| p / 4.0 - 0.5).collect();
        let a = hf.nearest_sum(&uv, &hw);
        let b = host(nearest_sum(f, &uv, &hw));
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-5, "{x} vs {y}");
        }
    }

    #[test]
    fn nearest_picks_the_pixel() {
        let d = Device::flex();
        let data: Vec<f32> = (0..12).map(|i| i as f32).collect();
        let f = Tensor::<4>::from_data(TensorData::new(data, [1, 1, 3, 4]), &d);
        // Pixel (2, 1) → value 1·4 + 2 = 6; outside → 0.
        let uv = [
            (2.0 * 2.0 + 1.0) / 4.0 - 1.0,
            (2.0 * 1.0 + 1.0) / 3.0 - 1.0,
            1.5,
            0.0,
        ];
        let out = host(nearest_sum(f, &uv, &[0.5, 1.0]));
        assert_eq!(out, vec![3.0, 0.0]);
    }
}
