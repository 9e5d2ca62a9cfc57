//! Grid to particle: velocity and APIC affine matrix gathered with the B-spline weights.

use crate::grid::{Layout, Node};
use crate::math::{Mat3, Real, Vec3};
use crate::p2g::Stencil;
use crate::params::Params;

/// New velocity and velocity-gradient matrix `C` of a particle at grid-local `x`, which must lie
/// in `[0.5, size − 1.5) · dx` (the solver clamps positions to that range).
#[inline(always)]
pub fn gather(nodes: &[Node], layout: &Layout, p: &Params, x: &Vec3) -> (Vec3, Mat3) {
    let s = Stencil::new(x, p.inv_dx);
    let o = layout.stencil_offsets(s.base);
    let mut v = Vec3::zeros();
    // C = 4/dx Σ w v_i (x_i − x_p)ᵀ, accumulated as the three columns Σ w v_i d_a.
    let mut c0 = Vec3::zeros();
    let mut c1 = Vec3::zeros();
    let mut c2 = Vec3::zeros();
    for i in 0..3 {
        let dxp = i as Real - s.fx.x;
        for j in 0..3 {
            let dyp = j as Real - s.fx.y;
            let wij = s.w[0][i] * s.w[1][j];
            let oij = o[0][i] + o[1][j];
            for k in 0..3 {
                let dzp = k as Real - s.fx.z;
                // SAFETY: an in-range stencil indexes inside the storage (the caller keeps
                // x in [0.5, size − 1.5)·dx, and storage covers whole blocks).
                let n = unsafe { nodes.get_unchecked(oij + o[2][k]) };
                let wv = Vec3::new(n[0], n[1], n[2]) * (wij * s.w[2][k]);
                v += wv;
                c0 += wv * dxp;
                c1 += wv * dyp;
                c2 += wv * dzp;
            }
        }
    }
    (v, Mat3::from_columns(&[c0, c1, c2]) * (4.0 * p.inv_dx))
}
