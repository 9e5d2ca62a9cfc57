//! The renderer against analytic geometry: a particle sphere and box, a capsule, a grooved slab
//! against its own mesh and the oracle, and the bottom cameras' view through the plane. The
//! cameras are the tabletop scene's (`configs/tabletop.toml`).

use std::ops::ControlFlow;
use std::path::Path;

use clayform_geom::{Camera, GridSpec, Point, PointIndex};
use clayform_render::{
    Finger, Label, RawView, RenderSetup, Renderer, RgbdView, SceneState, Surface, class,
    occupancy_oracle,
};
use clayform_sim::{Scene, Simulator};

const TABLETOP: &str = include_str!("../../../configs/tabletop.toml");

fn renderer(res: [u32; 2]) -> Renderer {
    let setup = RenderSetup::from_toml(TABLETOP, Path::new("configs/tabletop.toml")).unwrap();
    assert_eq!(setup.cameras.len(), 6);
    let cams = setup.cameras_at(Some(res)).unwrap();
    Renderer::new(setup.render.clone(), cams)
}

/// Lattice points of spacing `s` with centres inside `keep`.
fn lattice(lo: [f64; 3], hi: [f64; 3], s: f64, keep: impl Fn(&Point) -> bool) -> Vec<Point> {
    let grid = GridSpec::covering(lo, hi, s).unwrap();
    grid.centres().filter(|p| keep(p)).collect()
}

/// World points behind every pixel showing `label`, with their pixel.
fn back_project(cam: &Camera, view: &RawView, label: Label) -> Vec<(usize, Point)> {
    let w = view.width as usize;
    (0..view.depth.len())
        .filter(|&k| view.label[k] == label)
        .map(|k| {
            let (u, v) = ((k % w) as f64, (k / w) as f64);
            (k, cam.back_project(u, v, view.depth[k] as f64))
        })
        .collect()
}

/// Exact and sensor images of the plasticine `surf` in `color` from the tabletop cameras.
fn views(surf: &Surface, color: [u8; 3]) -> (Renderer, Vec<RawView>, Vec<RgbdView>) {
    let rend = renderer([320, 240]);
    let state = SceneState {
        surface: surf,
        color,
        fingers: &[],
    };
    let raws = rend.render_raw(&state);
    let sensors = rend.render(&state, None);
    (rend, raws, sensors)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn particle_sphere_renders_with_analytic_depth() {
    let (c, r, s) = (Point::new(0.005, -0.01, 0.03), 0.02, 0.0012);
    let pts = lattice([-0.02, -0.035, 0.005], [0.03, 0.015, 0.055], s, |p| {
        (p - c).norm() < r
    });
    let vol = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3) / pts.len() as f64;
    let surf = Surface::from_particles(&pts, vol, 0.001);
    let (rend, raws, sensors) = views(&surf, [40, 90, 210]);
    for ((nc, raw), sensor) in rend.cameras().iter().zip(&raws).zip(&sensors) {
        let cam = &nc.camera;
        let pts = back_project(cam, raw, Label::Plasticine);
        assert!(pts.len() > 300, "{}: {} pixels", nc.name, pts.len());
        let err: Vec<f64> = pts
            .iter()
            .map(|(_, p)| ((p - c).norm() - r).abs())
            .collect();
        let (med, max) = (median(err.clone()), err.iter().cloned().fold(0.0, f64::max));
        assert!(
            med < 0.2e-3 && max < 0.8e-3,
            "{}: median {med}, max {max}",
            nc.name
        );
        // The sensor's millimetres: still on the sphere.
        let w = raw.width as usize;
        let mm: Vec<f64> = pts
            .iter()
            .map(|&(k, _)| {
                let d = sensor.depth.data[k] as f64 / 1000.0;
                let p = cam.back_project((k % w) as f64, (k / w) as f64, d);
                ((p - c).norm() - r).abs()
            })
            .collect();
        assert!(median(mm) < 0.5e-3);
        // Silhouette: rays passing well inside the sphere hit it, rays well outside do not.
        for k in 0..raw.depth.len() {
            let (o, d) = cam.ray((k % w) as f64, (k / w) as f64);
            let miss = ((c - o) - d * (c - o).dot(&d)).norm();
            if miss < r - 0.7e-3 {
                assert_eq!(raw.label[k], Label::Plasticine, "{} pixel {k}", nc.name);
            } else if miss > r + 0.7e-3 {
                assert_ne!(raw.label[k], Label::Plasticine, "{} pixel {k}", nc.name);
            }
        }
    }
}

#[test]
fn capsule_fingers_are_exact() {
    let surf = Surface::from_particles(&[], 1e-9, 0.001);
    let fingers = [
        Finger::vertical([0.03, 0.01, 0.08], 0.0075, 0.15),
        Finger::vertical([-0.02, -0.01, 0.08], 0.0075, 0.15),
    ];
    let rend = renderer([320, 240]);
    let raws = rend.render_raw(&SceneState {
        surface: &surf,
        color: [0; 3],
        fingers: &fingers,
    });
    for (nc, raw) in rend.cameras().iter().zip(&raws) {
        let pts = back_project(&nc.camera, raw, Label::Finger);
        assert!(pts.len() > 100, "{}: {}", nc.name, pts.len());
        for (_, p) in pts {
            let gap = fingers
                .iter()
                .map(|f| {
                    let ba = f.b - f.a;
                    let h = ((p - f.a).dot(&ba) / ba.norm_squared()).clamp(0.0, 1.0);
                    ((p - (f.a + ba * h)).norm() - f.radius).abs()
                })
                .fold(f64::INFINITY, f64::min);
            assert!(gap < 2e-5, "{}: {gap}", nc.name);
        }
    }
}

#[test]
fn bottom_cameras_see_the_underside_through_the_plane() {
    let s = 0.0015;
    let pts = lattice([-0.03, -0.03, 0.0], [0.03, 0.03, 0.021], s, |_| true);
    let surf = Surface::from_particles(&pts, s * s * s, 0.001);
    let rend = renderer([320, 240]);
    let state = SceneState {
        surface: &surf,
        color: [40, 90, 210],
        fingers: &[],
    };
    let raws = rend.render_raw(&state);
    let empty = Surface::from_particles(&[], 1e-9, 0.001);
    let bare = rend.render_raw(&SceneState {
        surface: &empty,
        color: [0; 3],
        fingers: &[],
    });
    let mut bottoms = 0;
    for ((nc, raw), bare) in rend.cameras().iter().zip(&raws).zip(&bare) {
        let cam = &nc.camera;
        let pts = back_project(cam, raw, Label::Plasticine);
        if cam.centre().z < 0.0 {
            bottoms += 1;
            // What they see of the box is its bottom face, z = 0, through the acrylic.
            let face: Vec<&(usize, Point)> = pts
                .iter()
                .filter(|(_, p)| p.x.abs() < 0.025 && p.y.abs() < 0.025)
                .collect();
            assert!(face.len() > 1000, "{}: {}", nc.name, face.len());
            let err: Vec<f64> = face.iter().map(|(_, p)| p.z.abs()).collect();
            assert!(median(err) < 0.2e-3, "{}", nc.name);
            // Nothing above the bottom face inside the footprint: that is inside the box.
            let hidden = |p: &Point| p.x.abs() < 0.025 && p.y.abs() < 0.025 && p.z > 0.004;
            assert!(
                !pts.iter().any(|(_, p)| hidden(p)),
                "{} sees through",
                nc.name
            );
            // The acrylic tints the view but hides nothing: those pixels are bluish, not the room.
            for (k, _) in face {
                let px = &raw.rgb[k * 3..k * 3 + 3];
                assert!(px[2] > px[0] && px[2] > px[1], "{}: {px:?}", nc.name);
                assert_ne!(px, &bare.rgb[k * 3..k * 3 + 3]);
            }
        } else {
            // The top face at z = 21 mm, where it is flat.
            let top: Vec<f64> = pts
                .iter()
                .filter(|(_, p)| p.x.abs() < 0.025 && p.y.abs() < 0.025 && p.z > 0.015)
                .map(|(_, p)| (p.z - 0.021).abs())
                .collect();
            assert!(top.len() > 500 && median(top) < 0.2e-3, "{}", nc.name);
        }
        // The acrylic is invisible to depth: without the box the bottom cameras' rays reach
        // the frame or nothing.
        assert!(bare.label.iter().all(|&l| l != Label::Plasticine));
    }
    assert_eq!(bottoms, 2);
}

/// Closest distance from `p` to the triangle `abc` (Ericson, Real-Time Collision Detection 5.1.5).
fn point_triangle(p: Point, a: Point, b: Point, c: Point) -> f64 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (p - a).norm();
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (p - b).norm();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return (p - (a + ab * (d1 / (d1 - d3)))).norm();
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (p - c).norm();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return (p - (a + ac * (d2 / (d2 - d6)))).norm();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (p - (b + (c - b) * w)).norm();
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    (p - (a + ab * v + ac * w)).norm()
}

#[test]
fn depth_lands_on_the_surface_and_the_oracle() {
    // A slab with a groove across its top, as a grip leaves it.
    let s = 0.0015;
    let pts = lattice([-0.035, -0.035, 0.0], [0.035, 0.035, 0.0255], s, |p| {
        !(p.x.abs() < 0.008 && p.z > 0.012)
    });
    let surf = Surface::from_particles(&pts, s * s * s, 0.001);
    lands_on_surface_and_oracle(&surf, &[]);
}

#[test]
fn a_simulated_grip_lands_on_its_surface_and_oracle() {
    // The tabletop slab 25 frames into its standard grip: fingers pressed in, material bulging.
    let scene = Scene::from_toml(TABLETOP, Path::new("configs/tabletop.toml")).unwrap();
    let mut sim = Simulator::new(scene.clone());
    let mut frames = 0;
    let run = sim.execute_grip(&scene.standard_grip(), 0, &mut |_| {
        frames += 1;
        if frames < 25 {
            ControlFlow::Continue(())
        } else {
            ControlFlow::Break(())
        }
    });
    assert!(run.unwrap().is_break());
    let o = &scene.object;
    let vol = o.shape.area() * o.shape.height() / o.particles as f64;
    let surf = Surface::from_particles(&sim.particles(), vol, 0.001);
    let log = sim.finger_log().last().unwrap();
    let f = &scene.fingers;
    let fingers: Vec<Finger> = [log.left, log.right]
        .into_iter()
        .flatten()
        .map(|c| Finger::vertical(c, f.radius, f.length))
        .collect();
    assert_eq!(fingers.len(), 2);
    lands_on_surface_and_oracle(&surf, &fingers);
}

/// Noise-free depth (whole millimetres) of the plasticine, back-projected by every camera, lies
/// on the renderer's mesh (median < 0.5 mm) and within one voxel of an oracle plasticine voxel;
/// finger pixels within one voxel of an oracle gripper voxel.
fn lands_on_surface_and_oracle(surf: &Surface, fingers: &[Finger]) {
    let mesh = &surf.mesh;
    let v = |i: u32| {
        let p = mesh.positions[i as usize];
        Point::new(p[0] as f64, p[1] as f64, p[2] as f64)
    };
    let centroids: Vec<Point> = mesh
        .triangles
        .iter()
        .map(|t| Point::from((v(t[0]).coords + v(t[1]).coords + v(t[2]).coords) / 3.0))
        .collect();
    let index = PointIndex::new(&centroids);
    let spec = GridSpec::occupancy();
    let occ = occupancy_oracle(&spec, surf, fingers, [0.4, 0.4]);
    let near = |p: &Point, class: u8| {
        let c = spec.cell_of(p);
        (-1..=1).any(|di| {
            (-1..=1).any(|dj| {
                (-1..=1).any(|dk| {
                    let q = [c[0] + di, c[1] + dj, c[2] + dk];
                    q.iter()
                        .zip(spec.dims)
                        .all(|(&x, n)| x >= 0 && (x as usize) < n)
                        && *occ.get(q.map(|x| x as usize)) == class
                })
            })
        })
    };
    let rend = renderer([320, 240]);
    let state = SceneState {
        surface: surf,
        color: [235, 120, 170],
        fingers,
    };
    let raws = rend.render_raw(&state);
    let sensors = rend.render(&state, None);
    for ((nc, raw), sensor) in rend.cameras().iter().zip(&raws).zip(&sensors) {
        let cam = &nc.camera;
        let w = raw.width as usize;
        let mut err = Vec::new();
        let (mut outside, mut n, mut finger_off, mut nf) = (0, 0, 0, 0);
        for k in 0..raw.depth.len() {
            if sensor.depth.data[k] == 0 {
                continue;
            }
            let d = sensor.depth.data[k] as f64 / 1000.0;
            let p = cam.back_project((k % w) as f64, (k / w) as f64, d);
            match raw.label[k] {
                Label::Plasticine => {
                    let dist = index
                        .k_nearest(&p, 12)
                        .iter()
                        .map(|nb| {
                            let t = mesh.triangles[nb.index];
                            point_triangle(p, v(t[0]), v(t[1]), v(t[2]))
                        })
                        .fold(f64::INFINITY, f64::min);
                    err.push(dist);
                    outside += !near(&p, class::PLASTICINE) as usize;
                    n += 1;
                }
                // Within the occupancy grid's height.
                Label::Finger if p.z < 0.068 => {
                    finger_off += !near(&p, class::GRIPPER) as usize;
                    nf += 1;
                }
                _ => {}
            }
        }
        assert!(n > 1000, "{}: {n}", nc.name);
        let med = median(err);
        assert!(med < 0.5e-3, "{}: median {med}", nc.name);
        assert_eq!(
            outside, 0,
            "{}: {outside} of {n} points off the oracle",
            nc.name
        );
        assert_eq!(
            finger_off, 0,
            "{}: {finger_off} of {nf} finger points off the oracle",
            nc.name
        );
        if !fingers.is_empty() {
            assert!(nf > 50, "{}: {nf}", nc.name);
        }
    }
}
