//! The rulebook sparse convolution equals burn's dense `conv3d`: on a densely filled grid
//! (submanifold and strided), on a sparse grid at its active sites, and in its gradients.

use burn::tensor::module::conv3d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{Device, Tensor, TensorData};
use clayform_nn::sparse::{Coord, Rulebook, from_dense_weight, sparse_conv};
use rand::{Rng, SeedableRng};

fn random(shape: &[usize], seed: u64) -> Vec<f32> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..shape.iter().product::<usize>())
        .map(|_| rng.gen_range(-1.0..1.0))
        .collect()
}

fn vec(t: Tensor<2>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_into_vec().unwrap()
}

/// A grid `[C, X, Y, Z]` with the given active sites and features; the rest zero.
fn dense_input(
    dims: [usize; 3],
    c: usize,
    sites: &[Coord],
    feats: &[f32],
    device: &Device,
) -> Tensor<5> {
    let [nx, ny, nz] = dims;
    let mut v = vec![0f32; c * nx * ny * nz];
    for (r, s) in sites.iter().enumerate() {
        for ch in 0..c {
            v[((ch * nx + s[0] as usize) * ny + s[1] as usize) * nz + s[2] as usize] =
                feats[r * c + ch];
        }
    }
    Tensor::from_data(TensorData::new(v, [1, c, nx, ny, nz]), device)
}

/// Dense output `[1, C, X, Y, Z]` read at `sites`: `[N, C]` row-major.
fn at_sites(y: Tensor<5>, sites: &[Coord]) -> Vec<f32> {
    let [_, c, nx, ny, nz] = y.dims();
    let v: Vec<f32> = y.into_data().convert::<f32>().try_into_vec().unwrap();
    let mut out = Vec::new();
    for s in sites {
        assert!((s[0] as usize) < nx && (s[1] as usize) < ny && (s[2] as usize) < nz);
        for ch in 0..c {
            out.push(v[((ch * nx + s[0] as usize) * ny + s[1] as usize) * nz + s[2] as usize]);
        }
    }
    out
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

fn check(dims: [usize; 3], sites: Vec<Coord>, stride: usize, seed: u64) {
    let device = Device::flex();
    let (c_in, c_out) = (3, 5);
    let feats = random(&[sites.len(), c_in], seed);
    let w = Tensor::<5>::from_data(
        TensorData::new(
            random(&[c_out, c_in, 3, 3, 3], seed + 1),
            [c_out, c_in, 3, 3, 3],
        ),
        &device,
    );
    let b = Tensor::<1>::from_data(
        TensorData::new(random(&[c_out], seed + 2), [c_out]),
        &device,
    );
    let x = Tensor::<2>::from_data(TensorData::new(feats.clone(), [sites.len(), c_in]), &device);
    let rules = if stride == 1 {
        Rulebook::submanifold(&sites, 3)
    } else {
        Rulebook::strided(&sites, dims, 3, stride, 1)
    };
    let sparse = vec(sparse_conv(&x, &rules, &from_dense_weight(&w), Some(&b)));
    let dense = conv3d(
        dense_input(dims, c_in, &sites, &feats, &device),
        w,
        Some(b),
        ConvOptions::new([stride; 3], [1; 3], [1; 3], 1),
    );
    let want = at_sites(dense, &rules.out_coords);
    assert!(
        max_diff(&sparse, &want) < 1e-4,
        "stride {stride}: {}",
        max_diff(&sparse, &want)
    );
}

fn all_sites(dims: [usize; 3]) -> Vec<Coord> {
    let mut v = Vec::new();
    for i in 0..dims[0] as i32 {
        for j in 0..dims[1] as i32 {
            for k in 0..dims[2] as i32 {
                v.push([i, j, k]);
            }
        }
    }
    v
}

#[test]
fn densely_filled_grid_equals_dense_conv3d() {
    let dims = [6, 5, 4];
    check(dims, all_sites(dims), 1, 1);
    check(dims, all_sites(dims), 2, 2);
    // Strided output covers the dense output grid exactly.
    let r = Rulebook::strided(&all_sites(dims), dims, 3, 2, 1);
    assert_eq!(Rulebook::strided_dims(dims, 3, 2, 1), [3, 3, 2]);
    assert_eq!(r.out_coords.len(), 3 * 3 * 2);
}

#[test]
fn sparse_grid_equals_dense_conv3d_at_active_sites() {
    let dims = [9, 8, 7];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let sites: Vec<Coord> = all_sites(dims)
        .into_iter()
        .filter(|_| rng.gen_bool(0.3))
        .collect();
    // Submanifold: the dense result at the active sites (inactive neighbours are zeros).
    check(dims, sites.clone(), 1, 3);
    // Strided: every output whose window meets an active input; the others are bias only in the
    // dense result and absent from the sparse one.
    check(dims, sites, 2, 4);
}

#[test]
fn gradients_equal_dense_conv3d() {
    let device = Device::flex().autodiff();
    let dims = [5, 4, 4];
    let sites = all_sites(dims);
    let (c_in, c_out) = (2, 3);
    let feats = random(&[sites.len(), c_in], 9);
    let wv = random(&[c_out, c_in, 3, 3, 3], 10);
    let w1 = Tensor::<5>::from_data(TensorData::new(wv.clone(), [c_out, c_in, 3, 3, 3]), &device)
        .require_grad();
    let x1 = Tensor::<2>::from_data(TensorData::new(feats.clone(), [sites.len(), c_in]), &device)
        .require_grad();
    let y = sparse_conv(
        &x1,
        &Rulebook::submanifold(&sites, 3),
        &from_dense_weight(&w1),
        None,
    );
    let g1 = y.powf_scalar(2.0).sum().backward();
    let w2 =
        Tensor::<5>::from_data(TensorData::new(wv, [c_out, c_in, 3, 3, 3]), &device).require_grad();
    let x2 = dense_input(dims, c_in, &sites, &feats, &device).require_grad();
    let yd = conv3d(
        x2.clone(),
        w2.clone(),
        None,
        ConvOptions::new([1; 3], [1; 3], [1; 3], 1),
    );
    let g2 = yd.powf_scalar(2.0).sum().backward();
    let gw1: Vec<f32> = w1.grad(&g1).unwrap().into_data().try_into_vec().unwrap();
    let gw2: Vec<f32> = w2.grad(&g2).unwrap().into_data().try_into_vec().unwrap();
    assert!(max_diff(&gw1, &gw2) < 1e-3 * gw2.iter().map(|v| v.abs()).fold(0.0, f32::max));
    let gx1 = vec(x1.grad(&g1).unwrap());
    let gx2 = at_sites(x2.grad(&g2).unwrap(), &sites);
    assert!(max_diff(&gx1, &gx2) < 1e-3 * gx2.iter().map(|v| v.abs()).fold(0.0, f32::max));
}
