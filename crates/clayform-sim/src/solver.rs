//! The MLS-MPM time stepper: particle state, the substep pipeline and its parallel schedule.
//!
//! One substep:
//! 1. bin particles by stencil block (stable counting sort: deterministic order);
//! 2. P2G, in 8 colour phases, blocks of one colour in parallel, particles of a block in index
//!    order (see [`crate::grid`]);
//! 3. grid update of the blocks holding mass, in parallel;
//! 4. G2P, advection and the next substep's constitutive update, fused, in parallel over
//!    particles; then the touched blocks are cleared.
//!
//! All buffers are allocated at construction: the substep loop does not touch the heap.

use rayon::prelude::*;

use crate::grid::{B3, Grid, Layout, NodesPtr};
use crate::grid_update::{FingerSubstep, update_block};
use crate::math::{Mat3, Real, Vec3};
use crate::p2g::{Stencil, constitutive, scatter_block};
use crate::params::Params;
use crate::scene::Scene;

/// Deepest a particle may end a substep inside a finger, in grid cells.
///
/// PlasticineLab couples the fingers only at grid nodes. With a finger radius of about three
/// cells (both checked-in scenes) that lets material flow up to 0.6 cells into the rounded tips
/// while a grip squeezes (measured on `robocraft`, rz = 0.6). A particle that ends a substep
/// deeper than this is moved back along the finger's normal to this depth; its velocity, which
/// the grid already set, is kept. `Counters::projected` counts these corrections.
pub const MAX_PENETRATION: Real = 0.25;

/// Particles per parallel work item in the per-particle passes.
const PARTICLE_CHUNK: usize = 512;

/// Particle state (grid-local positions: metres from grid node 0).
#[derive(Clone, Debug, Default)]
pub struct Particles {
    /// Positions (grid-local m).
    pub x: Vec<Vec3>,
    /// Velocities (m/s).
    pub v: Vec<Vec3>,
    /// APIC velocity-gradient matrices.
    pub c: Vec<Mat3>,
    /// Deformation gradients (after plastic projection).
    pub f: Vec<Mat3>,
}

/// Counters of a run (what `summary.json` reports).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counters {
    /// Substeps taken.
    pub substeps: u64,
    /// Particle positions clamped into the stencil range (0 in a healthy run: the boundary band
    /// stops material well before).
    pub clamped: u64,
    /// Particle positions pushed back out of a finger (see [`MAX_PENETRATION`]).
    pub projected: u64,
    /// Wall-clock seconds spent in each stage of the substep, in the order of [`STAGES`]
    /// (six clock reads per substep: negligible next to the work).
    pub stage_seconds: [f64; 5],
}

/// Names of the substep's stages, for [`Counters::stage_seconds`].
pub const STAGES: [&str; 5] = ["bin", "p2g", "grid_update", "g2p", "clear"];

/// The MPM state and scratch buffers.
#[derive(Clone)]
pub struct Solver {
    /// Derived constants.
    pub params: Params,
    /// Particle state.
    pub particles: Particles,
    /// Counters.
    pub counters: Counters,
    grid: Grid,
    affine: Vec<Mat3>,
    /// Right rotation of each particle's last SVD: the warm start of the next.
    svd_v: Vec<Mat3>,
    block_of: Vec<u32>,
    order: Vec<u32>,
    block_start: Vec<u32>,
    colour_blocks: [Vec<u32>; 8],
    active: Vec<u32>,
    active_flag: Vec<bool>,
    clamped: Vec<u32>,
    projected: Vec<u32>,
}

impl Solver {
    /// A solver for `scene` with particles at grid-local `positions`, at rest.
    pub fn new(scene: &Scene, positions: Vec<Vec3>) -> Self {
        let params = Params::new(scene);
        let n = positions.len();
        let grid = Grid::new(params.size);
        let nb = grid.layout.num_blocks();
        let mut s = Solver {
            params,
            particles: Particles {
                x: positions,
                v: vec![Vec3::zeros(); n],
                c: vec![Mat3::zeros(); n],
                f: vec![Mat3::identity(); n],
            },
            counters: Counters::default(),
            grid,
            affine: vec![Mat3::zeros(); n],
            svd_v: vec![Mat3::identity(); n],
            block_of: vec![0; n],
            order: vec![0; n],
            block_start: vec![0; nb + 1],
            colour_blocks: std::array::from_fn(|_| Vec::with_capacity(nb)),
            active: Vec::with_capacity(nb),
            active_flag: vec![false; nb],
            clamped: vec![0; n.div_ceil(PARTICLE_CHUNK)],
            projected: vec![0; n.div_ceil(PARTICLE_CHUNK)],
        };
        // The first P2G's constitutive update (PlasticineLab computes it inside P2G; here it
        // runs at the end of the previous G2P, and for the first substep, now).
        let Particles { c, f, .. } = &mut s.particles;
        for i in 0..n {
            s.affine[i] = constitutive(&s.params, &c[i], &mut f[i]);
        }
        s.positions_changed();
        s
    }

    /// Advances one substep with the fingers as given.
    pub fn substep(&mut self, fingers: &[FingerSubstep]) {
        let t0 = std::time::Instant::now();
        self.bin();
        let t1 = std::time::Instant::now();
        self.p2g();
        let t2 = std::time::Instant::now();
        self.grid_update(fingers);
        let t3 = std::time::Instant::now();
        self.g2p(fingers);
        let t4 = std::time::Instant::now();
        self.clear();
        let t5 = std::time::Instant::now();
        let times = [t0, t1, t2, t3, t4, t5];
        for (k, w) in times.windows(2).enumerate() {
            self.counters.stage_seconds[k] += (w[1] - w[0]).as_secs_f64();
        }
        self.counters.substeps += 1;
    }

    /// Recomputes the particles' blocks after positions were edited from outside (G2P keeps
    /// them current otherwise).
    pub fn positions_changed(&mut self) {
        let layout = self.grid.layout;
        let inv_dx = self.params.inv_dx;
        for (b, x) in self.block_of.iter_mut().zip(&self.particles.x) {
            *b = layout.block_of_base(Stencil::new(x, inv_dx).base);
        }
    }

    fn bin(&mut self) {
        let layout = self.grid.layout;
        let nb = layout.num_blocks();
        let counts = &mut self.block_start;
        counts.iter_mut().for_each(|c| *c = 0);
        for &b in &self.block_of {
            counts[b as usize + 1] += 1;
        }
        for i in 0..nb {
            counts[i + 1] += counts[i];
        }
        // Stable scatter into `order`, using block_start as the running cursors.
        for (i, &b) in self.block_of.iter().enumerate() {
            let slot = &mut counts[b as usize];
            self.order[*slot as usize] = i as u32;
            *slot += 1;
        }
        // Now counts[b] = end of block b; shift back to starts.
        for i in (1..=nb).rev() {
            counts[i] = counts[i - 1];
        }
        counts[0] = 0;
        for list in &mut self.colour_blocks {
            list.clear();
        }
        self.active.clear();
        for b in 0..nb {
            if counts[b + 1] == counts[b] {
                continue;
            }
            let bc = layout.block_coords(b);
            self.colour_blocks[Layout::colour(bc)].push(b as u32);
            // The stencils of block b reach blocks b .. b + 1 along each axis.
            for di in 0..2 {
                for dj in 0..2 {
                    for dk in 0..2 {
                        let nbc = [bc[0] + di, bc[1] + dj, bc[2] + dk];
                        if (0..3).all(|a| nbc[a] < layout.blocks[a]) {
                            let l = layout.block_index(nbc);
                            if !self.active_flag[l] {
                                self.active_flag[l] = true;
                                self.active.push(l as u32);
                            }
                        }
                    }
                }
            }
        }
    }

    fn p2g(&mut self) {
        let p = self.params;
        let layout = self.grid.layout;
        let nodes = NodesPtr::new(&mut self.grid.nodes);
        let (x, v, affine) = (&self.particles.x, &self.particles.v, &self.affine);
        let (order, start) = (&self.order, &self.block_start);
        for list in &self.colour_blocks {
            list.par_iter().for_each(|&b| {
                let (lo, hi) = (start[b as usize] as usize, start[b as usize + 1] as usize);
                // SAFETY: blocks of one colour write disjoint nodes (grid module docs).
                unsafe { scatter_block(nodes, &layout, &p, x, v, affine, &order[lo..hi]) };
            });
        }
    }

    fn grid_update(&mut self, fingers: &[FingerSubstep]) {
        let p = self.params;
        let layout = self.grid.layout;
        let nodes = NodesPtr::new(&mut self.grid.nodes);
        self.active.par_iter().for_each(|&b| {
            let b = b as usize;
            // SAFETY: each active block appears once in the list; blocks are disjoint slices.
            let block = unsafe { std::slice::from_raw_parts_mut(nodes.at(b * B3), B3) };
            update_block(block, layout.block_coords(b), &layout, &p, fingers);
        });
    }

    fn g2p(&mut self, fingers: &[FingerSubstep]) {
        let p = self.params;
        // The fingers where the substep leaves them.
        let mut ends = [crate::collider_capsule::Capsule {
            centre: Vec3::zeros(),
            radius: 0.0,
            half_height: 0.0,
        }; 2];
        let n_fingers = fingers.len().min(2);
        for (e, f) in ends.iter_mut().zip(fingers) {
            *e = f.capsule;
            e.centre += f.velocity * p.dt;
        }
        let ends = &ends[..n_fingers];
        let max_depth = MAX_PENETRATION * p.dx;
        let layout = self.grid.layout;
        let nodes = &self.grid.nodes;
        let lo = 0.5 * p.dx;
        let hi = [0, 1, 2].map(|a| (p.size[a] as Real - 1.5) * p.dx * (1.0 - 4.0 * Real::EPSILON));
        let ctx = crate::g2p::AdvanceContext {
            p,
            layout,
            nodes,
            ends,
            max_depth,
            lo,
            hi,
        };
        let Particles { x, v, c, f } = &mut self.particles;
        (
            x.par_chunks_mut(PARTICLE_CHUNK),
            v.par_chunks_mut(PARTICLE_CHUNK),
            c.par_chunks_mut(PARTICLE_CHUNK),
            f.par_chunks_mut(PARTICLE_CHUNK),
            self.affine.par_chunks_mut(PARTICLE_CHUNK),
            self.svd_v.par_chunks_mut(PARTICLE_CHUNK),
            self.block_of.par_chunks_mut(PARTICLE_CHUNK),
            self.clamped.par_iter_mut(),
            self.projected.par_iter_mut(),
        )
            .into_par_iter()
            .for_each(|(x, v, c, f, affine, svd_v, block, clamped, projected)| {
                let chunk = crate::g2p::ParticleChunk {
                    x,
                    v,
                    c,
                    f,
                    affine,
                    svd_v,
                    block,
                };
                (*clamped, *projected) = crate::g2p::advance_chunk(&ctx, chunk);
            });
        self.counters.clamped += self.clamped.iter().map(|&c| c as u64).sum::<u64>();
        self.counters.projected += self.projected.iter().map(|&c| c as u64).sum::<u64>();
    }

    fn clear(&mut self) {
        let nodes = NodesPtr::new(&mut self.grid.nodes);
        self.active.par_iter().for_each(|&b| {
            // SAFETY: as in grid_update.
            let block = unsafe { std::slice::from_raw_parts_mut(nodes.at(b as usize * B3), B3) };
            block.fill([0.0; 4]);
        });
        for &b in &self.active {
            self.active_flag[b as usize] = false;
        }
    }

    /// Total particle mass (kg), in f64.
    pub fn total_mass(&self) -> f64 {
        self.particles.x.len() as f64 * self.params.p_mass as f64
    }

    /// Total linear momentum (kg·m/s), in f64.
    pub fn momentum(&self) -> [f64; 3] {
        let m = self.params.p_mass as f64;
        let mut s = [0.0f64; 3];
        for v in &self.particles.v {
            for a in 0..3 {
                s[a] += m * v[a] as f64;
            }
        }
        s
    }

    /// Runs P2G alone on the current state and returns the grid's total mass (for tests of the
    /// transfer's partition of unity).
    pub fn scattered_mass(&mut self) -> f64 {
        self.bin();
        self.p2g();
        let m = self.grid.total_mass();
        self.clear();
        m
    }
}
