//! Goals hold the object's volume in the shape asked for; the shape-based initialization
//! squeezes where the material lies outside the goal.

use clayform_geom::Point;
use clayform_plan::goal::{Placement, Silhouette, extruded, stamp};
use clayform_plan::init::{InitParams, around_centre, shape_based, shape_based_candidates};

const PLACE: Placement = Placement {
    size: 0.07,
    centre: [0.0, 0.0],
    max_height: 0.06,
};

/// The tabletop slab's volume (70 × 70 × 25 mm).
const VOLUME: f64 = 0.07 * 0.07 * 0.025;

#[test]
fn letters_and_words() {
    for c in ('A'..='Z').chain('0'..='9') {
        let s = Silhouette::letter(c).unwrap();
        assert!(s.filled() >= 10, "{c}");
    }
    // Lower case reads as capitals; anything else is refused by name.
    assert_eq!(
        Silhouette::letter('x').unwrap(),
        Silhouette::letter('X').unwrap()
    );
    let e = Silhouette::letter('?').unwrap_err().to_string();
    assert!(
        e.contains("unknown letter `?`") && e.contains("A–Z, 0–9"),
        "{e}"
    );
    // X: the two diagonals, 13 cells, symmetric left-right and top-bottom.
    let x = Silhouette::letter('X').unwrap();
    assert_eq!(x.filled(), 13);
    for r in 0..7 {
        for c in 0..5 {
            assert_eq!(x.at(c, r), x.at(4 - c, r));
            assert_eq!(x.at(c, r), x.at(c, 6 - r));
        }
    }
    let word = Silhouette::text("TK").unwrap();
    assert_eq!((word.width, word.height), (11, 7));
    assert_eq!(
        word.filled(),
        Silhouette::letter('T').unwrap().filled() + Silhouette::letter('K').unwrap().filled()
    );
    assert!(Silhouette::text("  ").is_err());
}

#[test]
fn an_extruded_letter_holds_the_volume() {
    // A 5 × 7 glyph's strokes are a seventh of its size: 140 mm letters hold the slab at a
    // slab-like height.
    let t = Silhouette::letter('T').unwrap();
    let place = Placement {
        size: 0.14,
        ..PLACE
    };
    let g = extruded(&t, place, VOLUME, 300).unwrap();
    assert_eq!(g.points.len(), 300);
    // Height × area = volume: 11 cells of (140/7 mm)².
    let area = 11.0 * 0.02 * 0.02;
    assert!((g.height - VOLUME / area).abs() < 1e-12);
    assert!(g.height > 0.025 && g.height < 0.03);
    // Every point inside the extruded glyph, none below the plane.
    let cell = 0.02;
    for p in &g.points {
        assert!(p.z > 0.0 && p.z < g.height);
        let c = ((p.x + 0.05) / cell).floor() as usize;
        let r = ((0.07 - p.y) / cell).floor() as usize;
        assert!(t.at(c, r), "{p:?} outside the T");
    }
    // The T's bar is at the top: the points' mean y is above the centre.
    let mean_y = g.points.iter().map(|p| p.y).sum::<f64>() / 300.0;
    assert!(mean_y > 0.01, "{mean_y}");
    // A goal the object cannot fill, and one it would drown.
    let tiny = Placement {
        size: 0.02,
        ..PLACE
    };
    let e = extruded(&t, tiny, VOLUME, 300).unwrap_err().to_string();
    assert!(
        e.contains("too small for the object") && e.contains("make it larger"),
        "{e}"
    );
    let huge = Placement { size: 1.0, ..PLACE };
    assert!(
        extruded(&t, huge, VOLUME, 300)
            .unwrap_err()
            .to_string()
            .contains("far larger than the object")
    );
}

#[test]
fn a_stamp_has_its_height_ratio() {
    let g = stamp(PLACE, 0.5, VOLUME, 300).unwrap();
    // h1 / h2 = 0.5 and the volume: h2 = V / (0.5·A + A/4).
    let a = 0.07 * 0.07;
    let h2 = VOLUME / (0.5 * a + a / 4.0);
    assert!((g.height - 1.5 * h2).abs() < 1e-12);
    // Points above the lower layer lie over the centred half-size square only.
    let h1 = 0.5 * h2;
    let upper: Vec<&Point> = g.points.iter().filter(|p| p.z > h1).collect();
    assert!(!upper.is_empty());
    assert!(
        upper
            .iter()
            .all(|p| p.x.abs() < 0.0175 && p.y.abs() < 0.0175)
    );
    assert!(stamp(PLACE, 0.0, VOLUME, 300).is_err());
}

fn block(x: f64, y: f64, centre: [f64; 2]) -> Vec<Point> {
    let mut out = Vec::new();
    let n = 12;
    for i in 0..n {
        for j in 0..n {
            for k in 0..4 {
                out.push(Point::new(
                    centre[0] + x * ((i as f64 + 0.5) / n as f64 - 0.5),
                    centre[1] + y * ((j as f64 + 0.5) / n as f64 - 0.5),
                    0.02 * (k as f64 + 0.5) / 4.0,
                ));
            }
        }
    }
    out
}

#[test]
fn initialization_squeezes_what_lies_outside_the_goal() {
    let p = InitParams {
        m: 3,
        near: 0.003,
        min_width: 0.017,
    };
    // A 60 × 60 mm block, off the goal's centre by (5, −3) mm; the goal is 40 mm wide in x:
    // squeeze along x (rz = 0), at the block's own centre.
    let state = block(0.06, 0.06, [0.005, -0.003]);
    let goal = block(0.04, 0.06, [0.0, 0.0]);
    let g = shape_based(&state, &goal, p)
        .unwrap()
        .expect("material outside the goal");
    let rz = g.rz.min(std::f64::consts::PI - g.rz);
    assert!(rz < 1e-6, "rz {}", g.rz);
    assert!(
        (g.centre.x - 0.005).abs() < 1e-3 && (g.centre.y + 0.003).abs() < 1e-3,
        "{g:?}"
    );
    // The fingers close to the goal's slab centres: ±15 mm.
    assert!((g.l - 0.03).abs() < 2e-3, "{g:?}");
    // Narrower in y: squeeze along y.
    let goal = block(0.06, 0.04, [0.0, 0.0]);
    let g = shape_based(&state, &goal, p).unwrap().unwrap();
    assert!(
        (g.rz - std::f64::consts::FRAC_PI_2).abs() < 1e-6,
        "rz {}",
        g.rz
    );
    // Already the goal: no grip.
    assert!(shape_based(&state, &state, p).unwrap().is_none());
    let bad = InitParams { m: 8, ..p };
    assert!(shape_based(&state, &goal, bad).is_err());
}

/// Held by the tests that differentiate: they share one device and burn's autodiff graph, and
/// concurrent backward passes were seen to interfere (clayform-dynamics' model tests).
static AUTODIFF: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn finger_steps_follow_the_simulator_and_differentiate() {
    let _serial = AUTODIFF.lock().unwrap_or_else(|p| p.into_inner());
    use burn::tensor::{Device, Tensor, TensorData};
    use clayform_plan::trajectory::{FingerModel, finger_steps};
    let m = FingerModel {
        radius: 0.0075,
        length: 0.15,
        closing_frames: 30,
        opening_frames: 10,
        stride: 10,
        nodes: 11,
        reach: 0.05,
    };
    let grip = [0.01, -0.005, 0.085, 0.7, 0.03];
    let device = Device::flex().autodiff();
    let t = Tensor::<1>::from_data(
        TensorData::new(grip.map(|v| v as f32).to_vec(), [5]),
        &device,
    )
    .require_grad();
    let steps = finger_steps(&t, 0.1, &m, &device).unwrap();
    assert_eq!(steps.len(), 5);
    // The simulator's finger centres and capsules at the same widths, through the dynamics'
    // own finger-node placement.
    let sim = clayform_sim::Grip {
        x: grip[0],
        y: grip[1],
        z: grip[2],
        rz: grip[3],
        l: grip[4],
    };
    for (k, w) in [0.1, 0.1 - 0.07 / 3.0, 0.1 - 0.14 / 3.0, 0.03, 0.1]
        .into_iter()
        .enumerate()
    {
        let (l, r) = sim.finger_centres(w);
        let caps = [
            clayform_geom::Capsule::vertical(l, m.radius, m.length),
            clayform_geom::Capsule::vertical(r, m.radius, m.length),
        ];
        let want = clayform_dynamics::states::finger_nodes(&caps, m.nodes, m.reach);
        let got = clayform_nn::losses::to_points(&steps[k]).unwrap();
        for (a, b) in want.iter().zip(&got) {
            assert!((a - b).norm() < 1e-6, "step {k}: {a:?} vs {b:?}");
        }
    }
    // d(sum of the closed fingers' x)/dl: the fingers are symmetric, so 0; d/dx: 22 nodes.
    let grads = steps[3].clone().slice([0..22, 0..1]).sum().backward();
    let g: Vec<f32> = t.grad(&grads).unwrap().into_data().try_to_vec().unwrap();
    assert!((g[0] - 22.0).abs() < 1e-4 && g[4].abs() < 1e-4, "{g:?}");
    // d(left x − right x)/dl = cos rz per node pair, at the closed step (a fresh forward
    // pass: burn's tape is consumed by a backward).
    let steps = finger_steps(&t, 0.1, &m, &device).unwrap();
    let left = steps[3].clone().slice([0..11, 0..1]).sum();
    let right = steps[3].clone().slice([11..22, 0..1]).sum();
    let grads = (left - right).backward();
    let g: Vec<f32> = t.grad(&grads).unwrap().into_data().try_to_vec().unwrap();
    assert!((g[4] as f64 - 11.0 * grip[3].cos()).abs() < 1e-4, "{g:?}");
}

/// The MPC tests' problem: `model` on `state` toward `state` itself (each test sets its goal),
/// the tabletop fingers, fingers opening 130 mm, a box around a 50 × 30 mm block.
fn block_problem<'a>(
    model: &'a clayform_dynamics::Dynamics,
    state: &'a [Point],
    start_width: &'a dyn Fn(&[f64; 5], &[Point]) -> f64,
    device: &'a burn::tensor::Device,
) -> clayform_plan::mpc::Problem<'a> {
    use clayform_geom::metrics::{DcdParams, LossWeights};
    clayform_plan::mpc::Problem {
        model,
        state,
        features: None,
        goal: state,
        fingers: clayform_plan::trajectory::FingerModel::new(0.0075, 0.15, 30, 10, &model.config),
        start_width,
        bounds: clayform_plan::mpc::Bounds {
            lo: [-0.03, -0.02, 0.078, 0.0, 0.017],
            hi: [0.03, 0.02, 0.09, 0.0, 0.08],
        },
        dcd: DcdParams {
            alpha: 255.0,
            lambda: 0.1,
        },
        weights: LossWeights::PAPER,
        device,
        occupancy: None,
    }
}

/// The MPC on a problem with a known answer: a fresh model (its network predicts no motion, so
/// the rollout is the solid fingers' push alone) and, as the goal, that model's own prediction
/// for a grip g*. From a start 6 mm off along the grip line, the gradient agrees with finite
/// differences and L-BFGS lowers the loss and moves the grip toward g*.
#[test]
fn mpc_recovers_a_grip_from_its_own_prediction() {
    let _serial = AUTODIFF.lock().unwrap_or_else(|p| p.into_inner());
    use burn::tensor::Device;
    use clayform_dynamics::{Dynamics, DynamicsConfig, Variant};
    use clayform_plan::mpc::{Timing, refine};

    let device = Device::flex().autodiff();
    let model = Dynamics::new(DynamicsConfig::new(Variant::NoCnn, 16), &device);
    let state = block(0.05, 0.03, [0.0, 0.0]);
    let start_width = |_: &[f64; 5], _: &[Point]| 0.13;
    // g*: across the block's short side (y), 10 mm off centre in x, closing to 20 mm.
    let target = [0.01, 0.0, 0.08, std::f64::consts::FRAC_PI_2, 0.02];
    let mut problem = block_problem(&model, &state, &start_width, &device);
    let goal = problem.predict(&target).unwrap();
    problem.goal = &goal;
    let mut t = Timing::default();
    let (at_target, _) = problem.loss(&[target], false, &mut t).unwrap();
    let start = [0.004, 0.0, 0.08, std::f64::consts::FRAC_PI_2, 0.02];
    let (l0, g) = problem.loss(&[start], true, &mut t).unwrap();
    assert!(at_target < 0.05 * l0, "{at_target} vs {l0}");
    // d loss / dx against central differences.
    let h = 2e-4;
    let fd = |i: usize| {
        let (mut a, mut b) = (start, start);
        a[i] += h;
        b[i] -= h;
        let (la, _) = problem.loss(&[a], false, &mut Timing::default()).unwrap();
        let (lb, _) = problem.loss(&[b], false, &mut Timing::default()).unwrap();
        (la - lb) / (2.0 * h)
    };
    let (gx, fx) = (g.unwrap()[0], fd(0));
    assert!(
        gx < 0.0 && fx < 0.0,
        "moving toward g* lowers the loss: {gx} vs {fx}"
    );
    assert!(
        (0.5..2.0).contains(&(gx / fx)),
        "autodiff {gx} vs finite differences {fx}"
    );
    let rest = problem.rest_loss().unwrap();
    let r = refine(
        &problem,
        &[start],
        rest,
        20,
        std::time::Instant::now() + std::time::Duration::from_secs(30),
    )
    .unwrap();
    assert!(r.loss < 0.5 * l0, "{} → {}", l0, r.loss);
    assert!(
        (r.sequence[0][0] - target[0]).abs() < 0.5 * (start[0] - target[0]).abs(),
        "{:?}",
        r.sequence
    );
    assert!(r.timing.evaluations > 1 && r.timing.backward > 0.0);
    // A deadline already passed still scores the start, and stops there.
    let r0 = refine(&problem, &[start], rest, 20, std::time::Instant::now()).unwrap();
    assert_eq!(r0.timing.evaluations, 1);
    assert!(
        r0.sequence[0]
            .iter()
            .zip(&start)
            .all(|(a, b)| (a - b).abs() < 1e-9),
        "{:?}",
        r0.sequence
    );
    assert!((r0.loss - l0).abs() <= 1e-6 * l0, "{} vs {l0}", r0.loss);

    // CEM scores every sample of every round in time, and only its first one past it.
    use rand::SeedableRng;
    let c = clayform_plan::mpc::Cem {
        mean: start,
        spread: [0.004, 0.004, 0.002, 0.2, 0.004],
        grips: 1,
        samples: 4,
        elite: 2,
        rounds: 2,
    };
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let later = std::time::Instant::now() + std::time::Duration::from_secs(60);
    let mut t = Timing::default();
    let (p, l) = clayform_plan::mpc::cem(&problem, c, later, &mut rng, &mut t).unwrap();
    assert_eq!(t.evaluations, 8);
    let (lp, _) = problem.loss(&p, false, &mut Timing::default()).unwrap();
    assert!((lp - l).abs() <= 1e-6 * l, "{lp} vs {l}");
    let mut t = Timing::default();
    let now = std::time::Instant::now();
    clayform_plan::mpc::cem(&problem, c, now, &mut rng, &mut t).unwrap();
    assert_eq!(t.evaluations, 1);
}

/// A two-grip plan on a problem whose best sequence is known: the goal is a fresh model's own
/// prediction after two grips across the block near either end (its network predicts no
/// motion, so each grip is the solid fingers' dent). No single grip makes both dents; planned
/// two grips ahead through the chained rollouts, from starts a few millimetres off each, the
/// plan's loss falls below the best single grip's, and the rollout of its sequence is what the
/// plan reports.
#[test]
fn a_two_grip_plan_beats_the_best_single_grip() {
    let _serial = AUTODIFF.lock().unwrap_or_else(|p| p.into_inner());
    use burn::tensor::Device;
    use clayform_dynamics::{Dynamics, DynamicsConfig, Variant};
    use clayform_plan::mpc::{PlanOptions, Timing, plan};
    use std::f64::consts::FRAC_PI_2;

    let device = Device::flex().autodiff();
    let model = Dynamics::new(DynamicsConfig::new(Variant::NoCnn, 16), &device);
    let state = block(0.05, 0.03, [0.0, 0.0]);
    let start_width = |_: &[f64; 5], _: &[Point]| 0.13;
    let mut problem = block_problem(&model, &state, &start_width, &device);
    let (g1, g2) = (
        [-0.013, 0.0, 0.08, FRAC_PI_2, 0.02],
        [0.013, 0.0, 0.08, FRAC_PI_2, 0.02],
    );
    let goal = problem.predict_sequence(&[g1, g2]).unwrap();
    problem.goal = &goal;
    let rest = problem.rest_loss().unwrap();
    let mut t = Timing::default();
    let (exact, _) = problem.loss(&[g1, g2], false, &mut t).unwrap();
    assert!(exact < 0.05 * rest, "{exact} vs {rest}");
    let off = |g: [f64; 5]| [g[0] + 0.0015, g[1], g[2], g[3], g[4] + 0.002];
    let opts = PlanOptions {
        iterations: 20,
        budget: 120.0,
    };
    let single = plan(
        &problem,
        rest,
        &[vec![g1], vec![g2], vec![off(g1)], vec![off(g2)]],
        opts,
    )
    .unwrap();
    let double = plan(&problem, rest, &[vec![off(g1), off(g2)]], opts).unwrap();
    assert_eq!(double.sequence.len(), 2);
    assert_eq!(double.grip, double.sequence[0]);
    assert!(
        double.loss < 0.5 * single.loss && single.loss < rest,
        "two grips {} vs the best single {} (rest {rest})",
        double.loss,
        single.loss
    );
    let (again, _) = problem.loss(&double.sequence, false, &mut t).unwrap();
    assert!((again - double.loss).abs() <= 1e-6 * double.loss.max(1e-9));
}

/// The polish's coordinate search on a problem with a known answer (the goal a fresh model's
/// own prediction for g*): from a plan one step off g* in height and in squeeze it returns g*
/// with its score, keeps the rest of the sequence, and with no time left returns the start.
#[test]
fn the_polish_steps_back_onto_the_known_grip() {
    let _serial = AUTODIFF.lock().unwrap_or_else(|p| p.into_inner());
    use burn::tensor::Device;
    use clayform_dynamics::{Dynamics, DynamicsConfig, Variant};
    use clayform_plan::mpc::{Plan, Timing, polish};
    use std::time::{Duration, Instant};

    let device = Device::flex().autodiff();
    let model = Dynamics::new(DynamicsConfig::new(Variant::NoCnn, 16), &device);
    let state = block(0.05, 0.03, [0.0, 0.0]);
    let start_width = |_: &[f64; 5], _: &[Point]| 0.13;
    let target = [0.01, 0.0, 0.08, std::f64::consts::FRAC_PI_2, 0.02];
    let mut problem = block_problem(&model, &state, &start_width, &device);
    let goal = problem.predict(&target).unwrap();
    problem.goal = &goal;
    // The polish's first steps: 2 mm in height, 3 mm in squeeze.
    let off = [
        target[0],
        target[1],
        target[2] + 0.002,
        target[3],
        target[4] + 0.003,
    ];
    let mut t = Timing::default();
    let plan_of = |sequence: Vec<[f64; 5]>, t: &mut Timing| Plan {
        grip: sequence[0],
        loss: problem.score(&sequence, t).unwrap(),
        sequence,
        rest_loss: problem.rest_loss().unwrap(),
        starts: 1,
        timing: Timing::default(),
    };
    let start = plan_of(vec![off], &mut t);
    let later = Instant::now() + Duration::from_secs(60);
    let p = polish(&problem, &start, later).unwrap();
    assert!(
        p.grip
            .iter()
            .zip(&target)
            .all(|(a, b)| (a - b).abs() < 1e-9),
        "{:?}",
        p.grip
    );
    let exact = problem.score(&[target], &mut t).unwrap();
    assert!(
        (p.loss - exact).abs() < 1e-12 && p.loss < start.loss,
        "{} vs {exact}",
        p.loss
    );
    assert!(p.timing.evaluations > 4);
    // A longer plan: only its first grip moves, and its score does not rise.
    let two = plan_of(vec![off, target], &mut t);
    let p2 = polish(&problem, &two, later).unwrap();
    assert_eq!(p2.sequence[1], target);
    assert!(p2.loss <= two.loss);
    let none = polish(&problem, &start, Instant::now()).unwrap();
    assert_eq!(none.sequence, start.sequence);
    assert_eq!(none.timing.evaluations, 1);
}

#[test]
fn per_branch_candidates_squeeze_across_the_middle_of_a_symmetric_goal() {
    let p = InitParams {
        m: 3,
        near: 0.003,
        min_width: 0.017,
    };
    // A centred square goal inside a centred block: the outer slabs' costs tie.
    let state = block(0.06, 0.06, [0.0, 0.0]);
    let goal = block(0.03, 0.03, [0.0, 0.0]);
    let c = shape_based_candidates(&state, &goal, p).unwrap();
    assert_eq!(c[0], shape_based(&state, &goal, p).unwrap().unwrap());
    // Along x and along y, through the middle, the fingers closing to the goal's slabs.
    let across = |rz: f64| {
        c.iter().any(|g| {
            let d = (g.rz - rz).abs();
            d.min(std::f64::consts::PI - d) < 1e-6
                && g.centre.x.hypot(g.centre.y) < 1e-3
                && g.l < 0.06
        })
    };
    assert!(across(0.0) && across(std::f64::consts::FRAC_PI_2), "{c:?}");
    assert!(
        shape_based_candidates(&state, &state, p)
            .unwrap()
            .is_empty()
    );
}

/// A lattice box `[-w/2, w/2]² × [z0, z1]`, 2.5 mm apart, the points `keep` accepts.
fn lattice(w: f64, z0: f64, z1: f64, keep: impl Fn(&Point) -> bool) -> Vec<Point> {
    let s = 0.0025;
    let (n, nz) = (
        (w / s).round() as usize,
        ((z1 - z0) / s).round().max(1.0) as usize,
    );
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            for k in 0..nz {
                let q = Point::new(
                    -0.5 * w + s * (i as f64 + 0.5),
                    -0.5 * w + s * (j as f64 + 0.5),
                    z0 + (z1 - z0) * (k as f64 + 0.5) / nz as f64,
                );
                if keep(&q) {
                    out.push(q);
                }
            }
        }
    }
    out
}

#[test]
fn a_stamp_is_pinched_across_its_centre_under_the_rim() {
    let p = InitParams {
        m: 4,
        near: 0.004,
        min_width: 0.017,
    };
    // The tabletop slab (70 × 70 × 25 mm) under a 1/2 stamp of its volume: the rim's top
    // (above h1 = 16.7 mm) has to go onto the upper layer.
    let goal = stamp(PLACE, 0.5, VOLUME, 300).unwrap().points;
    let h1 = 0.5 * VOLUME / (0.75 * 0.07 * 0.07);
    let slab = lattice(0.07, 0.0, 0.025, |_| true);
    let c = around_centre(&slab, &goal, p)
        .unwrap()
        .expect("a rim to move");
    assert!(c.above > 0.9, "{c:?}");
    let g = c.grip;
    assert!(g.centre.x.hypot(g.centre.y) < 3e-3, "{c:?}");
    // The tips at the lower layer's top (its highest goal points, a sample's spacing under
    // the plane h1); the fingers stop at the upper layer's edges (35 mm across, 49 mm
    // corner to corner).
    assert!(c.tip < h1 && c.tip > h1 - 0.006, "tip {} (h1 {h1})", c.tip);
    assert!(g.l > 0.03 && g.l < 0.052, "{c:?}");
    assert_eq!(c.cost.len(), 16);

    // Only one strip of the rim left standing, at 60°: the grip turns to it.
    let bearing = 60f64.to_radians();
    let strip = |q: &Point| {
        let a = (q.y.atan2(q.x) - bearing).rem_euclid(std::f64::consts::PI);
        a.min(std::f64::consts::PI - a) < 8f64.to_radians() && q.x.hypot(q.y) > 0.02
    };
    let mut state = lattice(0.07, 0.0, h1, |_| true);
    state.extend(lattice(0.07, h1, 0.025, strip));
    let c = around_centre(&state, &goal, p).unwrap().expect("the strip");
    let d = (c.grip.rz - bearing).abs();
    assert!(
        d.min(std::f64::consts::PI - d) < 11.25f64.to_radians(),
        "{c:?}"
    );

    // Material beside a goal (a block narrowed in x), not on top of it: the slabs' case.
    let state = block(0.06, 0.06, [0.0, 0.0]);
    let narrow = block(0.03, 0.06, [0.0, 0.0]);
    let c = around_centre(&state, &narrow, p)
        .unwrap()
        .expect("material beside");
    assert!(c.above < 0.5, "{c:?}");
    // Already the goal: no grip; the paper's m only.
    assert!(around_centre(&goal, &goal, p).unwrap().is_none());
    assert!(around_centre(&slab, &goal, InitParams { m: 8, ..p }).is_err());
}
