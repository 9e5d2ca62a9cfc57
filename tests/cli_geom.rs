//! The geometry commands as a user runs them (issue #2): `clayform metrics` and `clayform fps`.

use std::path::{Path, PathBuf};
use std::process::Output;

use clayform_geom::Point;
use clayform_geom::io::npy::{read_array, write_array, write_points_f32};
use clayform_geom::io::ply::{PlyFormat, write_ply};
use serde_json::Value;

mod common;
use common::{one_line_error, run, s};

fn tmp(name: &str) -> PathBuf {
    common::tmp("cli-geom", name)
}

fn case_points(v: &Value) -> Vec<Point> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| {
            Point::new(
                p[0].as_f64().unwrap(),
                p[1].as_f64().unwrap(),
                p[2].as_f64().unwrap(),
            )
        })
        .collect()
}

fn write_f64(path: &Path, pts: &[Point]) {
    let flat: Vec<f64> = pts.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    write_array(path, &[pts.len(), 3], &flat).unwrap();
}

#[test]
fn metrics_prints_one_json_line_matching_scipy() {
    let doc: Value = serde_json::from_str(include_str!(
        "../crates/clayform-geom/tests/data/metrics.json"
    ))
    .unwrap();
    // One case with EMD (equal sizes) and one without.
    for idx in [3usize, 0] {
        let c = &doc["cases"][idx];
        let (a, b) = (tmp(&format!("a{idx}.npy")), tmp(&format!("b{idx}.npy")));
        write_f64(&a, &case_points(&c["a"]));
        write_f64(&b, &case_points(&c["b"]));
        let alpha = c["alpha"].to_string();
        let lambda = c["lambda"].to_string();
        let out = run(&[
            "metrics",
            s(&a),
            s(&b),
            "--alpha",
            &alpha,
            "--lambda",
            &lambda,
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = String::from_utf8(out.stdout).unwrap();
        assert_eq!(text.lines().count(), 1);
        let j: Value = serde_json::from_str(&text).unwrap();
        for key in ["cd", "dcd"] {
            let (got, want) = (j[key].as_f64().unwrap(), c[key].as_f64().unwrap());
            assert!((got - want).abs() <= 1e-6 * want, "{key}: {got} vs {want}");
        }
        match c.get("emd") {
            Some(want) => {
                let (got, want) = (j["emd"].as_f64().unwrap(), want.as_f64().unwrap());
                assert!((got - want).abs() <= 1e-6 * want);
            }
            None => assert!(j["emd"].is_null()),
        }
        assert_eq!(
            j["n_a"].as_u64().unwrap() as usize,
            c["a"].as_array().unwrap().len()
        );
        assert_eq!(
            j["n_b"].as_u64().unwrap() as usize,
            c["b"].as_array().unwrap().len()
        );
        assert_eq!(j["alpha"].as_f64().unwrap(), c["alpha"].as_f64().unwrap());
    }
}

#[test]
fn metrics_reads_ply_and_defaults_to_the_evaluation_parameters() {
    let pts: Vec<Point> = (0..20)
        .map(|i| Point::new(i as f64 * 0.01, 0.0, 0.0))
        .collect();
    let a = tmp("line.ply");
    write_ply(
        &a,
        &clayform_geom::PointCloud::from_points(pts.clone()),
        PlyFormat::Ascii,
    )
    .unwrap();
    let b = tmp("line.npy");
    write_points_f32(&b, &pts).unwrap();
    let out = run(&["metrics", s(&a), s(&b)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(j["emd"].as_f64().unwrap() < 1e-6);
    assert_eq!(j["alpha"].as_f64().unwrap(), 500.0);
    assert_eq!(j["lambda"].as_f64().unwrap(), 0.5);
}

fn assert_one_line_error(out: &Output, needles: &[&str]) {
    let err = one_line_error(out);
    assert!(err.starts_with("clayform: "), "{err}");
    for n in needles {
        assert!(err.contains(n), "'{n}' missing from: {err}");
    }
    assert!(out.stdout.is_empty());
}

#[test]
fn bad_inputs_are_one_line_errors_naming_the_file() {
    let good = tmp("good.npy");
    write_points_f32(
        &good,
        &[Point::new(0.0, 0.0, 0.0), Point::new(1.0, 0.0, 0.0)],
    )
    .unwrap();
    let wrong_dtype = tmp("wrong_dtype.npy");
    write_array::<u8>(&wrong_dtype, &[2, 3], &[0; 6]).unwrap();
    let wrong_shape = tmp("wrong_shape.npy");
    write_array::<f32>(&wrong_shape, &[2, 2], &[0.0; 4]).unwrap();
    let truncated = tmp("truncated.npy");
    let bytes = std::fs::read(&good).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() - 4]).unwrap();
    let nan = tmp("nan.npy");
    write_array::<f32>(&nan, &[1, 3], &[0.0, f32::NAN, 0.0]).unwrap();
    let empty = tmp("empty.npy");
    write_array::<f32>(&empty, &[0, 3], &[]).unwrap();
    let missing = tmp("missing.npy");
    for (bad, what) in [
        (&wrong_dtype, "uint8"),
        (&wrong_shape, "shape [2, 2]"),
        (&truncated, "truncated"),
        (&nan, "non-finite"),
        (&empty, "empty"),
        (&missing, "No such file"),
    ] {
        let name = bad.file_name().unwrap().to_str().unwrap();
        assert_one_line_error(&run(&["metrics", s(&good), s(bad)]), &[name, what]);
        let out = tmp("never.npy");
        assert_one_line_error(
            &run(&["fps", s(bad), "--k", "1", "--out", s(&out)]),
            &[name],
        );
        assert!(!out.exists(), "no output after an error");
    }
    assert_one_line_error(
        &run(&["metrics", s(&good), s(&good), "--alpha=-3"]),
        &["alpha"],
    );
}

#[test]
fn fps_writes_k_points_and_refuses_k_above_n() {
    let pts: Vec<Point> = (0..500)
        .map(|i| {
            let t = i as f64;
            Point::new(
                (t * 0.618).fract(),
                (t * 0.414).fract(),
                (t * 0.732).fract(),
            )
        })
        .collect();
    let input = tmp("cloud.npy");
    write_points_f32(&input, &pts).unwrap();
    let out = tmp("fps.npy");
    let idx = tmp("fps_idx.npy");
    let r = run(&[
        "fps",
        s(&input),
        "--k",
        "37",
        "--out",
        s(&out),
        "--indices",
        s(&idx),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let sampled = read_array::<f32>(&out).unwrap();
    assert_eq!(sampled.shape, vec![37, 3]);
    let indices = read_array::<i64>(&idx).unwrap();
    assert_eq!(indices.data[0], 0);
    let i5 = indices.data[5] as usize;
    assert_eq!(sampled.data[15], pts[i5].x as f32);

    let r = run(&["fps", s(&input), "--k", "501", "--out", s(&tmp("x.npy"))]);
    assert_one_line_error(&r, &["cloud.npy", "k = 501"]);
}
