//! The occupancy prediction network (paper Sec. III-B): the four upper cameras' RGB images →
//! class logits over the 100 × 100 × 40 grid (empty, plasticine, gripper, plane), SurroundOcc's
//! structure scaled to train on two CPU cores, supervised by the RGB-D ground-truth pipeline's
//! `occ_gt.npy`.
//!
//! Entry points: [`model::OccNetConfig::preset`], [`OccNet`] (network + configuration; its
//! [`OccNet::rig`] and [`OccNet::predict`]), [`views::Views`] (images checked, resampled and
//! normalised), [`loss::total_loss`], [`train::train_step`], [`file::save`] / [`file::load`].
#![warn(missing_docs)]

pub mod error;
pub mod file;
pub mod geometry;
pub mod loss;
pub mod model;
pub mod sampling;
pub mod train;
pub mod views;

use burn::tensor::Device;
use clayform_geom::io::png::RgbImage;
use clayform_geom::{Camera, GridSpec};
use rayon::prelude::*;

pub use error::{PerceiveError, Result};
use geometry::Rig;
use model::{CLASSES, OccNetConfig, OccNetModule, Outputs};
use views::Views;

/// A network and the configuration it was built from.
#[derive(Clone, Debug)]
pub struct OccNet {
    /// Its shape.
    pub config: OccNetConfig,
    /// Its parameters.
    pub module: OccNetModule,
    /// The cross-entropy weights it was trained with. Weighted cross-entropy is minimised by
    /// q_c ∝ w_c·p_c, so [`OccNet::predict`] divides them out (subtracts ln w_c from the
    /// logits) to recover the classes' probabilities; ones for a fresh network.
    pub class_weights: [f32; CLASSES],
}

/// One frame's prediction on the full grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Prediction {
    /// The most probable class of every voxel (x-major, z fastest).
    pub classes: Vec<u8>,
    /// Probability that the voxel is occupied (1 − p(empty)).
    pub occupancy: Vec<f32>,
}

impl OccNet {
    /// A freshly initialised network.
    pub fn new(config: OccNetConfig, device: &Device) -> Result<OccNet> {
        let module = OccNetModule::new(&config, device)?;
        Ok(OccNet {
            config,
            module,
            class_weights: [1.0; CLASSES],
        })
    }

    /// The same network with its reference-point attentions sampling by `sampling`: how a
    /// network trained on the nearest pixel is fine-tuned to sample bilinearly. Sampling has no
    /// parameters, so the weights carry over unchanged (the deformable scales sample
    /// bilinearly whatever it says).
    pub fn with_sampling(mut self, sampling: model::Sampling) -> OccNet {
        for s in &mut self.config.scales {
            s.sampling = sampling;
        }
        self.module = self.module.with_sampling(sampling);
        self
    }

    /// The reference points of `cameras` (the views' cameras, in order) for this network.
    pub fn rig(&self, cameras: &[Camera], device: &Device) -> Result<Rig> {
        if cameras.len() != self.config.views {
            return Err(PerceiveError::Input(format!(
                "the occupancy network takes {} views, got {} cameras",
                self.config.views,
                cameras.len()
            )));
        }
        let windows = geometry::windows(cameras, &self.config.window, self.config.image)?;
        Rig::new(
            &geometry::network_cameras(cameras, &windows, self.config.image),
            &GridSpec::occupancy(),
            &self.config.query_factors(),
            device,
        )
    }

    /// The network's input from `images` seen by `cameras` (checked against them; each
    /// camera's window of its configuration resampled to its input size).
    pub fn views(&self, images: &[&RgbImage], cameras: &[Camera]) -> Result<Views> {
        Views::new(images, cameras, &self.config)
    }

    /// The same network reading each view's `window`: how a network trained on whole images
    /// is fine-tuned on a workspace window. Windows have no parameters; the features the
    /// weights learnt are of another scale until it is.
    pub fn with_window(mut self, window: model::Window) -> OccNet {
        self.config.window = window;
        self
    }

    /// Logits of every supervised scale.
    pub fn forward(&self, views: &Views, rig: &Rig, device: &Device) -> Outputs {
        self.module.forward(views.tensor(None, device), rig)
    }

    /// The full grid's classes and occupancy probability (1 − p(empty)), the training's class
    /// weights divided out.
    pub fn predict(&self, views: &Views, rig: &Rig, device: &Device) -> Result<Prediction> {
        let mut logits = self.module.infer(views.tensor(None, device), rig);
        let prior: Vec<f32> = self.class_weights.iter().map(|w| w.ln()).collect();
        let n = logits.len() / CLASSES;
        let mut classes = vec![0u8; n];
        let mut occupancy = vec![0f32; n];
        logits
            .par_chunks_mut(CLASSES)
            .zip(classes.par_iter_mut().zip(occupancy.par_iter_mut()))
            .for_each(|(row, (class, occ))| {
                for (l, p) in row.iter_mut().zip(&prior) {
                    *l -= p;
                }
                let mut best = 0;
                for c in 1..CLASSES {
                    if row[c] > row[best] {
                        best = c;
                    }
                }
                let top = row[best];
                let sum: f32 = row.iter().map(|&l| (l - top).exp()).sum();
                *class = best as u8;
                *occ = 1.0 - (row[0] - top).exp() / sum;
            });
        Ok(Prediction { classes, occupancy })
    }
}
