//! Where everything lives in a dataset directory:
//!
//! ```text
//! DIR/
//!   dataset.json               how it was generated (scene, seed, episodes, resolution, noise)
//!   scene.toml                 the scene file, verbatim (its sha256 is in dataset.json)
//!   manifest.json              scene, cameras, episodes, sha256 of every file
//!   ep_0000/
//!     episode.json             variation, grips, per-frame finger poses, sha256 of its files
//!     frames/000000/           frame 0: the initial state; frame f ≥ 1: after f simulated frames
//!       cam0.rgb.png  cam0.depth.png  …  cam5.depth.png
//!       particles.npy          float32 [N, 3], world m
//!       occ_oracle.npy         uint8 [100, 100, 40]
//! ```
//!
//! An episode is written into `ep_NNNN.partial/` and renamed to `ep_NNNN/` once complete, so a
//! directory without the suffix is always whole.

use std::path::{Path, PathBuf};

/// The generation record.
pub const DATASET_JSON: &str = "dataset.json";
/// The scene file the dataset was generated from, verbatim.
pub const SCENE_TOML: &str = "scene.toml";
/// The manifest.
pub const MANIFEST_JSON: &str = "manifest.json";
/// An episode's record.
pub const EPISODE_JSON: &str = "episode.json";
/// Particles of a frame.
pub const PARTICLES: &str = "particles.npy";
/// Oracle occupancy of a frame.
pub const OCC_ORACLE: &str = "occ_oracle.npy";
/// Occupancy of a frame from the RGB-D pipeline (`clayform occgt`, all cameras).
pub const OCC_GT: &str = "occ_gt.npy";
/// Its voxel colours.
pub const OCC_GT_RGB: &str = "occ_gt_rgb.npy";
/// Suffix of an episode being written.
pub const PARTIAL: &str = ".partial";

/// Directory name of episode `e`.
pub fn episode_name(e: usize) -> String {
    format!("ep_{e:04}")
}

/// Parses an episode directory name.
pub fn parse_episode_name(name: &str) -> Option<usize> {
    let digits = name.strip_prefix("ep_")?;
    (digits.len() >= 4 && digits.bytes().all(|b| b.is_ascii_digit()))
        .then(|| digits.parse().ok())
        .flatten()
}

/// Frame directory, relative to the episode.
pub fn frame_dir(f: usize) -> PathBuf {
    Path::new("frames").join(format!("{f:06}"))
}

/// RGB image of camera `c`.
pub fn rgb_name(c: usize) -> String {
    format!("cam{c}.rgb.png")
}

/// Depth image of camera `c`.
pub fn depth_name(c: usize) -> String {
    format!("cam{c}.depth.png")
}

/// The files every frame has, for `cameras` cameras.
pub fn frame_files(cameras: usize) -> Vec<String> {
    let mut v: Vec<String> = (0..cameras)
        .flat_map(|c| [rgb_name(c), depth_name(c)])
        .collect();
    v.push(PARTICLES.into());
    v.push(OCC_ORACLE.into());
    v
}

/// A relative path as stored in JSON: forward slashes on every platform.
pub fn json_path(p: &Path) -> String {
    p.components()
        .map(|c| c.as_os_str().to_string_lossy())
        .collect::<Vec<_>>()
        .join("/")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        assert_eq!(episode_name(7), "ep_0007");
        assert_eq!(parse_episode_name("ep_0007"), Some(7));
        assert_eq!(parse_episode_name("ep_12345"), Some(12345));
        assert_eq!(parse_episode_name("ep_0007.partial"), None);
        assert_eq!(
            json_path(&frame_dir(123).join("cam0.rgb.png")),
            "frames/000123/cam0.rgb.png"
        );
        assert_eq!(frame_files(6).len(), 14);
    }
}
