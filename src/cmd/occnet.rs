//! `clayform train occnet`, `clayform eval occnet`, `clayform predict`: the occupancy network
//! on a dataset's upper cameras, supervised by `occ_gt.npy`.

use std::time::Instant;

use anyhow::Context;
use clayform_data::Dataset;
use clayform_data::layout::*;
use clayform_data::sheet::occupancy_views;
use clayform_geom::io::npy::write_array;
use clayform_geom::io::png::{RgbImage, write_rgb};
use clayform_nn::training::{command_line, loss_png_path, split};
use clayform_occgt::iou::{FrameScores, score, summarise};
use clayform_perceive::OccNet;
use clayform_perceive::file::{self, OccNetTraining, TrainingRecord};
use clayform_perceive::model::{CLASSES, OccNetConfig, Sampling, Window};
use clayform_perceive::train::{Frame, adam, fit, resume, weigh_classes};
use rayon::prelude::*;

use super::predictor::{Predictor, check_views, views};
use crate::args::{
    DeviceChoice, EvalOccnetArgs, PredictArgs, Preset, SamplingChoice, TrainOccnetArgs,
    WindowChoice,
};
use crate::progress;

const GRID: [usize; 3] = clayform_geom::OCCUPANCY_DIMS;

/// Epochs of each preset (the cpu preset: ≈ 10 min an epoch of 600 frames on two cores).
fn preset_epochs(preset: Preset) -> usize {
    match preset {
        Preset::Gpu => 24,
        Preset::Cpu => 7,
    }
}

/// `clayform train occnet`.
pub fn train(args: TrainOccnetArgs, device: DeviceChoice) -> anyhow::Result<()> {
    let ds = Dataset::open(&args.data)?;
    let (train_eps, held) = split(&ds.episodes, args.holdout)?;
    let device = super::device(device)?.autodiff();
    let epochs = args.epochs.unwrap_or_else(|| preset_epochs(args.preset));
    let labelled = ds.labelled(&train_eps)?;
    let (net, optim, mut record) = if args.resume {
        resume(&args.out, &ds.sha256, &train_eps, &device).with_context(|| {
            format!(
                "--resume on {} --holdout {}",
                ds.dir.display(),
                args.holdout
            )
        })?
    } else {
        device.seed(args.seed);
        let mut net = match &args.init {
            Some(p) => file::load(p, &device)?.net,
            None => OccNet::new(OccNetConfig::preset(args.preset.name())?, &device)?,
        };
        match args.sampling {
            Some(SamplingChoice::Nearest) => net = net.with_sampling(Sampling::Nearest),
            Some(SamplingChoice::Bilinear) => net = net.with_sampling(Sampling::Bilinear),
            None => {}
        }
        match args.window {
            Some(WindowChoice::Workspace) => net = net.with_window(Window::TABLETOP),
            Some(WindowChoice::Full) => net = net.with_window(Window::Full),
            None => {}
        }
        let record = TrainingRecord {
            command: command_line(),
            dataset: ds.dir.display().to_string(),
            dataset_sha256: ds.sha256.clone(),
            train_episodes: train_eps.clone(),
            epochs,
            epochs_done: 0,
            learning_rate: args.learning_rate,
            seed: args.seed,
            loss_history: Vec::new(),
            seconds: 0.0,
            init: args.init.as_ref().map(|p| p.display().to_string()),
            more_data: Vec::new(),
            model: OccNetTraining {
                frames: labelled.len(),
                labels: OCC_GT.to_string(),
                cameras: ds.upper.clone(),
                class_weights: [1.0; CLASSES],
                jitter: args.jitter,
            },
        };
        (net, adam(), record)
    };
    record.epochs = epochs;
    let cfg = net.config.clone();
    check_views(&ds, cfg.views, "the network")?;
    // Every training frame in memory: the views at the network's size and the labels.
    let pb = progress::bar(labelled.len() as u64, "loading frames");
    let frames = labelled
        .par_iter()
        .map(|&(e, f)| {
            let frame = Frame {
                views: views(&ds, e, f, &cfg)?,
                labels: ds.grid(e, f, OCC_GT)?,
                at: (e, f),
            };
            pb.inc(1);
            Ok(frame)
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    pb.finish_and_clear();
    weigh_classes(&mut record, &frames);
    let rig = net.rig(&ds.upper_cameras(), &device)?;
    eprintln!(
        "train occnet: {} preset on {} ({} frames of {} training episodes, {} held out), views {:?} at {}x{}, {epochs} epochs, class weights {:?}",
        cfg.preset,
        ds.dir.display(),
        frames.len(),
        train_eps.len(),
        held.len(),
        ds.upper,
        cfg.image[0],
        cfg.image[1],
        record.model.class_weights
    );
    let png = loss_png_path(&args.out);
    fit(
        net,
        optim,
        &mut record,
        &frames,
        &rig,
        &args.out,
        &device,
        &mut progress::Epochs::new(4),
    )?;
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
            "loss": record.loss_history, "frames": frames.len(), "train_episodes": train_eps,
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
        truth = p.ds.grid(args.episode, args.frame, OCC_ORACLE)?;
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
