//! The occupancy network's inference path equals its training graph, files round-trip and
//! refuse what is not theirs, and a training step lowers the loss of the frame it saw.

use burn::optim::AdamConfig;
use burn::tensor::{Device, Distribution, Tensor};
use clayform_geom::Camera;
use clayform_perceive::OccNet;
use clayform_perceive::file::{self, TrainingRecord};
use clayform_perceive::geometry::tabletop_like_cameras;
use clayform_perceive::loss::{Targets, flat, total_loss};
use clayform_perceive::model::{CLASSES, OccNetConfig, Sampling};
use clayform_perceive::train::train_step;

/// The tests share one flex device, its random generator and burn's autodiff graph: each holds
/// this for its whole run, so that its seeded draws are its own (as in the dynamics tests).
static DEVICE: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn lock() -> std::sync::MutexGuard<'static, ()> {
    DEVICE.lock().unwrap_or_else(|e| e.into_inner())
}

fn cameras() -> Vec<Camera> {
    tabletop_like_cameras(160, 120)
}

fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
}

#[test]
fn inference_equals_the_training_graph() {
    let _device = lock();
    let d = Device::flex();
    d.seed(3);
    let bilinear = OccNet::new(OccNetConfig::preset("cpu").unwrap(), &d).unwrap();
    let rig = bilinear.rig(&cameras(), &d).unwrap();
    let images = Tensor::<4>::random([4, 3, 120, 160], Distribution::Default, &d);
    let mut outputs = Vec::new();
    // The presets' bilinear 4 mm samples, and the nearest pixel of the networks before them.
    for net in [bilinear.clone(), bilinear.with_sampling(Sampling::Nearest)] {
        let full = net
            .module
            .forward(images.clone(), &rig)
            .logits
            .pop()
            .unwrap();
        let a = host(flat(&full));
        let b = net.module.infer(images.clone(), &rig);
        assert_eq!(a.len(), 100 * 100 * 40 * CLASSES);
        let worst = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0f32, f32::max);
        assert!(worst < 1e-4, "largest difference {worst}");
        outputs.push(b);
    }
    // The same weights: the two samplings differ, so the flag reaches both paths.
    assert_ne!(outputs[0], outputs[1]);
}

#[test]
fn a_training_step_lowers_the_loss_of_its_frame() {
    let _device = lock();
    let d = Device::flex().autodiff();
    d.seed(5);
    let cfg = OccNetConfig::preset("cpu").unwrap();
    let mut net = OccNet::new(cfg.clone(), &d).unwrap();
    let rig = net.rig(&cameras(), &d).unwrap();
    let images = Tensor::<4>::random([4, 3, 120, 160], Distribution::Default, &d);
    let mut labels = vec![0u8; 400_000];
    for i in 0..100 {
        for j in 0..100 {
            labels[(i * 100 + j) * 40 + 4] = 3;
            if (35..65).contains(&i) && (35..65).contains(&j) {
                for k in 5..15 {
                    labels[(i * 100 + j) * 40 + k] = 1;
                }
            }
        }
    }
    let targets = Targets::new(&labels, cfg.grid, &cfg.factors(), &[1.0; CLASSES], &d);
    let mut optim = AdamConfig::new().init();
    let mut losses = Vec::new();
    for _ in 0..6 {
        let (n, l) = train_step(net, &mut optim, images.clone(), &rig, &targets, 2e-3).unwrap();
        net = n;
        losses.push(l);
    }
    let (after, _) = total_loss(&net.module.forward(images, &rig), &targets);
    let after = host(after)[0] as f64;
    losses.push(after);
    assert!(losses.windows(2).all(|w| w[1] < w[0]), "{losses:?}");
    assert!(after < 0.95 * losses[0], "{losses:?}");
}

#[test]
fn files_round_trip_and_refuse_others() {
    let _device = lock();
    let d = Device::flex();
    d.seed(1);
    let net = OccNet::new(OccNetConfig::preset("cpu").unwrap(), &d).unwrap();
    let dir = std::env::temp_dir().join(format!("clayform-occnet-file-{}", std::process::id()));
    let p = dir.join("n.mpk");
    let record = TrainingRecord {
        epochs: 3,
        ..Default::default()
    };
    file::save(&p, &net, &record, None).unwrap();
    let l = file::load(&p, &d).unwrap();
    assert_eq!(l.training, record);
    assert_eq!(l.net.config, net.config);
    let rig = net.rig(&cameras(), &d).unwrap();
    let images = Tensor::<4>::random([4, 3, 120, 160], Distribution::Default, &d);
    assert_eq!(
        net.module.infer(images.clone(), &rig),
        l.net.module.infer(images, &rig)
    );
    let bytes = std::fs::read(&p).unwrap();
    let cut = dir.join("cut.mpk");
    std::fs::write(&cut, &bytes[..bytes.len() - 10]).unwrap();
    let e = file::load(&cut, &d).unwrap_err().to_string();
    assert!(e.contains("cut.mpk") && e.contains("truncated"), "{e}");
    let other = dir.join("other.mpk");
    std::fs::write(&other, b"clayform-dyn\nrest").unwrap();
    let e = file::load(&other, &d).unwrap_err().to_string();
    assert!(e.contains("not a clayform occupancy network file"), "{e}");
    // Three cameras for a four-view network.
    let e = net.rig(&cameras()[..3], &d).unwrap_err().to_string();
    assert!(e.contains("takes 4 views, got 3 cameras"), "{e}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn presets_build_and_unknown_ones_are_refused() {
    let _device = lock();
    let d = Device::flex();
    for p in ["cpu", "gpu"] {
        let c = OccNetConfig::preset(p).unwrap();
        assert_eq!(c.factors(), vec![4, 2, 1]);
        OccNet::new(c, &d).unwrap();
    }
    let e = OccNetConfig::preset("tpu").unwrap_err().to_string();
    assert!(e.contains("unknown preset `tpu`"), "{e}");
}
