//! What every trainer of the project shares: the training record a model file keeps, the
//! learning-rate schedule, the held-out split, checkpoint and loss-curve paths, Adam's state in
//! checkpoints, the loss curve's picture, and the [`Progress`] a trainer reports to.

use std::path::{Path, PathBuf};

use burn::optim::{AdamConfig, ModuleOptimizer};
use burn::tensor::Bytes;
use serde::{Deserialize, Serialize};

use crate::error::{NnError, Result};

/// How a model was trained: what every trainer records, and `M`, what its model's trainer
/// adds (flattened into the same JSON object of the model file's header).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainingRecord<M> {
    /// The command line that trained it.
    pub command: String,
    /// The dataset directory.
    pub dataset: String,
    /// sha256 of the dataset's `dataset.json` (its generation arguments: which dataset).
    #[serde(alias = "dataset_manifest_sha256")]
    pub dataset_sha256: String,
    /// Episodes trained on (the rest are held out).
    pub train_episodes: Vec<usize>,
    /// Epochs asked for.
    pub epochs: usize,
    /// Epochs done.
    pub epochs_done: usize,
    /// Adam's (peak) learning rate.
    pub learning_rate: f64,
    /// Shuffling and initialisation seed.
    pub seed: u64,
    /// Mean training loss of every epoch.
    pub loss_history: Vec<f64>,
    /// Training wall time so far (s).
    pub seconds: f64,
    /// The model file whose weights training started from (`--init`), if any.
    #[serde(default)]
    pub init: Option<String>,
    /// Datasets trained on besides `dataset` (several `--data`, or those of the model it was
    /// initialised from), so that an evaluation leaves out every episode the model has seen.
    #[serde(default)]
    pub more_data: Vec<DatasetUse>,
    /// What the model's trainer records besides.
    #[serde(flatten)]
    pub model: M,
}

/// Episodes of one dataset a model trained on.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DatasetUse {
    /// The dataset directory.
    pub dataset: String,
    /// sha256 of its `dataset.json`.
    pub dataset_sha256: String,
    /// Episodes trained on.
    pub train_episodes: Vec<usize>,
}

impl<M> TrainingRecord<M> {
    /// Every dataset trained on, `dataset` first.
    pub fn datasets(&self) -> Vec<DatasetUse> {
        let mut all = vec![DatasetUse {
            dataset: self.dataset.clone(),
            dataset_sha256: self.dataset_sha256.clone(),
            train_episodes: self.train_episodes.clone(),
        }];
        all.extend(self.more_data.iter().cloned());
        all
    }

    /// The episodes trained on of the dataset whose `dataset.json` hashes to `sha256`.
    pub fn trained_on(&self, sha256: &str) -> Vec<usize> {
        let mut e: Vec<usize> = self
            .datasets()
            .iter()
            .filter(|d| d.dataset_sha256 == sha256)
            .flat_map(|d| d.train_episodes.iter().copied())
            .collect();
        e.sort_unstable();
        e.dedup();
        e
    }
}

/// A learning-rate schedule over a run, `t` = the share of the run done (0 … 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Schedule {
    /// The peak rate throughout.
    Constant,
    /// Half a cosine from the peak down to `floor` × the peak at the end.
    Cosine {
        /// The last rate, as a share of the peak.
        floor: f64,
    },
}

impl Schedule {
    /// The rate at `t` (clamped to 0 … 1) of a run that peaks at `peak`.
    pub fn rate(self, peak: f64, t: f64) -> f64 {
        match self {
            Schedule::Constant => peak,
            Schedule::Cosine { floor } => {
                let t = t.clamp(0.0, 1.0);
                peak * (floor + (1.0 - floor) * 0.5 * (1.0 + (std::f64::consts::PI * t).cos()))
            }
        }
    }
}

/// What a trainer tells whoever runs it (a progress bar, a log).
pub trait Progress {
    /// Epoch `epoch` (0-based) of `epochs` begins, over `samples` samples; `note` says what is
    /// special about it (e.g. a warm-up), or is empty.
    fn epoch_start(&mut self, epoch: usize, epochs: usize, samples: usize, note: &str);
    /// A sample is done; `mean` is the epoch's mean loss so far.
    fn sample(&mut self, mean: f64);
    /// The epoch ended with mean loss `mean`, `seconds` of training so far; its checkpoint is
    /// written.
    fn epoch_end(&mut self, epoch: usize, epochs: usize, mean: f64, seconds: f64);
}

/// A [`Progress`] that reports nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct Quiet;

impl Progress for Quiet {
    fn epoch_start(&mut self, _: usize, _: usize, _: usize, _: &str) {}
    fn sample(&mut self, _: f64) {}
    fn epoch_end(&mut self, _: usize, _: usize, _: f64, _: f64) {}
}

/// Runs the epochs `record.epochs_done .. record.epochs` of a trainer. `epoch(state, e,
/// progress)` trains epoch `e` (starting `progress`'s epoch) and returns the state (the model
/// and its optimizer) and the epoch's mean loss; after each epoch the record takes the loss,
/// the epochs done and the time, `save(path, state, record, true)` writes the checkpoint
/// `out.ckpt` and the loss curve `out.loss.png` is drawn; at the end `save(out, state, record,
/// false)` writes the model file.
pub fn run_epochs<S, M, E>(
    mut state: S,
    record: &mut TrainingRecord<M>,
    out: &Path,
    progress: &mut dyn Progress,
    mut epoch: impl FnMut(S, usize, &mut dyn Progress) -> std::result::Result<(S, f64), E>,
    mut save: impl FnMut(&Path, &S, &TrainingRecord<M>, bool) -> std::result::Result<(), E>,
) -> std::result::Result<S, E>
where
    E: From<NnError>,
{
    let ckpt = checkpoint_path(out);
    let png = loss_png_path(out);
    let t0 = std::time::Instant::now();
    let base = record.seconds;
    for e in record.epochs_done..record.epochs {
        let (next, mean) = epoch(state, e, progress)?;
        state = next;
        record.loss_history.push(mean);
        record.epochs_done = e + 1;
        record.seconds = base + t0.elapsed().as_secs_f64();
        save(&ckpt, &state, record, true)?;
        write_loss_png(&png, &record.loss_history)?;
        progress.epoch_end(e, record.epochs, mean, record.seconds);
    }
    save(out, &state, record, false)?;
    write_loss_png(&png, &record.loss_history)?;
    Ok(state)
}

/// Training episodes and held-out ones: the last `holdout` share.
pub fn split(episodes: &[usize], holdout: f64) -> Result<(Vec<usize>, Vec<usize>)> {
    if !(0.0..1.0).contains(&holdout) {
        return Err(NnError::Input(format!(
            "--holdout {holdout}: must be in [0, 1)"
        )));
    }
    let held = ((episodes.len() as f64) * holdout).ceil() as usize;
    let train = episodes.len().saturating_sub(held);
    if train == 0 {
        return Err(NnError::Input(format!(
            "{} episodes leave none to train on with --holdout {holdout}",
            episodes.len()
        )));
    }
    Ok((episodes[..train].to_vec(), episodes[train..].to_vec()))
}

/// The checkpoint of the model file `out`: `out` + `.ckpt`.
pub fn checkpoint_path(out: &Path) -> PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(".ckpt");
    PathBuf::from(s)
}

/// The loss curve of the model file `out`: its stem + `.loss.png`.
pub fn loss_png_path(out: &Path) -> PathBuf {
    out.with_extension("loss.png")
}

/// The command line, under the program's own name (not the path it was started from).
pub fn command_line() -> String {
    std::iter::once("clayform".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Adam's state for a checkpoint.
pub fn optimizer_state(optim: &ModuleOptimizer) -> Result<Bytes> {
    optim
        .into_bytes()
        .map_err(|e| NnError::Io(format!("optimizer state: {e:?}")))
}

/// Adam, with the state a checkpoint `ckpt` kept, if any.
pub fn resumed_optimizer(ckpt: &Path, state: Option<Bytes>) -> Result<ModuleOptimizer> {
    let optim = AdamConfig::new().init();
    Ok(match state {
        Some(b) => optim
            .from_bytes(b)
            .map_err(|e| NnError::Io(format!("{}: optimizer state: {e:?}", ckpt.display())))?,
        None => optim,
    })
}

/// A line plot of the loss per epoch.
pub fn write_loss_png(path: &Path, losses: &[f64]) -> Result<()> {
    let (w, h, m) = (480u32, 300u32, 30u32);
    let mut img = clayform_geom::io::png::RgbImage {
        width: w,
        height: h,
        data: vec![255; (w * h * 3) as usize],
    };
    let mut put = |x: i64, y: i64, c: [u8; 3]| {
        if x >= 0 && y >= 0 && (x as u32) < w && (y as u32) < h {
            let o = ((y as u32 * w + x as u32) * 3) as usize;
            img.data[o..o + 3].copy_from_slice(&c);
        }
    };
    for t in m..w - m {
        put(t as i64, (h - m) as i64, [0, 0, 0]);
    }
    for t in m..h - m {
        put(m as i64, t as i64, [0, 0, 0]);
    }
    let finite: Vec<f64> = losses.iter().copied().filter(|v| v.is_finite()).collect();
    if !finite.is_empty() {
        let hi = finite.iter().cloned().fold(f64::MIN, f64::max);
        let lo = finite
            .iter()
            .cloned()
            .fold(f64::MAX, f64::min)
            .min(hi * 0.5);
        let n = losses.len().max(2) - 1;
        let at = |i: usize, v: f64| {
            let x = m as f64 + (w - 2 * m) as f64 * i as f64 / n as f64;
            let y = (h - m) as f64 - (h - 2 * m) as f64 * (v - lo) / (hi - lo).max(1e-12);
            (x, y)
        };
        for i in 0..losses.len() {
            let (x0, y0) = at(i, losses[i]);
            let (x1, y1) = if i + 1 < losses.len() {
                at(i + 1, losses[i + 1])
            } else {
                (x0, y0)
            };
            let steps = ((x1 - x0).abs().max((y1 - y0).abs()) as usize).max(1);
            for s in 0..=steps {
                let t = s as f64 / steps as f64;
                let (x, y) = (x0 + (x1 - x0) * t, y0 + (y1 - y0) * t);
                for d in -1..=1 {
                    put(x as i64, y as i64 + d, [30, 80, 200]);
                }
            }
            for dx in -2..=2 {
                for dy in -2..=2 {
                    put(x0 as i64 + dx, y0 as i64 + dy, [200, 40, 40]);
                }
            }
        }
    }
    Ok(clayform_geom::io::png::write_rgb(path, &img)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cosine_falls_from_the_peak_to_its_floor() {
        let s = Schedule::Cosine { floor: 0.1 };
        assert_eq!(s.rate(2.0, 0.0), 2.0);
        assert!((s.rate(2.0, 0.5) - 1.1).abs() < 1e-12);
        assert!((s.rate(2.0, 1.0) - 0.2).abs() < 1e-12);
        assert!((s.rate(2.0, 7.0) - 0.2).abs() < 1e-12);
        assert_eq!(Schedule::Constant.rate(2.0, 0.7), 2.0);
    }

    #[test]
    fn the_split_holds_out_the_last_share() {
        let e: Vec<usize> = (0..8).collect();
        assert_eq!(split(&e, 0.25).unwrap(), ((0..6).collect(), vec![6, 7]));
        assert_eq!(split(&e, 0.0).unwrap().1, Vec::<usize>::new());
        assert!(split(&e, 1.0).is_err());
        assert!(split(&[3], 0.5).is_err());
    }

    #[test]
    fn a_record_round_trips_with_its_model_fields_flattened() {
        #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
        struct Extra {
            width: usize,
        }
        let r = TrainingRecord {
            dataset: "data/dyn".into(),
            dataset_sha256: "ab".into(),
            train_episodes: vec![0, 1],
            more_data: vec![DatasetUse {
                dataset: "data/x".into(),
                dataset_sha256: "cd".into(),
                train_episodes: vec![1, 2],
            }],
            model: Extra { width: 64 },
            ..TrainingRecord::default()
        };
        let j = serde_json::to_value(&r).unwrap();
        assert_eq!(j["width"], 64);
        let back: TrainingRecord<Extra> = serde_json::from_value(j).unwrap();
        assert_eq!(back, r);
        assert_eq!(r.trained_on("ab"), vec![0, 1]);
        assert_eq!(r.trained_on("cd"), vec![1, 2]);
    }
}
