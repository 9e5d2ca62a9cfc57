//! Why the attention samples by row gathers (`clayform_perceive::sampling`): burn's
//! `grid_sample_2d` against `bilinear_sum` on 1.6 M samples (four views, a 60 × 80 feature map
//! of 16 channels, 50 000 points × 8), forward, and forward + backward; and the host gather
//! that inference uses.

use burn::tensor::ops::{GridSampleOptions, GridSamplePaddingMode, InterpolateMode};
use burn::tensor::{Device, Distribution, Tensor, TensorData};
use clayform_perceive::sampling::{HostFeatures, bilinear_sum};
use criterion::{Criterion, criterion_group, criterion_main};

fn bench(c: &mut Criterion) {
    // As the program runs (src/main.rs).
    clayform_nn::alloc::keep_freed_memory();
    let (v, ch, h, w, m) = (4, 16, 60, 80, 50_000 * 8);
    let mut g = c.benchmark_group("sampling");
    g.sample_size(10);
    for autodiff in [false, true] {
        let d = if autodiff {
            Device::flex().autodiff()
        } else {
            Device::flex()
        };
        let f = Tensor::<4>::random([v, ch, h, w], Distribution::Default, &d);
        let f = if autodiff { f.require_grad() } else { f };
        let grid = Tensor::<4>::random([v, m, 1, 2], Distribution::Uniform(-1.0, 1.0), &d);
        let scale = Tensor::<4>::from_data(
            TensorData::new(vec![w as f32 / 2.0, h as f32 / 2.0], [1, 1, 1, 2]),
            &d,
        );
        let pos = ((grid.clone() + 1.0) * scale - 0.5).reshape([v, m, 2]);
        let ones = Tensor::<2>::ones([v, m], &d);
        let opts = GridSampleOptions::new(InterpolateMode::Bilinear)
            .with_padding_mode(GridSamplePaddingMode::Zeros)
            .with_align_corners(false);
        let what = if autodiff {
            "forward + backward"
        } else {
            "forward"
        };
        g.bench_function(format!("grid_sample_2d, {what}"), |b| {
            b.iter(|| {
                let s = f.clone().grid_sample_2d(grid.clone(), opts.clone()).sum();
                if autodiff {
                    let _ = s.backward();
                } else {
                    let _ = s.into_data();
                }
            })
        });
        g.bench_function(format!("bilinear_sum (row gathers), {what}"), |b| {
            b.iter(|| {
                let s = bilinear_sum(f.clone(), pos.clone(), ones.clone()).sum();
                if autodiff {
                    let _ = s.backward();
                } else {
                    let _ = s.into_data();
                }
            })
        });
        if !autodiff {
            let hp: Vec<f32> = pos
                .clone()
                .into_data()
                .convert::<f32>()
                .try_to_vec()
                .unwrap();
            let hw = vec![1f32; v * m];
            g.bench_function("host gather (inference), forward", |b| {
                b.iter(|| HostFeatures::new(f.clone()).bilinear_sum(&hp, &hw))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
