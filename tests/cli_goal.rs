//! `clayform goal` as a user runs it (issue #8's goals): letters, words, stamps with the
//! object's volume, previews, and bad input refused in one line.

mod common;
use common::{ok, one_line_error, run, s, tmp};

#[test]
fn goals_hold_the_object_volume() {
    let out = tmp("cli-goal", "x.npy");
    let j = ok(&run(&["goal", "--letter", "X", "--out", s(&out)]));
    assert_eq!(j["points"], 300);
    // The tabletop slab: 70 × 70 × 25 mm; by default the letter is as tall as the slab.
    let v = j["volume"].as_f64().unwrap();
    assert!((v - 0.07 * 0.07 * 0.025).abs() < 1e-9, "{j}");
    assert!((j["height"].as_f64().unwrap() - 0.025).abs() < 1e-9, "{j}");
    let pts = clayform_geom::io::npy::read_points(&out).unwrap();
    assert_eq!(pts.len(), 300);
    assert!(out.with_extension("png").is_file());
    // A fixed height gives the size that holds the volume.
    let j = ok(&run(&[
        "goal",
        "--letter",
        "X",
        "--height",
        "0.015",
        "--out",
        s(&out),
    ]));
    let h = j["height"].as_f64().unwrap();
    assert!((h - 0.015).abs() < 1e-9, "{j}");
    let stamp = tmp("cli-goal", "stamp.npy");
    let j = ok(&run(&["goal", "--stamp", "1/2", "--out", s(&stamp)]));
    assert!((j["size"].as_f64().unwrap() - 0.07).abs() < 1e-9, "{j}");

    let err = one_line_error(&run(&["goal", "--letter", "?", "--out", s(&out)]));
    assert!(err.contains("unknown letter `?`"), "{err}");
    let err = one_line_error(&run(&[
        "goal",
        "--letter",
        "T",
        "--size",
        "0.03",
        "--out",
        s(&out),
    ]));
    assert!(err.contains("too small for the object"), "{err}");
    let err = one_line_error(&run(&[
        "goal",
        "--letter",
        "T",
        "--height",
        "0.001",
        "--out",
        s(&out),
    ]));
    assert!(err.contains("does not fit"), "{err}");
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
}
