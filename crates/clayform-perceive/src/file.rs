//! Occupancy network files and checkpoints (`clayform_nn::container`'s layout): the network's
//! configuration, how it was trained, the cameras it was trained with, and burn's record of
//! the parameters (plus Adam's state in checkpoints).

use std::path::Path;

use burn::module::Module;
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device};
use clayform_nn::container::{self, ContainerError};
use serde::{Deserialize, Serialize};

use crate::OccNet;
use crate::error::{PerceiveError, Result};
use crate::model::{CLASSES, OccNetConfig, OccNetModule};

/// First bytes of every clayform occupancy network file.
pub const MAGIC: &[u8; 13] = b"clayform-occ\n";
/// Layout version this build writes and reads.
pub const FORMAT: u32 = 1;

/// How a network was trained: the record every trainer keeps, with [`OccNetTraining`].
pub type TrainingRecord = clayform_nn::training::TrainingRecord<OccNetTraining>;

/// What the occupancy network's trainer records besides what every trainer does (its
/// learning rate falls down a cosine to a tenth over the steps: [`crate::train::learning_rate`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct OccNetTraining {
    /// Frames trained on per epoch.
    pub frames: usize,
    /// The label file (`occ_gt.npy`).
    pub labels: String,
    /// Cameras (indices in the dataset) of the views, in order.
    pub cameras: Vec<usize>,
    /// Cross-entropy weight of each class.
    pub class_weights: [f32; CLASSES],
    /// Colour jitter amplitude (factors in 1 ± this).
    pub jitter: f32,
}

fn file_error(e: ContainerError) -> PerceiveError {
    match e {
        ContainerError::File { path, why } => PerceiveError::ModelFile { path, why },
        ContainerError::Io(s) => PerceiveError::Io(s),
    }
}

/// A read file.
#[derive(Debug)]
pub struct Loaded {
    /// The network.
    pub net: OccNet,
    /// How it was trained.
    pub training: TrainingRecord,
    /// Adam's state (checkpoints only).
    pub optimizer: Option<Bytes>,
}

/// Writes the network (and, for a checkpoint, the optimizer's state).
pub fn save(
    path: &Path,
    net: &OccNet,
    training: &TrainingRecord,
    optimizer: Option<&[u8]>,
) -> Result<()> {
    let record =
        net.module
            .clone()
            .into_record()
            .into_bytes()
            .map_err(|e| PerceiveError::ModelFile {
                path: path.display().to_string(),
                why: format!("cannot serialise the network: {e:?}"),
            })?;
    let mut sections: Vec<(&str, &[u8])> = vec![("model", &record)];
    if let Some(o) = optimizer {
        sections.push(("optimizer", o));
    }
    let header = serde_json::json!({
        "writer": format!("clayform-perceive {}", env!("CARGO_PKG_VERSION")),
        "config": net.config,
        "training": training,
    });
    container::write(path, MAGIC, FORMAT, header, &sections).map_err(file_error)
}

/// Reads a network file.
pub fn load(path: &Path, device: &Device) -> Result<Loaded> {
    let c =
        container::read(path, MAGIC, FORMAT, "clayform occupancy network").map_err(file_error)?;
    let bad = |why: String| PerceiveError::ModelFile {
        path: path.display().to_string(),
        why,
    };
    let config: OccNetConfig = serde_json::from_value(c.header["config"].clone())
        .map_err(|e| bad(format!("unreadable configuration: {e}")))?;
    let training: TrainingRecord = serde_json::from_value(c.header["training"].clone())
        .map_err(|e| bad(format!("unreadable training record: {e}")))?;
    let model = c
        .section("model")
        .ok_or_else(|| bad("no `model` section".into()))?;
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(model.to_vec()))
        .map_err(|e| bad(format!("unreadable network: {e:?}")))?;
    let fresh = OccNetModule::new(&config, device)?;
    let module = fresh
        .try_load_record(record)
        .map_err(|e| bad(format!("the network does not fit its configuration: {e:?}")))?;
    Ok(Loaded {
        net: OccNet {
            config,
            module,
            class_weights: training.model.class_weights,
        },
        training,
        optimizer: c
            .section("optimizer")
            .map(|b| Bytes::from_bytes_vec(b.to_vec())),
    })
}
