//! Scene files: the checked-in ones load; bad ones give one-line errors naming the key.

mod common;

use std::path::Path;

use clayform_sim::{Grip, Scene, SimError};

fn load(text: &str) -> Result<Scene, SimError> {
    Scene::from_toml(text, Path::new("bad.toml"))
}

fn robocraft_text() -> String {
    std::fs::read_to_string(common::config("robocraft.toml")).unwrap()
}

fn error_of(text: &str) -> String {
    let e = load(text).unwrap_err().to_string();
    assert!(!e.contains('\n'), "not one line: {e}");
    assert!(e.starts_with("bad.toml: "), "{e}");
    e
}

#[test]
fn checked_in_scenes_load_with_the_documented_numbers() {
    let r = common::robocraft();
    assert!((r.cfl() - 0.477).abs() < 1e-3);
    assert!((r.material.yield_stress / r.lame().mu as f64 - 0.096).abs() < 1e-3);
    assert_eq!(r.object.particles, 20_000);
    assert_eq!(r.floor_z(), 0.0);
    let t = common::tabletop();
    let yield_strain = t.material.yield_stress / t.lame().mu as f64;
    assert!((yield_strain - 0.096).abs() < 1e-3, "{yield_strain}");
    assert!((t.cfl() - 0.45).abs() < 0.03, "{}", t.cfl());
    let substeps = (t.grip.closing_frames + t.grip.opening_frames) * t.time.substeps_per_frame;
    assert!((700..=900).contains(&substeps));
    assert!(t.floor_z().abs() < 1e-12);
}

#[test]
fn unknown_keys_are_named() {
    let e = error_of(&robocraft_text().replace("[time]", "[time]\nsubsteps = 3"));
    assert!(e.contains("substeps"), "{e}");
    let e = error_of(&robocraft_text().replace("seed = 0", "seed = 0\nwobble = 1"));
    assert!(e.contains("wobble"), "{e}");
    let e = error_of(&robocraft_text().replace(
        "size = [0.25, 0.25, 0.2]",
        "size = [0.25, 0.25, 0.2]\nradius = 0.1",
    ));
    assert!(e.contains("object.radius"), "{e}");
}

#[test]
fn out_of_range_values_are_named() {
    let e = error_of(
        &robocraft_text().replace("size = [0.25, 0.25, 0.2]", "size = [0.25, -0.25, 0.2]"),
    );
    assert!(e.contains("object.size") && e.contains("positive"), "{e}");
    let e = error_of(&robocraft_text().replace("dt = 1e-4", "dt = 5e-4"));
    assert!(e.contains("time.dt") && e.contains("CFL"), "{e}");
    let e = error_of(&robocraft_text().replace("center = [0.0, 0.0]", "center = [0.4, 0.0]"));
    assert!(e.contains("object.center") && e.contains("domain"), "{e}");
    let e = error_of(&robocraft_text().replace("poisson_ratio = 0.2", "poisson_ratio = 0.5"));
    assert!(e.contains("material.poisson_ratio"), "{e}");
    let e = error_of(&robocraft_text().replace("particles = 20000", "particles = 2000"));
    assert!(
        e.contains("object.particles") && e.contains("per cell"),
        "{e}"
    );
    let e = error_of(&robocraft_text().replace("color = \"blue\"", "color = \"mauve\""));
    assert!(e.contains("material.color"), "{e}");
    let e = error_of("name = 3");
    assert!(e.contains("line 1"), "{e}");
}

#[test]
fn other_shapes_load() {
    let base = robocraft_text();
    for (shape, keys) in [
        ("cylinder", "radius = 0.12\nheight = 0.2"),
        ("circle", "radius = 0.12\nheight = 0.2"),
        ("triangle", "side = 0.3\nheight = 0.2"),
        (
            "polygon",
            "vertices = [[-0.1, -0.1], [0.12, -0.08], [0.05, 0.0], [0.1, 0.1], [-0.1, 0.1]]\nheight = 0.2",
        ),
    ] {
        let text = base
            .replace("shape = \"box\"", &format!("shape = \"{shape}\""))
            .replace("size = [0.25, 0.25, 0.2]", keys);
        let s = load(&text).unwrap_or_else(|e| panic!("{shape}: {e}"));
        assert!(s.object.shape.area() > 0.0);
    }
    let bowtie = base
        .replace("shape = \"box\"", "shape = \"polygon\"")
        .replace(
            "size = [0.25, 0.25, 0.2]",
            "vertices = [[0, 0], [0.1, 0.1], [0.1, 0], [0, 0.1]]\nheight = 0.1",
        );
    assert!(error_of(&bowtie).contains("simple polygon"));
}

#[test]
fn impossible_grips_are_refused() {
    let s = common::robocraft();
    let ok = s.standard_grip();
    assert!(ok.check(&s, 0).is_ok());
    let floor = Grip { z: 0.1, ..ok }.check(&s, 2).unwrap_err().to_string();
    assert!(
        floor.starts_with("grip 2:") && floor.contains("operating plane"),
        "{floor}"
    );
    let outside = Grip { x: 0.35, ..ok }.check(&s, 0).unwrap_err().to_string();
    assert!(outside.contains("domain"), "{outside}");
    let crossed = Grip { l: 0.05, ..ok }.check(&s, 0).unwrap_err().to_string();
    assert!(crossed.contains("into each other"), "{crossed}");
    let nan = Grip { rz: f64::NAN, ..ok }
        .check(&s, 0)
        .unwrap_err()
        .to_string();
    assert!(nan.contains("non-finite"), "{nan}");
}
