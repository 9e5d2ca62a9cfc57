//! `clayform metrics A B`: EMD, CD, DCD between two point sets as one JSON line.

use anyhow::Context;
use clayform_geom::io::read_point_set;
use clayform_geom::metrics::{DcdParams, distances};
use serde_json::json;

use crate::args::MetricsArgs;

pub fn run(args: MetricsArgs) -> anyhow::Result<()> {
    let params = DcdParams {
        alpha: args.alpha,
        lambda: args.lambda,
    };
    params.check().context("--alpha/--lambda")?;
    let a = read_point_set(&args.a)?;
    let b = read_point_set(&args.b)?;
    let d = distances(&a, &b, params)?;
    // The DCD parameters travel with every DCD value reported.
    let line = json!({
        "emd": d.emd,
        "cd": d.cd,
        "dcd": d.dcd,
        "n_a": a.len(),
        "n_b": b.len(),
        "alpha": params.alpha,
        "lambda": params.lambda,
    });
    println!("{line}");
    Ok(())
}
