//! `clayform occgt DIR` and `clayform eval occgt DIR`.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Context;
use clayform_data::layout::*;
use clayform_data::manifest::read_json;
use clayform_data::{EpisodeRecord, Manifest};
use clayform_geom::io::npy::{read_array_shaped, write_array};
use clayform_geom::io::png::{DepthImage, RgbImage, read_depth, read_rgb, write_rgb};
use clayform_geom::{Camera, Capsule, GridSpec};
use clayform_occgt::iou::{score, summarise};
use clayform_occgt::{OccGtConfig, Stages, View, occupancy_gt};
use rayon::prelude::*;

use crate::args::{DeviceChoice, EvalOccgtArgs, EvalStateArgs, OccgtArgs};
use crate::{progress, scenes};

/// Output file names for a camera subset (`None`: all cameras).
fn output_names(cameras: Option<&[usize]>) -> (String, String) {
    match cameras {
        None => (OCC_GT.into(), OCC_GT_RGB.into()),
        Some(c) => {
            let tag = c
                .iter()
                .map(|i| i.to_string())
                .collect::<Vec<_>>()
                .join("-");
            (
                format!("occ_gt_cams-{tag}.npy"),
                format!("occ_gt_rgb_cams-{tag}.npy"),
            )
        }
    }
}

/// The camera selection, checked against the dataset; `None` when it is all of them in order.
fn selection(cameras: &Option<Vec<usize>>, n: usize) -> anyhow::Result<Option<Vec<usize>>> {
    let Some(c) = cameras else { return Ok(None) };
    if c.is_empty() {
        anyhow::bail!("--cameras: no camera given");
    }
    if let Some(bad) = c.iter().find(|&&i| i >= n) {
        anyhow::bail!(
            "--cameras: camera {bad} does not exist (the dataset has {n}: 0..{})",
            n - 1
        );
    }
    let mut sorted = c.clone();
    sorted.sort_unstable();
    sorted.dedup();
    if sorted.len() != c.len() {
        anyhow::bail!("--cameras: a camera is listed twice");
    }
    Ok((sorted != (0..n).collect::<Vec<_>>()).then_some(sorted))
}

/// A frame to process.
pub(crate) struct Job {
    pub episode: String,
    pub frame: usize,
    pub fingers: Vec<Capsule>,
    /// The fingers of every frame of the latest grip begun by this one, this one's included.
    pub swept: Vec<Capsule>,
    /// The grip phase of the frame ("initial", "close", "open", "rest").
    pub phase: String,
}

fn jobs(
    dir: &Path,
    manifest: &Manifest,
    episode: Option<usize>,
    frame: Option<usize>,
) -> anyhow::Result<Vec<Job>> {
    let mut out = Vec::new();
    let mut found = false;
    for ep in &manifest.episodes {
        if episode.is_some_and(|e| episode_name(e) != ep.name) {
            continue;
        }
        found = true;
        let record: EpisodeRecord = read_json(&dir.join(&ep.name).join(EPISODE_JSON))?;
        for f in &record.frames {
            if frame.is_some_and(|x| x != f.frame) {
                continue;
            }
            out.push(Job {
                episode: ep.name.clone(),
                frame: f.frame,
                fingers: record.fingers(f),
                swept: record.latest_sweep(f.frame),
                phase: f.phase.clone(),
            });
        }
    }
    if !found {
        anyhow::bail!(
            "{}: no complete episode {}",
            dir.display(),
            episode.map_or("at all".into(), episode_name)
        );
    }
    if out.is_empty() {
        anyhow::bail!(
            "{}: no frame {} in the selected episodes",
            dir.display(),
            frame.unwrap_or(0)
        );
    }
    Ok(out)
}

pub(crate) fn load_manifest(dir: &Path) -> anyhow::Result<Manifest> {
    let path = dir.join(MANIFEST_JSON);
    if !path.is_file() {
        anyhow::bail!(
            "{}: no manifest.json (not a dataset, or generation unfinished)",
            dir.display()
        );
    }
    Ok(read_json(&path)?)
}

/// The dataset's scene text (or `--scene`'s).
pub(crate) fn scene_text(dir: &Path, scene: &Option<String>) -> anyhow::Result<(String, PathBuf)> {
    Ok(match scene {
        Some(s) => scenes::load_text(s).context("--scene")?,
        None => {
            let p = dir.join(SCENE_TOML);
            let t = std::fs::read_to_string(&p).with_context(|| {
                format!(
                    "{}: cannot read the dataset's scene (give --scene)",
                    p.display()
                )
            })?;
            (t, p)
        }
    })
}

/// Reads the views of `cameras` in a frame directory.
fn read_views(fdir: &Path, cameras: &[usize]) -> anyhow::Result<Vec<(RgbImage, DepthImage)>> {
    cameras
        .iter()
        .map(|&c| {
            Ok((
                read_rgb(&fdir.join(rgb_name(c)))?,
                read_depth(&fdir.join(depth_name(c)))?,
            ))
        })
        .collect()
}

/// Runs the pipeline over a dataset.
pub fn run(args: OccgtArgs) -> anyhow::Result<()> {
    let dir = &args.dir;
    let manifest = load_manifest(dir)?;
    let (text, scene_path) = scene_text(dir, &args.scene)?;
    let cfg = OccGtConfig::from_toml(&text, &scene_path)?;
    let all: Vec<Camera> = manifest.cameras.iter().map(|c| c.camera()).collect();
    let subset = selection(&args.cameras, all.len())?;
    let used: Vec<usize> = subset.clone().unwrap_or_else(|| (0..all.len()).collect());
    let (name, rgb_name_out) = output_names(subset.as_deref());
    let jobs = jobs(dir, &manifest, args.episode, args.frame)?;
    let every = args.every.unwrap_or(1) as usize;
    let jobs: Vec<Job> = jobs.into_iter().filter(|j| j.frame % every == 0).collect();
    if jobs.is_empty() {
        anyhow::bail!(
            "{}: no selected frame is a multiple of {every}",
            dir.display()
        );
    }
    let todo: Vec<&Job> = jobs
        .iter()
        .filter(|j| {
            let f = dir.join(&j.episode).join(frame_dir(j.frame));
            args.force
                || args.debug
                || !(f.join(&name).is_file() && f.join(&rgb_name_out).is_file())
        })
        .collect();
    let spec = GridSpec::occupancy();
    let pb = progress::bar(todo.len() as u64, "occgt");
    let t0 = std::time::Instant::now();
    let done = AtomicUsize::new(0);
    todo.par_iter().try_for_each(|job| -> anyhow::Result<()> {
        let fdir: PathBuf = dir.join(&job.episode).join(frame_dir(job.frame));
        let images = read_views(&fdir, &used)?;
        let views: Vec<View<'_>> = used
            .iter()
            .zip(&images)
            .map(|(&c, (rgb, depth))| View {
                camera: &all[c],
                rgb,
                depth,
            })
            .collect();
        let mut stages = args.debug.then(Stages::default);
        let occ = occupancy_gt(&views, &job.fingers, &cfg, &spec, stages.as_mut())
            .with_context(|| format!("{}", fdir.display()))?;
        write_array(&fdir.join(&name), &spec.dims, &occ.classes)?;
        let [x, y, z] = spec.dims;
        write_array(&fdir.join(&rgb_name_out), &[x, y, z, 3], &occ.rgb)?;
        if let Some(s) = stages {
            s.write(&fdir.join("occgt_debug"))?;
        }
        done.fetch_add(1, Ordering::Relaxed);
        pb.inc(1);
        Ok(())
    })?;
    pb.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    let n = done.load(Ordering::Relaxed);
    // A picture to look at: oracle and RGB-D occupancy side by side, mid-grip where possible.
    let preview = dir.join("occgt_preview.png");
    let shown = jobs
        .iter()
        .find(|j| j.frame == 31)
        .or_else(|| jobs.iter().find(|j| j.frame == 30))
        .unwrap_or(&jobs[0]);
    let episode = parse_episode_name(&shown.episode).unwrap_or(0);
    if subset.is_none() {
        write_rgb(
            &preview,
            &clayform_data::contact_sheet(dir, episode, shown.frame)?,
        )?;
    }
    eprintln!(
        "occgt: {n} frames in {wall:.1} s ({:.2} s/frame on {} threads), {} already done; cameras {:?}; wrote {name} and {rgb_name_out} in each frame of {}{}",
        wall / n.max(1) as f64,
        rayon::current_num_threads(),
        jobs.len() - todo.len(),
        used,
        dir.display(),
        if subset.is_none() {
            format!(
                " (preview {}: {} frame {})",
                preview.display(),
                shown.episode,
                shown.frame
            )
        } else {
            String::new()
        }
    );
    println!(
        "{}",
        serde_json::json!({"frames": n, "skipped": jobs.len() - todo.len(), "wall_s": wall,
            "seconds_per_frame": (n > 0).then(|| wall / n as f64), "cameras": used, "output": name})
    );
    Ok(())
}

/// Scores the pipeline's output against the oracle.
pub fn eval(args: EvalOccgtArgs) -> anyhow::Result<()> {
    let dir = &args.dir;
    let manifest = load_manifest(dir)?;
    let subset = selection(&args.cameras, manifest.cameras.len())?;
    let (name, _) = output_names(subset.as_deref());
    let jobs = jobs(dir, &manifest, None, None)?;
    let shape = [Some(100), Some(100), Some(40)];
    let scores = jobs
        .par_iter()
        .map(|j| {
            let fdir = dir.join(&j.episode).join(frame_dir(j.frame));
            let gt = fdir.join(&name);
            if !gt.is_file() {
                anyhow::bail!(
                    "{}: missing (run `clayform occgt {}` first)",
                    gt.display(),
                    dir.display()
                );
            }
            let pred = read_array_shaped::<u8>(&gt, &shape)?;
            let truth = read_array_shaped::<u8>(&fdir.join(OCC_ORACLE), &shape)?;
            Ok(score(&pred.data, &truth.data))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let s = |f: fn(&clayform_occgt::iou::FrameScores) -> Option<f64>| {
        let m = summarise(scores.iter().map(f));
        serde_json::json!({"mean": m.mean, "worst": m.worst, "frames": m.frames})
    };
    println!(
        "{}",
        serde_json::json!({
            "frames": scores.len(),
            "plasticine_iou": s(|x| x.plasticine),
            "gripper_iou": s(|x| x.gripper),
            "plane_iou": s(|x| x.plane),
            "geometric_iou": s(|x| x.geometric),
            "miou": s(|x| x.miou),
        })
    );
    Ok(())
}

/// One frame's state from a method, against the truth.
pub(crate) fn state_of(
    method: &str,
    dir: &Path,
    job: &Job,
    cameras: &[Camera],
    upper: &[usize],
    cfg: &OccGtConfig,
) -> anyhow::Result<Vec<clayform_geom::Point>> {
    use clayform_occgt::state::*;
    let fdir = dir.join(&job.episode).join(frame_dir(job.frame));
    Ok(match method {
        "occ-gt" | "oracle" => {
            let path = fdir.join(if method == "oracle" {
                OCC_ORACLE
            } else {
                OCC_GT
            });
            if !path.is_file() {
                anyhow::bail!(
                    "{}: missing (run `clayform occgt {}` first)",
                    path.display(),
                    dir.display()
                );
            }
            let occ = read_array_shaped::<u8>(&path, &[Some(100), Some(100), Some(40)])?;
            occupancy_state(&GridSpec::occupancy(), &occ.data, STATE_POINTS)
                .with_context(|| path.display().to_string())?
        }
        _ => {
            let images = read_views(&fdir, upper)?;
            let views: Vec<View<'_>> = upper
                .iter()
                .zip(&images)
                .map(|(&c, (rgb, depth))| View {
                    camera: &cameras[c],
                    rgb,
                    depth,
                })
                .collect();
            let r = if method == "surface" {
                surface_state(&views, cfg, STATE_POINTS)
            } else {
                robocraft_points(&views, &job.fingers, cfg, DENSE_LATTICE)
            };
            r.with_context(|| fdir.display().to_string())?
        }
    })
}

/// The paper's DCD α (`paper`, for its 0.25 m object) at the scene's object size: α
/// multiplies a squared length.
pub(crate) fn scaled_alpha(scene: &clayform_sim::Scene, paper: f64) -> f64 {
    let w = scene.object.shape.area().sqrt();
    paper * (0.25 / w).powi(2)
}

/// Lattice of RoboCraft's points inside the mesh (m).
const DENSE_LATTICE: f64 = 0.0015;

/// Scores a state representation over every frame.
pub fn state(args: EvalStateArgs, device: DeviceChoice) -> anyhow::Result<()> {
    use clayform_geom::metrics::{DcdParams, distances};
    let dir = &args.dir;
    let manifest = load_manifest(dir)?;
    let (text, scene_path) = scene_text(dir, &args.scene)?;
    let cfg = OccGtConfig::from_toml(&text, &scene_path)?;
    let scene = clayform_sim::Scene::from_toml(&text, &scene_path)?;
    let alpha = args.alpha.unwrap_or_else(|| scaled_alpha(&scene, 500.0));
    let params = DcdParams {
        alpha,
        lambda: args.lambda,
    };
    let cameras: Vec<Camera> = manifest.cameras.iter().map(|c| c.camera()).collect();
    let upper: Vec<usize> = match &args.cameras {
        Some(_) => {
            selection(&args.cameras, cameras.len())?.unwrap_or_else(|| (0..cameras.len()).collect())
        }
        None => (0..cameras.len())
            .filter(|&c| cameras[c].centre().z > 0.0)
            .collect(),
    };
    let jobs = jobs(dir, &manifest, None, None)?;
    let pb = progress::bar(jobs.len() as u64, "state");
    let method = args.method.as_str();
    // Dense points (crop, patch) or the state itself, per frame.
    let per_frame: Vec<Vec<clayform_geom::Point>> = if method == "occ-pred" {
        // One frame at a time: the network uses both cores itself.
        let net = super::occnet::Predictor::new(dir, &args.model, super::device(device)?)?;
        jobs.iter()
            .map(|j| {
                let e = parse_episode_name(&j.episode)
                    .with_context(|| format!("{}: episode `{}`", dir.display(), j.episode))?;
                let mut p = net.predict(e, j.frame)?;
                pb.inc(1);
                let spec = GridSpec::occupancy();
                clayform_occgt::state::clear_fingers(&spec, &mut p.classes, &j.fingers);
                clayform_occgt::state::clear_swept(&spec, &mut p.classes, &j.swept);
                clayform_occgt::state::occupancy_state(
                    &spec,
                    &p.classes,
                    clayform_occgt::state::STATE_POINTS,
                )
                .with_context(|| {
                    format!("{} frame {}: the predicted occupancy", j.episode, j.frame)
                })
            })
            .collect::<anyhow::Result<_>>()?
    } else {
        jobs.par_iter()
            .map(|j| {
                let r = state_of(method, dir, j, &cameras, &upper, &cfg);
                pb.inc(1);
                r
            })
            .collect::<anyhow::Result<_>>()?
    };
    pb.finish_and_clear();
    let states: Vec<Vec<clayform_geom::Point>> = match method {
        "crop" | "patch" => {
            let mut out = Vec::with_capacity(jobs.len());
            for (i, j) in jobs.iter().enumerate() {
                let dense = if method == "patch" && i > 0 && jobs[i - 1].episode == j.episode {
                    clayform_occgt::state::patch_points(
                        &per_frame[i],
                        &per_frame[i - 1],
                        &j.fingers,
                        0.01,
                        0.002,
                    )
                } else {
                    per_frame[i].clone()
                };
                out.push(
                    clayform_occgt::state::crop_state(&dense, clayform_occgt::state::STATE_POINTS)
                        .with_context(|| format!("{} frame {}", j.episode, j.frame))?,
                );
            }
            out
        }
        _ => per_frame,
    };
    let scored = jobs
        .par_iter()
        .zip(&states)
        .map(|(j, s)| {
            let path = dir
                .join(&j.episode)
                .join(frame_dir(j.frame))
                .join(PARTICLES);
            let particles = clayform_geom::io::npy::read_points(&path)?;
            let truth = clayform_geom::farthest_points(&particles, s.len())?;
            Ok(distances(s, &truth, params)?)
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    if let Some(path) = &args.per_frame {
        clayform_geom::io::write_atomically(path, |w| {
            writeln!(w, "episode,frame,phase,emd_m,dcd,cd_m")?;
            for (j, d) in jobs.iter().zip(&scored) {
                let emd = d.emd.unwrap_or(f64::NAN);
                writeln!(
                    w,
                    "{},{},{},{emd},{},{}",
                    j.episode, j.frame, j.phase, d.dcd, d.cd
                )?;
            }
            Ok(())
        })?;
    }
    let stat = |v: Vec<f64>| {
        let (m, sd) = clayform_geom::math::mean_std(&v);
        serde_json::json!({"mean": m, "std": sd})
    };
    println!(
        "{}",
        serde_json::json!({
            "method": method,
            "frames": scored.len(),
            "alpha": alpha,
            "lambda": args.lambda,
            "emd": stat(scored.iter().map(|d| d.emd.unwrap_or(f64::NAN)).collect()),
            "dcd": stat(scored.iter().map(|d| d.dcd).collect()),
            "cd": stat(scored.iter().map(|d| d.cd).collect()),
            "cameras": if matches!(method, "occ-gt" | "oracle") { serde_json::Value::Null } else { serde_json::json!(upper) },
            "model": if method == "occ-pred" { serde_json::json!(args.model) } else { serde_json::Value::Null },
        })
    );
    Ok(())
}
