//! What the examples share: the tabletop scene (`configs/tabletop.toml`), its RGB-D
//! pipeline's settings and the shipped `ours` model.
use std::path::Path;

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

/// Loads [`Tabletop`] from the repository the example is built in.
pub fn tabletop() -> anyhow::Result<Tabletop> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let scene_file = root.join("configs/tabletop.toml");
    let text = std::fs::read_to_string(&scene_file).context("configs/tabletop.toml")?;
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
