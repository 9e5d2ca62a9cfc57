//! The finger nodes of a grip at the dynamics model's steps, as a differentiable function of the
//! grip's parameters: what the MPC's L-BFGS differentiates the rollout through.
//!
//! It follows the simulator's execution exactly (`clayform-sim`'s `Simulator::grip`): the
//! fingers start `start_width` apart (the open width, or wider where the object reaches
//! further), close at a constant rate to `l` over the closing frames, open at a constant rate
//! back over the opening frames; left finger at `+w/2·(cos rz, sin rz)` from the centre.

use burn::tensor::{Device, Tensor, TensorData};

use crate::{PlanError, Result};

/// What the trajectory needs to know of the gripper, the scene and the model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FingerModel {
    /// Capsule radius (m).
    pub radius: f64,
    /// Capsule length tip to tip (m).
    pub length: f64,
    /// Frames closing, then opening.
    pub closing_frames: usize,
    /// Frames opening.
    pub opening_frames: usize,
    /// Frames per model step.
    pub stride: usize,
    /// Nodes per finger.
    pub nodes: usize,
    /// Length of the lowest part of the axis that carries them (m).
    pub reach: f64,
}

impl FingerModel {
    /// The gripper of `radius` and tip-to-tip `length` executing grips of `closing_frames` +
    /// `opening_frames`, seen at the steps and finger nodes of the model configured by `model`.
    pub fn new(
        radius: f64,
        length: f64,
        closing_frames: usize,
        opening_frames: usize,
        model: &clayform_dynamics::DynamicsConfig,
    ) -> FingerModel {
        FingerModel {
            radius,
            length,
            closing_frames,
            opening_frames,
            stride: model.stride,
            nodes: model.finger_nodes,
            reach: model.finger_reach,
        }
    }
}

/// Finger distance (as a fraction from `start` (0) to `l` (1)) after `frame` frames of a grip.
fn closure(frame: usize, m: &FingerModel) -> f64 {
    if frame <= m.closing_frames {
        frame as f64 / m.closing_frames.max(1) as f64
    } else {
        let back = (frame - m.closing_frames) as f64 / m.opening_frames.max(1) as f64;
        1.0 - back.min(1.0)
    }
}

/// The finger nodes `[2·nodes, 3]` (left finger's first, tip up) at every model step of a grip
/// (step 0: before closing) for `grip` = `[x, y, z, rz, l]` (`[5]`, tracked by autodiff if it
/// requires gradients), starting `start_width` apart.
pub fn finger_steps(
    grip: &Tensor<1>,
    start_width: f64,
    m: &FingerModel,
    device: &Device,
) -> Result<Vec<Tensor<2>>> {
    let frames = m.closing_frames + m.opening_frames;
    if m.stride == 0 || !frames.is_multiple_of(m.stride) || m.nodes == 0 {
        return Err(PlanError::Input(format!(
            "a grip of {frames} frames does not divide into steps of {}",
            m.stride
        )));
    }
    let g = |i: usize| grip.clone().narrow(0, i, 1);
    let (x, y, z, rz, l) = (g(0), g(1), g(2), g(3), g(4));
    let (c, s) = (rz.clone().cos(), rz.sin());
    // Node heights above the capsule's lower axis end, the same for both fingers.
    let half_h = 0.5 * m.length - m.radius;
    let span = m.reach.min(2.0 * half_h);
    let offsets: Vec<f32> = (0..m.nodes)
        .map(|i| {
            let t = if m.nodes > 1 {
                i as f64 / (m.nodes - 1) as f64
            } else {
                0.5
            };
            (t * span - half_h) as f32
        })
        .collect();
    let dz = Tensor::<1>::from_data(TensorData::new(offsets, [m.nodes]), device);
    let mut out = Vec::new();
    for step in 0..=frames / m.stride {
        let f = closure(step * m.stride, m);
        // w = start − f·(start − l)
        let w = l.clone().mul_scalar(f).add_scalar(start_width * (1.0 - f));
        let half = w.mul_scalar(0.5);
        let mut sides = Vec::with_capacity(2);
        for sign in [1.0f32, -1.0] {
            let cx = x.clone() + c.clone() * half.clone().mul_scalar(sign);
            let cy = y.clone() + s.clone() * half.clone().mul_scalar(sign);
            let col = |v: Tensor<1>| v.unsqueeze_dim::<2>(1).expand([m.nodes, 1]);
            let zs = (dz.clone() + z.clone().expand([m.nodes])).unsqueeze_dim::<2>(1);
            sides.push(Tensor::cat(vec![col(cx), col(cy), zs], 1));
        }
        out.push(Tensor::cat(sides, 0));
    }
    Ok(out)
}
