//! Dense voxel grids indexed `[x][y][z]`.
//!
//! A [`GridSpec`] fixes the grid's min corner, voxel edge and size; voxel `(i, j, k)` covers
//! `origin + [i, i+1) × voxel` along each axis and its centre is at `origin + (i + ½) voxel`.
//! Data is stored x-major, z fastest (`((i·ny) + j)·nz + k`), the layout numpy gives a
//! C-ordered `[nx, ny, nz]` array.

use crate::error::{GeomError, Result};
use crate::math::{Point, Real, Vector};

/// Geometry of a voxel grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridSpec {
    /// Min corner of voxel `(0, 0, 0)` (world metres).
    pub origin: Point,
    /// Voxel edge length (metres).
    pub voxel: Real,
    /// Number of voxels along x, y, z.
    pub dims: [usize; 3],
}

/// The occupancy grid's size in voxels (x, y, z): [`GridSpec::occupancy`]'s `dims`.
pub const OCCUPANCY_DIMS: [usize; 3] = [100, 100, 40];

/// The classes of a semantic occupancy grid (the oracle's, the RGB-D pipeline's and the
/// occupancy network's): one byte per voxel.
pub mod class {
    /// Nothing.
    pub const EMPTY: u8 = 0;
    /// Inside the plasticine.
    pub const PLASTICINE: u8 = 1;
    /// Inside a finger.
    pub const GRIPPER: u8 = 2;
    /// The operating plane's layer.
    pub const PLANE: u8 = 3;
    /// Not scored in training.
    pub const IGNORE: u8 = 255;
}

impl GridSpec {
    /// The occupancy grid of the paper (docs/ARCHITECTURE.md): x, y ∈ [-0.10, 0.10] m, z ∈ [-0.01, 0.07] m,
    /// 2 mm voxels, 100 × 100 × 40; the operating plane z = 0 is the bottom face of z index 5.
    pub fn occupancy() -> Self {
        GridSpec {
            origin: Point::new(-0.10, -0.10, -0.01),
            voxel: 0.002,
            dims: OCCUPANCY_DIMS,
        }
    }

    /// A grid spec, checked: positive finite voxel and non-zero dims.
    pub fn new(origin: Point, voxel: Real, dims: [usize; 3]) -> Result<Self> {
        if !(voxel.is_finite() && voxel > 0.0) {
            return Err(GeomError::Invalid(format!(
                "voxel size {voxel} is not positive"
            )));
        }
        if dims.contains(&0) {
            return Err(GeomError::Invalid(format!(
                "grid dims {dims:?} contain a zero"
            )));
        }
        if !origin.coords.iter().all(|c| c.is_finite()) {
            return Err(GeomError::Invalid("grid origin is not finite".into()));
        }
        Ok(GridSpec {
            origin,
            voxel,
            dims,
        })
    }

    /// The whole voxels of edge `voxel` that fit in the box `lo..hi` from `lo` on (at least one
    /// per axis; a box an exact multiple of `voxel` long is filled despite rounding).
    pub fn covering(lo: [Real; 3], hi: [Real; 3], voxel: Real) -> Result<Self> {
        let dims =
            std::array::from_fn(|a| (((hi[a] - lo[a]) / voxel + 1e-9).floor() as usize).max(1));
        GridSpec::new(Point::from(lo), voxel, dims)
    }

    /// Every voxel centre, in storage order (x-major, z fastest): a cell-centred lattice.
    pub fn centres(&self) -> impl Iterator<Item = Point> + '_ {
        (0..self.len()).map(|l| self.centre(self.unlinear(l)))
    }

    /// Number of voxels.
    pub fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// Whether the grid has no voxels (never, for a checked spec).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Max corner of the grid.
    pub fn max_corner(&self) -> Point {
        self.origin
            + Vector::new(
                self.dims[0] as Real,
                self.dims[1] as Real,
                self.dims[2] as Real,
            ) * self.voxel
    }

    /// Linear index of voxel `(i, j, k)`.
    #[inline]
    pub fn linear(&self, [i, j, k]: [usize; 3]) -> usize {
        (i * self.dims[1] + j) * self.dims[2] + k
    }

    /// Voxel `(i, j, k)` of a linear index.
    #[inline]
    pub fn unlinear(&self, l: usize) -> [usize; 3] {
        let k = l % self.dims[2];
        let ij = l / self.dims[2];
        [ij / self.dims[1], ij % self.dims[1], k]
    }

    /// The (possibly out-of-range) integer voxel coordinates containing `p`.
    #[inline]
    pub fn cell_of(&self, p: &Point) -> [i64; 3] {
        let q = (p - self.origin) / self.voxel;
        [q.x.floor() as i64, q.y.floor() as i64, q.z.floor() as i64]
    }

    /// The voxel containing `p`, or `None` outside the grid.
    #[inline]
    pub fn index_of(&self, p: &Point) -> Option<[usize; 3]> {
        let c = self.cell_of(p);
        let inside = (0..3).all(|a| c[a] >= 0 && (c[a] as usize) < self.dims[a]);
        inside.then(|| [c[0] as usize, c[1] as usize, c[2] as usize])
    }

    /// Centre of voxel `(i, j, k)`.
    #[inline]
    pub fn centre(&self, [i, j, k]: [usize; 3]) -> Point {
        self.origin + Vector::new(i as Real + 0.5, j as Real + 0.5, k as Real + 0.5) * self.voxel
    }

    /// Calls `f` with the linear index of every voxel whose centre lies inside `capsule`
    /// (only the voxels of its bounding box are tested).
    pub fn for_each_inside(&self, capsule: &crate::Capsule, mut f: impl FnMut(usize)) {
        let (a, b, r) = (capsule.a, capsule.b, capsule.radius);
        let lo = self.cell_of(&Point::new(
            a.x.min(b.x) - r,
            a.y.min(b.y) - r,
            a.z.min(b.z) - r,
        ));
        let hi = self.cell_of(&Point::new(
            a.x.max(b.x) + r,
            a.y.max(b.y) + r,
            a.z.max(b.z) + r,
        ));
        let range = |d: usize| {
            let n = self.dims[d] as i64;
            lo[d].clamp(0, n) as usize..(hi[d] + 1).clamp(0, n) as usize
        };
        for i in range(0) {
            for j in range(1) {
                for k in range(2) {
                    if capsule.contains(&self.centre([i, j, k])) {
                        f(self.linear([i, j, k]));
                    }
                }
            }
        }
    }
}

/// A dense voxel grid of `T`.
#[derive(Clone, Debug, PartialEq)]
pub struct VoxelGrid<T> {
    /// Geometry of the grid.
    pub spec: GridSpec,
    /// Values, x-major, z fastest.
    pub data: Vec<T>,
}

impl<T: Clone> VoxelGrid<T> {
    /// A grid filled with `value`.
    pub fn filled(spec: GridSpec, value: T) -> Self {
        VoxelGrid {
            spec,
            data: vec![value; spec.len()],
        }
    }
}

impl<T> VoxelGrid<T> {
    /// Wraps existing data, checking its length.
    pub fn from_data(spec: GridSpec, data: Vec<T>) -> Result<Self> {
        if data.len() != spec.len() {
            return Err(GeomError::Invalid(format!(
                "{} values for a {:?} grid",
                data.len(),
                spec.dims
            )));
        }
        Ok(VoxelGrid { spec, data })
    }

    /// Value at voxel `(i, j, k)`.
    #[inline]
    pub fn get(&self, idx: [usize; 3]) -> &T {
        &self.data[self.spec.linear(idx)]
    }

    /// Mutable value at voxel `(i, j, k)`.
    #[inline]
    pub fn get_mut(&mut self, idx: [usize; 3]) -> &mut T {
        let l = self.spec.linear(idx);
        &mut self.data[l]
    }

    /// The value of the voxel containing `p`, or `None` outside the grid.
    pub fn at_point(&self, p: &Point) -> Option<&T> {
        self.spec.index_of(p).map(|idx| self.get(idx))
    }

    /// Centres of the voxels whose value satisfies `pred`, in storage order.
    pub fn centres_where(&self, mut pred: impl FnMut(&T) -> bool) -> Vec<Point> {
        self.data
            .iter()
            .enumerate()
            .filter(|(_, v)| pred(v))
            .map(|(l, _)| self.spec.centre(self.spec.unlinear(l)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn for_each_inside_finds_what_testing_every_voxel_finds() {
        let g = GridSpec::occupancy();
        let capsules = [
            // A vertical finger, an oblique one, one reaching past the grid's edge, one outside.
            crate::Capsule::vertical([0.013, -0.021, 0.03], 0.007, 0.08),
            crate::Capsule {
                a: Point::new(-0.03, 0.0, 0.0),
                b: Point::new(0.02, 0.015, 0.05),
                radius: 0.0045,
            },
            crate::Capsule::vertical([0.097, 0.099, 0.0], 0.006, 0.03),
            crate::Capsule::vertical([0.3, 0.0, 0.0], 0.01, 0.03),
        ];
        for c in &capsules {
            let mut found = Vec::new();
            g.for_each_inside(c, |l| found.push(l));
            let every: Vec<usize> = (0..g.len())
                .filter(|&l| c.contains(&g.centre(g.unlinear(l))))
                .collect();
            assert_eq!(found, every, "{c:?}");
        }
    }

    #[test]
    fn covering_lattice() {
        let g = GridSpec::covering([0.0, 0.0, 0.0], [0.01, 0.0045, 0.001], 0.002).unwrap();
        assert_eq!(g.dims, [5, 2, 1]);
        // 0.021 / 0.0015 is 13.999… in floating point: still 14 voxels.
        assert_eq!(
            GridSpec::covering([0.0; 3], [0.021; 3], 0.0015)
                .unwrap()
                .dims,
            [14; 3]
        );
        let c: Vec<Point> = g.centres().collect();
        assert_eq!(c.len(), 10);
        assert!((c[0] - Point::new(0.001, 0.001, 0.001)).norm() < 1e-15);
        assert!((c[1] - Point::new(0.001, 0.003, 0.001)).norm() < 1e-15);
    }

    #[test]
    fn occupancy_grid_puts_the_plane_at_index_5() {
        let g = GridSpec::occupancy();
        assert_eq!(g.index_of(&Point::new(0.0, 0.0, 0.0001)), Some([50, 50, 5]));
        assert_eq!(
            g.index_of(&Point::new(0.0, 0.0, -0.0001)),
            Some([50, 50, 4])
        );
        assert!((g.max_corner() - Point::new(0.1, 0.1, 0.07)).norm() < 1e-12);
        assert_eq!(g.index_of(&Point::new(0.1001, 0.0, 0.0)), None);
    }

    #[test]
    fn linear_round_trips_and_matches_c_order() {
        let g = GridSpec::occupancy();
        assert_eq!(g.linear([0, 0, 1]), 1);
        assert_eq!(g.linear([0, 1, 0]), 40);
        assert_eq!(g.linear([1, 0, 0]), 4000);
        for l in [0, 1, 39, 40, 3999, 4000, 399_999] {
            assert_eq!(g.linear(g.unlinear(l)), l);
        }
    }

    #[test]
    fn centre_is_inside_its_voxel() {
        let g = GridSpec::occupancy();
        for idx in [[0, 0, 0], [99, 99, 39], [3, 70, 12]] {
            assert_eq!(g.index_of(&g.centre(idx)), Some(idx));
        }
    }
}
