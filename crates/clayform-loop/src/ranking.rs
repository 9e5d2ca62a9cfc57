//! What MPC needs of a dynamics model: that it ranks candidate grips as the simulator does.
//! For states no model saw (the slab after 0–2 random grips of fresh seeds) and candidate grips
//! drawn as the datasets draw them (the same draws for every model), the simulator's result of
//! each grip is the truth; a model ranks the grips by the planner's loss of its predicted state
//! to a goal, the simulator by the loss of its result, and the two rankings are compared by
//! Spearman's rank correlation. The ceiling that sampling sets is the ranking of a perfect
//! model: the observed state's points moved exactly as the simulator's particles moved.
//!
//! Where asked, each candidate also keeps the plasticine occupancy of the simulator's result
//! (the truth of the sampling-free scores the benchmark uses) and the perfect model's carried
//! occupancy: the observed voxels moved as the particles moved, put back on the grid.

use anyhow::Context;
use clayform_data::GenerateConfig;
use clayform_data::sample::sample_grip;
use clayform_dynamics::states::{ADVECT_NEIGHBOURS, advect};
use clayform_geom::{GridSpec, Point, farthest_points};
use clayform_plan::occupancy::occupied_cells;
use clayform_sim::{Grip, Scene, Simulator};
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::goal::particle_volume;
use crate::scores::{occupancy, occupied};

/// Draws tried for a grip that touches the object with both fingers (the datasets' number).
const TRIES: usize = 500;

/// One state and its candidate grips, with the simulator's result of each.
#[derive(Clone)]
pub struct Case {
    /// The simulator at the state (its particles at rest).
    pub before: Simulator,
    /// The random grips that made the state from the slab.
    pub made_by: Vec<Grip>,
    /// The candidate grips.
    pub grips: Vec<Grip>,
    /// FPS of the simulator's particles after each candidate grip (k points).
    pub after: Vec<Vec<Point>>,
    /// Where [`draw_cases`] was given the state's observed points: those points moved as the
    /// particles moved over each candidate grip (`states::advect`), a perfect model's
    /// prediction from that observation.
    pub moved: Option<Vec<Vec<Point>>>,
    /// Where [`draw_cases`] was given a cell size: the occupied cells (linear indices on
    /// `GridSpec::occupancy()`) of the simulator's particles after each candidate.
    pub after_occupancy: Option<Vec<Vec<u32>>>,
    /// With the cell size and an observed occupancy: the observed voxels moved as the particles
    /// moved over each candidate, put back on the grid (`occupancy::occupied_cells`).
    pub moved_occupancy: Option<Vec<Vec<u32>>>,
}

/// What a perfect model carries along from state `i`: its observed points, and its observed
/// plasticine occupancy where the method has one.
pub type Observed = (Vec<Point>, Option<Vec<u8>>);

/// The observation of state `i` (the simulator at rest there), for a perfect model to
/// carry along: see [`Case::moved`].
pub type Observe<'a> = &'a mut dyn FnMut(usize, &Simulator) -> anyhow::Result<Observed>;

/// `states` cases of `grips` candidates each on `scene`'s object, drawn from `generate` (the
/// dataset's grip distribution) with `seed`; state `i` is the slab after `i mod 3` random
/// grips. With `observe`, each case keeps a perfect model's predictions from the observed
/// points ([`Case::moved`]); with `cell` (the renderer's surface cell), the occupancies of the
/// sampling-free truth ([`Case::after_occupancy`], [`Case::moved_occupancy`]).
/// `progress(done, total)` hears each simulated grip.
#[allow(clippy::too_many_arguments)]
pub fn draw_cases(
    scene: &Scene,
    generate: &GenerateConfig,
    states: usize,
    grips: usize,
    seed: u64,
    k: usize,
    mut observe: Option<Observe<'_>>,
    cell: Option<f64>,
    progress: &mut dyn FnMut(usize, usize),
) -> anyhow::Result<Vec<Case>> {
    let total = states * (grips + 1);
    let mut done = 0;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut cases = Vec::with_capacity(states);
    let draw = |rng: &mut rand_chacha::ChaCha8Rng, sim: &Simulator, what: &str| {
        sample_grip(rng, &sim.particles(), scene, generate, TRIES).with_context(|| {
            format!(
                "{what}: no grip in {TRIES} draws touches the object with both fingers (check [generate])"
            )
        })
    };
    for s in 0..states {
        let mut before = Simulator::new(scene.clone());
        let mut made_by = Vec::new();
        for i in 0..s % 3 {
            let g = draw(&mut rng, &before, &format!("state {}", s + 1))?;
            let _ = before.execute_grip(&g, i, &mut |_| std::ops::ControlFlow::Continue(()))?;
            made_by.push(g);
        }
        done += 1;
        progress(done, total);
        let observed = match observe.as_mut() {
            Some(f) => Some(f(s, &before)?),
            None => None,
        };
        let mut candidates = Vec::with_capacity(grips);
        let mut after = Vec::with_capacity(grips);
        let mut after_occupancy = cell.map(|_| Vec::with_capacity(grips));
        // Every candidate's particles, where a perfect model is to carry the observation.
        let mut laters = Vec::new();
        for _ in 0..grips {
            let g = draw(&mut rng, &before, &format!("state {} candidate", s + 1))?;
            let mut sim = before.clone();
            let _ = sim.execute_grip(&g, made_by.len(), &mut |_| {
                std::ops::ControlFlow::Continue(())
            })?;
            let later = sim.particles();
            after.push(farthest_points(&later, k)?);
            if let (Some(c), Some(occ)) = (cell, after_occupancy.as_mut()) {
                occ.push(
                    occupied(&occupancy(&later, particle_volume(scene), c))
                        .map(|i| i as u32)
                        .collect(),
                );
            }
            if observed.is_some() {
                laters.push(later);
            }
            candidates.push(g);
            done += 1;
            progress(done, total);
        }
        // One advection for all candidates: the observed points' neighbours among the
        // particles before are the same for each.
        let laters: Vec<&[Point]> = laters.iter().map(Vec::as_slice).collect();
        let particles = before.particles();
        let moved = match &observed {
            Some((points, _)) => Some(advect(points, &particles, &laters, ADVECT_NEIGHBOURS)?),
            None => None,
        };
        let moved_occupancy = match (&observed, cell) {
            (Some((_, Some(occ))), Some(_)) => {
                let spec = GridSpec::occupancy();
                let voxels = crate::run::voxel_centres(occ);
                Some(
                    advect(&voxels, &particles, &laters, ADVECT_NEIGHBOURS)?
                        .iter()
                        .map(|m| {
                            occupied_cells(m, 1, &spec)
                                .into_iter()
                                .map(|c| c as u32)
                                .collect()
                        })
                        .collect(),
                )
            }
            _ => None,
        };
        cases.push(Case {
            before,
            made_by,
            grips: candidates,
            after,
            moved,
            after_occupancy,
            moved_occupancy,
        });
    }
    Ok(cases)
}

/// The simulated part of a set of [`Case`]s: the grips drawn and the simulator's result of
/// every candidate. `eval ranking` keeps it beside its report (`cases.json`), so that ranking
/// other models on the same draws simulates only the grips that made each state (none to two
/// of them), not the candidates (the simulator is deterministic: the same grips give the
/// same states).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Draws {
    /// What the cases were drawn from (the caller's: scene, seed, counts); a file with
    /// another key is not reused.
    pub key: String,
    /// Per state, the grips that made it from the slab.
    pub made_by: Vec<Vec<Grip>>,
    /// Per state, the candidate grips.
    pub grips: Vec<Vec<Grip>>,
    /// Per state and candidate, FPS of the simulator's particles after it (x, y, z in m).
    pub after: Vec<Vec<Vec<[f64; 3]>>>,
    /// Per state and candidate, [`Case::moved`] where the cases have it.
    #[serde(default)]
    pub moved: Option<Vec<Vec<Vec<[f64; 3]>>>>,
    /// Per state, [`Case::after_occupancy`] where the cases have it.
    #[serde(default)]
    pub after_occupancy: Option<Vec<Vec<Vec<u32>>>>,
    /// Per state, [`Case::moved_occupancy`] where the cases have it.
    #[serde(default)]
    pub moved_occupancy: Option<Vec<Vec<Vec<u32>>>>,
}

/// Points as plain triples, for JSON.
fn triples(sets: &[Vec<Point>]) -> Vec<Vec<[f64; 3]>> {
    sets.iter()
        .map(|a| a.iter().map(|p| [p.x, p.y, p.z]).collect())
        .collect()
}

/// Triples as points again.
fn points(sets: &[Vec<[f64; 3]>]) -> Vec<Vec<Point>> {
    sets.iter()
        .map(|a| a.iter().map(|&[x, y, z]| Point::new(x, y, z)).collect())
        .collect()
}

impl Draws {
    /// The draws of `cases`, under `key`.
    pub fn of(key: String, cases: &[Case]) -> Draws {
        Draws {
            key,
            made_by: cases.iter().map(|c| c.made_by.clone()).collect(),
            grips: cases.iter().map(|c| c.grips.clone()).collect(),
            after: cases.iter().map(|c| triples(&c.after)).collect(),
            moved: cases
                .iter()
                .map(|c| c.moved.as_deref().map(triples))
                .collect(),
            after_occupancy: cases.iter().map(|c| c.after_occupancy.clone()).collect(),
            moved_occupancy: cases.iter().map(|c| c.moved_occupancy.clone()).collect(),
        }
    }

    /// The cases again on `scene`: each state re-made from the slab by its grips.
    /// `progress(done, total)` hears each simulated grip.
    pub fn cases(
        &self,
        scene: &Scene,
        progress: &mut dyn FnMut(usize, usize),
    ) -> anyhow::Result<Vec<Case>> {
        let states = self.made_by.len();
        if self.grips.len() != states
            || self.after.len() != states
            || self
                .grips
                .iter()
                .zip(&self.after)
                .any(|(g, a)| g.len() != a.len())
            || self.moved.as_ref().is_some_and(|m| {
                m.len() != states || m.iter().zip(&self.grips).any(|(m, g)| m.len() != g.len())
            })
            || [&self.after_occupancy, &self.moved_occupancy]
                .iter()
                .any(|o| {
                    o.as_ref().is_some_and(|m| {
                        m.len() != states
                            || m.iter().zip(&self.grips).any(|(m, g)| m.len() != g.len())
                    })
                })
        {
            anyhow::bail!("the draws' states, candidates and results do not agree in number");
        }
        let total = self.made_by.iter().map(Vec::len).sum();
        let mut done = 0;
        let mut cases = Vec::with_capacity(states);
        for (s, ((made_by, grips), after)) in self
            .made_by
            .iter()
            .zip(&self.grips)
            .zip(&self.after)
            .enumerate()
        {
            let mut before = Simulator::new(scene.clone());
            for (i, g) in made_by.iter().enumerate() {
                let _ = before.execute_grip(g, i, &mut |_| std::ops::ControlFlow::Continue(()))?;
                done += 1;
                progress(done, total);
            }
            cases.push(Case {
                before,
                made_by: made_by.clone(),
                grips: grips.clone(),
                after: points(after),
                moved: self.moved.as_ref().map(|m| points(&m[s])),
                after_occupancy: self.after_occupancy.as_ref().map(|m| m[s].clone()),
                moved_occupancy: self.moved_occupancy.as_ref().map(|m| m[s].clone()),
            });
        }
        Ok(cases)
    }
}

/// Ranks of `v` from 1, ties sharing their mean rank.
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        let mean = (i + j) as f64 / 2.0 + 1.0;
        for &k in &idx[i..=j] {
            r[k] = mean;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation of `a` and `b` (Pearson's of their ranks, ties averaged);
/// `None` where either is constant or they differ in length.
pub fn spearman(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() != b.len() || a.len() < 2 {
        return None;
    }
    let (ra, rb) = (ranks(a), ranks(b));
    let n = a.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let (mut cov, mut va, mut vb) = (0.0, 0.0, 0.0);
    for (x, y) in ra.iter().zip(&rb) {
        cov += (x - ma) * (y - mb);
        va += (x - ma).powi(2);
        vb += (y - mb).powi(2);
    }
    (va > 0.0 && vb > 0.0).then(|| cov / (va * vb).sqrt())
}

/// The true rank (1 = best) of the grip `predicted` ranks best.
pub fn true_rank_of_predicted_best(predicted: &[f64], truth: &[f64]) -> Option<usize> {
    let best = (0..predicted.len()).min_by(|&a, &b| predicted[a].total_cmp(&predicted[b]))?;
    Some(1 + truth.iter().filter(|&&t| t < truth[best]).count())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_of_hand_worked_cases() {
        // The same order: 1; reversed: −1.
        assert_eq!(spearman(&[1.0, 2.0, 3.0], &[10.0, 20.0, 30.0]), Some(1.0));
        assert_eq!(spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]), Some(-1.0));
        // Ranks (1, 2, 3, 4) against (2, 1, 4, 3): 1 − 6·Σd²/(n(n²−1)) = 1 − 6·4/60 = 0.6.
        let r = spearman(&[0.1, 0.2, 0.3, 0.4], &[5.0, 1.0, 9.0, 7.0]).unwrap();
        assert!((r - 0.6).abs() < 1e-12, "{r}");
        // Ties share their mean rank: (1.5, 1.5, 3) against (1, 2, 3).
        assert_eq!(ranks(&[2.0, 2.0, 5.0]), vec![1.5, 1.5, 3.0]);
        let r = spearman(&[2.0, 2.0, 5.0], &[1.0, 2.0, 3.0]).unwrap();
        assert!((r - 0.75f64.sqrt()).abs() < 1e-12, "{r}");
        assert_eq!(spearman(&[1.0, 1.0], &[1.0, 2.0]), None);
    }

    #[test]
    fn the_predicted_best_grips_true_rank() {
        assert_eq!(
            true_rank_of_predicted_best(&[3.0, 1.0, 2.0], &[0.1, 0.3, 0.2]),
            Some(3)
        );
        assert_eq!(
            true_rank_of_predicted_best(&[3.0, 1.0, 2.0], &[0.5, 0.3, 0.4]),
            Some(1)
        );
    }
}
