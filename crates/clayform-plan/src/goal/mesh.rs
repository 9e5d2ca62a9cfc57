//! Closed triangle meshes as goals: scaled to the object's volume, filled by ray parity.

use clayform_geom::{Point, farthest_points};

use super::{Goal, LATTICE, Placement, check_height};
use crate::{PlanError, Result};

/// A closed triangle mesh as a goal: scaled uniformly to hold `volume`, standing on the plane
/// (its lowest point at z = 0) with its bounding box centred on `place.centre`, the lattice
/// inside it sampled to `k` points. `place.size` is the widest footprint accepted. Returns the
/// goal and its footprint's longer side (m).
///
/// The inside is found by ray parity along z (each lattice column crosses the surface an even
/// number of times), so the mesh must be watertight: every edge shared by exactly two faces.
pub fn mesh(
    vertices: &[Point],
    faces: &[[u32; 3]],
    place: Placement,
    volume: f64,
    k: usize,
) -> Result<(Goal, f64)> {
    let bad = |m: String| Err(PlanError::Input(m));
    if let Some(f) = faces
        .iter()
        .find(|f| f.iter().any(|&i| i as usize >= vertices.len()))
    {
        return bad(format!(
            "face {f:?} indexes past the {} vertices",
            vertices.len()
        ));
    }
    // Watertight: every undirected edge in exactly two faces.
    let mut edges = std::collections::HashMap::<(u32, u32), u32>::new();
    for f in faces {
        for (a, b) in [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])] {
            *edges.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    let open = edges.values().filter(|&&n| n != 2).count();
    if open > 0 {
        return bad(format!(
            "the mesh is not closed ({open} of {} edges are not shared by exactly two faces); a goal needs a watertight mesh",
            edges.len()
        ));
    }
    // Signed volume by the divergence theorem; its sign only says which way the faces wind.
    let v = |i: u32| vertices[i as usize].coords;
    let signed: f64 = faces
        .iter()
        .map(|f| v(f[0]).dot(&v(f[1]).cross(&v(f[2]))) / 6.0)
        .sum();
    let (lo, hi) = clayform_geom::math::bounds(vertices);
    // Relative to the bounding box's diagonal cubed, so rounding in a flat mesh counts as none.
    let diagonal = (0..3).map(|a| (hi[a] - lo[a]).powi(2)).sum::<f64>().sqrt();
    if !signed.is_finite() || signed.abs() <= 1e-9 * diagonal.powi(3) {
        return bad("the mesh encloses no volume".into());
    }
    let scale = (volume / signed.abs()).cbrt();
    let shift = [
        place.centre[0] - scale * 0.5 * (lo[0] + hi[0]),
        place.centre[1] - scale * 0.5 * (lo[1] + hi[1]),
        -scale * lo[2],
    ];
    let at = |p: &Point| -> [f64; 3] { std::array::from_fn(|a| scale * p[a] + shift[a]) };
    let size = scale * (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let height = scale * (hi[2] - lo[2]);
    if size > place.size {
        return bad(format!(
            "at the object's volume ({:.1} cm³) the mesh is {:.0} mm across, wider than the {:.0} mm workspace",
            volume * 1e6,
            size * 1e3,
            place.size * 1e3
        ));
    }
    check_height(height, place.max_height, volume)?;
    // Lattice columns (x, y) at cell centres over the footprint; every triangle adds its
    // crossing heights to the columns under it.
    let x0 = place.centre[0] - scale * 0.5 * (hi[0] - lo[0]);
    let y0 = place.centre[1] - scale * 0.5 * (hi[1] - lo[1]);
    let nx = ((scale * (hi[0] - lo[0])) / LATTICE).ceil().max(1.0) as usize;
    let ny = ((scale * (hi[1] - lo[1])) / LATTICE).ceil().max(1.0) as usize;
    // A tiny irrational offset keeps the rays off the edges and vertices of meshes built on a
    // grid, where a crossing could otherwise count twice or not at all.
    let cx = |i: usize| x0 + (i as f64 + 0.5) * LATTICE + LATTICE * 1.234_567e-4;
    let cy = |j: usize| y0 + (j as f64 + 0.5) * LATTICE + LATTICE * 7.654_321e-5;
    let mut crossings: Vec<Vec<f64>> = vec![Vec::new(); nx * ny];
    for f in faces {
        let [a, b, c] = [
            at(&vertices[f[0] as usize]),
            at(&vertices[f[1] as usize]),
            at(&vertices[f[2] as usize]),
        ];
        let det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
        if det.abs() < 1e-18 {
            continue; // seen edge-on from above: no ray crosses it
        }
        let (fx0, fx1) = (a[0].min(b[0]).min(c[0]), a[0].max(b[0]).max(c[0]));
        let (fy0, fy1) = (a[1].min(b[1]).min(c[1]), a[1].max(b[1]).max(c[1]));
        let i0 = (((fx0 - x0) / LATTICE - 0.5).floor().max(0.0)) as usize;
        let i1 = ((((fx1 - x0) / LATTICE - 0.5).ceil()) as usize).min(nx - 1);
        let j0 = (((fy0 - y0) / LATTICE - 0.5).floor().max(0.0)) as usize;
        let j1 = ((((fy1 - y0) / LATTICE - 0.5).ceil()) as usize).min(ny - 1);
        for i in i0..=i1 {
            for j in j0..=j1 {
                let (px, py) = (cx(i), cy(j));
                let u = ((px - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (py - a[1])) / det;
                let w = ((b[0] - a[0]) * (py - a[1]) - (px - a[0]) * (b[1] - a[1])) / det;
                if u >= 0.0 && w >= 0.0 && u + w <= 1.0 {
                    crossings[i * ny + j].push(a[2] + u * (b[2] - a[2]) + w * (c[2] - a[2]));
                }
            }
        }
    }
    let nz = (height / LATTICE).ceil().max(1.0) as usize;
    let dz = height / nz as f64;
    let mut dense = Vec::new();
    for i in 0..nx {
        for j in 0..ny {
            let zs = &mut crossings[i * ny + j];
            zs.sort_by(f64::total_cmp);
            for pair in zs.chunks_exact(2) {
                for l in 0..nz {
                    let z = (l as f64 + 0.5) * dz;
                    if z > pair[0] && z < pair[1] {
                        dense.push(Point::new(cx(i), cy(j), z));
                    }
                }
            }
        }
    }
    if dense.len() < k {
        return bad(format!(
            "only {} lattice points inside the mesh for a {k}-point goal",
            dense.len()
        ));
    }
    let points = farthest_points(&dense, k)?;
    Ok((
        Goal {
            points,
            height,
            solid: dense,
        },
        size,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An axis-aligned box as 12 outward-wound triangles (`flip`: wound inward).
    fn cuboid(lo: [f64; 3], hi: [f64; 3], base: u32, flip: bool) -> (Vec<Point>, Vec<[u32; 3]>) {
        let v: Vec<Point> = (0..8)
            .map(|i| {
                Point::new(
                    if i & 1 == 0 { lo[0] } else { hi[0] },
                    if i & 2 == 0 { lo[1] } else { hi[1] },
                    if i & 4 == 0 { lo[2] } else { hi[2] },
                )
            })
            .collect();
        let quads = [
            [0, 2, 3, 1], // z = lo
            [4, 5, 7, 6], // z = hi
            [0, 1, 5, 4], // y = lo
            [2, 6, 7, 3], // y = hi
            [0, 4, 6, 2], // x = lo
            [1, 3, 7, 5], // x = hi
        ];
        let mut f = Vec::new();
        for q in quads {
            let [a, b, c, d] = q.map(|i: u32| i + base);
            if flip {
                f.push([a, c, b]);
                f.push([a, d, c]);
            } else {
                f.push([a, b, c]);
                f.push([a, c, d]);
            }
        }
        (v, f)
    }

    fn place() -> Placement {
        Placement {
            size: 0.19,
            centre: [0.01, -0.02],
            max_height: 0.06,
        }
    }

    /// The tabletop slab's volume (70 × 70 × 25 mm).
    const VOLUME: f64 = 0.07 * 0.07 * 0.025;

    use clayform_geom::math::bounds;

    #[test]
    fn a_cube_becomes_the_cube_of_the_objects_volume() {
        // Any size and place in the file: the goal is the cube of side ∛V on the plane.
        let (v, f) = cuboid([3.0, 4.0, -1.0], [5.0, 6.0, 1.0], 0, false);
        let (goal, size) = mesh(&v, &f, place(), VOLUME, 300).unwrap();
        let side = VOLUME.cbrt();
        assert!((size - side).abs() < 1e-12 && (goal.height - side).abs() < 1e-12);
        let (lo, hi) = bounds(&goal.points);
        let c = place().centre;
        // FPS keeps the lattice's extreme points: within half a lattice cell of the faces.
        for (a, centre) in [(0, c[0]), (1, c[1])] {
            assert!((lo[a] - (centre - side / 2.0)).abs() < LATTICE, "{lo:?}");
            assert!((hi[a] - (centre + side / 2.0)).abs() < LATTICE, "{hi:?}");
        }
        assert!(
            lo[2].abs() < LATTICE && (hi[2] - side).abs() < LATTICE,
            "{lo:?} {hi:?}"
        );
        // Winding the faces inward changes nothing.
        let (v2, f2) = cuboid([3.0, 4.0, -1.0], [5.0, 6.0, 1.0], 0, true);
        assert_eq!(mesh(&v2, &f2, place(), VOLUME, 300).unwrap().0, goal);
    }

    #[test]
    fn a_hollow_box_has_no_points_in_its_cavity() {
        // An outer box and an inward-wound inner one: a shell, its volume outer − inner.
        let (mut v, mut f) = cuboid([-1.0, -1.0, 0.0], [1.0, 1.0, 2.0], 0, false);
        let (vi, fi) = cuboid([-0.5, -0.5, 0.5], [0.5, 0.5, 1.5], 8, true);
        v.extend(vi);
        f.extend(fi);
        let (goal, size) = mesh(&v, &f, place(), VOLUME, 300).unwrap();
        // Shell volume 8 − 1 = 7 file units³.
        let unit = (VOLUME / 7.0).cbrt();
        assert!((size - 2.0 * unit).abs() < 1e-12);
        let c = place().centre;
        for p in &goal.points {
            let inside_cavity = (p.x - c[0]).abs() < 0.5 * unit - LATTICE
                && (p.y - c[1]).abs() < 0.5 * unit - LATTICE
                && p.z > 0.5 * unit + LATTICE
                && p.z < 1.5 * unit - LATTICE;
            assert!(!inside_cavity, "{p:?} in the cavity");
        }
    }

    #[test]
    fn meshes_that_are_no_goal_are_refused() {
        let (v, mut f) = cuboid([0.0; 3], [1.0; 3], 0, false);
        let e = mesh(&v, &f[..11], place(), VOLUME, 300).unwrap_err();
        assert!(e.to_string().contains("not closed"), "{e}");
        f[0] = [0, 1, 99];
        let e = mesh(&v, &f, place(), VOLUME, 300).unwrap_err();
        assert!(e.to_string().contains("past the 8 vertices"), "{e}");
        // Closed but flat: a tetrahedron squashed into a plane.
        let flat = [
            Point::new(0.0, 0.0, 0.0),
            Point::new(1.0, 0.0, 0.0),
            Point::new(0.0, 1.0, 0.0),
            Point::new(1.0, 1.0, 0.0),
        ];
        let tet = [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]];
        let e = mesh(&flat, &tet, place(), VOLUME, 300).unwrap_err();
        assert!(e.to_string().contains("encloses no volume"), "{e}");
        // A thin plate 100 × 100 × 1: at the object's volume far wider than the workspace.
        let (v, f) = cuboid([0.0; 3], [100.0, 100.0, 1.0], 0, false);
        let e = mesh(&v, &f, place(), VOLUME, 300).unwrap_err();
        assert!(
            e.to_string().contains("wider than the 190 mm workspace"),
            "{e}"
        );
        // A needle: taller than the occupancy grid holds.
        let (v, f) = cuboid([0.0; 3], [1.0, 1.0, 100.0], 0, false);
        let e = mesh(&v, &f, place(), VOLUME, 300).unwrap_err();
        assert!(e.to_string().contains("too small for the object"), "{e}");
    }
}
