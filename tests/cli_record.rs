//! `--record FILE.rrd` (issue #33): with the `rerun` feature (`cargo test --release --features
//! rerun --test cli_record`), a one-grip run's recording read back with rerun's own decoder
//! holds every entity on its timelines; without it, the flag is refused in one line and writes
//! nothing. The writer itself is tested in `clayform-record` (`.ci/run` runs that with the
//! feature); this test checks what a run gives it.

mod common;
use common::{s, tmp};

/// `clayform shape` for one grip on T with a recording to `rrd`.
fn recorded(out: &std::path::Path, rrd: &std::path::Path) -> std::process::Output {
    common::one_grip_run("T", "occ-gt", out, &["--record", s(rrd)])
}

#[cfg(feature = "rerun")]
#[test]
fn a_recording_holds_every_entity_of_the_run() {
    let out = tmp("cli-record", "t");
    let rrd = tmp("cli-record", "run.rrd");
    let j = common::ok(&recorded(&out, &rrd));
    assert_eq!(j["per_grip"].as_array().unwrap().len(), 1);
    assert!(!rrd.with_extension("rrd.partial").exists());

    // Entity → the timelines it was logged on, from rerun's own reader.
    let entities = clayform_record::entities(&rrd).unwrap();
    let on = |entity: &str, timeline: &str| {
        let t = entities
            .get(entity)
            .unwrap_or_else(|| panic!("no {entity} in {:?}", entities.keys()));
        assert!(t.contains(timeline), "{entity} not on {timeline}: {t:?}");
    };
    // The goal is static: on no timeline.
    for e in ["/goal/points", "/goal/occupancy"] {
        assert!(entities.contains_key(e), "no {e} in {:?}", entities.keys());
    }
    for e in [
        "/state/points",
        "/state/occupancy",
        "/state/observed",
        "/grips/planned",
        "/grips/executed",
        "/scores/iou_2mm",
        "/scores/iou_4mm",
        "/scores/silhouette_iou",
        "/scores/height_mae_mm",
        "/scores/emd_mm",
        "/scores/cd_mm",
    ] {
        on(e, "grip");
    }
    on("/gripper/fingers", "time");
    // Every camera of the scene: its pose and pinhole, and its image.
    let cameras: Vec<&String> = entities
        .keys()
        .filter(|e| e.starts_with("/cameras/") && e.ends_with("/image"))
        .collect();
    assert_eq!(cameras.len(), 6, "{:?}", entities.keys());
    for c in cameras {
        on(c, "grip");
        on(c.trim_end_matches("/image"), "grip");
    }
}

#[cfg(not(feature = "rerun"))]
#[test]
fn without_the_feature_record_is_refused_in_one_line() {
    let out = tmp("cli-record", "t");
    let rrd = tmp("cli-record", "run.rrd");
    let err = common::one_line_error(&recorded(&out, &rrd));
    assert!(err.contains("--features rerun"), "{err}");
    assert!(!rrd.exists() && !rrd.with_extension("rrd.partial").exists());
    assert!(!out.join("metrics.json").exists());
}

#[test]
fn a_recording_is_named_rrd() {
    let out = tmp("cli-record", "bad");
    let err = common::one_line_error(&recorded(&out, &tmp("cli-record", "run.txt")));
    assert!(err.contains("ends in .rrd"), "{err}");
}
