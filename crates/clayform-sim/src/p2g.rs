//! Particle to grid: the constitutive update that produces each particle's APIC affine term, and
//! the scatter of mass and momentum with quadratic B-spline weights.

use crate::elasticity_fixed_corotated::principal_kirchhoff_stress;
use crate::grid::{Layout, NodesPtr};
use crate::math::{Mat3, Real, Vec3};
use crate::params::Params;
use crate::plasticity_von_mises::{project_singular_values, u_diag_vt};
use crate::svd::{LANES, Svd3, svd3, svd3_lanes_warm};

/// Quadratic B-spline stencil of a particle: base node and the weights along each axis.
#[derive(Clone, Copy, Debug)]
pub struct Stencil {
    /// Lowest node of the 3 × 3 × 3 stencil.
    pub base: [usize; 3],
    /// `fx = x/dx − base` (in cells).
    pub fx: Vec3,
    /// `w[axis][0..3]`.
    pub w: [[Real; 3]; 3],
}

impl Stencil {
    /// The stencil of grid-local position `x` (metres from node 0). The caller keeps `x` inside
    /// `[0.5, size − 1.5) · dx`; a NaN coordinate gives base 0 (float-to-int casts saturate), so
    /// even a blown-up particle indexes inside the grid.
    #[inline(always)]
    pub fn new(x: &Vec3, inv_dx: Real) -> Self {
        let g = x * inv_dx;
        // g ≥ 0.5 in range, so truncation is floor: one instruction, where `floor` is a libm
        // call on baseline x86-64 (measured: 4 % of all instructions of a substep).
        let base = [
            (g.x - 0.5) as usize,
            (g.y - 0.5) as usize,
            (g.z - 0.5) as usize,
        ];
        let fx = Vec3::new(
            g.x - base[0] as Real,
            g.y - base[1] as Real,
            g.z - base[2] as Real,
        );
        let w = [0, 1, 2].map(|a| {
            let f = fx[a];
            [
                0.5 * (1.5 - f) * (1.5 - f),
                0.75 - (f - 1.0) * (f - 1.0),
                0.5 * (f - 0.5) * (f - 0.5),
            ]
        });
        Stencil { base, fx, w }
    }
}

/// Advances the deformation gradient with the particle's velocity gradient `c`
/// (`F ← (I + dt C) F`), projects it onto the yield surface, and returns the APIC affine term
/// `−dt · V_p · 4/dx² · τ + m_p · C` that P2G scatters.
#[inline(always)]
pub fn constitutive(p: &Params, c: &Mat3, f: &mut Mat3) -> Mat3 {
    let trial = (Mat3::identity() + c * p.dt) * *f;
    finish_constitutive(p, c, f, &svd3(&trial))
}

/// The constitutive update from the trial F's SVD: plastic projection of the singular values,
/// the new F, and the affine term with the stress in principal form
/// (`τ = U diag(τ_i) Uᵀ`, see [`principal_kirchhoff_stress`]).
#[inline(always)]
fn finish_constitutive(p: &Params, c: &Mat3, f: &mut Mat3, svd: &Svd3) -> Mat3 {
    let (sig, _) = project_singular_values(&svd.sigma, p.yield_stress, p.lame.mu);
    *f = u_diag_vt(&svd.u, &sig, &svd.v);
    let tau = principal_kirchhoff_stress(&sig, p.lame);
    let k = -p.dt * p.p_vol * 4.0 * p.inv_dx * p.inv_dx;
    u_diag_vt(&svd.u, &(tau * k), &svd.u) + c * p.p_mass
}

/// [`constitutive`] for [`LANES`] particles at once (one batched SVD, warm-started from each
/// particle's previous right rotation `v`, which is updated); the same results to rounding.
#[inline(always)]
pub fn constitutive_lanes(
    p: &Params,
    c: &[Mat3; LANES],
    f: &mut [Mat3; LANES],
    v: &mut [Mat3; LANES],
) -> [Mat3; LANES] {
    let trial: [Mat3; LANES] = std::array::from_fn(|l| (Mat3::identity() + c[l] * p.dt) * f[l]);
    let svd = svd3_lanes_warm(&trial, v);
    std::array::from_fn(|l| {
        v[l] = svd[l].v;
        finish_constitutive(p, &c[l], &mut f[l], &svd[l])
    })
}

/// Scatters the particles `order` (indices into `x`, `v`, `affine`) of one block, in order.
///
/// # Safety
/// As [`scatter`]: no other thread writes the block's stencil nodes concurrently.
pub(crate) unsafe fn scatter_block(
    nodes: NodesPtr,
    layout: &Layout,
    p: &Params,
    x: &[Vec3],
    v: &[Vec3],
    affine: &[Mat3],
    order: &[u32],
) {
    for &i in order {
        let i = i as usize;
        // SAFETY: exclusive per the caller.
        unsafe { scatter(nodes, layout, p, &x[i], &v[i], &affine[i]) };
    }
}

/// Scatters one particle's mass and APIC momentum to its 27 nodes.
///
/// # Safety
/// `nodes` points to the node storage of `layout`, and no other thread writes the particle's
/// stencil nodes concurrently (the colour phases guarantee it).
#[inline(always)]
pub(crate) unsafe fn scatter(
    nodes: NodesPtr,
    layout: &Layout,
    p: &Params,
    x: &Vec3,
    v: &Vec3,
    affine: &Mat3,
) {
    let s = Stencil::new(x, p.inv_dx);
    let o = layout.stencil_offsets(s.base);
    let mv = v * p.p_mass;
    // affine · (x_node − x_p) split by axis: one column of the affine matrix per axis.
    let col = |a: usize, d: usize| affine.column(a) * ((d as Real - s.fx[a]) * p.dx);
    let ax = [col(0, 0), col(0, 1), col(0, 2)];
    let ay = [col(1, 0), col(1, 1), col(1, 2)];
    let az = [col(2, 0), col(2, 1), col(2, 2)];
    for i in 0..3 {
        for j in 0..3 {
            let wij = s.w[0][i] * s.w[1][j];
            let mij = mv + ax[i] + ay[j];
            let oij = o[0][i] + o[1][j];
            for k in 0..3 {
                let weight = wij * s.w[2][k];
                let mom = (mij + az[k]) * weight;
                // SAFETY: in-range stencils index inside the storage; exclusive per the caller.
                let node = unsafe { &mut *nodes.at(oij + o[2][k]) };
                node[0] += mom.x;
                node[1] += mom.y;
                node[2] += mom.z;
                node[3] += weight * p.p_mass;
            }
        }
    }
}
