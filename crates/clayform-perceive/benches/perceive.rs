//! The occupancy network on the flex backend, `cpu` preset: one frame's inference from four
//! 320 × 240 RGB views (resampling, network, classes and occupancy probability on the host),
//! its parts, and one training step (forward, the multi-scale loss, backward, Adam).

use burn::optim::AdamConfig;
use burn::tensor::Device;
use clayform_geom::Camera;
use clayform_geom::io::png::RgbImage;
use clayform_perceive::OccNet;
use clayform_perceive::geometry::tabletop_like_cameras;
use clayform_perceive::loss::Targets;
use clayform_perceive::model::{OccNetConfig, Sampling, Window};
use clayform_perceive::train::train_step;
use clayform_perceive::views::Views;
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};

/// The tabletop rig's four upper cameras: one above, three around at 35° elevation.
fn cameras() -> Vec<Camera> {
    tabletop_like_cameras(320, 240)
}

fn images() -> Vec<RgbImage> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    (0..4)
        .map(|_| RgbImage {
            width: 320,
            height: 240,
            data: (0..320 * 240 * 3).map(|_| rng.r#gen::<u8>()).collect(),
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    // As the program runs (src/main.rs).
    clayform_nn::alloc::keep_freed_memory();
    let cfg = OccNetConfig::preset("cpu").unwrap();
    let cams = cameras();
    let imgs = images();
    let refs: Vec<&RgbImage> = imgs.iter().collect();

    let device = Device::flex();
    device.seed(0);
    let net = OccNet::new(cfg.clone(), &device).unwrap();
    let rig = net.rig(&cams, &device).unwrap();
    let mut g = c.benchmark_group("occnet");
    g.sample_size(20);
    g.bench_function("inference (four 320x240 views -> 100x100x40)", |b| {
        b.iter(|| {
            let v = Views::new(&refs, &cams, &cfg).unwrap();
            net.predict(&v, &rig, &device).unwrap()
        })
    });
    // The same weights sampling the 4 mm features at the nearest pixel (the networks before
    // bilinear sampling): what the bilinear samples cost, in the same run.
    let nearest = net.clone().with_sampling(Sampling::Nearest);
    g.bench_function("inference, nearest-pixel 4 mm samples", |b| {
        b.iter(|| {
            let v = Views::new(&refs, &cams, &cfg).unwrap();
            nearest.predict(&v, &rig, &device).unwrap()
        })
    });
    // The same weights reading the whole images (the networks before the workspace windows):
    // what the windows cost or save, in the same run.
    let full = net.clone().with_window(Window::Full);
    let full_rig = full.rig(&cams, &device).unwrap();
    g.bench_function("inference, whole images", |b| {
        b.iter(|| {
            let v = full.views(&refs, &cams).unwrap();
            full.predict(&v, &full_rig, &device).unwrap()
        })
    });
    let views = Views::new(&refs, &cams, &cfg).unwrap();
    g.bench_function("resampling the views", |b| {
        b.iter(|| Views::new(&refs, &cams, &cfg).unwrap())
    });
    g.bench_function("network forward (all scales' logits)", |b| {
        b.iter(|| {
            let out = net.forward(&views, &rig, &device);
            let _ = out.logits.last().unwrap().clone().into_data();
        })
    });
    g.bench_function("reference points of the rig", |b| {
        b.iter(|| net.rig(&cams, &device).unwrap())
    });

    let ad = Device::flex().autodiff();
    ad.seed(0);
    let mut train_net = Some(OccNet::new(cfg.clone(), &ad).unwrap());
    let train_rig = train_net.as_ref().unwrap().rig(&cams, &ad).unwrap();
    let mut labels = vec![0u8; 400_000];
    for i in 32..68 {
        for j in 32..68 {
            labels[(i * 100 + j) * 40 + 4] = 3;
            for k in 5..15 {
                labels[(i * 100 + j) * 40 + k] = 1;
            }
        }
    }
    let mut optim = AdamConfig::new().init();
    g.sample_size(10);
    g.bench_function("training step (forward, loss, backward, Adam)", |b| {
        b.iter(|| {
            let targets = Targets::new(
                &labels,
                cfg.grid,
                &cfg.factors(),
                &[1.0, 3.4, 5.1, 3.9],
                &ad,
            );
            let images = views.tensor(None, &ad);
            let (n, _) = train_step(
                train_net.take().unwrap(),
                &mut optim,
                images,
                &train_rig,
                &targets,
                1e-3,
            )
            .unwrap();
            train_net = Some(n);
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
