//! `clayform metrics A B`: the distances between two point sets (EMD, CD, DCD), or the
//! sampling-free scores of two occupancy grids or particle sets, as one JSON line.

use std::path::Path;

use anyhow::Context;
use clayform_geom::io::npy::read_array_shaped;
use clayform_geom::io::read_point_set;
use clayform_geom::metrics::{DcdParams, chamfer, dcd, distances};
use clayform_geom::{GridSpec, OCCUPANCY_DIMS, Point, class};
use clayform_loop::goal::particle_volume;
use clayform_loop::scores::{ShapeScores, occupancy, shape_scores};
use serde_json::json;

use crate::args::MetricsArgs;
use crate::scenes;

/// Point sets at least this large are particles: no exact EMD (its cost matrix would not fit),
/// and their occupancy is scored.
const PARTICLES: usize = 2000;

/// An input: an occupancy grid (uint8 [100, 100, 40]: a class grid or a 0/1 mask) or points.
enum Input {
    Grid(Vec<u8>),
    Points(Vec<Point>),
}

fn read(path: &Path) -> anyhow::Result<Input> {
    let is_npy = path.extension().is_some_and(|e| e == "npy");
    if is_npy && let Ok(a) = read_array_shaped::<u8>(path, &OCCUPANCY_DIMS.map(Some)) {
        // A class grid's plasticine and a mask's set voxels are both 1.
        return Ok(Input::Grid(
            a.data
                .iter()
                .map(|&v| u8::from(v == class::PLASTICINE))
                .collect(),
        ));
    }
    Ok(Input::Points(read_point_set(path)?))
}

pub fn run(args: MetricsArgs) -> anyhow::Result<()> {
    let params = DcdParams {
        alpha: args.alpha,
        lambda: args.lambda,
    };
    params.check().context("--alpha/--lambda")?;
    let (a, b) = (read(&args.a)?, read(&args.b)?);
    let spec = GridSpec::occupancy();
    let scores = |s: ShapeScores| {
        json!({"iou_2mm": s.iou_2mm, "iou_4mm": s.iou_4mm, "silhouette_iou": s.silhouette_iou,
            "height_mae_mm": s.height_mae_mm})
    };
    let line = match (a, b) {
        (Input::Grid(a), Input::Grid(b)) => scores(shape_scores(&a, &b, &spec)),
        (Input::Points(a), Input::Points(b)) if a.len() >= PARTICLES && b.len() >= PARTICLES => {
            // Particles of `--scene`'s object: each stands for its share of the volume.
            let (text, path) = scenes::load_text(&args.scene)?;
            let scene = clayform_sim::Scene::from_toml(&text, &path)?;
            let cell = clayform_render::RenderSetup::from_toml(&text, &path)?
                .render
                .surface_cell;
            let v = particle_volume(&scene);
            let mut line = scores(shape_scores(
                &occupancy(&a, v, cell),
                &occupancy(&b, v, cell),
                &spec,
            ));
            line["cd"] = json!(chamfer(&a, &b)?);
            line["dcd"] = json!(dcd(&a, &b, params)?);
            line["n_a"] = json!(a.len());
            line["n_b"] = json!(b.len());
            line["alpha"] = json!(params.alpha);
            line["lambda"] = json!(params.lambda);
            line
        }
        (Input::Points(a), Input::Points(b)) => {
            let d = distances(&a, &b, params)?;
            // The DCD parameters travel with every DCD value reported.
            json!({
                "emd": d.emd,
                "cd": d.cd,
                "dcd": d.dcd,
                "n_a": a.len(),
                "n_b": b.len(),
                "alpha": params.alpha,
                "lambda": params.lambda,
            })
        }
        _ => anyhow::bail!(
            "{} and {}: one is an occupancy grid (uint8 [100, 100, 40]) and the other points; give two of a kind",
            args.a.display(),
            args.b.display()
        ),
    };
    println!("{line}");
    Ok(())
}
