//! The occupancy network on the flex backend, `cpu` preset: one frame's inference from four
//! 320 × 240 RGB views (resampling, network, classes and occupancy probability on the host),
//! its parts, and one training step (forward, the multi-scale loss, backward, Adam). The
//! network reads the finger history, as the shipped one does: the fingers pressing in, in the
//! middle of a second grip.

use burn::optim::AdamConfig;
use burn::tensor::Device;
use clayform_geom::{Camera, Capsule};
use clayform_geom::io::png::RgbImage;
use clayform_perceive::OccNet;
use clayform_perceive::geometry::tabletop_like_cameras;
use clayform_perceive::history::FingerHistory;
use clayform_perceive::loss::Targets;
use clayform_perceive::model::OccNetConfig;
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

/// Two fingers 20 frames into a grip along x (1 mm a frame), after a 40-frame grip along y.
fn history() -> FingerHistory {
    let finger = |x: f64, y: f64| Capsule::vertical([x, y, 0.04], 0.007, 0.08);
    let pair = |t: f64, along_x: bool| {
        let d = 0.05 - 0.001 * t;
        if along_x {
            [finger(-d, 0.0), finger(d, 0.0)]
        } else {
            [finger(0.0, -d), finger(0.0, d)]
        }
    };
    FingerHistory {
        fingers: pair(20.0, true).to_vec(),
        grip: (0..=20).flat_map(|t| pair(t as f64, true)).collect(),
        earlier: (0..40)
            .flat_map(|t| pair((t as f64).min(40.0 - t as f64), false))
            .collect(),
    }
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
    let net = OccNet::new(cfg.clone(), &device)
        .unwrap()
        .with_finger_history(&device);
    let hist = history();
    let rig = net.rig(&cams, &device).unwrap();
    let mut g = c.benchmark_group("occnet");
    g.sample_size(20);
    g.bench_function("inference (four 320x240 views -> 100x100x40)", |b| {
        b.iter(|| {
            let v = Views::new(&refs, &cams, cfg.views, cfg.image).unwrap();
            net.predict(&v, &rig, &hist, &device).unwrap()
        })
    });
    let views = Views::new(&refs, &cams, cfg.views, cfg.image).unwrap();
    g.bench_function("resampling the views", |b| {
        b.iter(|| Views::new(&refs, &cams, cfg.views, cfg.image).unwrap())
    });
    g.bench_function("network forward (all scales' logits)", |b| {
        b.iter(|| {
            let out = net.forward(&views, &rig, &hist, &device);
            let _ = out.logits.last().unwrap().clone().into_data();
        })
    });
    g.bench_function("finger history features", |b| {
        b.iter(|| net.history_tensor(&hist, &device))
    });
    g.bench_function("reference points of the rig", |b| {
        b.iter(|| net.rig(&cams, &device).unwrap())
    });

    let ad = Device::flex().autodiff();
    ad.seed(0);
    let mut train_net = Some(OccNet::new(cfg.clone(), &ad).unwrap().with_finger_history(&ad));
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
            let net = train_net.take().unwrap();
            let h = net.history_tensor(&hist, &ad);
            let (n, _) = train_step(
                net,
                &mut optim,
                images,
                &train_rig,
                h,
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
