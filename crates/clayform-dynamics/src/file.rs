//! Model and checkpoint files.
//!
//! `clayform_nn::container`'s layout under `MAGIC`: a JSON header (format, writer, the model's
//! configuration, how it was trained, every section's length and sha256), then the sections —
//! `model` (burn's burnpack record of the networks) and, in checkpoints, `optimizer` (Adam's
//! state). A file of another variant, another format or one cut short is refused with what is
//! wrong instead of loading garbage.

use std::path::Path;

use burn::module::Module;
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device};
use clayform_nn::container::{self, ContainerError};
use clayform_nn::training::Schedule;
use serde::{Deserialize, Serialize};

use crate::error::{DynamicsError, Result};
use crate::model::{Dynamics, DynamicsConfig, Variant};

/// First bytes of every clayform dynamics file.
pub const MAGIC: &[u8; 13] = b"clayform-dyn\n";
/// Layout version this build writes and reads.
pub const FORMAT: u32 = 1;

/// How a model was trained: the record every trainer keeps, with [`DynamicsTraining`].
pub type TrainingRecord = clayform_nn::training::TrainingRecord<DynamicsTraining>;

pub use clayform_nn::training::DatasetUse;

/// What the dynamics' trainer records besides what every trainer does.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DynamicsTraining {
    /// Preset name.
    pub preset: String,
    /// Steps unrolled per training sample.
    pub horizon: usize,
    /// Samples per optimisation step (files without it: 1).
    #[serde(default = "one")]
    pub batch: usize,
    /// Training DCD's α (1/m²).
    pub dcd_alpha: f64,
    /// Training DCD's λ.
    pub dcd_lambda: f64,
    /// Weight of the correspondence term added to the set losses (`train::batch_rollout_loss`;
    /// files without it: 0, the paper's loss alone).
    #[serde(default)]
    pub node_loss: f64,
    /// What the states after a grip's first were: `observed` (each frame's own, matched by
    /// optimal transport) or `material` (the first carried along by the simulator's particles).
    #[serde(default = "observed")]
    pub targets: String,
    /// Whether each sample was taken under a random symmetry of the square (x/y swaps and
    /// mirrors).
    #[serde(default)]
    pub augment: bool,
    /// The learning rate over the epochs: `constant`, or `cosine` (from `learning_rate` down
    /// to a twentieth of it at the last epoch; see [`learning_rate_at`]).
    #[serde(default = "constant")]
    pub schedule: String,
    /// The first epochs, in which the propagation network trained alone on CNN features
    /// held at zero (the CNN not run) before the whole model trained together (files without
    /// it: none).
    #[serde(default)]
    pub gnn_warmup: usize,
}

fn one() -> usize {
    1
}

fn constant() -> String {
    "constant".into()
}

/// The dynamics' cosine ends at a twentieth of the peak. (150 epochs down it lowered
/// `no-cnn`'s loss by a third; docs/HISTORY.md.)
const COSINE: Schedule = Schedule::Cosine { floor: 0.05 };

/// Adam's learning rate in `epoch` (0-based) of the record's `epochs`, by its schedule.
pub fn learning_rate_at(record: &TrainingRecord, epoch: usize) -> f64 {
    match record.model.schedule.as_str() {
        "cosine" if record.epochs > 1 => {
            let t = epoch.min(record.epochs - 1) as f64 / (record.epochs - 1) as f64;
            COSINE.rate(record.learning_rate, t)
        }
        _ => record.learning_rate,
    }
}

fn observed() -> String {
    "observed".into()
}

fn model_error(path: &Path, why: impl Into<String>) -> DynamicsError {
    DynamicsError::ModelFile {
        path: path.display().to_string(),
        why: why.into(),
    }
}

#[derive(Deserialize)]
struct Header {
    config: DynamicsConfig,
    training: TrainingRecord,
}

fn file_error(e: ContainerError) -> DynamicsError {
    match e {
        ContainerError::File { path, why } => DynamicsError::ModelFile { path, why },
        ContainerError::Io(s) => DynamicsError::Io(s),
    }
}

/// A read file: the model, its training record, and any further sections.
#[derive(Debug)]
pub struct Loaded {
    /// The model.
    pub model: Dynamics,
    /// How it was trained.
    pub training: TrainingRecord,
    /// The optimizer's state (checkpoints only).
    pub optimizer: Option<Bytes>,
}

/// Writes `model` (and, for a checkpoint, the optimizer's state) to `path`, through a
/// temporary file renamed into place, so that an interrupted write never leaves a file that
/// looks complete.
pub fn save(
    path: &Path,
    model: &Dynamics,
    training: &TrainingRecord,
    optimizer: Option<&[u8]>,
) -> Result<()> {
    let record = model
        .net
        .clone()
        .into_record()
        .into_bytes()
        .map_err(|e| model_error(path, format!("cannot serialise the networks: {e:?}")))?;
    let mut sections: Vec<(&str, &[u8])> = vec![("model", &record)];
    if let Some(o) = optimizer {
        sections.push(("optimizer", o));
    }
    let header = serde_json::json!({
        "writer": format!("clayform-dynamics {}", env!("CARGO_PKG_VERSION")),
        "config": model.config,
        "training": training,
    });
    container::write(path, MAGIC, FORMAT, header, &sections).map_err(file_error)
}

/// Reads a model file; `expect` refuses a file of another variant.
pub fn load(path: &Path, expect: Option<Variant>, device: &Device) -> Result<Loaded> {
    let c = container::read(path, MAGIC, FORMAT, "clayform dynamics model").map_err(file_error)?;
    let header: Header = serde_json::from_value(c.header.clone())
        .map_err(|e| model_error(path, format!("unreadable header: {e}")))?;
    if let Some(v) = expect
        && header.config.variant != v
    {
        return Err(model_error(
            path,
            format!("holds a `{}` model, not `{v}`", header.config.variant),
        ));
    }
    if let Some((other, _)) = c
        .sections
        .iter()
        .find(|(n, _)| n != "model" && n != "optimizer")
    {
        return Err(model_error(path, format!("unknown section `{other}`")));
    }
    let record = c
        .section("model")
        .ok_or_else(|| model_error(path, "no `model` section"))?;
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(record.to_vec()))
        .map_err(|e| model_error(path, format!("unreadable networks: {e:?}")))?;
    let fresh = Dynamics::new(header.config.clone(), device);
    let net = fresh.net.try_load_record(record).map_err(|e| {
        model_error(
            path,
            format!("networks do not fit the configuration: {e:?}"),
        )
    })?;
    Ok(Loaded {
        model: Dynamics {
            config: header.config,
            net,
        },
        training: header.training,
        optimizer: c
            .section("optimizer")
            .map(|b| Bytes::from_bytes_vec(b.to_vec())),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cosine_schedule_falls_from_the_rate_to_a_twentieth() {
        let r = TrainingRecord {
            learning_rate: 1e-3,
            epochs: 11,
            model: DynamicsTraining {
                schedule: "cosine".into(),
                ..DynamicsTraining::default()
            },
            ..TrainingRecord::default()
        };
        let at = |e| learning_rate_at(&r, e);
        assert!((at(0) - 1e-3).abs() < 1e-15);
        assert!((at(10) - 5e-5).abs() < 1e-15);
        // Halfway, the cosine is at its mean.
        assert!((at(5) - 0.5 * (1e-3 + 5e-5)).abs() < 1e-15);
        assert!((1..11).all(|e| at(e) < at(e - 1)));
        // Epochs past the last (`--resume --epochs` with a smaller count) stay at the floor.
        assert!((at(20) - 5e-5).abs() < 1e-15);
        // Files written before schedules existed train at a constant rate.
        let old = TrainingRecord {
            learning_rate: 1e-3,
            epochs: 11,
            ..TrainingRecord::default()
        };
        assert_eq!(learning_rate_at(&old, 7), 1e-3);
    }

    #[test]
    fn trained_on_gathers_a_datasets_episodes_from_every_entry() {
        let use_of = |sha: &str, e: Vec<usize>| DatasetUse {
            dataset: format!("data/{sha}"),
            dataset_sha256: sha.into(),
            train_episodes: e,
        };
        let r = TrainingRecord {
            dataset_sha256: "a".into(),
            train_episodes: vec![0, 1],
            more_data: vec![use_of("b", vec![0, 4]), use_of("a", vec![1, 2])],
            ..TrainingRecord::default()
        };
        assert_eq!(r.trained_on("a"), vec![0, 1, 2]);
        assert_eq!(r.trained_on("b"), vec![0, 4]);
        assert!(r.trained_on("c").is_empty());
        assert_eq!(r.datasets().len(), 3);
        // Files written before `more_data` read as one dataset.
        let old: TrainingRecord =
            serde_json::from_str(r#"{"command":"c","dataset":"d","dataset_sha256":"a","train_episodes":[3],"preset":"cpu","epochs":1,"epochs_done":1,"learning_rate":0.001,"horizon":1,"dcd_alpha":1.0,"dcd_lambda":0.1,"seed":0,"loss_history":[],"seconds":0.0}"#)
                .unwrap();
        assert_eq!((old.trained_on("a"), old.init), (vec![3], None));
    }
}
