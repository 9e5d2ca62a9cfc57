//! The occupancy ground truth of one frame: six 320×240 RGB-D views of the tabletop slab with
//! both fingers pressed in (the goal: ≤ 1 s on 2 cores), and the Poisson solve alone.

use std::path::Path;

use clayform_geom::{Capsule, GridSpec, Point};
use clayform_occgt::{OccGtConfig, View, occupancy_gt};
use clayform_render::{RenderSetup, Renderer, SceneState, Surface};
use criterion::{Criterion, criterion_group, criterion_main};

const TABLETOP: &str = include_str!("../../../configs/tabletop.toml");

fn bench(c: &mut Criterion) {
    let fingers = [
        Capsule::vertical([0.026, 0.0, 0.083], 0.0075, 0.15),
        Capsule::vertical([-0.026, 0.0, 0.083], 0.0075, 0.15),
    ];
    let s = 0.0015;
    let mut pts = Vec::new();
    for i in 0..46 {
        for j in 0..46 {
            for k in 0..17 {
                let p = Point::new(
                    -0.035 + (i as f64 + 0.5) * s,
                    -0.035 + (j as f64 + 0.5) * s,
                    (k as f64 + 0.5) * s,
                );
                if !fingers
                    .iter()
                    .any(|f| f.axis_distance(&p) < f.radius + 0.0005)
                {
                    pts.push(p);
                }
            }
        }
    }
    let setup = RenderSetup::from_toml(TABLETOP, Path::new("configs/tabletop.toml")).unwrap();
    let cfg = OccGtConfig::from_toml(TABLETOP, Path::new("configs/tabletop.toml")).unwrap();
    let spec = GridSpec::occupancy();
    let mut g = c.benchmark_group("occgt");
    g.sample_size(10);
    for res in [[320u32, 240], [160, 120]] {
        let renderer = Renderer::new(setup.render.clone(), setup.cameras_at(Some(res)).unwrap());
        let surface = Surface::from_particles(&pts, s * s * s, 0.001);
        let state = SceneState {
            surface: &surface,
            color: [40, 90, 210],
            fingers: &fingers,
        };
        let rendered = renderer.render(&state, Some(&[1, 2, 3, 4, 5, 6]));
        let views: Vec<View<'_>> = (0..6)
            .map(|i| View {
                camera: &renderer.cameras()[i].camera,
                rgb: &rendered[i].rgb,
                depth: &rendered[i].depth,
            })
            .collect();
        g.bench_function(format!("frame_six_views_{}x{}", res[0], res[1]), |b| {
            b.iter(|| occupancy_gt(&views, &fingers, &cfg, &spec, None).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
