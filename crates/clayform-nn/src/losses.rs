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
use clayform_geom::metrics::{DcdParams, LossWeights};
use clayform_geom::{Point, PointIndex};
use rayon::prelude::*;

use crate::error::{NnError, Result};

/// Added under square roots so that coincident points have a finite gradient (m²; shifts a
/// distance by at most 1e-9 m).
const SQRT_EPS: f32 = 1e-18;

/// EMD, CD and DCD of one prediction, each a one-element tensor ([`batch_point_losses`]: one
/// element per prediction of the batch).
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

fn check(a: &Tensor<2>, b: &Tensor<2>) -> Result<()> {
    let ([n, ca], [m, cb]) = (a.dims(), b.dims());
    if ca != 3 || cb != 3 || n == 0 || m == 0 {
        return Err(NnError::Shape(format!(
            "point sets must be non-empty [N, 3] and [M, 3], got [{n}, {ca}] and [{m}, {cb}]"
        )));
    }
    Ok(())
}

/// What is discrete in the losses of `graphs` stacked pairs of sets, decided on the host: each
/// point's nearest neighbour in the other set of its pair, and (if asked) EMD's optimal
/// assignment. Indices are rows of the stacked tensors. The pairs are matched in parallel.
struct Matching {
    graphs: usize,
    /// Points per predicted set (N) and per target set (M).
    sizes: (usize, usize),
    /// Per predicted row, the target row of its nearest target point.
    pred_to_target: Vec<usize>,
    /// Per target row, the predicted row of its nearest predicted point.
    target_to_pred: Vec<usize>,
    /// Per predicted row, the target row EMD assigns it.
    assignment: Option<Vec<usize>>,
}

impl Matching {
    fn new(pred: &Tensor<2>, target: &Tensor<2>, graphs: usize, emd: bool) -> Result<Matching> {
        check(pred, target)?;
        let (p, t) = (to_points(pred)?, to_points(target)?);
        if graphs == 0 || p.len() % graphs != 0 || t.len() % graphs != 0 {
            return Err(NnError::Shape(format!(
                "{} and {} points are not {graphs} pairs of sets of equal sizes",
                p.len(),
                t.len()
            )));
        }
        let (n, m) = (p.len() / graphs, t.len() / graphs);
        if emd && n != m {
            return Err(NnError::Shape(format!(
                "EMD needs sets of equal size, got {n} and {m}"
            )));
        }
        let nearest = |from: &[Point], to: &[Point], offset: usize| -> Vec<usize> {
            let index = PointIndex::new(to);
            from.iter()
                .map(|q| offset + index.nearest(q).expect("a non-empty set").index)
                .collect()
        };
        let each: Vec<(Vec<usize>, Vec<usize>, Vec<usize>)> = (0..graphs)
            .into_par_iter()
            .map(|g| {
                let (a, b) = (&p[g * n..(g + 1) * n], &t[g * m..(g + 1) * m]);
                let assignment = if emd {
                    let e = clayform_geom::metrics::emd(a, b)
                        .map_err(|e| NnError::Shape(e.to_string()))?;
                    e.assignment.iter().map(|&j| g * m + j).collect()
                } else {
                    Vec::new()
                };
                Ok((nearest(a, b, g * m), nearest(b, a, g * n), assignment))
            })
            .collect::<Result<_>>()?;
        let mut out = Matching {
            graphs,
            sizes: (n, m),
            pred_to_target: Vec::with_capacity(p.len()),
            target_to_pred: Vec::with_capacity(t.len()),
            assignment: emd.then(|| Vec::with_capacity(p.len())),
        };
        for (ab, ba, e) in each {
            out.pred_to_target.extend(ab);
            out.target_to_pred.extend(ba);
            if let Some(a) = &mut out.assignment {
                a.extend(e);
            }
        }
        Ok(out)
    }
}

/// Squared distances `[G, N]` from the rows of `from` (`[G·N, 3]`) to the rows `to_rows` of
/// `to`: differentiable in both.
fn matched_sq(from: &Tensor<2>, to: &Tensor<2>, to_rows: &[usize], graphs: usize) -> Tensor<2> {
    let rows = to_rows.len();
    let d = from.clone() - to.clone().select(0, row_indices(to_rows, &from.device()));
    d.powf_scalar(2.0)
        .sum_dim(1)
        .reshape([graphs, rows / graphs])
}

fn row_indices(rows: &[usize], device: &burn::tensor::Device) -> Tensor<1, Int> {
    let v: Vec<i64> = rows.iter().map(|&i| i as i64).collect();
    Tensor::from_data(TensorData::new(v, [rows.len()]), device)
}

/// Per-set mean distance `[G]` of squared distances `[G, N]`.
fn mean_distance(d2: Tensor<2>) -> Tensor<1> {
    let g = d2.dims()[0];
    d2.add_scalar(SQRT_EPS).sqrt().mean_dim(1).reshape([g])
}

/// EMD with the assignment solved on the current values and held fixed.
pub fn emd_loss(pred: &Tensor<2>, target: &Tensor<2>) -> Result<Tensor<1>> {
    let m = Matching::new(pred, target, 1, true)?;
    Ok(emd_term(pred, target, &m))
}

fn emd_term(pred: &Tensor<2>, target: &Tensor<2>, m: &Matching) -> Tensor<1> {
    let assignment = m.assignment.as_deref().expect("matched with EMD");
    mean_distance(matched_sq(pred, target, assignment, m.graphs))
}

/// Chamfer distance `mean_a min_b ‖a − b‖ + mean_b min_a ‖b − a‖`.
pub fn chamfer_loss(pred: &Tensor<2>, target: &Tensor<2>) -> Result<Tensor<1>> {
    let m = Matching::new(pred, target, 1, false)?;
    let (ab, ba) = nearest_sq(pred, target, &m);
    Ok(mean_distance(ab) + mean_distance(ba))
}

/// The squared distances of every point to its nearest in the other set, both ways.
fn nearest_sq(pred: &Tensor<2>, target: &Tensor<2>, m: &Matching) -> (Tensor<2>, Tensor<2>) {
    (
        matched_sq(pred, target, &m.pred_to_target, m.graphs),
        matched_sq(target, pred, &m.target_to_pred, m.graphs),
    )
}

/// One direction of DCD for each of the sets: the points whose nearest neighbours in the
/// other set (of `other` points, starting at row `g · other` in set `g`) are the rows `index`,
/// at squared distances `d2` (`[G, N]`); `[G]`.
fn dcd_term(index: &[usize], d2: Tensor<2>, other: usize, p: DcdParams) -> Tensor<1> {
    let [g, n] = d2.dims();
    let frac = n as f64 / other as f64;
    let mut weights: Vec<f32> = Vec::with_capacity(index.len());
    let mut count = vec![0u32; other];
    for (set, rows) in index.chunks_exact(n).enumerate() {
        count.iter_mut().for_each(|c| *c = 0);
        for &j in rows {
            count[j - set * other] += 1;
        }
        weights.extend(
            rows.iter()
                .map(|&j| (frac / ((count[j - set * other] as f64).powf(p.lambda) + 1e-6)) as f32),
        );
    }
    let w = Tensor::<2>::from_data(TensorData::new(weights, [g, n]), &d2.device());
    // mean(1 − exp(−α d²)·w)
    (d2.mul_scalar(-p.alpha).exp() * w)
        .neg()
        .add_scalar(1.0)
        .mean_dim(1)
        .reshape([g])
}

/// Both directions of DCD.
fn dcd_both(ab: Tensor<2>, ba: Tensor<2>, m: &Matching, p: DcdParams) -> Tensor<1> {
    let (n, k) = m.sizes;
    (dcd_term(&m.pred_to_target, ab, k, p) + dcd_term(&m.target_to_pred, ba, n, p)).mul_scalar(0.5)
}

/// Density-aware Chamfer distance (the reference implementation's convention, docs/ARCHITECTURE.md "Metrics").
pub fn dcd_loss(pred: &Tensor<2>, target: &Tensor<2>, params: DcdParams) -> Result<Tensor<1>> {
    let m = Matching::new(pred, target, 1, false)?;
    let (ab, ba) = nearest_sq(pred, target, &m);
    Ok(dcd_both(ab, ba, &m, params))
}

/// The correspondence loss of `graphs` stacked predictions against targets in correspondence
/// (row `i` of a target is where row `i` of the prediction should be): each set's
/// `mean_i ‖a_i − b_i‖`, `[G]`. EMD with the identity for its assignment: where the targets
/// follow the material (the simulator's particles), it tells every node where its own
/// material went, where EMD lets it take any target point.
pub fn correspondence_loss(
    pred: &Tensor<2>,
    target: &Tensor<2>,
    graphs: usize,
) -> Result<Tensor<1>> {
    let ([n, c], [m, d]) = (pred.dims(), target.dims());
    if n != m || c != 3 || d != 3 || graphs == 0 || n % graphs != 0 {
        return Err(NnError::Shape(format!(
            "correspondence of [{n}, {c}] and [{m}, {d}] in {graphs} sets"
        )));
    }
    let d2 = (pred.clone() - target.clone())
        .powf_scalar(2.0)
        .sum_dim(1)
        .reshape([graphs, n / graphs]);
    Ok(mean_distance(d2))
}

/// All three, sharing the matching (EMD needs |pred| = |target|).
pub fn point_losses(pred: &Tensor<2>, target: &Tensor<2>, dcd: DcdParams) -> Result<PointLosses> {
    batch_point_losses(pred, target, 1, dcd)
}

/// [`point_losses`] of `graphs` predictions at once: `pred` and `target` hold `graphs` sets
/// of equal size each, stacked (`[G·N, 3]`); each loss is `[G]`, one per set, equal to
/// [`point_losses`] of that set alone. The sets are matched in parallel on the host, and the
/// tensor work is one pass over the matched pairs for the whole batch.
pub fn batch_point_losses(
    pred: &Tensor<2>,
    target: &Tensor<2>,
    graphs: usize,
    dcd: DcdParams,
) -> Result<PointLosses> {
    let m = Matching::new(pred, target, graphs, true)?;
    let (ab, ba) = nearest_sq(pred, target, &m);
    Ok(PointLosses {
        emd: emd_term(pred, target, &m),
        cd: mean_distance(ab.clone()) + mean_distance(ba.clone()),
        dcd: dcd_both(ab, ba, &m, dcd),
    })
}
