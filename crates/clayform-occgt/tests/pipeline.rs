//! The whole pipeline on analytic scenes rendered by `clayform-render` with the tabletop
//! cameras: a sphere of plasticine seen by six cameras reconstructs within one voxel of the
//! oracle; a slab with both fingers pressed in keeps plasticine and gripper apart; bad views are
//! refused.

use std::path::Path;

use clayform_geom::io::png::{DepthImage, RgbImage};
use clayform_geom::{Capsule, GridSpec, Point};
use clayform_occgt::iou::score;
use clayform_occgt::{OccGtConfig, Stages, View, class, occupancy_gt};
use clayform_render::{RenderSetup, Renderer, RgbdView, SceneState, Surface, occupancy_oracle};

const TABLETOP: &str = include_str!("../../../configs/tabletop.toml");

fn lattice(lo: [f64; 3], hi: [f64; 3], s: f64, keep: impl Fn(&Point) -> bool) -> Vec<Point> {
    let grid = GridSpec::covering(lo, hi, s).unwrap();
    grid.centres().filter(|p| keep(p)).collect()
}

struct Rendered {
    renderer: Renderer,
    views: Vec<RgbdView>,
    oracle: Vec<u8>,
}

fn render(pts: &[Point], vol: f64, fingers: &[Capsule], noise: bool) -> Rendered {
    let setup = RenderSetup::from_toml(TABLETOP, Path::new("configs/tabletop.toml")).unwrap();
    let renderer = Renderer::new(
        setup.render.clone(),
        setup.cameras_at(Some([320, 240])).unwrap(),
    );
    let surface = Surface::from_particles(pts, vol, 0.001);
    let state = SceneState {
        surface: &surface,
        color: [40, 90, 210],
        fingers,
    };
    let seeds = [11, 12, 13, 14, 15, 16];
    let views = renderer.render(&state, noise.then_some(&seeds[..]));
    let oracle = occupancy_oracle(&GridSpec::occupancy(), &surface, fingers, [0.4, 0.4]).data;
    Rendered {
        renderer,
        views,
        oracle,
    }
}

fn run(r: &Rendered, cams: &[usize], fingers: &[Capsule]) -> clayform_occgt::OccGt {
    let cfg = OccGtConfig::from_toml(TABLETOP, Path::new("configs/tabletop.toml")).unwrap();
    let views: Vec<View<'_>> = cams
        .iter()
        .map(|&c| View {
            camera: &r.renderer.cameras()[c].camera,
            rgb: &r.views[c].rgb,
            depth: &r.views[c].depth,
        })
        .collect();
    occupancy_gt(&views, fingers, &cfg, &GridSpec::occupancy(), None).unwrap()
}

/// Every voxel of class `c` in `a` lies within one voxel (26-neighbourhood) of one in `b`.
fn within_one_voxel(a: &[u8], b: &[u8], c: u8) -> usize {
    let spec = GridSpec::occupancy();
    let [nx, ny, nz] = spec.dims;
    let mut off = 0;
    for (l, &v) in a.iter().enumerate() {
        if v != c {
            continue;
        }
        let [i, j, k] = spec.unlinear(l);
        let hit = (-1i64..=1).any(|di| {
            (-1i64..=1).any(|dj| {
                (-1i64..=1).any(|dk| {
                    let (x, y, z) = (i as i64 + di, j as i64 + dj, k as i64 + dk);
                    x >= 0
                        && y >= 0
                        && z >= 0
                        && (x as usize) < nx
                        && (y as usize) < ny
                        && (z as usize) < nz
                        && b[spec.linear([x as usize, y as usize, z as usize])] == c
                })
            })
        });
        off += !hit as usize;
    }
    off
}

#[test]
fn a_sphere_seen_by_six_cameras_reconstructs_within_one_voxel() {
    let (c, r, s) = (Point::new(0.004, -0.006, 0.021), 0.02, 0.0012);
    let pts = lattice([-0.02, -0.03, 0.0], [0.03, 0.02, 0.045], s, |p| {
        (p - c).norm() < r && p.z > 0.001
    });
    let vol = s * s * s;
    let rendered = render(&pts, vol, &[], true);
    let gt = run(&rendered, &[0, 1, 2, 3, 4, 5], &[]);
    assert_eq!(
        within_one_voxel(&gt.classes, &rendered.oracle, class::PLASTICINE),
        0
    );
    assert_eq!(
        within_one_voxel(&rendered.oracle, &gt.classes, class::PLASTICINE),
        0
    );
    let sc = score(&gt.classes, &rendered.oracle);
    assert!(sc.plasticine.unwrap() > 0.9, "{sc:?}");
    assert_eq!(sc.gripper, None);
    // The voxels' colours are the plasticine's, shaded.
    let blue = (0..gt.classes.len())
        .filter(|&l| gt.classes[l] == class::PLASTICINE)
        .all(|l| {
            let [r, g, b] = [gt.rgb[3 * l], gt.rgb[3 * l + 1], gt.rgb[3 * l + 2]];
            b > r && b > g
        });
    assert!(blue);
}

#[test]
fn fingers_pressed_into_a_slab_stay_apart_and_bottom_views_matter() {
    let fingers = [
        Capsule::vertical([0.026, 0.0, 0.083], 0.0075, 0.15),
        Capsule::vertical([-0.026, 0.0, 0.083], 0.0075, 0.15),
    ];
    let s = 0.0015;
    let pts = lattice([-0.035, -0.035, 0.0], [0.035, 0.035, 0.0255], s, |p| {
        !fingers
            .iter()
            .any(|f| f.axis_distance(p) < f.radius + 0.0005)
    });
    let rendered = render(&pts, s * s * s, &fingers, true);
    let six = run(&rendered, &[0, 1, 2, 3, 4, 5], &fingers);
    let sc = score(&six.classes, &rendered.oracle);
    assert!(sc.plasticine.unwrap() > 0.9, "{sc:?}");
    // The finger tips buried in the slab are seen by no camera; Poisson closes them.
    assert!(sc.gripper.unwrap() > 0.75, "{sc:?}");
    assert!(sc.plane.unwrap() > 0.98, "{sc:?}");
    let four = run(&rendered, &[0, 1, 2, 3], &fingers);
    let s4 = score(&four.classes, &rendered.oracle);
    assert!(
        s4.plasticine.unwrap() < sc.plasticine.unwrap(),
        "{s4:?} vs {sc:?}"
    );
}

#[test]
fn debug_stages_and_bad_views() {
    let pts = lattice([-0.01; 3], [0.01, 0.01, 0.02], 0.0015, |p| p.z > 0.0);
    let r = render(&pts, 0.0015f64.powi(3), &[], false);
    let cfg = OccGtConfig::default();
    let spec = GridSpec::occupancy();
    let cam = |c: usize| &r.renderer.cameras()[c].camera;
    let mut stages = Stages::default();
    let views: Vec<View<'_>> = (0..6)
        .map(|c| View {
            camera: cam(c),
            rgb: &r.views[c].rgb,
            depth: &r.views[c].depth,
        })
        .collect();
    occupancy_gt(&views, &[], &cfg, &spec, Some(&mut stages)).unwrap();
    let names: Vec<&str> = stages.clouds.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        &names[..4],
        ["raw", "roi", "plasticine_coloured", "gripper_coloured"]
    );
    assert!(
        stages
            .meshes
            .iter()
            .any(|(n, _, f)| n == "plasticine" && !f.is_empty())
    );
    // Images of another size than the calibration.
    let small = RgbImage {
        width: 160,
        height: 120,
        data: vec![0; 160 * 120 * 3],
    };
    let bad = [View {
        camera: cam(0),
        rgb: &small,
        depth: &r.views[0].depth,
    }];
    let e = occupancy_gt(&bad, &[], &cfg, &spec, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("camera 0") && e.contains("160×120"), "{e}");
    // A camera that sees nothing.
    let dark = DepthImage {
        width: 320,
        height: 240,
        data: vec![0; 320 * 240],
    };
    let bad = [
        views[0],
        View {
            camera: cam(1),
            rgb: &r.views[1].rgb,
            depth: &dark,
        },
    ];
    let e = occupancy_gt(&bad, &[], &cfg, &spec, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("camera 1") && e.contains("sees nothing"), "{e}");
}
