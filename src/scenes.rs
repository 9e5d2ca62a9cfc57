//! Scenes by name or path. The checked-in `configs/*.toml` are compiled in, so the defaults work
//! from any directory; a path that exists is read from disk instead.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clayform_sim::Scene;

/// Built-in scenes: (name, file it came from, text).
const BUILT_IN: &[(&str, &str, &str)] = &[
    (
        "tabletop",
        "configs/tabletop.toml",
        include_str!("../configs/tabletop.toml"),
    ),
    (
        "robocraft",
        "configs/robocraft.toml",
        include_str!("../configs/robocraft.toml"),
    ),
];

/// Loads a scene given as a path or a built-in name; returns it with the name it goes by.
pub fn load(spec: &str) -> anyhow::Result<(Scene, PathBuf)> {
    let path = Path::new(spec);
    if path.exists() {
        return Ok((Scene::from_file(path)?, path.to_path_buf()));
    }
    let basename = |file: &str| {
        Path::new(file)
            .file_name()
            .and_then(|n| n.to_str())
            .map(str::to_owned)
    };
    if let Some((_, file, text)) = BUILT_IN.iter().find(|(name, file, _)| {
        *name == spec || *file == spec || basename(file).as_deref() == Some(spec)
    }) {
        let file = PathBuf::from(file);
        return Ok((Scene::from_toml(text, &file)?, file));
    }
    let names: Vec<&str> = BUILT_IN.iter().map(|(n, _, _)| *n).collect();
    Err(anyhow::anyhow!(
        "{spec}: no such scene file, and not a built-in scene ({})",
        names.join(", ")
    ))
    .context("--scene")
}
