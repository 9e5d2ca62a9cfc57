//! `clayform train dynamics` and `eval dynamics` as a user runs them (issue #6), on a freshly
//! generated three-episode dataset (one grip each, 160×120): training with checkpoints and
//! `--resume`, the evaluation table and its JSON, and model files that are not what their
//! name says.

use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::{ok, one_line_error, run, s, success};

fn tmp(name: &str) -> PathBuf {
    common::tmp("cli-dynamics", name)
}

/// `clayform train dynamics --data D --variant V --out OUT EXTRA...`.
fn train(d: &Path, variant: &str, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "train",
        "dynamics",
        "--data",
        s(d),
        "--variant",
        variant,
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    run(&args)
}

#[test]
fn train_resume_and_eval() {
    let d = tmp("ds");
    common::one_grip_dataset(&d, 3);
    let m = tmp("models");
    let out = m.join("dyn-ours.mpk");
    // `ours` needs the occupancy of every step.
    let err = one_line_error(&train(&d, "ours", &out, &[]));
    assert!(
        err.contains("occ_gt.npy") && err.contains("clayform occgt"),
        "{err}"
    );
    // Unrolling the whole grip, `ours` reads the occupancy before the grip alone (frame 0;
    // `--every 40` also makes frame 40's), and the correspondence term is recorded.
    let first = ok(&run(&["occgt", s(&d), "--every", "40"]));
    assert_eq!(first["frames"], 3 * 2);
    let whole = tmp("whole").join("dyn-ours.mpk");
    let trained = ok(&train(
        &d,
        "ours",
        &whole,
        &[
            "--epochs",
            "1",
            "--holdout",
            "0.3",
            "--horizon",
            "8",
            "--node-loss",
            "1",
        ],
    ));
    assert_eq!(trained["loss"].as_array().unwrap().len(), 1);
    let record = String::from_utf8_lossy(&std::fs::read(&whole).unwrap()).into_owned();
    assert!(
        record.contains(r#""horizon":8"#) && record.contains(r#""node_loss":1.0"#),
        "no horizon 8 and correspondence weight 1 in the model's record"
    );
    let err = one_line_error(&train(&d, "ours", &whole, &["--node-loss=-1"]));
    assert!(err.contains("'-1' is not a number ≥ 0"), "{err}");

    let occ = ok(&run(&["occgt", s(&d), "--every", "5"]));
    // One grip of 40 frames: frames 0, 5, …, 40 of each episode, those of `--every 40` done.
    assert_eq!(occ["frames"], 3 * 7);
    assert_eq!(occ["skipped"], 3 * 2);

    let trained = ok(&train(
        &d,
        "ours",
        &out,
        &["--epochs", "1", "--holdout", "0.3"],
    ));
    assert_eq!(trained["train_episodes"], serde_json::json!([0, 1]));
    assert_eq!(trained["held_out"], serde_json::json!([2]));
    assert_eq!(trained["loss"].as_array().unwrap().len(), 1);
    assert!(out.is_file() && m.join("dyn-ours.loss.png").is_file());
    assert!(m.join("dyn-ours.mpk.ckpt").is_file());
    // One more epoch from the checkpoint: only epoch 2 runs.
    let more = train(
        &d,
        "ours",
        &out,
        &["--epochs", "2", "--holdout", "0.3", "--resume"],
    );
    let log = String::from_utf8_lossy(&more.stderr).into_owned();
    let more = ok(&more);
    assert_eq!(more["loss"].as_array().unwrap().len(), 2);
    assert!(
        log.contains("epoch 2/2") && !log.contains("epoch 1/2"),
        "{log}"
    );
    // Both training grips in one batch (one disjoint graph, one Adam step), as recorded.
    ok(&train(
        &d,
        "no-cnn",
        &m.join("dyn-no-cnn.mpk"),
        &["--epochs", "1", "--holdout", "0.3", "--batch", "2"],
    ));
    let record = std::fs::read(m.join("dyn-no-cnn.mpk")).unwrap();
    let record = String::from_utf8_lossy(&record);
    assert!(
        record.contains(r#""batch":2"#),
        "no batch of 2 in the model's record"
    );

    // The table over the held-out episode, as Markdown and as JSON.
    let table = run(&["eval", "dynamics", "--data", s(&d), "--models", s(&m)]);
    success(&table);
    let text = String::from_utf8_lossy(&table.stdout);
    assert!(text.contains("| ours | occ-gt | 3D CNN + GNN |"), "{text}");
    assert!(text.contains("| no-cnn | occ-gt | GNN |"), "{text}");
    let j = ok(&run(&[
        "eval",
        "dynamics",
        "--data",
        s(&d),
        "--models",
        s(&m),
        "--json",
    ]));
    assert!(
        j["alpha"].as_f64().unwrap() > 6000.0 && j["lambda"] == 0.5,
        "{j}"
    );
    for v in ["ours", "no-cnn"] {
        let r = &j["variants"][v];
        for k in ["emd", "dcd", "cd"] {
            let (mean, std) = (
                r[k]["mean"].as_f64().unwrap(),
                r[k]["std"].as_f64().unwrap(),
            );
            let roll = r["rollout"][k]["mean"].as_f64().unwrap();
            assert!(mean > 0.0 && std >= 0.0 && roll > 0.0, "{j}");
        }
        // A few millimetres: the states are right to about a voxel.
        assert!(r["emd"]["mean"].as_f64().unwrap() < 0.02, "{j}");
    }
    assert_eq!(j["episodes"], serde_json::json!([2]));
    assert!(d.join("eval_dynamics.png").is_file());
    // The gap each rollout closes, worked out by hand from the printed means: from no motion
    // (0) to the particles' own motion (1).
    let (none, moved) = (
        &j["reference"]["static-occ-gt"],
        &j["reference"]["material-occ-gt"],
    );
    for v in ["ours", "no-cnn"] {
        let r = &j["variants"][v];
        for k in ["emd", "dcd", "cd"] {
            let mean = |e: &serde_json::Value| e["rollout"][k]["mean"].as_f64().unwrap();
            let want = (mean(none) - mean(r)) / (mean(none) - mean(moved));
            let got = r["gap_closed"][k].as_f64().unwrap();
            assert!((got - want).abs() < 1e-9, "{v} {k}: {got} vs {want}");
        }
        // Each node's distance from where the particles carried it: millimetres.
        let e = r["rollout"]["node_error"]["mean"].as_f64().unwrap();
        assert!(e > 0.0 && e < 0.02, "{j}");
    }
    // The particles' motion is the targets themselves; no motion leaves every node where the
    // grip found it.
    assert_eq!(moved["rollout"]["node_error"]["mean"], 0.0, "{j}");
    assert!(none["rollout"]["node_error"]["mean"].as_f64().unwrap() > 0.0);

    // Fine-tuning `ours` on that dataset and a second one of other grips (drawn by a
    // `--generate` section on the same scene): the model keeps its configuration, and what
    // it has seen of either dataset is left out of their evaluations.
    let d2 = tmp("ds2");
    let section = tmp("pinches.toml");
    std::fs::write(
        &section,
        "[generate]\ngrips = 1\noffset = 0.15\ntip_height = [0.3, 0.6]\npenetration = [0.01, 0.02]\n",
    )
    .unwrap();
    let scene = d.with_file_name("one-grip.toml");
    common::one_grip_dataset_with(&d2, 2, 5, &["--generate", s(&section)]);
    let recorded = std::fs::read_to_string(d2.join("scene.toml")).unwrap();
    let recorded: toml::Table = recorded.parse().unwrap();
    assert_eq!(recorded["generate"]["offset"].as_float(), Some(0.15));
    assert_eq!(
        recorded["object"]["size"],
        scene_value(&scene, "object", "size")
    );
    ok(&run(&["occgt", s(&d2), "--every", "5"]));
    let tuned_dir = tmp("tuned");
    let tuned = tuned_dir.join("dyn-ours.mpk");
    let log = train(
        &d,
        "ours",
        &tuned,
        &[
            "--data",
            s(&d2),
            "--init",
            s(&out),
            "--epochs",
            "1",
            "--holdout",
            "0.3",
        ],
    );
    let text = String::from_utf8_lossy(&log.stderr).into_owned();
    ok(&log);
    // Two and one training episodes of one grip; no warm-up for a trained model.
    assert!(
        text.contains("3 training episodes, 2 held out; 3 grips"),
        "{text}"
    );
    assert!(text.contains("(0 of GNN warm-up)"), "{text}");
    let held = |data: &Path| {
        ok(&run(&[
            "eval",
            "dynamics",
            "--data",
            s(data),
            "--models",
            s(&tuned_dir),
            "--json",
        ]))["episodes"]
            .clone()
    };
    assert_eq!(held(&d), serde_json::json!([2]));
    assert_eq!(held(&d2), serde_json::json!([1]));
    let err = one_line_error(&train(
        &d,
        "no-cnn",
        &tuned_dir.join("dyn-no-cnn.mpk"),
        &["--init", s(&out), "--epochs", "1"],
    ));
    assert!(err.contains("`ours` model, not `no-cnn`"), "{err}");
    let err = one_line_error(&train(
        &d,
        "ours",
        &tuned,
        &["--data", s(&d2), "--data", s(&d2), "--epochs", "1"],
    ));
    assert!(err.contains("given twice"), "{err}");
    let err = one_line_error(&run(&[
        "generate",
        "--scene",
        s(&scene),
        "--generate",
        s(&scene),
        "--episodes",
        "1",
        "--out",
        s(&tmp("never")),
    ]));
    assert!(err.contains("only a [generate] section"), "{err}");
    let _ = std::fs::remove_dir_all(&d2);

    // Files that are not what their names say.
    let bad = tmp("bad");
    std::fs::create_dir_all(&bad).unwrap();
    let eval_bad = || run(&["eval", "dynamics", "--data", s(&d), "--models", s(&bad)]);
    std::fs::copy(m.join("dyn-no-cnn.mpk"), bad.join("dyn-ours.mpk")).unwrap();
    let err = one_line_error(&eval_bad());
    assert!(
        err.contains("dyn-ours.mpk") && err.contains("`no-cnn` model, not `ours`"),
        "{err}"
    );
    let bytes = std::fs::read(&out).unwrap();
    std::fs::write(bad.join("dyn-ours.mpk"), &bytes[..bytes.len() / 2]).unwrap();
    let err = one_line_error(&eval_bad());
    assert!(err.contains("truncated"), "{err}");
    std::fs::remove_file(bad.join("dyn-ours.mpk")).unwrap();
    let err = one_line_error(&eval_bad());
    assert!(err.contains("no model files"), "{err}");
    let err = one_line_error(&train(
        &d,
        "robocook",
        &bad.join("dyn-robocook.mpk"),
        &["--resume"],
    ));
    assert!(err.contains("no checkpoint to resume from"), "{err}");
    let err = one_line_error(&train(&bad, "ours", &out, &[]));
    assert!(err.contains("not a dataset"), "{err}");
    let _ = std::fs::remove_dir_all(d);
}

/// The value at `table.key` of the TOML file `path`.
fn scene_value(path: &Path, table: &str, key: &str) -> toml::Value {
    let t: toml::Table = std::fs::read_to_string(path).unwrap().parse().unwrap();
    t[table][key].clone()
}
