//! The datasets `train dynamics` and `eval dynamics` read: every frame's states (the variant's
//! method, the CNN's voxels, the finger nodes, the truth) and each grip's step sequence.

use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use anyhow::Context;
use clayform_data::layout::*;
use clayform_dynamics::file::DatasetUse;
use clayform_dynamics::sequence::{before_first, step_frames};
use clayform_dynamics::states::{ADVECT_NEIGHBOURS, advect, correspond, finger_nodes};
use clayform_dynamics::{DynamicsConfig, GripSequence, StateMethod, Voxels};
use clayform_geom::io::npy::{read_array_shaped, read_points, write_points_f32};
use clayform_geom::{GridSpec, Point, farthest_points};
use clayform_occgt::OccGtConfig;
use rayon::prelude::*;

use super::super::occgt::{scene_text, state_of};
use crate::progress;
use clayform_nn::training::split;

/// A dataset opened for the dynamics: the dataset, and the scene's occupancy pipeline
/// settings and simulator scene that its states and the model need.
pub(super) struct Dataset {
    pub(super) data: clayform_data::Dataset,
    pub(super) cfg: OccGtConfig,
    pub(super) scene: clayform_sim::Scene,
}

impl std::ops::Deref for Dataset {
    type Target = clayform_data::Dataset;

    fn deref(&self) -> &clayform_data::Dataset {
        &self.data
    }
}

pub(super) fn open(dir: &Path) -> anyhow::Result<Dataset> {
    let data = clayform_data::Dataset::open(dir)?;
    let (text, scene_path) = scene_text(&data, &None)?;
    let cfg = OccGtConfig::from_toml(&text, &scene_path)?;
    let scene = clayform_sim::Scene::from_toml(&text, &scene_path)?;
    Ok(Dataset { data, cfg, scene })
}

impl Dataset {
    /// One frame's `k`-point state by `method` (`Occupancy`: from the frame's `classes`); the
    /// point-cloud methods' (seconds a frame) are cached next to the frame's images as
    /// `state_METHOD.npy`.
    pub(super) fn state(
        &self,
        e: usize,
        f: usize,
        method: StateMethod,
        k: usize,
        classes: Option<&[u8]>,
    ) -> anyhow::Result<Vec<Point>> {
        let job = self.frame(e, f)?;
        let name = method.name();
        if method == StateMethod::OccGt {
            let classes = classes.expect("the occupancy is read for occupancy states");
            return clayform_occgt::state::occupancy_state(&GridSpec::occupancy(), classes, k)
                .with_context(|| format!("{} frame {f}", job.name));
        }
        let cache = self.frame_dir(e, f).join(format!("state_{name}.npy"));
        if cache.is_file()
            && let Ok(p) = read_points(&cache)
            && p.len() == k
        {
            return Ok(p);
        }
        let raw = state_of(method, &self.data, &job, &self.upper, &self.cfg)?;
        let points = if method == StateMethod::Crop {
            clayform_occgt::state::crop_state(&raw, k)
                .with_context(|| format!("{} frame {f}", job.name))?
        } else {
            raw
        };
        let tmp = cache.with_extension("partial");
        write_points_f32(&tmp, &points)?;
        std::fs::rename(&tmp, &cache).with_context(|| format!("{}", cache.display()))?;
        Ok(points)
    }

    /// The CNN's input: the frame's `classes` and their colours (`occ_gt_rgb.npy`).
    pub(super) fn voxels(&self, e: usize, f: usize, classes: &[u8]) -> anyhow::Result<Voxels> {
        let spec = GridSpec::occupancy();
        let [x, y, z] = spec.dims;
        let rgb = read_array_shaped::<u8>(
            &self.frame_dir(e, f).join(OCC_GT_RGB),
            &[Some(x), Some(y), Some(z), Some(3)],
        )?;
        Ok(Voxels::from_grid(&spec, classes, Some(&rgb.data)))
    }

    pub(super) fn finger_nodes(
        &self,
        e: usize,
        f: usize,
        per: usize,
        reach: f64,
    ) -> anyhow::Result<Vec<Point>> {
        Ok(finger_nodes(&self.frame(e, f)?.fingers, per, reach))
    }
}

/// What a sequence's states after its first are.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Targets {
    /// Each step's own observed state, matched to the previous one by optimal transport (what
    /// a model sees at run time, and all a real-robot dataset has).
    Observed,
    /// The first step's observed state carried along by the simulator's particles
    /// (`states::advect`): the material's true motion, for training.
    Material,
}

impl Targets {
    pub(super) fn name(self) -> &'static str {
        match self {
            Targets::Observed => "observed",
            Targets::Material => "material",
        }
    }
}

/// The step sequences of every grip of `episodes`, with `method`'s states (after the first,
/// as `targets` says), the truth if `truth`, and with `voxels: Some(h)` the CNN's input at
/// every step a window of `h` steps can start from: at the first step only where `h` covers
/// every grip (whole-grip training reads `occ_gt.npy` at the states before the grips alone),
/// else at every step.
pub(super) fn sequences(
    ds: &Dataset,
    episodes: &[usize],
    method: StateMethod,
    targets: Targets,
    voxels: Option<usize>,
    truth: bool,
    config: &DynamicsConfig,
) -> anyhow::Result<Vec<GripSequence>> {
    let mut plan = Vec::new();
    for &e in episodes {
        for (g, grip) in ds.record(e)?.grips.iter().enumerate() {
            let frames = step_frames(grip.frames[0], grip.frames[1], config.stride)
                .with_context(|| format!("{} grip {g}", episode_name(e)))?;
            plan.push((e, g, frames));
        }
    }
    let material = targets == Targets::Material;
    let first_voxels = voxels.is_some_and(|h| plan.iter().all(|(_, _, fs)| fs.len() - 1 <= h));
    // How many of a grip's steps, from its first, the CNN reads.
    let voxel_steps = |fs: &[usize]| match voxels {
        None => 0,
        Some(_) if first_voxels => 1,
        Some(_) => fs.len(),
    };
    let voxelled: BTreeSet<(usize, usize)> = plan
        .iter()
        .flat_map(|(e, _, fs)| fs[..voxel_steps(fs)].iter().map(move |&f| (*e, f)))
        .collect();
    // Which frames need a state of their own: with material targets, only a grip's first.
    let observed: BTreeSet<(usize, usize)> = plan
        .iter()
        .flat_map(|(e, _, fs)| {
            let n = if material { 1 } else { fs.len() };
            fs[..n].iter().map(move |&f| (*e, f))
        })
        .collect();
    let frames: BTreeSet<(usize, usize)> = plan
        .iter()
        .flat_map(|(e, _, fs)| fs.iter().map(move |&f| (*e, f)))
        .collect();
    let frames: Vec<(usize, usize)> = frames.into_iter().collect();
    let pb = progress::bar(frames.len() as u64, &format!("{} states", method.name()));
    struct PerFrame {
        state: Option<Vec<Point>>,
        voxels: Option<Voxels>,
        truth: Option<Vec<Point>>,
        particles: Option<Vec<Point>>,
    }
    let loaded: HashMap<(usize, usize), PerFrame> = frames
        .par_iter()
        .map(|&(e, f)| -> anyhow::Result<_> {
            let own = observed.contains(&(e, f));
            let cnn = voxelled.contains(&(e, f));
            // One read of occ_gt.npy serves both the state and the CNN's input.
            let classes = ((own && method == StateMethod::OccGt) || cnn)
                .then(|| ds.grid(e, f, OCC_GT))
                .transpose()?;
            let state = own
                .then(|| ds.state(e, f, method, config.points, classes.as_deref()))
                .transpose()?;
            let v = match (&classes, cnn) {
                (Some(c), true) => Some(ds.voxels(e, f, c)?),
                _ => None,
            };
            let particles = (material || truth)
                .then(|| ds.particles(e, f))
                .transpose()?;
            let t = match (&particles, truth) {
                (Some(p), true) => Some(farthest_points(p, config.points)?),
                _ => None,
            };
            pb.inc(1);
            let particles = particles.filter(|_| material);
            Ok((
                (e, f),
                PerFrame {
                    state,
                    voxels: v,
                    truth: t,
                    particles,
                },
            ))
        })
        .collect::<anyhow::Result<_>>()?;
    pb.finish_and_clear();
    plan.into_iter()
        .map(|(e, g, frames)| {
            let get = |f: usize| &loaded[&(e, f)];
            let states = if material {
                let first = get(frames[0]);
                let s0 = first.state.clone().expect("a grip's first state is loaded");
                let p0 = first.particles.as_deref().expect("particles are loaded");
                let later: Vec<&[Point]> = frames[1..]
                    .iter()
                    .map(|&f| get(f).particles.as_deref().expect("particles are loaded"))
                    .collect();
                let moved = advect(&s0, p0, &later, ADVECT_NEIGHBOURS)
                    .with_context(|| format!("{} grip {g}", episode_name(e)))?;
                std::iter::once(s0).chain(moved).collect()
            } else {
                correspond(
                    frames
                        .iter()
                        .map(|&f| get(f).state.clone().expect("every state is loaded"))
                        .collect(),
                )?
            };
            let mut fingers = Vec::with_capacity(frames.len());
            for (j, &f) in frames.iter().enumerate() {
                fingers.push(if j == 0 {
                    before_first(
                        &ds.finger_nodes(e, f + 1, config.finger_nodes, config.finger_reach)?,
                        &ds.finger_nodes(e, f + 2, config.finger_nodes, config.finger_reach)?,
                    )
                } else {
                    ds.finger_nodes(e, f, config.finger_nodes, config.finger_reach)?
                });
            }
            let seq = GripSequence {
                episode: e,
                grip: g,
                states,
                fingers,
                // A grip's first frame is the previous grip's last: take only this grip's own.
                voxels: frames[..voxel_steps(&frames)]
                    .iter()
                    .filter_map(|&f| get(f).voxels.clone())
                    .collect(),
                truth: frames
                    .iter()
                    .filter_map(|&f| get(f).truth.clone())
                    .collect(),
                frames,
            };
            seq.check()?;
            Ok(seq)
        })
        .collect()
}

/// A dataset to train on, split into the episodes trained on and those held out.
pub(super) struct TrainingSet {
    pub(super) ds: Dataset,
    pub(super) train: Vec<usize>,
    pub(super) held: Vec<usize>,
}

impl TrainingSet {
    /// What a model's record says of it.
    pub(super) fn used(&self) -> DatasetUse {
        DatasetUse {
            dataset: self.ds.dir.display().to_string(),
            dataset_sha256: self.ds.sha256.clone(),
            train_episodes: self.train.clone(),
        }
    }
}

/// The datasets of `--data`, each split by `holdout`: one scene's (the same fingers and
/// grid), none given twice.
pub(super) fn open_training_sets(
    dirs: &[PathBuf],
    holdout: f64,
) -> anyhow::Result<Vec<TrainingSet>> {
    let mut sets: Vec<TrainingSet> = Vec::new();
    for dir in dirs {
        let ds = open(dir)?;
        if let Some(first) = sets.first().map(|s| &s.ds) {
            if sets.iter().any(|s| s.ds.sha256 == ds.sha256) {
                anyhow::bail!("--data {}: given twice", ds.dir.display());
            }
            if ds.scene.fingers.radius != first.scene.fingers.radius
                || ds.scene.grid.dx != first.scene.grid.dx
            {
                anyhow::bail!(
                    "--data {}: another scene's fingers or grid than {}",
                    ds.dir.display(),
                    first.dir.display()
                );
            }
        }
        let (train, held) =
            split(&ds.episodes, holdout).with_context(|| ds.dir.display().to_string())?;
        sets.push(TrainingSet { ds, train, held });
    }
    Ok(sets)
}
