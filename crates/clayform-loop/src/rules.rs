//! The loop's rules: how noisy its observations are, and when a grip is made or the run stops.
//!
//! The loss the rules compare is the planner's own (the paper's 300-point EMD/DCD/CD to the
//! goal) of the *observed* state, known only to the observation's noise.

/// Observations of the object before the first grip that measure the observation's noise.
pub const NOISE_VIEWS: usize = 5;

/// The noise of the observed loss: the sample standard deviation (n − 1: a few observations of
/// an unknown mean) of the losses of repeated observations of one object. Zero for fewer than
/// two.
pub fn observation_noise(losses: &[f64]) -> f64 {
    if losses.len() < 2 {
        return 0.0;
    }
    // Deviations from the first loss (the shifted-data form): equal losses give exactly zero,
    // where the mean's rounding would leave a noise of 1e-17 for a noiseless observer.
    let n = losses.len() as f64;
    let d: Vec<f64> = losses.iter().map(|l| l - losses[0]).collect();
    let (sum, squares) = (d.iter().sum::<f64>(), d.iter().map(|x| x * x).sum::<f64>());
    ((squares - sum * sum / n).max(0.0) / (n - 1.0)).sqrt()
}

/// How far the observed loss must rise before a rise is the grip's and not the noise's: twice
/// the noise of a difference of two observations (√2 × `noise`).
pub fn tolerance(noise: f64) -> f64 {
    2.0 * std::f64::consts::SQRT_2 * noise
}

/// Whether a grip moved the observed state away from the goal: its loss `observed` rose past
/// `tolerance` above the loss `before` it.
pub fn moved_away(before: f64, observed: f64, tolerance: f64) -> bool {
    observed > before + tolerance
}

/// Grips in a row that may leave the observed state further from the goal than it has been
/// before the run stops.
pub const PATIENCE: usize = 2;

/// Whether the run has stalled: each of the last [`PATIENCE`] grips left the observed loss
/// (`observed`: before the first grip, then after each) past `tolerance` above the best it had
/// been before that grip; the best before them if so. The model's predictions do not hold
/// there, and grips planned on them drift further, so the run stops (unless `--min-grips` still
/// asks for grips); one grip that undoes a little of the last is forgiven, as the shape often
/// rises again after it.
pub fn stalled(observed: &[f64], tolerance: f64) -> Option<f64> {
    let best_before = |i: usize| observed[..i].iter().copied().fold(f64::INFINITY, f64::min);
    let first = observed.len().checked_sub(PATIENCE).filter(|&i| i > 0)?;
    (first..observed.len())
        .all(|i| moved_away(best_before(i), observed[i], tolerance))
        .then(|| best_before(first))
}

/// Whether a plan of predicted loss `planned` is worth making over not gripping (`rest`):
/// a grip that the model expects to move the object away from the goal cannot be taken back,
/// but `rest` is of the observed state, so a plan within `noise` of it is made (the
/// initialization's judgement stands where the model cannot tell).
pub fn helps(planned: f64, rest: f64, noise: f64) -> bool {
    planned.is_finite() && planned < rest + noise
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_noise_is_the_sample_standard_deviation() {
        // 1, 2, 3, 4, 5: mean 3, squared deviations sum to 10, 10 / 4 = 2.5.
        let s = observation_noise(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert!((s - 2.5f64.sqrt()).abs() < 1e-12, "{s}");
        // Five equal losses whose mean rounds: no noise at all.
        assert_eq!(observation_noise(&[0.49448948876049914; 5]), 0.0);
        assert_eq!(observation_noise(&[0.7; 5]), 0.0);
        assert_eq!(observation_noise(&[0.7]), 0.0);
        assert_eq!(observation_noise(&[]), 0.0);
    }

    #[test]
    fn a_rise_within_the_tolerance_is_noise() {
        let noise = 0.01;
        let tol = tolerance(noise);
        assert!((tol - 0.02 * 2f64.sqrt()).abs() < 1e-15);
        assert!(!moved_away(1.0, 1.0 + 0.9 * tol, tol));
        assert!(moved_away(1.0, 1.0 + 1.1 * tol, tol));
        // Without noise (the oracle), any rise counts.
        assert!(moved_away(1.0, 1.0 + 1e-12, tolerance(0.0)));
        assert!(!moved_away(1.0, 1.0, tolerance(0.0)));
    }

    #[test]
    fn a_run_stalls_after_two_grips_past_its_best() {
        let tol = 0.01;
        // One grip worse, then better again: on.
        assert_eq!(stalled(&[1.0, 0.9, 0.95], tol), None);
        assert_eq!(stalled(&[1.0, 0.9, 0.95, 0.85], tol), None);
        // Two in a row above the best before them: stop, even where the second recovers some.
        assert_eq!(stalled(&[1.0, 0.9, 0.95, 0.93], tol), Some(0.9));
        assert_eq!(stalled(&[1.0, 0.9, 0.95, 0.99], tol), Some(0.9));
        // Within the tolerance of the best: noise.
        assert_eq!(stalled(&[1.0, 0.9, 0.905, 0.909], tol), None);
        // Too short a history to tell.
        assert_eq!(stalled(&[1.0, 1.5], tol), None);
        assert_eq!(stalled(&[], tol), None);
    }

    #[test]
    fn a_plan_helps_within_the_noise_of_not_gripping() {
        assert!(helps(0.9, 1.0, 0.0));
        assert!(!helps(1.0, 1.0, 0.0));
        assert!(helps(1.04, 1.0, 0.05));
        assert!(!helps(1.06, 1.0, 0.05));
        assert!(!helps(f64::NAN, 1.0, 0.05));
        assert!(!helps(f64::INFINITY, 1.0, 0.05));
    }
}
