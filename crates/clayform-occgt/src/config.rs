//! The scene file's `[occgt]` section: the platform's size, the region of interest, the colour
//! filter and the parameters of each stage of the pipeline.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{OccGtError, Result};

/// `[occgt]`. Defaults suit the tabletop platform (blue plasticine, grey fingers).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct OccGtConfig {
    /// The platform box `[l, w, h]` (m): points with |x| > l/2, |y| > w/2, z < −`below` or
    /// z > h are dropped (the mask M of Sec. IV-B).
    pub platform: [f64; 3],
    /// How far below the plane's top surface points are still kept (m).
    pub below: f64,
    /// Region of interest around the object and the gripper, min corner (world m).
    pub roi_min: [f64; 3],
    /// Region of interest, max corner.
    pub roi_max: [f64; 3],
    /// Plasticine: hue range (degrees; may wrap, e.g. [340, 20]).
    pub plasticine_hue: [f64; 2],
    /// Plasticine: saturation range.
    pub plasticine_saturation: [f64; 2],
    /// Plasticine: value range.
    pub plasticine_value: [f64; 2],
    /// Gripper: saturation range (grey fingers: low).
    pub gripper_saturation: [f64; 2],
    /// Gripper: value range.
    pub gripper_value: [f64; 2],
    /// DBSCAN neighbourhood radius for the gripper points (m).
    pub dbscan_eps: f64,
    /// DBSCAN: neighbours (itself included) that make a core point.
    pub dbscan_min_points: usize,
    /// Clusters smaller than this are noise, not a finger.
    pub min_finger_points: usize,
    /// Dilation of the known finger capsules in the geometry-prior refinement (m).
    pub dilation: f64,
    /// Neighbours of the PCA normal estimate.
    pub normal_neighbours: usize,
    /// Cell of the Poisson grid (m).
    pub poisson_cell: f64,
    /// Conjugate-gradient iterations at most, per level.
    pub poisson_iterations: usize,
    /// Relative residual at which conjugate gradients stop.
    pub poisson_tolerance: f64,
}

impl Default for OccGtConfig {
    fn default() -> Self {
        OccGtConfig {
            platform: [0.4, 0.4, 0.2],
            below: 0.004,
            roi_min: [-0.1, -0.1, -0.004],
            roi_max: [0.1, 0.1, 0.2],
            plasticine_hue: [195.0, 250.0],
            plasticine_saturation: [0.35, 1.0],
            plasticine_value: [0.06, 1.0],
            gripper_saturation: [0.0, 0.15],
            gripper_value: [0.12, 1.0],
            dbscan_eps: 0.004,
            dbscan_min_points: 6,
            min_finger_points: 40,
            dilation: 0.0015,
            normal_neighbours: 12,
            poisson_cell: 0.002,
            poisson_iterations: 400,
            poisson_tolerance: 1e-6,
        }
    }
}

#[derive(Deserialize)]
struct Sections {
    #[serde(default)]
    occgt: OccGtConfig,
}

impl OccGtConfig {
    /// Parses the `[occgt]` section of a scene file's text; `path` names it in errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<OccGtConfig> {
        let s: Sections = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            OccGtError::Config {
                path: path.to_path_buf(),
                key: line.map_or("toml".into(), |l| format!("line {l}")),
                message: e.message().replace('\n', " "),
            }
        })?;
        s.occgt.validate(path)?;
        Ok(s.occgt)
    }

    /// Checks every value.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let err = |key: &str, message: String| OccGtError::Config {
            path: path.to_path_buf(),
            key: format!("occgt.{key}"),
            message,
        };
        let pos = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(err(key, format!("{v} is not positive")))
            }
        };
        for (i, v) in self.platform.iter().enumerate() {
            pos(&format!("platform[{i}]"), *v)?;
        }
        pos("dbscan_eps", self.dbscan_eps)?;
        pos("poisson_cell", self.poisson_cell)?;
        pos("poisson_tolerance", self.poisson_tolerance)?;
        if !(self.dilation.is_finite() && self.dilation >= 0.0) {
            return Err(err("dilation", "must be ≥ 0".into()));
        }
        if (0..3).any(|a| self.roi_min[a] >= self.roi_max[a] || self.roi_min[a].is_nan()) {
            return Err(err("roi_min", "must be below roi_max on every axis".into()));
        }
        for (key, r, hi) in [
            ("plasticine_hue", self.plasticine_hue, 360.0),
            ("plasticine_saturation", self.plasticine_saturation, 1.0),
            ("plasticine_value", self.plasticine_value, 1.0),
            ("gripper_saturation", self.gripper_saturation, 1.0),
            ("gripper_value", self.gripper_value, 1.0),
        ] {
            if !r.iter().all(|v| (0.0..=hi).contains(v)) {
                return Err(err(key, format!("{r:?} is not within [0, {hi}]")));
            }
        }
        if self.normal_neighbours < 3 || self.dbscan_min_points == 0 || self.poisson_iterations == 0
        {
            return Err(err(
                "normal_neighbours",
                "normal_neighbours ≥ 3, dbscan_min_points ≥ 1, poisson_iterations ≥ 1".into(),
            ));
        }
        Ok(())
    }
}
