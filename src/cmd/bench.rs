//! `clayform bench ...`: stage benchmarks printing one JSON line each, and the shaping
//! benchmark (`bench shape`).

use std::ops::ControlFlow;
use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use clap::Parser;
use clayform_loop::bench::{Source, Suite, SuiteGoal};
use clayform_loop::goal::{GoalRecord, sidecars};
use clayform_loop::{K, LoopGoal, Planner};
use clayform_sim::Simulator;
use serde_json::json;

use crate::args::{BenchShapeArgs, BenchSimArgs, Cli, DeviceChoice};
use crate::{progress, scenes};

/// The scene's standard grip for `--frames` frames (resting after the grip if more).
pub fn sim(args: BenchSimArgs) -> anyhow::Result<()> {
    let (scene, _) = scenes::load(&args.scene)?;
    let grip = scene.standard_grip();
    let mut sim = Simulator::new(scene);
    let pb = progress::bar(args.frames as u64, "bench");
    let frames = args.frames;
    let mut on_frame = |s: &Simulator| {
        pb.inc(1);
        if s.frame() >= frames {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    };
    let t0 = Instant::now();
    if frames > 0 && sim.execute_grip(&grip, 0, &mut on_frame)?.is_continue() {
        let left = frames.saturating_sub(sim.frame());
        let _ = sim.rest(left, &mut on_frame);
    }
    let wall = t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    let c = sim.counters();
    let n = sim.num_particles();
    println!(
        "{}",
        json!({
            "particles": n,
            "substeps": c.substeps,
            "threads": rayon::current_num_threads(),
            "wall_s": wall,
            "particle_substeps_per_s": n as f64 * c.substeps as f64 / wall.max(1e-9),
            "stage_seconds": clayform_sim::solver::STAGES
                .iter()
                .zip(c.stage_seconds)
                .map(|(k, v)| (k.to_string(), json!(v)))
                .collect::<serde_json::Map<_, _>>(),
        })
    );
    Ok(())
}

/// `clayform bench shape`: the planner on every goal of the suite, each run in DIR/NAME/
/// (skipped where a finished run of the same planner is there), then DIR/summary.json and
/// DIR/summary.html.
pub fn shape(args: BenchShapeArgs, device: DeviceChoice) -> anyhow::Result<()> {
    let suite = Suite::load(&args.suite)?;
    let (text, scene_path) = scenes::load_text(&suite.scene)
        .with_context(|| format!("{}: scene", args.suite.display()))?;
    let scene = clayform_sim::Scene::from_toml(&text, &scene_path)?;
    let cell = clayform_render::RenderSetup::from_toml(&text, &scene_path)?
        .render
        .surface_cell;
    // Every goal is checked before anything runs: a suite naming an unknown goal writes nothing.
    for g in &suite.goals {
        if let Source::Spec(spec) = &g.source {
            LoopGoal::resolve(spec, &scene, cell)
                .with_context(|| format!("{}: goal `{}`", args.suite.display(), g.name))?;
        }
    }
    let summary_json = args.out.join("summary.json");
    let summary_html = args.out.join("summary.html");
    std::fs::create_dir_all(&args.out).with_context(|| args.out.display().to_string())?;
    for p in [&summary_json, &summary_html] {
        if p.exists() {
            std::fs::remove_file(p).with_context(|| p.display().to_string())?;
        }
    }
    let recorder = match &args.record {
        Some(p) => Some(crate::record::create(p, "clayform bench shape")?),
        None => None,
    };
    let t0 = Instant::now();
    let mut rows = Vec::new();
    for (i, g) in suite.goals.iter().enumerate() {
        if args.planner == Planner::Replay && !g.reachable() {
            eprintln!(
                "bench shape: {} is not a reachable goal: nothing to replay, left out",
                g.name
            );
            continue;
        }
        let run_dir = args.out.join(&g.name);
        let metrics_path = run_dir.join("metrics.json");
        let metrics: serde_json::Value = match read_metrics(&metrics_path)? {
            Some(m) if m["planner"] == args.planner.name() => {
                eprintln!(
                    "bench shape: {} already scored, skipped{}",
                    g.name,
                    if recorder.is_some() {
                        " (not in the recording)"
                    } else {
                        ""
                    }
                );
                m
            }
            Some(m) => anyhow::bail!(
                "{}: scored with planner {} (give another --out for {})",
                run_dir.display(),
                m["planner"],
                args.planner.name()
            ),
            None => {
                let spec = goal_spec(&args.out, g, &scene, &text, &scene_path, cell)?;
                eprintln!(
                    "bench shape: goal {}/{} `{}` with {} ({} grips)",
                    i + 1,
                    suite.goals.len(),
                    g.name,
                    args.planner.name(),
                    g.grips_allowed(DEFAULT_GRIPS)
                );
                let mut cli = vec![
                    "clayform".to_string(),
                    "shape".into(),
                    "--goal".into(),
                    spec,
                    "--scene".into(),
                    suite.scene.clone(),
                    "--planner".into(),
                    args.planner.name().into(),
                    "--grips".into(),
                    g.grips_allowed(DEFAULT_GRIPS).to_string(),
                    "--seed".into(),
                    args.seed.to_string(),
                    "--models".into(),
                    args.models.display().to_string(),
                    "--out".into(),
                    run_dir.display().to_string(),
                ];
                if let Some(b) = args.plan_budget {
                    cli.extend(["--plan-budget".into(), b.to_string()]);
                }
                if let Some(h) = args.horizon {
                    cli.extend(["--horizon".into(), h.to_string()]);
                }
                if let Some(l) = args.loss {
                    cli.extend(["--loss".into(), l.name().into()]);
                }
                if let Some(p) = args.polish {
                    cli.extend(["--polish".into(), p.to_string()]);
                }
                if let Some(n) = args.nodes {
                    cli.extend(["--nodes".into(), n.to_string()]);
                }
                if let Some(n) = args.starts {
                    cli.extend(["--starts".into(), n.to_string()]);
                }
                if let Some(n) = args.draws {
                    cli.extend(["--draws".into(), n.to_string()]);
                }
                if let Some(n) = args.imprints {
                    cli.extend(["--imprints".into(), n.to_string()]);
                }
                if let Some(i) = args.init {
                    cli.extend(["--init".into(), i.name().into()]);
                }
                if let Some(s) = args.state {
                    cli.extend(["--state".into(), s.name().into()]);
                }
                let crate::args::Command::Shape(shape_args) = Cli::try_parse_from(&cli)
                    .map_err(|e| anyhow::anyhow!("goal `{}`: {}", g.name, e.render()))?
                    .command
                else {
                    unreachable!("parsed as shape")
                };
                let prefix = entity_name(&g.name);
                super::shape::execute(
                    &shape_args,
                    device,
                    recorder.as_ref().map(|r| (r, prefix.as_str())),
                )
                .with_context(|| format!("goal `{}`", g.name))?
            }
        };
        rows.push(row(g, &metrics));
    }
    let mean = |key: &str, reachable_only: bool| -> serde_json::Value {
        let v: Vec<f64> = rows
            .iter()
            .filter(|r| !reachable_only || r["reachable"] == true)
            .filter_map(|r| r[key].as_f64())
            .collect();
        if v.is_empty() {
            serde_json::Value::Null
        } else {
            json!(v.iter().sum::<f64>() / v.len() as f64)
        }
    };
    let means = json!({
        "gap_closed": mean("gap_closed", true),
        "initial_iou_2mm": mean("initial_iou_2mm", false),
        "final_iou_2mm": mean("final_iou_2mm", false),
        "final_iou_4mm": mean("final_iou_4mm", false),
        "final_silhouette_iou": mean("final_silhouette_iou", false),
        "final_height_mae_mm": mean("final_height_mae_mm", false),
        "final_cd_mm": mean("final_cd_mm", false),
        "plan_seconds_per_grip": mean("plan_seconds_per_grip", false),
        "reachable_final_iou_2mm": mean("final_iou_2mm", true),
    });
    let summary = json!({
        "suite": args.suite,
        "scene": suite.scene,
        "planner": args.planner.name(),
        "seed": args.seed,
        "goals": rows,
        "means": means,
        "seconds": t0.elapsed().as_secs_f64(),
    });
    write_summary_html(&summary_html, &summary)?;
    if let Some(r) = recorder {
        eprintln!(
            "bench shape: recorded {} (open it with `rerun`)",
            r.finish()
                .map_err(|e| anyhow::anyhow!("--record {e}"))?
                .display()
        );
    }
    let tmp = summary_json.with_extension("partial");
    std::fs::write(&tmp, serde_json::to_string_pretty(&summary)?)
        .with_context(|| tmp.display().to_string())?;
    std::fs::rename(&tmp, &summary_json).with_context(|| summary_json.display().to_string())?;
    eprintln!(
        "bench shape: {} on {} goals; mean gap closed {} (reachable goals), mean occupancy IoU {} → {}; wrote {} and {}",
        args.planner.name(),
        rows.len(),
        fmt3(&summary["means"]["gap_closed"]),
        fmt3(&summary["means"]["initial_iou_2mm"]),
        fmt3(&summary["means"]["final_iou_2mm"]),
        summary_json.display(),
        summary_html.display()
    );
    println!("{}", serde_json::to_string(&summary["means"])?);
    Ok(())
}

/// A goal's name as one part of a rerun entity path (`stamp:1/2` → `stamp_1_2`).
fn entity_name(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// `shape`'s default number of grips: what a drawn goal of a suite gets unless it says.
const DEFAULT_GRIPS: usize = 8;

fn fmt3(v: &serde_json::Value) -> String {
    v.as_f64().map_or("—".into(), |x| format!("{x:.3}"))
}

/// A finished run's metrics, if there is one.
fn read_metrics(path: &Path) -> anyhow::Result<Option<serde_json::Value>> {
    if !path.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(path).with_context(|| path.display().to_string())?;
    Ok(Some(
        serde_json::from_str(&text).with_context(|| path.display().to_string())?,
    ))
}

/// What `shape --goal` is given for suite entry `g`: its spec, or the file of its reachable
/// goal in DIR/goals/ (made there unless it is there already; `text` is the suite's scene).
pub(super) fn goal_spec(
    out: &Path,
    g: &SuiteGoal,
    scene: &clayform_sim::Scene,
    text: &str,
    scene_path: &Path,
    cell: f64,
) -> anyhow::Result<String> {
    Ok(match &g.source {
        Source::Spec(s) => s.clone(),
        Source::Grips(grips) => reachable_goal(out, g, scene, |s| {
            clayform_loop::goal::reachable(s, grips, K, cell, &mut |_| {})
        })?,
        Source::Random { grips, seed } => {
            let generate = clayform_data::GenerateConfig::from_toml(text, scene_path)?;
            reachable_goal(out, g, scene, |s| {
                clayform_loop::goal::random_reachable(
                    s,
                    &generate,
                    *grips,
                    *seed,
                    K,
                    cell,
                    &mut |_| {},
                )
            })?
        }
    })
}

/// The reachable goal of suite entry `g` in DIR/goals/NAME.npy, made by `make` unless it is
/// there already; returns its path.
fn reachable_goal(
    out: &Path,
    g: &SuiteGoal,
    scene: &clayform_sim::Scene,
    make: impl FnOnce(&clayform_sim::Scene) -> anyhow::Result<clayform_loop::goal::Reached>,
) -> anyhow::Result<String> {
    let path = out.join("goals").join(format!("{}.npy", g.name));
    let (_, occ, record) = sidecars(&path);
    if record.is_file() {
        // A goal made earlier must be the one the suite asks for now.
        let text =
            std::fs::read_to_string(&record).with_context(|| record.display().to_string())?;
        let made: GoalRecord =
            serde_json::from_str(&text).with_context(|| record.display().to_string())?;
        let same = match &g.source {
            Source::Grips(grips) => {
                made.grips == grips.iter().map(|x| x.to_array()).collect::<Vec<_>>()
            }
            Source::Random { grips, seed } => {
                made.seed == Some(*seed) && made.grips.len() == *grips
            }
            Source::Spec(_) => true,
        };
        if !same {
            anyhow::bail!(
                "{}: made from other grips than the suite's goal `{}` (give another --out)",
                record.display(),
                g.name
            );
        }
    }
    if !(path.is_file() && occ.is_file() && record.is_file()) {
        let reached = make(scene).with_context(|| format!("goal `{}`", g.name))?;
        let seed = match g.source {
            Source::Random { seed, .. } => Some(seed),
            _ => None,
        };
        super::goal::write_reachable(&path, &g.name, &reached, seed, scene)?;
    }
    Ok(path.display().to_string())
}

/// A suite row of a run's metrics.
fn row(g: &SuiteGoal, m: &serde_json::Value) -> serde_json::Value {
    let per = m["per_grip"].as_array().cloned().unwrap_or_default();
    let plan: f64 = per.iter().filter_map(|r| r["plan_seconds"].as_f64()).sum();
    let s = |when: &str, key: &str| m["scores"][when][key].clone();
    json!({
        "name": g.name,
        "goal": m["goal"],
        "reachable": g.reachable(),
        "grips_allowed": g.grips_allowed(DEFAULT_GRIPS),
        "grips": per.len(),
        "stopped": m["stopped"],
        "initial_iou_2mm": s("initial", "iou_2mm"),
        "final_iou_2mm": s("final", "iou_2mm"),
        "initial_iou_4mm": s("initial", "iou_4mm"),
        "final_iou_4mm": s("final", "iou_4mm"),
        "initial_silhouette_iou": s("initial", "silhouette_iou"),
        "final_silhouette_iou": s("final", "silhouette_iou"),
        "initial_height_mae_mm": s("initial", "height_mae_mm"),
        "final_height_mae_mm": s("final", "height_mae_mm"),
        "gap_closed": m["gap_closed"],
        "initial_cd_mm": m["initial"]["cd"].as_f64().map(|v| v * 1e3),
        "final_cd_mm": m["final_cd"].as_f64().map(|v| v * 1e3),
        "plan_seconds_per_grip": if per.is_empty() { serde_json::Value::Null } else { json!(plan / per.len() as f64) },
        "dir": g.name,
    })
}

/// DIR/summary.html: a row a goal — its scores, and the pictures of its report at the end (the
/// top camera with the goal's outline, the final and the goal's heightmaps, their difference,
/// on every report's colour scales) — and the means.
fn write_summary_html(path: &Path, summary: &serde_json::Value) -> anyhow::Result<()> {
    use super::shape::report::{STYLE, legends_html};
    let f =
        |v: &serde_json::Value, d: usize| v.as_f64().map_or("—".into(), |x| format!("{x:.d$}"));
    let mut html = format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>clayform bench shape — {p}</title>\
         <style>{STYLE} .pics img{{height:150px}} td{{white-space:nowrap}}</style></head><body>\
         <h1>Shaping benchmark — planner {p}</h1><p>suite {suite}, scene {scene}, seed {seed}. \
         Occupancy IoU of the plasticine on the 2 mm grid (and 4 mm), the top view's IoU, the heightmap's mean error; \
         <i>gap closed</i> = (IoU<sub>final</sub> − IoU<sub>initial</sub>) / (1 − IoU<sub>initial</sub>) for the reachable goals, whose top score is 1. \
         Each goal's name opens its run's report.</p>{legends}\
         <table><tr><th>goal</th><th>grips (allowed)</th><th>IoU 2 mm</th><th>IoU 4 mm</th><th>top-view IoU</th><th>height error mm</th><th>gap closed</th><th>CD mm</th><th>plan s / grip</th>\
         <th>at the end: top camera, heightmap, goal, state − goal</th></tr>",
        p = summary["planner"].as_str().unwrap_or(""),
        suite = summary["suite"].as_str().unwrap_or(""),
        scene = summary["scene"].as_str().unwrap_or(""),
        seed = summary["seed"],
        legends = legends_html(),
    );
    for r in summary["goals"].as_array().into_iter().flatten() {
        let dir = r["dir"].as_str().unwrap_or("");
        let name = r["name"].as_str().unwrap_or("");
        html += &format!(
            "<tr><td><a href=\"{dir}/report.html\">{name}</a></td><td>{} ({})</td><td>{} → {}</td><td>{} → {}</td><td>{} → {}</td><td>{} → {}</td><td>{}</td><td>{} → {}</td><td>{}</td>\
             <td class=\"pics\"><img src=\"{dir}/final_top.png\" alt=\"{name}: final top camera\"><img src=\"{dir}/final_height.png\" alt=\"{name}: final heightmap\">\
             <img src=\"{dir}/goal_height.png\" alt=\"{name}: goal heightmap\"><img src=\"{dir}/final_difference.png\" alt=\"{name}: state − goal\"></td></tr>",
            r["grips"],
            r["grips_allowed"],
            f(&r["initial_iou_2mm"], 3),
            f(&r["final_iou_2mm"], 3),
            f(&r["initial_iou_4mm"], 3),
            f(&r["final_iou_4mm"], 3),
            f(&r["initial_silhouette_iou"], 3),
            f(&r["final_silhouette_iou"], 3),
            f(&r["initial_height_mae_mm"], 2),
            f(&r["final_height_mae_mm"], 2),
            f(&r["gap_closed"], 2),
            f(&r["initial_cd_mm"], 2),
            f(&r["final_cd_mm"], 2),
            f(&r["plan_seconds_per_grip"], 1),
        );
    }
    let m = &summary["means"];
    html += &format!(
        "</table><h2>Means</h2><p>gap closed (reachable goals) {}; occupancy IoU {} → {}; 4 mm {}; top view {}; height error {} mm; CD {} mm; planning {} s a grip</p></body></html>\n",
        f(&m["gap_closed"], 3),
        f(&m["initial_iou_2mm"], 3),
        f(&m["final_iou_2mm"], 3),
        f(&m["final_iou_4mm"], 3),
        f(&m["final_silhouette_iou"], 3),
        f(&m["final_height_mae_mm"], 2),
        f(&m["final_cd_mm"], 2),
        f(&m["plan_seconds_per_grip"], 1),
    );
    std::fs::write(path, html).with_context(|| path.display().to_string())?;
    Ok(())
}
