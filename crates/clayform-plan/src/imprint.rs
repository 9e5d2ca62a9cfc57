//! Finger imprints: the grips whose fingers would sweep the material the goal lacks.
//!
//! A grip's two vertical fingers close from outside the object to `l` apart, and plasticine
//! does not flow back: every voxel a finger passes through above its tip is empty after the
//! grip. A goal made by grips keeps their imprints — two notches a grip, as deep as its
//! finger tips — so a grip that the goal wants sweeps only material the goal lacks. The
//! imprint score of a grip is that, over the observed voxels: each voxel inside the region
//! the fingers sweep counts +1 where the goal is empty there and −`penalty` where the goal
//! has material, the region's edge softened over `softness` so that the score is continuous in
//! the grip and a search can place a grip between the cells.
//!
//! The score needs no model and costs one pass over the voxels, so hundreds of grips are
//! scored in the time the model rolls out one. [`Imprint::search`] gives the planner the
//! grips a goal's notches show, to about a millimetre, where the shape-based lines
//! ([`crate::init`]) land a few millimetres off on a fresh slab and more after a first grip;
//! the model then chooses among them (`clayform_loop::search::imprint_plan`).

use clayform_geom::Point;

use crate::mpc::{Bounds, GripParams};
use crate::occupancy::GoalVoxels;

/// The fingers' shape: vertical capsules.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FingerShape {
    /// Capsule radius (m).
    pub radius: f64,
    /// Half the length of the capsule's axis segment (m): a finger reaches this plus its
    /// radius above and below its centre's height.
    pub half_axis: f64,
}

/// How the imprint score weighs and softens, and how a grip's notch differs from its finger.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImprintParams {
    /// What a swept voxel the goal has material in costs, against +1 for one it lacks.
    pub penalty: f64,
    /// Width over which the swept region's edge goes from 0 to 1 (m).
    pub softness: f64,
    /// How much narrower a grip's notch is than its finger on each side (m): the plasticine
    /// springs back when the fingers open, and a voxel is occupied where the material's
    /// smoothed field is over one half.
    pub spring_back: f64,
    /// How far above the finger tip the notch's floor lies (m), for the same reasons.
    pub lift: f64,
}

impl Default for ImprintParams {
    /// Calibrated on one-grip goals of the tabletop scene that the shaping benchmark does not
    /// score (`--random-grips 1`, seeds 10–17; `examples/imprints.rs` in clayform-loop): with
    /// the finger's own shape the search's grips came out 7.1 mm too wide and 1.4 mm too
    /// high, every one of the eight.
    fn default() -> Self {
        ImprintParams {
            penalty: 1.0,
            softness: 5e-4,
            spring_back: 3.1e-3,
            lift: 1.4e-3,
        }
    }
}

/// The observed voxels, each with what sweeping it earns.
pub struct Imprint {
    points: Vec<Point>,
    signs: Vec<f64>,
    /// The notch a finger leaves.
    fingers: FingerShape,
    params: ImprintParams,
}

impl Imprint {
    /// The voxel centres `voxels` of the state, scored against `goal`.
    pub fn new(
        voxels: &[Point],
        goal: &GoalVoxels,
        fingers: FingerShape,
        params: ImprintParams,
    ) -> Imprint {
        let signs = voxels
            .iter()
            .map(|p| {
                if goal.occupied_at(p) {
                    -params.penalty
                } else {
                    1.0
                }
            })
            .collect();
        // The notch's shape: the finger narrowed by the spring-back, its floor `lift` over the
        // finger's tip.
        let radius = (fingers.radius - params.spring_back).max(1e-4);
        let fingers = FingerShape {
            radius,
            half_axis: fingers.half_axis + fingers.radius - params.lift - radius,
        };
        Imprint {
            points: voxels.to_vec(),
            signs,
            fingers,
            params,
        }
    }

    /// The voxels the state has that the goal lacks: the most any grip's score can reach.
    pub fn excess(&self) -> usize {
        self.signs.iter().filter(|&&s| s > 0.0).count()
    }

    /// The imprint score of grip `p` (higher is better; 0 where it sweeps nothing).
    pub fn score(&self, p: &GripParams) -> f64 {
        let [x, y, z, rz, l] = *p;
        let (sn, cs) = rz.sin_cos();
        let FingerShape { radius, half_axis } = self.fingers;
        let tau = self.params.softness.max(1e-6);
        let reach = radius + 6.0 * tau;
        let half_l = 0.5 * l;
        let mut total = 0.0;
        for (q, &s) in self.points.iter().zip(&self.signs) {
            let (dx, dy) = (q.x - x, q.y - y);
            let across = -dx * sn + dy * cs;
            if across.abs() > reach {
                continue;
            }
            let dz = ((q.z - z).abs() - half_axis).max(0.0);
            if dz > reach {
                continue;
            }
            let along = dx * cs + dy * sn;
            let short = (half_l - along.abs()).max(0.0);
            if short > reach {
                continue;
            }
            let d = (short * short + across * across + dz * dz).sqrt();
            total += s / (1.0 + ((d - radius) / tau).exp());
        }
        total
    }

    /// A pattern search on the score from `start`, inside `bounds`: each parameter in turn a
    /// step up and down, a better score kept, every step halved after a round that kept none,
    /// until the steps are 1/32 of their first (2 mm in x, y, z and l, 0.08 rad) or `rounds`
    /// rounds have run. The grip reached and its score.
    pub fn climb(&self, start: GripParams, bounds: &Bounds, rounds: usize) -> (GripParams, f64) {
        const FIRST: [f64; 5] = [2e-3, 2e-3, 2e-3, 0.08, 2e-3];
        const FLOOR: f64 = 1.0 / 32.0;
        let mut p = bounds.clamp(start);
        let mut best = self.score(&p);
        let mut scale = 1.0;
        for _ in 0..rounds {
            let mut kept = false;
            for axis in 0..5 {
                for sign in [1.0, -1.0] {
                    let mut t = p;
                    t[axis] += sign * scale * FIRST[axis];
                    let t = bounds.clamp(t);
                    if t == p {
                        continue;
                    }
                    let s = self.score(&t);
                    if s > best {
                        (p, best, kept) = (t, s, true);
                        break;
                    }
                }
            }
            if !kept {
                scale *= 0.5;
                if scale < FLOOR {
                    break;
                }
            }
        }
        (p, best)
    }

    /// The best grips by the score climbed from `seeds` ([`Imprint::climb`]): the seeds scored,
    /// the `climbs` best climbed, and of what they reach the `keep` best that lie apart (their
    /// centres `apart` or more from each better one's, or turned 0.3 rad or more from it),
    /// best first, each with its score.
    pub fn search(
        &self,
        seeds: &[GripParams],
        bounds: &Bounds,
        climbs: usize,
        keep: usize,
        apart: f64,
    ) -> Vec<(GripParams, f64)> {
        let mut scored: Vec<(GripParams, f64)> = seeds
            .iter()
            .map(|p| {
                let p = bounds.clamp(*p);
                (p, self.score(&p))
            })
            .collect();
        scored.sort_by(|a, b| b.1.total_cmp(&a.1));
        let mut climbed: Vec<(GripParams, f64)> = scored
            .iter()
            .take(climbs)
            .map(|(p, _)| self.climb(*p, bounds, 60))
            .collect();
        climbed.sort_by(|a, b| b.1.total_cmp(&a.1));
        let mut out: Vec<(GripParams, f64)> = Vec::new();
        for (p, s) in climbed {
            if out.len() >= keep {
                break;
            }
            let distinct = out.iter().all(|(q, _)| {
                let turn = (p[3] - q[3]).rem_euclid(std::f64::consts::PI);
                let turn = turn.min(std::f64::consts::PI - turn);
                (p[0] - q[0]).hypot(p[1] - q[1]) >= apart || turn >= 0.3
            });
            if distinct {
                out.push((p, s));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clayform_geom::GridSpec;

    /// A slab of voxels with two notches cut as the fingers of a grip at `truth` sweep them: the
    /// search from a grip 5 mm and 0.2 rad off finds it again to within a millimetre, and its
    /// score counts the notches' voxels.
    #[test]
    fn finds_the_grip_whose_notches_the_goal_has() {
        let spec = GridSpec::occupancy();
        let fingers = FingerShape {
            radius: 0.0075,
            half_axis: 0.0675,
        };
        let truth: GripParams = [0.004, -0.003, 0.0775, 0.4, 0.03];
        let inside = |p: &Point| p.x.abs() < 0.03 && p.y.abs() < 0.03 && p.z > 0.0 && p.z < 0.02;
        let slab: Vec<Point> = spec.centres().filter(inside).collect();
        // The goal cut by the finger itself: no spring-back.
        let exact = ImprintParams {
            spring_back: 0.0,
            lift: 0.0,
            ..ImprintParams::default()
        };
        let sharp = Imprint {
            points: vec![],
            signs: vec![],
            fingers,
            params: ImprintParams {
                softness: 1e-9,
                ..exact
            },
        };
        let swept = |p: &Point| {
            let one = Imprint {
                points: vec![*p],
                signs: vec![1.0],
                ..sharp
            };
            one.score(&truth) > 0.5
        };
        let goal: Vec<u8> = spec
            .centres()
            .map(|c| u8::from(inside(&c) && !swept(&c)))
            .collect();
        let notches = slab.iter().filter(|p| swept(p)).count();
        assert!(notches > 200, "the grip cuts notches: {notches} voxels");
        let goal = GoalVoxels::new(spec, &goal).unwrap();
        let imprint = Imprint::new(&slab, &goal, fingers, exact);
        assert_eq!(imprint.excess(), notches);
        let bounds = Bounds {
            lo: [-0.03, -0.03, 0.07, 0.0, 0.017],
            hi: [0.03, 0.03, 0.09, 0.0, 0.078],
        };
        let off = [truth[0] + 0.005, truth[1] - 0.003, 0.08, 0.6, 0.04];
        let found = imprint.search(&[off], &bounds, 1, 1, 0.01);
        let (p, s) = found[0];
        assert!((p[0] - truth[0]).hypot(p[1] - truth[1]) < 1e-3, "{p:?}");
        assert!((p[3] - truth[3]).abs() < 0.03, "{p:?}");
        assert!(
            (p[4] - truth[4]).abs() < 1e-3 && (p[2] - truth[2]).abs() < 1.5e-3,
            "{p:?}"
        );
        assert!(s > 0.8 * notches as f64, "{s} of {notches}");
    }
}
