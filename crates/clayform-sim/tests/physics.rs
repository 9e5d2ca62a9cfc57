//! Physical behaviour of the simulator against conservation laws and the behaviour of an
//! elasto-plastic solid (issue #3's acceptance).

mod common;

use std::ops::ControlFlow;

use clayform_geom::Point;
use clayform_sim::math::{Real, Vec3};
use clayform_sim::{Grip, Simulator};
use common::{coarse, go_on, robocraft, width_x};

#[test]
fn mass_is_conserved_and_scattered_exactly() {
    let scene = coarse();
    let grip = scene.standard_grip();
    let mut sim = Simulator::new(scene);
    let m0 = sim.total_mass();
    let grid_m0 = sim.solver_mut().scattered_mass();
    assert!(
        (grid_m0 - m0).abs() <= 1e-5 * m0,
        "P2G mass {grid_m0} vs {m0}"
    );
    let _ = sim.execute_grip(&grip, 0, &mut go_on).unwrap();
    assert_eq!(sim.total_mass(), m0);
    let grid_m1 = sim.solver_mut().scattered_mass();
    assert!(
        (grid_m1 - m0).abs() <= 1e-5 * m0,
        "P2G mass {grid_m1} vs {m0}"
    );
}

#[test]
fn block_at_rest_moves_less_than_a_cell_in_200_frames() {
    let scene = robocraft();
    let dx = scene.grid.dx;
    let mut sim = Simulator::new(scene);
    let before = sim.particles();
    let _ = sim.rest(200, &mut go_on);
    let after = sim.particles();
    let worst = before
        .iter()
        .zip(&after)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(worst < dx, "a particle moved {worst} m (dx = {dx})");
    assert_eq!(sim.counters().clamped, 0);
}

#[test]
fn momentum_changes_only_by_gravity_without_walls() {
    let mut scene = coarse();
    scene.world.walls = false;
    scene.world.floor = false;
    scene.object.elevation = 0.3;
    let g = scene.world.gravity[2] * scene.world.gravity_scale;
    let frames = 10;
    let t = frames as f64 * scene.time.substeps_per_frame as f64 * scene.time.dt;
    let mut sim = Simulator::new(scene);
    // A spinning, drifting block: internal stresses act, the total momentum must not change.
    let centre = {
        let x = &sim.solver_mut().particles.x;
        x.iter().fold(Vec3::zeros(), |a, b| a + b) / x.len() as Real
    };
    for (x, v) in {
        let p = &mut sim.solver_mut().particles;
        p.x.iter().zip(p.v.iter_mut()).collect::<Vec<_>>()
    } {
        let r = x - centre;
        *v = Vec3::new(0.3, -0.2, 0.1)
            + Vec3::new(0.0, 0.0, 2.0).cross(&r)
            + Vec3::new(1.5 * r.x, 0.0, 0.0);
    }
    let p0 = sim.solver_mut().momentum();
    let mass = sim.total_mass();
    let _ = sim.rest(frames, &mut go_on);
    let p1 = sim.solver_mut().momentum();
    let expected = [p0[0], p0[1], p0[2] + mass * g * t];
    let scale = expected.iter().map(|c| c * c).sum::<f64>().sqrt();
    for a in 0..3 {
        assert!(
            (p1[a] - expected[a]).abs() <= 1e-4 * scale,
            "axis {a}: {} vs {} (scale {scale})",
            p1[a],
            expected[a]
        );
    }
    assert_eq!(sim.counters().clamped, 0);
}

#[test]
fn a_grip_deforms_permanently() {
    let scene = robocraft();
    let grip = scene.standard_grip();
    let mut sim = Simulator::new(scene);
    let w0 = width_x(&sim.particles(), 0.03, 0.2);
    let _ = sim.execute_grip(&grip, 0, &mut go_on).unwrap();
    let w1 = width_x(&sim.particles(), 0.03, 0.2);
    let _ = sim.rest(100, &mut go_on);
    let w2 = width_x(&sim.particles(), 0.03, 0.2);
    eprintln!("grip: width {w0:.4} -> {w1:.4} after the grip -> {w2:.4} after 100 rest frames");
    // The fingers closed the gap between them to 60 % of the width.
    assert!(
        w1 < 0.9 * w0,
        "width {w0} -> {w1}: the grip did not deform the object"
    );
    assert!(
        (w2 - w1).abs() <= 0.1 * w1,
        "width after grip {w1}, after 100 rest frames {w2}"
    );
}

#[test]
fn a_squeeze_below_yield_recovers() {
    let scene = robocraft();
    let f = &scene.fingers;
    // Fingers just touching (inner surfaces at the faces) plus a squeeze of 2 % of the width.
    let half = 0.125;
    let squeeze = 0.02 * 2.0 * half;
    let grip = Grip {
        l: 2.0 * (half + f.radius) - squeeze,
        ..scene.standard_grip()
    };
    let closing = scene.grip.closing_frames;
    let mut sim = Simulator::new(scene);
    let w0 = width_x(&sim.particles(), 0.03, 0.2);
    let mut squeezed = f64::NAN;
    let _ = sim
        .execute_grip(&grip, 0, &mut |s: &Simulator| {
            if s.frame() == closing {
                squeezed = width_x(&s.particles(), 0.03, 0.2);
            }
            ControlFlow::Continue(())
        })
        .unwrap();
    let _ = sim.rest(60, &mut go_on);
    let w2 = width_x(&sim.particles(), 0.03, 0.2);
    let deformation = w0 - squeezed;
    eprintln!("squeeze: width {w0:.5} -> {squeezed:.5} squeezed -> {w2:.5} released");
    assert!(
        deformation > 0.3 * squeeze,
        "the squeeze did not deform: {w0} -> {squeezed}"
    );
    let recovered = (w2 - squeezed) / deformation;
    assert!(
        recovered >= 0.8,
        "recovered {recovered:.2} of {deformation:.4} m ({w0} -> {squeezed} -> {w2})"
    );
}

#[test]
fn fingers_leave_no_particle_deep_inside() {
    let scene = robocraft();
    let dx = scene.grid.dx;
    let grip = Grip {
        rz: 0.6,
        ..scene.standard_grip()
    };
    let mut sim = Simulator::new(scene);
    let mut worst = f64::INFINITY;
    let _ = sim
        .execute_grip(&grip, 0, &mut |s: &Simulator| {
            if let Some(caps) = s.finger_capsules() {
                for p in s.particles() {
                    for c in &caps {
                        let q = Vec3::new(p.x as Real, p.y as Real, p.z as Real);
                        worst = worst.min(c.sdf_normal(&q).0 as f64);
                    }
                }
            }
            ControlFlow::Continue(())
        })
        .unwrap();
    assert!(
        worst > -0.5 * dx,
        "a particle ended a substep {:.3} cells inside a finger",
        -worst / dx
    );
    // Rotated by 0.6 rad, the block's corners reach past robocraft's open width: the fingers
    // started wider.
    let first = &sim.finger_log()[0];
    assert!(first.width > 0.4 - 0.1, "{first:?}");
}

#[test]
fn no_nan_and_nothing_leaves_the_domain_over_100_random_grip_sequences() {
    use rand::{Rng, SeedableRng};
    // 24³ keeps 100 sequences affordable; the fingers are still ≥ 1 cell in radius.
    let scene = common::at_resolution(24);
    let (lo, hi) = scene.interior();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(100);
    let f = scene.fingers.clone();
    for seq in 0..100 {
        let mut sim = Simulator::new(scene.clone());
        let grips = rng.gen_range(1..=2);
        for k in 0..grips {
            // Random grips near the object; those the simulator refuses up front (fingers that
            // would have to open past the domain) are redrawn.
            loop {
                let g = Grip {
                    x: rng.gen_range(-0.1..0.1),
                    y: rng.gen_range(-0.1..0.1),
                    z: scene.floor_z() + 0.5 * f.length + rng.gen_range(0.0..0.15),
                    rz: rng.gen_range(0.0..std::f64::consts::PI),
                    l: rng.gen_range(2.0 * f.radius + 0.01..f.open_width),
                };
                if g.check(&scene, k).is_err() {
                    continue;
                }
                match sim.execute_grip(&g, k, &mut go_on) {
                    Ok(_) => break,
                    Err(clayform_sim::SimError::Grip { .. }) => continue,
                    Err(e) => panic!("{e}"),
                }
            }
        }
        let pts = sim.particles();
        assert!(
            pts.iter().all(|p| p.coords.iter().all(|c| c.is_finite())),
            "NaN in sequence {seq}"
        );
        assert_eq!(
            sim.counters().clamped,
            0,
            "sequence {seq}: particles reached the domain edge"
        );
        assert!(
            pts.iter().all(|p: &Point| (0..3).all(
                |a| p[a] >= lo[a] - 3.0 * scene.grid.dx && p[a] <= hi[a] + 3.0 * scene.grid.dx
            ))
        );
    }
}

#[test]
fn bitwise_identical_with_one_and_two_threads() {
    let scene = coarse();
    let grip = Grip {
        rz: 0.3,
        ..scene.standard_grip()
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut sim = Simulator::new(scene.clone());
            let _ = sim.execute_grip(&grip, 0, &mut go_on).unwrap();
            sim.solver_mut()
                .particles
                .x
                .iter()
                .flat_map(|x| [x.x.to_bits(), x.y.to_bits(), x.z.to_bits()])
                .collect::<Vec<_>>()
        })
    };
    let (one, two) = (run(1), run(2));
    assert!(one == two, "results differ between 1 and 2 threads");
}

#[test]
fn the_default_tabletop_grip_deforms_the_slab_cleanly() {
    let scene = common::tabletop();
    let grip = scene.standard_grip();
    let dx = scene.grid.dx;
    let mut sim = Simulator::new(scene);
    let w0 = width_x(&sim.particles(), 0.004, 0.025);
    let _ = sim.execute_grip(&grip, 0, &mut go_on).unwrap();
    let after = sim.particles();
    let w1 = width_x(&after, 0.004, 0.025);
    eprintln!("tabletop grip: width {w0:.4} -> {w1:.4}");
    assert!(w1 < 0.9 * w0, "width {w0} -> {w1}");
    assert!(after.iter().all(|p| p.coords.iter().all(|c| c.is_finite())));
    assert_eq!(sim.counters().clamped, 0);
    // Nothing sinks through the plane by more than the floor band allows.
    let lowest = after.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    assert!(lowest > -dx, "lowest particle at z = {lowest}");
}
