//! The occupancy network on a stored dataset's frames: its views of a frame, and the
//! prediction of one (`predict`, `eval occnet`, `eval state --method occ-pred`).

use std::path::Path;

use anyhow::Context;
use burn::tensor::Device;
use clayform_data::Dataset;
use clayform_geom::io::png::RgbImage;
use clayform_perceive::model::OccNetConfig;
use clayform_perceive::views::Views;
use clayform_perceive::{Prediction, file};

/// The network's views of one frame: the cameras above the plane.
pub(crate) fn views(ds: &Dataset, e: usize, f: usize, cfg: &OccNetConfig) -> anyhow::Result<Views> {
    let images = ds
        .upper
        .iter()
        .map(|&c| ds.rgb(e, f, c))
        .collect::<Result<Vec<_>, _>>()?;
    let refs: Vec<&RgbImage> = images.iter().collect();
    Views::new(&refs, &ds.upper_cameras(), cfg)
        .with_context(|| ds.frame_dir(e, f).display().to_string())
}

/// Refuses a network (`who`) that takes another number of views than `ds` has cameras above
/// the plane.
pub(crate) fn check_views(ds: &Dataset, views: usize, who: &str) -> anyhow::Result<()> {
    if ds.upper.len() != views {
        anyhow::bail!(
            "{}: {} cameras above the plane; {who} takes {views} views",
            ds.dir.display(),
            ds.upper.len()
        );
    }
    Ok(())
}

/// The prediction of one stored frame.
pub(crate) struct Predictor {
    pub(crate) loaded: file::Loaded,
    rig: clayform_perceive::geometry::Rig,
    pub(crate) ds: Dataset,
    device: Device,
}

impl Predictor {
    /// The network `model` on the dataset in `dir`.
    pub(crate) fn new(dir: &Path, model: &Path, device: Device) -> anyhow::Result<Predictor> {
        let ds = Dataset::open(dir)?;
        let loaded = file::load(model, &device)?;
        check_views(&ds, loaded.net.config.views, &model.display().to_string())?;
        let rig = loaded.net.rig(&ds.upper_cameras(), &device)?;
        Ok(Predictor {
            loaded,
            rig,
            ds,
            device,
        })
    }

    /// Frame `f` of episode `e`, predicted.
    pub(crate) fn predict(&self, e: usize, f: usize) -> anyhow::Result<Prediction> {
        let net = &self.loaded.net;
        let views = views(&self.ds, e, f, &net.config)?;
        Ok(net.predict(&views, &self.rig, &self.device)?)
    }
}
