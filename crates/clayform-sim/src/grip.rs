//! Grips (paper Sec. III-D): the action `{x, y, z, rz, l}` of the parallel gripper, its
//! validation, and the finger poses it produces.

use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError};
use crate::scene::Scene;
use clayform_geom::Point;

/// One grip: gripper centre `(x, y, z)` (world m; `z` the height of the fingers' geometric
/// centres), rotation `rz` about world z (rad; `rz = atan2(y_l − y_r, x_l − x_r)`), and `l`,
/// the final distance between the finger centres (m).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grip {
    /// Centre x (m).
    pub x: f64,
    /// Centre y (m).
    pub y: f64,
    /// Height of the finger centres (m).
    pub z: f64,
    /// Rotation about world z (rad).
    pub rz: f64,
    /// Final distance between finger centres (m).
    pub l: f64,
}

impl Grip {
    /// Parses `X,Y,Z,RZ,L`.
    pub fn parse(s: &str) -> std::result::Result<Grip, String> {
        let v: Vec<f64> = s
            .split(',')
            .map(|t| t.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| format!("'{s}' is not X,Y,Z,RZ,L (five numbers)"))?;
        match v.as_slice() {
            &[x, y, z, rz, l] => Ok(Grip { x, y, z, rz, l }),
            _ => Err(format!(
                "'{s}' has {} numbers, expected X,Y,Z,RZ,L",
                v.len()
            )),
        }
    }

    /// As `[x, y, z, rz, l]`.
    pub fn to_array(&self) -> [f64; 5] {
        [self.x, self.y, self.z, self.rz, self.l]
    }

    /// From `[x, y, z, rz, l]` ([`Grip::to_array`]'s inverse).
    pub fn from_array([x, y, z, rz, l]: [f64; 5]) -> Grip {
        Grip { x, y, z, rz, l }
    }

    /// Centres of the (left, right) fingers when they are `width` apart.
    pub fn finger_centres(&self, width: f64) -> ([f64; 3], [f64; 3]) {
        let (s, c) = self.rz.sin_cos();
        let h = 0.5 * width;
        (
            [self.x + h * c, self.y + h * s, self.z],
            [self.x - h * c, self.y - h * s, self.z],
        )
    }

    /// Checks that the grip can be executed in `scene`; `index` names it in the error.
    pub fn check(&self, scene: &Scene, index: usize) -> Result<()> {
        let err = |message: String| SimError::Grip { index, message };
        if !self.to_array().iter().all(|v| v.is_finite()) {
            return Err(err(format!("non-finite value in {:?}", self.to_array())));
        }
        let f = &scene.fingers;
        if self.l < 2.0 * f.radius {
            return Err(err(format!(
                "l = {:.4} m would press the fingers into each other (finger diameter {:.4} m)",
                self.l,
                2.0 * f.radius
            )));
        }
        if self.l > f.open_width {
            return Err(err(format!(
                "l = {:.4} m is wider than the open gripper ({:.4} m)",
                self.l, f.open_width
            )));
        }
        let tip = self.z - 0.5 * f.length;
        let floor = scene.floor_z();
        if tip < floor - 1e-9 {
            return Err(err(format!(
                "the finger tips at z = {tip:.4} m would go through the operating plane (z = {floor:.4} m); z must be ≥ {:.4} m",
                floor + 0.5 * f.length
            )));
        }
        let hi = scene.interior().1;
        if tip >= hi[2] {
            return Err(err(format!(
                "the finger tips at z = {tip:.4} m are above the simulated domain (z < {:.4} m)",
                hi[2]
            )));
        }
        self.check_start_width(scene, f.open_width, index)
    }

    /// Distance between the finger centres at the start of the grip on an object made of
    /// `points`: the open width, or wider where the object reaches further along the grip line
    /// than the open fingers (a rotated block's corners, an off-centre grip), so that the
    /// fingers never start inside the object. The margin is half a grid cell. The planner
    /// calls it with the observed state, the simulator with its particles.
    pub fn start_width(&self, scene: &Scene, points: &[Point]) -> f64 {
        let f = &scene.fingers;
        let r = f.radius;
        let half_h = 0.5 * (f.length - 2.0 * r);
        let (sn, cs) = self.rz.sin_cos();
        let margin = 0.5 * scene.grid.dx;
        let mut half = 0.5 * f.open_width;
        for p in points {
            let (dx, dy) = (p.x - self.x, p.y - self.y);
            let along = dx * cs + dy * sn;
            let across = -dx * sn + dy * cs;
            let dz = ((p.z - self.z).abs() - half_h).max(0.0);
            let reach2 = (r + margin).powi(2) - dz * dz - across * across;
            if reach2 > 0.0 {
                half = half.max(along.abs() + reach2.sqrt());
            }
        }
        2.0 * half
    }

    /// Checks that the fingers can start `width` apart (the open width, or wider when the
    /// object reaches past it): both inside the domain, and the stroke from there to `l` slow
    /// enough, less than a quarter cell per substep in the faster of closing and opening (the
    /// coupling is per node).
    pub fn check_start_width(&self, scene: &Scene, width: f64, index: usize) -> Result<()> {
        let err = |message: String| SimError::Grip { index, message };
        let (lo, hi) = scene.interior();
        let r = scene.fingers.radius;
        let (a, b) = self.finger_centres(width);
        for p in [a, b] {
            if (0..2).any(|ax| p[ax] - r < lo[ax] || p[ax] + r > hi[ax]) {
                return Err(err(format!(
                    "a finger opened to {width:.4} m at ({:.4}, {:.4}) leaves the domain interior x ∈ [{:.4}, {:.4}], y ∈ [{:.4}, {:.4}]",
                    p[0], p[1], lo[0], hi[0], lo[1], hi[1]
                )));
            }
        }
        let g = &scene.grip;
        let frames = if g.opening_frames > 0 {
            g.closing_frames.min(g.opening_frames)
        } else {
            g.closing_frames
        };
        let per_substep = 0.5 * (width - self.l) / (frames * scene.time.substeps_per_frame) as f64;
        if per_substep > 0.25 * scene.grid.dx {
            return Err(err(format!(
                "from {width:.4} m open the fingers would move {per_substep:.2e} m per substep, more than a quarter cell ({:.2e} m): use more frames or a smaller stroke",
                0.25 * scene.grid.dx
            )));
        }
        Ok(())
    }
}

/// Poses of the two fingers at the end of a frame (world m).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FingerFrame {
    /// Frame index (1-based: frame k is the state after k frames).
    pub frame: usize,
    /// Index of the grip being executed, if any.
    pub grip: Option<usize>,
    /// "close", "open" or "rest".
    pub phase: String,
    /// Left finger centre, `None` when the gripper is lifted away.
    pub left: Option<[f64; 3]>,
    /// Right finger centre.
    pub right: Option<[f64; 3]>,
    /// Gripper rotation about z (rad).
    pub rz: f64,
    /// Distance between the finger centres (m).
    pub width: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_and_finger_convention() {
        let g = Grip::parse("0.01, 0, 0.08, 0, 0.03").unwrap();
        let (l, r) = g.finger_centres(0.03);
        assert!((l[0] - 0.025).abs() < 1e-12 && (r[0] + 0.005).abs() < 1e-12);
        // rz = atan2(y_l − y_r, x_l − x_r)
        let g = Grip { rz: 1.0, ..g };
        let (l, r) = g.finger_centres(0.05);
        assert!(((l[1] - r[1]).atan2(l[0] - r[0]) - 1.0).abs() < 1e-12);
        assert!(Grip::parse("1,2,3").is_err());
        assert!(Grip::parse("1,2,3,x,5").is_err());
    }
}
