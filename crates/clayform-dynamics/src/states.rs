//! Training states: the object nodes of every frame in temporal correspondence, and the finger
//! nodes.

use clayform_geom::metrics::emd;
use clayform_geom::{Capsule, GeomError, Point, farthest_point_sampling};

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
        let idx = farthest_point_sampling(v, k, 0)?;
        sampled.push(idx.into_iter().map(|i| v[i]).collect());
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

    #[test]
    fn correspondence_follows_the_material() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let base: Vec<Point> = (0..2000)
            .map(|_| {
                Point::new(
                    rng.gen_range(-0.03..0.03),
                    rng.gen_range(-0.03..0.03),
                    rng.gen_range(0.0..0.02),
                )
            })
            .collect();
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
        let idx = farthest_point_sampling(&shuffled, 300, 0).unwrap();
        let unordered: Vec<Point> = idx.iter().map(|&i| shuffled[i]).collect();
        let raw = jump(&s[0], &unordered);
        assert!(matched < 0.005 && matched < raw / 5.0, "{matched} vs {raw}");
        let err = object_states(&[base[..100].to_vec()], 300)
            .unwrap_err()
            .to_string();
        assert!(err.contains("frame 0") && err.contains("100"), "{err}");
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
