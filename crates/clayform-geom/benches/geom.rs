//! Geometry-core benchmarks (issue #2): `cargo bench -p clayform-geom`. Numbers go into
//! docs/BENCHMARKS.md.

use std::hint::black_box;

use clayform_geom::metrics::{DcdParams, chamfer, dcd, emd, lap};
use clayform_geom::{Point, PointIndex, farthest_point_sampling};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Points of a 70 × 70 × 25 mm slab (the tabletop object), uniformly at random.
fn slab(n: usize, seed: u64) -> Vec<Point> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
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

fn metrics(c: &mut Criterion) {
    let a = slab(300, 1);
    let b = slab(300, 2);
    c.bench_function("emd 300x300 (LAPJV)", |bch| {
        bch.iter(|| emd(black_box(&a), black_box(&b)).unwrap())
    });
    let cost: Vec<f64> = a
        .iter()
        .flat_map(|p| b.iter().map(move |q| (p - q).norm()))
        .collect();
    c.bench_function("assignment only 300x300 (LAPJV)", |bch| {
        bch.iter(|| lap::linear_assignment(black_box(&cost), 300))
    });
    c.bench_function("assignment only 300x300 (lsap crate)", |bch| {
        bch.iter(|| lsap::solve(300, 300, black_box(&cost), false).unwrap())
    });
    c.bench_function("cd 300x300", |bch| {
        bch.iter(|| chamfer(black_box(&a), black_box(&b)).unwrap())
    });
    c.bench_function("dcd 300x300", |bch| {
        bch.iter(|| dcd(black_box(&a), black_box(&b), DcdParams::eval()).unwrap())
    });
}

fn sampling(c: &mut Criterion) {
    let pts = slab(30_000, 3);
    c.bench_function("fps 30000 -> 300", |bch| {
        bch.iter(|| farthest_point_sampling(black_box(&pts), 300, 0).unwrap())
    });
    let pts = slab(100_000, 4);
    let queries = slab(300, 5);
    c.bench_function("kd-tree build 100k + 300 nearest", |bch| {
        bch.iter(|| {
            let index = PointIndex::new(black_box(&pts));
            queries
                .iter()
                .map(|q| index.nearest(q).unwrap().index)
                .sum::<usize>()
        })
    });
    let index = PointIndex::new(&pts);
    c.bench_function("kd-tree 300 radius queries (2 mm) on 100k", |bch| {
        bch.iter(|| {
            queries
                .iter()
                .map(|q| index.within(q, 0.002).len())
                .sum::<usize>()
        })
    });
}

criterion_group!(benches, metrics, sampling);
criterion_main!(benches);
