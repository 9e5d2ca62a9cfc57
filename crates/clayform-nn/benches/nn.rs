//! Building blocks of the dynamics model on the flex backend, 2 threads: the training loss on
//! 300-point sets (forward + backward), a sparse convolution over 20 000 voxels (32 → 32
//! channels, forward + backward), and one propagation-network step for k = 300 object nodes
//! and 22 finger nodes at RoboCraft's width 150 (graph build included).

use burn::tensor::{Device, Tensor, TensorData};
use clayform_geom::Point;
use clayform_geom::metrics::{DcdParams, LossWeights};
use clayform_nn::gnn::{Graph, PropNet, PropNetConfig};
use clayform_nn::losses::point_losses;
use clayform_nn::sparse::{Coord, Rulebook, sparse_conv};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};

fn cloud(n: usize, seed: u64) -> Vec<Point> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            Point::new(
                rng.gen_range(-0.035..0.035),
                rng.gen_range(-0.035..0.035),
                rng.gen_range(0.0..0.025),
            )
        })
        .collect()
}

fn tensor(p: &[Point], device: &Device) -> Tensor<2> {
    let v: Vec<f32> = p
        .iter()
        .flat_map(|q| [q.x as f32, q.y as f32, q.z as f32])
        .collect();
    Tensor::from_data(TensorData::new(v, [p.len(), 3]), device)
}

fn bench(c: &mut Criterion) {
    // As the program runs (src/main.rs).
    clayform_nn::alloc::keep_freed_memory();
    let device = Device::flex().autodiff();
    let mut g = c.benchmark_group("nn");
    g.sample_size(20);
    let (a, b) = (cloud(300, 1), cloud(300, 2));
    let params = DcdParams {
        alpha: 255.0,
        lambda: 0.1,
    };
    g.bench_function("loss_300_fwd_bwd", |bch| {
        bch.iter(|| {
            let p = tensor(&a, &device).require_grad();
            let l = point_losses(&p, &tensor(&b, &device), params)
                .unwrap()
                .total(LossWeights::PAPER);
            l.backward()
        })
    });

    // 20 000 occupied voxels of a 100 × 100 × 40 grid: a slab 70 × 70 × ~4 voxels... filled
    // densely in a block so that neighbourhoods are realistic.
    let sites: Vec<Coord> = (0..50)
        .flat_map(|i| (0..50).flat_map(move |j| (0..8).map(move |k| [i, j, k])))
        .collect();
    let n = sites.len();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let x: Vec<f32> = (0..n * 32).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let w: Vec<f32> = (0..27 * 32 * 32)
        .map(|_| rng.gen_range(-0.1..0.1))
        .collect();
    g.bench_function("rulebook_submanifold_20k", |bch| {
        bch.iter(|| Rulebook::submanifold(&sites, 3))
    });
    let rules = Rulebook::submanifold(&sites, 3);
    g.bench_function("sparse_conv_20k_32x32_fwd_bwd", |bch| {
        bch.iter(|| {
            let xt =
                Tensor::<2>::from_data(TensorData::new(x.clone(), [n, 32]), &device).require_grad();
            let wt = Tensor::<3>::from_data(TensorData::new(w.clone(), [27, 32, 32]), &device)
                .require_grad();
            sparse_conv(&xt, &rules, &wt, None).sum().backward()
        })
    });

    let object = cloud(300, 4);
    let finger: Vec<Point> = (0..22)
        .map(|i| {
            Point::new(
                if i < 11 { 0.03 } else { -0.03 },
                0.0,
                0.01 * (i % 11) as f64,
            )
        })
        .collect();
    let cfg = PropNetConfig {
        node_in: 14,
        edge_in: 6,
        width: 150,
        steps: 2,
        out: 3,
        global: false,
    };
    let plain = Device::flex();
    let model = PropNet::new(cfg, &plain);
    g.bench_function("propnet_step_300_nodes_w150", |bch| {
        bch.iter(|| {
            let graph = Graph::radius(&object, &finger, 0.014);
            let nodes = Tensor::<2>::zeros([322, 14], &plain);
            let edges = Tensor::<2>::zeros([graph.len(), 6], &plain);
            model.forward(nodes, edges, &graph)
        })
    });
    // The backbone on a frame's occupancy: a 70 × 70 × 25 mm slab (35 × 35 × 13 voxels) on the
    // plane layer (100 × 100), 26 000 voxels; forward only (rollouts use it at the first step).
    let mut occ: Vec<clayform_nn::sparse::Coord> = (0..100)
        .flat_map(|i| (0..100).map(move |j| [i, j, 4]))
        .collect();
    occ.extend((32..67).flat_map(|i| (32..67).flat_map(move |j| (5..18).map(move |k| [i, j, k]))));
    let nv = occ.len();
    let feats = Tensor::<2>::zeros([nv, 7], &plain);
    let backbone = clayform_nn::backbone::SparseBackbone::new(7, &plain);
    let nodes: Vec<[f64; 3]> = (0..300)
        .map(|i| [40.0 + (i % 20) as f64, 40.0 + (i / 20) as f64, 10.0])
        .collect();
    g.bench_function(format!("backbone_vsa_{nv}_voxels_fwd"), |bch| {
        bch.iter(|| {
            let levels = backbone.forward(&occ, [100, 100, 40], feats.clone());
            clayform_nn::backbone::voxel_set_abstraction(&levels, &nodes)
        })
    });
    for cap in [16usize, 10] {
        g.bench_function(format!("propnet_step_300_nodes_w150_cap{cap}"), |bch| {
            bch.iter(|| {
                let graph = Graph::radius_capped(&object, &finger, 0.014, cap);
                let nodes = Tensor::<2>::zeros([322, 14], &plain);
                let edges = Tensor::<2>::zeros([graph.len(), 6], &plain);
                model.forward(nodes, edges, &graph)
            })
        });
    }
    eprintln!(
        "edges: all {}, cap 16 {}, cap 10 {}",
        Graph::radius(&object, &finger, 0.014).len(),
        Graph::radius_capped(&object, &finger, 0.014, 16).len(),
        Graph::radius_capped(&object, &finger, 0.014, 10).len()
    );
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
