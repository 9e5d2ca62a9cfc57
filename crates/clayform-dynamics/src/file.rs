//! Model and checkpoint files.
//!
//! A file is `MAGIC`, the header's length (u32, little-endian), the header (JSON: format,
//! writer, the model's configuration, how it was trained, and the length and sha256 of every
//! section), then the sections back to back — `model` (burn's burnpack record of the
//! networks) and, in checkpoints, `optimizer` (Adam's state). Reading checks every one of
//! those, so that a file of another variant, another format or one cut short is refused with
//! what is wrong instead of loading garbage.

use std::path::Path;

use burn::module::Module;
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::{DynamicsError, Result};
use crate::model::{Dynamics, DynamicsConfig, Variant};

/// First bytes of every clayform dynamics file.
pub const MAGIC: &[u8; 13] = b"clayform-dyn\n";
/// Layout version this build writes and reads.
pub const FORMAT: u32 = 1;

/// How a model was trained.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainingRecord {
    /// The command line that trained it.
    pub command: String,
    /// The dataset directory.
    pub dataset: String,
    /// sha256 of the dataset's `dataset.json` (its generation arguments: which dataset).
    #[serde(alias = "dataset_manifest_sha256")]
    pub dataset_sha256: String,
    /// Episodes trained on (the rest are held out).
    pub train_episodes: Vec<usize>,
    /// Preset name.
    pub preset: String,
    /// Epochs asked for.
    pub epochs: usize,
    /// Epochs done.
    pub epochs_done: usize,
    /// Adam's learning rate.
    pub learning_rate: f64,
    /// Steps unrolled per training sample.
    pub horizon: usize,
    /// Training DCD's α (1/m²).
    pub dcd_alpha: f64,
    /// Training DCD's λ.
    pub dcd_lambda: f64,
    /// Shuffling seed.
    pub seed: u64,
    /// Mean training loss of every epoch.
    pub loss_history: Vec<f64>,
    /// Training wall time so far (s).
    pub seconds: f64,
    /// What the states after a grip's first were: `observed` (each frame's own, matched by
    /// optimal transport) or `material` (the first carried along by the simulator's particles).
    #[serde(default = "observed")]
    pub targets: String,
    /// Whether each sample was taken under a random symmetry of the square (x/y swaps and
    /// mirrors).
    #[serde(default)]
    pub augment: bool,
}

fn observed() -> String {
    "observed".into()
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Section {
    name: String,
    bytes: u64,
    sha256: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Header {
    format: u32,
    writer: String,
    config: DynamicsConfig,
    training: TrainingRecord,
    sections: Vec<Section>,
}

fn hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn model_error(path: &Path, why: impl Into<String>) -> DynamicsError {
    DynamicsError::ModelFile {
        path: path.display().to_string(),
        why: why.into(),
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
    let mut payloads: Vec<(&str, &[u8])> = vec![("model", &record)];
    if let Some(o) = optimizer {
        payloads.push(("optimizer", o));
    }
    let header = Header {
        format: FORMAT,
        writer: format!("clayform-dynamics {}", env!("CARGO_PKG_VERSION")),
        config: model.config.clone(),
        training: training.clone(),
        sections: payloads
            .iter()
            .map(|(name, b)| Section {
                name: name.to_string(),
                bytes: b.len() as u64,
                sha256: hex(b),
            })
            .collect(),
    };
    let json = serde_json::to_vec(&header).map_err(|e| model_error(path, e.to_string()))?;
    let mut out = Vec::with_capacity(json.len() + record.len() + 64);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(&json);
    for (_, b) in &payloads {
        out.extend_from_slice(b);
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| DynamicsError::Io(format!("{}: {e}", dir.display())))?;
    }
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, &out)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| DynamicsError::Io(format!("{}: {e}", path.display())))
}

/// Reads a model file; `expect` refuses a file of another variant.
pub fn load(path: &Path, expect: Option<Variant>, device: &Device) -> Result<Loaded> {
    let bytes =
        std::fs::read(path).map_err(|e| DynamicsError::Io(format!("{}: {e}", path.display())))?;
    if bytes.len() < MAGIC.len() + 4 || &bytes[..MAGIC.len()] != MAGIC {
        return Err(model_error(path, "not a clayform dynamics model file"));
    }
    let n = u32::from_le_bytes(bytes[MAGIC.len()..MAGIC.len() + 4].try_into().expect("4")) as usize;
    let start = MAGIC.len() + 4;
    if bytes.len() < start + n {
        return Err(model_error(
            path,
            format!("truncated: the header alone needs {} bytes", start + n),
        ));
    }
    // The format number first, so that a newer layout is named as such.
    let raw: serde_json::Value = serde_json::from_slice(&bytes[start..start + n])
        .map_err(|e| model_error(path, format!("unreadable header: {e}")))?;
    let format = raw.get("format").and_then(|f| f.as_u64()).unwrap_or(0);
    if format != FORMAT as u64 {
        return Err(model_error(
            path,
            format!("model file format {format}; this build reads format {FORMAT}"),
        ));
    }
    let header: Header = serde_json::from_value(raw)
        .map_err(|e| model_error(path, format!("unreadable header: {e}")))?;
    if let Some(v) = expect
        && header.config.variant != v
    {
        return Err(model_error(
            path,
            format!("holds a `{}` model, not `{v}`", header.config.variant),
        ));
    }
    let need: u64 = header.sections.iter().map(|s| s.bytes).sum::<u64>() + (start + n) as u64;
    if (bytes.len() as u64) < need {
        return Err(model_error(
            path,
            format!("truncated: {} bytes of {need}", bytes.len()),
        ));
    }
    let mut at = start + n;
    let mut model = None;
    let mut optimizer = None;
    for s in &header.sections {
        let b = &bytes[at..at + s.bytes as usize];
        at += s.bytes as usize;
        if hex(b) != s.sha256 {
            return Err(model_error(
                path,
                format!("section `{}` is corrupt (sha256 mismatch)", s.name),
            ));
        }
        match s.name.as_str() {
            "model" => model = Some(Bytes::from_bytes_vec(b.to_vec())),
            "optimizer" => optimizer = Some(Bytes::from_bytes_vec(b.to_vec())),
            other => return Err(model_error(path, format!("unknown section `{other}`"))),
        }
    }
    let record = model.ok_or_else(|| model_error(path, "no `model` section"))?;
    let record = ModuleRecord::from_bytes(record)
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
        optimizer,
    })
}
