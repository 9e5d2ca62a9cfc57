//! The dynamics model on the flex backend: one rollout step for k = 300 object nodes and 22
//! finger nodes at the `cpu` preset's width (graph build + GNN, inference), the CNN's voxel
//! features of a tabletop-sized occupancy (computed once per rollout), one training step of
//! `ours` (CNN + a one-step unroll + losses + backward + Adam), and training steps of `no-cnn`
//! on one sample and on a batch of 16.

use burn::optim::AdamConfig;
use burn::tensor::Device;
use clayform_dynamics::model::points_tensor;
use clayform_dynamics::train::{TrainOptions, train_batch, train_step};
use clayform_dynamics::{Dynamics, DynamicsConfig, GripSequence, Variant, Voxels};
use clayform_geom::metrics::DcdParams;
use clayform_geom::{GridSpec, Point};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};

/// 300 nodes in a 70 × 70 × 20 mm slab, like FPS of the tabletop plasticine.
fn slab(seed: u64) -> Vec<Point> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..300)
        .map(|_| {
            Point::new(
                rng.gen_range(-0.035..0.035),
                rng.gen_range(-0.035..0.035),
                rng.gen_range(0.0..0.02),
            )
        })
        .collect()
}

fn fingers(gap: f64) -> Vec<Point> {
    let mut out = Vec::new();
    for side in [-1.0, 1.0] {
        for i in 0..11 {
            out.push(Point::new(side * gap, 0.0, 0.01 + 0.015 * i as f64));
        }
    }
    out
}

/// The tabletop occupancy: the plane layer and a 70 × 70 × 20 mm plasticine slab.
fn voxels() -> Voxels {
    let spec = GridSpec::occupancy();
    let mut classes = vec![0u8; 100 * 100 * 40];
    for i in 0..100 {
        for j in 0..100 {
            classes[spec.linear([i, j, 4])] = 3;
            if (32..68).contains(&i) && (32..68).contains(&j) {
                for k in 5..15 {
                    classes[spec.linear([i, j, k])] = 1;
                }
            }
        }
    }
    Voxels::from_grid(&spec, &classes, None)
}

fn bench(c: &mut Criterion) {
    // As the program runs (src/main.rs).
    clayform_nn::alloc::keep_freed_memory();
    let mut g = c.benchmark_group("dynamics");
    g.sample_size(20);
    let spec = GridSpec::occupancy();
    let device = Device::flex();
    let objects = slab(1);
    let now = points_tensor(&objects, &device);
    let (f0, f1) = (
        points_tensor(&fingers(0.04), &device),
        points_tensor(&fingers(0.034), &device),
    );
    for variant in [Variant::NoCnn, Variant::Ours] {
        let model = Dynamics::new(DynamicsConfig::new(variant, 64), &device);
        let v = voxels();
        let feats = model.voxel_features(&v, &objects, &spec, &device).unwrap();
        let past = model.at_rest(&now);
        g.bench_function(format!("rollout step k=300 width 64 ({variant})"), |b| {
            b.iter(|| {
                let next = model.step(&past, (&f0, &f1), feats.as_ref()).unwrap();
                next.into_data()
            })
        });
        // What the planner differentiates: the same rollout on the autodiff device, fingers
        // requiring gradients, forward and backward of a scalar of the last state.
        let ad = Device::flex().autodiff();
        let ad_model = Dynamics::new(DynamicsConfig::new(variant, 64), &ad);
        let ad_feats = ad_model
            .voxel_features(&v, &objects, &spec, &ad)
            .unwrap()
            .map(|f| f.detach());
        let ad_now = points_tensor(&objects, &ad);
        g.bench_function(
            format!("rollout of 8 steps, forward + backward, autodiff ({variant})"),
            |b| {
                b.iter(|| {
                    let traj: Vec<_> = (0..=8)
                        .map(|i| {
                            points_tensor(&fingers(0.04 - 0.0008 * i as f64), &ad).require_grad()
                        })
                        .collect();
                    let out = ad_model
                        .rollout(ad_model.at_rest(&ad_now), &traj, ad_feats.as_ref())
                        .unwrap();
                    let grads = out.last().unwrap().clone().sum().backward();
                    traj[0].grad(&grads).map(|g| g.into_data())
                })
            },
        );
        // What a planner's rollout does: the CNN features projected once, eight steps.
        let trajectory: Vec<_> = (0..=8)
            .map(|i| points_tensor(&fingers(0.04 - 0.0008 * i as f64), &device))
            .collect();
        g.bench_function(
            format!("rollout of 8 steps k=300 width 64 ({variant})"),
            |b| {
                b.iter(|| {
                    let out = model
                        .rollout(past.clone(), &trajectory, feats.as_ref())
                        .unwrap();
                    out.last().unwrap().clone().into_data()
                })
            },
        );
    }
    let c = DynamicsConfig::new(Variant::NoCnn, 64);
    let finger_points = fingers(0.04);
    g.bench_function("graph build alone (k-d tree, radius edges)", |b| {
        b.iter(|| {
            clayform_nn::gnn::Graph::radius_split(
                &objects,
                &finger_points,
                c.radius,
                c.finger_radius,
                c.neighbours,
                (c.finger_nodes, c.finger_neighbours),
            )
            .len()
        })
    });
    let v = voxels();
    // New models leave the plane's voxels out; files from before keep them.
    for cnn_plane in [true, false] {
        let model = Dynamics::new(
            DynamicsConfig {
                cnn_plane,
                ..DynamicsConfig::new(Variant::Ours, 64)
            },
            &device,
        );
        let used = if cnn_plane {
            v.len()
        } else {
            v.without(3).len()
        };
        g.bench_function(format!("CNN + VSA features ({used} voxels)"), |b| {
            b.iter(|| {
                model
                    .voxel_features(&v, &objects, &spec, &device)
                    .unwrap()
                    .unwrap()
                    .into_data()
            })
        });
    }

    let ad = Device::flex().autodiff();
    let seq = GripSequence {
        episode: 0,
        grip: 0,
        frames: vec![0, 5, 10, 15, 20],
        states: (0..5).map(|s| slab(10 + s)).collect(),
        fingers: (0..5).map(|s| fingers(0.04 - 0.006 * s as f64)).collect(),
        voxels: vec![voxels(); 5],
        truth: Vec::new(),
    };
    let opts = TrainOptions {
        learning_rate: 1e-3,
        // The cpu preset's: one step a sample.
        horizon: 1,
        dcd: DcdParams {
            alpha: 255.0,
            lambda: 0.1,
        },
        node: 0.0,
        seed: 0,
        cnn: true,
    };
    let mut model = Some(Dynamics::new(DynamicsConfig::new(Variant::Ours, 64), &ad));
    let mut optim = AdamConfig::new().init();
    g.bench_function("training step (ours, one step)", |b| {
        b.iter(|| {
            let (m, l) = train_step(
                model.take().unwrap(),
                &mut optim,
                (&seq, 0),
                &opts,
                &spec,
                &ad,
            )
            .unwrap();
            model = Some(m);
            l
        })
    });
    // Training throughput of the GNN (no-cnn, one step a sample): one sample a step against a
    // batch of 16 rolled out as one disjoint graph (samples/s = 16 / the batch's time).
    let mut model = Some(Dynamics::new(DynamicsConfig::new(Variant::NoCnn, 64), &ad));
    let mut optim = AdamConfig::new().init();
    let gnn = TrainOptions { cnn: false, ..opts };
    let grips: Vec<GripSequence> = (0..16)
        .map(|i| GripSequence {
            states: (0..5).map(|s| slab(100 * i + s)).collect(),
            ..seq.clone()
        })
        .collect();
    for size in [1, 16] {
        let batch: Vec<(&GripSequence, usize)> = grips[..size].iter().map(|s| (s, 0)).collect();
        g.bench_function(
            format!("training batch of {size} (no-cnn, one step)"),
            |b| {
                b.iter(|| {
                    let (m, l) =
                        train_batch(model.take().unwrap(), &mut optim, &batch, &gnn, &spec, &ad)
                            .unwrap();
                    model = Some(m);
                    l
                })
            },
        );
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
