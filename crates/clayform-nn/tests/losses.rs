//! The tensor losses against `clayform-geom`'s metrics (values to 1e-5 relative) and their
//! gradients against central finite differences.

use burn::tensor::{Device, Tensor, TensorData};
use clayform_geom::Point;
use clayform_geom::metrics::{DcdParams, LossWeights, chamfer, dcd, emd};
use clayform_nn::losses::{
    chamfer_loss, correspondence_loss, dcd_loss, emd_loss, point_losses, to_points,
};
use rand::{Rng, SeedableRng};

/// Random points in the tabletop slab, rounded to f32 so both sides see the same values.
fn cloud(n: usize, seed: u64) -> Vec<Point> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let p = [
                rng.gen_range(-0.035..0.035),
                rng.gen_range(-0.035..0.035),
                rng.gen_range(0.0..0.025),
            ]
            .map(|v: f64| v as f32 as f64);
            Point::new(p[0], p[1], p[2])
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

fn scalar(t: Tensor<1>) -> f64 {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .unwrap()[0] as f64
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-12)
}

/// A loss of (prediction, target).
type LossFn = fn(&Tensor<2>, &Tensor<2>) -> Tensor<1>;

const PARAMS: DcdParams = DcdParams {
    alpha: 6378.0,
    lambda: 0.5,
};

#[test]
fn values_equal_the_geometry_core() {
    let device = Device::flex();
    for (n, m, seed) in [(300, 300, 1), (300, 250, 2), (40, 90, 3)] {
        let (a, b) = (cloud(n, seed), cloud(m, seed + 100));
        let (ta, tb) = (tensor(&a, &device), tensor(&b, &device));
        assert_eq!(to_points(&ta).unwrap(), a);
        let cd = scalar(chamfer_loss(&ta, &tb).unwrap());
        assert!(close(cd, chamfer(&a, &b).unwrap(), 1e-5), "{cd}");
        let d = scalar(dcd_loss(&ta, &tb, PARAMS).unwrap());
        assert!(close(d, dcd(&a, &b, PARAMS).unwrap(), 1e-5), "{d}");
        if n == m {
            let e = scalar(emd_loss(&ta, &tb).unwrap());
            assert!(close(e, emd(&a, &b).unwrap().value, 1e-5), "{e}");
            let all = point_losses(&ta, &tb, PARAMS).unwrap();
            let total = scalar(all.total(LossWeights::PAPER));
            let want = 0.5 * emd(&a, &b).unwrap().value
                + 0.4 * dcd(&a, &b, PARAMS).unwrap()
                + 0.1 * chamfer(&a, &b).unwrap();
            assert!(close(total, want, 1e-5));
        } else {
            assert!(emd_loss(&ta, &tb).is_err());
        }
    }
}

#[test]
fn gradients_match_finite_differences() {
    let device = Device::flex().autodiff();
    let (a, b) = (cloud(60, 7), cloud(60, 8));
    let losses: [(&str, LossFn); 3] = [
        ("emd", |p, t| emd_loss(p, t).unwrap()),
        ("cd", |p, t| chamfer_loss(p, t).unwrap()),
        ("dcd", |p, t| dcd_loss(p, t, PARAMS).unwrap()),
    ];
    for (name, f) in losses {
        let pa = tensor(&a, &device).require_grad();
        let tb = tensor(&b, &device);
        let grads = f(&pa, &tb).backward();
        let g: Vec<f32> = pa.grad(&grads).unwrap().into_data().try_into_vec().unwrap();
        // Central differences in f64 on the geometry core's metric (the same function).
        let metric = |p: &[Point]| match name {
            "emd" => emd(p, &b).unwrap().value,
            "cd" => chamfer(p, &b).unwrap(),
            _ => dcd(p, &b, PARAMS).unwrap(),
        };
        let h = 1e-6;
        let mut checked = 0;
        for i in [0usize, 7, 19, 33, 58] {
            for axis in 0..3 {
                let mut plus = a.clone();
                plus[i][axis] += h;
                let mut minus = a.clone();
                minus[i][axis] -= h;
                let fd = (metric(&plus) - metric(&minus)) / (2.0 * h);
                let ad = g[i * 3 + axis] as f64;
                assert!(
                    (fd - ad).abs() <= 2e-3 * fd.abs().max(1e-3) + 1e-4,
                    "{name}: point {i} axis {axis}: autodiff {ad} vs finite differences {fd}"
                );
                checked += 1;
            }
        }
        assert_eq!(checked, 15);
    }
}

#[test]
fn bad_shapes_are_errors() {
    let device = Device::flex();
    let a = Tensor::<2>::zeros([4, 2], &device);
    let b = tensor(&cloud(4, 1), &device);
    let e = chamfer_loss(&a, &b).unwrap_err().to_string();
    assert!(e.contains("[4, 2]"), "{e}");
}

#[test]
fn correspondence_is_the_mean_distance_of_rows_and_bounds_emd() {
    let device = Device::default();
    let a = cloud(40, 3);
    // Every row moved by (3, 4, 0) mm: each distance is 5 mm.
    let shifted: Vec<Point> = a
        .iter()
        .map(|p| Point::new(p.x + 0.003, p.y + 0.004, p.z))
        .collect();
    let l = correspondence_loss(&tensor(&a, &device), &tensor(&shifted, &device), 1).unwrap();
    assert!(close(scalar(l), 0.005, 1e-5));
    // Against an unrelated set in its own order: the identity is one assignment, so never
    // below EMD's optimal one.
    let b = cloud(40, 4);
    let c = scalar(correspondence_loss(&tensor(&a, &device), &tensor(&b, &device), 1).unwrap());
    let e = emd(&a, &b).unwrap().value;
    assert!(c >= e - 1e-6 && c > 1.2 * e, "correspondence {c}, EMD {e}");
    // Two sets at once: one value each.
    let both: Vec<Point> = a.iter().chain(&a).copied().collect();
    let targets: Vec<Point> = shifted.iter().chain(&b).copied().collect();
    let l = correspondence_loss(&tensor(&both, &device), &tensor(&targets, &device), 2).unwrap();
    let v: Vec<f32> = l.into_data().convert::<f32>().try_into_vec().unwrap();
    assert!(close(v[0] as f64, 0.005, 1e-5) && close(v[1] as f64, c, 1e-5));
    assert!(correspondence_loss(&tensor(&a, &device), &tensor(&b[..30], &device), 1).is_err());
    assert!(correspondence_loss(&tensor(&a, &device), &tensor(&b, &device), 3).is_err());
}
