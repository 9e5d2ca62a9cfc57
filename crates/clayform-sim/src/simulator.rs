//! The simulator as the rest of clayform sees it: world-frame particles, grips executed frame by
//! frame, and the finger poses of every frame.

use std::ops::ControlFlow;

use clayform_geom::Point;

use crate::collider_capsule::Capsule;
use crate::error::Result;
use crate::grid_update::FingerSubstep;
use crate::grip::{FingerFrame, Grip};
use crate::math::{Real, Vec3};
use crate::sampling::sample_object;
use crate::scene::Scene;
use crate::solver::{Counters, Solver};

/// A per-frame observer: sees the simulator after each frame, may stop the run.
pub type OnFrame<'a> = dyn FnMut(&Simulator) -> ControlFlow<()> + 'a;

/// The fingers while a grip is in progress (world frame).
#[derive(Clone, Copy, Debug)]
struct Fingers {
    left: [f64; 3],
    right: [f64; 3],
    /// Velocity of the left finger (the right moves opposite), m/s.
    velocity: [f64; 3],
    rz: f64,
}

/// An elasto-plastic object on the plane and a two-finger gripper. A clone continues exactly
/// as the original would (what the `sim` planner plans on).
#[derive(Clone)]
pub struct Simulator {
    scene: Scene,
    solver: Solver,
    origin: [f64; 3],
    fingers: Option<Fingers>,
    frame: usize,
    log: Vec<FingerFrame>,
}

impl Simulator {
    /// A simulator with the scene's initial object.
    pub fn new(scene: Scene) -> Self {
        let world = sample_object(&scene.object, scene.floor_z());
        let pts: Vec<Point> = world.iter().map(|p| Point::new(p[0], p[1], p[2])).collect();
        Self::with_particles(scene, &pts)
    }

    /// A simulator with particles at the given world positions, at rest and undeformed.
    pub fn with_particles(scene: Scene, world: &[Point]) -> Self {
        let origin = scene.grid.origin;
        let local = world
            .iter()
            .map(|p| to_local(origin, [p.x, p.y, p.z]))
            .collect();
        let solver = Solver::new(&scene, local);
        Simulator {
            scene,
            solver,
            origin,
            fingers: None,
            frame: 0,
            log: Vec::new(),
        }
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Frames simulated so far.
    pub fn frame(&self) -> usize {
        self.frame
    }

    /// Solver counters (substeps, clamps).
    pub fn counters(&self) -> Counters {
        self.solver.counters
    }

    /// Direct access to the solver (tests, benchmarks).
    pub fn solver_mut(&mut self) -> &mut Solver {
        &mut self.solver
    }

    /// Number of particles.
    pub fn num_particles(&self) -> usize {
        self.solver.particles.x.len()
    }

    /// Particle positions in the world frame.
    pub fn particles(&self) -> Vec<Point> {
        let o = self.origin;
        self.solver
            .particles
            .x
            .iter()
            .map(|x| Point::new(x.x as f64 + o[0], x.y as f64 + o[1], x.z as f64 + o[2]))
            .collect()
    }

    /// Total mass (kg).
    pub fn total_mass(&self) -> f64 {
        self.solver.total_mass()
    }

    /// Finger poses of every frame so far.
    pub fn finger_log(&self) -> &[FingerFrame] {
        &self.log
    }

    /// The finger capsules now (world frame), if the gripper is down.
    pub fn finger_capsules(&self) -> Option<[Capsule; 2]> {
        let f = self.fingers?;
        let cap = |c: [f64; 3]| Capsule {
            centre: Vec3::new(c[0] as Real, c[1] as Real, c[2] as Real),
            radius: self.solver.params.finger_radius,
            half_height: self.solver.params.finger_half_height,
        };
        Some([cap(f.left), cap(f.right)])
    }

    /// Simulates `frames` frames with the gripper lifted away. `on_frame` sees the state after
    /// every frame and may stop the run early with `ControlFlow::Break`.
    pub fn rest(&mut self, frames: usize, on_frame: &mut OnFrame<'_>) -> ControlFlow<()> {
        self.fingers = None;
        for _ in 0..frames {
            self.advance_frame(None, "rest");
            on_frame(self)?;
        }
        ControlFlow::Continue(())
    }

    /// Executes one grip: fingers open at (x, y, z) rotated by rz, close at a constant rate to
    /// `l` over the closing frames, open over the opening frames, lift. `on_frame` sees the
    /// state after every frame and may stop the run early (the gripper is then left where it
    /// is: a benchmark's partial grip).
    pub fn execute_grip(
        &mut self,
        grip: &Grip,
        index: usize,
        on_frame: &mut OnFrame<'_>,
    ) -> Result<ControlFlow<()>> {
        grip.check(&self.scene, index)?;
        let timing = self.scene.grip.clone();
        let frame_time = self.scene.time.dt * self.scene.time.substeps_per_frame as f64;
        let start_width = self.start_width(grip, index)?;
        let (left, right) = grip.finger_centres(start_width);
        let (s, c) = grip.rz.sin_cos();
        let stroke = 0.5 * (start_width - grip.l);
        // The left finger moves toward the right one (−dir) while closing.
        let speed_close = stroke / (timing.closing_frames as f64 * frame_time);
        self.fingers = Some(Fingers {
            left,
            right,
            velocity: [-c * speed_close, -s * speed_close, 0.0],
            rz: grip.rz,
        });
        for _ in 0..timing.closing_frames {
            self.advance_frame(Some(index), "close");
            if on_frame(self).is_break() {
                return Ok(ControlFlow::Break(()));
            }
        }
        if timing.opening_frames > 0 {
            let speed_open = stroke / (timing.opening_frames as f64 * frame_time);
            if let Some(fs) = &mut self.fingers {
                fs.velocity = [c * speed_open, s * speed_open, 0.0];
            }
            for _ in 0..timing.opening_frames {
                self.advance_frame(Some(index), "open");
                if on_frame(self).is_break() {
                    return Ok(ControlFlow::Break(()));
                }
            }
        }
        // Lift: the gripper leaves the scene until the next grip.
        self.fingers = None;
        Ok(ControlFlow::Continue(()))
    }

    /// Distance between the finger centres at the start of a grip (see [`Grip::start_width`]),
    /// checked against the domain.
    fn start_width(&self, grip: &Grip, index: usize) -> Result<f64> {
        let width = grip.start_width(&self.scene, &self.particles());
        if width > self.scene.fingers.open_width {
            grip.check_start_width(&self.scene, width, index)?;
        }
        Ok(width)
    }

    fn advance_frame(&mut self, grip: Option<usize>, phase: &str) {
        let dt = self.scene.time.dt;
        let o = self.origin;
        let p = self.solver.params;
        for _ in 0..self.scene.time.substeps_per_frame {
            match &mut self.fingers {
                Some(fs) => {
                    let vl = Vec3::new(fs.velocity[0] as Real, fs.velocity[1] as Real, 0.0);
                    let cap = |c| Capsule {
                        centre: to_local(o, c),
                        radius: p.finger_radius,
                        half_height: p.finger_half_height,
                    };
                    let subs = [
                        FingerSubstep {
                            capsule: cap(fs.left),
                            velocity: vl,
                        },
                        FingerSubstep {
                            capsule: cap(fs.right),
                            velocity: -vl,
                        },
                    ];
                    self.solver.substep(&subs);
                    for a in 0..3 {
                        fs.left[a] += fs.velocity[a] * dt;
                        fs.right[a] -= fs.velocity[a] * dt;
                    }
                }
                None => self.solver.substep(&[]),
            }
        }
        self.frame += 1;
        let (left, right, rz) = match &self.fingers {
            Some(fs) => (Some(fs.left), Some(fs.right), fs.rz),
            None => (None, None, 0.0),
        };
        let width = match (left, right) {
            (Some(l), Some(r)) => ((l[0] - r[0]).powi(2) + (l[1] - r[1]).powi(2)).sqrt(),
            _ => 0.0,
        };
        self.log.push(FingerFrame {
            frame: self.frame,
            grip,
            phase: phase.to_string(),
            left,
            right,
            rz,
            width,
        });
    }
}

/// Grid-local solver coordinates (metres from grid node 0) of a world point.
fn to_local(origin: [f64; 3], c: [f64; 3]) -> Vec3 {
    Vec3::new(
        (c[0] - origin[0]) as Real,
        (c[1] - origin[1]) as Real,
        (c[2] - origin[2]) as Real,
    )
}
