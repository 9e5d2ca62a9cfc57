//! `clayform occgt DIR`, `clayform eval occgt DIR` and `clayform eval state DIR`.

use std::io::Write as _;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Context;
use clayform_data::layout::*;
use clayform_data::{Dataset, FrameInfo};
use clayform_geom::io::npy::write_array;
use clayform_geom::io::png::{DepthImage, RgbImage, write_rgb};
use clayform_geom::{GridSpec, StateMethod};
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

/// The dataset's scene text (or `--scene`'s).
pub(crate) fn scene_text(
    ds: &Dataset,
    scene: &Option<String>,
) -> anyhow::Result<(String, PathBuf)> {
    Ok(match scene {
        Some(s) => scenes::load_text(s).context("--scene")?,
        None => ds
            .scene_text()
            .context("cannot read the dataset's scene (give --scene)")?,
    })
}

/// The RGB-D views of `cameras` of a frame.
fn read_views(
    ds: &Dataset,
    e: usize,
    f: usize,
    cameras: &[usize],
) -> anyhow::Result<Vec<(RgbImage, DepthImage)>> {
    cameras
        .iter()
        .map(|&c| Ok((ds.rgb(e, f, c)?, ds.depth(e, f, c)?)))
        .collect()
}

/// Runs the pipeline over a dataset.
pub fn run(args: OccgtArgs) -> anyhow::Result<()> {
    let dir = &args.dir;
    let ds = Dataset::open(dir)?;
    let (text, scene_path) = scene_text(&ds, &args.scene)?;
    let cfg = OccGtConfig::from_toml(&text, &scene_path)?;
    let all = &ds.cameras;
    let subset = selection(&args.cameras, all.len())?;
    let used: Vec<usize> = subset.clone().unwrap_or_else(|| (0..all.len()).collect());
    let (name, rgb_name_out) = output_names(subset.as_deref());
    let jobs = ds.frames(args.episode, args.frame)?;
    let every = args.every.unwrap_or(1) as usize;
    let jobs: Vec<FrameInfo> = jobs.into_iter().filter(|j| j.frame % every == 0).collect();
    if jobs.is_empty() {
        anyhow::bail!(
            "{}: no selected frame is a multiple of {every}",
            dir.display()
        );
    }
    let todo: Vec<&FrameInfo> = jobs
        .iter()
        .filter(|j| {
            let f = ds.frame_dir(j.episode, j.frame);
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
        let fdir: PathBuf = ds.frame_dir(job.episode, job.frame);
        let images = read_views(&ds, job.episode, job.frame, &used)?;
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
    if subset.is_none() {
        write_rgb(
            &preview,
            &clayform_data::contact_sheet(dir, shown.episode, shown.frame)?,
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
                shown.name,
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
    let ds = Dataset::open(&args.dir)?;
    let subset = selection(&args.cameras, ds.cameras.len())?;
    let (name, _) = output_names(subset.as_deref());
    let jobs = ds.frames(None, None)?;
    let scores = jobs
        .par_iter()
        .map(|j| {
            let pred = ds.grid(j.episode, j.frame, &name)?;
            let truth = ds.grid(j.episode, j.frame, OCC_ORACLE)?;
            Ok(score(&pred, &truth))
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
    method: StateMethod,
    ds: &Dataset,
    job: &FrameInfo,
    upper: &[usize],
    cfg: &OccGtConfig,
) -> anyhow::Result<Vec<clayform_geom::Point>> {
    use clayform_occgt::state::*;
    let fdir = ds.frame_dir(job.episode, job.frame);
    Ok(match method {
        StateMethod::OccGt | StateMethod::Oracle => {
            let name = if method == StateMethod::Oracle {
                OCC_ORACLE
            } else {
                OCC_GT
            };
            let occ = ds.grid(job.episode, job.frame, name)?;
            occupancy_state(&GridSpec::occupancy(), &occ, STATE_POINTS)
                .with_context(|| fdir.join(name).display().to_string())?
        }
        _ => {
            let images = read_views(ds, job.episode, job.frame, upper)?;
            let views: Vec<View<'_>> = upper
                .iter()
                .zip(&images)
                .map(|(&c, (rgb, depth))| View {
                    camera: &ds.cameras[c],
                    rgb,
                    depth,
                })
                .collect();
            let r = if method == StateMethod::Surface {
                surface_state(&views, cfg, STATE_POINTS)
            } else {
                robocraft_points(&views, &job.fingers, cfg, DENSE_LATTICE)
            };
            r.with_context(|| fdir.display().to_string())?
        }
    })
}

/// Lattice of RoboCraft's points inside the mesh (m).
const DENSE_LATTICE: f64 = 0.0015;

/// Scores a state representation over every frame.
pub fn state(args: EvalStateArgs, device: DeviceChoice) -> anyhow::Result<()> {
    use clayform_geom::metrics::{DcdParams, distances};
    let dir = &args.dir;
    let ds = Dataset::open(dir)?;
    let (text, scene_path) = scene_text(&ds, &args.scene)?;
    let cfg = OccGtConfig::from_toml(&text, &scene_path)?;
    let scene = clayform_sim::Scene::from_toml(&text, &scene_path)?;
    let alpha = args.alpha.unwrap_or_else(|| scene.scaled_dcd_alpha(500.0));
    let params = DcdParams {
        alpha,
        lambda: args.lambda,
    };
    let n = ds.cameras.len();
    let upper: Vec<usize> = match &args.cameras {
        Some(_) => selection(&args.cameras, n)?.unwrap_or_else(|| (0..n).collect()),
        None => ds.upper.clone(),
    };
    let jobs = ds.frames(None, None)?;
    let pb = progress::bar(jobs.len() as u64, "state");
    let method = args.method;
    // Dense points (crop, patch) or the state itself, per frame.
    let per_frame: Vec<Vec<clayform_geom::Point>> = if method == StateMethod::OccPred {
        // One frame at a time: the network uses both cores itself.
        let net = super::predictor::Predictor::new(dir, &args.model, super::device(device)?)?;
        jobs.iter()
            .map(|j| {
                let mut p = net.predict(j.episode, j.frame)?;
                pb.inc(1);
                let spec = GridSpec::occupancy();
                clayform_occgt::state::clear_fingers(&spec, &mut p.classes, &j.fingers);
                clayform_occgt::state::clear_swept(&spec, &mut p.classes, &j.swept);
                clayform_occgt::state::occupancy_state(
                    &spec,
                    &p.classes,
                    clayform_occgt::state::STATE_POINTS,
                )
                .with_context(|| format!("{} frame {}: the predicted occupancy", j.name, j.frame))
            })
            .collect::<anyhow::Result<_>>()?
    } else {
        jobs.par_iter()
            .map(|j| {
                let r = state_of(method, &ds, j, &upper, &cfg);
                pb.inc(1);
                r
            })
            .collect::<anyhow::Result<_>>()?
    };
    pb.finish_and_clear();
    let states: Vec<Vec<clayform_geom::Point>> = match method {
        StateMethod::Crop | StateMethod::Patch => {
            let mut out = Vec::with_capacity(jobs.len());
            for (i, j) in jobs.iter().enumerate() {
                let dense =
                    if method == StateMethod::Patch && i > 0 && jobs[i - 1].episode == j.episode {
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
                        .with_context(|| format!("{} frame {}", j.name, j.frame))?,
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
            let particles = ds.particles(j.episode, j.frame)?;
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
                    j.name, j.frame, j.phase, d.dcd, d.cd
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
            "method": method.name(),
            "frames": scored.len(),
            "alpha": alpha,
            "lambda": args.lambda,
            "emd": stat(scored.iter().map(|d| d.emd.unwrap_or(f64::NAN)).collect()),
            "dcd": stat(scored.iter().map(|d| d.dcd).collect()),
            "cd": stat(scored.iter().map(|d| d.cd).collect()),
            "cameras": if matches!(method, StateMethod::OccGt | StateMethod::Oracle) { serde_json::Value::Null } else { serde_json::json!(upper) },
            "model": if method == StateMethod::OccPred { serde_json::json!(args.model) } else { serde_json::Value::Null },
        })
    );
    Ok(())
}
