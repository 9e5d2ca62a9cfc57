//! Progress bars on stderr (hidden when stderr is not a terminal, so logs stay clean).

use indicatif::{ProgressBar, ProgressStyle};

/// A bar over `len` steps of `what`.
pub fn bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template(
            "{prefix:>8} [{bar:32}] {pos}/{len} {msg} ({elapsed} elapsed, eta {eta})",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    pb
}

/// A trainer's progress: a bar an epoch, and a line at each epoch's end (its mean loss to
/// `digits` decimals and the training time so far).
pub struct Epochs {
    digits: usize,
    pb: Option<ProgressBar>,
    note: String,
}

impl Epochs {
    /// Losses shown to `digits` decimals.
    pub fn new(digits: usize) -> Epochs {
        Epochs {
            digits,
            pb: None,
            note: String::new(),
        }
    }
}

impl clayform_nn::training::Progress for Epochs {
    fn epoch_start(&mut self, epoch: usize, epochs: usize, samples: usize, note: &str) {
        self.note = if note.is_empty() {
            String::new()
        } else {
            format!(", {note}")
        };
        self.pb = Some(bar(
            samples as u64,
            &format!("epoch {}/{epochs}{}", epoch + 1, self.note),
        ));
    }

    fn sample(&mut self, mean: f64) {
        if let Some(pb) = &self.pb {
            pb.set_message(format!("loss {mean:.*}", self.digits));
            pb.inc(1);
        }
    }

    fn epoch_end(&mut self, epoch: usize, epochs: usize, mean: f64, seconds: f64) {
        if let Some(pb) = self.pb.take() {
            pb.finish_and_clear();
        }
        eprintln!(
            "epoch {}/{epochs}{}: loss {mean:.*} ({seconds:.0} s so far)",
            epoch + 1,
            self.note,
            self.digits
        );
    }
}
