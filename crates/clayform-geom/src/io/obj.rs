//! Wavefront `.obj` meshes (vertices and faces; polygons fanned into triangles). Texture and
//! normal indices (`f 1/2/3`), negative (relative) indices and the other statements (`vn`, `vt`,
//! `o`, `g`, `usemtl`, `s`, ...) are accepted; only `v` and `f` are kept.

use std::path::Path;

use crate::error::{GeomError, Result};
use crate::math::Point;

/// Reads the vertices and triangles of an `.obj` file. Errors name the file and the line.
pub fn read_obj(path: &Path) -> Result<(Vec<Point>, Vec<[u32; 3]>)> {
    let text = std::fs::read_to_string(path).map_err(|e| GeomError::io(path, e))?;
    parse_obj(&text).map_err(|m| GeomError::format(path, m))
}

/// Parses `.obj` text.
pub fn parse_obj(text: &str) -> std::result::Result<(Vec<Point>, Vec<[u32; 3]>), String> {
    let mut vertices: Vec<Point> = Vec::new();
    let mut faces = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                let c: Vec<f64> = words
                    .take(3)
                    .map(|w| w.parse::<f64>())
                    .collect::<std::result::Result<_, _>>()
                    .map_err(|e| format!("line {}: vertex: {e}", i + 1))?;
                if c.len() != 3 || c.iter().any(|v| !v.is_finite()) {
                    return Err(format!(
                        "line {}: a vertex needs three finite coordinates",
                        i + 1
                    ));
                }
                vertices.push(Point::new(c[0], c[1], c[2]));
            }
            Some("f") => {
                let idx: Vec<u32> = words
                    .map(|w| {
                        let first = w.split('/').next().unwrap_or("");
                        let v: i64 = first
                            .parse()
                            .map_err(|_| format!("line {}: face index `{w}`", i + 1))?;
                        // 1-based; negative counts back from the last vertex read so far.
                        let n = vertices.len() as i64;
                        let k = if v > 0 { v - 1 } else { n + v };
                        if v == 0 || k < 0 || k >= n {
                            return Err(format!(
                                "line {}: face index {v} outside the {n} vertices read so far",
                                i + 1
                            ));
                        }
                        Ok(k as u32)
                    })
                    .collect::<std::result::Result<_, _>>()?;
                if idx.len() < 3 {
                    return Err(format!(
                        "line {}: a face needs at least three vertices",
                        i + 1
                    ));
                }
                for j in 1..idx.len() - 1 {
                    faces.push([idx[0], idx[j], idx[j + 1]]);
                }
            }
            _ => {}
        }
    }
    if vertices.is_empty() || faces.is_empty() {
        return Err(format!(
            "{} vertices and {} faces: not a mesh",
            vertices.len(),
            faces.len()
        ));
    }
    Ok((vertices, faces))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quads_relative_indices_and_slashes() {
        let text = "# a unit square as a quad\no sq\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\n\
                    f 1/1/1 2/2/1 3/3/1 4/4/1\nf -4 -3 -2\n";
        let (v, f) = parse_obj(text).unwrap();
        assert_eq!(v.len(), 4);
        assert_eq!(f, vec![[0, 1, 2], [0, 2, 3], [0, 1, 2]]);
    }

    #[test]
    fn bad_files_say_where() {
        assert!(parse_obj("v 0 0\n").unwrap_err().contains("line 1"));
        assert!(
            parse_obj("v 0 0 0\nf 1 2 3\n")
                .unwrap_err()
                .contains("outside the 1 vertices")
        );
        assert!(parse_obj("v 0 0 0\n").unwrap_err().contains("not a mesh"));
        assert!(
            parse_obj("v 0 0 x\n")
                .unwrap_err()
                .contains("line 1: vertex")
        );
    }
}
