//! The finger history, an optional input of the network (a departure from the paper, whose
//! network reads the images alone): where the robot's fingers are and have been, from its
//! kinematics — the poses `crop`, the RGB-D pipeline and `clear_fingers` already use.
//!
//! Why: a finger is rigid, so the channel it cuts stays empty but for elastic recovery, and
//! from four oblique upper views the bottom of a 14–16 mm deep, finger-wide groove is hidden
//! by its walls; a network that reads colour alone fills it in (RESULTS.md, Table I). Hard
//! rules do not fit every frame (clearing the current grip's sweep helps while the fingers
//! open and hurts once they are away; clearing earlier grips' sweeps helps CD and hurts EMD,
//! because the slab slides and the next grip refills them), so the network is given the sweeps
//! and learns where they hold.

use clayform_geom::{Capsule, GridSpec};

/// Channels of the history features: inside the fingers now, inside the current grip's
/// sweep so far, inside the earlier grips' sweeps.
pub const HISTORY_CHANNELS: usize = 3;

/// Where the fingers are and have been (world frame).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FingerHistory {
    /// The fingers now (empty when the gripper is away).
    pub fingers: Vec<Capsule>,
    /// Every pose of the fingers since the latest grip began, the current one included.
    pub grip: Vec<Capsule>,
    /// Every pose of the fingers during the earlier grips.
    pub earlier: Vec<Capsule>,
}

impl FingerHistory {
    /// Before any grip: nothing swept, the gripper away.
    pub fn none() -> FingerHistory {
        FingerHistory::default()
    }

    /// The features `[N, HISTORY_CHANNELS]` (row-major) of the grid `spec` downsampled by
    /// `factor` (N voxels in storage order, x-major, z fastest): for each coarse voxel and
    /// channel, the share of its `factor³` voxels of `spec` whose centres lie inside one of the
    /// channel's capsules.
    pub fn features(&self, spec: &GridSpec, factor: usize) -> Vec<f32> {
        let d = spec.dims.map(|n| n / factor);
        let n = d[0] * d[1] * d[2];
        let mut out = vec![0f32; n * HISTORY_CHANNELS];
        let share = 1.0 / (factor * factor * factor) as f32;
        let mut inside = vec![false; spec.len()];
        for (ch, set) in [&self.fingers, &self.grip, &self.earlier]
            .into_iter()
            .enumerate()
        {
            if set.is_empty() {
                continue;
            }
            inside.fill(false);
            for c in set {
                spec.for_each_inside(c, |l| inside[l] = true);
            }
            for (l, _) in inside.iter().enumerate().filter(|(_, in_)| **in_) {
                let [i, j, k] = spec.unlinear(l);
                let (ci, cj, ck) = (i / factor, j / factor, k / factor);
                if ci < d[0] && cj < d[1] && ck < d[2] {
                    out[((ci * d[1] + cj) * d[2] + ck) * HISTORY_CHANNELS + ch] += share;
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn features_are_the_share_of_each_coarse_voxel_inside() {
        let spec = GridSpec::occupancy();
        // A vertical finger of radius 7 mm whose axis runs through a voxel corner of the
        // factor-2 grid; its z-range covers the grid's whole height.
        let axis = spec.origin + clayform_geom::Vector::new(0.040, 0.040, 0.0);
        let c = Capsule::vertical([axis.x, axis.y, 0.03], 0.007, 0.2);
        let h = FingerHistory {
            fingers: vec![],
            grip: vec![c],
            earlier: vec![c, c],
        };
        let f = h.features(&spec, 2);
        let d = [50, 50, 20];
        assert_eq!(f.len(), d[0] * d[1] * d[2] * HISTORY_CHANNELS);
        let at = |i: usize, j: usize, k: usize, ch: usize| f[((i * d[1] + j) * d[2] + k) * 3 + ch];
        // Coarse voxel (9, 9) of 4 mm spans 36–40 mm from the origin: every centre is within
        // 5.7 mm of the axis at 40 mm, so all of it is inside; (5, 5) is far outside.
        for k in 0..d[2] {
            assert_eq!(at(9, 9, k, 1), 1.0);
            assert_eq!(at(9, 9, k, 2), 1.0);
            assert_eq!(at(9, 9, k, 0), 0.0);
            assert_eq!(at(5, 5, k, 1), 0.0);
        }
        // The total share of a layer is the number of fine voxel centres in the disc, times
        // its two fine layers, over eight: centres at half-integer offsets (in 2 mm voxels)
        // from the axis within 3.5 of it are 8 a quadrant (3 + 3 + 2), 32 a layer.
        let layer: f32 = (0..d[0])
            .flat_map(|i| (0..d[1]).map(move |j| (i, j)))
            .map(|(i, j)| at(i, j, 7, 1))
            .sum();
        assert!((layer - 32.0 * 2.0 / 8.0).abs() < 1e-4, "{layer}");
        // The two identical capsules of `earlier` are a union, not a sum.
        assert!(f.iter().all(|&x| x <= 1.0 + 1e-6));
    }
}
