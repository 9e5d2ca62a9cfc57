//! `clayform sim` and `clayform bench sim` as a user runs them (issue #3).

use std::path::PathBuf;
use std::process::Output;

use clayform_geom::io::npy::read_array;
use serde_json::Value;

mod common;
use common::{bin, one_line_error, s};

fn tmp(name: &str) -> PathBuf {
    common::tmp("cli-sim", name)
}

/// The robocraft scene on a 24³ grid: quick, same physics.
fn small_scene() -> PathBuf {
    let text = std::fs::read_to_string("configs/robocraft.toml")
        .unwrap()
        .replace("dx = 0.015625", "dx = 0.041666666666666664")
        .replace("size = [64, 64, 64]", "size = [24, 24, 24]")
        .replace(
            "origin = [-0.5, -0.5, -0.046875]",
            "origin = [-0.5, -0.5, -0.125]",
        )
        .replace("particles = 20000", "particles = 1400");
    let path = tmp("small.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn run(args: &[&str], threads: Option<&str>) -> Output {
    let mut cmd = bin();
    cmd.args(args);
    if let Some(t) = threads {
        cmd.env("RAYON_NUM_THREADS", t);
    }
    cmd.output().unwrap()
}

fn ok(out: &Output) {
    common::success(out);
}

#[test]
fn sim_writes_particles_fingers_snapshots_and_summary() {
    let scene = small_scene();
    let out = tmp("run");
    let r = run(
        &[
            "sim",
            "--scene",
            s(&scene),
            "--grip",
            "0,0,0.17,0.5,0.25",
            "--every",
            "10",
            "--rest",
            "5",
            "--out",
            s(&out),
        ],
        None,
    );
    ok(&r);
    let initial = read_array::<f32>(&out.join("particles_initial.npy")).unwrap();
    let fin = read_array::<f32>(&out.join("particles_final.npy")).unwrap();
    assert_eq!(initial.shape, vec![1400, 3]);
    assert_eq!(fin.shape, vec![1400, 3]);
    let summary: Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "particles",
        "frames",
        "substeps",
        "wall_s",
        "particle_substeps_per_s",
        "nan",
        "mass_initial",
        "mass_final",
    ] {
        assert!(summary.get(key).is_some(), "summary lacks {key}: {summary}");
    }
    assert_eq!(summary["particles"], 1400);
    assert_eq!(summary["frames"], 45);
    assert_eq!(summary["substeps"], 45 * 19);
    assert_eq!(summary["nan"], 0);
    assert_eq!(summary["mass_initial"], summary["mass_final"]);
    let fingers: Value =
        serde_json::from_slice(&std::fs::read(out.join("fingers.json")).unwrap()).unwrap();
    let frames = fingers["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 45);
    assert_eq!(frames[0]["phase"], "close");
    assert_eq!(frames[44]["phase"], "rest");
    // The width closes to l at the end of the closing frames.
    assert!(
        (frames[29]["width"].as_f64().unwrap() - 0.25).abs() < 1e-6,
        "{}",
        frames[29]
    );
    for f in [10, 20, 30, 40] {
        let snap = out.join(format!("frames/{f:06}/particles.npy"));
        assert_eq!(read_array::<f32>(&snap).unwrap().shape, vec![1400, 3]);
    }
    assert!(out.join("preview.png").exists());
}

#[test]
fn same_seed_same_bytes_with_one_and_two_threads() {
    let scene = small_scene();
    let (a, b) = (tmp("t1"), tmp("t2"));
    for (dir, threads) in [(&a, "1"), (&b, "2")] {
        ok(&run(
            &[
                "sim",
                "--scene",
                s(&scene),
                "--grip",
                "0.02,-0.01,0.17,1.0,0.22",
                "--out",
                s(dir),
            ],
            Some(threads),
        ));
    }
    let fa = std::fs::read(a.join("particles_final.npy")).unwrap();
    let fb = std::fs::read(b.join("particles_final.npy")).unwrap();
    assert!(
        fa == fb,
        "particles_final.npy differs between 1 and 2 threads"
    );
}

#[test]
fn refused_grips_and_bad_scenes_are_one_line_errors_without_output() {
    let scene = small_scene();
    let out = tmp("refused");
    let r = run(
        &[
            "sim",
            "--scene",
            s(&scene),
            "--grip",
            "0,0,0.05,0,0.2",
            "--out",
            s(&out),
        ],
        None,
    );
    let err = one_line_error(&r);
    assert!(
        err.contains("grip 0") && err.contains("operating plane"),
        "{err}"
    );
    assert!(!out.join("summary.json").exists());

    let bad = tmp("bad.toml");
    std::fs::write(
        &bad,
        std::fs::read_to_string(&scene)
            .unwrap()
            .replace("[grip]", "[grip]\nspeed = 2"),
    )
    .unwrap();
    let r = run(&["sim", "--scene", s(&bad), "--out", s(&out)], None);
    let err = one_line_error(&r);
    assert!(err.contains("bad.toml") && err.contains("speed"), "{err}");

    let r = run(&["sim", "--scene", "nonesuch", "--out", s(&out)], None);
    assert!(one_line_error(&r).contains("built-in"));
}

#[test]
fn bench_sim_prints_one_json_line() {
    let scene = small_scene();
    let r = run(
        &["bench", "sim", "--scene", s(&scene), "--frames", "3"],
        None,
    );
    ok(&r);
    let text = String::from_utf8(r.stdout).unwrap();
    assert_eq!(text.lines().count(), 1);
    let j: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(j["particles"], 1400);
    assert_eq!(j["substeps"], 3 * 19);
    for key in ["threads", "wall_s", "particle_substeps_per_s"] {
        assert!(j[key].as_f64().unwrap() > 0.0, "{key}");
    }
}
