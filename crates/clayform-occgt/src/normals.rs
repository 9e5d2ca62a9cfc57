//! Normals (stage 6a): PCA of each point's k nearest neighbours, oriented toward the camera that
//! captured the point (it saw the outside), and the area each point stands for.

use clayform_geom::{Point, PointIndex, Vector};
use rayon::prelude::*;

/// Unit normals and the surface area each point represents (π r_k² / k with r_k the distance to
/// its k-th neighbour), for Poisson's density-independent weighting. `index` is built over
/// `points`.
pub fn oriented_normals(
    points: &[Point],
    index: &PointIndex,
    eyes: &[Point],
    k: usize,
) -> (Vec<Vector>, Vec<f64>) {
    debug_assert_eq!(index.len(), points.len());
    points
        .par_iter()
        .zip(eyes.par_iter())
        .map(|(p, eye)| {
            let nb = index.k_nearest(p, k + 1);
            let mean = nb
                .iter()
                .fold(Vector::zeros(), |a, n| a + points[n.index].coords)
                / nb.len().max(1) as f64;
            let mut cov = nalgebra::Matrix3::zeros();
            for n in &nb {
                let d = points[n.index].coords - mean;
                cov += d * d.transpose();
            }
            let eig = nalgebra::SymmetricEigen::new(cov);
            let i = (0..3)
                .min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
                .expect("three eigenvalues");
            let mut n: Vector = eig.eigenvectors.column(i).into_owned();
            if n.norm() < 1e-12 || !n.iter().all(|v| v.is_finite()) {
                n = eye - p;
            }
            let mut n = n.normalize();
            if n.dot(&(eye - p)) < 0.0 {
                n = -n;
            }
            let rk = nb.last().map_or(0.0, |x| x.distance).max(1e-5);
            (n, std::f64::consts::PI * rk * rk / k as f64)
        })
        .unzip()
}
