//! The four-level sparse backbone and the voxel set abstraction: level grids and widths,
//! gradients reaching the input layer, each node reading its own voxel's features, and the
//! bird's-eye-view interpolation exact on a linear field.

use burn::tensor::{Device, Tensor, TensorData};
use clayform_nn::backbone::{Level, SparseBackbone, WIDTHS, voxel_set_abstraction};
use clayform_nn::sparse::{Coord, Rulebook};

fn slab() -> Vec<Coord> {
    let mut v = Vec::new();
    for i in 30..60 {
        for j in 35..65 {
            for k in 5..15 {
                if (i + j + k) % 3 != 0 {
                    v.push([i, j, k]);
                }
            }
        }
    }
    v
}

#[test]
fn levels_strides_and_gradients() {
    let device = Device::flex().autodiff();
    let coords = slab();
    let n = coords.len();
    let x: Vec<f32> = coords
        .iter()
        .flat_map(|c| {
            [
                c[0] as f32 / 100.0,
                c[1] as f32 / 100.0,
                c[2] as f32 / 40.0,
                0.2,
                0.35,
                0.8,
                1.0,
            ]
        })
        .collect();
    let x = Tensor::<2>::from_data(TensorData::new(x, [n, 7]), &device).require_grad();
    let net = SparseBackbone::new(7, &device);
    let levels = net.forward(&coords, [100, 100, 40], x.clone());
    assert_eq!(levels.len(), 4);
    assert_eq!(levels[1].dims, [50, 50, 20]);
    assert_eq!(levels[2].dims, [25, 25, 10]);
    assert_eq!(levels[3].dims, [13, 13, 5]);
    for (l, level) in levels.iter().enumerate() {
        assert_eq!(level.features.dims(), [level.coords.len(), WIDTHS[l]]);
    }
    assert_eq!(
        levels[1].coords,
        Rulebook::strided(&coords, [100, 100, 40], 3, 2, 1).out_coords
    );
    // A node's features: 32 + 64 + 64 + 64.
    let nodes = [[45.5, 50.5, 10.5], [0.5, 0.5, 0.5]];
    let f = voxel_set_abstraction(&levels, &nodes);
    assert_eq!(f.dims(), [2, 32 + 64 + 64 + 64]);
    let grads = f.sum().backward();
    let g: Vec<f32> = x.grad(&grads).unwrap().into_data().try_into_vec().unwrap();
    assert!(g.iter().any(|v| *v != 0.0));
}

#[test]
fn nodes_read_their_own_voxels_and_bev_is_bilinear() {
    let device = Device::flex();
    // Level l's features: the voxel's own coordinates; level 4 covers a whole 13 × 13 plane
    // with features (a·x + b·y, 1), linear in the cell.
    let coords: Vec<Coord> = slab();
    let mk = |coords: Vec<Coord>, dims: [usize; 3], f: &dyn Fn(&Coord) -> Vec<f32>, c: usize| {
        let v: Vec<f32> = coords.iter().flat_map(f).collect();
        let n = coords.len();
        Level {
            coords,
            dims,
            features: Tensor::from_data(TensorData::new(v, [n, c]), &device),
        }
    };
    let own = |c: &Coord| vec![c[0] as f32, c[1] as f32, c[2] as f32];
    let l2 = Rulebook::strided(&coords, [100, 100, 40], 3, 2, 1).out_coords;
    let l3 = Rulebook::strided(&l2, [50, 50, 20], 3, 2, 1).out_coords;
    let plane: Vec<Coord> = (0..13)
        .flat_map(|i| (0..13).map(move |j| [i, j, 0]))
        .collect();
    let levels = vec![
        mk(coords.clone(), [100, 100, 40], &own, 3),
        mk(l2, [50, 50, 20], &own, 3),
        mk(l3, [25, 25, 10], &own, 3),
        mk(
            plane,
            [13, 13, 5],
            &|c: &Coord| vec![2.0 * c[0] as f32 - 3.0 * c[1] as f32, 1.0],
            2,
        ),
    ];
    let nodes = [[45.5, 50.5, 10.5], [40.2, 61.7, 7.3], [99.0, 99.0, 39.0]];
    let f: Vec<f32> = voxel_set_abstraction(&levels, &nodes)
        .into_data()
        .try_into_vec()
        .unwrap();
    let width = 3 + 3 + 2 + 2;
    for (r, v) in nodes.iter().enumerate() {
        let row = &f[r * width..(r + 1) * width];
        for (l, off) in [(1usize, 0usize), (2, 3)] {
            let q = v.map(|x| (x / (1 << l) as f64).floor() as f32);
            let active = levels[l].coords.contains(&q.map(|x| x as i32));
            let want = if active { q } else { [0.0; 3] };
            assert_eq!(&row[off..off + 3], &want, "node {r} level {}", l + 1);
        }
        // BEV: linear inside the plane's centres.
        let (gx, gy) = (v[0] / 8.0 - 0.5, v[1] / 8.0 - 0.5);
        if gx >= 0.0 && gy >= 0.0 && gx <= 12.0 && gy <= 12.0 {
            assert!(
                (row[8] as f64 - (2.0 * gx - 3.0 * gy)).abs() < 1e-4,
                "node {r}: {}",
                row[8]
            );
            assert!((row[9] - 1.0).abs() < 1e-6);
        }
    }
    // The first node sits inside the slab: its level-2 voxel is active.
    assert_eq!(&f[0..3], &[22.0, 25.0, 5.0]);
}
