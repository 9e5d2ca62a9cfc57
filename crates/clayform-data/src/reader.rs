//! A dataset opened for reading: what every training and evaluation command reads of it —
//! the manifest, the episodes' records, the cameras, each frame's images, grids and particles.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use clayform_geom::io::npy::{read_array_shaped, read_points};
use clayform_geom::io::png::{DepthImage, RgbImage, read_depth, read_rgb};
use clayform_geom::{Camera, Capsule, OCCUPANCY_DIMS, Point};

use crate::layout::*;
use crate::manifest::{read_json, sha256_hex};
use crate::{DataError, EpisodeRecord, Manifest, Result};

/// A generated dataset, opened: its manifest and every complete episode's record.
#[derive(Clone, Debug)]
pub struct Dataset {
    /// The dataset directory.
    pub dir: PathBuf,
    /// The manifest.
    pub manifest: Manifest,
    /// The complete episodes, in order.
    pub episodes: Vec<usize>,
    /// The cameras at the rendered resolution, in the manifest's order.
    pub cameras: Vec<Camera>,
    /// The cameras above the plane (the occupancy network's views), in index order.
    pub upper: Vec<usize>,
    /// sha256 of `dataset.json` (its generation arguments): which dataset a model saw.
    pub sha256: String,
    records: HashMap<usize, EpisodeRecord>,
}

/// One frame of an episode, as the state methods need it.
#[derive(Clone, Debug)]
pub struct FrameInfo {
    /// The episode.
    pub episode: usize,
    /// Its directory name (`ep_0003`).
    pub name: String,
    /// The frame (0: the initial state).
    pub frame: usize,
    /// The finger capsules at the frame (empty when the gripper is away).
    pub fingers: Vec<Capsule>,
    /// The fingers of every frame of the latest grip begun by this one, this one's included.
    pub swept: Vec<Capsule>,
    /// The grip phase ("initial", "close", "open", "rest").
    pub phase: String,
}

impl Dataset {
    /// Opens the dataset in `dir`: its manifest, `dataset.json`'s hash and every episode's
    /// record. An unfinished or foreign directory is refused, naming the file at fault.
    pub fn open(dir: &Path) -> Result<Dataset> {
        let path = dir.join(MANIFEST_JSON);
        if !path.is_file() {
            return Err(DataError::invalid(
                dir,
                "no manifest.json (not a dataset, or generation unfinished)",
            ));
        }
        let manifest: Manifest = read_json(&path)?;
        let cameras: Vec<Camera> = manifest.cameras.iter().map(|c| c.camera()).collect();
        let upper = (0..cameras.len())
            .filter(|&c| cameras[c].centre().z > 0.0)
            .collect();
        let mut episodes = Vec::new();
        let mut records = HashMap::new();
        for ep in &manifest.episodes {
            let e = parse_episode_name(&ep.name)
                .ok_or_else(|| DataError::invalid(dir, format!("episode `{}`", ep.name)))?;
            let record: EpisodeRecord = read_json(&dir.join(&ep.name).join(EPISODE_JSON))?;
            episodes.push(e);
            records.insert(e, record);
        }
        episodes.sort_unstable();
        let ds_json = dir.join(DATASET_JSON);
        let sha256 = sha256_hex(&std::fs::read(&ds_json).map_err(|e| DataError::io(&ds_json, e))?);
        Ok(Dataset {
            dir: dir.to_path_buf(),
            manifest,
            episodes,
            cameras,
            upper,
            sha256,
            records,
        })
    }

    /// The directory of frame `f` of episode `e`.
    pub fn frame_dir(&self, e: usize, f: usize) -> PathBuf {
        self.dir.join(episode_name(e)).join(frame_dir(f))
    }

    /// The scene the dataset was generated with (`scene.toml`) and its path.
    pub fn scene_text(&self) -> Result<(String, PathBuf)> {
        let p = self.dir.join(SCENE_TOML);
        let t = std::fs::read_to_string(&p).map_err(|e| DataError::io(&p, e))?;
        Ok((t, p))
    }

    /// Episode `e`'s record.
    pub fn record(&self, e: usize) -> Result<&EpisodeRecord> {
        self.records
            .get(&e)
            .ok_or_else(|| DataError::invalid(&self.dir, format!("no episode {e}")))
    }

    /// Frame `f` of episode `e`: its fingers, the latest grip's sweep and its phase.
    pub fn frame(&self, e: usize, f: usize) -> Result<FrameInfo> {
        let record = self.record(e)?;
        let ff = record.frames.iter().find(|x| x.frame == f).ok_or_else(|| {
            DataError::invalid(&self.dir, format!("{}: no frame {f}", episode_name(e)))
        })?;
        Ok(FrameInfo {
            episode: e,
            name: episode_name(e),
            frame: f,
            fingers: record.fingers(ff),
            swept: record.latest_sweep(f),
            phase: ff.phase.clone(),
        })
    }

    /// Every frame of `episode` (or of every episode), or only frame `frame` of each, in order.
    pub fn frames(&self, episode: Option<usize>, frame: Option<usize>) -> Result<Vec<FrameInfo>> {
        let episodes: Vec<usize> = match episode {
            Some(e) if !self.episodes.contains(&e) => {
                return Err(DataError::invalid(
                    &self.dir,
                    format!("no complete episode {}", episode_name(e)),
                ));
            }
            Some(e) => vec![e],
            None => self.episodes.clone(),
        };
        let mut out = Vec::new();
        for e in episodes {
            for f in &self.record(e)?.frames {
                if frame.is_none_or(|x| x == f.frame) {
                    out.push(self.frame(e, f.frame)?);
                }
            }
        }
        if out.is_empty() {
            return Err(DataError::invalid(
                &self.dir,
                match frame {
                    Some(f) => format!("no frame {f} in the selected episodes"),
                    None => "no frame at all".to_string(),
                },
            ));
        }
        Ok(out)
    }

    /// The frames of `episodes` that have `occ_gt.npy`, in order.
    pub fn labelled(&self, episodes: &[usize]) -> Result<Vec<(usize, usize)>> {
        let mut out = Vec::new();
        for &e in episodes {
            for f in &self.record(e)?.frames {
                if self.frame_dir(e, f.frame).join(OCC_GT).is_file() {
                    out.push((e, f.frame));
                }
            }
        }
        if out.is_empty() {
            return Err(DataError::invalid(
                &self.dir,
                format!(
                    "no frame of episodes {episodes:?} has {OCC_GT} (run `clayform occgt {}` first)",
                    self.dir.display()
                ),
            ));
        }
        Ok(out)
    }

    /// A frame's occupancy grid `name` (`occ_gt.npy`, `occ_oracle.npy`, …): one class a voxel.
    pub fn grid(&self, e: usize, f: usize, name: &str) -> Result<Vec<u8>> {
        let path = self.frame_dir(e, f).join(name);
        if !path.is_file() {
            return Err(DataError::invalid(
                &path,
                format!(
                    "missing (run `clayform occgt {}` first)",
                    self.dir.display()
                ),
            ));
        }
        Ok(read_array_shaped::<u8>(&path, &OCCUPANCY_DIMS.map(Some))?.data)
    }

    /// A frame's particles (the simulator's truth).
    pub fn particles(&self, e: usize, f: usize) -> Result<Vec<Point>> {
        Ok(read_points(&self.frame_dir(e, f).join(PARTICLES))?)
    }

    /// Camera `c`'s colour image of a frame.
    pub fn rgb(&self, e: usize, f: usize, c: usize) -> Result<RgbImage> {
        Ok(read_rgb(&self.frame_dir(e, f).join(rgb_name(c)))?)
    }

    /// Camera `c`'s depth image of a frame.
    pub fn depth(&self, e: usize, f: usize, c: usize) -> Result<DepthImage> {
        Ok(read_depth(&self.frame_dir(e, f).join(depth_name(c)))?)
    }

    /// The cameras above the plane, in index order.
    pub fn upper_cameras(&self) -> Vec<Camera> {
        self.upper
            .iter()
            .map(|&c| self.cameras[c].clone())
            .collect()
    }
}
