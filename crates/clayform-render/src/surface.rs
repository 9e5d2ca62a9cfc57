//! The plasticine's surface: a smooth closed iso-surface of the particles' volume fraction.
//!
//! Each particle spreads its volume over a fine grid with a cubic B-spline scaled to the particle
//! spacing (the cube root of a particle's volume), smoothed by one binomial pass per axis, and
//! the surface is the ½ level of that volume
//! fraction. Across a flat face of a uniformly filled body the symmetric kernel turns the step
//! 1 → 0 into a ramp crossing ½ exactly at the face, so flat faces come out where the body ends,
//! half a particle spacing beyond the outermost particles. The mesh is extracted
//! with `fast-surface-nets`; the same field answers inside tests for the occupancy oracle, so the
//! renderer and the oracle agree on what is plasticine.

use clayform_geom::Point;
use fast_surface_nets::ndshape::{RuntimeShape, Shape};
use fast_surface_nets::{SurfaceNetsBuffer, surface_nets};
use rayon::prelude::*;

/// Iso-level of the volume fraction that separates inside from outside.
pub const ISO_LEVEL: f32 = 0.5;

/// A triangle mesh in world metres with unit outward vertex normals.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions (world m).
    pub positions: Vec<[f32; 3]>,
    /// Unit outward normals, one per vertex.
    pub normals: Vec<[f32; 3]>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
}

/// The volume-fraction field of a particle set and its iso-surface.
#[derive(Clone, Debug)]
pub struct Surface {
    origin: [f64; 3],
    cell: f64,
    dims: [usize; 3],
    /// Volume fraction at the nodes, x fastest (`i + nx·(j + ny·k)`).
    field: Vec<f32>,
    /// The 0.5 iso-surface.
    pub mesh: Mesh,
}

/// Particle chunks splatted in parallel.
const SPLAT_CHUNKS: usize = 8;

impl Surface {
    /// The surface of `particles`, each standing for `particle_volume` m³, sampled on a grid of
    /// `cell` metres. No particles give an empty surface.
    pub fn from_particles(particles: &[Point], particle_volume: f64, cell: f64) -> Surface {
        assert!(cell > 0.0 && particle_volume > 0.0);
        if particles.is_empty() {
            return Surface {
                origin: [0.0; 3],
                cell,
                dims: [0; 3],
                field: Vec::new(),
                mesh: Mesh::default(),
            };
        }
        let (lo, hi) = clayform_geom::math::bounds(particles);
        // The kernel: a cubic B-spline scaled to the particle spacing, so that particles on a
        // lattice sum to exactly 1 inside and ½ on a face; it reaches 2 spacings.
        let spacing = particle_volume.cbrt();
        let reach = 2.0 * spacing;
        let pad = (reach / cell).ceil() + 3.0;
        let origin = lo.map(|v| ((v - reach) / cell).floor() * cell - 3.0 * cell);
        let dims: [usize; 3] = std::array::from_fn(|a| {
            ((hi[a] - origin[a]) / cell).ceil() as usize + pad as usize + 1
        });
        let [nx, ny, _] = dims;
        let per = (2.0 * reach / cell).ceil() as usize + 1;
        let splat = |field: &mut Vec<f32>, p: &Point| {
            let mut first = [0usize; 3];
            let mut w = [[0f32; 16]; 3];
            for a in 0..3 {
                let g = (p[a] - origin[a]) / cell;
                let f0 = ((p[a] - reach - origin[a]) / cell).ceil().max(0.0);
                first[a] = f0 as usize;
                for t in 0..per.min(16) {
                    let d = ((first[a] + t) as f64 - g) * cell / spacing;
                    w[a][t] = cubic_bspline(d) as f32;
                }
            }
            let n = per.min(16);
            for k in 0..n {
                for j in 0..n {
                    let wjk = w[1][j] * w[2][k];
                    if wjk == 0.0 {
                        continue;
                    }
                    let row = first[0] + nx * (first[1] + j + ny * (first[2] + k));
                    for i in 0..n {
                        field[row + i] += w[0][i] * wjk;
                    }
                }
            }
        };
        let len = dims.iter().product::<usize>();
        // A fixed number of chunks, each splatted into its own grid and summed in order: the
        // same bits whatever the thread count (a resumed dataset must match byte for byte).
        let chunk = particles.len().div_ceil(SPLAT_CHUNKS).max(1);
        let grids: Vec<Vec<f32>> = particles
            .par_chunks(chunk)
            .map(|ps| {
                let mut f = vec![0f32; len];
                for p in ps {
                    splat(&mut f, p);
                }
                f
            })
            .collect();
        let mut field = vec![0f32; len];
        for g in &grids {
            field.iter_mut().zip(g).for_each(|(x, y)| *x += y);
        }
        // Each particle carries its volume: the sum is the volume fraction.
        let scale = (particle_volume / spacing.powi(3)) as f32;
        field.iter_mut().for_each(|v| *v *= scale);
        // One binomial pass per axis takes out the jitter of the particle sampling (a speckled
        // surface and normals); being symmetric it leaves flat faces where they are.
        for (axis, stride) in [(0, 1), (1, nx), (2, nx * ny)] {
            blur_axis(&mut field, dims, axis, stride);
        }
        let mesh = extract(&field, dims, origin, cell);
        Surface {
            origin,
            cell,
            dims,
            field,
            mesh,
        }
    }

    /// Volume fraction at a world point (trilinear; 0 outside the field's grid).
    pub fn field_at(&self, p: &Point) -> f32 {
        let [nx, ny, nz] = self.dims;
        if nx == 0 {
            return 0.0;
        }
        let g: [f64; 3] = std::array::from_fn(|a| (p[a] - self.origin[a]) / self.cell);
        if (0..3).any(|a| !(g[a] >= 0.0 && g[a] < (self.dims[a] - 1) as f64)) {
            return 0.0;
        }
        let i = g.map(|v| v.floor() as usize);
        let f: [f32; 3] = std::array::from_fn(|a| (g[a] - i[a] as f64) as f32);
        let at = |di: usize, dj: usize, dk: usize| {
            self.field[i[0] + di + nx * (i[1] + dj + ny * (i[2] + dk))]
        };
        debug_assert!(i[2] + 1 < nz);
        let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
        let x00 = lerp(at(0, 0, 0), at(1, 0, 0), f[0]);
        let x10 = lerp(at(0, 1, 0), at(1, 1, 0), f[0]);
        let x01 = lerp(at(0, 0, 1), at(1, 0, 1), f[0]);
        let x11 = lerp(at(0, 1, 1), at(1, 1, 1), f[0]);
        lerp(lerp(x00, x10, f[1]), lerp(x01, x11, f[1]), f[2])
    }

    /// Whether a world point is inside the surface (volume fraction ≥ ½).
    pub fn contains(&self, p: &Point) -> bool {
        self.field_at(p) >= ISO_LEVEL
    }

    /// World bounding box of the field's grid (`None` when empty): nothing is inside beyond it.
    pub fn bounds(&self) -> Option<([f64; 3], [f64; 3])> {
        (self.dims[0] > 0).then(|| {
            let hi =
                std::array::from_fn(|a| self.origin[a] + (self.dims[a] - 1) as f64 * self.cell);
            (self.origin, hi)
        })
    }

    /// Volume enclosed (m³): cells counted by their centre's volume fraction.
    pub fn volume(&self) -> f64 {
        let [nx, ny, nz] = self.dims;
        let mut n = 0usize;
        for k in 0..nz.saturating_sub(1) {
            for j in 0..ny.saturating_sub(1) {
                for i in 0..nx.saturating_sub(1) {
                    let c = Point::new(
                        self.origin[0] + (i as f64 + 0.5) * self.cell,
                        self.origin[1] + (j as f64 + 0.5) * self.cell,
                        self.origin[2] + (k as f64 + 0.5) * self.cell,
                    );
                    n += self.contains(&c) as usize;
                }
            }
        }
        n as f64 * self.cell.powi(3)
    }
}

/// One [1 2 1]/4 pass along `axis` (zero beyond the ends, which the padding keeps empty).
fn blur_axis(field: &mut [f32], dims: [usize; 3], axis: usize, stride: usize) {
    let n = dims[axis];
    let mut line = vec![0f32; n];
    for l in 0..field.len() / n {
        // Index of the line's first node: lines are enumerated over the other two axes.
        let start = match axis {
            0 => l * n,
            1 => (l / dims[0]) * dims[0] * n + l % dims[0],
            _ => l,
        };
        for t in 0..n {
            line[t] = field[start + t * stride];
        }
        for t in 0..n {
            let prev = if t > 0 { line[t - 1] } else { 0.0 };
            let next = if t + 1 < n { line[t + 1] } else { 0.0 };
            field[start + t * stride] = 0.25 * prev + 0.5 * line[t] + 0.25 * next;
        }
    }
}

/// The cubic B-spline of unit knot spacing (support |d| < 2).
fn cubic_bspline(d: f64) -> f64 {
    let d = d.abs();
    if d < 1.0 {
        2.0 / 3.0 - d * d + 0.5 * d * d * d
    } else if d < 2.0 {
        (2.0 - d).powi(3) / 6.0
    } else {
        0.0
    }
}

fn extract(field: &[f32], dims: [usize; 3], origin: [f64; 3], cell: f64) -> Mesh {
    let shape = RuntimeShape::<u32, 3>::new(dims.map(|d| d as u32));
    debug_assert_eq!(shape.size() as usize, field.len());
    // Negative inside, as the mesher expects; the field is stored in its x-fastest order.
    let sdf: Vec<f32> = field.iter().map(|&v| ISO_LEVEL - v).collect();
    let mut buf = SurfaceNetsBuffer::default();
    surface_nets(&sdf, &shape, [0; 3], dims.map(|d| d as u32 - 1), &mut buf);
    let positions = buf
        .positions
        .iter()
        .map(|p| std::array::from_fn(|a| (origin[a] + p[a] as f64 * cell) as f32))
        .collect();
    let normals = buf
        .normals
        .iter()
        .map(|n| {
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            if len > 0.0 {
                n.map(|c| c / len)
            } else {
                [0.0, 0.0, 1.0]
            }
        })
        .collect();
    let triangles = buf
        .indices
        .chunks_exact(3)
        .map(|t| [t[0], t[1], t[2]])
        .collect();
    Mesh {
        positions,
        normals,
        triangles,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Lattice points of spacing `s` filling the box `[lo, hi)`.
    pub(crate) fn lattice_box(lo: [f64; 3], hi: [f64; 3], s: f64) -> Vec<Point> {
        let n: [usize; 3] = std::array::from_fn(|a| ((hi[a] - lo[a]) / s).round() as usize);
        let mut v = Vec::new();
        for i in 0..n[0] {
            for j in 0..n[1] {
                for k in 0..n[2] {
                    v.push(Point::new(
                        lo[0] + (i as f64 + 0.5) * s,
                        lo[1] + (j as f64 + 0.5) * s,
                        lo[2] + (k as f64 + 0.5) * s,
                    ));
                }
            }
        }
        v
    }

    #[test]
    fn box_faces_where_the_body_ends_and_volume_kept() {
        let s = 0.0015;
        let (lo, hi) = ([-0.03, -0.03, 0.0], [0.03, 0.03, 0.021]);
        let pts = lattice_box(lo, hi, s);
        let surf = Surface::from_particles(&pts, s * s * s, 0.001);
        // Along the vertical line through the centre the field crosses ½ at the top face.
        let f = |z: f64| surf.field_at(&Point::new(0.0, 0.0, z));
        assert!(f(0.010) > 0.99 && f(0.024) < 0.01);
        assert!(
            f(0.0205) > 0.5 && f(0.0215) < 0.5,
            "{} {}",
            f(0.0205),
            f(0.0215)
        );
        // Corners are rounded, so the volume is a little less than the box's.
        let v = 0.06 * 0.06 * 0.021;
        let got = surf.volume();
        assert!(got < v && got > 0.97 * v, "{got} vs {v}");
        // Every vertex lies on the ½ level and normals point away from the centre.
        for (p, n) in surf.mesh.positions.iter().zip(&surf.mesh.normals) {
            let c = Point::new(p[0] as f64, p[1] as f64, p[2] as f64);
            assert!((surf.field_at(&c) - 0.5).abs() < 0.12, "{c:?}");
            let out = c - Point::new(0.0, 0.0, 0.0105);
            assert!(
                out.dot(&nalgebra::Vector3::new(
                    n[0] as f64,
                    n[1] as f64,
                    n[2] as f64
                )) > 0.0
            );
        }
    }

    #[test]
    fn empty_is_empty() {
        let s = Surface::from_particles(&[], 1e-9, 0.001);
        assert!(s.mesh.triangles.is_empty() && !s.contains(&Point::origin()));
        assert!(s.bounds().is_none());
    }
}
