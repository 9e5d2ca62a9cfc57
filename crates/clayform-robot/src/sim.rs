//! The simulator as the robot and its renderer as the cameras: the world of `clayform shape`
//! unless `--robot ros` is given.

use std::ops::ControlFlow;

use clayform_geom::Capsule;
use clayform_render::{Renderer, SceneState, Surface};
use clayform_sim::{Grip, Simulator};

use crate::{CameraFrame, Cameras, Capture, Executed, FingerSample, Result, Robot};

/// The simulated rig: an MPM simulator and the scene's six RGB-D cameras with their sensor noise.
pub struct SimWorld {
    /// The simulator (its particles are the truth every score is measured against).
    pub sim: Simulator,
    renderer: Renderer,
    particle_volume: f64,
    color: [u8; 3],
    seed: u64,
    captures: u64,
}

impl SimWorld {
    /// The world of `sim`'s scene seen by `renderer`'s cameras; `seed` draws the sensor noise
    /// (every capture gets its own).
    pub fn new(sim: Simulator, renderer: Renderer, seed: u64) -> SimWorld {
        let scene = sim.scene();
        let object = &scene.object;
        let particle_volume =
            object.shape.area() * object.shape.height() / object.particles.max(1) as f64;
        let color =
            clayform_sim::sampling::parse_color(&scene.material.color).unwrap_or([40, 90, 210]);
        SimWorld {
            sim,
            renderer,
            particle_volume,
            color,
            seed,
            captures: 0,
        }
    }

    /// The renderer (its cameras and settings).
    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }

    /// The plasticine's colour (sRGB).
    pub fn color(&self) -> [u8; 3] {
        self.color
    }

    /// The object's surface now, as the cameras see it.
    pub fn surface(&self) -> Surface {
        Surface::from_particles(
            &self.sim.particles(),
            self.particle_volume,
            self.renderer.config().surface_cell,
        )
    }
}

impl Cameras for SimWorld {
    fn capture(&mut self) -> Result<Capture> {
        let surface = self.surface();
        let fingers: Vec<Capsule> = self
            .sim
            .finger_capsules()
            .map(|cs| {
                let length = self.sim.scene().fingers.length;
                let radius = self.sim.scene().fingers.radius;
                cs.iter()
                    .map(|c| {
                        let p = c.centre;
                        Capsule::vertical([p.x as f64, p.y as f64, p.z as f64], radius, length)
                    })
                    .collect()
            })
            .unwrap_or_default();
        let state = SceneState {
            surface: &surface,
            color: self.color,
            fingers: &fingers,
        };
        let k = self.captures;
        self.captures += 1;
        let n = self.renderer.cameras().len() as u64;
        let seeds: Vec<u64> = (0..n)
            .map(|c| self.seed.wrapping_mul(1_000_003) ^ (k << 8) ^ c)
            .collect();
        let views = self.renderer.render(&state, Some(&seeds));
        let frames = views
            .into_iter()
            .zip(self.renderer.cameras())
            .map(|(v, c)| CameraFrame {
                name: c.name.clone(),
                camera: c.camera.clone(),
                rgb: v.rgb,
                depth: Some(v.depth),
            })
            .collect();
        Ok(Capture { frames, fingers })
    }
}

impl Robot for SimWorld {
    fn execute(&mut self, grip: &Grip, index: usize) -> Result<Executed> {
        let t = std::time::Instant::now();
        let first = self.sim.finger_log().len();
        // The callback never stops the grip early.
        let _ = self
            .sim
            .execute_grip(grip, index, &mut |_| ControlFlow::Continue(()))?;
        let time = self.sim.scene().time.clone();
        let frame_time = time.dt * time.substeps_per_frame as f64;
        let fingers = self.sim.finger_log()[first..]
            .iter()
            .enumerate()
            .filter_map(|(i, f)| {
                Some(FingerSample {
                    t: (i + 1) as f64 * frame_time,
                    left: f.left?,
                    right: f.right?,
                })
            })
            .collect();
        Ok(Executed {
            fingers,
            seconds: t.elapsed().as_secs_f64(),
        })
    }

    fn open(&mut self) -> Result<()> {
        // The simulated grip ends open and lifted.
        Ok(())
    }
}
