//! `clayform rig`: a rig file for `clayform shape --robot ros` whose calibration is the scene's
//! cameras — the starting point for a real rig, and the rig of a robot that replays a dataset
//! simulated with that scene.

use anyhow::Context;
use clayform_robot::rig::Rig;

use crate::args::RigArgs;
use crate::scenes;

/// Runs `clayform rig`.
pub fn run(args: RigArgs) -> anyhow::Result<()> {
    let (text, path) = scenes::load_text(&args.scene).context("--scene")?;
    let spec = clayform_data::DatasetSpec::new(text, &path, 0, 1, None, false)?;
    let renderer = spec.renderer()?;
    let cameras: Vec<_> = renderer
        .cameras()
        .iter()
        .map(|c| (c.name.clone(), c.camera.extrinsics))
        .collect();
    let rig = Rig::template(&cameras);
    // What is written must load.
    Rig::from_toml(&rig, &args.out)?;
    std::fs::write(&args.out, &rig).with_context(|| args.out.display().to_string())?;
    eprintln!(
        "rig: {} cameras of {} → {}",
        cameras.len(),
        path.display(),
        args.out.display()
    );
    Ok(())
}
