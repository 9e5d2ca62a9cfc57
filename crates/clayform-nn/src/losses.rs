//! The point-set losses of the paper (Sec. III-C.3) as burn tensor operations: EMD, CD and DCD
//! between a predicted set `[N, 3]` and a target set `[M, 3]`, differentiable in the
//! prediction (and the target, if it tracks gradients).
//!
//! What is discrete is decided outside the graph and held fixed, as in the reference
//! implementations: EMD's optimal assignment (exact, `clayform-geom`'s Jonker–Volgenant), each
//! point's nearest neighbour, and DCD's neighbour counts. The distances of the matched pairs are
//! tensor operations, so gradients flow through them. The values equal `clayform-geom`'s
//! metrics (tests: to 1e-5 relative in f32).

use burn::tensor::{Int, Tensor, TensorData};
use clayform_geom::Point;
use clayform_geom::metrics::{DcdParams, LossWeights};

use crate::error::{NnError, Result};

/// Added under square roots so that coincident points have a finite gradient (m²; shifts a
/// distance by at most 1e-9 m).
const SQRT_EPS: f32 = 1e-18;

/// EMD, CD and DCD of one prediction, each a one-element tensor.
#[derive(Clone, Debug)]
pub struct PointLosses {
    /// `mean_i ‖a_i − b_σ(i)‖` with σ the optimal assignment.
    pub emd: Tensor<1>,
    /// Chamfer distance (Euclidean, both directions).
    pub cd: Tensor<1>,
    /// Density-aware Chamfer distance.
    pub dcd: Tensor<1>,
}

impl PointLosses {
    /// `w_emd·EMD + w_dcd·DCD + w_cd·CD`.
    pub fn total(&self, w: LossWeights) -> Tensor<1> {
        self.emd.clone().mul_scalar(w.emd)
            + self.dcd.clone().mul_scalar(w.dcd)
            + self.cd.clone().mul_scalar(w.cd)
    }
}

/// Host copy of a `[N, 3]` tensor as points.
pub fn to_points(t: &Tensor<2>) -> Result<Vec<Point>> {
    let [n, c] = t.dims();
    if c != 3 {
        return Err(NnError::Shape(format!(
            "a point set must be [N, 3], got [{n}, {c}]"
        )));
    }
    let v: Vec<f32> = t
        .to_data()
        .convert::<f32>()
        .try_into_vec()
        .map_err(|e| NnError::Shape(format!("{e:?}")))?;
    Ok(v.chunks_exact(3)
        .map(|p| Point::new(p[0] as f64, p[1] as f64, p[2] as f64))
        .collect())
}

/// `[N, M]` squared distances.
fn sq_dists(a: &Tensor<2>, b: &Tensor<2>) -> Tensor<2> {
    let [n, _] = a.dims();
    let [m, _] = b.dims();
    let d = a.clone().unsqueeze_dim::<3>(1).expand([n, m, 3])
        - b.clone().unsqueeze_dim::<3>(0).expand([n, m, 3]);
    d.powf_scalar(2.0).sum_dim(2).squeeze_dim::<2>(2)
}

/// Nearest neighbour in the other set along `dim` of the `[N, M]` distance matrix: host indices
/// and the differentiable squared distances `[K]`.
fn nearest(d2: &Tensor<2>, dim: usize) -> Result<(Vec<usize>, Tensor<1>)> {
    let idx = d2.clone().argmin(dim);
    let host: Vec<i64> = idx
        .to_data()
        .convert::<i64>()
        .try_into_vec()
        .map_err(|e| NnError::Shape(format!("{e:?}")))?;
    let nn = d2.clone().gather(dim, idx);
    let k = host.len();
    Ok((
        host.into_iter().map(|i| i as usize).collect(),
        nn.reshape([k]),
    ))
}

fn check(a: &Tensor<2>, b: &Tensor<2>) -> Result<()> {
    let ([n, ca], [m, cb]) = (a.dims(), b.dims());
    if ca != 3 || cb != 3 || n == 0 || m == 0 {
        return Err(NnError::Shape(format!(
            "point sets must be non-empty [N, 3] and [M, 3], got [{n}, {ca}] and [{m}, {cb}]"
        )));
    }
    Ok(())
}

/// EMD with the assignment solved on the current values and held fixed.
pub fn emd_loss(pred: &Tensor<2>, target: &Tensor<2>) -> Result<Tensor<1>> {
    check(pred, target)?;
    let (p, t) = (to_points(pred)?, to_points(target)?);
    let emd = clayform_geom::metrics::emd(&p, &t).map_err(|e| NnError::Shape(e.to_string()))?;
    let device = pred.device();
    let idx: Vec<i64> = emd.assignment.iter().map(|&j| j as i64).collect();
    let n = idx.len();
    let idx = Tensor::<1, Int>::from_data(TensorData::new(idx, [n]), &device);
    let matched = target.clone().select(0, idx);
    let d = (pred.clone() - matched)
        .powf_scalar(2.0)
        .sum_dim(1)
        .add_scalar(SQRT_EPS)
        .sqrt();
    Ok(d.mean())
}

/// Chamfer distance `mean_a min_b ‖a − b‖ + mean_b min_a ‖b − a‖`.
pub fn chamfer_loss(pred: &Tensor<2>, target: &Tensor<2>) -> Result<Tensor<1>> {
    check(pred, target)?;
    let d2 = sq_dists(pred, target);
    let (_, ab) = nearest(&d2, 1)?;
    let (_, ba) = nearest(&d2, 0)?;
    Ok(ab.add_scalar(SQRT_EPS).sqrt().mean() + ba.add_scalar(SQRT_EPS).sqrt().mean())
}

/// One direction of DCD: the points whose nearest neighbours in the other set (of `other`
/// points) are `index`, at squared distances `d2`.
fn dcd_term(index: &[usize], d2: Tensor<1>, other: usize, p: DcdParams) -> Tensor<1> {
    let mut count = vec![0u32; other];
    for &j in index {
        count[j] += 1;
    }
    let frac = index.len() as f64 / other as f64;
    let weights: Vec<f32> = index
        .iter()
        .map(|&j| (frac / ((count[j] as f64).powf(p.lambda) + 1e-6)) as f32)
        .collect();
    let n = weights.len();
    let w = Tensor::<1>::from_data(TensorData::new(weights, [n]), &d2.device());
    // mean(1 − exp(−α d²)·w)
    (d2.mul_scalar(-p.alpha).exp() * w)
        .neg()
        .add_scalar(1.0)
        .mean()
}

/// Density-aware Chamfer distance (the reference implementation's convention, docs/ARCHITECTURE.md "Metrics").
pub fn dcd_loss(pred: &Tensor<2>, target: &Tensor<2>, params: DcdParams) -> Result<Tensor<1>> {
    check(pred, target)?;
    let d2 = sq_dists(pred, target);
    let [n, m] = d2.dims();
    let (ia, ab) = nearest(&d2, 1)?;
    let (ib, ba) = nearest(&d2, 0)?;
    Ok((dcd_term(&ia, ab, m, params) + dcd_term(&ib, ba, n, params)).mul_scalar(0.5))
}

/// All three, sharing the distance matrix (EMD needs |pred| = |target|).
pub fn point_losses(pred: &Tensor<2>, target: &Tensor<2>, dcd: DcdParams) -> Result<PointLosses> {
    check(pred, target)?;
    let d2 = sq_dists(pred, target);
    let [n, m] = d2.dims();
    let (ia, ab) = nearest(&d2, 1)?;
    let (ib, ba) = nearest(&d2, 0)?;
    let cd = ab.clone().add_scalar(SQRT_EPS).sqrt().mean()
        + ba.clone().add_scalar(SQRT_EPS).sqrt().mean();
    let dcd = (dcd_term(&ia, ab, m, dcd) + dcd_term(&ib, ba, n, dcd)).mul_scalar(0.5);
    Ok(PointLosses {
        emd: emd_loss(pred, target)?,
        cd,
        dcd,
    })
}
