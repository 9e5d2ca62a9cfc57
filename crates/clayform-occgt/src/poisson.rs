//! Poisson surface reconstruction on a regular grid (stage 6b; Kazhdan, Bolitho & Hoppe 2006,
//! without the octree): the oriented samples splat −n (the gradient of an indicator that is 1
//! inside) onto the grid's edges, the indicator χ is the least-squares fit of its forward
//! differences to that field — the 7-point Poisson equation GᵀG χ = GᵀV with χ = 0 on the
//! grid's boundary — solved by conjugate gradients, coarse grid first. The surface is χ's level
//! at the samples' mean value.

use clayform_geom::{Point, Vector};
use fast_surface_nets::ndshape::RuntimeShape;
use fast_surface_nets::{SurfaceNetsBuffer, surface_nets};

/// An indicator function on a grid and its iso-level.
#[derive(Clone, Debug)]
pub struct Implicit {
    origin: [f64; 3],
    cell: f64,
    dims: [usize; 3],
    /// χ at the nodes, x fastest.
    chi: Vec<f64>,
    /// The surface's level.
    pub iso: f64,
    /// Conjugate-gradient iterations used (all levels).
    pub iterations: usize,
}

/// Parameters of a reconstruction.
#[derive(Clone, Copy, Debug)]
pub struct PoissonParams {
    /// Grid cell (m).
    pub cell: f64,
    /// A point the node lattice passes through (align it with the occupancy voxel centres).
    pub anchor: [f64; 3],
    /// Empty cells around the samples' bounding box.
    pub margin: usize,
    /// CG iterations per level, at most.
    pub iterations: usize,
    /// Relative residual to stop at.
    pub tolerance: f64,
}

impl Implicit {
    /// Reconstructs from samples with unit outward `normals`, each standing for `areas[i]` m².
    /// `None` for fewer than 4 samples.
    pub fn reconstruct(
        points: &[Point],
        normals: &[Vector],
        areas: &[f64],
        params: &PoissonParams,
    ) -> Option<Implicit> {
        if points.len() < 4 {
            return None;
        }
        let h = params.cell;
        let (lo, hi) = clayform_geom::math::bounds(points);
        let m = params.margin as f64;
        let origin: [f64; 3] = std::array::from_fn(|a| {
            params.anchor[a] + ((lo[a] - m * h - params.anchor[a]) / h).floor() * h
        });
        let dims: [usize; 3] =
            std::array::from_fn(|a| ((hi[a] + m * h - origin[a]) / h).ceil() as usize + 1);
        let fine = Grid {
            origin,
            cell: h,
            dims,
        };
        let b = fine.rhs(points, normals, areas);
        // Coarse-to-fine: the half-resolution solution, interpolated, starts the fine solve.
        let mut iterations = 0;
        let start = if dims.iter().all(|&d| d >= 16) {
            let coarse = Grid {
                origin,
                cell: 2.0 * h,
                dims: dims.map(|d| d.div_ceil(2) + 1),
            };
            let bc = coarse.rhs(points, normals, areas);
            let (xc, it) = coarse.solve(&bc, None, params);
            iterations += it;
            Some(fine.prolong(&coarse, &xc))
        } else {
            None
        };
        let (chi, it) = fine.solve(&b, start, params);
        iterations += it;
        let mut imp = Implicit {
            origin,
            cell: h,
            dims,
            chi,
            iso: 0.0,
            iterations,
        };
        imp.iso = points.iter().map(|p| imp.value(p)).sum::<f64>() / points.len() as f64;
        Some(imp)
    }

    /// χ at a world point (trilinear; 0 outside the grid).
    pub fn value(&self, p: &Point) -> f64 {
        let [nx, ny, _] = self.dims;
        let g: [f64; 3] = std::array::from_fn(|a| (p[a] - self.origin[a]) / self.cell);
        if (0..3).any(|a| !(g[a] >= 0.0 && g[a] < (self.dims[a] - 1) as f64)) {
            return 0.0;
        }
        let i = g.map(|v| v.floor() as usize);
        let f: [f64; 3] = std::array::from_fn(|a| g[a] - i[a] as f64);
        let at = |di, dj, dk| self.chi[i[0] + di + nx * (i[1] + dj + ny * (i[2] + dk))];
        trilinear(f, at)
    }

    /// Whether a world point is inside the reconstructed surface.
    pub fn contains(&self, p: &Point) -> bool {
        self.value(p) > self.iso
    }

    /// World bounding box of the grid.
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let hi = std::array::from_fn(|a| self.origin[a] + (self.dims[a] - 1) as f64 * self.cell);
        (self.origin, hi)
    }

    /// Grid cell (m).
    pub fn cell(&self) -> f64 {
        self.cell
    }

    /// The iso-surface as a triangle mesh (world vertices, triangles).
    pub fn mesh(&self) -> (Vec<Point>, Vec<[u32; 3]>) {
        let shape = RuntimeShape::<u32, 3>::new(self.dims.map(|d| d as u32));
        let sdf: Vec<f32> = self.chi.iter().map(|&c| (self.iso - c) as f32).collect();
        let mut buf = SurfaceNetsBuffer::default();
        surface_nets(
            &sdf,
            &shape,
            [0; 3],
            self.dims.map(|d| d as u32 - 1),
            &mut buf,
        );
        let v = buf
            .positions
            .iter()
            .map(|q| {
                Point::new(
                    self.origin[0] + q[0] as f64 * self.cell,
                    self.origin[1] + q[1] as f64 * self.cell,
                    self.origin[2] + q[2] as f64 * self.cell,
                )
            })
            .collect();
        let t = buf
            .indices
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect();
        (v, t)
    }
}

/// Trilinear blend of the eight corners `at(di, dj, dk)` of a cell at fractions `f`.
fn trilinear(f: [f64; 3], at: impl Fn(usize, usize, usize) -> f64) -> f64 {
    let l = |a: f64, b: f64, t: f64| a + (b - a) * t;
    let x00 = l(at(0, 0, 0), at(1, 0, 0), f[0]);
    let x10 = l(at(0, 1, 0), at(1, 1, 0), f[0]);
    let x01 = l(at(0, 0, 1), at(1, 0, 1), f[0]);
    let x11 = l(at(0, 1, 1), at(1, 1, 1), f[0]);
    l(l(x00, x10, f[1]), l(x01, x11, f[1]), f[2])
}

struct Grid {
    origin: [f64; 3],
    cell: f64,
    dims: [usize; 3],
}

impl Grid {
    fn len(&self) -> usize {
        self.dims.iter().product()
    }

    fn idx(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    /// GᵀV for the splatted field V = −n·area/h³ on the edges.
    fn rhs(&self, points: &[Point], normals: &[Vector], areas: &[f64]) -> Vec<f64> {
        let h = self.cell;
        let n = self.len();
        // Edge field per axis, stored at the edge's lower node.
        let mut v = [vec![0f64; n], vec![0f64; n], vec![0f64; n]];
        let scale = 1.0 / (h * h * h);
        for ((p, nrm), &area) in points.iter().zip(normals).zip(areas) {
            for axis in 0..3 {
                // Edges of this axis sit half a cell along it.
                let g: [f64; 3] = std::array::from_fn(|a| {
                    (p[a] - self.origin[a]) / h - if a == axis { 0.5 } else { 0.0 }
                });
                let base = g.map(|x| x.floor());
                if (0..3).any(|a| base[a] < 0.0 || base[a] as usize + 1 >= self.dims[a]) {
                    continue;
                }
                let f: [f64; 3] = std::array::from_fn(|a| g[a] - base[a]);
                let b = base.map(|x| x as usize);
                let val = -nrm[axis] * area * scale;
                for dk in 0..2 {
                    for dj in 0..2 {
                        for di in 0..2 {
                            let w = (if di == 0 { 1.0 - f[0] } else { f[0] })
                                * (if dj == 0 { 1.0 - f[1] } else { f[1] })
                                * (if dk == 0 { 1.0 - f[2] } else { f[2] });
                            v[axis][self.idx(b[0] + di, b[1] + dj, b[2] + dk)] += w * val;
                        }
                    }
                }
            }
        }
        // (GᵀV)[node] = Σ_axis (V(node − ½) − V(node + ½)) / h.
        let mut out = vec![0f64; n];
        let strides = [1, self.dims[0], self.dims[0] * self.dims[1]];
        for k in 0..self.dims[2] {
            for j in 0..self.dims[1] {
                for i in 0..self.dims[0] {
                    let c = [i, j, k];
                    let l = self.idx(i, j, k);
                    let mut s = 0.0;
                    for axis in 0..3 {
                        let up = if c[axis] + 1 < self.dims[axis] {
                            v[axis][l]
                        } else {
                            0.0
                        };
                        let down = if c[axis] > 0 {
                            v[axis][l - strides[axis]]
                        } else {
                            0.0
                        };
                        s += (down - up) / h;
                    }
                    out[l] = s;
                }
            }
        }
        out
    }

    fn interior(&self, l: usize) -> bool {
        let [nx, ny, nz] = self.dims;
        let (i, j, k) = (l % nx, (l / nx) % ny, l / (nx * ny));
        i > 0 && j > 0 && k > 0 && i + 1 < nx && j + 1 < ny && k + 1 < nz
    }

    /// y = A x on the interior (A = GᵀG = (6x − Σ neighbours)/h²); boundary rows are zero.
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        let [nx, ny, nz] = self.dims;
        let (sy, sz) = (nx, nx * ny);
        let inv = 1.0 / (self.cell * self.cell);
        y.iter_mut().for_each(|v| *v = 0.0);
        for k in 1..nz - 1 {
            for j in 1..ny - 1 {
                let row = nx * (j + ny * k);
                for i in 1..nx - 1 {
                    let l = row + i;
                    y[l] = (6.0 * x[l]
                        - x[l - 1]
                        - x[l + 1]
                        - x[l - sy]
                        - x[l + sy]
                        - x[l - sz]
                        - x[l + sz])
                        * inv;
                }
            }
        }
    }

    /// Conjugate gradients on the interior nodes (χ = 0 on the boundary).
    fn solve(&self, b: &[f64], start: Option<Vec<f64>>, p: &PoissonParams) -> (Vec<f64>, usize) {
        let n = self.len();
        if self.dims.iter().any(|&d| d < 3) {
            return (vec![0.0; n], 0);
        }
        let mask: Vec<bool> = (0..n).map(|l| self.interior(l)).collect();
        let mut x = start.unwrap_or_else(|| vec![0.0; n]);
        for (xv, &m) in x.iter_mut().zip(&mask) {
            if !m {
                *xv = 0.0;
            }
        }
        let mut ax = vec![0.0; n];
        self.apply(&x, &mut ax);
        let mut r: Vec<f64> = (0..n)
            .map(|l| if mask[l] { b[l] - ax[l] } else { 0.0 })
            .collect();
        let bnorm = (0..n)
            .filter(|&l| mask[l])
            .map(|l| b[l] * b[l])
            .sum::<f64>()
            .sqrt();
        if bnorm == 0.0 {
            return (x, 0);
        }
        let mut d = r.clone();
        let mut rr: f64 = r.iter().map(|v| v * v).sum();
        let mut q = vec![0.0; n];
        let mut it = 0;
        while it < p.iterations && rr.sqrt() > p.tolerance * bnorm {
            self.apply(&d, &mut q);
            let dq: f64 = d.iter().zip(&q).map(|(a, b)| a * b).sum();
            if dq <= 0.0 {
                break;
            }
            let alpha = rr / dq;
            for l in 0..n {
                x[l] += alpha * d[l];
                r[l] -= alpha * q[l];
            }
            let rr_new: f64 = r.iter().map(|v| v * v).sum();
            let beta = rr_new / rr;
            rr = rr_new;
            for l in 0..n {
                d[l] = r[l] + beta * d[l];
            }
            it += 1;
        }
        (x, it)
    }

    /// Trilinear interpolation of a coarse solution onto this grid's nodes.
    fn prolong(&self, coarse: &Grid, xc: &[f64]) -> Vec<f64> {
        let [cx, cy, _] = coarse.dims;
        let mut out = vec![0.0; self.len()];
        for k in 0..self.dims[2] {
            for j in 0..self.dims[1] {
                for i in 0..self.dims[0] {
                    let g = [i as f64 * 0.5, j as f64 * 0.5, k as f64 * 0.5];
                    let b = g.map(|v| v.floor() as usize);
                    if (0..3).any(|a| b[a] + 1 >= coarse.dims[a]) {
                        continue;
                    }
                    let f: [f64; 3] = std::array::from_fn(|a| g[a] - b[a] as f64);
                    let at = |di: usize, dj: usize, dk: usize| {
                        xc[b[0] + di + cx * (b[1] + dj + cy * (b[2] + dk))]
                    };
                    out[self.idx(i, j, k)] = trilinear(f, at);
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on a sphere with their outward normals (a Fibonacci lattice).
    fn sphere(c: Point, r: f64, n: usize) -> (Vec<Point>, Vec<Vector>, Vec<f64>) {
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let mut p = Vec::new();
        let mut nrm = Vec::new();
        for i in 0..n {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let rho = (1.0 - z * z).sqrt();
            let t = golden * i as f64;
            let d = Vector::new(rho * t.cos(), rho * t.sin(), z);
            p.push(c + d * r);
            nrm.push(d);
        }
        let area = 4.0 * std::f64::consts::PI * r * r / n as f64;
        (p, nrm, vec![area; n])
    }

    #[test]
    fn sphere_reconstructs_to_its_radius() {
        let c = Point::new(0.003, -0.002, 0.03);
        let r = 0.02;
        let (p, n, a) = sphere(c, r, 4000);
        let params = PoissonParams {
            cell: 0.002,
            anchor: [0.001; 3],
            margin: 4,
            iterations: 400,
            tolerance: 1e-7,
        };
        let imp = Implicit::reconstruct(&p, &n, &a, &params).unwrap();
        // Along many directions the surface crossing is within a third of a cell of r.
        for i in 0..50 {
            let d = n[i * 80];
            let mut t = 0.0;
            while imp.contains(&(c + d * t)) {
                t += 1e-4;
            }
            assert!((t - r).abs() < 0.0007, "direction {i}: crossing at {t}");
        }
        let (verts, tris) = imp.mesh();
        assert!(!tris.is_empty());
        let worst = verts
            .iter()
            .map(|v| ((v - c).norm() - r).abs())
            .fold(0.0, f64::max);
        assert!(worst < 0.001, "{worst}");
    }
}
