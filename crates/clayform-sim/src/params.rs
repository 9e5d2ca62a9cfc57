//! Solver constants derived once from a scene (in grid-local coordinates: metres from node 0).

use crate::collider_capsule::ColliderParams;
use crate::elasticity_fixed_corotated::Lame;
use crate::math::{Real, Vec3};
use crate::scene::Scene;

/// Everything the kernels need, precomputed.
#[derive(Clone, Copy, Debug)]
pub struct Params {
    /// Node spacing (m).
    pub dx: Real,
    /// 1 / dx.
    pub inv_dx: Real,
    /// Substep (s).
    pub dt: Real,
    /// Particle mass (kg).
    pub p_mass: Real,
    /// Particle volume (m³).
    pub p_vol: Real,
    /// Lamé parameters.
    pub lame: Lame,
    /// Yield stress (Pa).
    pub yield_stress: Real,
    /// Effective gravity (m/s²), scale applied.
    pub gravity: Vec3,
    /// Nodes per axis.
    pub size: [usize; 3],
    /// Boundary band width (nodes).
    pub boundary: usize,
    /// Floor friction (≥ 10 sticky).
    pub floor_friction: Real,
    /// Whether the floor band is active.
    pub floor: bool,
    /// Whether the side and top walls are active.
    pub walls: bool,
    /// Finger coupling.
    pub collider: ColliderParams,
    /// Finger radius (m).
    pub finger_radius: Real,
    /// Half the finger axis segment (m).
    pub finger_half_height: Real,
}

impl Params {
    /// Derives the solver constants of a scene.
    pub fn new(scene: &Scene) -> Self {
        let o = &scene.object;
        let volume = o.shape.area() * o.shape.height();
        let p_vol = volume / o.particles as f64;
        let g = scene
            .world
            .gravity
            .map(|c| (c * scene.world.gravity_scale) as Real);
        Params {
            dx: scene.grid.dx as Real,
            inv_dx: (1.0 / scene.grid.dx) as Real,
            dt: scene.time.dt as Real,
            p_mass: (p_vol * scene.material.density) as Real,
            p_vol: p_vol as Real,
            lame: scene.lame(),
            yield_stress: scene.material.yield_stress as Real,
            gravity: Vec3::new(g[0], g[1], g[2]),
            size: scene.grid.size,
            boundary: scene.grid.boundary,
            floor_friction: scene.world.floor_friction as Real,
            floor: scene.world.floor,
            walls: scene.world.walls,
            collider: ColliderParams {
                friction: scene.fingers.friction as Real,
                softness: scene.fingers.softness as Real,
            },
            finger_radius: scene.fingers.radius as Real,
            finger_half_height: (0.5 * (scene.fingers.length - 2.0 * scene.fingers.radius)) as Real,
        }
    }
}
