//! The L-BFGS planner (`--init shape` and `--init random`, and `--init imprint` where no
//! imprint grip helps): L-BFGS through the model's chained rollouts from the starts, then the
//! polish of the best plan on its score.

use std::time::{Duration, Instant};

use clayform_plan::mpc::{Plan, PlanOptions, Problem, Timing, plan, polish};
use clayform_plan::occupancy::GoalVoxels;

use crate::observe::Observation;
use crate::run::occupancy_term;
use crate::search::{drawn_start, sequences, starts};
use crate::{Init, ShapeLoop};

/// The most of a grip's planning budget the drawn start's draws may take (32 draws at 300
/// nodes take about 0.8 s on two cores: all of them fit a 6 s budget).
const DRAWS_SHARE: f64 = 0.2;

impl ShapeLoop<'_> {
    /// A plan of `horizon` grips for `problem` (the observation `obs`, its loss `observed`,
    /// the goal's occupancy `goal_voxels`), begun at `t0`: the starts ([`starts`], and with
    /// [`Init::Shape`] or [`Init::Imprint`] the drawn start) each refined by L-BFGS in an equal
    /// share of the budget, the best by its score, then with the occupancy term polished
    /// through [`crate::LoopConfig::nodes`] nodes in the budget's last
    /// [`crate::LoopConfig::polish`].
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn lbfgs_plan(
        &self,
        problem: &Problem<'_>,
        observed: f64,
        obs: &Observation,
        goal_voxels: Option<&GoalVoxels>,
        horizon: usize,
        t0: Instant,
        rng: &mut rand_chacha::ChaCha8Rng,
    ) -> anyhow::Result<Plan> {
        let cfg = &self.config;
        let scene = self.scene;
        let random = cfg.init == Init::Random;
        let mut s = starts(
            &scene.fingers,
            &obs.state,
            &self.goal.points,
            &problem.bounds,
            cfg.starts,
            random,
            rng,
        )?;
        let mut drawn = Timing::default();
        if !random
            && let Some(p) = drawn_start(
                problem,
                scene,
                &cfg.generate,
                cfg.draws,
                t0 + Duration::from_secs_f64(DRAWS_SHARE * cfg.plan_budget),
                rng,
                &mut drawn,
            )?
        {
            s.push(p);
        }
        let s = sequences(problem, s, horizon, &scene.fingers, random, rng)?;
        // The polish searches the score, which only the occupancy term has.
        let share = if problem.occupancy.is_some() {
            cfg.polish
        } else {
            0.0
        };
        let mut refined = plan(
            problem,
            observed,
            &s,
            PlanOptions {
                iterations: cfg.iterations,
                // The budget covers the whole plan: the voxel features and the starts already
                // took some of it.
                budget: ((1.0 - share) * cfg.plan_budget - t0.elapsed().as_secs_f64()).max(0.0),
            },
        )?;
        refined.timing.add(&drawn);
        if share == 0.0 {
            return Ok(refined);
        }
        let nodes = self.polish_nodes(obs, goal_voxels)?;
        let carried = self.carried(obs, &nodes, goal_voxels)?;
        let fine = Problem {
            state: &nodes,
            features: self.features(obs, &nodes)?,
            occupancy: occupancy_term(carried.as_ref(), goal_voxels),
            ..*problem
        };
        let end = t0 + Duration::from_secs_f64(cfg.plan_budget);
        Ok(polish(&fine, &refined, end)?)
    }
}
