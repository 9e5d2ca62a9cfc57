//! One grip of one episode at the model's step resolution: what training and evaluation read.

use clayform_geom::Point;

use crate::error::{DynamicsError, Result};
use crate::model::Voxels;

/// A grip sampled every `stride` frames, from the state before it to its last frame.
#[derive(Clone, Debug, Default)]
pub struct GripSequence {
    /// Episode number.
    pub episode: usize,
    /// Grip number within the episode.
    pub grip: usize,
    /// The recorded frame of every step (the state before the grip first).
    pub frames: Vec<usize>,
    /// The variant's object nodes at every step, in temporal correspondence.
    pub states: Vec<Vec<Point>>,
    /// Finger nodes at every step (at step 0: the fingers open, about to close).
    pub fingers: Vec<Vec<Point>>,
    /// The CNN's input at every step, or at the first only (CNN variants; otherwise empty).
    pub voxels: Vec<Voxels>,
    /// Truth at every step: FPS of the simulator's particles (evaluation; may be empty).
    pub truth: Vec<Vec<Point>>,
}

/// The frames a grip covering recorded frames `first..=last` is stepped at: `first − 1`
/// (the state before it), then every `stride` frames to `last`.
pub fn step_frames(first: usize, last: usize, stride: usize) -> Result<Vec<usize>> {
    let span = (last + 1)
        .checked_sub(first)
        .filter(|&s| first >= 1 && s > 0)
        .ok_or_else(|| DynamicsError::Input(format!("grip frames {first}..={last}")))?;
    if stride == 0 || span % stride != 0 {
        return Err(DynamicsError::Input(format!(
            "a grip of {span} frames does not divide into steps of {stride}"
        )));
    }
    Ok((0..=span / stride)
        .map(|j| first - 1 + j * stride)
        .collect())
}

/// The finger nodes just before a grip starts closing, from its first two recorded frames:
/// the fingers close at a constant rate, so one frame back is `2·p(first) − p(first + 1)`.
pub fn before_first(first: &[Point], second: &[Point]) -> Vec<Point> {
    first
        .iter()
        .zip(second)
        .map(|(a, b)| Point::from(2.0 * a.coords - b.coords))
        .collect()
}

/// Symmetry `s` (0–7) of the square's group applied to a world point: swap x and y if bit 2,
/// then negate x if bit 0, y if bit 1. Plasticine on a plane deforms the same under all of
/// them, so training on every image of a grip is eight grips' worth of data.
pub fn symmetric(p: &Point, s: usize) -> Point {
    let (mut x, mut y) = (p.x, p.y);
    if s & 4 != 0 {
        std::mem::swap(&mut x, &mut y);
    }
    if s & 1 != 0 {
        x = -x;
    }
    if s & 2 != 0 {
        y = -y;
    }
    Point::new(x, y, p.z)
}

impl GripSequence {
    /// The grip under symmetry `s` (see [`symmetric`]): states, fingers, truth and voxels.
    pub fn symmetric(&self, s: usize) -> GripSequence {
        let map = |sets: &[Vec<Point>]| -> Vec<Vec<Point>> {
            sets.iter()
                .map(|v| v.iter().map(|p| symmetric(p, s)).collect())
                .collect()
        };
        GripSequence {
            episode: self.episode,
            grip: self.grip,
            frames: self.frames.clone(),
            states: map(&self.states),
            fingers: map(&self.fingers),
            voxels: self.voxels.iter().map(|v| v.symmetric(s)).collect(),
            truth: map(&self.truth),
        }
    }

    /// Model steps in the grip.
    pub fn steps(&self) -> usize {
        self.frames.len().saturating_sub(1)
    }

    /// The `history + 1` states ending at step `j` (repeating step 0 before the grip: the
    /// object rests until the fingers close).
    pub fn past(&self, j: usize, history: usize) -> Vec<&[Point]> {
        (0..=history)
            .map(|h| &self.states[(j + h).saturating_sub(history)][..])
            .collect()
    }

    /// Checks the lengths agree.
    pub fn check(&self) -> Result<()> {
        let n = self.frames.len();
        let bad = |what: &str, m: usize| {
            DynamicsError::Input(format!(
                "episode {} grip {}: {m} {what} for {n} steps",
                self.episode, self.grip
            ))
        };
        if n < 2 {
            return Err(bad("frames", n));
        }
        if self.states.len() != n {
            return Err(bad("states", self.states.len()));
        }
        if self.fingers.len() != n {
            return Err(bad("finger sets", self.fingers.len()));
        }
        // Voxels at every step, or at the first only (rollouts use the first step's).
        if self.voxels.len() > 1 && self.voxels.len() != n {
            return Err(bad("voxel sets", self.voxels.len()));
        }
        if !self.truth.is_empty() && self.truth.len() != n {
            return Err(bad("truth sets", self.truth.len()));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symmetries_map_voxels_as_they_map_points() {
        use clayform_geom::GridSpec;
        let spec = GridSpec::occupancy();
        let mut classes = vec![0u8; spec.len()];
        let cells = [[3usize, 70, 5], [50, 49, 0], [99, 0, 39]];
        for c in cells {
            classes[spec.linear(c)] = 1;
        }
        let v = Voxels::from_grid(&spec, &classes, None);
        let mut seen = std::collections::BTreeSet::new();
        for s in 0..8 {
            let w = v.symmetric(s);
            for (a, b) in v.coords.iter().zip(&w.coords) {
                let before = spec.centre([a[0] as usize, a[1] as usize, a[2] as usize]);
                let after = spec.centre([b[0] as usize, b[1] as usize, b[2] as usize]);
                assert!(
                    (symmetric(&before, s) - after).norm() < 1e-12,
                    "s {s}: {a:?} → {b:?}"
                );
            }
            // Features follow the coordinates.
            assert!((w.features[0] - w.coords[0][0] as f32 / 100.0).abs() < 1e-6);
            seen.insert(w.coords.clone());
        }
        // Eight distinct images of an asymmetric set: the whole group.
        assert_eq!(seen.len(), 8);
    }

    #[test]
    fn steps_of_a_grip() {
        assert_eq!(
            step_frames(41, 80, 5).unwrap(),
            vec![40, 45, 50, 55, 60, 65, 70, 75, 80]
        );
        assert_eq!(step_frames(1, 40, 10).unwrap(), vec![0, 10, 20, 30, 40]);
        assert!(step_frames(1, 40, 7).is_err());
        assert!(step_frames(0, 40, 5).is_err());
        let a = [Point::new(0.01, 0.0, 0.0)];
        let b = [Point::new(0.009, 0.0, 0.0)];
        assert!((before_first(&a, &b)[0].x - 0.011).abs() < 1e-15);
    }
}
