//! Grid update: momentum to velocity, gravity, the finger colliders, the floor and the walls.

use crate::collider_capsule::{Capsule, collide};
use crate::grid::{B, B3, Layout, Node};
use crate::math::{Real, Vec3};
use crate::params::Params;

/// A finger during one substep: its capsule at the substep's start and its velocity.
#[derive(Clone, Copy, Debug)]
pub struct FingerSubstep {
    /// Capsule (grid-local coordinates).
    pub capsule: Capsule,
    /// Translational velocity (m/s).
    pub velocity: Vec3,
}

/// Updates the nodes of one block in place (velocity replaces momentum; mass is kept).
pub fn update_block(
    block: &mut [Node],
    block_coords: [usize; 3],
    layout: &Layout,
    p: &Params,
    fingers: &[FingerSubstep],
) {
    debug_assert_eq!(block.len(), B3);
    let b = p.boundary;
    for (l, node) in block.iter_mut().enumerate() {
        let m = node[3];
        if m <= 1e-12 * p.p_mass {
            // (Near-)empty node: no velocity, as PlasticineLab leaves grid_v_out at zero.
            node[0] = 0.0;
            node[1] = 0.0;
            node[2] = 0.0;
            continue;
        }
        let local = [l / (B * B), (l / B) % B, l % B];
        let idx = [0, 1, 2].map(|a| block_coords[a] * B + local[a]);
        if idx.iter().zip(&layout.size).any(|(i, n)| i >= n) {
            continue;
        }
        let mut v = Vec3::new(node[0], node[1], node[2]) / m;
        v += p.gravity * p.dt;
        let x = Vec3::new(idx[0] as Real, idx[1] as Real, idx[2] as Real) * p.dx;
        for f in fingers {
            v = collide(&f.capsule, &f.velocity, p.collider, &x, v);
        }
        if p.floor && idx[2] < b && v.z < 0.0 {
            if p.floor_friction >= 10.0 {
                v = Vec3::zeros();
            } else {
                // Coulomb friction against the plane.
                let vn = v.z;
                let vt = Vec3::new(v.x, v.y, 0.0);
                let nt = vt.norm();
                v = if nt > 1e-30 {
                    vt * ((nt + p.floor_friction * vn).max(0.0) / nt)
                } else {
                    Vec3::zeros()
                };
            }
        }
        for a in 0..3 {
            let low_active = if a == 2 { p.floor } else { p.walls };
            if low_active && idx[a] < b && v[a] < 0.0 {
                v[a] = 0.0;
            }
            if p.walls && idx[a] + b > layout.size[a] && v[a] > 0.0 {
                v[a] = 0.0;
            }
        }
        node[0] = v.x;
        node[1] = v.y;
        node[2] = v.z;
    }
}
