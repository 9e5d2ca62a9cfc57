//! The rig file (`configs/rig.toml`): the ROS topics of a real robot and its cameras, and the
//! cameras' extrinsics from a one-off calibration (the paper calibrates once). Intrinsics come
//! from each camera's `sensor_msgs/CameraInfo`. docs/ROS.md documents every key.

use std::path::Path;

use clayform_geom::Isometry;
use serde::Deserialize;

use crate::{Result, RobotError};

/// One calibrated camera of the rig.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RigCamera {
    /// Name used in messages and reports.
    pub name: String,
    /// `sensor_msgs/Image` topic of the colour stream.
    pub color: String,
    /// `sensor_msgs/Image` topic of the depth stream registered to the colour image (16UC1 mm
    /// or 32FC1 m); absent for an RGB-only camera.
    #[serde(default)]
    pub depth: Option<String>,
    /// `sensor_msgs/CameraInfo` topic of the colour stream (its `K` and size are used; the
    /// images must be rectified).
    pub info: String,
    /// World-from-camera 4×4, row-major, OpenCV camera frame (x right, y down, z forward).
    pub world_from_camera: [[f64; 4]; 4],
}

/// Topic names of the grip protocol (docs/ROS.md).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Topics {
    /// `geometry_msgs/PoseStamped`: the grip pose; `header.seq` numbers the grip from 1.
    pub grip: String,
    /// `std_msgs/Float64`: the grip's final finger distance `l` (m), sent before the pose.
    pub width: String,
    /// `std_msgs/String`: gripper commands (`open`).
    pub command: String,
    /// `std_msgs/String` from the robot: `done N`, `failed N: why`, `opened`.
    pub done: String,
}

impl Default for Topics {
    fn default() -> Self {
        Topics {
            grip: "/clayform/grip".into(),
            width: "/clayform/grip_width".into(),
            command: "/clayform/gripper".into(),
            done: "/clayform/grip_done".into(),
        }
    }
}

/// The tf frames of the fingers (origin at the finger's centre).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct FingerFrames {
    /// Left finger frame.
    pub left: String,
    /// Right finger frame.
    pub right: String,
}

impl Default for FingerFrames {
    fn default() -> Self {
        FingerFrames {
            left: "left_finger".into(),
            right: "right_finger".into(),
        }
    }
}

fn default_world() -> String {
    "world".into()
}
fn default_timeout() -> f64 {
    10.0
}
fn default_grip_timeout() -> f64 {
    120.0
}
fn default_sync() -> f64 {
    0.5
}

/// A robot rig on ROS 1.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Rig {
    /// The tf frame that is clayform's world frame (z up, origin at the plane's centre).
    #[serde(default = "default_world")]
    pub world_frame: String,
    /// Seconds to wait for a camera's fresh frame or for tf.
    #[serde(default = "default_timeout")]
    pub timeout_s: f64,
    /// Seconds to wait for the robot to acknowledge a grip.
    #[serde(default = "default_grip_timeout")]
    pub grip_timeout_s: f64,
    /// Largest spread of the header stamps of one capture's images (s).
    #[serde(default = "default_sync")]
    pub sync_tolerance_s: f64,
    /// Grip protocol topics.
    #[serde(default)]
    pub topics: Topics,
    /// Finger tf frames.
    #[serde(default)]
    pub fingers: FingerFrames,
    /// The cameras, in the order the occupancy pipeline reads them.
    #[serde(rename = "camera")]
    pub cameras: Vec<RigCamera>,
}

impl RigCamera {
    /// The extrinsics as an isometry, checked to be a rigid transform.
    pub fn extrinsics(&self) -> std::result::Result<Isometry, String> {
        let m = nalgebra::Matrix4::from_fn(|i, j| self.world_from_camera[i][j]);
        if m.iter().any(|v| !v.is_finite()) {
            return Err("world_from_camera has a non-finite entry".into());
        }
        if (m.fixed_view::<1, 4>(3, 0) - nalgebra::RowVector4::new(0.0, 0.0, 0.0, 1.0)).norm()
            > 1e-9
        {
            return Err("world_from_camera's last row is not [0, 0, 0, 1]".into());
        }
        let r = m.fixed_view::<3, 3>(0, 0).into_owned();
        if (r.transpose() * r - nalgebra::Matrix3::identity()).norm() > 1e-3
            || (r.determinant() - 1.0).abs() > 1e-3
        {
            return Err(
                "world_from_camera's rotation is not a rotation (RᵀR ≠ I or det ≠ 1)".into(),
            );
        }
        let rot = nalgebra::Rotation3::from_matrix_unchecked(r);
        Ok(Isometry::from_parts(
            nalgebra::Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
            nalgebra::UnitQuaternion::from_rotation_matrix(&rot),
        ))
    }
}

impl Rig {
    /// Parses and checks a rig; `path` names the file in errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<Rig> {
        let bad = |m: String| RobotError::Config(format!("{}: {m}", path.display()));
        let rig: Rig = toml::from_str(text).map_err(|e| {
            bad(e
                .to_string()
                .lines()
                .filter(|l| !l.trim().is_empty())
                .collect::<Vec<_>>()
                .join(" "))
        })?;
        if rig.cameras.is_empty() {
            return Err(bad("no [[camera]]".into()));
        }
        for (what, v) in [
            ("timeout_s", rig.timeout_s),
            ("grip_timeout_s", rig.grip_timeout_s),
            ("sync_tolerance_s", rig.sync_tolerance_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(format!(
                    "{what} = {v}: must be a positive number of seconds"
                )));
            }
        }
        let mut names = std::collections::BTreeSet::new();
        let t = &rig.topics;
        let mut topics: Vec<(String, &str)> = vec![
            ("topics.grip".into(), &t.grip),
            ("topics.width".into(), &t.width),
            ("topics.command".into(), &t.command),
            ("topics.done".into(), &t.done),
        ];
        for c in &rig.cameras {
            if !names.insert(c.name.as_str()) {
                return Err(bad(format!("two cameras named `{}`", c.name)));
            }
            c.extrinsics()
                .map_err(|m| bad(format!("camera `{}`: {m}", c.name)))?;
            topics.push((format!("camera `{}` color", c.name), &c.color));
            topics.push((format!("camera `{}` info", c.name), &c.info));
            if let Some(d) = &c.depth {
                topics.push((format!("camera `{}` depth", c.name), d));
            }
        }
        for (what, topic) in topics {
            let ok = topic.starts_with('/')
                && topic.len() > 1
                && topic
                    .chars()
                    .all(|ch| ch.is_ascii_alphanumeric() || "/_".contains(ch));
            if !ok {
                return Err(bad(format!(
                    "{what}: `{topic}` is not a global ROS name (/a/b_c)"
                )));
            }
        }
        for (what, f) in [
            ("world_frame", &rig.world_frame),
            ("fingers.left", &rig.fingers.left),
            ("fingers.right", &rig.fingers.right),
        ] {
            if f.trim_start_matches('/').is_empty() {
                return Err(bad(format!("{what} is empty")));
            }
        }
        Ok(rig)
    }

    /// Reads and checks the rig file at `path`.
    pub fn load(path: &Path) -> Result<Rig> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| RobotError::Config(format!("{}: {e}", path.display())))?;
        Rig::from_toml(&text, path)
    }

    /// The rig text for `cameras` (name and world-from-camera): one camera per entry, with the
    /// RealSense driver's topic names under `/NAME/` (other characters than letters and digits
    /// turned into `_`). `clayform rig` writes it.
    pub fn template(cameras: &[(String, Isometry)]) -> String {
        let mut s = String::from(
            "# A robot rig for `clayform shape --robot ros` (docs/ROS.md). Written by `clayform rig`;\n\
             # replace world_from_camera with your calibration and the topics with your drivers'.\n\
             world_frame = \"world\"\n\
             timeout_s = 10.0\n\
             grip_timeout_s = 120.0\n\
             sync_tolerance_s = 0.5\n\n\
             [topics]\n\
             grip = \"/clayform/grip\"\n\
             width = \"/clayform/grip_width\"\n\
             command = \"/clayform/gripper\"\n\
             done = \"/clayform/grip_done\"\n\n\
             [fingers]\n\
             left = \"left_finger\"\n\
             right = \"right_finger\"\n",
        );
        for (name, iso) in cameras {
            // ROS names allow letters, digits and underscores only.
            let ns: String = name
                .chars()
                .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                .collect();
            let m = iso.to_homogeneous();
            let rows: Vec<String> = (0..4)
                .map(|i| {
                    let r: Vec<String> = (0..4).map(|j| format!("{:.9}", m[(i, j)])).collect();
                    format!("    [{}],", r.join(", "))
                })
                .collect();
            s += &format!(
                "\n[[camera]]\nname = \"{name}\"\ncolor = \"/{ns}/color/image_raw\"\n\
                 depth = \"/{ns}/aligned_depth_to_color/image_raw\"\n\
                 info = \"/{ns}/color/camera_info\"\nworld_from_camera = [\n{}\n]\n",
                rows.join("\n")
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn iso() -> Isometry {
        Isometry::from_parts(
            nalgebra::Translation3::new(0.1, -0.2, 0.3),
            nalgebra::UnitQuaternion::from_euler_angles(2.0, 0.3, -1.0),
        )
    }

    #[test]
    fn template_round_trips() {
        let text = Rig::template(&[
            ("top".into(), iso()),
            ("side-1".into(), Isometry::identity()),
        ]);
        let rig = Rig::from_toml(&text, Path::new("rig.toml")).unwrap();
        assert_eq!(rig.cameras.len(), 2);
        assert_eq!(rig.topics, Topics::default());
        let back = rig.cameras[0].extrinsics().unwrap();
        assert!((back.to_homogeneous() - iso().to_homogeneous()).norm() < 1e-8);
        assert_eq!(
            rig.cameras[1].depth.as_deref(),
            Some("/side_1/aligned_depth_to_color/image_raw")
        );
    }

    #[test]
    fn bad_rigs_are_named() {
        let good = Rig::template(&[("top".into(), iso())]);
        let check = |text: &str, want: &str| {
            let e = Rig::from_toml(text, Path::new("configs/rig.toml")).unwrap_err();
            let m = e.to_string();
            assert!(m.starts_with("configs/rig.toml: "), "{m}");
            assert!(m.contains(want), "{m}");
            assert!(!m.contains('\n'), "{m}");
        };
        check("world_frame = \"world\"\ncamera = []\n", "no [[camera]]");
        check(
            &good.replace("timeout_s = 10.0", "timeout_s = -1.0"),
            "timeout_s = -1",
        );
        check(
            &good.replace("/top/color/image_raw", "top color"),
            "not a global ROS name",
        );
        check(&format!("{good}\nbogus = 1\n"), "bogus");
        // A scaled rotation is not a calibration.
        let scaled = good.replace(&format!("{:.9}", iso().to_homogeneous()[(0, 0)]), "3.0");
        check(&scaled, "not a rotation");
        let twice = format!("{good}{}", &good[good.find("[[camera]]").unwrap()..]);
        check(&twice, "two cameras named `top`");
    }
}
