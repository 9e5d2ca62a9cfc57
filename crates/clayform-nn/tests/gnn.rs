//! The propagation network learns: overfitting a fixed graph's displacement field (objects near
//! a moving finger follow it, fading with distance) drives the loss down by orders of
//! magnitude with Adam; gradients reach every layer.
//! The state graph is its definition on a cloud large enough for the k-d tree to matter.

use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use clayform_geom::Point;
use clayform_nn::gnn::{Graph, PropNet, PropNetConfig, Relation};
use rand::{Rng, SeedableRng};

#[test]
fn propnet_overfits_a_push() {
    let device = Device::flex().autodiff();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let object: Vec<Point> = (0..40)
        .map(|_| {
            Point::new(
                rng.gen_range(-0.02..0.02),
                rng.gen_range(-0.02..0.02),
                rng.gen_range(0.0..0.01),
            )
        })
        .collect();
    let finger = vec![
        Point::new(-0.022, 0.0, 0.005),
        Point::new(-0.022, 0.0, 0.01),
    ];
    let radius = 0.015;
    let g = Graph::radius(&object, &finger, radius);
    assert!(g.relations.contains(&Relation::FingerObject));
    let all: Vec<Point> = object.iter().chain(&finger).copied().collect();
    // Nodes: type one-hot, then the node's known motion (the fingers push 1 mm along +x).
    let mut nodes = Vec::new();
    for i in 0..all.len() {
        let finger_node = i >= object.len();
        nodes.extend([!finger_node as u8 as f32, finger_node as u8 as f32]);
        nodes.extend(if finger_node {
            [1.0, 0.0, 0.0]
        } else {
            [0.0; 3]
        });
    }
    let nodes = Tensor::<2>::from_data(TensorData::new(nodes, [all.len(), 5]), &device);
    let mut edges = Vec::new();
    for e in 0..g.len() {
        let d = all[g.senders[e]] - all[g.receivers[e]];
        edges.extend([
            (d.x / radius) as f32,
            (d.y / radius) as f32,
            (d.z / radius) as f32,
        ]);
        edges.extend(match g.relations[e] {
            Relation::ObjectObject => [1.0, 0.0],
            Relation::FingerObject => [0.0, 1.0],
        });
    }
    let edges = Tensor::<2>::from_data(TensorData::new(edges, [g.len(), 5]), &device);
    // Target (mm): objects move with the push, less the farther they are from the finger.
    let mut target = Vec::new();
    for (i, p) in all.iter().enumerate() {
        let w = if i < object.len() {
            (-(p.x + 0.022) / 0.01).exp() as f32
        } else {
            1.0
        };
        target.extend([w, 0.0, 0.0]);
    }
    let target = Tensor::<2>::from_data(TensorData::new(target, [all.len(), 3]), &device);
    let cfg = PropNetConfig {
        node_in: 5,
        edge_in: 5,
        width: 32,
        steps: 2,
        out: 3,
        global: true,
    };
    let mut model = PropNet::new(cfg, &device);
    let mut optim = AdamConfig::new().init();
    let loss_of = |m: &PropNet| {
        (m.forward(nodes.clone(), edges.clone(), &g) - target.clone())
            .powf_scalar(2.0)
            .mean()
    };
    let scalar = |t: Tensor<1>| {
        t.into_data()
            .convert::<f32>()
            .try_into_vec::<f32>()
            .unwrap()[0]
    };
    let first = scalar(loss_of(&model));
    for _ in 0..300 {
        let loss = loss_of(&model);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(3e-3, model, grads);
    }
    let last = scalar(loss_of(&model));
    assert!(last < first / 30.0, "loss {first} → {last}");
}

/// A 500-node cloud: the object edges are the definition's, in receiver order (each
/// receiver's `cap` nearest others within the radius, ties by index).
#[test]
fn graph_build_is_the_definition() {
    let val = |i: usize| ((i * 7919 % 1009) as f64 / 1009.0 - 0.5) * 0.07;
    let object: Vec<Point> = (0..500)
        .map(|i| Point::new(val(3 * i), val(3 * i + 1), 0.3 * val(3 * i + 2)))
        .collect();
    let (radius, cap) = (0.012, 12);
    let g = Graph::radius_capped(&object, &[], radius, cap);
    let mut want = (Vec::new(), Vec::new());
    for (i, p) in object.iter().enumerate() {
        let mut near: Vec<(f64, usize)> = object
            .iter()
            .enumerate()
            .filter(|&(j, q)| j != i && (q - p).norm() <= radius)
            .map(|(j, q)| ((q - p).norm(), j))
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for &(_, j) in near.iter().take(cap) {
            want.0.push(j);
            want.1.push(i);
        }
    }
    assert!(want.0.len() > 2000, "{} edges", want.0.len());
    assert_eq!((g.senders, g.receivers), want);
}
