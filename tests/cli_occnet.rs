//! The occupancy network through the CLI: train (checkpoint, resume), eval, predict, and the
//! refusals of bad input; the shipped network against the simulator's oracle on episodes it
//! never saw, and its Table I state beside `crop`'s.

mod common;

use std::path::{Path, PathBuf};

use common::{ok, one_line_error, run, s, success};

fn tmp(name: &str) -> PathBuf {
    common::tmp("occnet", name)
}

/// A two-episode one-grip dataset with occ_gt.npy every 10 frames (shared by the tests).
fn dataset() -> PathBuf {
    static ONCE: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    ONCE.get_or_init(|| {
        let d = tmp("ds");
        common::one_grip_dataset(&d, 2);
        success(&run(&["occgt", s(&d), "--every", "10"]));
        d
    })
    .clone()
}

/// `clayform eval occnet --data D --model M [extra]`'s JSON line.
fn eval(d: &Path, model: &str, extra: &[&str]) -> serde_json::Value {
    let mut a = vec!["eval", "occnet", "--data", s(d), "--model", model];
    a.extend_from_slice(extra);
    ok(&run(&a))
}

fn read_npy_header(p: &Path) -> String {
    let b = std::fs::read(p).unwrap();
    String::from_utf8_lossy(&b[..128.min(b.len())]).into_owned()
}

#[test]
fn train_resume_eval_predict() {
    let d = dataset();
    let model = tmp("net.mpk");
    let train = |extra: &[&str]| {
        let mut a = vec![
            "train",
            "occnet",
            "--data",
            s(&d),
            "--out",
            s(&model),
            "--holdout",
            "0.5",
        ];
        a.extend_from_slice(extra);
        run(&a)
    };
    let first = ok(&train(&["--epochs", "1"]));
    assert_eq!(first["epochs"], 1);
    assert_eq!(first["train_episodes"], serde_json::json!([0]));
    assert_eq!(first["held_out"], serde_json::json!([1]));
    assert_eq!(first["frames"], 5);
    assert!(model.is_file() && model.with_extension("loss.png").is_file());
    // One more epoch from the checkpoint keeps the first epoch's loss.
    let second = ok(&train(&["--epochs", "2", "--resume"]));
    assert_eq!(second["epochs"], 2);
    assert_eq!(second["loss"][0], first["loss"][0]);

    // Held-out frames only: episode 1's five labelled frames.
    let e = eval(&d, s(&model), &[]);
    assert_eq!(e["frames"], 5);
    for side in ["vs_oracle", "vs_gt"] {
        for k in [
            "plasticine_iou",
            "gripper_iou",
            "plane_iou",
            "geometric_iou",
            "miou",
        ] {
            let v = e[side][k].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&v), "{side}.{k} = {v}");
        }
    }
    assert!(d.join("eval_occnet.png").is_file());
    let all = eval(&d, s(&model), &["--all"]);
    assert_eq!(all["frames"], 10);

    let out = tmp("occ.npy");
    success(&run(&[
        "predict",
        "--data",
        s(&d),
        "--episode",
        "1",
        "--frame",
        "20",
        "--out",
        s(&out),
        "--model",
        s(&model),
    ]));
    assert!(read_npy_header(&out).contains("'descr': '|u1'"));
    assert!(read_npy_header(&out).contains("(100, 100, 40, )"));
    let prob = out.with_extension("prob.npy");
    assert!(read_npy_header(&prob).contains("'descr': '<f4'"));
    assert!(out.with_extension("png").is_file());
    // Every class index a class; probabilities in [0, 1].
    let classes = std::fs::read(&out).unwrap();
    assert!(classes[classes.len() - 400_000..].iter().all(|&c| c < 4));
    let p = std::fs::read(&prob).unwrap();
    let floats = &p[p.len() - 1_600_000..];
    assert!(floats.chunks(4).all(|b| {
        let v = f32::from_le_bytes(b.try_into().unwrap());
        (0.0..=1.0).contains(&v)
    }));
}

#[test]
fn bad_input_is_refused_in_one_line() {
    let d = dataset();
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/models/occnet.mpk");
    let predict = |data: &Path, model: &str, out: &Path| {
        run(&[
            "predict",
            "--data",
            s(data),
            "--episode",
            "0",
            "--frame",
            "10",
            "--out",
            s(out),
            "--model",
            model,
        ])
    };
    // A truncated network file.
    let cut = tmp("cut.mpk");
    let bytes = std::fs::read(shipped).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = tmp("bad.npy");
    let e = one_line_error(&predict(&d, s(&cut), &out));
    assert!(e.contains("cut.mpk") && e.contains("truncated"), "{e}");
    assert!(!out.exists());
    // A device this build cannot run on (`--device` is global: before or after the command).
    let args = [
        "predict",
        "--data",
        s(&d),
        "--episode",
        "0",
        "--frame",
        "10",
        "--out",
        s(&out),
    ];
    #[cfg(not(feature = "cuda"))]
    for a in [
        [&["--device", "cuda"][..], &args].concat(),
        [&args[..], &["--device", "cuda:1"]].concat(),
    ] {
        let e = one_line_error(&run(&a));
        assert!(
            e.contains("built without CUDA") && e.contains("--features cuda"),
            "{e}"
        );
        assert!(!out.exists());
    }
    let o = run(&[&["--device", "gpu"][..], &args].concat());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("expected cpu, cuda or cuda:N"),
        "{e}"
    );
    // A dynamics model is not an occupancy network.
    let dyn_model = concat!(env!("CARGO_MANIFEST_DIR"), "/models/dyn-ours.mpk");
    let e = one_line_error(&predict(&d, dyn_model, &out));
    assert!(e.contains("not a clayform occupancy network file"), "{e}");

    // A copy of the dataset to break.
    let bad = tmp("broken");
    let _ = std::fs::remove_dir_all(&bad);
    copy_dir(&d, &bad);
    // A view of the wrong size.
    let f = bad.join("ep_0000/frames/000010/cam2.rgb.png");
    let small = image_png(80, 60);
    std::fs::write(&f, small).unwrap();
    let e = one_line_error(&predict(&bad, shipped, &out));
    assert!(
        e.contains("view 2 is 80x60 but its camera's intrinsics are for 160x120"),
        "{e}"
    );
    assert!(!out.exists());
    // A camera file whose first camera looks away from the workspace.
    let manifest = bad.join("manifest.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    let ext = &mut m["cameras"][0]["extrinsics"];
    // Turn the camera half round about its x axis: it now looks up, away from the plane.
    for r in 0..3 {
        for c in 1..3 {
            let v = ext[r][c].as_f64().unwrap();
            ext[r][c] = serde_json::json!(-v);
        }
    }
    std::fs::write(&manifest, serde_json::to_string(&m).unwrap()).unwrap();
    let e = one_line_error(&predict(&bad, shipped, &out));
    assert!(
        e.contains("camera 0 looks away from the network's workspace"),
        "{e}"
    );
    // Three cameras above the plane: the network takes four views.
    m["cameras"].as_array_mut().unwrap().remove(0);
    std::fs::write(&manifest, serde_json::to_string(&m).unwrap()).unwrap();
    let e = one_line_error(&predict(&bad, shipped, &out));
    assert!(
        e.contains("3 cameras above the plane") && e.contains("takes 4 views"),
        "{e}"
    );
    assert!(!out.exists());
}

/// The shipped network on episodes of a dataset it never saw (another seed, rendered at half
/// its training resolution): the RGB views alone recover the plasticine.
#[test]
fn shipped_network_sees_the_plasticine() {
    let d = dataset();
    let e = eval(
        &d,
        concat!(env!("CARGO_MANIFEST_DIR"), "/models/occnet.mpk"),
        &[],
    );
    assert_eq!(e["frames"], 10);
    let p = e["vs_oracle"]["plasticine_iou"].as_f64().unwrap();
    let plane = e["vs_oracle"]["plane_iou"].as_f64().unwrap();
    // The acceptance level of issue #7 (0.70); on its own held-out episodes it scores 0.91.
    assert!(p > 0.7, "plasticine IoU {p}: {e}");
    assert!(plane > 0.95, "plane IoU {plane}: {e}");

    // Table I's row from the colour images alone, every frame (the known fingers and their
    // sweep cleared), scored like RoboCraft's `crop` from the same cameras' depth: within 5 %
    // of it on EMD, DCD and CD (on data/table1 within 1 %).
    let row = |m: &str| ok(&run(&["eval", "state", s(&d), "--method", m]));
    let (pred, crop) = (row("occ-pred"), row("crop"));
    assert_eq!(
        (pred["frames"].as_u64(), crop["frames"].as_u64()),
        (Some(82), Some(82))
    );
    for metric in ["emd", "dcd", "cd"] {
        let (a, b) = (
            pred[metric]["mean"].as_f64().unwrap(),
            crop[metric]["mean"].as_f64().unwrap(),
        );
        assert!((a / b - 1.0).abs() < 0.05, "{metric}: {pred} vs {crop}");
    }
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let t = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &t);
        } else {
            std::fs::copy(e.path(), t).unwrap();
        }
    }
}

/// A grey PNG of `w × h`.
fn image_png(w: u32, h: u32) -> Vec<u8> {
    let p = tmp(&format!("grey-{w}x{h}.png"));
    let img = clayform_geom::io::png::RgbImage {
        width: w,
        height: h,
        data: vec![128; (w * h * 3) as usize],
    };
    clayform_geom::io::png::write_rgb(&p, &img).unwrap();
    std::fs::read(p).unwrap()
}
