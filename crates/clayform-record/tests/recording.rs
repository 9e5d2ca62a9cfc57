//! A recording read back with rerun's own decoder holds every entity it was given, each on its
//! timeline (with the `rerun` feature: `cargo test -p clayform-record --features rerun`); an
//! unfinished one leaves no file; without the feature, nothing is written and the refusal is
//! one line.

// The run is written only with the feature.
#![cfg_attr(not(feature = "rerun"), allow(dead_code, unused_imports))]

use clayform_record::{Capsules, Cloud, Moment, Recorder, Recording, Segment, View};

#[path = "../../../tests/common/scratch.rs"]
mod scratch;

fn tmp(name: &str) -> std::path::PathBuf {
    scratch::path("record", name)
}

fn cloud(n: usize) -> Cloud {
    Cloud {
        points: (0..n).map(|i| [i as f32 * 1e-3, 0.0, 0.01]).collect(),
        radius: 1e-3,
        colour: [40, 90, 220],
    }
}

/// Two moments of a run: two cameras, clouds, scores, a grip and the fingers closing.
fn run() -> Recording {
    let view = |name: &str| View {
        name: format!("cameras/{name}"),
        translation: [0.0, 0.0, 0.5],
        rotation: [1.0, 0.0, 0.0, 0.0],
        focal: [300.0, 300.0],
        principal_point: [160.0, 120.0],
        size: [320, 240],
        rgb: vec![128; 320 * 240 * 3],
    };
    let moment = |k: i64| Moment {
        grip: k,
        time: 2.0 * k as f64,
        views: vec![view("top"), view("left")],
        clouds: vec![
            ("state/points".into(), cloud(300)),
            ("state/occupancy".into(), cloud(50)),
        ],
        scalars: vec![("scores/iou_2mm".into(), 0.4 + 0.1 * k as f64)],
        segments: vec![(
            "grips/executed".into(),
            Segment {
                ends: [[-0.02, 0.0, 0.01], [0.02, 0.0, 0.01]],
                radius: 2e-3,
                colour: [220, 40, 30],
                label: "executed".into(),
            },
        )],
        capsules: vec![Capsules {
            name: "gripper/fingers".into(),
            length: 0.08,
            radius: 0.0075,
            colour: [200, 60, 40],
            poses: (0..5)
                .map(|i| {
                    let x = 0.04 - 0.005 * i as f32;
                    (0.1 * i as f64, vec![[-x, 0.0, 0.01], [x, 0.0, 0.01]])
                })
                .collect(),
        }],
    };
    Recording {
        statics: vec![("goal/points".into(), cloud(300))],
        moments: vec![moment(0), moment(1)],
    }
}

#[cfg(feature = "rerun")]
#[test]
fn a_recording_holds_every_entity_on_its_timeline() {
    let path = tmp("run.rrd");
    let r = Recorder::create(&path, "clayform-record test").unwrap();
    r.log("", &run()).unwrap();
    r.log("T", &run()).unwrap();
    assert_eq!(r.finish().unwrap(), path);
    assert!(!path.with_extension("rrd.partial").exists());

    let entities = clayform_record::entities(&path).unwrap();
    for prefix in ["", "/T"] {
        let on = |entity: &str, timeline: &str| {
            let e = format!("{prefix}{entity}");
            let t = entities
                .get(&e)
                .unwrap_or_else(|| panic!("no {e} in {:?}", entities.keys()));
            assert!(t.contains(timeline), "{e} not on {timeline}: {t:?}");
        };
        // Static: on no timeline.
        let goal = format!("{prefix}/goal/points");
        assert_eq!(entities.get(&goal).map(|t| t.len()), Some(0), "{goal}");
        for e in [
            "/cameras/top",
            "/cameras/top/image",
            "/cameras/left",
            "/cameras/left/image",
            "/state/points",
            "/state/occupancy",
            "/scores/iou_2mm",
            "/grips/executed",
        ] {
            on(e, "grip");
        }
        on("/gripper/fingers", "time");
    }
}

#[cfg(feature = "rerun")]
#[test]
fn an_unfinished_recording_leaves_no_file() {
    let path = tmp("unfinished.rrd");
    let r = Recorder::create(&path, "clayform-record test").unwrap();
    r.log("", &run()).unwrap();
    drop(r);
    assert!(!path.exists() && !path.with_extension("rrd.partial").exists());
}

#[cfg(not(feature = "rerun"))]
#[test]
fn without_the_feature_a_recording_is_refused_in_one_line() {
    let path = tmp("refused.rrd");
    let err = Recorder::create(&path, "clayform-record test")
        .err()
        .expect("refused")
        .to_string();
    assert!(
        err.contains("--features rerun") && !err.contains('\n'),
        "{err}"
    );
    assert!(!path.exists() && !path.with_extension("rrd.partial").exists());
}

#[test]
fn a_recording_is_named_rrd() {
    let err = Recorder::create(&tmp("run.txt"), "clayform-record test")
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("ends in .rrd"), "{err}");
}
