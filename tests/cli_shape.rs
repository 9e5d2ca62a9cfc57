//! `clayform shape` as a user runs it (issue #8): one grip of the closed loop with the shipped
//! model, its files, its scores checked against the `metrics` command, and bad input refused in
//! one line.

mod common;
use common::{ok, run, s, tmp};

/// `clayform shape --goal GOAL --state STATE` for one grip into `out`: its JSON line.
fn one_grip(goal: &str, state: &str, out: &std::path::Path) -> serde_json::Value {
    ok(&common::one_grip_run(goal, state, out, &[]))
}

#[test]
fn one_grip_of_the_closed_loop() {
    let out = tmp("cli-shape", "t");
    let j = one_grip("T", "oracle", &out);
    assert_eq!(j["goal"], "letter T");
    let per = j["per_grip"].as_array().unwrap();
    assert_eq!(per.len(), 1);
    assert_eq!(per[0]["grip"].as_array().unwrap().len(), 5);
    for k in ["emd", "cd", "dcd", "plan_seconds"] {
        assert!(per[0][k].as_f64().unwrap().is_finite(), "{k}: {j}");
    }
    // The file says what the JSON line says.
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(file["final_cd"], j["final_cd"]);
    // The scores are the metrics command's distances between the final state (FPS of the
    // particles) and the goal.
    let m = ok(&run(&[
        "metrics",
        s(&out.join("final_particles_fps.npy")),
        s(&out.join("goal.npy")),
        "--alpha",
        &j["dcd_alpha"].to_string(),
        "--lambda",
        "0.5",
    ]));
    let close = |a: &serde_json::Value, b: &serde_json::Value| {
        (a.as_f64().unwrap() - b.as_f64().unwrap()).abs() < 1e-6
    };
    assert!(close(&m["cd"], &j["final_cd"]), "{m} vs {j}");
    assert!(close(&m["emd"], &j["final_emd"]), "{m} vs {j}");
    // The report and every picture it shows.
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let mut shown = 0;
    for part in html.split("src=\"").skip(1) {
        let name = part.split('"').next().unwrap();
        assert!(out.join(name).is_file(), "{name}");
        shown += 1;
    }
    assert!(shown >= 4, "{html}");
}

/// The planner's state from the four upper RGB views through the shipped occupancy network.
#[test]
fn one_grip_seen_by_the_occupancy_network() {
    let out = tmp("cli-shape", "pred");
    let j = one_grip("X", "pred", &out);
    assert_eq!(j["state"], "occ-pred");
    assert_eq!(j["per_grip"].as_array().unwrap().len(), 1);
    assert!(j["final_cd"].as_f64().unwrap().is_finite());
    for f in [
        "grip0_before_top.png",
        "grip0_before_height.png",
        "grip0_before_difference.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // The RGB views carry no sensor noise (the depth images do), and the network is
    // deterministic: five views of the slab give one loss.
    assert_eq!(j["observation_noise"], 0.0, "{j}");
}

/// The RGB-D pipeline (the default state): five views of the slab, each with fresh depth
/// noise, spread the planner's loss by a few per cent of it.
#[test]
fn the_observation_noise_is_measured_before_the_first_grip() {
    let out = tmp("cli-shape", "noise");
    let j = one_grip("K", "gt", &out);
    let noise = j["observation_noise"].as_f64().unwrap();
    let rest = j["per_grip"][0]["rest_loss"].as_f64().unwrap();
    assert!(noise > 0.0 && noise < 0.1 * rest, "{j}");
}

/// A stamp goal: metrics.json measures the two layers before and after, on the particles.
#[test]
fn a_stamp_goal_measures_its_layers() {
    let out = tmp("cli-shape", "stamp");
    let j = one_grip("stamp:1/2", "oracle", &out);
    assert_eq!(j["goal"], "stamp 0.5");
    let st = &j["stamp"];
    // The slab before: 25 mm tall (less its sag), flat: no upper layer to speak of.
    let (h1, h2) = (
        st["initial"]["h1"].as_f64().unwrap(),
        st["initial"]["h2"].as_f64().unwrap(),
    );
    assert!((0.022..0.026).contains(&h1) && h2.abs() < 0.0015, "{st}");
    assert_eq!(st["final"]["goal_ratio"], 0.5);
    assert!(st["final"]["h1"].as_f64().unwrap() > 0.01, "{st}");
    // The grip's record measures the layers after it: after the only grip, the final ones.
    let per = &j["per_grip"][0];
    assert_eq!(per["stamp"], st["final"], "{j}");
    // The material to move lies on top of the goal: the grip stays over the upper layer's
    // square (a quarter of the 70 mm slab's side either way of the centre), where its start
    // pinches across the centre; 1 s of L-BFGS through the whole-grip model moves it up to
    // ≈ 15 mm within that square.
    let g: Vec<f64> = per["grip"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(g[0].abs().max(g[1].abs()) < 0.0175, "{j}");
    // The particles have no observation noise.
    assert_eq!(j["observation_noise"], 0.0);
}

#[test]
fn bad_input_is_refused_in_one_line() {
    let out = tmp("cli-shape", "bad");
    let refused = |args: &[&str], want: &str| common::refused("shape", args, &out, want);
    refused(&["--goal", "?"], "unknown letter");
    refused(&["--goal", "nothing.txt"], "not a letter or digit");
    refused(&["--goal", "stamp:flat"], "expected H1/H2");
    refused(
        &["--goal", "X", "--nodes", "100"],
        "--nodes 100: at least 300",
    );
    refused(
        &["--goal", "X", "--polish", "1"],
        "--polish 1: a share of the budget",
    );
    // --state pred without the occupancy network beside the dynamics model.
    let models = tmp("cli-shape", "models-without-occnet");
    std::fs::create_dir_all(&models).unwrap();
    std::fs::copy(
        concat!(env!("CARGO_MANIFEST_DIR"), "/models/dyn-ours.mpk"),
        models.join("dyn-ours.mpk"),
    )
    .unwrap();
    refused(
        &["--goal", "X", "--state", "pred", "--models", s(&models)],
        "--state pred: the occupancy network",
    );
    refused(
        &["--goal", "X", "--planner", "cem"],
        "invalid value 'cem' for '--planner <PLANNER>' [possible values: ours, robocraft, replay, sim]",
    );
    refused(
        &["--goal", "X", "--models", "no/such/dir"],
        "no/such/dir/dyn-ours.mpk",
    );
    // Nothing that looks like a finished run is left behind.
    assert!(!out.join("metrics.json").exists());
}
