//! Grid to particle: velocity and APIC affine matrix gathered with the B-spline weights.

use crate::collider_capsule::Capsule;
use crate::grid::{Layout, Node};
use crate::math::{Mat3, Real, Vec3};
use crate::p2g::{Stencil, constitutive, constitutive_lanes};
use crate::params::Params;
use crate::svd::LANES;

/// What every chunk of the G2P pass reads.
pub(crate) struct AdvanceContext<'a> {
    pub p: Params,
    pub layout: Layout,
    pub nodes: &'a [Node],
    /// The fingers where the substep leaves them.
    pub ends: &'a [Capsule],
    /// Deepest allowed penetration into a finger (m).
    pub max_depth: Real,
    /// Range particle positions are kept in (grid-local m).
    pub lo: Real,
    pub hi: [Real; 3],
}

/// A contiguous run of particles, the work item of the G2P pass.
pub(crate) struct ParticleChunk<'a> {
    pub x: &'a mut [Vec3],
    pub v: &'a mut [Vec3],
    pub c: &'a mut [Mat3],
    pub f: &'a mut [Mat3],
    pub affine: &'a mut [Mat3],
    /// Each particle's last SVD right rotation (the warm start of the next).
    pub svd_v: &'a mut [Mat3],
    pub block: &'a mut [u32],
}

/// G2P, advection, the finger penetration guard and the next substep's constitutive update for
/// one chunk. Returns how many positions were clamped and how many projected.
pub(crate) fn advance_chunk(ctx: &AdvanceContext<'_>, chunk: ParticleChunk<'_>) -> (u32, u32) {
    let ParticleChunk {
        x,
        v,
        c,
        f,
        affine,
        svd_v,
        block,
    } = chunk;
    let p = &ctx.p;
    let (mut clamped, mut projected) = (0u32, 0u32);
    for i in 0..x.len() {
        let (nv, nc) = gather(ctx.nodes, &ctx.layout, p, &x[i]);
        v[i] = nv;
        c[i] = nc;
        let mut nx = x[i] + nv * p.dt;
        for cap in ctx.ends {
            let (d, n) = cap.sdf_normal(&nx);
            if d < -ctx.max_depth {
                nx += n * (-ctx.max_depth - d);
                projected += 1;
            }
        }
        for a in 0..3 {
            // NaN is left as it is, for `summary.json` to report: it is not hidden as a clamp,
            // and a NaN stencil base casts to node 0, which stays in bounds.
            if nx[a] < ctx.lo || nx[a] > ctx.hi[a] {
                nx[a] = nx[a].clamp(ctx.lo, ctx.hi[a]);
                clamped += 1;
            }
        }
        x[i] = nx;
        block[i] = ctx.layout.block_of_base(Stencil::new(&nx, p.inv_dx).base);
    }
    // The next substep's constitutive update, four particles per batched SVD.
    let mut groups_c = c.chunks_exact(LANES);
    let mut groups_f = f.chunks_exact_mut(LANES);
    let mut groups_a = affine.chunks_exact_mut(LANES);
    let groups_v = svd_v.chunks_exact_mut(LANES);
    for (((cg, fg), ag), vg) in (&mut groups_c)
        .zip(&mut groups_f)
        .zip(&mut groups_a)
        .zip(groups_v)
    {
        let cg: &[Mat3; LANES] = cg.try_into().expect("exact chunk");
        let fg: &mut [Mat3; LANES] = fg.try_into().expect("exact chunk");
        let vg: &mut [Mat3; LANES] = vg.try_into().expect("exact chunk");
        ag.copy_from_slice(&constitutive_lanes(p, cg, fg, vg));
    }
    for ((cr, fr), ar) in groups_c
        .remainder()
        .iter()
        .zip(groups_f.into_remainder())
        .zip(groups_a.into_remainder())
    {
        *ar = constitutive(p, cr, fr);
    }
    (clamped, projected)
}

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
