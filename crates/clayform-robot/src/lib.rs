//! The world the closed loop acts on: a [`Robot`] that executes
//! grips and reports the finger poses it went through, and [`Cameras`] that capture synchronised
//! RGB(-D) frames with their calibration. Two backends implement both: [`sim::SimWorld`] (the
//! simulator and its rendered cameras) and [`ros::RosRig`] (a real robot and cameras over ROS 1).
//!
//! The loop never sees a backend's internals: it gets [`Capture`]s, sends [`Grip`]s and reads
//! back [`Executed`] records, so the same planner code drives both.

pub mod image;
pub mod rig;
pub mod ros;
pub mod sim;

use clayform_geom::io::png::{DepthImage, RgbImage};
use clayform_geom::{Camera, Capsule};
pub use clayform_sim::Grip;

/// Errors of the robot backends. Each message names the topic, file or camera at fault.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// A rig file that cannot be used.
    #[error("{0}")]
    Config(String),
    /// The ROS master, a topic or the robot did not answer as it must.
    #[error("{0}")]
    Ros(String),
    /// An image or camera calibration that cannot be used.
    #[error("{0}")]
    Camera(String),
    /// The simulator refused or failed the grip.
    #[error(transparent)]
    Sim(#[from] clayform_sim::SimError),
}

/// Result of this crate.
pub type Result<T> = std::result::Result<T, RobotError>;

/// One camera's frame: the calibrated camera (intrinsics at the image size) and its images.
#[derive(Clone, Debug)]
pub struct CameraFrame {
    /// The camera's name in the rig or scene.
    pub name: String,
    /// Calibration: intrinsics at this image size, world-from-camera extrinsics.
    pub camera: Camera,
    /// 8-bit sRGB.
    pub rgb: RgbImage,
    /// 16-bit depth in millimetres (0 = no return); `None` for an RGB-only camera.
    pub depth: Option<DepthImage>,
}

/// A synchronised set of frames, one per camera, and the fingers where they were known then.
#[derive(Clone, Debug)]
pub struct Capture {
    /// One frame per camera, in the rig's (or scene's) order.
    pub frames: Vec<CameraFrame>,
    /// The finger capsules at capture time (world frame); empty when the gripper is away or
    /// its pose is unknown.
    pub fingers: Vec<Capsule>,
}

/// The finger centres at one instant of a grip (world frame, metres).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct FingerSample {
    /// Seconds since the grip was sent.
    pub t: f64,
    /// Left finger centre.
    pub left: [f64; 3],
    /// Right finger centre.
    pub right: [f64; 3],
}

/// What the robot reports of an executed grip.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Executed {
    /// The finger poses the grip went through, in time order.
    pub fingers: Vec<FingerSample>,
    /// Wall-clock seconds from sending the grip to its completion.
    pub seconds: f64,
}

/// A robot with a parallel two-finger gripper.
pub trait Robot {
    /// Executes grip number `index` (0-based) and returns when it is done: fingers open over
    /// `(x, y, z)` rotated by `rz`, close to `l`, open, lift (docs/ARCHITECTURE.md, "Frames, units, conventions").
    fn execute(&mut self, grip: &Grip, index: usize) -> Result<Executed>;

    /// Opens the gripper. The closed loop sends it last, however the run ends.
    fn open(&mut self) -> Result<()>;
}

/// A set of calibrated cameras looking at the workspace.
pub trait Cameras {
    /// Frames of every camera taken after this call began, synchronised.
    fn capture(&mut self) -> Result<Capture>;
}
