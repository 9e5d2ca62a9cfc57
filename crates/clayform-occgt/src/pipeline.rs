//! The whole pipeline for one frame, and the voxelisation (stage 7): labels from the meshes,
//! colours from the six points where the axis rays from each voxel centre meet its mesh.

use clayform_geom::io::ply::PlyFormat;
use clayform_geom::{Capsule, GridSpec, Point, PointCloud, PointIndex, Vector};
use rayon::prelude::*;

use crate::config::OccGtConfig;
use crate::error::Result;
use crate::normals::oriented_normals;
use crate::poisson::{Implicit, PoissonParams};
use crate::segment::{Cloud, View, back_project, colour_filter, fingers, platform_and_roi, refine};

/// Voxel classes: defined once, in `clayform-geom`.
pub use clayform_geom::class;

/// The dense semantic occupancy of a frame.
#[derive(Clone, Debug, PartialEq)]
pub struct OccGt {
    /// The grid.
    pub spec: GridSpec,
    /// Class per voxel, C order `[x][y][z]`.
    pub classes: Vec<u8>,
    /// sRGB per voxel, C order `[x][y][z][3]` (0 for empty and plane voxels).
    pub rgb: Vec<u8>,
}

/// Intermediate clouds and meshes of each stage (for `--debug`).
#[derive(Clone, Debug, Default)]
pub struct Stages {
    /// Named point clouds, in stage order.
    pub clouds: Vec<(String, PointCloud)>,
    /// Named meshes.
    pub meshes: Vec<(String, PointCloud, Vec<[u32; 3]>)>,
}

impl Stages {
    /// Writes every stage as `DIR/NN_name.ply` (binary PLY).
    pub fn write(&self, dir: &std::path::Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| crate::error::OccGtError::io(dir, e))?;
        for (i, (name, cloud)) in self.clouds.iter().enumerate() {
            let path = dir.join(format!("{i:02}_{name}.ply"));
            clayform_geom::io::ply::write_ply(&path, cloud, PlyFormat::BinaryLittleEndian)?;
        }
        for (name, v, f) in &self.meshes {
            let path = dir.join(format!("mesh_{name}.ply"));
            clayform_geom::io::ply::write_mesh_ply(&path, v, f, PlyFormat::BinaryLittleEndian)?;
        }
        Ok(())
    }
}

fn as_ply(c: &Cloud) -> PointCloud {
    PointCloud {
        points: c.points.clone(),
        colors: Some(c.colors.clone()),
        normals: None,
    }
}

/// A reconstructed part: its samples (for colours) and its indicator.
struct Part<'a> {
    cloud: &'a Cloud,
    index: PointIndex,
    implicit: Implicit,
}

/// A cloud's Poisson reconstruction (stage 6), with the normals it used and the k-d tree over
/// its points (built once, for the normals and later the colour lookups).
pub(crate) struct Reconstruction {
    pub(crate) implicit: Implicit,
    pub(crate) normals: Vec<Vector>,
    pub(crate) index: PointIndex,
}

/// Normals oriented toward each point's camera (`eyes[camera]`) and the Poisson solve on a
/// lattice through the voxel centres of `spec`; `None` for too few points.
pub(crate) fn reconstruct(
    cloud: &Cloud,
    eyes: &[Point],
    cfg: &OccGtConfig,
    spec: &GridSpec,
) -> Option<Reconstruction> {
    let own_eyes: Vec<Point> = cloud.camera.iter().map(|&c| eyes[c as usize]).collect();
    let index = PointIndex::new(&cloud.points);
    let (normals, areas) =
        oriented_normals(&cloud.points, &index, &own_eyes, cfg.normal_neighbours);
    let c0 = spec.centre([0, 0, 0]);
    let params = PoissonParams {
        cell: cfg.poisson_cell,
        anchor: [c0.x, c0.y, c0.z],
        margin: 4,
        iterations: cfg.poisson_iterations,
        tolerance: cfg.poisson_tolerance,
    };
    Implicit::reconstruct(&cloud.points, &normals, &areas, &params).map(|implicit| Reconstruction {
        implicit,
        normals,
        index,
    })
}

/// The occupancy ground truth of one frame from its views (the cameras' images and
/// calibrations) and the known finger poses (the robot's kinematics; empty when the gripper is
/// away). With `stages`, every intermediate cloud and mesh is kept.
pub fn occupancy_gt(
    views: &[View<'_>],
    known_fingers: &[Capsule],
    cfg: &OccGtConfig,
    spec: &GridSpec,
    mut stages: Option<&mut Stages>,
) -> Result<OccGt> {
    let eyes: Vec<Point> = views.iter().map(|v| v.camera.centre()).collect();
    let raw = back_project(views)?;
    let roi = platform_and_roi(&raw, cfg);
    let (plasticine, gripper) = colour_filter(&roi, cfg);
    let mut finger_clouds = fingers(&gripper, known_fingers, cfg);
    let (plasticine, moved) = refine(&plasticine, known_fingers, cfg.dilation);
    for (f, m) in finger_clouds.iter_mut().zip(&moved) {
        f.extend(m);
    }
    let mut whole = plasticine.clone();
    // Which part each of the whole scene's samples belongs to (1 plasticine, 2 + i finger i).
    let mut owner = vec![1usize; plasticine.len()];
    for (i, f) in finger_clouds.iter().enumerate() {
        whole.extend(f);
        owner.extend(std::iter::repeat_n(2 + i, f.len()));
    }
    if let Some(s) = stages.as_deref_mut() {
        s.clouds.push(("raw".into(), as_ply(&raw)));
        s.clouds.push(("roi".into(), as_ply(&roi)));
        s.clouds
            .push(("plasticine_coloured".into(), as_ply(&plasticine)));
        s.clouds.push(("gripper_coloured".into(), as_ply(&gripper)));
        for (i, f) in finger_clouds.iter().enumerate() {
            s.clouds.push((format!("finger{i}_refined"), as_ply(f)));
        }
        s.clouds
            .push(("plasticine_refined".into(), as_ply(&plasticine)));
    }
    // The four reconstructions are independent.
    let mut jobs: Vec<&Cloud> = vec![&whole, &plasticine];
    jobs.extend(finger_clouds.iter());
    let solved: Vec<Option<Reconstruction>> = jobs
        .par_iter()
        .map(|c| reconstruct(c, &eyes, cfg, spec))
        .collect();
    let mut parts: Vec<Option<Part<'_>>> = Vec::new();
    for (&cloud, s) in jobs.iter().zip(solved) {
        parts.push(s.map(|r| {
            let Reconstruction {
                implicit,
                normals,
                index,
            } = r;
            if let Some(st) = stages.as_deref_mut() {
                let name = match parts.len() {
                    0 => "scene".to_string(),
                    1 => "plasticine".to_string(),
                    i => format!("finger{}", i - 2),
                };
                let (v, f) = implicit.mesh();
                st.meshes
                    .push((name.clone(), PointCloud::from_points(v), f));
                st.clouds.push((
                    format!("{name}_normals"),
                    PointCloud {
                        points: cloud.points.clone(),
                        colors: Some(cloud.colors.clone()),
                        normals: Some(normals),
                    },
                ));
            }
            Part {
                cloud,
                index,
                implicit,
            }
        }));
    }
    Ok(voxelise(spec, &parts, &owner, cfg))
}

/// Labels and colours every voxel of `spec` (parts: whole scene, plasticine, fingers…).
fn voxelise(
    spec: &GridSpec,
    parts: &[Option<Part<'_>>],
    owner: &[usize],
    cfg: &OccGtConfig,
) -> OccGt {
    let [nx, ny, nz] = spec.dims;
    let plane_k = spec
        .index_of(&Point::new(spec.origin.x, spec.origin.y, -0.5 * spec.voxel))
        .map(|i| i[2]);
    let inside = |part: &Option<Part<'_>>, c: &Point| {
        part.as_ref().is_some_and(|p| {
            let (lo, hi) = p.implicit.bounds();
            (0..3).all(|a| c[a] >= lo[a] && c[a] <= hi[a]) && p.implicit.contains(c)
        })
    };
    let [l, w, _] = cfg.platform;
    let results: Vec<(u8, [u8; 3])> = (0..nx * ny * nz)
        .into_par_iter()
        .map(|lin| {
            let idx = spec.unlinear(lin);
            let c = spec.centre(idx);
            // The plasticine rests on the plane: nothing of it or the fingers below z = 0.
            if c.z >= 0.0 {
                let finger = (2..parts.len()).find(|&f| inside(&parts[f], &c));
                let owner = if let Some(f) = finger {
                    Some((class::GRIPPER, f))
                } else if inside(&parts[1], &c) {
                    Some((class::PLASTICINE, 1))
                } else if inside(&parts[0], &c) {
                    // In the scene's mesh but in no part's: the class of the nearest sample.
                    let whole = parts[0].as_ref().expect("inside it");
                    let nearest = whole.index.nearest(&c).map_or(0, |n| n.index);
                    match owner.get(nearest).copied().unwrap_or(1) {
                        f if f >= 2 && parts.get(f).is_some_and(Option::is_some) => {
                            Some((class::GRIPPER, f))
                        }
                        _ => Some((class::PLASTICINE, 0)),
                    }
                } else {
                    None
                };
                if let Some((cls, part)) = owner {
                    return (cls, colour(parts[part].as_ref().expect("owner"), &c));
                }
            }
            if Some(idx[2]) == plane_k && c.x.abs() <= 0.5 * l && c.y.abs() <= 0.5 * w {
                (class::PLANE, [0; 3])
            } else {
                (class::EMPTY, [0; 3])
            }
        })
        .collect();
    let classes = results.iter().map(|r| r.0).collect();
    let rgb = results.iter().flat_map(|r| r.1).collect();
    OccGt {
        spec: *spec,
        classes,
        rgb,
    }
}

/// Mean colour of the samples nearest the six points where the rays from `c` along ±x, ±y,
/// ±z leave the part's surface.
fn colour(part: &Part<'_>, c: &Point) -> [u8; 3] {
    let step = 0.5 * part.implicit.cell();
    let (lo, hi) = part.implicit.bounds();
    let mut sum = [0u32; 3];
    let mut n = 0u32;
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            let mut d = Vector::zeros();
            d[axis] = sign;
            let mut prev = part.implicit.value(c) - part.implicit.iso;
            let mut t = 0.0;
            let hit = loop {
                t += step;
                let q = c + d * t;
                if (0..3).any(|a| q[a] < lo[a] || q[a] > hi[a]) {
                    break None;
                }
                let v = part.implicit.value(&q) - part.implicit.iso;
                if v <= 0.0 {
                    // Linear interpolation of the crossing between the last two samples.
                    let f = prev / (prev - v).max(1e-30);
                    break Some(c + d * (t - step + f * step));
                }
                prev = v;
            };
            if let Some(q) = hit
                && let Some(nb) = part.index.nearest(&q)
            {
                let col = part.cloud.colors[nb.index];
                for ch in 0..3 {
                    sum[ch] += col[ch] as u32;
                }
                n += 1;
            }
        }
    }
    if n == 0 {
        // Inside, but no ray left the surface within the grid: the nearest sample's colour.
        return part
            .index
            .nearest(c)
            .map_or([0; 3], |nb| part.cloud.colors[nb.index]);
    }
    sum.map(|s| ((s + n / 2) / n) as u8)
}
