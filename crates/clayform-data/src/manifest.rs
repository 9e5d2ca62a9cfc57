//! `dataset.json` (how a dataset is generated), `manifest.json` (its cameras, episodes and the
//! sha256 of every file) and `verify`.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

use clayform_geom::GridSpec;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::{DataError, Result};
use crate::generate::{DatasetSpec, EpisodeRecord};
use crate::layout::*;

/// Format tag of `dataset.json` and `manifest.json`.
pub const FORMAT: &str = "clayform-dataset/1";

/// `dataset.json`: the arguments that fix the contents. Every shard and every resumed run of
/// one dataset must agree on them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetRecord {
    /// [`FORMAT`].
    pub format: String,
    /// Scene name.
    pub scene: String,
    /// Scene file as given.
    pub scene_file: String,
    /// sha256 of the scene file's text.
    pub scene_sha256: String,
    /// Dataset seed.
    pub seed: u64,
    /// Total episodes.
    pub episodes: usize,
    /// Frames per episode (the initial state + every simulated frame).
    pub frames_per_episode: usize,
    /// Cameras.
    pub cameras: usize,
    /// Rendered `[width, height]`.
    pub resolution: [u32; 2],
    /// Depth noise applied.
    pub noise: bool,
    /// Program and version.
    pub generator: String,
}

/// A camera in the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraRecord {
    /// Name from the scene.
    pub name: String,
    /// Rendered width.
    pub width: u32,
    /// Rendered height.
    pub height: u32,
    /// 3×3 intrinsic matrix `K` at the rendered resolution, row-major.
    pub intrinsics: [[f64; 3]; 3],
    /// World-from-camera 4×4 (OpenCV camera frame: x right, y down, z forward), row-major.
    pub extrinsics: [[f64; 4]; 4],
    /// Depth unit of the depth PNGs (m per count).
    pub depth_scale: f64,
}

impl CameraRecord {
    /// The calibrated camera.
    pub fn camera(&self) -> clayform_geom::Camera {
        let k = &self.intrinsics;
        let m = nalgebra::Matrix4::from_fn(|i, j| self.extrinsics[i][j]);
        let rot = nalgebra::Rotation3::from_matrix(&m.fixed_view::<3, 3>(0, 0).into_owned());
        let t = nalgebra::Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]);
        clayform_geom::Camera {
            intrinsics: clayform_geom::Intrinsics {
                fx: k[0][0],
                fy: k[1][1],
                cx: k[0][2],
                cy: k[1][2],
                width: self.width,
                height: self.height,
            },
            extrinsics: clayform_geom::Isometry::from_parts(
                t,
                nalgebra::UnitQuaternion::from_rotation_matrix(&rot),
            ),
        }
    }
}

/// An episode in the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeEntry {
    /// Directory name.
    pub name: String,
    /// Frames stored.
    pub frames: usize,
}

/// The occupancy grid in the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridRecord {
    /// Min corner (world m).
    pub origin: [f64; 3],
    /// Voxel edge (m).
    pub voxel: f64,
    /// Voxels per axis, `[x, y, z]` (arrays are C-ordered `[x][y][z]`).
    pub dims: [usize; 3],
    /// Class ids.
    pub classes: BTreeMap<String, u8>,
}

/// `manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// How the dataset is generated.
    pub dataset: DatasetRecord,
    /// The cameras at the rendered resolution.
    pub cameras: Vec<CameraRecord>,
    /// The occupancy grid of `occ_*.npy`.
    pub grid: GridRecord,
    /// Complete episodes.
    pub episodes: Vec<EpisodeEntry>,
    /// sha256 of every file, by path relative to the dataset directory.
    pub files: BTreeMap<String, String>,
}

/// Lower-case hex sha256 of bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

fn hex(d: &[u8]) -> String {
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// Lower-case hex sha256 of a file.
pub fn sha256_file(path: &Path) -> Result<String> {
    let mut f = std::fs::File::open(path).map_err(|e| DataError::io(path, e))?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf).map_err(|e| DataError::io(path, e))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(hex(&h.finalize()))
}

/// Writes pretty JSON atomically.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let mut text = serde_json::to_string_pretty(value).expect("serialisable");
    text.push('\n');
    clayform_geom::io::write_atomically(path, |w| std::io::Write::write_all(w, text.as_bytes()))?;
    Ok(())
}

/// Reads JSON, naming the file in errors.
pub fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| DataError::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| DataError::invalid(path, e.to_string()))
}

/// Writes `dataset.json` if `out` has none, else checks that the existing one was made with the
/// same arguments (so shards and resumed runs never mix datasets).
pub fn claim(out: &Path, record: &DatasetRecord) -> Result<()> {
    let path = out.join(DATASET_JSON);
    if path.exists() {
        let have: DatasetRecord = read_json(&path)?;
        let same = DatasetRecord {
            generator: have.generator.clone(),
            scene_file: have.scene_file.clone(),
            ..record.clone()
        };
        if have != same {
            return Err(DataError::invalid(
                &path,
                format!(
                    "holds a dataset generated with other arguments (scene {} {}, seed {}, {} episodes, {}x{}, noise {}); use another --out or the same arguments",
                    have.scene,
                    &have.scene_sha256[..12],
                    have.seed,
                    have.episodes,
                    have.resolution[0],
                    have.resolution[1],
                    have.noise
                ),
            ));
        }
        return Ok(());
    }
    write_json(&path, record)
}

fn complete_episodes(out: &Path) -> Result<Vec<String>> {
    let mut names = Vec::new();
    for entry in std::fs::read_dir(out).map_err(|e| DataError::io(out, e))? {
        let entry = entry.map_err(|e| DataError::io(out, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if parse_episode_name(&name).is_some() && entry.path().join(EPISODE_JSON).is_file() {
            names.push(name);
        }
    }
    names.sort();
    Ok(names)
}

/// Rewrites `manifest.json` from the complete episodes on disk. Shards finishing at the same
/// time may each write one; every writer re-reads the directory after its write and writes
/// again if episodes appeared meanwhile, so the last manifest standing lists them all.
pub fn refresh(out: &Path, spec: &DatasetSpec) -> Result<Manifest> {
    loop {
        let names = complete_episodes(out)?;
        let manifest = build(out, spec, &names)?;
        write_json(&out.join(MANIFEST_JSON), &manifest)?;
        if complete_episodes(out)? == names {
            return Ok(manifest);
        }
    }
}

fn build(out: &Path, spec: &DatasetSpec, names: &[String]) -> Result<Manifest> {
    let mut files = BTreeMap::new();
    let mut episodes = Vec::new();
    for name in names {
        let path = out.join(name).join(EPISODE_JSON);
        let record: EpisodeRecord = read_json(&path)?;
        files.insert(format!("{name}/{EPISODE_JSON}"), sha256_file(&path)?);
        for (rel, sum) in &record.files {
            files.insert(format!("{name}/{rel}"), sum.clone());
        }
        episodes.push(EpisodeEntry {
            name: name.clone(),
            frames: record.frames.len(),
        });
    }
    let cameras = spec
        .render
        .cameras_at(Some(spec.resolution))?
        .into_iter()
        .map(|c| {
            let k = c.camera.intrinsics;
            let m = c.camera.extrinsics.to_homogeneous();
            CameraRecord {
                name: c.name,
                width: k.width,
                height: k.height,
                intrinsics: [[k.fx, 0.0, k.cx], [0.0, k.fy, k.cy], [0.0, 0.0, 1.0]],
                extrinsics: std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)])),
                depth_scale: 0.001,
            }
        })
        .collect();
    let g = GridSpec::occupancy();
    let classes = [
        ("empty", 0u8),
        ("plasticine", 1),
        ("gripper", 2),
        ("plane", 3),
        ("ignore", 255),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    Ok(Manifest {
        dataset: spec.record(),
        cameras,
        grid: GridRecord {
            origin: [g.origin.x, g.origin.y, g.origin.z],
            voxel: g.voxel,
            dims: g.dims,
            classes,
        },
        episodes,
        files,
    })
}

/// What `verify` found.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct VerifyReport {
    /// Episodes the dataset should have.
    pub episodes_expected: usize,
    /// Complete episodes listed.
    pub episodes_found: usize,
    /// Files whose checksum was compared.
    pub files_checked: usize,
    /// One line per problem: the file and what is wrong.
    pub problems: Vec<String>,
}

/// Checks a dataset: every episode present and complete, every file listed in the manifest
/// present with its checksum, no half-written episodes left.
pub fn verify(dir: &Path) -> Result<VerifyReport> {
    if !dir.is_dir() {
        return Err(DataError::invalid(dir, "not a directory"));
    }
    let mut report = VerifyReport::default();
    let record_path = dir.join(DATASET_JSON);
    let manifest_path = dir.join(MANIFEST_JSON);
    let record: DatasetRecord = match read_json(&record_path) {
        Ok(r) => r,
        Err(e) => {
            report
                .problems
                .push(format!("{e} (not a clayform dataset?)"));
            return Ok(report);
        }
    };
    report.episodes_expected = record.episodes;
    let manifest: Manifest = match read_json(&manifest_path) {
        Ok(m) => m,
        Err(e) => {
            report
                .problems
                .push(format!("{e} (generation unfinished? rerun generate)"));
            return Ok(report);
        }
    };
    if manifest.dataset.scene_sha256 != record.scene_sha256 || manifest.dataset.seed != record.seed
    {
        report.problems.push(format!(
            "{}: made for another dataset.json",
            manifest_path.display()
        ));
    }
    match std::fs::read(dir.join(SCENE_TOML)) {
        Ok(text) if sha256_hex(&text) == record.scene_sha256 => {}
        Ok(_) => report.problems.push(format!(
            "{}: not the scene dataset.json was generated from (sha256 differs)",
            dir.join(SCENE_TOML).display()
        )),
        Err(e) => report
            .problems
            .push(format!("{}: {e}", dir.join(SCENE_TOML).display())),
    }
    report.episodes_found = manifest.episodes.len();
    let listed: BTreeMap<&str, &EpisodeEntry> = manifest
        .episodes
        .iter()
        .map(|e| (e.name.as_str(), e))
        .collect();
    for e in 0..record.episodes {
        let name = episode_name(e);
        if !listed.contains_key(name.as_str()) {
            report.problems.push(format!(
                "{}: missing (not in manifest.json; generation unfinished?)",
                dir.join(&name).display()
            ));
        }
    }
    // The manifest must list the whole layout of every episode it names.
    let per_frame = frame_files(record.cameras);
    for ep in &manifest.episodes {
        if ep.frames != record.frames_per_episode {
            report.problems.push(format!(
                "{}: {} frames, expected {}",
                dir.join(&ep.name).display(),
                ep.frames,
                record.frames_per_episode
            ));
        }
        let mut expected = vec![format!("{}/{EPISODE_JSON}", ep.name)];
        for f in 0..record.frames_per_episode {
            for file in &per_frame {
                expected.push(format!("{}/{}/{file}", ep.name, json_path(&frame_dir(f))));
            }
        }
        for rel in expected {
            if !manifest.files.contains_key(&rel) {
                report.problems.push(format!(
                    "{}: not in manifest.json",
                    dir.join(&rel).display()
                ));
            }
        }
    }
    let checks: Vec<(String, Option<String>)> = {
        use rayon::prelude::*;
        manifest
            .files
            .par_iter()
            .map(|(rel, want)| {
                let path = dir.join(rel);
                match sha256_file(&path) {
                    Ok(got) if &got == want => (rel.clone(), None),
                    Ok(got) => (
                        rel.clone(),
                        Some(format!(
                            "{}: sha256 {} but manifest.json says {}",
                            path.display(),
                            &got[..16],
                            &want[..16.min(want.len())]
                        )),
                    ),
                    Err(e) => (rel.clone(), Some(format!("{e}"))),
                }
            })
            .collect()
    };
    report.files_checked = checks.len();
    report
        .problems
        .extend(checks.into_iter().filter_map(|(_, p)| p));
    for entry in std::fs::read_dir(dir).map_err(|e| DataError::io(dir, e))? {
        let entry = entry.map_err(|e| DataError::io(dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.ends_with(PARTIAL) {
            report.problems.push(format!(
                "{}: half-written episode (rerun generate to finish it)",
                entry.path().display()
            ));
        }
    }
    Ok(report)
}
