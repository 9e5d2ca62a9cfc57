//! `clayform eval ranking`: whether each model ranks candidate grips toward the suite's
//! reachable goals as the simulator does (`clayform_loop::ranking`).

use std::time::Instant;

use anyhow::Context;
use burn::module::Module;
use clayform_data::manifest::sha256_hex;
use clayform_data::{DatasetSpec, GenerateConfig};
use clayform_dynamics::{Variant, file};
use clayform_geom::GridSpec;
use clayform_geom::metrics::LossWeights;
use clayform_geom::{Point, StateMethod};
use clayform_loop::bench::Suite;
use clayform_loop::observe::observer;
use clayform_loop::ranking::{Draws, Observed, draw_cases, spearman, true_rank_of_predicted_best};
use clayform_loop::{K, LoopConfig, LoopGoal, PlanLoss, Planner, ShapeLoop, voxel_centres};
use clayform_occgt::OccGtConfig;
use clayform_plan::mpc::goal_loss;
use clayform_plan::occupancy::{Carried, GoalVoxels, SUBDIVISION, cells_loss};
use clayform_robot::Cameras;
use clayform_robot::sim::SimWorld;
use clayform_sim::Simulator;
use serde_json::json;

use crate::args::{DeviceChoice, EvalRankingArgs};
use crate::{progress, scenes};

/// Runs `clayform eval ranking`.
pub fn run(args: EvalRankingArgs, device: DeviceChoice) -> anyhow::Result<()> {
    if args.states == 0 || args.grips < 2 {
        anyhow::bail!(
            "--states {} --grips {}: a ranking needs a state and two grips at least",
            args.states,
            args.grips
        );
    }
    let suite = Suite::load(&args.suite)?;
    let (text, scene_path) = scenes::load_text(&suite.scene)
        .with_context(|| format!("{}: scene", args.suite.display()))?;
    let spec = DatasetSpec::new(text.clone(), &scene_path, args.seed, 1, None, true)?;
    let scene = spec.scene.clone();
    let occgt = OccGtConfig::from_toml(&text, &scene_path)?;
    let generate = GenerateConfig::from_toml(&text, &scene_path)?;
    let cell = spec.render.render.surface_cell;
    let base = super::device(device)?;
    let device = base.clone().autodiff();
    // Every model is loaded before anything is simulated: a missing one fails at once.
    let mut models = Vec::new();
    for v in &args.variants {
        let p = args.models.join(format!("dyn-{}.mpk", v.name()));
        let mut m = file::load(&p, Some(*v), &device)?.model;
        m.net = m.net.no_grad();
        models.push((*v, m));
    }
    std::fs::create_dir_all(&args.out).with_context(|| args.out.display().to_string())?;
    let json_path = args.out.join("ranking.json");
    if json_path.exists() {
        std::fs::remove_file(&json_path).with_context(|| json_path.display().to_string())?;
    }
    let mut goals = Vec::new();
    for g in suite.goals.iter().filter(|g| g.reachable()) {
        let spec = super::bench::goal_spec(&args.out, g, &scene, &text, &scene_path, cell)
            .with_context(|| format!("goal `{}`", g.name))?;
        goals.push((g.name.clone(), LoopGoal::resolve(&spec, &scene, cell)?));
    }
    if goals.is_empty() {
        anyhow::bail!("{}: no reachable goal to rank toward", args.suite.display());
    }
    let t0 = Instant::now();
    // The candidates' results are kept beside the report: ranking other models on the same
    // draws re-makes only the states.
    let cache = args.out.join("cases.json");
    // The key names what the file holds: an older file without the ceiling's points is not
    // reused.
    let key = format!(
        "scene sha256 {}, seed {}, {} states, {} candidates, {K} points, material from occ-gt, occupancy",
        sha256_hex(text.as_bytes()),
        args.seed,
        args.states,
        args.grips
    );
    let kept = std::fs::read_to_string(&cache)
        .ok()
        .and_then(|t| serde_json::from_str::<Draws>(&t).ok())
        .filter(|d| d.key == key);
    let reused = kept.is_some();
    let cases = match kept {
        Some(draws) => {
            let total = draws.made_by.iter().map(Vec::len).sum::<usize>();
            let pb = progress::bar(total as u64, "re-make the states");
            let cases = draws.cases(&scene, &mut |done, _| pb.set_position(done as u64))?;
            pb.finish_and_clear();
            cases
        }
        None => {
            let total = args.states * (args.grips + 1);
            let pb = progress::bar(total as u64, "simulate");
            // The occ-gt observation every occ-gt model gets (the same render seed), carried
            // along by the particles for the ceiling.
            let occ = observer(StateMethod::OccGt, &occgt, None)?;
            let mut observe = |i: usize, sim: &Simulator| -> anyhow::Result<Observed> {
                let mut world = SimWorld::new(sim.clone(), spec.renderer()?, args.seed + i as u64);
                let capture = world.capture().context("observing the state")?;
                let o = occ.observe(&capture, Some(&world), false)?;
                Ok((o.state, o.occupancy))
            };
            let cases = draw_cases(
                &scene,
                &generate,
                args.states,
                args.grips,
                args.seed,
                K,
                Some(&mut observe),
                Some(cell),
                &mut |done, _| pb.set_position(done as u64),
            )?;
            pb.finish_and_clear();
            let draws = Draws::of(key, &cases);
            clayform_geom::io::write_atomically(&cache, |w| {
                serde_json::to_writer(w, &draws).map_err(std::io::Error::other)
            })?;
            cases
        }
    };
    let simulated = t0.elapsed().as_secs_f64();
    let plan_dcd = ShapeLoop::planning_dcd(&scene);
    let loss = |pts: &[Point], goal: &LoopGoal| {
        goal_loss(pts, &goal.points, plan_dcd, LossWeights::PAPER, &device)
    };
    let occupancy = args.loss == PlanLoss::Occupancy;
    // The goals' occupancies, for the occupancy term and the sampling-free truth.
    let goal_voxels = if occupancy {
        goals
            .iter()
            .map(|(name, g)| {
                let occ = g.occupancy.as_deref().with_context(|| {
                    format!("goal `{name}`: no occupancy to rank by (--loss paper needs none)")
                })?;
                Ok(GoalVoxels::new(GridSpec::occupancy(), occ)?)
            })
            .collect::<anyhow::Result<Vec<_>>>()?
    } else {
        Vec::new()
    };
    let cell_losses = |sets: &[Vec<u32>]| -> Vec<Vec<f64>> {
        let sets: Vec<Vec<usize>> = sets
            .iter()
            .map(|c| c.iter().map(|&i| i as usize).collect())
            .collect();
        goal_voxels
            .iter()
            .map(|g| sets.iter().map(|c| cells_loss(c, g)).collect())
            .collect()
    };
    let (truth, perfect) = if occupancy {
        // The benchmark's truth: 1 − the occupancy IoU of the simulator's result.
        let after: Option<Vec<&[Vec<u32>]>> =
            cases.iter().map(|c| c.after_occupancy.as_deref()).collect();
        let after = after.context("the cases hold no occupancy of the candidates' results")?;
        let truth: Vec<_> = after.into_iter().map(cell_losses).collect();
        let moved: Option<Vec<&[Vec<u32>]>> =
            cases.iter().map(|c| c.moved_occupancy.as_deref()).collect();
        (
            truth,
            moved.map(|m| m.into_iter().map(cell_losses).collect()),
        )
    } else {
        // The simulator's loss of every candidate to every goal: the truth, the same for all.
        let truth = losses(cases.iter().map(|c| c.after.as_slice()), &goals, &loss)?;
        // The ceiling: a perfect model's predictions from the occ-gt observation.
        let moved: Option<Vec<&[Vec<Point>]>> = cases.iter().map(|c| c.moved.as_deref()).collect();
        (truth, moved.map(|m| losses(m, &goals, &loss)).transpose()?)
    };
    let mut variants = serde_json::Map::new();
    let mut table = Vec::new();
    for (v, model) in &models {
        let planner = if matches!(v, Variant::Robocraft) {
            Planner::Robocraft
        } else {
            Planner::Ours
        };
        let config = LoopConfig {
            planner,
            ..LoopConfig::new(spec.generate.clone())
        };
        let shape = ShapeLoop::new(config, &scene, &goals[0].1, model, &device, &occgt);
        let obs_method = observer(v.state_method(), &occgt, None)?;
        let pb = progress::bar(cases.len() as u64, &format!("rank {v}"));
        let mut predicted = Vec::with_capacity(cases.len());
        for (i, c) in cases.iter().enumerate() {
            let mut world = SimWorld::new(c.before.clone(), spec.renderer()?, args.seed + i as u64);
            let obs = shape.observation(&mut world, obs_method.as_ref())?;
            let ends = shape.predict_grips(&obs, &c.grips)?;
            predicted.push(predicted_losses(
                &obs.state,
                obs.occupancy.as_deref().filter(|_| occupancy),
                &ends,
                &goals,
                &goal_voxels,
                &loss,
            )?);
            pb.inc(1);
        }
        pb.finish_and_clear();
        // A perfect model of the same observation is what a model of occ-gt states can know.
        let same = (v.state_method() == StateMethod::OccGt)
            .then_some(perfect.as_deref())
            .flatten();
        let (row, report) = agreement(&predicted, &truth, same, &goals);
        table.push(format!("| {v} | {} | {row} |", v.state_method().name()));
        variants.insert(v.name().to_string(), report);
    }
    let mut reference = serde_json::Map::new();
    if let Some(perfect) = &perfect {
        let (row, report) = agreement(perfect, &truth, None, &goals);
        table.push(format!(
            "| material (the particles' own motion: the ceiling) | occ-gt | {row} |"
        ));
        reference.insert("material-occ-gt".to_string(), report);
    }
    let summary = json!({
        "suite": args.suite, "states": args.states, "grips": args.grips, "seed": args.seed,
        "loss": args.loss.name(),
        "goals": goals.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>(),
        "states_made_by": cases.iter().map(|c| c.made_by.iter().map(|g| g.to_array()).collect::<Vec<_>>()).collect::<Vec<_>>(),
        "candidates": cases.iter().map(|c| c.grips.iter().map(|g| g.to_array()).collect::<Vec<_>>()).collect::<Vec<_>>(),
        "variants": variants,
        "reference": reference,
        "simulate_seconds": simulated,
        "cases_reused": reused,
        "seconds": t0.elapsed().as_secs_f64(),
    });
    let tmp = json_path.with_extension("partial");
    std::fs::write(&tmp, serde_json::to_string_pretty(&summary)?)
        .with_context(|| tmp.display().to_string())?;
    std::fs::rename(&tmp, &json_path).with_context(|| json_path.display().to_string())?;
    if args.json {
        let mut line = summary.clone();
        for k in ["variants", "reference"] {
            for v in line[k]
                .as_object_mut()
                .into_iter()
                .flat_map(|m| m.values_mut())
            {
                v.as_object_mut().map(|o| o.remove("cases"));
            }
        }
        println!("{}", serde_json::to_string(&line)?);
    } else {
        println!(
            "| variant | states | Spearman ρ, mean ± s.e. (over states) | std (over pairs) | pairs with ρ ≥ 0.8 | true rank of its best grip | ρ against a perfect model's ranking |"
        );
        println!("|---|---|---|---|---|---|---|");
        for row in &table {
            println!("{row}");
        }
    }
    eprintln!(
        "eval ranking: {} states × {} candidate grips ({} in {simulated:.0} s) toward {} reachable goals, {} models, {:.0} s; wrote {}",
        args.states,
        args.grips,
        if reused {
            format!("states re-made from {}", cache.display())
        } else {
            "simulated".to_string()
        },
        goals.len(),
        models.len(),
        t0.elapsed().as_secs_f64(),
        json_path.display()
    );
    Ok(())
}

/// A model's losses of one state's candidates toward every goal (per goal, per candidate),
/// from its predicted node positions `ends`: with the observed occupancy `observed` and the
/// goals' voxels, the occupancy term's score of the observed voxels carried by the nodes (what
/// the planner compares plans by); else the planner's paper loss of the nodes.
fn predicted_losses(
    state: &[Point],
    observed: Option<&[u8]>,
    ends: &[Vec<Point>],
    goals: &[(String, LoopGoal)],
    goal_voxels: &[GoalVoxels],
    loss: SetLoss<'_>,
) -> anyhow::Result<Vec<Vec<f64>>> {
    match observed {
        Some(occ) if !goal_voxels.is_empty() => {
            let carried = Carried::new(
                &voxel_centres(occ),
                GridSpec::occupancy().voxel,
                SUBDIVISION,
                state,
            )?;
            goal_voxels
                .iter()
                .map(|g| {
                    ends.iter()
                        .map(|e| Ok(carried.score(state, e, g)?))
                        .collect()
                })
                .collect()
        }
        _ => Ok(losses(std::iter::once(ends), goals, loss)?.remove(0)),
    }
}

/// The planner's loss of a set toward a goal.
type SetLoss<'a> = &'a dyn Fn(&[Point], &LoopGoal) -> Result<f64, clayform_plan::PlanError>;

/// The planner's loss of every predicted set (per state, the candidates' sets) toward every
/// goal: per state, goal and candidate.
fn losses<'p>(
    predicted: impl IntoIterator<Item = &'p [Vec<Point>]>,
    goals: &[(String, LoopGoal)],
    loss: SetLoss<'_>,
) -> anyhow::Result<Vec<Vec<Vec<f64>>>> {
    Ok(predicted
        .into_iter()
        .map(|preds| {
            goals
                .iter()
                .map(|(_, g)| preds.iter().map(|p| loss(p, g)).collect())
                .collect::<Result<Vec<Vec<f64>>, _>>()
        })
        .collect::<Result<_, _>>()?)
}

/// The mean of `values` (per state, one per pair), their standard deviation, and the mean's
/// standard error over the states (the goals' pairs of one state share its candidates).
fn mean_sem(values: &[Vec<f64>]) -> (f64, f64, f64) {
    let all: Vec<f64> = values.iter().flatten().copied().collect();
    let state_means: Vec<f64> = values
        .iter()
        .filter(|v| !v.is_empty())
        .map(|v| v.iter().sum::<f64>() / v.len() as f64)
        .collect();
    let (mean, std) = clayform_geom::math::mean_std(&all);
    let (_, state_std) = clayform_geom::math::mean_std(&state_means);
    let n = state_means.len().max(2) as f64;
    // The sample standard deviation of the states' means, over √n.
    (mean, std, state_std * (n / (n - 1.0)).sqrt() / n.sqrt())
}

/// How `predicted` (the losses per state, goal and candidate) ranks the candidates against
/// the simulator's `truth`, and against a `perfect` model's where given: the table row's
/// cells after the state method, and the report.
fn agreement(
    predicted: &[Vec<Vec<f64>>],
    truth: &[Vec<Vec<f64>>],
    perfect: Option<&[Vec<Vec<f64>>]>,
    goals: &[(String, LoopGoal)],
) -> (String, serde_json::Value) {
    let (mut rhos, mut vs_perfect, mut best, mut pairs) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (i, per_goal) in predicted.iter().enumerate() {
        let (mut here, mut here_perfect) = (Vec::new(), Vec::new());
        for (j, ((name, _), predicted)) in goals.iter().zip(per_goal).enumerate() {
            let rho = spearman(predicted, &truth[i][j]);
            let rank = true_rank_of_predicted_best(predicted, &truth[i][j]);
            let to_perfect = perfect.and_then(|p| spearman(predicted, &p[i][j]));
            here.extend(rho);
            here_perfect.extend(to_perfect);
            best.extend(rank.map(|r| r as f64));
            pairs.push(json!({"state": i, "goal": name, "spearman": rho,
                "spearman_vs_perfect": to_perfect,
                "predicted": predicted, "truth": truth[i][j], "best_true_rank": rank}));
        }
        rhos.push(here);
        vs_perfect.push(here_perfect);
    }
    let (mean, std, sem) = mean_sem(&rhos);
    let flat: Vec<f64> = rhos.iter().flatten().copied().collect();
    let best_mean = best.iter().sum::<f64>() / best.len().max(1) as f64;
    let at_least = flat.iter().filter(|&&r| r >= 0.8).count() as f64 / flat.len().max(1) as f64;
    let candidates = predicted
        .first()
        .and_then(|g| g.first())
        .map_or(0, Vec::len);
    let (to_perfect, perfect_json) = if perfect.is_some() {
        let (m, _, s) = mean_sem(&vs_perfect);
        (format!("{m:.3} ± {s:.3}"), json!({"mean": m, "sem": s}))
    } else {
        ("—".to_string(), serde_json::Value::Null)
    };
    let row = format!(
        "{mean:.3} ± {sem:.3} | {std:.3} | {:.0} % | {best_mean:.1} of {candidates} | {to_perfect}",
        at_least * 100.0
    );
    let report = json!({"spearman": {"mean": mean, "std": std, "sem": sem}, "pairs": flat.len(),
        "spearman_vs_perfect": perfect_json,
        "share_at_least_0_8": at_least, "best_true_rank": best_mean, "cases": pairs});
    (row, report)
}
