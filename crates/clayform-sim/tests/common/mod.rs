//! Scenes shared by the simulator's tests.
#![allow(dead_code)]

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use clayform_geom::Point;
use clayform_sim::{Scene, Simulator};

pub fn config(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs")
        .join(name)
}

/// `configs/robocraft.toml` as checked in.
pub fn robocraft() -> Scene {
    Scene::from_file(&config("robocraft.toml")).unwrap()
}

/// `configs/tabletop.toml` as checked in.
pub fn tabletop() -> Scene {
    Scene::from_file(&config("tabletop.toml")).unwrap()
}

/// The robocraft physics on a 32³ grid (dx = 1/32) with 8 particles per cell: the same
/// material, fingers and timing at an eighth of the cost, for tests that run many grips.
pub fn coarse() -> Scene {
    at_resolution(32)
}

/// The robocraft physics on an `n`³ grid with 8 particles per cell.
pub fn at_resolution(n: usize) -> Scene {
    let mut s = robocraft();
    s.name = format!("robocraft-{n}");
    s.grid.dx = 1.0 / n as f64;
    s.grid.size = [n, n, n];
    s.grid.origin = [-0.5, -0.5, -3.0 / n as f64];
    let cells = 0.25 * 0.25 * 0.2 / s.grid.dx.powi(3);
    s.object.particles = (8.0 * cells) as usize;
    s.validate(Path::new("<coarse>")).unwrap();
    s
}

pub fn go_on(_: &Simulator) -> ControlFlow<()> {
    ControlFlow::Continue(())
}

/// Width along world x (1st–99th percentile) of the particles within `band` of y = 0 and between
/// 20 % and 80 % of `height` above the plane: where the fingers press, above the foot that the
/// sticky floor holds and the finger tips do not reach.
pub fn width_x(points: &[Point], band: f64, height: f64) -> f64 {
    let mut xs: Vec<f64> = points
        .iter()
        .filter(|p| p.y.abs() < band && p.z > 0.2 * height && p.z < 0.8 * height)
        .map(|p| p.x)
        .collect();
    xs.sort_by(f64::total_cmp);
    let q = |f: f64| xs[((xs.len() - 1) as f64 * f).round() as usize];
    q(0.99) - q(0.01)
}
