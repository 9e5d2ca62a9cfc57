//! `clayform train occnet`, `clayform eval occnet`, `clayform predict`: the occupancy network
//! on a dataset's upper cameras, supervised by `occ_gt.npy`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use burn::optim::AdamConfig;
use burn::tensor::Device;
use clayform_data::layout::*;
use clayform_data::manifest::sha256_hex;
use clayform_data::sheet::occupancy_views;
use clayform_geom::Camera;
use clayform_geom::io::npy::{read_array_shaped, write_array};
use clayform_geom::io::png::{RgbImage, read_rgb, write_rgb};
use clayform_occgt::iou::{FrameScores, score, summarise};
use clayform_perceive::file::{self, TrainingRecord};
use clayform_perceive::loss::Targets;
use clayform_perceive::model::{CLASSES, OccNetConfig, Sampling, Window};
use clayform_perceive::train::{class_weights, learning_rate, train_step};
use clayform_perceive::views::{Jitter, Views};
use clayform_perceive::{OccNet, Prediction};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rayon::prelude::*;

use super::occgt::load_manifest;
use super::training::{
    checkpoint_path, command_line, loss_png_path, optimizer_state, resumed_optimizer, split,
    write_loss_png,
};
use crate::args::{DeviceChoice, EvalOccnetArgs, PredictArgs, TrainOccnetArgs};
use crate::progress;

const GRID: [usize; 3] = [100, 100, 40];
const SHAPE: [Option<usize>; 3] = [Some(100), Some(100), Some(40)];

/// Epochs of each preset (the cpu preset: ≈ 10 min an epoch of 600 frames on two cores).
fn preset_epochs(preset: &str) -> usize {
    match preset {
        "gpu" => 24,
        _ => 7,
    }
}

/// A dataset as the network sees it.
struct Dataset {
    dir: PathBuf,
    episodes: Vec<usize>,
    cameras: Vec<Camera>,
    /// The cameras above the plane (the network's views), in index order.
    upper: Vec<usize>,
    sha256: String,
}

fn open(dir: &Path) -> anyhow::Result<Dataset> {
    let manifest = load_manifest(dir)?;
    let cameras: Vec<Camera> = manifest.cameras.iter().map(|c| c.camera()).collect();
    let upper: Vec<usize> = (0..cameras.len())
        .filter(|&c| cameras[c].centre().z > 0.0)
        .collect();
    let mut episodes = manifest
        .episodes
        .iter()
        .map(|e| {
            parse_episode_name(&e.name)
                .with_context(|| format!("{}: episode `{}`", dir.display(), e.name))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    episodes.sort_unstable();
    let ds_json = dir.join(DATASET_JSON);
    let sha256 =
        sha256_hex(&std::fs::read(&ds_json).with_context(|| ds_json.display().to_string())?);
    Ok(Dataset {
        dir: dir.to_path_buf(),
        episodes,
        cameras,
        upper,
        sha256,
    })
}

impl Dataset {
    fn frame_dir(&self, e: usize, f: usize) -> PathBuf {
        self.dir.join(episode_name(e)).join(frame_dir(f))
    }

    /// The frames of `episodes` that have `occ_gt.npy`, in order.
    fn labelled(&self, episodes: &[usize]) -> anyhow::Result<Vec<(usize, usize)>> {
        let mut out = Vec::new();
        for &e in episodes {
            let fdir = self.dir.join(episode_name(e)).join("frames");
            let mut frames: Vec<usize> = std::fs::read_dir(&fdir)
                .with_context(|| fdir.display().to_string())?
                .filter_map(|d| d.ok()?.file_name().to_str()?.parse().ok())
                .filter(|&f| self.frame_dir(e, f).join(OCC_GT).is_file())
                .collect();
            frames.sort_unstable();
            out.extend(frames.into_iter().map(|f| (e, f)));
        }
        if out.is_empty() {
            anyhow::bail!(
                "{}: no frame of episodes {episodes:?} has {OCC_GT} (run `clayform occgt {}` first)",
                self.dir.display(),
                self.dir.display()
            );
        }
        Ok(out)
    }

    /// The network's views of one frame: the cameras above the plane.
    fn views(&self, e: usize, f: usize, cfg: &OccNetConfig) -> anyhow::Result<Views> {
        let fdir = self.frame_dir(e, f);
        let images = self
            .upper
            .iter()
            .map(|&c| read_rgb(&fdir.join(rgb_name(c))))
            .collect::<Result<Vec<_>, _>>()?;
        let refs: Vec<&RgbImage> = images.iter().collect();
        Views::new(&refs, &self.upper_cameras(), cfg).with_context(|| fdir.display().to_string())
    }

    fn grid(&self, e: usize, f: usize, name: &str) -> anyhow::Result<Vec<u8>> {
        Ok(read_array_shaped::<u8>(&self.frame_dir(e, f).join(name), &SHAPE)?.data)
    }

    /// The cameras of the network's views.
    fn upper_cameras(&self) -> Vec<Camera> {
        self.upper
            .iter()
            .map(|&c| self.cameras[c].clone())
            .collect()
    }

    /// Refuses a network (`who`) that takes another number of views than this dataset has
    /// cameras above the plane.
    fn check_views(&self, views: usize, who: &str) -> anyhow::Result<()> {
        if self.upper.len() != views {
            anyhow::bail!(
                "{}: {} cameras above the plane; {who} takes {views} views",
                self.dir.display(),
                self.upper.len()
            );
        }
        Ok(())
    }
}

/// `clayform train occnet`.
pub fn train(args: TrainOccnetArgs, device: DeviceChoice) -> anyhow::Result<()> {
    let ds = open(&args.data)?;
    let (train_eps, held) = split(&ds.episodes, args.holdout)?;
    let device = super::device(device)?.autodiff();
    let ckpt = checkpoint_path(&args.out);
    let epochs = args.epochs.unwrap_or_else(|| preset_epochs(&args.preset));
    let frames = ds.labelled(&train_eps)?;
    let (mut net, mut optim, mut record) = if args.resume {
        if !ckpt.is_file() {
            anyhow::bail!("{}: no checkpoint to resume from", ckpt.display());
        }
        let l = file::load(&ckpt, &device)?;
        if l.training.dataset_sha256 != ds.sha256 || l.training.train_episodes != train_eps {
            anyhow::bail!(
                "{}: trained on another dataset or split than {} --holdout {}",
                ckpt.display(),
                ds.dir.display(),
                args.holdout
            );
        }
        (l.net, resumed_optimizer(&ckpt, l.optimizer)?, l.training)
    } else {
        device.seed(args.seed);
        let mut net = match &args.init {
            Some(p) => file::load(p, &device)?.net,
            None => OccNet::new(OccNetConfig::preset(&args.preset)?, &device)?,
        };
        match args.sampling.as_deref() {
            Some("nearest") => net = net.with_sampling(Sampling::Nearest),
            Some("bilinear") => net = net.with_sampling(Sampling::Bilinear),
            _ => {}
        }
        match args.window.as_deref() {
            Some("workspace") => net = net.with_window(Window::TABLETOP),
            Some("full") => net = net.with_window(Window::Full),
            _ => {}
        }
        let record = TrainingRecord {
            command: command_line(),
            dataset: ds.dir.display().to_string(),
            dataset_sha256: ds.sha256.clone(),
            train_episodes: train_eps.clone(),
            frames: frames.len(),
            labels: OCC_GT.to_string(),
            cameras: ds.upper.clone(),
            epochs,
            epochs_done: 0,
            learning_rate: args.learning_rate,
            class_weights: [1.0; CLASSES],
            jitter: args.jitter,
            seed: args.seed,
            loss_history: Vec::new(),
            seconds: 0.0,
            init: args.init.as_ref().map(|p| p.display().to_string()),
        };
        (net, AdamConfig::new().init(), record)
    };
    record.epochs = epochs;
    let cfg = net.config.clone();
    ds.check_views(cfg.views, "the network")?;
    // Every training frame in memory: the views at the network's size and the labels.
    let pb = progress::bar(frames.len() as u64, "loading frames");
    let data = frames
        .par_iter()
        .map(|&(e, f)| {
            let v = ds.views(e, f, &cfg)?;
            let l = ds.grid(e, f, OCC_GT)?;
            pb.inc(1);
            Ok((v, l))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    pb.finish_and_clear();
    if record.epochs_done == 0 {
        let mut counts = [0u64; CLASSES];
        for (_, l) in &data {
            for &c in l {
                if (c as usize) < CLASSES {
                    counts[c as usize] += 1;
                }
            }
        }
        record.class_weights = class_weights(&counts);
    }
    let rig = net.rig(&ds.upper_cameras(), &device)?;
    let factors = cfg.factors();
    eprintln!(
        "train occnet: {} preset on {} ({} frames of {} training episodes, {} held out), views {:?} at {}x{}, {epochs} epochs, class weights {:?}",
        cfg.preset,
        ds.dir.display(),
        data.len(),
        train_eps.len(),
        held.len(),
        ds.upper,
        cfg.image[0],
        cfg.image[1],
        record.class_weights
    );
    let png = loss_png_path(&args.out);
    let t0 = Instant::now();
    let base = record.seconds;
    let total_steps = epochs * data.len();
    for epoch in record.epochs_done..epochs {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
            record.seed ^ (epoch as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
        );
        let mut order: Vec<usize> = (0..data.len()).collect();
        order.shuffle(&mut rng);
        let pb = progress::bar(order.len() as u64, &format!("epoch {}/{epochs}", epoch + 1));
        let mut sum = 0.0;
        for (n, &i) in order.iter().enumerate() {
            let (views, labels) = &data[i];
            let jitter: Vec<Jitter> = (0..views.count)
                .map(|_| Jitter::random(&mut rng, record.jitter))
                .collect();
            let images = views.tensor(Some(&jitter), &device);
            let targets = Targets::new(labels, GRID, &factors, &record.class_weights, &device);
            let lr = learning_rate(record.learning_rate, epoch * data.len() + n, total_steps);
            let (m, l) = train_step(net, &mut optim, images, &rig, &targets, lr)
                .with_context(|| format!("episode {} frame {}", frames[i].0, frames[i].1))?;
            net = m;
            sum += l;
            pb.set_message(format!("loss {:.4}", sum / (n + 1) as f64));
            pb.inc(1);
        }
        pb.finish_and_clear();
        let mean = sum / order.len().max(1) as f64;
        record.loss_history.push(mean);
        record.epochs_done = epoch + 1;
        record.seconds = base + t0.elapsed().as_secs_f64();
        let state = optimizer_state(&optim)?;
        file::save(&ckpt, &net, &record, Some(&state))?;
        write_loss_png(&png, &record.loss_history)?;
        eprintln!(
            "epoch {}/{epochs}: loss {mean:.4} ({:.0} s so far)",
            epoch + 1,
            record.seconds
        );
    }
    file::save(&args.out, &net, &record, None)?;
    write_loss_png(&png, &record.loss_history)?;
    eprintln!(
        "trained occnet: {} epochs in {:.0} s, final loss {:.4}; wrote {} and {} (score it: clayform eval occnet --data {} --model {})",
        record.epochs_done,
        record.seconds,
        record.loss_history.last().copied().unwrap_or(f64::NAN),
        args.out.display(),
        png.display(),
        ds.dir.display(),
        args.out.display()
    );
    println!(
        "{}",
        serde_json::json!({"out": args.out, "epochs": record.epochs_done, "seconds": record.seconds,
            "loss": record.loss_history, "frames": data.len(), "train_episodes": train_eps,
            "held_out": held, "loss_png": png})
    );
    Ok(())
}

/// A picture: rows of images side by side, on grey.
fn tile(rows: &[Vec<RgbImage>]) -> RgbImage {
    let gap = 4usize;
    let w = rows
        .iter()
        .map(|r| r.iter().map(|i| i.width as usize + gap).sum::<usize>())
        .max()
        .unwrap_or(0)
        + gap;
    let h = rows
        .iter()
        .map(|r| r.iter().map(|i| i.height as usize).max().unwrap_or(0) + gap)
        .sum::<usize>()
        + gap;
    let mut data = vec![90u8; w * h * 3];
    let mut y0 = gap;
    for row in rows {
        let mut x0 = gap;
        for img in row {
            for y in 0..img.height as usize {
                for x in 0..img.width as usize {
                    let s = (y * img.width as usize + x) * 3;
                    let d = ((y0 + y) * w + x0 + x) * 3;
                    data[d..d + 3].copy_from_slice(&img.data[s..s + 3]);
                }
            }
            x0 += img.width as usize + gap;
        }
        y0 += row.iter().map(|i| i.height as usize).max().unwrap_or(0) + gap;
    }
    RgbImage {
        width: w as u32,
        height: h as u32,
        data,
    }
}

/// Top, front and side views of each grid, one row per grid.
fn picture(grids: &[&[u8]]) -> RgbImage {
    tile(
        &grids
            .iter()
            .map(|g| occupancy_views(g, GRID, 300, 300))
            .collect::<Vec<_>>(),
    )
}

fn iou_json(scores: &[FrameScores]) -> serde_json::Value {
    let m = |f: fn(&FrameScores) -> Option<f64>| summarise(scores.iter().map(f)).mean;
    serde_json::json!({
        "plasticine_iou": m(|x| x.plasticine),
        "gripper_iou": m(|x| x.gripper),
        "plane_iou": m(|x| x.plane),
        "geometric_iou": m(|x| x.geometric),
        "miou": m(|x| x.miou),
    })
}

/// `clayform eval occnet`.
pub fn eval(args: EvalOccnetArgs, device: DeviceChoice) -> anyhow::Result<()> {
    let p = Predictor::new(&args.data, &args.model, super::device(device)?)?;
    let (ds, loaded) = (&p.ds, &p.loaded);
    let same = loaded.training.dataset_sha256 == ds.sha256;
    let episodes: Vec<usize> = if same && !args.all {
        ds.episodes
            .iter()
            .copied()
            .filter(|e| !loaded.training.train_episodes.contains(e))
            .collect()
    } else {
        ds.episodes.clone()
    };
    if episodes.is_empty() {
        anyhow::bail!(
            "{}: every episode was trained on (give --all to score them anyway)",
            ds.dir.display()
        );
    }
    let frames = ds.labelled(&episodes)?;
    let pb = progress::bar(frames.len() as u64, "eval occnet");
    let t0 = Instant::now();
    let mut vs_oracle = Vec::new();
    let mut vs_gt = Vec::new();
    let mut worst: Option<(f64, usize, usize, Vec<u8>)> = None;
    // Plasticine IoU of the frames where the fingers are in the grid (pressing in, mostly).
    let mut with_fingers = Vec::new();
    for &(e, f) in &frames {
        let pred = p.predict(e, f)?;
        let oracle = ds.grid(e, f, OCC_ORACLE)?;
        let gt = ds.grid(e, f, OCC_GT)?;
        let s = score(&pred.classes, &oracle);
        let iou = s.plasticine.unwrap_or(1.0);
        if oracle.contains(&2) {
            with_fingers.push(iou);
        }
        if worst.as_ref().is_none_or(|w| iou < w.0) {
            worst = Some((iou, e, f, pred.classes.clone()));
        }
        vs_oracle.push(s);
        vs_gt.push(score(&pred.classes, &gt));
        pb.inc(1);
    }
    pb.finish_and_clear();
    let seconds = t0.elapsed().as_secs_f64();
    let png = ds.dir.join("eval_occnet.png");
    if let Some((iou, e, f, classes)) = &worst {
        let oracle = ds.grid(*e, *f, OCC_ORACLE)?;
        let gt = ds.grid(*e, *f, OCC_GT)?;
        write_rgb(&png, &picture(&[&oracle, &gt, classes]))?;
        eprintln!(
            "eval occnet: {} frames of {} episodes in {seconds:.0} s; plasticine IoU vs the oracle {:.3} on the {} frames with the fingers in the grid; the worst frame (plasticine IoU {iou:.3}, episode {e} frame {f}) in {}: oracle, occ_gt, predicted (top, front, side)",
            frames.len(),
            episodes.len(),
            with_fingers.iter().sum::<f64>() / with_fingers.len().max(1) as f64,
            with_fingers.len(),
            png.display()
        );
    }
    println!(
        "{}",
        serde_json::json!({
            "frames": frames.len(),
            "vs_oracle": iou_json(&vs_oracle),
            "vs_gt": iou_json(&vs_gt),
        })
    );
    Ok(())
}

/// The prediction of one stored frame (for `eval state --method occ-pred`).
pub(crate) struct Predictor {
    loaded: file::Loaded,
    rig: clayform_perceive::geometry::Rig,
    ds: Dataset,
    device: Device,
}

impl Predictor {
    pub(crate) fn new(dir: &Path, model: &Path, device: Device) -> anyhow::Result<Predictor> {
        let ds = open(dir)?;
        let loaded = file::load(model, &device)?;
        ds.check_views(loaded.net.config.views, &model.display().to_string())?;
        let rig = loaded.net.rig(&ds.upper_cameras(), &device)?;
        Ok(Predictor {
            loaded,
            rig,
            ds,
            device,
        })
    }

    pub(crate) fn predict(&self, e: usize, f: usize) -> anyhow::Result<Prediction> {
        let net = &self.loaded.net;
        let views = self.ds.views(e, f, &net.config)?;
        Ok(net.predict(&views, &self.rig, &self.device)?)
    }
}

/// `clayform predict`.
pub fn predict(args: PredictArgs, device: DeviceChoice) -> anyhow::Result<()> {
    let p = Predictor::new(&args.data, &args.model, super::device(device)?)?;
    if !p.ds.episodes.contains(&args.episode) {
        anyhow::bail!("{}: no episode {}", args.data.display(), args.episode);
    }
    if !p.ds.frame_dir(args.episode, args.frame).is_dir() {
        anyhow::bail!(
            "{}: episode {} has no frame {}",
            args.data.display(),
            args.episode,
            args.frame
        );
    }
    let t0 = Instant::now();
    let pred = p.predict(args.episode, args.frame)?;
    let seconds = t0.elapsed().as_secs_f64();
    let prob = args.out.with_extension("prob.npy");
    let png = args.out.with_extension("png");
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
    }
    write_array(&args.out, &GRID, &pred.classes)?;
    write_array(&prob, &GRID, &pred.occupancy)?;
    let oracle = p.ds.frame_dir(args.episode, args.frame).join(OCC_ORACLE);
    let mut rows: Vec<&[u8]> = vec![&pred.classes];
    let truth;
    if oracle.is_file() {
        truth = read_array_shaped::<u8>(&oracle, &SHAPE)?.data;
        rows.insert(0, &truth);
    }
    write_rgb(&png, &picture(&rows))?;
    let mut counts = [0usize; CLASSES];
    for &c in &pred.classes {
        counts[c as usize] += 1;
    }
    eprintln!(
        "predicted episode {} frame {} in {seconds:.2} s: {} plasticine, {} gripper, {} plane voxels; wrote {}, {} and {}{}",
        args.episode,
        args.frame,
        counts[1],
        counts[2],
        counts[3],
        args.out.display(),
        prob.display(),
        png.display(),
        if oracle.is_file() {
            " (top row: the oracle)"
        } else {
            ""
        }
    );
    Ok(())
}
