//! The goals a run can be given: a letter or digit, a two-layer stamp, or a file — among them
//! the reachable goals, the simulator's result of a grip sequence, whose top score is known.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clayform_data::GenerateConfig;
use clayform_geom::io::npy::{read_array_shaped, read_points};
use clayform_geom::{OCCUPANCY_DIMS, Point, farthest_points};
use clayform_plan::goal::{Dims, Object, Placement, Shape, SizedGoal, make, stamp_heights};
use clayform_sim::{Grip, Scene, Simulator};
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::K;
use crate::scores::occupancy;

/// A stamp goal's height ratio and where its layers are.
#[derive(Clone, Debug, PartialEq)]
pub struct StampLayout {
    /// The goal's H1/H2.
    pub ratio: f64,
    /// The stamp's square on the plane.
    pub place: Placement,
}

/// The goal of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct LoopGoal {
    /// What it is, e.g. `letter X`.
    pub name: String,
    /// Its k points.
    pub points: Vec<Point>,
    /// A stamp goal's layout (its layers are measured after every grip).
    pub stamp: Option<StampLayout>,
    /// Its plasticine occupancy on the occupancy grid (`scores`), where known: a drawn goal's
    /// solid voxelised, a goal file's `.occ.npy` beside it.
    pub occupancy: Option<Vec<u8>>,
    /// The grips that made a reachable goal (`.json` beside its file): a run can score 1.
    pub grips: Option<Vec<Grip>>,
}

/// What `clayform goal` writes beside a goal `G.npy`: the grips of a reachable goal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GoalRecord {
    /// What it is.
    pub goal: String,
    /// The scene whose object it is made of.
    pub scene: String,
    /// The grips that made it, `[x, y, z, rz, l]` (empty for a drawn goal).
    pub grips: Vec<[f64; 5]>,
    /// `--random-grips K --seed S`: how they were drawn.
    pub seed: Option<u64>,
    /// Points of `G.npy`.
    pub points: usize,
    /// Particles of `G.particles.npy` (0 for a drawn goal).
    pub particles: usize,
}

/// The files of a goal `G.npy`: `G.particles.npy`, `G.occ.npy`, `G.json`.
pub fn sidecars(goal: &Path) -> (PathBuf, PathBuf, PathBuf) {
    (
        goal.with_extension("particles.npy"),
        goal.with_extension("occ.npy"),
        goal.with_extension("json"),
    )
}

/// Volume each simulated particle stands for: the object's volume over its particles (what
/// the simulated cameras' surface uses).
pub fn particle_volume(scene: &Scene) -> f64 {
    let o = &scene.object;
    o.shape.area() * o.shape.height() / o.particles.max(1) as f64
}

/// A reachable goal: the simulator's result of grips on the scene's object.
#[derive(Clone, Debug, PartialEq)]
pub struct Reached {
    /// FPS of the final particles.
    pub points: Vec<Point>,
    /// Every final particle.
    pub particles: Vec<Point>,
    /// Their plasticine occupancy.
    pub occupancy: Vec<u8>,
    /// The grips, in order.
    pub grips: Vec<Grip>,
}

/// Parses `X,Y,Z,RZ,L;X,Y,Z,RZ,L;…`.
pub fn parse_grips(s: &str) -> anyhow::Result<Vec<Grip>> {
    let grips: Vec<Grip> = s
        .split(';')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .enumerate()
        .map(|(i, t)| Grip::parse(t).map_err(|e| anyhow::anyhow!("grip {}: {e}", i + 1)))
        .collect::<anyhow::Result<_>>()?;
    if grips.is_empty() {
        anyhow::bail!("`{s}`: no grip (expected X,Y,Z,RZ,L;X,Y,Z,RZ,L;…)");
    }
    Ok(grips)
}

/// The simulator's result of `grips` on `scene`'s object, `k` FPS points, its occupancy on
/// `surface_cell`-sized surface cells. Each grip is checked before it runs (through the plane,
/// outside the domain, crossed fingers…), the error naming it.
pub fn reachable(
    scene: &Scene,
    grips: &[Grip],
    k: usize,
    surface_cell: f64,
    on_grip: &mut dyn FnMut(usize),
) -> anyhow::Result<Reached> {
    let mut sim = Simulator::new(scene.clone());
    for (i, g) in grips.iter().enumerate() {
        g.check(scene, i)?;
        // The callback never stops the grip.
        let _ = sim.execute_grip(g, i, &mut |_| std::ops::ControlFlow::Continue(()))?;
        on_grip(i);
    }
    finish(sim, grips.to_vec(), k, surface_cell)
}

/// A reachable goal from `n` grips drawn from `generate`'s distribution (the datasets'), each
/// on the object as the grips before it left it; `seed` fixes the draws.
pub fn random_reachable(
    scene: &Scene,
    generate: &GenerateConfig,
    n: usize,
    seed: u64,
    k: usize,
    surface_cell: f64,
    on_grip: &mut dyn FnMut(usize),
) -> anyhow::Result<Reached> {
    /// Draws tried for a grip before giving up (the datasets' number).
    const TRIES: usize = 500;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut sim = Simulator::new(scene.clone());
    let mut grips = Vec::new();
    for i in 0..n {
        let g = clayform_data::sample::sample_grip(&mut rng, &sim.particles(), scene, generate, TRIES)
            .with_context(|| {
                format!("grip {}: no grip in {TRIES} draws touches the object with both fingers (check [generate])", i + 1)
            })?;
        let _ = sim.execute_grip(&g, i, &mut |_| std::ops::ControlFlow::Continue(()))?;
        grips.push(g);
        on_grip(i);
    }
    finish(sim, grips, k, surface_cell)
}

fn finish(
    sim: Simulator,
    grips: Vec<Grip>,
    k: usize,
    surface_cell: f64,
) -> anyhow::Result<Reached> {
    let particles = sim.particles();
    let occupancy = occupancy(&particles, particle_volume(sim.scene()), surface_cell);
    Ok(Reached {
        points: farthest_points(&particles, k)?,
        particles,
        occupancy,
        grips,
    })
}

/// The object of `scene`: what a goal's volume and default size follow from.
pub fn object(scene: &Scene) -> Object {
    let shape = &scene.object.shape;
    Object {
        area: shape.area(),
        height: shape.height(),
    }
}

/// A height ratio `H1/H2` (e.g. `1/2`) or a plain number, positive and finite.
pub fn parse_ratio(s: &str) -> Result<f64, String> {
    let bad = || format!("`{s}`: expected H1/H2, e.g. 1/2 or 0.5");
    let v = match s.split_once('/') {
        Some((a, b)) => {
            let (a, b): (f64, f64) = (
                a.trim().parse().map_err(|_| bad())?,
                b.trim().parse().map_err(|_| bad())?,
            );
            a / b
        }
        None => s.trim().parse().map_err(|_| bad())?,
    };
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(bad())
    }
}

/// The plasticine occupancy of a drawn goal's solid holding `volume`, on `surface_cell` cells.
pub fn solid_occupancy(
    goal: &clayform_plan::goal::Goal,
    volume: f64,
    surface_cell: f64,
) -> Vec<u8> {
    occupancy(
        &goal.solid,
        volume / goal.solid.len().max(1) as f64,
        surface_cell,
    )
}

impl LoopGoal {
    /// The goal `spec` names for `scene`'s object: a letter or digit, `stamp:H1/H2` (a
    /// two-layer stamp), or a file (`.npy` points — with its `.occ.npy` and `.json` beside it
    /// where `clayform goal` wrote them —, `.png` silhouette, `.ply` / `.obj` mesh). Drawn
    /// goals' occupancies use `surface_cell`-sized surface cells (the scene's `[render]`).
    pub fn resolve(spec: &str, scene: &Scene, surface_cell: f64) -> anyhow::Result<LoopGoal> {
        let volume = object(scene).volume();
        let drawn = |shape: Shape| -> anyhow::Result<SizedGoal> {
            Ok(make(object(scene), &shape, Dims::default(), [0.0; 2], K)?)
        };
        if let Some(r) = spec.strip_prefix("stamp:") {
            let ratio = parse_ratio(r).map_err(|e| anyhow::anyhow!("--goal {spec}: {e}"))?;
            let g = drawn(Shape::Stamp(ratio))?;
            let place = Placement {
                size: g.size,
                centre: [0.0; 2],
                max_height: f64::INFINITY,
            };
            return Ok(LoopGoal {
                name: g.name,
                occupancy: Some(solid_occupancy(&g.goal, volume, surface_cell)),
                points: g.goal.points,
                stamp: Some(StampLayout { ratio, place }),
                grips: None,
            });
        }
        let plain = |g: SizedGoal| LoopGoal {
            name: g.name,
            occupancy: Some(solid_occupancy(&g.goal, volume, surface_cell)),
            points: g.goal.points,
            stamp: None,
            grips: None,
        };
        let mut chars = spec.chars();
        if let (Some(c), None) = (chars.next(), chars.next()) {
            return drawn(Shape::Letter(c)).map(plain);
        }
        let path = Path::new(spec);
        match path.extension().and_then(|e| e.to_str()) {
            Some("npy") => {
                let p = read_points(path).with_context(|| format!("--goal {spec}"))?;
                if p.len() < K {
                    anyhow::bail!("--goal {spec}: {} points, need at least {K}", p.len());
                }
                let (_, occ, record) = sidecars(path);
                let occupancy = occ
                    .is_file()
                    .then(|| read_array_shaped::<u8>(&occ, &OCCUPANCY_DIMS.map(Some)))
                    .transpose()
                    .with_context(|| format!("--goal {spec}"))?
                    .map(|a| a.data);
                let grips = if record.is_file() {
                    let text = std::fs::read_to_string(&record)
                        .with_context(|| record.display().to_string())?;
                    let r: GoalRecord = serde_json::from_str(&text)
                        .with_context(|| record.display().to_string())?;
                    (!r.grips.is_empty()).then(|| {
                        r.grips
                            .iter()
                            .map(|g| Grip {
                                x: g[0],
                                y: g[1],
                                z: g[2],
                                rz: g[3],
                                l: g[4],
                            })
                            .collect()
                    })
                } else {
                    None
                };
                Ok(LoopGoal {
                    name: spec.to_string(),
                    points: farthest_points(&p, K)?,
                    stamp: None,
                    occupancy,
                    grips,
                })
            }
            Some("png") => drawn(Shape::Png(path.into())).map(plain),
            Some("ply" | "obj") => drawn(Shape::Mesh(path.into())).map(plain),
            _ => anyhow::bail!(
                "--goal {spec}: not a letter or digit (A–Z, 0–9), stamp:H1/H2, a goal .npy (from `clayform goal`), a silhouette .png or a mesh .ply/.obj"
            ),
        }
    }

    /// A stamp goal's layers measured on `points` (null for another goal). An object that left
    /// the stamp's square is said so in the value rather than losing the run's results.
    pub fn layers(&self, points: &[Point], scene: &Scene) -> serde_json::Value {
        let Some(StampLayout { ratio, place }) = &self.stamp else {
            return serde_json::Value::Null;
        };
        match stamp_heights(points, place, scene.floor_z()) {
            Ok(m) => json!({"goal_ratio": ratio, "h1": m.h1, "h2": m.h2, "ratio": m.ratio()}),
            Err(e) => json!({"goal_ratio": ratio, "error": e.to_string()}),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grip_lists_parse_and_bad_ones_name_the_grip() {
        let g = parse_grips("0,0,0.08,0,0.03; 0,0,0.08,1.25,0.03").unwrap();
        assert_eq!(g.len(), 2);
        assert_eq!(g[1].rz, 1.25);
        let e = parse_grips("0,0,0.08,0,0.03;0,0,0.08")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("grip 2") && e.contains("expected X,Y,Z,RZ,L"),
            "{e}"
        );
        assert!(parse_grips(" ; ").is_err());
    }

    #[test]
    fn ratios_parse_as_fractions_or_numbers() {
        assert_eq!(parse_ratio("1/2"), Ok(0.5));
        assert_eq!(parse_ratio(" 0.25 "), Ok(0.25));
        for bad in ["flat", "1/0", "-1", "0", "1/x"] {
            assert!(parse_ratio(bad).is_err(), "{bad}");
        }
    }
}
