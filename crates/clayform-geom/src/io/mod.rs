//! File formats: `.npy` (numpy), `.ply` (Open3D, MeshLab, CloudCompare), `.obj` meshes and PNG (8-bit RGB,
//! 16-bit depth in millimetres as RealSense writes it).
//!
//! Every writer goes through [`write_atomically`]: the data lands in a temporary file next to
//! the target, which is renamed into place only once complete, so an interrupted run never leaves
//! a truncated file that looks finished.

pub mod npy;
pub mod obj;
pub mod ply;
pub mod png;

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{GeomError, Result};
use crate::math::Point;
use crate::pointcloud::{PointCloud, check_points};

/// Writes a file through a temporary sibling and renames it into place on success.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<()> {
    let tmp = temp_sibling(path);
    let result = (|| {
        let file = File::create(&tmp)?;
        let mut w = BufWriter::new(file);
        write(&mut w)?;
        w.flush()?;
        w.into_inner().map_err(|e| e.into_error())?.sync_data()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        GeomError::io(path, e)
    })
}

fn temp_sibling(path: &Path) -> PathBuf {
    let mut name = path
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    name.push(format!(".partial-{}", std::process::id()));
    path.with_file_name(name)
}

/// Reads a point set from `.npy` (float32/float64 `[N, 3]`) or `.ply` (by extension), checking
/// that it is non-empty and finite. Errors name the file.
pub fn read_point_set(path: &Path) -> Result<Vec<Point>> {
    let points = match extension(path).as_deref() {
        Some("npy") => npy::read_points(path)?,
        Some("ply") => ply::read_ply(path)?.points,
        _ => {
            return Err(GeomError::format(
                path,
                "unknown point-set format (expected .npy or .ply)",
            ));
        }
    };
    check_points(&points).map_err(|e| e.in_file(path))?;
    Ok(points)
}

/// Reads a whole cloud (with colours and normals where the format has them) from `.npy` or `.ply`.
pub fn read_point_cloud(path: &Path) -> Result<PointCloud> {
    match extension(path).as_deref() {
        Some("ply") => {
            let cloud = ply::read_ply(path)?;
            check_points(&cloud.points).map_err(|e| e.in_file(path))?;
            Ok(cloud)
        }
        _ => read_point_set(path).map(PointCloud::from_points),
    }
}

/// Reads a triangle mesh from `.ply` (vertices and faces) or `.obj`, by extension.
pub fn read_mesh(path: &Path) -> Result<(Vec<Point>, Vec<[u32; 3]>)> {
    match extension(path).as_deref() {
        Some("obj") => obj::read_obj(path),
        Some("ply") => {
            let m = ply::read_mesh_ply(path)?;
            if m.faces.is_empty() {
                return Err(GeomError::format(path, "no faces: a point set, not a mesh"));
            }
            Ok((m.vertices.points, m.faces))
        }
        _ => Err(GeomError::format(
            path,
            "unknown mesh format (expected .ply or .obj)",
        )),
    }
}

fn extension(path: &Path) -> Option<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
}
