//! Random grips that both fingers press into the object, and the varied initial object.

use clayform_geom::Point;
use clayform_sim::{Grip, Scene};
use rand::Rng;

use crate::config::GenerateConfig;

/// Draws a grip on the object made of `particles`: a random direction rz ∈ [0, π), a centre
/// between the object's centroid and a random particle, finger tips at a random fraction of the
/// object's height, and a final width at which the finger on the shallower side presses
/// `penetration` past the surface it meets (the other presses further), never closer than
/// `min_gap` between the fingers. `None` if no draw in `tries` meets the object on both sides.
pub fn sample_grip(
    rng: &mut impl Rng,
    particles: &[Point],
    scene: &Scene,
    cfg: &GenerateConfig,
    tries: usize,
) -> Option<Grip> {
    if particles.is_empty() {
        return None;
    }
    let n = particles.len() as f64;
    let (cx, cy) = particles
        .iter()
        .fold((0.0, 0.0), |(x, y), p| (x + p.x / n, y + p.y / n));
    let floor = scene.floor_z();
    let height = particles.iter().map(|p| p.z).fold(f64::MIN, f64::max) - floor;
    let (r, length) = (scene.fingers.radius, scene.fingers.length);
    let half_min = r + 0.5 * cfg.min_gap;
    for _ in 0..tries {
        let rz = rng.gen_range(0.0..std::f64::consts::PI);
        let p = particles[rng.gen_range(0..particles.len())];
        let t = rng.gen_range(0.0..=cfg.offset);
        let (x, y) = (cx + t * (p.x - cx), cy + t * (p.y - cy));
        let tip = floor + rng.gen_range(cfg.tip_height[0]..=cfg.tip_height[1]) * height;
        let pen = rng.gen_range(cfg.penetration[0]..=cfg.penetration[1]);
        // The object's extent along the grip line, within the band the fingers sweep.
        let (s, c) = rz.sin_cos();
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for q in particles {
            let (dx, dy) = (q.x - x, q.y - y);
            if (-dx * s + dy * c).abs() < r && q.z >= tip {
                let along = dx * c + dy * s;
                lo = lo.min(along);
                hi = hi.max(along);
            }
        }
        let reach = (-lo).min(hi);
        if !(reach.is_finite() && reach > r && reach - half_min + r >= cfg.penetration[0]) {
            continue;
        }
        let half = (reach + r - pen).max(half_min);
        let grip = Grip {
            x,
            y,
            z: tip + 0.5 * length,
            rz,
            l: 2.0 * half,
        };
        if grip.check(scene, 0).is_ok() {
            return Some(grip);
        }
    }
    None
}

/// How an episode's object differs from the scene's.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Variation {
    /// Colour name as in the scene.
    pub color: String,
    /// sRGB.
    pub color_rgb: [u8; 3],
    /// Scale of x, y, z.
    pub size_scale: [f64; 3],
    /// Extra rotation about z (rad).
    pub rotation: f64,
    /// Seed of the particle sampling.
    pub sampling_seed: u64,
}

impl Variation {
    /// Draws a variation.
    pub fn draw(rng: &mut impl Rng, scene: &Scene, cfg: &GenerateConfig) -> Variation {
        let color = if cfg.colors.is_empty() {
            scene.material.color.clone()
        } else {
            cfg.colors[rng.gen_range(0..cfg.colors.len())].clone()
        };
        let color_rgb = clayform_sim::sampling::parse_color(&color).unwrap_or([40, 90, 210]);
        let [a, b] = cfg.size_scale;
        let size_scale = std::array::from_fn(|_| rng.gen_range(a..=b));
        let [ra, rb] = cfg.rotation;
        Variation {
            color,
            color_rgb,
            size_scale,
            rotation: rng.gen_range(ra..=rb),
            sampling_seed: rng.r#gen(),
        }
    }

    /// The object's particles and the volume each stands for.
    pub fn particles(&self, scene: &Scene) -> (Vec<Point>, f64) {
        let mut object = scene.object.clone();
        object.seed = self.sampling_seed;
        let floor = scene.floor_z();
        let raw = clayform_sim::sampling::sample_object(&object, floor);
        let [cx, cy] = object.center;
        let (s, c) = self.rotation.sin_cos();
        let [sx, sy, sz] = self.size_scale;
        let pts = raw
            .iter()
            .map(|p| {
                let (x, y) = ((p[0] - cx) * sx, (p[1] - cy) * sy);
                Point::new(
                    cx + c * x - s * y,
                    cy + s * x + c * y,
                    floor + (p[2] - floor) * sz,
                )
            })
            .collect();
        let shape = &object.shape;
        let volume = shape.area() * shape.height() * sx * sy * sz / object.particles as f64;
        (pts, volume)
    }
}
