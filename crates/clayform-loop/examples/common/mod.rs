//! What the examples share: the tabletop scene (`configs/tabletop.toml`), its RGB-D
//! pipeline's settings and the shipped `ours` model.
// Each example is its own crate and uses part of this module.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use anyhow::Context;
use burn::tensor::Device;
use clayform_data::DatasetSpec;
use clayform_dynamics::Dynamics;
use clayform_occgt::OccGtConfig;

/// The tabletop scene and the model the examples plan with.
pub struct Tabletop {
    /// The scene, its renderer and its `[generate]` (seed 0, one episode).
    pub spec: DatasetSpec,
    /// The RGB-D occupancy pipeline's settings.
    pub occgt: OccGtConfig,
    /// The autodiff CPU device the model lives on.
    pub device: Device,
    /// `models/dyn-ours.mpk`, its weights frozen (only grips are optimised).
    pub model: Dynamics,
}

/// The repository the example is built in.
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The tabletop scene's file and text.
fn scene_text() -> anyhow::Result<(PathBuf, String)> {
    let scene_file = root().join("configs/tabletop.toml");
    let text = std::fs::read_to_string(&scene_file).context("configs/tabletop.toml")?;
    Ok((scene_file, text))
}

/// The tabletop scene alone, for an example that plans nothing.
pub fn scene_spec() -> anyhow::Result<DatasetSpec> {
    let (scene_file, text) = scene_text()?;
    Ok(DatasetSpec::new(text, &scene_file, 0, 1, None, true)?)
}

/// Loads [`Tabletop`] from the repository the example is built in.
pub fn tabletop() -> anyhow::Result<Tabletop> {
    let root = root();
    let (scene_file, text) = scene_text()?;
    let spec = DatasetSpec::new(text.clone(), &scene_file, 0, 1, None, true)?;
    let occgt = OccGtConfig::from_toml(&text, &scene_file)?;
    let device = Device::flex().autodiff();
    let mut model =
        clayform_dynamics::file::load(&root.join("models/dyn-ours.mpk"), None, &device)?.model;
    model.net = burn::module::Module::no_grad(model.net);
    Ok(Tabletop {
        spec,
        occgt,
        device,
        model,
    })
}
