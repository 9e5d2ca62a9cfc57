//! The dynamics model's contracts: bounded steps, gradients that reach the fingers (the
//! planner optimises through them), learning a push, and model files that refuse what is not
//! theirs.

use burn::module::Module;
use burn::optim::AdamConfig;
use burn::tensor::{Device, Tensor};
use clayform_dynamics::file::{self, TrainingRecord};
use clayform_dynamics::model::points_tensor;
use clayform_dynamics::train::{
    TrainOptions, batch_rollout_loss, rollout_loss, rollout_loss_from, scalar, train_batch,
    train_step, values,
};
use clayform_dynamics::{Dynamics, DynamicsConfig, GripSequence, Variant, Voxels};
use clayform_geom::metrics::DcdParams;
use clayform_geom::{GridSpec, Point};
use clayform_nn::losses::to_points;
use rand::{Rng, SeedableRng};

fn slab(n: usize, seed: u64) -> Vec<Point> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            Point::new(
                rng.gen_range(-0.02..0.02),
                rng.gen_range(-0.02..0.02),
                rng.gen_range(0.0..0.01),
            )
        })
        .collect()
}

/// Two fingers on the x axis closing by `close` per step (vertical rows of nodes).
fn fingers(step: usize, close: f64) -> Vec<Point> {
    let x = 0.03 - close * step as f64;
    let mut out = Vec::new();
    for side in [-1.0, 1.0] {
        for i in 0..PER_FINGER {
            out.push(Point::new(side * x, 0.0, 0.002 * i as f64));
        }
    }
    out
}

/// Finger nodes per finger in [`fingers`].
const PER_FINGER: usize = 5;

/// Ground truth of the toy push: nodes within reach of a finger move with it, inward, at
/// half its speed.
fn push(points: &[Point], f: &[Point], next: &[Point]) -> Vec<Point> {
    points
        .iter()
        .map(|p| {
            let mut q = *p;
            for (a, b) in f.chunks(PER_FINGER).zip(next.chunks(PER_FINGER)) {
                if a.iter().any(|a| (p - a).norm() < 0.012) {
                    q += (b[0] - a[0]) * 0.5;
                }
            }
            q
        })
        .collect()
}

fn sequence(steps: usize) -> GripSequence {
    sequence_of(steps, 1, 0.004)
}

/// [`sequence`] from the slab of `seed`, the fingers closing by `close` a step.
fn sequence_of(steps: usize, seed: u64, close: f64) -> GripSequence {
    let mut states = vec![slab(60, seed)];
    let mut fs = vec![fingers(0, close)];
    for j in 1..=steps {
        let f = fingers(j, close);
        let next = push(states.last().unwrap(), fs.last().unwrap(), &f);
        states.push(next);
        fs.push(f);
    }
    GripSequence {
        episode: 0,
        grip: 0,
        frames: (0..=steps).map(|j| 5 * j).collect(),
        states,
        fingers: fs,
        voxels: Vec::new(),
        truth: Vec::new(),
    }
}

/// Held by every test for its whole run. The tests share one device: its random generator
/// (so, without this, initial weights would depend on scheduling) and burn's autodiff graph,
/// whose backward passes from concurrent tests measured to interfere (`learns_a_push` failed
/// about one run in three when run beside the others, never alone).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

/// A model of `variant` initialised from seed 7 (call with [`serial`] held).
fn seeded(variant: Variant, device: &Device) -> Dynamics {
    device.seed(7);
    Dynamics::new(config(variant), device)
}

fn config(variant: Variant) -> DynamicsConfig {
    // The network alone (`nodes_inside_a_finger_are_pushed_to_its_surface` tests the push).
    DynamicsConfig {
        finger_nodes: PER_FINGER,
        finger_capsule: 0.0,
        ..DynamicsConfig::new(variant, 32)
    }
}

#[test]
fn a_step_is_bounded_and_reaches_the_fingers() {
    let _serial = serial();
    let device = Device::flex().autodiff();
    let seq = sequence(3);
    // A fresh model predicts no motion (its output layer starts at zero); a few training
    // steps give it a motion that depends on the fingers.
    let mut model = seeded(Variant::NoCnn, &device);
    let opts = options(3e-3, 1, true);
    let now = points_tensor(&seq.states[0], &device);
    let (g0, g1) = (
        points_tensor(&seq.fingers[0], &device),
        points_tensor(&seq.fingers[1], &device),
    );
    let still = model.step(&model.at_rest(&now), (&g0, &g1), None).unwrap();
    assert_eq!(to_points(&still).unwrap(), to_points(&now).unwrap());
    let mut optim = AdamConfig::new().init();
    let spec = GridSpec::occupancy();
    for it in 0..3 {
        model = train_step(model, &mut optim, (&seq, it), &opts, &spec, &device)
            .unwrap()
            .0;
    }
    let now = points_tensor(&seq.states[0], &device);
    let f0 = points_tensor(&seq.fingers[0], &device).require_grad();
    let f1 = points_tensor(&seq.fingers[1], &device).require_grad();
    let next = model.step(&model.at_rest(&now), (&f0, &f1), None).unwrap();
    let moved = to_points(&(next.clone() - now.clone())).unwrap();
    let max = model.config.max_motion;
    assert!(
        moved
            .iter()
            .all(|d| d.x.abs() <= max && d.y.abs() <= max && d.z.abs() <= max)
    );
    // Without autodiff the step runs its per-edge work on the host: the same step.
    let plain = Dynamics {
        config: model.config.clone(),
        net: model.net.valid(),
    };
    let host = plain
        .step(
            &plain.at_rest(&now.clone().without_autodiff()),
            (
                &f0.clone().without_autodiff(),
                &f1.clone().without_autodiff(),
            ),
            None,
        )
        .unwrap();
    assert!(!host.device().is_autodiff());
    let (a, b) = (to_points(&next).unwrap(), to_points(&host).unwrap());
    assert!(a.iter().zip(&b).all(|(a, b)| (a - b).norm() <= 1e-7));
    assert!(
        moved.iter().any(|d| d.coords.norm() > 1e-5),
        "the step moves nodes"
    );
    // The planner's gradient: d(next)/d(finger positions) is not zero.
    let loss = next.sum();
    let grads = loss.backward();
    let g: Vec<f32> = f1.grad(&grads).unwrap().into_data().try_to_vec().unwrap();
    assert!(
        g.iter().any(|v| v.abs() > 0.0),
        "no gradient to the fingers"
    );
    // A history of another length than the model's is refused.
    let wrong = vec![now.clone(); model.config.history + 2];
    assert!(model.step(&wrong, (&f0, &f1), None).is_err());
}

#[test]
fn learns_a_push() {
    let _serial = serial();
    let device = Device::flex().autodiff();
    let mut model = seeded(Variant::NoCnn, &device);
    let seq = sequence(4);
    let spec = GridSpec::occupancy();
    let opts = options(3e-3, 2, true);
    let loss = |m: &Dynamics| {
        (0..=2)
            .map(|j| {
                scalar(&rollout_loss(m, &seq, j, 2, opts.dcd, opts.node, &spec, &device).unwrap())
                    .unwrap()
            })
            .sum::<f64>()
    };
    let first = loss(&model);
    let mut optim = AdamConfig::new().init();
    for it in 0..240 {
        let (m, _) = train_step(model, &mut optim, (&seq, it % 3), &opts, &spec, &device).unwrap();
        model = m;
    }
    let last = loss(&model);
    assert!(last < first * 0.5, "loss {first} → {last}");
}

/// Training options: Adam's `rate`, `horizon` steps a sample, the tabletop's training DCD.
fn options(rate: f64, horizon: usize, cnn: bool) -> TrainOptions {
    TrainOptions {
        learning_rate: rate,
        horizon,
        dcd: DcdParams {
            alpha: 255.0,
            lambda: 0.1,
        },
        node: 0.0,
        seed: 0,
        cnn,
    }
}

fn voxels() -> Voxels {
    let spec = GridSpec::occupancy();
    let mut classes = vec![0u8; 100 * 100 * 40];
    for i in 40..60 {
        for j in 40..60 {
            classes[spec.linear([i, j, 4])] = 3;
            for k in 5..10 {
                classes[spec.linear([i, j, k])] = 1;
            }
        }
    }
    Voxels::from_grid(&spec, &classes, None)
}

#[test]
fn voxel_features_feed_the_cnn_variant() {
    let _serial = serial();
    let device = Device::flex();
    let v = voxels();
    assert_eq!(v.len(), 400 * 6);
    // The plasticine's 400 × 5 without the plane's layer (which new models' CNN leaves out).
    let solid = v.without(3);
    assert_eq!(solid.len(), 400 * 5);
    assert!(solid.coords.iter().all(|c| c[2] >= 5));
    let at = |w: &Voxels, c: [i32; 3]| w.coords.iter().position(|x| *x == c).unwrap();
    let (i, j) = (at(&v, [41, 47, 6]), at(&solid, [41, 47, 6]));
    assert_eq!(
        v.features[7 * i..7 * i + 7],
        solid.features[7 * j..7 * j + 7]
    );
    // Features of a plasticine voxel: grid fractions, grey, class 1/3.
    let at = v.coords.iter().position(|c| *c == [40, 40, 5]).unwrap();
    let f = &v.features[7 * at..7 * at + 7];
    assert!((f[0] - 0.4).abs() < 1e-6 && (f[2] - 5.0 / 40.0).abs() < 1e-6);
    assert!((f[6] - 1.0 / 3.0).abs() < 1e-6);
    let model = seeded(Variant::Ours, &device);
    let seq = sequence(2);
    let spec = GridSpec::occupancy();
    let feats = model
        .voxel_features(&v, &seq.states[0], &spec, &device)
        .unwrap()
        .expect("ours has a CNN");
    assert_eq!(feats.dims(), [60, 32 + 64 + 128]);
    let with_voxels = GripSequence {
        voxels: vec![v.clone(); seq.frames.len()],
        ..seq.clone()
    };
    let out = model.rollout_grip(&with_voxels, &spec, &device).unwrap();
    assert_eq!(out.len(), 2);
    let now = points_tensor(&seq.states[0], &device);
    let f: Vec<Tensor<2>> = seq
        .fingers
        .iter()
        .map(|x| points_tensor(x, &device))
        .collect();
    // Without its features the CNN variant refuses to step.
    assert!(
        model
            .step(&model.at_rest(&now), (&f[0], &f[1]), None)
            .is_err()
    );
    // GNN-only variants have none.
    let gnn = seeded(Variant::Robocraft, &device);
    assert!(
        gnn.voxel_features(&v, &seq.states[0], &spec, &device)
            .unwrap()
            .is_none()
    );
}

#[test]
fn model_files_round_trip_and_refuse_others() {
    let _serial = serial();
    let device = Device::flex();
    let dir = std::env::temp_dir().join(format!("clayform-dyn-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = seeded(Variant::Ours, &device);
    let record = TrainingRecord {
        command: "test".into(),
        train_episodes: vec![0, 1],
        ..TrainingRecord::default()
    };
    let path = dir.join("dyn-ours.mpk");
    file::save(&path, &model, &record, None).unwrap();
    let loaded = file::load(&path, Some(Variant::Ours), &device).unwrap();
    assert_eq!(loaded.model.config, model.config);
    assert_eq!(loaded.training, record);
    // Same weights: same prediction.
    let seq = sequence(1);
    let v = voxels();
    let spec = GridSpec::occupancy();
    let seq = GripSequence {
        voxels: vec![v; seq.frames.len()],
        ..seq
    };
    let predict =
        |m: &Dynamics| to_points(&m.rollout_grip(&seq, &spec, &device).unwrap()[0]).unwrap();
    assert_eq!(predict(&model), predict(&loaded.model));

    let err = |p: &std::path::Path, v: Option<Variant>| {
        file::load(p, v, &device).unwrap_err().to_string()
    };
    // Another variant.
    let e = err(&path, Some(Variant::Robocraft));
    assert!(e.contains("holds a `ours` model, not `robocraft`"), "{e}");
    // Truncated.
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.join("cut.mpk");
    std::fs::write(&cut, &bytes[..bytes.len() - 100]).unwrap();
    let e = err(&cut, None);
    assert!(e.contains("cut.mpk") && e.contains("truncated"), "{e}");
    std::fs::write(&cut, &bytes[..20]).unwrap();
    assert!(err(&cut, None).contains("truncated"));
    // A flipped byte in the weights.
    let mut bad = bytes.clone();
    let n = bad.len();
    bad[n - 10] ^= 0x55;
    std::fs::write(&cut, &bad).unwrap();
    assert!(err(&cut, None).contains("corrupt"));
    // Another format version.
    let text = String::from_utf8_lossy(&bytes).into_owned();
    assert!(text.contains("\"format\":1"));
    let newer = bytes
        .windows(10)
        .position(|w| w == b"\"format\":1")
        .unwrap();
    let mut other = bytes.clone();
    other[newer + 9] = b'2';
    std::fs::write(&cut, &other).unwrap();
    let e = err(&cut, None);
    assert!(e.contains("format 2; this build reads format 1"), "{e}");
    // Not a model at all.
    std::fs::write(&cut, b"PK\x03\x04 something else entirely").unwrap();
    assert!(err(&cut, None).contains("not a clayform dynamics model file"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn nodes_inside_a_finger_are_pushed_to_its_surface() {
    let _serial = serial();
    use clayform_dynamics::model::push_out_of_fingers;
    let device = Device::flex().autodiff();
    // One finger of three nodes, tip at (0, 0, 0.01), radius 5 mm.
    let finger: Vec<Point> = (0..3)
        .map(|i| Point::new(0.0, 0.0, 0.01 + 0.01 * i as f64))
        .collect();
    let nodes = [
        Point::new(0.002, 0.0, 0.02), // inside, beside the axis: out along +x to 5 mm
        Point::new(0.0, 0.001, 0.007), // inside the tip's sphere: out from the tip centre
        Point::new(0.008, 0.0, 0.02), // outside: stays
        Point::new(0.0, 0.0, 0.001),  // below the tip, 9 mm from it: stays
    ];
    let f = points_tensor(&finger, &device).require_grad();
    let out = push_out_of_fingers(points_tensor(&nodes, &device), &f, 3, 0.005);
    let got = to_points(&out).unwrap();
    assert!(
        (got[0] - Point::new(0.005, 0.0, 0.02)).norm() < 1e-6,
        "{:?}",
        got[0]
    );
    let tip = Point::new(0.0, 0.0, 0.01);
    assert!(((got[1] - tip).norm() - 0.005).abs() < 1e-6, "{:?}", got[1]);
    assert!(
        (got[1] - tip)
            .normalize()
            .dot(&(nodes[1] - tip).normalize())
            > 0.999
    );
    assert!((got[2] - nodes[2]).norm() < 1e-7 && (got[3] - nodes[3]).norm() < 1e-7);
    // A pushed node moves with the finger: d(x of node 0)/d(finger x) = 1 for the tip row.
    let g = out.slice([0..1, 0..1]).sum().backward();
    let gf: Vec<f32> = f.grad(&g).unwrap().into_data().try_to_vec().unwrap();
    assert!((gf[0] - 1.0).abs() < 1e-4, "{gf:?}");
}

#[test]
fn the_rigid_head_moves_the_object_as_one_body() {
    use clayform_dynamics::model::planar_motion;
    let device = Device::flex();
    let nodes = slab(50, 4);
    let t = points_tensor(&nodes, &device);
    let (sx, sy, turn) = (0.003f32, -0.002f32, 0.04f32);
    let slide =
        Tensor::<2>::from_data(burn::tensor::TensorData::new(vec![sx, sy], [1, 2]), &device);
    let angle = Tensor::<2>::from_data(burn::tensor::TensorData::new(vec![turn], [1, 1]), &device);
    let moved = to_points(&(t.clone() + planar_motion(&t, slide, angle))).unwrap();
    let centroid =
        |p: &[Point]| p.iter().map(|q| q.coords).sum::<nalgebra::Vector3<f64>>() / p.len() as f64;
    let (c0, c1) = (centroid(&nodes), centroid(&moved));
    // The centroid slides by exactly the slide; heights stay.
    assert!((c1.x - c0.x - sx as f64).abs() < 1e-6 && (c1.y - c0.y - sy as f64).abs() < 1e-6);
    assert!(
        nodes
            .iter()
            .zip(&moved)
            .all(|(a, b)| (a.z - b.z).abs() < 1e-7)
    );
    // Every node turns by the same angle about the centroid, so distances are kept.
    for (a, b) in nodes.iter().zip(&moved) {
        let (u, v) = (a.coords - c0, b.coords - c1);
        if u.xy().norm() > 1e-3 {
            let got = (u.x * v.y - u.y * v.x).atan2(u.x * v.x + u.y * v.y);
            assert!((got - turn as f64).abs() < 1e-4, "turned {got}");
        }
    }
    for i in 0..nodes.len() {
        for j in 0..i {
            let (d0, d1) = ((nodes[i] - nodes[j]).norm(), (moved[i] - moved[j]).norm());
            assert!((d0 - d1).abs() < 1e-6);
        }
    }
}

#[test]
fn warm_up_steps_train_the_gnn_and_leave_the_cnn() {
    let _serial = serial();
    let device = Device::flex().autodiff();
    let mut model = seeded(Variant::Ours, &device);
    let spec = GridSpec::occupancy();
    let seq = GripSequence {
        voxels: vec![voxels(); 3],
        ..sequence(2)
    };
    let values = |t: Tensor<2>| {
        t.into_data()
            .convert::<f32>()
            .try_into_vec::<f32>()
            .unwrap()
    };
    let cnn = |m: &Dynamics| {
        values(
            m.voxel_features(&seq.voxels[0], &seq.states[0], &spec, &device)
                .unwrap()
                .unwrap(),
        )
    };
    let blank = model.blank_features(seq.states[0].len(), &device).unwrap();
    assert_eq!(
        blank.dims(),
        model
            .features_at(&seq, 0, &spec, &device)
            .unwrap()
            .unwrap()
            .dims()
    );
    assert!(
        seeded(Variant::NoCnn, &device)
            .blank_features(60, &device)
            .is_none()
    );
    let predicted = |m: &Dynamics| {
        let past = vec![points_tensor(&seq.states[0], &device)];
        let f: Vec<Tensor<2>> = seq.fingers[..2]
            .iter()
            .map(|x| points_tensor(x, &device))
            .collect();
        let blank = m.blank_features(60, &device);
        values(m.rollout(past, &f, blank.as_ref()).unwrap().remove(0))
    };
    let mut opts = options(1e-3, 1, false);
    let (cnn0, pred0) = (cnn(&model), predicted(&model));
    let mut optim = AdamConfig::new().init();
    for j in 0..2 {
        model = train_step(model, &mut optim, (&seq, j), &opts, &spec, &device)
            .unwrap()
            .0;
    }
    // The propagation network learnt; the CNN, never run, kept its weights.
    assert_ne!(predicted(&model), pred0);
    assert_eq!(cnn(&model), cnn0);
    // Afterwards the whole model trains: the first step gives the CNN's features weights in
    // the node encoder (they start at zero), the next reaches the CNN.
    opts.cnn = true;
    model = train_step(model, &mut optim, (&seq, 0), &opts, &spec, &device)
        .unwrap()
        .0;
    assert_eq!(cnn(&model), cnn0);
    model = train_step(model, &mut optim, (&seq, 1), &opts, &spec, &device)
        .unwrap()
        .0;
    assert_ne!(cnn(&model), cnn0);
}

/// Every parameter's gradient of `loss`, flattened, in the module's order.
fn parameter_gradients(model: &Dynamics, loss: Tensor<1>) -> Vec<Vec<f32>> {
    struct Collect<'a> {
        grads: &'a burn::tensor::Gradients,
        out: Vec<Vec<f32>>,
    }
    impl burn::module::ModuleVisitor for Collect<'_> {
        fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
            let g = param.val().grad(self.grads).map_or_else(Vec::new, |g| {
                g.into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
            });
            self.out.push(g);
        }
    }
    let grads = loss.backward();
    let mut c = Collect {
        grads: &grads,
        out: Vec::new(),
    };
    model.net.visit(&mut c);
    c.out
}

#[test]
fn a_batched_step_equals_its_samples_alone() {
    // Three grips of their own (slab, closing speed, start), stepped as one disjoint graph:
    // each sample's loss and the gradients of their sum must be those of the samples alone.
    // Every per-graph part is on: the centroid origin, the graph-level mean, the rigid head,
    // the fingers' push, and (for `ours`) CNN features of each sample's own.
    let _serial = serial();
    let device = Device::flex().autodiff();
    let seqs = [
        sequence_of(4, 1, 0.004),
        sequence_of(4, 2, 0.006),
        sequence_of(4, 3, 0.003),
    ];
    let starts = [0, 2, 1];
    let samples: Vec<(&GripSequence, usize)> = seqs.iter().zip(starts).collect();
    let spec = GridSpec::occupancy();
    for variant in [Variant::NoCnn, Variant::Ours] {
        device.seed(7);
        let mut model = Dynamics::new(
            DynamicsConfig {
                finger_nodes: PER_FINGER,
                finger_capsule: 0.0075,
                ..DynamicsConfig::new(variant, 32)
            },
            &device,
        );
        assert!(model.config.centred && model.config.global && model.config.rigid);
        // A few batched steps first: the zero-initialised outputs become non-zero.
        let mut optim = AdamConfig::new().init();
        for _ in 0..3 {
            model = train_batch(
                model,
                &mut optim,
                &samples,
                &options(1e-2, 2, false),
                &spec,
                &device,
            )
            .unwrap()
            .0;
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let features: Vec<Option<Tensor<2>>> = seqs
            .iter()
            .map(|s| {
                model.blank_features(s.states[0].len(), &device).map(|z| {
                    let [k, c] = z.dims();
                    let v: Vec<f32> = (0..k * c).map(|_| rng.gen_range(-1.0..1.0)).collect();
                    Tensor::from_data(burn::tensor::TensorData::new(v, [k, c]), &device)
                })
            })
            .collect();
        let stacked = features[0]
            .is_some()
            .then(|| Tensor::cat(features.iter().flatten().cloned().collect(), 0));
        let dcd = options(0.0, 2, true).dcd;
        // With the correspondence term, so that it too is checked per sample.
        let node = 0.5;
        let batch =
            batch_rollout_loss(&model, &samples, 2, dcd, node, stacked.as_ref(), &device).unwrap();
        let alone: Vec<Tensor<1>> = samples
            .iter()
            .zip(&features)
            .map(|(&(seq, start), f)| {
                rollout_loss_from(&model, seq, start, 2, dcd, node, f.as_ref(), &device).unwrap()
            })
            .collect();
        let (b, a) = (
            values(&batch).unwrap(),
            alone.iter().map(|l| scalar(l).unwrap()).collect::<Vec<_>>(),
        );
        assert_eq!(b.len(), 3);
        for (x, y) in b.iter().zip(&a) {
            assert!(
                (x - y).abs() <= 1e-5 * y.abs(),
                "{variant}: batched {b:?}, alone {a:?}"
            );
        }
        // The samples differ, so a mix-up of their graphs would show.
        assert!((a[0] - a[1]).abs() > 1e-3 * a[0] && (a[1] - a[2]).abs() > 1e-3 * a[1]);

        let batched = parameter_gradients(&model, batch.sum());
        let mut summed: Vec<Vec<f32>> = Vec::new();
        for l in alone {
            let g = parameter_gradients(&model, l);
            if summed.is_empty() {
                summed = g;
            } else {
                for (s, g) in summed.iter_mut().zip(g) {
                    if s.is_empty() {
                        *s = g;
                    } else if !g.is_empty() {
                        s.iter_mut().zip(g).for_each(|(s, g)| *s += g);
                    }
                }
            }
        }
        assert_eq!(batched.len(), summed.len());
        let mut compared = 0;
        for (p, (x, y)) in batched.iter().zip(&summed).enumerate() {
            assert_eq!(
                x.len(),
                y.len(),
                "{variant}: parameter {p} has a gradient in one only"
            );
            let scale = y.iter().fold(0f32, |m, v| m.max(v.abs()));
            for (u, v) in x.iter().zip(y) {
                assert!(
                    (u - v).abs() <= 1e-4 * scale + 1e-7,
                    "{variant}: parameter {p}: batched {u}, summed {v} (largest {scale})"
                );
            }
            compared += usize::from(scale > 0.0);
        }
        // The rigid head, the predictor and the propagation network all had gradients.
        assert!(
            compared >= 10,
            "{variant}: {compared} parameters with gradients"
        );
    }
}
