//! Where a planning evaluation's time goes (issue #8: graph build, rollout, backward, line
//! search): one loss evaluation of a grip as `clayform shape` makes it — the finger trajectory,
//! the eight-step rollout of the `cpu` preset's `ours` model with frozen weights, the
//! 0.5·EMD + 0.4·DCD + 0.1·CD loss to a goal — with and without its gradient, and its parts,
//! the occupancy term's among them; and the imprint search's score and search, which need no
//! model.
//!
//! `cargo bench --profile release -p clayform-plan`

use burn::tensor::{Device, Tensor, TensorData};
use clayform_dynamics::model::points_tensor;
use clayform_dynamics::{Dynamics, DynamicsConfig, Variant, Voxels};
use clayform_geom::metrics::{DcdParams, LossWeights};
use clayform_geom::{GridSpec, Point};
use clayform_nn::losses::point_losses;
use clayform_plan::imprint::{FingerShape, Imprint, ImprintParams};
use clayform_plan::mpc::{Bounds, Problem, Timing};
use clayform_plan::occupancy::{Carried, GoalVoxels, SUBDIVISION};
use clayform_plan::trajectory::{FingerModel, finger_steps};
use criterion::{Criterion, criterion_group, criterion_main};

/// 300 points on a 3 mm lattice in a 70 × 70 × 24 mm slab on the plane.
fn slab() -> Vec<Point> {
    let mut out = Vec::new();
    for i in 0..10 {
        for j in 0..10 {
            for k in 0..3 {
                out.push(Point::new(
                    -0.0315 + 0.007 * i as f64,
                    -0.0315 + 0.007 * j as f64,
                    0.004 + 0.008 * k as f64,
                ));
            }
        }
    }
    out
}

/// The slab's occupancy, coloured, on the plane layer.
fn voxels(spec: &GridSpec) -> Voxels {
    let [nx, ny, nz] = spec.dims;
    let mut classes = vec![0u8; nx * ny * nz];
    let mut rgb = vec![0u8; nx * ny * nz * 3];
    for x in 0..nx {
        for y in 0..ny {
            for z in 0..nz {
                let i = (x * ny + y) * nz + z;
                if z == 4 {
                    classes[i] = 3;
                } else if (33..67).contains(&x) && (33..67).contains(&y) && (5..17).contains(&z) {
                    classes[i] = 1;
                    rgb[3 * i..3 * i + 3].copy_from_slice(&[40, 90, 210]);
                }
            }
        }
    }
    Voxels::from_grid(spec, &classes, Some(&rgb))
}

fn bench(c: &mut Criterion) {
    // As the program runs (src/main.rs).
    clayform_nn::alloc::keep_freed_memory();
    let mut g = c.benchmark_group("plan");
    g.sample_size(20);
    let device = Device::flex().autodiff();
    let spec = GridSpec::occupancy();
    let mut model = Dynamics::new(DynamicsConfig::new(Variant::Ours, 64), &device);
    model.net = burn::module::Module::no_grad(model.net);
    let state = slab();
    let goal: Vec<Point> = state
        .iter()
        .map(|p| Point::new(1.2 * p.x, 0.8 * p.y, p.z))
        .collect();
    let features = model
        .voxel_features(&voxels(&spec), &state, &spec, &device)
        .unwrap()
        .map(|f| f.detach());
    let fm = FingerModel::new(0.0075, 0.15, 30, 10, &model.config);
    let start_width = |_: &[f64; 5], _: &[Point]| 0.13;
    let dcd = DcdParams {
        alpha: 255.0,
        lambda: 0.1,
    };
    let problem = Problem {
        model: &model,
        state: &state,
        features: features.clone(),
        goal: &goal,
        fingers: fm,
        start_width: &start_width,
        bounds: Bounds {
            lo: [-0.03, -0.03, 0.078, 0.0, 0.017],
            hi: [0.03, 0.03, 0.09, 0.0, 0.08],
        },
        dcd,
        weights: LossWeights::PAPER,
        device: &device,
        occupancy: None,
    };
    let grip = [0.004, -0.002, 0.08, 0.6, 0.03];
    g.bench_function("evaluation: loss + gradient (what L-BFGS calls)", |b| {
        b.iter(|| {
            problem
                .loss(&[grip], true, &mut Timing::default())
                .unwrap()
                .0
        })
    });
    g.bench_function(
        "evaluation: loss only (CEM samples, line-search probes)",
        |b| {
            b.iter(|| {
                problem
                    .loss(&[grip], false, &mut Timing::default())
                    .unwrap()
                    .0
            })
        },
    );
    let grip_tensor = || {
        Tensor::<1>::from_data(
            TensorData::new(grip.iter().map(|&v| v as f32).collect::<Vec<_>>(), [5]),
            &device,
        )
        .require_grad()
    };
    g.bench_function(
        "part: finger trajectory (differentiable, 9 poses), forward + backward",
        |b| {
            b.iter(|| {
                let grip = grip_tensor();
                let steps = finger_steps(&grip, 0.13, &fm, &device).unwrap();
                let total = steps
                    .into_iter()
                    .map(|s| s.sum())
                    .reduce(|a, b| a + b)
                    .unwrap();
                grip.grad(&total.backward()).map(|g| g.into_data())
            })
        },
    );
    let now = points_tensor(&state, &device);
    // Each part is timed with its own backward pass: an autodiff forward left without one keeps
    // its graph alive and slows every later operation.
    g.bench_function(
        "part: finger trajectory + rollout of 8 steps, forward + backward to the grip",
        |b| {
            b.iter(|| {
                let grip = grip_tensor();
                let steps = finger_steps(&grip, 0.13, &fm, &device).unwrap();
                let out = model
                    .rollout(model.at_rest(&now), &steps, features.as_ref())
                    .unwrap();
                let grads = out.last().unwrap().clone().sum().backward();
                grip.grad(&grads).map(|g| g.into_data())
            })
        },
    );
    g.bench_function(
        "part: loss to the goal (300 × 300), forward + backward",
        |b| {
            b.iter(|| {
                let p = points_tensor(&goal, &device).require_grad();
                let target = points_tensor(&state, &device);
                let l = point_losses(&p, &target, dcd)
                    .unwrap()
                    .total(LossWeights::PAPER);
                p.grad(&l.backward()).map(|g| g.into_data())
            })
        },
    );
    // The occupancy term on the slab's 34 × 34 × 12 voxels (13 872, about as many as the
    // tabletop slab's observation has) against a goal narrower along y, the nodes moved 1 mm.
    let spec_occ = GridSpec::occupancy();
    let observed: Vec<Point> = (0..spec_occ.len())
        .map(|i| spec_occ.unlinear(i))
        .filter(|&[x, y, z]| (33..67).contains(&x) && (33..67).contains(&y) && (5..17).contains(&z))
        .map(|c| spec_occ.centre(c))
        .collect();
    let goal_occ: Vec<u8> = (0..spec_occ.len())
        .map(|i| {
            let [x, y, z] = spec_occ.unlinear(i);
            u8::from((33..67).contains(&x) && (38..62).contains(&y) && (5..22).contains(&z))
        })
        .collect();
    let goal_voxels = GoalVoxels::new(spec_occ, &goal_occ).unwrap();
    let carried = Carried::new(&observed, spec_occ.voxel, SUBDIVISION, &state).unwrap();
    let moved: Vec<Point> = state
        .iter()
        .map(|p| p + nalgebra::Vector3::new(0.0, -0.001 * p.y.signum(), 0.001))
        .collect();
    g.bench_function(
        "part: occupancy term, 13 872 carried voxels, value + gradient in the nodes",
        |b| b.iter(|| carried.loss(&state, &moved, &goal_voxels).unwrap().0),
    );
    g.bench_function(
        "part: occupancy term, the voxels put back on the grid (a plan's score)",
        |b| b.iter(|| carried.score(&state, &moved, &goal_voxels).unwrap()),
    );
    g.bench_function(
        "part: occupancy term, carrying the voxels (the nodes' weights, once a plan)",
        |b| b.iter(|| Carried::new(&observed, spec_occ.voxel, SUBDIVISION, &state).unwrap()),
    );
    // The imprint search on the same voxels and goal: a grip's score, and a search as the
    // planner runs it (308 seeds scored, the best 8 climbed).
    let fingers = FingerShape {
        radius: 0.0075,
        half_axis: 0.0675,
    };
    let imprint = Imprint::new(&observed, &goal_voxels, fingers, ImprintParams::default());
    g.bench_function("imprint: a grip's score, 13 872 voxels", |b| {
        b.iter(|| imprint.score(&grip))
    });
    let seeds: Vec<[f64; 5]> = (0..308)
        .map(|i| {
            let t = i as f64 / 308.0;
            [
                0.02 * (7.0 * t).sin(),
                0.02 * (11.0 * t).cos(),
                0.078 + 0.01 * t,
                std::f64::consts::PI * t,
                0.02 + 0.05 * ((13.0 * t).sin() * 0.5 + 0.5),
            ]
        })
        .collect();
    g.bench_function("imprint: a search, 308 seeds, 8 climbed", |b| {
        b.iter(|| imprint.search(&seeds, &problem.bounds, 8, 3, 0.01))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
