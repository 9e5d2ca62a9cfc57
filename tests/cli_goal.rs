//! `clayform goal` as a user runs it (issue #8's goals): letters, words, stamps with the
//! object's volume, previews, and bad input refused in one line.

mod common;
use common::{ok, one_line_error, run, s, tmp};

#[test]
fn goals_hold_the_object_volume() {
    let out = tmp("cli-goal", "x.npy");
    let refused = |args: &[&str], want: &str| common::refused("goal", args, &out, want);
    let j = ok(&run(&["goal", "--letter", "X", "--out", s(&out)]));
    assert_eq!(j["points"], 300);
    // The tabletop slab: 70 × 70 × 25 mm; by default the letter is as wide as the slab and
    // 1.5 times as tall (37.5 mm), its strokes as thick as that takes (to the sub-cell grid).
    let v = j["volume"].as_f64().unwrap();
    assert!((v - 0.07 * 0.07 * 0.025).abs() < 1e-9, "{j}");
    assert!((j["size"].as_f64().unwrap() - 0.07).abs() < 1e-9, "{j}");
    assert!(
        (j["height"].as_f64().unwrap() / 0.0375 - 1.0).abs() < 0.03,
        "{j}"
    );
    let pts = clayform_geom::io::npy::read_points(&out).unwrap();
    assert_eq!(pts.len(), 300);
    let (lo, hi) = clayform_geom::math::bounds(&pts);
    assert!(
        hi[1] - lo[1] > 0.065 && hi[1] - lo[1] <= 0.07,
        "{lo:?} {hi:?}"
    );
    assert!(out.with_extension("png").is_file());
    // The font's own strokes and a fixed height give the size that holds the volume.
    let j = ok(&run(&[
        "goal",
        "--letter",
        "X",
        "--stroke",
        "1",
        "--height",
        "0.015",
        "--out",
        s(&out),
    ]));
    let h = j["height"].as_f64().unwrap();
    assert!((h - 0.015).abs() < 1e-9, "{j}");
    refused(
        &[
            "--letter", "X", "--stroke", "2", "--height", "0.03", "--size", "0.07",
        ],
        "give at most two",
    );
    refused(
        &["--text", "TK", "--height", "0.03", "--size", "0.07"],
        "give one",
    );
    refused(&["--stamp", "1/2", "--height", "0.03"], "not --height");
    let stamp = tmp("cli-goal", "stamp.npy");
    let j = ok(&run(&["goal", "--stamp", "1/2", "--out", s(&stamp)]));
    assert!((j["size"].as_f64().unwrap() - 0.07).abs() < 1e-9, "{j}");

    refused(&["--letter", "?"], "unknown letter `?`");
    refused(
        &["--letter", "T", "--size", "0.03"],
        "too small for the object",
    );
    refused(
        &["--letter", "T", "--stroke", "1", "--height", "0.001"],
        "does not fit",
    );
    // An all-black PNG has no silhouette.
    let black = tmp("cli-goal", "black.png");
    clayform_geom::io::png::write_rgb(
        &black,
        &clayform_geom::io::png::RgbImage {
            width: 8,
            height: 8,
            data: vec![0; 8 * 8 * 3],
        },
    )
    .unwrap();
    let err = one_line_error(&run(&["goal", "--png", s(&black), "--out", s(&out)]));
    assert!(err.contains("black.png") && err.contains("empty"), "{err}");
    refused(
        &["--png", s(&black), "--stroke", "2"],
        "--stroke applies to --letter and --text",
    );
    // `--out black.npy` would put its preview over the silhouette: refused, the PNG untouched.
    let before = std::fs::read(&black).unwrap();
    let err = one_line_error(&run(&[
        "goal",
        "--png",
        s(&black),
        "--out",
        s(&black.with_extension("npy")),
    ]));
    assert!(err.contains("would overwrite the silhouette"), "{err}");
    assert_eq!(std::fs::read(&black).unwrap(), before);
    assert!(!black.with_extension("npy").exists());
}

#[test]
fn mesh_goals() {
    // A cube in an .obj (quads, 1-based indices) becomes the cube of the slab's volume.
    let cube = tmp("cli-goal", "cube.obj");
    let quads = "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";
    let mut text = String::from("# unit cube\n");
    for i in 0..8 {
        text += &format!("v {} {} {}\n", i & 1, (i >> 1) & 1, (i >> 2) & 1);
    }
    std::fs::write(&cube, format!("{text}{quads}")).unwrap();
    let out = tmp("cli-goal", "cube.npy");
    let j = ok(&run(&["goal", "--mesh", s(&cube), "--out", s(&out)]));
    let side = (0.07f64 * 0.07 * 0.025).cbrt();
    assert!((j["height"].as_f64().unwrap() - side).abs() < 1e-9, "{j}");
    assert!((j["size"].as_f64().unwrap() - side).abs() < 1e-9, "{j}");
    assert_eq!(
        clayform_geom::io::npy::read_points(&out).unwrap().len(),
        300
    );
    // The same cube through .ply, as Open3D or MeshLab write it.
    let ply = tmp("cli-goal", "cube.ply");
    let mut body = String::from(
        "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\nelement face 6\nproperty list uchar int vertex_indices\nend_header\n",
    );
    for i in 0..8 {
        body += &format!("{} {} {}\n", i & 1, (i >> 1) & 1, (i >> 2) & 1);
    }
    for q in quads.lines() {
        let idx: Vec<i64> = q[2..]
            .split(' ')
            .map(|v| v.parse::<i64>().unwrap() - 1)
            .collect();
        body += &format!("4 {} {} {} {}\n", idx[0], idx[1], idx[2], idx[3]);
    }
    std::fs::write(&ply, body).unwrap();
    let out2 = tmp("cli-goal", "cube2.npy");
    let j2 = ok(&run(&["goal", "--mesh", s(&ply), "--out", s(&out2)]));
    assert_eq!(j2["height"], j["height"]);
    assert_eq!(
        clayform_geom::io::npy::read_points(&out2).unwrap(),
        clayform_geom::io::npy::read_points(&out).unwrap()
    );
    // An open box (one face missing) and a size for a mesh are refused, naming the file.
    let open = tmp("cli-goal", "open.obj");
    std::fs::write(
        &open,
        format!("{text}{}", &quads[quads.find('\n').unwrap() + 1..]),
    )
    .unwrap();
    let err = one_line_error(&run(&["goal", "--mesh", s(&open), "--out", s(&out)]));
    assert!(
        err.contains("open.obj") && err.contains("not closed"),
        "{err}"
    );
    let err = one_line_error(&run(&[
        "goal",
        "--mesh",
        s(&cube),
        "--size",
        "0.05",
        "--out",
        s(&out),
    ]));
    assert!(
        err.contains("--size, --height and --stroke do not apply"),
        "{err}"
    );
    let err = one_line_error(&run(&["shape", "--goal", s(&open), "--out", s(&out)]));
    assert!(err.contains("not closed"), "{err}");
}

/// A reachable goal is the simulator's own result of its grips: `goal --from-grips` equals
/// `sim --grip` with the same grips, particle for particle; its occupancy scores 1 against the
/// particles (`metrics`), and replaying its grips in the closed loop reaches it exactly.
#[test]
fn a_goal_from_grips_is_the_simulators_result_and_replay_reaches_it() {
    let grip = "0,0,0.08,0.4,0.03";
    let goal = tmp("cli-goal", "reached.npy");
    let j = ok(&run(&["goal", "--from-grips", grip, "--out", s(&goal)]));
    assert_eq!(j["grips"][0][3], 0.4, "{j}");
    let sim = tmp("cli-goal", "reached-sim");
    common::success(&run(&["sim", "--grip", grip, "--out", s(&sim)]));
    let a = clayform_geom::io::npy::read_points(&goal.with_extension("particles.npy")).unwrap();
    let b = clayform_geom::io::npy::read_points(&sim.join("particles_final.npy")).unwrap();
    assert_eq!(a, b);
    for f in ["occ.npy", "json", "png"] {
        assert!(goal.with_extension(f).is_file(), "{f}");
    }
    // The particles' occupancy is the goal's: every score at its top.
    let m = ok(&run(&[
        "metrics",
        s(&goal.with_extension("particles.npy")),
        s(&sim.join("particles_final.npy")),
    ]));
    assert_eq!(
        (m["iou_2mm"].as_f64(), m["height_mae_mm"].as_f64()),
        (Some(1.0), Some(0.0))
    );
    let occ = goal.with_extension("occ.npy");
    let m = ok(&run(&["metrics", s(&occ), s(&occ)]));
    assert_eq!(m["silhouette_iou"], 1.0, "{m}");
    // The untouched slab is further from it.
    let slab = ok(&run(&[
        "metrics",
        s(&sim.join("particles_initial.npy")),
        s(&goal.with_extension("particles.npy")),
    ]));
    assert!(slab["iou_2mm"].as_f64().unwrap() < 0.99, "{slab}");

    let out = tmp("cli-goal", "replay");
    let r = ok(&run(&[
        "shape",
        "--goal",
        s(&goal),
        "--planner",
        "replay",
        "--state",
        "oracle",
        "--out",
        s(&out),
    ]));
    assert_eq!(r["per_grip"].as_array().unwrap().len(), 1, "{r}");
    assert_eq!(r["scores"]["final"]["iou_2mm"], 1.0, "{r}");
    assert_eq!(r["scores"]["final"]["iou_4mm"], 1.0, "{r}");
    assert_eq!(r["gap_closed"], 1.0, "{r}");
    let fin = clayform_geom::io::npy::read_points(&out.join("final_particles.npy")).unwrap();
    assert_eq!(fin, a);
}

#[test]
fn bad_grip_lists_are_refused_in_one_line_and_write_nothing() {
    let out = tmp("cli-goal", "bad-grips.npy");
    let _ = std::fs::remove_file(&out);
    let refused = |args: &[&str], want: &str| common::refused("goal", args, &out, want);
    refused(&["--from-grips", "0,0,0.08,0"], "grip 1");
    refused(&["--from-grips", "0,0,0.08,0,0.03;x"], "grip 2");
    // A grip outside the simulated domain.
    refused(&["--from-grips", "0.5,0,0.08,0,0.03"], "domain");
    refused(&["--random-grips", "2", "--size", "0.05"], "do not apply");
    assert!(!out.exists());
    assert!(!out.with_extension("occ.npy").exists());
    // --replay needs a goal with grips.
    let letter = tmp("cli-goal", "letter-for-replay.npy");
    ok(&run(&["goal", "--letter", "T", "--out", s(&letter)]));
    let e = one_line_error(&run(&[
        "shape",
        "--goal",
        s(&letter),
        "--planner",
        "replay",
        "--out",
        s(&tmp("cli-goal", "replay-bad")),
    ]));
    assert!(e.contains("has no grips of its own"), "{e}");
}

/// `bench shape` on a two-goal suite: the reachable goal is made and replayed to a score of 1,
/// the letter is left out of a replay, the summary lists what ran; a rerun skips the finished
/// run; a suite naming an unknown goal is refused before anything is written.
#[test]
fn the_benchmark_replays_its_reachable_goals_to_one() {
    let dir = tmp("cli-goal", "bench");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let suite = dir.join("suite.toml");
    std::fs::write(
        &suite,
        "[[goal]]\nname = \"X\"\ngoal = \"X\"\ngrips = 1\n\n[[goal]]\nname = \"one\"\nfrom_grips = \"0.005,0,0.08,0.3,0.035\"\n",
    )
    .unwrap();
    let out = dir.join("replay");
    let args = [
        "bench",
        "shape",
        "--suite",
        s(&suite),
        "--planner",
        "replay",
        "--state",
        "oracle",
        "--out",
        s(&out),
    ];
    let means = ok(&run(&args));
    assert_eq!(means["gap_closed"], 1.0, "{means}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let goals = summary["goals"].as_array().unwrap();
    assert_eq!(goals.len(), 1, "{summary}");
    assert_eq!(goals[0]["name"], "one");
    assert_eq!(goals[0]["final_iou_2mm"], 1.0);
    // The summary shows each run's final pictures, every one of them there.
    let html = std::fs::read_to_string(out.join("summary.html")).unwrap();
    let shown: Vec<&str> = html
        .split("<img src=\"")
        .skip(1)
        .map(|p| p.split('"').next().unwrap())
        .collect();
    assert_eq!(shown.len(), 4, "{html}");
    for name in shown {
        assert!(out.join(name).is_file(), "{name}");
    }
    assert!(out.join("goals/one.occ.npy").is_file());
    let again = run(&args);
    assert!(String::from_utf8_lossy(&again.stderr).contains("already scored, skipped"));
    assert_eq!(common::ok(&again)["gap_closed"], 1.0);

    let bad = dir.join("bad.toml");
    let nowhere = dir.join("nowhere");
    for (suite, want) in [
        ("[[goal]]\nname = \"q\"\ngoal = \"?\"\n", "goal `q`"),
        (
            "[[goal]]\nname = \"q\"\ngoal = \"X\"\nseed = 2\n",
            "seed applies",
        ),
    ] {
        std::fs::write(&bad, suite).unwrap();
        let args = ["bench", "shape", "--suite", s(&bad), "--out", s(&nowhere)];
        let e = one_line_error(&run(&args));
        assert!(e.contains("bad.toml") && e.contains(want), "{e}");
        assert!(!nowhere.exists());
    }
}
