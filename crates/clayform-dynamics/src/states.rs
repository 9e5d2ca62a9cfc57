//! Training states: the object nodes of every frame in temporal correspondence, and the finger
//! nodes.

use clayform_geom::metrics::emd;
use clayform_geom::{Capsule, GeomError, Point, PointIndex, farthest_points};

/// The object nodes of consecutive frames of one episode: `frames[t][i]` and `frames[t + 1][i]`
/// are the same material point as far as optimal transport can tell. Each frame's set is FPS
/// (start index 0) of that frame's plasticine voxel centres, reordered to match the previous
/// frame's by the exact EMD assignment.
pub fn object_states(voxels: &[Vec<Point>], k: usize) -> Result<Vec<Vec<Point>>, GeomError> {
    let mut sampled = Vec::with_capacity(voxels.len());
    for (t, v) in voxels.iter().enumerate() {
        if v.len() < k {
            return Err(GeomError::Invalid(format!(
                "frame {t}: {} plasticine voxels for a {k}-node state",
                v.len()
            )));
        }
        sampled.push(farthest_points(v, k)?);
    }
    correspond(sampled)
}

/// Reorders each set of equal-size `sets` (frame by frame) to match the previous one's by the
/// exact EMD assignment, so that index i follows one material point.
pub fn correspond(sets: Vec<Vec<Point>>) -> Result<Vec<Vec<Point>>, GeomError> {
    let mut out: Vec<Vec<Point>> = Vec::with_capacity(sets.len());
    for s in sets {
        let ordered = match out.last() {
            // assignment[i]: the new point matched to the previous frame's point i.
            Some(prev) => emd(prev, &s)?.assignment.iter().map(|&j| s[j]).collect(),
            None => s,
        };
        out.push(ordered);
    }
    Ok(out)
}

/// Particles whose displacement carries a state point in [`advect`].
pub const ADVECT_NEIGHBOURS: usize = 8;

/// `points` carried along by the material's motion: `before` is the simulator's particles when
/// `points` were observed and each of `after` the same particles (same order) later; every
/// point moves by the inverse-distance-weighted mean displacement of its `neighbours` nearest
/// particles. One set per `after`.
///
/// Training targets that follow the material where the simulator knows it: re-sampling every
/// frame and matching by optimal transport ([`object_states`]) moves each node by the ~4 mm
/// that two 300-point samplings of one shape differ by, more than a grip moves most material,
/// and a model trained on that learns to predict no motion (measured, `docs/HISTORY.md`).
pub fn advect(
    points: &[Point],
    before: &[Point],
    after: &[&[Point]],
    neighbours: usize,
) -> Result<Vec<Vec<Point>>, GeomError> {
    if before.is_empty() || neighbours == 0 {
        return Err(GeomError::Invalid(
            "advecting needs particles and at least one neighbour".into(),
        ));
    }
    if let Some(a) = after.iter().find(|a| a.len() != before.len()) {
        return Err(GeomError::Invalid(format!(
            "{} particles later for {} before: not the same particles",
            a.len(),
            before.len()
        )));
    }
    // Half a particle spacing keeps a point sitting on a particle from taking its motion alone.
    let weights = carry_weights(points, before, neighbours, 5e-4);
    Ok(after
        .iter()
        .map(|a| carry(points, &weights, before, a))
        .collect())
}

/// Each of `points`' `neighbours` nearest of `by` (index into `by`) and its inverse-distance
/// weight `1 / (d + soften)`, normalised to sum to one: how [`carry`] moves the point with
/// them. `soften` (m) keeps a point sitting on one of them from taking its motion alone.
pub fn carry_weights(
    points: &[Point],
    by: &[Point],
    neighbours: usize,
    soften: f64,
) -> Vec<Vec<(usize, f64)>> {
    use rayon::prelude::*;
    let index = PointIndex::new(by);
    points
        .par_iter()
        .map(|p| {
            let n = index.k_nearest(p, neighbours);
            let total: f64 = n.iter().map(|x| 1.0 / (x.distance + soften)).sum();
            n.iter()
                .map(|x| (x.index, 1.0 / (x.distance + soften) / total))
                .collect()
        })
        .collect()
}

/// `points` moved by the weighted mean displacement of their neighbours from `before` to
/// `after` (the same points, the same order), with the weights of [`carry_weights`].
pub fn carry(
    points: &[Point],
    weights: &[Vec<(usize, f64)>],
    before: &[Point],
    after: &[Point],
) -> Vec<Point> {
    points
        .iter()
        .zip(weights)
        .map(|(p, w)| {
            p + w
                .iter()
                .map(|&(i, wi)| (after[i] - before[i]) * wi)
                .sum::<nalgebra::Vector3<f64>>()
        })
        .collect()
}

/// `per_finger` nodes evenly along the lowest `reach` metres of each finger's axis segment
/// (all of it if shorter), tip first. RoboCraft spreads 11 along the whole finger; the part
/// that can touch a tabletop object is its lowest few centimetres, so there they are dense
/// enough (5 mm apart for 11 over 50 mm) for every contact to have a node within the radius.
pub fn finger_nodes(fingers: &[Capsule], per_finger: usize, reach: f64) -> Vec<Point> {
    let mut out = Vec::with_capacity(fingers.len() * per_finger);
    for f in fingers {
        let axis = f.b - f.a;
        let len = axis.norm();
        let span = if len > 0.0 { reach.min(len) / len } else { 0.0 };
        for i in 0..per_finger {
            let t = if per_finger > 1 {
                i as f64 / (per_finger - 1) as f64
            } else {
                0.5
            };
            out.push(f.a + axis * (t * span));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng, seq::SliceRandom};

    /// `n` random points in a 60 × 60 × 20 mm slab.
    fn slab(rng: &mut impl Rng, n: usize) -> Vec<Point> {
        (0..n)
            .map(|_| {
                Point::new(
                    rng.gen_range(-0.03..0.03),
                    rng.gen_range(-0.03..0.03),
                    rng.gen_range(0.0..0.02),
                )
            })
            .collect()
    }

    #[test]
    fn correspondence_follows_the_material() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let base = slab(&mut rng, 2000);
        // Frame 1: the same material moved 0.3 mm. Listed in the same order, FPS picks the
        // same points and each node moves by exactly the shift.
        let shift = nalgebra::Vector3::new(0.0003, -0.0002, 0.0);
        let moved: Vec<Point> = base.iter().map(|p| p + shift).collect();
        let s = object_states(&[base.clone(), moved.clone()], 300).unwrap();
        assert!(
            s[0].iter()
                .zip(&s[1])
                .all(|(a, b)| (b - a - shift).norm() < 1e-12)
        );
        // Listed in another order, FPS samples other points; the assignment still pairs each
        // node with a nearby one (within about the 6 mm sample spacing), far closer than the
        // sampling order would.
        let mut shuffled = moved;
        shuffled.shuffle(&mut rng);
        let s = object_states(&[base.clone(), shuffled.clone()], 300).unwrap();
        let jump = |a: &[Point], b: &[Point]| {
            a.iter().zip(b).map(|(p, q)| (q - p).norm()).sum::<f64>() / a.len() as f64
        };
        let matched = jump(&s[0], &s[1]);
        let unordered = farthest_points(&shuffled, 300).unwrap();
        let raw = jump(&s[0], &unordered);
        assert!(matched < 0.005 && matched < raw / 5.0, "{matched} vs {raw}");
        let err = object_states(&[base[..100].to_vec()], 300)
            .unwrap_err()
            .to_string();
        assert!(err.contains("frame 0") && err.contains("100"), "{err}");
    }

    #[test]
    fn advection_follows_the_particles() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let before = slab(&mut rng, 5000);
        let nodes: Vec<Point> = before[..300].iter().map(|p| p * 0.9).collect();
        // A rigid shift moves every point by exactly the shift; a rotation about z by 0.05
        // rad, by the field's value at the point up to its variation over the neighbours.
        let shift = nalgebra::Vector3::new(0.004, -0.001, 0.002);
        let shifted: Vec<Point> = before.iter().map(|p| p + shift).collect();
        let rot = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), 0.05);
        let turned: Vec<Point> = before.iter().map(|p| rot * p).collect();
        let out = advect(&nodes, &before, &[&shifted, &turned], ADVECT_NEIGHBOURS).unwrap();
        assert!(
            nodes
                .iter()
                .zip(&out[0])
                .all(|(a, b)| (b - a - shift).norm() < 1e-12)
        );
        let worst = nodes
            .iter()
            .zip(&out[1])
            .map(|(a, b)| (b - rot * a).norm())
            .fold(0.0, f64::max);
        // The field varies by 0.05 per metre of offset; neighbours lie within a few mm.
        assert!(worst < 3e-4, "{worst}");
        let err = advect(&nodes, &before, &[&shifted[..10]], 8)
            .unwrap_err()
            .to_string();
        assert!(err.contains("10 particles later for 5000"), "{err}");
    }

    #[test]
    fn finger_nodes_span_the_axis() {
        let f = Capsule::vertical([0.01, 0.0, 0.08], 0.0075, 0.15);
        let n = finger_nodes(&[f], 11, 1.0);
        assert_eq!(n.len(), 11);
        assert!((n[0].z - f.a.z).abs() < 1e-12 && (n[10].z - f.b.z).abs() < 1e-12);
        assert!((n[5].z - 0.08).abs() < 1e-12);
        // The lowest 50 mm: 5 mm apart from the tip's centre up.
        let n = finger_nodes(&[f], 11, 0.05);
        assert!((n[10].z - f.a.z - 0.05).abs() < 1e-12 && (n[1].z - n[0].z - 0.005).abs() < 1e-12);
    }
}
