//! `clayform occgt`, `eval occgt` and `eval state` as a user runs them (issue #5), on a freshly
//! generated one-episode dataset at 160×120 with sensor noise: the IoU goals against the
//! oracle, the drop without the bottom cameras, Table I's ordering, bad input.

use std::path::PathBuf;

use serde_json::Value;

mod common;
use common::{ok, one_line_error, run, s};

fn tmp(name: &str) -> PathBuf {
    common::tmp("cli-occgt", name)
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

#[test]
fn occupancy_gt_and_state_table() {
    let d = tmp("ds");
    let _ = std::fs::remove_dir_all(&d);
    ok(&run(&[
        "generate",
        "--episodes",
        "1",
        "--resolution",
        "160x120",
        "--seed",
        "2",
        "--out",
        s(&d),
    ]));

    let err = one_line_error(&run(&["eval", "occgt", s(&d)]));
    assert!(
        err.contains("occ_gt.npy") && err.contains("clayform occgt"),
        "{err}"
    );

    let first = ok(&run(&["occgt", s(&d)]));
    assert_eq!(first["frames"], 121);
    let again = ok(&run(&["occgt", s(&d)]));
    assert_eq!(
        (again["frames"].as_u64(), again["skipped"].as_u64()),
        (Some(0), Some(121))
    );
    let six = ok(&run(&["eval", "occgt", s(&d)]));
    assert_eq!(six["frames"], 121);
    let p = &six["plasticine_iou"];
    assert!(f(&p["mean"]) >= 0.85 && f(&p["worst"]) >= 0.75, "{six}");
    assert!(f(&six["gripper_iou"]["mean"]) >= 0.7, "{six}");
    assert!(f(&six["plane_iou"]["mean"]) >= 0.95, "{six}");
    // The frames with the gripper down have a gripper IoU; the initial one does not.
    assert_eq!(six["gripper_iou"]["frames"], 120);

    // Without the two bottom cameras the plasticine is reconstructed worse.
    ok(&run(&["occgt", s(&d), "--cameras", "0,1,2,3"]));
    assert!(
        d.join("ep_0000/frames/000050/occ_gt_cams-0-1-2-3.npy")
            .is_file()
    );
    let four = ok(&run(&["eval", "occgt", s(&d), "--cameras", "0,1,2,3"]));
    assert!(
        f(&four["plasticine_iou"]["mean"]) < f(&p["mean"]),
        "{four} vs {six}"
    );

    // Table I: occ-gt better than crop and patch on EMD, DCD and CD.
    let table: Vec<Value> = ["occ-gt", "crop", "patch", "surface"]
        .iter()
        .map(|m| ok(&run(&["eval", "state", s(&d), "--method", m])))
        .collect();
    for row in &table {
        assert_eq!(row["frames"], 121);
        assert!((f(&row["alpha"]) - 6377.55).abs() < 0.1 && f(&row["lambda"]) == 0.5);
    }
    for other in &table[1..3] {
        for metric in ["emd", "dcd", "cd"] {
            assert!(
                f(&table[0][metric]["mean"]) < f(&other[metric]["mean"]),
                "{metric}: {} vs {}",
                table[0],
                other
            );
        }
    }
    assert_eq!(table[1]["cameras"], serde_json::json!([0, 1, 2, 3]));

    // The per-frame scores average to the table's row.
    let csv = tmp("per_frame.csv");
    let row = ok(&run(&[
        "eval",
        "state",
        s(&d),
        "--method",
        "occ-gt",
        "--per-frame",
        s(&csv),
    ]));
    assert_eq!(row, table[0]);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("episode,frame,phase,emd_m,dcd,cd_m"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 121);
    assert_eq!((rows[0][1], rows[0][2]), ("0", "initial"));
    assert_eq!((rows[1][1], rows[1][2]), ("1", "close"));
    for (col, metric) in [(3, "emd"), (4, "dcd"), (5, "cd")] {
        let mean = rows
            .iter()
            .map(|r| r[col].parse::<f64>().unwrap())
            .sum::<f64>()
            / 121.0;
        let want = f(&table[0][metric]["mean"]);
        assert!(
            (mean / want - 1.0).abs() < 1e-9,
            "{metric}: {mean} vs {want}"
        );
    }

    // Debug output of one frame: each stage as PLY.
    ok(&run(&[
        "occgt",
        s(&d),
        "--episode",
        "0",
        "--frame",
        "60",
        "--debug",
    ]));
    let dbg = d.join("ep_0000/frames/000060/occgt_debug");
    for name in [
        "00_raw.ply",
        "02_plasticine_coloured.ply",
        "mesh_plasticine.ply",
        "mesh_finger0.ply",
    ] {
        assert!(dbg.join(name).is_file(), "{name}");
    }

    // Bad input.
    let err = one_line_error(&run(&["occgt", s(&d), "--cameras", "0,9"]));
    assert!(err.contains("camera 9"), "{err}");
    let err = one_line_error(&run(&["occgt", s(&tmp("nothing"))]));
    assert!(err.contains("manifest.json"), "{err}");
    let victim = d.join("ep_0000/frames/000007/cam3.rgb.png");
    std::fs::remove_file(&victim).unwrap();
    let err = one_line_error(&run(&["occgt", s(&d), "--frame", "7", "--force"]));
    assert!(err.contains("ep_0000/frames/000007/cam3.rgb.png"), "{err}");
    let err = one_line_error(&run(&["occgt", s(&d), "--episode", "4"]));
    assert!(err.contains("ep_0004"), "{err}");
}
