//! Episode generation: random grips on the simulator, every frame rendered by the six cameras
//! and voxelised into the oracle, written resumably and shardably.

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use clayform_geom::io::npy::{write_array, write_points_f32};
use clayform_geom::io::png::{write_depth, write_rgb};
use clayform_geom::{GridSpec, Point};
use clayform_render::noise::image_seed;
use clayform_render::{Finger, RenderSetup, Renderer, SceneState, Surface, occupancy_oracle};
use clayform_sim::{FingerFrame, Grip, Scene, SimError, Simulator};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::GenerateConfig;
use crate::error::{DataError, Result};
use crate::layout::*;
use crate::manifest::{DatasetRecord, sha256_file, write_json};
use crate::sample::{Variation, sample_grip};

/// Everything that fixes a dataset's contents.
#[derive(Clone, Debug)]
pub struct DatasetSpec {
    /// The simulated scene.
    pub scene: Scene,
    /// Its cameras and rendering.
    pub render: RenderSetup,
    /// Its `[generate]` section.
    pub generate: GenerateConfig,
    /// The scene file's text (hashed into the record, so that a resumed run uses the same one).
    pub scene_text: String,
    /// Where the scene came from (for messages and the record).
    pub scene_file: PathBuf,
    /// Dataset seed.
    pub seed: u64,
    /// Total episodes of the dataset (all shards).
    pub episodes: usize,
    /// Rendered resolution.
    pub resolution: [u32; 2],
    /// Depth noise on.
    pub noise: bool,
}

impl DatasetSpec {
    /// Reads the scene's sections from its text and fixes the generation arguments.
    /// `resolution` `None` takes the scene's `[render]` default (else the native size).
    pub fn new(
        scene_text: String,
        scene_file: &Path,
        seed: u64,
        episodes: usize,
        resolution: Option<[u32; 2]>,
        noise: bool,
    ) -> Result<DatasetSpec> {
        let scene = Scene::from_toml(&scene_text, scene_file)?;
        let render = RenderSetup::from_toml(&scene_text, scene_file)?;
        let generate = GenerateConfig::from_toml(&scene_text, scene_file)?;
        if render.cameras.is_empty() {
            return Err(DataError::Config {
                path: scene_file.to_path_buf(),
                key: "cameras".into(),
                message: "the scene has no [[cameras]]: nothing to render a dataset with".into(),
            });
        }
        let resolution = resolution
            .or(render.render.resolution)
            .unwrap_or([render.cameras[0].width, render.cameras[0].height]);
        if resolution.contains(&0) {
            return Err(DataError::invalid(scene_file, "resolution has a zero side"));
        }
        if episodes == 0 {
            return Err(DataError::invalid(
                scene_file,
                "--episodes must be at least 1",
            ));
        }
        Ok(DatasetSpec {
            scene,
            render,
            generate,
            scene_text,
            scene_file: scene_file.to_path_buf(),
            seed,
            episodes,
            resolution,
            noise,
        })
    }

    /// Frames stored per episode: the initial state and one after every simulated frame.
    pub fn frames_per_episode(&self) -> usize {
        let g = &self.scene.grip;
        1 + self.generate.grips * (g.closing_frames + g.opening_frames)
    }

    /// Whether depth noise is applied: asked for, and enabled by the scene.
    pub fn noise_enabled(&self) -> bool {
        self.noise && self.render.render.noise.enabled
    }

    /// The renderer of this dataset.
    pub fn renderer(&self) -> Result<Renderer> {
        let mut cfg = self.render.render.clone();
        cfg.noise.enabled = self.noise_enabled();
        Ok(Renderer::new(
            cfg,
            self.render.cameras_at(Some(self.resolution))?,
        ))
    }

    /// The generation record.
    pub fn record(&self) -> DatasetRecord {
        DatasetRecord {
            format: crate::manifest::FORMAT.into(),
            scene: self.scene.name.clone(),
            scene_file: json_path(&self.scene_file),
            scene_sha256: crate::manifest::sha256_hex(self.scene_text.as_bytes()),
            seed: self.seed,
            episodes: self.episodes,
            frames_per_episode: self.frames_per_episode(),
            cameras: self.render.cameras.len(),
            resolution: self.resolution,
            noise: self.noise_enabled(),
            generator: format!("clayform {}", env!("CARGO_PKG_VERSION")),
        }
    }
}

/// One executed grip.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GripRecord {
    /// `[x, y, z, rz, l]`.
    pub grip: [f64; 5],
    /// First and last frame of the grip (inclusive).
    pub frames: [usize; 2],
}

/// `episode.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Episode index.
    pub episode: usize,
    /// Dataset seed.
    pub seed: u64,
    /// Scene name.
    pub scene: String,
    /// Simulator that produced it.
    pub simulator: String,
    /// The initial object's variation.
    pub variation: Variation,
    /// Particles.
    pub particles: usize,
    /// Volume each particle stands for (m³).
    pub particle_volume: f64,
    /// Finger radius (m).
    pub finger_radius: f64,
    /// Finger length tip to tip (m).
    pub finger_length: f64,
    /// The grips.
    pub grips: Vec<GripRecord>,
    /// Every stored frame's finger poses; frame 0 (the initial state) has phase "initial"
    /// and no fingers.
    pub frames: Vec<FingerFrame>,
    /// sha256 of every file of the episode (paths relative to its directory).
    pub files: BTreeMap<String, String>,
}

/// Progress of a run.
#[derive(Clone, Copy, Debug)]
pub enum Progress {
    /// An episode begins (`index` of the shard's `of` pending ones).
    Episode {
        /// Episode number in the dataset.
        episode: usize,
        /// Position among the episodes this run generates.
        index: usize,
        /// Episodes this run generates.
        of: usize,
    },
    /// A frame was written.
    Frame,
}

/// What a run did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Summary {
    /// Episodes of this shard.
    pub shard_episodes: usize,
    /// Generated now.
    pub generated: Vec<usize>,
    /// Already complete, skipped.
    pub skipped: Vec<usize>,
    /// Half-written ones removed and redone.
    pub redone: Vec<usize>,
    /// Frames written now.
    pub frames: usize,
    /// Seconds simulating, rendering, voxelising and writing.
    pub seconds: Seconds,
}

/// Time per stage.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Seconds {
    /// Simulation.
    pub simulate: f64,
    /// Surface + rendering.
    pub render: f64,
    /// Oracle voxelisation.
    pub oracle: f64,
    /// Encoding and writing files, checksums.
    pub write: f64,
}

/// Generates the episodes of shard `shard = (i, n)` (episodes `e` with `e % n == i`) into
/// `out`, skipping finished ones and redoing half-written ones, then refreshes the manifest.
pub fn generate(
    spec: &DatasetSpec,
    out: &Path,
    shard: (usize, usize),
    progress: &mut dyn FnMut(Progress),
) -> Result<Summary> {
    let (si, sn) = shard;
    if sn == 0 || si >= sn {
        return Err(DataError::invalid(
            out,
            format!("shard {si}/{sn}: need 0 ≤ I < N"),
        ));
    }
    std::fs::create_dir_all(out).map_err(|e| DataError::io(out, e))?;
    crate::manifest::claim(out, &spec.record())?;
    // The scene as it was, so that later stages (occupancy GT, training) read the same one.
    let scene_copy = out.join(SCENE_TOML);
    if !scene_copy.exists() {
        clayform_geom::io::write_atomically(&scene_copy, |w| {
            std::io::Write::write_all(w, spec.scene_text.as_bytes())
        })?;
    }
    let renderer = spec.renderer()?;
    let mut summary = Summary::default();
    let mut pending = Vec::new();
    for e in (si..spec.episodes).step_by(sn) {
        summary.shard_episodes += 1;
        let done = out.join(episode_name(e));
        if done.join(EPISODE_JSON).is_file() {
            summary.skipped.push(e);
            continue;
        }
        let partial = out.join(format!("{}{PARTIAL}", episode_name(e)));
        // A complete directory never lacks its record; anything else is a broken leftover.
        for stale in [&partial, &done] {
            if stale.exists() {
                std::fs::remove_dir_all(stale).map_err(|err| DataError::io(stale, err))?;
                if !summary.redone.contains(&e) {
                    summary.redone.push(e);
                }
            }
        }
        pending.push(e);
    }
    for (index, &e) in pending.iter().enumerate() {
        progress(Progress::Episode {
            episode: e,
            index,
            of: pending.len(),
        });
        let seconds = generate_episode(spec, &renderer, out, e, progress)?;
        summary.frames += spec.frames_per_episode();
        summary.seconds.simulate += seconds.simulate;
        summary.seconds.render += seconds.render;
        summary.seconds.oracle += seconds.oracle;
        summary.seconds.write += seconds.write;
        summary.generated.push(e);
    }
    crate::manifest::refresh(out, spec)?;
    Ok(summary)
}

/// Seed of everything random in episode `e` but the depth noise.
fn episode_rng(seed: u64, e: usize) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(image_seed(seed, e as u64, u64::MAX, u64::MAX))
}

/// Grip draws tried before an episode gives up.
const GRIP_TRIES: usize = 500;

fn generate_episode(
    spec: &DatasetSpec,
    renderer: &Renderer,
    out: &Path,
    e: usize,
    progress: &mut dyn FnMut(Progress),
) -> Result<Seconds> {
    let scene = &spec.scene;
    let partial = out.join(format!("{}{PARTIAL}", episode_name(e)));
    std::fs::create_dir_all(&partial).map_err(|err| DataError::io(&partial, err))?;
    let mut rng = episode_rng(spec.seed, e);
    let variation = Variation::draw(&mut rng, scene, &spec.generate);
    let (initial, particle_volume) = variation.particles(scene);
    let (lo, hi) = scene.interior();
    if let Some(p) = initial
        .iter()
        .find(|p| (0..3).any(|a| p[a] < lo[a] || p[a] > hi[a]))
    {
        return Err(DataError::invalid(
            &spec.scene_file,
            format!(
                "generate.size_scale/rotation put a particle at ({:.3}, {:.3}, {:.3}), outside the simulated domain",
                p.x, p.y, p.z
            ),
        ));
    }
    let mut sim = Simulator::with_particles(scene.clone(), &initial);
    let mut writer = FrameWriter {
        spec,
        renderer,
        dir: &partial,
        episode: e,
        color: variation.color_rgb,
        particle_volume,
        seconds: Seconds::default(),
        frames: Vec::new(),
        error: None,
    };
    writer.write(0, &initial, None)?;
    progress(Progress::Frame);
    let mut grips = Vec::new();
    let per_grip = scene.grip.closing_frames + scene.grip.opening_frames;
    for g in 0..spec.generate.grips {
        let mut tries = 0;
        let grip = loop {
            let particles = sim.particles();
            let Some(grip) = sample_grip(&mut rng, &particles, scene, &spec.generate, GRIP_TRIES)
            else {
                return Err(DataError::invalid(
                    &spec.scene_file,
                    format!(
                        "episode {e}, grip {g}: no grip in {GRIP_TRIES} draws touches the object with both fingers (check [generate])"
                    ),
                ));
            };
            let mut sim_time = 0.0;
            let mut last = std::time::Instant::now();
            let result = sim.execute_grip(&grip, g, &mut |s: &Simulator| {
                sim_time += last.elapsed().as_secs_f64();
                let frame = s.frame();
                let fingers = s.finger_log().last().cloned();
                let r = writer.write(frame, &s.particles(), fingers.as_ref());
                progress(Progress::Frame);
                last = std::time::Instant::now();
                match r {
                    Ok(()) => ControlFlow::Continue(()),
                    Err(err) => {
                        writer.error = Some(err);
                        ControlFlow::Break(())
                    }
                }
            });
            writer.seconds.simulate += sim_time;
            match result {
                Ok(_) => break grip,
                // Refused before anything moved (e.g. a widened start leaves the domain): draw again.
                Err(SimError::Grip { .. }) if tries < GRIP_TRIES => tries += 1,
                Err(err) => return Err(err.into()),
            }
        };
        if let Some(err) = writer.error.take() {
            return Err(err);
        }
        let first = 1 + g * per_grip;
        grips.push(GripRecord {
            grip: grip.to_array(),
            frames: [first, first + per_grip - 1],
        });
    }
    let t = std::time::Instant::now();
    let mut files = BTreeMap::new();
    for f in &writer.frames {
        for name in frame_files(renderer.cameras().len()) {
            let rel = frame_dir(f.frame).join(name);
            files.insert(json_path(&rel), sha256_file(&partial.join(&rel))?);
        }
    }
    let record = EpisodeRecord {
        episode: e,
        seed: spec.seed,
        scene: scene.name.clone(),
        simulator: format!("clayform-sim {}", clayform_sim::VERSION),
        variation,
        particles: initial.len(),
        particle_volume,
        finger_radius: scene.fingers.radius,
        finger_length: scene.fingers.length,
        grips,
        frames: writer.frames.clone(),
        files,
    };
    write_json(&partial.join(EPISODE_JSON), &record)?;
    let done = out.join(episode_name(e));
    std::fs::rename(&partial, &done).map_err(|err| DataError::io(&done, err))?;
    let mut seconds = writer.seconds;
    seconds.write += t.elapsed().as_secs_f64();
    Ok(seconds)
}

/// The fingers of a logged frame as capsules of `radius` and tip-to-tip `length` (none when the
/// gripper is away).
pub fn fingers_of(frame: &FingerFrame, radius: f64, length: f64) -> Vec<Finger> {
    [frame.left, frame.right]
        .into_iter()
        .flatten()
        .map(|c| Finger::vertical(c, radius, length))
        .collect()
}

impl EpisodeRecord {
    /// The fingers of one of this episode's frames.
    pub fn fingers(&self, frame: &FingerFrame) -> Vec<Finger> {
        fingers_of(frame, self.finger_radius, self.finger_length)
    }

    /// The fingers of every stored frame, up to and including `frame`, of the latest grip
    /// begun by then: the volume the fingers have swept through in that grip (empty before
    /// the first grip).
    pub fn latest_sweep(&self, frame: usize) -> Vec<Finger> {
        latest_grip_frames(&self.frames, frame)
            .into_iter()
            .flat_map(|f| self.fingers(f))
            .collect()
    }
}

/// The stored frames up to and including `frame` of the latest grip begun by then.
fn latest_grip_frames(frames: &[FingerFrame], frame: usize) -> Vec<&FingerFrame> {
    let so_far = || frames.iter().filter(move |f| f.frame <= frame);
    let Some(latest) = so_far().filter_map(|f| f.grip).max() else {
        return Vec::new();
    };
    so_far().filter(|f| f.grip == Some(latest)).collect()
}

struct FrameWriter<'a> {
    spec: &'a DatasetSpec,
    renderer: &'a Renderer,
    dir: &'a Path,
    episode: usize,
    color: [u8; 3],
    particle_volume: f64,
    seconds: Seconds,
    frames: Vec<FingerFrame>,
    error: Option<DataError>,
}

impl FrameWriter<'_> {
    fn write(
        &mut self,
        frame: usize,
        particles: &[Point],
        log: Option<&FingerFrame>,
    ) -> Result<()> {
        let scene = &self.spec.scene;
        // A diverged simulation must not leave images of garbage that look like data.
        if particles
            .iter()
            .any(|p| !p.coords.iter().all(|c| c.is_finite()))
        {
            return Err(DataError::invalid(
                self.dir,
                format!(
                    "episode {}, frame {frame}: the simulation diverged (non-finite particles)",
                    self.episode
                ),
            ));
        }
        let record = match log {
            Some(l) => l.clone(),
            None => FingerFrame {
                frame,
                grip: None,
                phase: "initial".into(),
                left: None,
                right: None,
                rz: 0.0,
                width: 0.0,
            },
        };
        let fingers = fingers_of(&record, scene.fingers.radius, scene.fingers.length);
        let t = std::time::Instant::now();
        let cfg = self.renderer.config();
        let surface = Surface::from_particles(particles, self.particle_volume, cfg.surface_cell);
        let state = SceneState {
            surface: &surface,
            color: self.color,
            fingers: &fingers,
        };
        let seeds: Vec<u64> = (0..self.renderer.cameras().len())
            .map(|c| image_seed(self.spec.seed, self.episode as u64, frame as u64, c as u64))
            .collect();
        let views = self.renderer.render(&state, Some(&seeds));
        self.seconds.render += t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        let occ = occupancy_oracle(&GridSpec::occupancy(), &surface, &fingers, cfg.plane_size);
        self.seconds.oracle += t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        let dir = self.dir.join(frame_dir(frame));
        std::fs::create_dir_all(&dir).map_err(|e| DataError::io(&dir, e))?;
        for (c, v) in views.iter().enumerate() {
            write_rgb(&dir.join(rgb_name(c)), &v.rgb)?;
            write_depth(&dir.join(depth_name(c)), &v.depth)?;
        }
        write_points_f32(&dir.join(PARTICLES), particles)?;
        write_array(&dir.join(OCC_ORACLE), &occ.spec.dims, &occ.data)?;
        self.seconds.write += t.elapsed().as_secs_f64();
        self.frames.push(record);
        Ok(())
    }
}

/// Grips of an episode as [`Grip`]s.
pub fn grips_of(record: &EpisodeRecord) -> Vec<Grip> {
    record
        .grips
        .iter()
        .map(|g| Grip {
            x: g.grip[0],
            y: g.grip[1],
            z: g.grip[2],
            rz: g.grip[3],
            l: g.grip[4],
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sweep_is_the_latest_grip_so_far() {
        let frame = |frame, grip: Option<usize>, phase: &str| FingerFrame {
            frame,
            grip,
            phase: phase.into(),
            left: grip.map(|_| [0.0, 0.0, 0.05]),
            right: grip.map(|_| [0.01, 0.0, 0.05]),
            rz: 0.0,
            width: 0.01,
        };
        let frames = [
            frame(0, None, "initial"),
            frame(1, Some(0), "close"),
            frame(2, Some(0), "close"),
            frame(3, Some(0), "open"),
            frame(4, Some(1), "close"),
            frame(5, Some(1), "open"),
            frame(6, None, "rest"),
        ];
        let at = |f| -> Vec<usize> {
            latest_grip_frames(&frames, f)
                .iter()
                .map(|x| x.frame)
                .collect()
        };
        assert_eq!(at(0), Vec::<usize>::new());
        assert_eq!(at(2), [1, 2]);
        assert_eq!(at(3), [1, 2, 3]);
        assert_eq!(at(4), [4]);
        assert_eq!(at(6), [4, 5]);
    }
}
