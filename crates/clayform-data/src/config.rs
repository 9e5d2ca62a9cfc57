//! The scene file's `[generate]` section: how episodes vary and how their grips are drawn.

use std::path::Path;

use clayform_sim::sampling::parse_color;
use serde::Deserialize;

use crate::error::{DataError, Result};

/// `[generate]`. Every episode starts from the scene's object, varied as asked here, and
/// executes `grips` random grips that both fingers press into the object.
#[derive(Clone, Debug, Deserialize, PartialEq, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct GenerateConfig {
    /// Grips per episode.
    pub grips: usize,
    /// Colours drawn from per episode ("blue", "pink", "yellow", "#rrggbb"); empty: the
    /// material's colour.
    pub colors: Vec<String>,
    /// Range of the factor each axis of the initial object is scaled by (about its footprint's
    /// centre and the plane).
    pub size_scale: [f64; 2],
    /// Range of the initial object's extra rotation about z (rad).
    pub rotation: [f64; 2],
    /// Range of the finger tips' height above the plane, as fractions of the object's height.
    pub tip_height: [f64; 2],
    /// How far from the object's centroid the grip centre may be, as a fraction of the way to a
    /// random particle's (x, y).
    pub offset: f64,
    /// Range of how far the finger on the shallower side presses past the object's surface (m).
    pub penetration: [f64; 2],
    /// Least gap left between the fingers at the end of the grip (m).
    pub min_gap: f64,
}

impl Default for GenerateConfig {
    fn default() -> Self {
        GenerateConfig {
            grips: 3,
            colors: Vec::new(),
            size_scale: [1.0, 1.0],
            rotation: [0.0, 0.0],
            tip_height: [0.1, 0.5],
            offset: 0.5,
            penetration: [0.004, 0.02],
            min_gap: 0.002,
        }
    }
}

#[derive(Deserialize)]
struct Sections {
    #[serde(default)]
    generate: GenerateConfig,
}

impl GenerateConfig {
    /// Parses the `[generate]` section of a scene file's text; `path` names it in errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<GenerateConfig> {
        let s: Sections = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            DataError::Config {
                path: path.to_path_buf(),
                key: line.map_or("toml".into(), |l| format!("line {l}")),
                message: e.message().replace('\n', " "),
            }
        })?;
        s.generate.validate(path)?;
        Ok(s.generate)
    }

    /// The scene text `scene` with its `[generate]` section replaced by the one in `text`
    /// (a file holding only that section, read from `path`): how a dataset of other grips is
    /// drawn from the same scene without a second copy of it. The result is the scene file
    /// the dataset records (comments are not kept).
    pub fn replace_in(scene: &str, scene_path: &Path, text: &str, path: &Path) -> Result<String> {
        // Validates the section, and names `path` in its errors.
        GenerateConfig::from_toml(text, path)?;
        let parse = |t: &str, p: &Path| {
            t.parse::<toml::Table>().map_err(|e| DataError::Config {
                path: p.to_path_buf(),
                key: "toml".into(),
                message: e.message().replace('\n', " "),
            })
        };
        let mut table = parse(scene, scene_path)?;
        let over = parse(text, path)?;
        if let Some(k) = over.keys().find(|k| *k != "generate") {
            return Err(DataError::Config {
                path: path.to_path_buf(),
                key: k.clone(),
                message: "only a [generate] section may replace the scene's".into(),
            });
        }
        match over.get("generate") {
            Some(g) => table.insert("generate".into(), g.clone()),
            None => {
                return Err(DataError::Config {
                    path: path.to_path_buf(),
                    key: "generate".into(),
                    message: "no [generate] section".into(),
                });
            }
        };
        toml::to_string(&table).map_err(|e| DataError::Config {
            path: scene_path.to_path_buf(),
            key: "toml".into(),
            message: e.to_string(),
        })
    }

    /// Checks every value.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let err = |key: &str, message: String| DataError::Config {
            path: path.to_path_buf(),
            key: format!("generate.{key}"),
            message,
        };
        let range = |key: &str, r: [f64; 2], lo: f64, hi: f64| {
            if r.iter().all(|v| v.is_finite()) && r[0] <= r[1] && r[0] >= lo && r[1] <= hi {
                Ok(())
            } else {
                Err(err(
                    key,
                    format!("{r:?} is not a range within [{lo}, {hi}]"),
                ))
            }
        };
        if self.grips == 0 {
            return Err(err("grips", "must be at least 1".into()));
        }
        for c in &self.colors {
            parse_color(c).map_err(|m| err("colors", m))?;
        }
        range("size_scale", self.size_scale, 0.25, 4.0)?;
        range("rotation", self.rotation, -10.0, 10.0)?;
        range("tip_height", self.tip_height, 0.0, 0.95)?;
        range("penetration", self.penetration, 0.0, 0.1)?;
        if !(0.0..=1.0).contains(&self.offset) {
            return Err(err("offset", "must be in [0, 1]".into()));
        }
        if !(self.min_gap.is_finite() && self.min_gap >= 0.0) {
            return Err(err("min_gap", "must be ≥ 0".into()));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_errors() {
        let g = GenerateConfig::from_toml("name = \"x\"\n", Path::new("s.toml")).unwrap();
        assert_eq!(g, GenerateConfig::default());
        let e =
            GenerateConfig::from_toml("[generate]\ncolors = [\"mauve\"]\n", Path::new("s.toml"))
                .unwrap_err()
                .to_string();
        assert!(
            e.starts_with("s.toml: generate.colors: unknown colour 'mauve'"),
            "{e}"
        );
        let e = GenerateConfig::from_toml("[generate]\ngrip = 3\n", Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.toml: line 2") && e.contains("unknown field"),
            "{e}"
        );
    }

    #[test]
    fn a_generate_file_replaces_only_the_scenes_section() {
        let scene = "name = \"s\"\n[generate]\ngrips = 3\noffset = 0.5\n[grid]\ndx = 0.003\n";
        let (sp, gp) = (Path::new("s.toml"), Path::new("g.toml"));
        let t = GenerateConfig::replace_in(scene, sp, "[generate]\ngrips = 8\n", gp).unwrap();
        let g = GenerateConfig::from_toml(&t, sp).unwrap();
        // The file's section whole: keys it leaves out take the defaults, not the scene's.
        assert_eq!((g.grips, g.offset), (8, GenerateConfig::default().offset));
        let table: toml::Table = t.parse().unwrap();
        assert_eq!(table["name"].as_str(), Some("s"));
        assert_eq!(table["grid"]["dx"].as_float(), Some(0.003));
        let e = GenerateConfig::replace_in(scene, sp, "[grid]\ndx = 1.0\n", gp)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("g.toml: grid: only a [generate]"), "{e}");
        let e = GenerateConfig::replace_in(scene, sp, "[generate]\ngrips = 0\n", gp)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("g.toml: generate.grips"), "{e}");
    }
}
