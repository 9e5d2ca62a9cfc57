//! Simulator benchmarks (issue #3): `cargo bench -p clayform-sim`. Numbers go into
//! docs/BENCHMARKS.md; `clayform bench sim` measures the whole grip.

use std::hint::black_box;
use std::path::Path;

use clayform_sim::math::{Mat3, Real};
use clayform_sim::p2g::constitutive;
use clayform_sim::params::Params;
use clayform_sim::svd::{svd3, svd3_lanes, svd3_lanes_warm};
use clayform_sim::{Scene, Simulator};
use criterion::{Criterion, criterion_group, criterion_main};

fn robocraft() -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/robocraft.toml");
    Scene::from_file(&path).unwrap()
}

fn kernels(c: &mut Criterion) {
    let mats: Vec<Mat3> = (0..1024)
        .map(|i| {
            let t = i as Real * 0.01;
            Mat3::new(
                1.0 + 0.1 * t.sin(),
                0.05 * t.cos(),
                0.02,
                -0.03,
                0.95 + 0.05 * (2.0 * t).sin(),
                0.01 * t,
                0.0,
                0.04 * t.cos(),
                1.02,
            )
        })
        .collect();
    c.bench_function("svd3 x1024", |b| {
        b.iter(|| {
            for m in &mats {
                black_box(svd3(black_box(m)));
            }
        })
    });
    c.bench_function("svd3_lanes x1024 (4 per call)", |b| {
        b.iter(|| {
            for m in mats.chunks_exact(4) {
                let m: &[Mat3; 4] = m.try_into().unwrap();
                black_box(svd3_lanes(black_box(m)));
            }
        })
    });
    // The previous substep's V as the start, for slightly changed matrices: the solver's case.
    let v0: Vec<Mat3> = mats
        .chunks_exact(4)
        .flat_map(|m| svd3_lanes(m.try_into().unwrap()).map(|d| d.v))
        .collect();
    let moved: Vec<Mat3> = mats
        .iter()
        .map(|m| m * 1.001 + Mat3::from_element(1e-4))
        .collect();
    c.bench_function("svd3_lanes_warm x1024 (previous V as start)", |b| {
        b.iter(|| {
            for (m, v) in moved.chunks_exact(4).zip(v0.chunks_exact(4)) {
                black_box(svd3_lanes_warm(
                    black_box(m.try_into().unwrap()),
                    v.try_into().unwrap(),
                ));
            }
        })
    });
    let p = Params::new(&robocraft());
    let cs: Vec<Mat3> = mats.iter().map(|m| (m - Mat3::identity()) * 10.0).collect();
    c.bench_function("constitutive update x1024", |b| {
        b.iter(|| {
            for (m, cm) in mats.iter().zip(&cs) {
                let mut f = *m;
                black_box(constitutive(&p, cm, &mut f));
            }
        })
    });
}

fn substeps(c: &mut Criterion) {
    let scene = robocraft();
    let grip = scene.standard_grip();
    let mut sim = Simulator::new(scene);
    // Into the grip, so the fingers are in contact.
    let mut frames = 0;
    let _ = sim
        .execute_grip(&grip, 0, &mut |_| {
            frames += 1;
            if frames >= 15 {
                std::ops::ControlFlow::Break(())
            } else {
                std::ops::ControlFlow::Continue(())
            }
        })
        .unwrap();
    let mut group = c.benchmark_group("robocraft 20k particles");
    group.sample_size(20);
    group.bench_function("one frame (19 substeps, fingers resting)", |b| {
        b.iter(|| {
            let _ = sim.rest(1, &mut |_| std::ops::ControlFlow::Continue(()));
        })
    });
    group.finish();
}

criterion_group!(benches, kernels, substeps);
criterion_main!(benches);
