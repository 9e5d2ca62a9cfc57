//! `clayform fps INPUT --k K --out OUT.npy`: farthest point sampling.

use anyhow::Context;
use clayform_geom::farthest_point_sampling;
use clayform_geom::io::npy::{write_array, write_points_f32};
use clayform_geom::io::read_point_set;

use crate::args::FpsArgs;

pub fn run(args: FpsArgs) -> anyhow::Result<()> {
    let points = read_point_set(&args.input)?;
    let idx = farthest_point_sampling(&points, args.k, args.start)
        .with_context(|| format!("{}", args.input.display()))?;
    let picked: Vec<_> = idx.iter().map(|&i| points[i]).collect();
    write_points_f32(&args.out, &picked)?;
    if let Some(path) = &args.indices {
        let as_i64: Vec<i64> = idx.iter().map(|&i| i as i64).collect();
        write_array(path, &[idx.len()], &as_i64)?;
    }
    eprintln!(
        "fps: {} of {} points from {} -> {}",
        picked.len(),
        points.len(),
        args.input.display(),
        args.out.display()
    );
    Ok(())
}
