//! Rendering throughput: the tabletop scene's six cameras at 640 × 480 on a 30 000-particle
//! slab with the fingers down (the goal: ≤ 100 ms for all six views), the surface alone,
//! and the occupancy oracle.

use std::path::Path;

use clayform_geom::{GridSpec, Point};
use clayform_render::{Finger, RenderSetup, Renderer, SceneState, Surface, occupancy_oracle};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};

const TABLETOP: &str = include_str!("../../../configs/tabletop.toml");

/// A 70 × 70 × 25 mm slab of `n` jittered lattice particles.
fn slab(n: usize) -> (Vec<Point>, f64) {
    let vol = 0.07 * 0.07 * 0.025;
    let s = (vol / n as f64).cbrt();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let dims = [0.07, 0.07, 0.025].map(|e: f64| (e / s).round() as usize);
    let mut pts = Vec::new();
    for i in 0..dims[0] {
        for j in 0..dims[1] {
            for k in 0..dims[2] {
                let j3: [f64; 3] = std::array::from_fn(|_| rng.gen_range(0.0..1.0));
                pts.push(Point::new(
                    -0.035 + (i as f64 + j3[0]) * s,
                    -0.035 + (j as f64 + j3[1]) * s,
                    (k as f64 + j3[2]) * s,
                ));
            }
        }
    }
    (pts, vol / n as f64)
}

fn bench(c: &mut Criterion) {
    let setup = RenderSetup::from_toml(TABLETOP, Path::new("configs/tabletop.toml")).unwrap();
    let renderer = Renderer::new(
        setup.render.clone(),
        setup.cameras_at(Some([640, 480])).unwrap(),
    );
    let (pts, vol) = slab(30_000);
    eprintln!("{} particles", pts.len());
    let fingers = [
        Finger::vertical([0.03, 0.0, 0.085], 0.0075, 0.15),
        Finger::vertical([-0.03, 0.0, 0.085], 0.0075, 0.15),
    ];
    let cell = setup.render.surface_cell;
    let seeds = [1u64, 2, 3, 4, 5, 6];
    let mut g = c.benchmark_group("render");
    g.sample_size(20);
    g.bench_function("surface_30k", |b| {
        b.iter(|| Surface::from_particles(&pts, vol, cell))
    });
    let surface = Surface::from_particles(&pts, vol, cell);
    eprintln!("{} triangles", surface.mesh.triangles.len());
    let state = SceneState {
        surface: &surface,
        color: [40, 90, 210],
        fingers: &fingers,
    };
    g.bench_function("six_views_640x480_noise", |b| {
        b.iter(|| renderer.render(&state, Some(&seeds)))
    });
    g.bench_function("surface_and_six_views_640x480", |b| {
        b.iter(|| {
            let surface = Surface::from_particles(&pts, vol, cell);
            let state = SceneState {
                surface: &surface,
                color: [40, 90, 210],
                fingers: &fingers,
            };
            renderer.render(&state, Some(&seeds))
        })
    });
    let small = Renderer::new(
        setup.render.clone(),
        setup.cameras_at(Some([160, 120])).unwrap(),
    );
    g.bench_function("six_views_160x120_noise", |b| {
        b.iter(|| small.render(&state, Some(&seeds)))
    });
    let spec = GridSpec::occupancy();
    g.bench_function("oracle_100x100x40", |b| {
        b.iter(|| occupancy_oracle(&spec, &surface, &fingers, [0.4, 0.4]))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
