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
    let (text, path) = load_text(spec)?;
    Ok((Scene::from_toml(&text, &path)?, path))
}

/// The text of a scene file given as a path or a built-in name, with the name it goes by (the
/// other stages read their own sections of it).
pub fn load_text(spec: &str) -> anyhow::Result<(String, PathBuf)> {
    let path = Path::new(spec);
    if path.exists() {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read the scene", path.display()))?;
        return Ok((text, path.to_path_buf()));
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
        return Ok((text.to_string(), PathBuf::from(file)));
    }
    let names: Vec<&str> = BUILT_IN.iter().map(|(n, _, _)| *n).collect();
    Err(anyhow::anyhow!(
        "{spec}: no such scene file, and not a built-in scene ({})",
        names.join(", ")
    ))
    .context("--scene")
}
