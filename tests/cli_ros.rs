//! `clayform shape --robot ros` against a real ROS 1 master (issue #9): a roscore on a loopback
//! port, `tests/ros/player.py` (rospy) playing the robot and cameras from a recorded episode, and
//! the Rust node running observe → plan → grip through ROS. Then the failures: master
//! unreachable, a silent camera, a grip never acknowledged, Ctrl-C during a grip, a grip the
//! robot reports failed — each a one-line error (Ctrl-C: exit 130), and the gripper told to open
//! whenever a master was reached.
//!
//! Needs Debian's `ros-core`, `python3-rospy` and the message packages (`.ci/run` installs them).
//! Without them the test says so and passes, unless `CLAYFORM_REQUIRE_ROS=1` (set by `.ci/run`).

use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{bin, ok, one_line_error, run, s, success};

const PYTHON: &str = "/usr/bin/python3";

fn tmp(name: &str) -> PathBuf {
    common::tmp("cli-ros", name)
}

/// Whether roscore and rospy (with the message packages) are installed.
fn ros_installed() -> bool {
    let roscore = Command::new("sh")
        .args(["-c", "command -v roscore"])
        .output()
        .is_ok_and(|o| o.status.success());
    let rospy = Command::new(PYTHON)
        .args([
            "-c",
            "import rospy, sensor_msgs.msg, geometry_msgs.msg, std_msgs.msg, tf2_msgs.msg",
        ])
        .output()
        .is_ok_and(|o| o.status.success());
    roscore && rospy
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A child process stopped like a terminal would (SIGINT), then killed if it lingers.
struct Guard(Child);

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-INT", &self.0.id().to_string()])
            .status();
        let end = Instant::now() + Duration::from_secs(10);
        while Instant::now() < end {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The environment every ROS process of the test shares: loopback only, logs in the temp dir.
fn ros_env(cmd: &mut Command, master: &str) {
    cmd.env("ROS_MASTER_URI", master)
        .env("ROS_IP", "127.0.0.1")
        .env_remove("ROS_HOSTNAME")
        .env("ROS_HOME", tmp("ros_home"));
}

fn start_roscore(port: u16) -> Guard {
    let master = format!("http://127.0.0.1:{port}");
    let mut cmd = Command::new("roscore");
    cmd.args(["-p", &port.to_string()])
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    ros_env(&mut cmd, &master);
    let guard = Guard(cmd.spawn().unwrap());
    let end = Instant::now() + Duration::from_secs(30);
    while TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(Instant::now() < end, "roscore did not start on port {port}");
        std::thread::sleep(Duration::from_millis(100));
    }
    guard
}

/// The player on `data`, logging commands to `log`; returns once it is publishing.
fn start_player(master: &str, data: &Path, log: &Path, extra: &[&str]) -> Guard {
    let _ = std::fs::remove_file(log);
    let mut cmd = Command::new(PYTHON);
    cmd.arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/ros/player.py"))
        .args(["--data", s(data), "--log", s(log)])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    ros_env(&mut cmd, master);
    let guard = Guard(cmd.spawn().unwrap());
    let end = Instant::now() + Duration::from_secs(30);
    while !std::fs::read_to_string(log).is_ok_and(|t| t.contains("\"ready\"")) {
        assert!(Instant::now() < end, "the player did not start");
        std::thread::sleep(Duration::from_millis(100));
    }
    // A few frames out, so the subscriptions have something to connect to.
    std::thread::sleep(Duration::from_millis(500));
    guard
}

/// The commands the player received, one JSON value each (a line the player is still writing
/// is left for the next read).
fn commands(log: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(log)
        .unwrap()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .filter(|v: &serde_json::Value| v["type"] != "ready")
        .collect()
}

/// `clayform shape --robot ros` with the test's master and `rig`: one grip toward X.
fn shape_cmd(master: &str, rig: &Path, out: &Path) -> Command {
    let mut cmd = bin();
    cmd.args([
        "shape",
        "--robot",
        "ros",
        "--ros-master",
        master,
        "--rig",
        s(rig),
    ])
    .args([
        "--goal",
        "X",
        "--grips",
        "1",
        "--min-grips",
        "1",
        "--plan-budget",
        "1",
        "--starts",
        "1",
    ])
    .args(["--out", s(out)]);
    ros_env(&mut cmd, master);
    cmd
}

/// The same with `extra` arguments, run to completion.
fn shape(master: &str, rig: &Path, out: &Path, extra: &[&str]) -> Output {
    shape_cmd(master, rig, out).args(extra).output().unwrap()
}

/// The shipped rig with `from` replaced by `to`.
fn rig_with(name: &str, from: &str, to: &str) -> PathBuf {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/rig.toml")).unwrap();
    assert!(text.contains(from), "{from}");
    let p = tmp(name);
    std::fs::write(&p, text.replace(from, to)).unwrap();
    p
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

#[test]
fn observe_plan_grip_through_ros() {
    if !ros_installed() {
        assert!(
            std::env::var_os("CLAYFORM_REQUIRE_ROS").is_none(),
            "CLAYFORM_REQUIRE_ROS is set but roscore or rospy is missing (apt-get install ros-core python3-rospy python3-sensor-msgs python3-geometry-msgs python3-std-msgs python3-tf2-msgs)"
        );
        eprintln!("cli_ros: skipped: roscore or rospy not installed (see .ci/run)");
        return;
    }
    // A recorded episode: one grip, 160×120 views.
    let data = tmp("ds");
    common::one_grip_dataset(&data, 1);
    let rig = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/rig.toml"));

    // No master: refused at once, in one line.
    let out = tmp("no-master");
    let dead = format!("http://127.0.0.1:{}", free_port());
    let err = one_line_error(&shape(&dead, &rig, &out, &[]));
    assert!(err.contains(&format!("ROS master {dead}")), "{err}");
    assert!(err.contains("connection refused"), "{err}");
    assert!(!out.join("metrics.json").exists());

    let port = free_port();
    let _roscore = start_roscore(port);
    let master = format!("http://127.0.0.1:{port}");
    let log = tmp("commands.jsonl");

    // One observe → plan → grip → observe cycle.
    {
        let _player = start_player(&master, &data, &log, &[]);
        let out = tmp("run");
        let j = ok(&shape(&master, &rig, &out, &[]));
        assert_eq!(j["robot"], "ros");
        let per = j["per_grip"].as_array().unwrap();
        assert_eq!(per.len(), 1, "{j}");
        let g: Vec<f64> = per[0]["grip"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        // What the robot received is the grip the run reports.
        let cmds = commands(&log);
        let grip = cmds.iter().find(|c| c["type"] == "grip").expect("a grip");
        assert_eq!(grip["seq"], 1);
        assert_eq!(grip["frame_id"], "world");
        for a in 0..3 {
            assert!(
                close(grip["position"][a].as_f64().unwrap(), g[a]),
                "{grip} vs {g:?}"
            );
        }
        let q = &grip["orientation"];
        let rz = 2.0 * q[2].as_f64().unwrap().atan2(q[3].as_f64().unwrap());
        assert!(
            close(rz.rem_euclid(std::f64::consts::TAU), g[3]),
            "{q} vs {}",
            g[3]
        );
        assert!(close(grip["width"].as_f64().unwrap(), g[4]));
        assert_eq!(cmds.last().unwrap()["data"], "open", "{cmds:?}");
        // The finger poses came back over tf: the recorded episode's, exactly.
        let executed: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("executed.json")).unwrap())
                .unwrap();
        let samples = executed[0]["fingers"].as_array().unwrap();
        let episode: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(data.join("ep_0000/episode.json")).unwrap(),
        )
        .unwrap();
        let recorded = &episode["frames"][1];
        assert!(samples.len() >= 30, "{} samples", samples.len());
        for a in 0..3 {
            assert!(close(
                samples[0]["left"][a].as_f64().unwrap(),
                recorded["left"][a].as_f64().unwrap()
            ));
            assert!(close(
                samples[0]["right"][a].as_f64().unwrap(),
                recorded["right"][a].as_f64().unwrap()
            ));
        }
        // The state came from the recorded images through the rig's calibration: the final
        // observation lies on the recorded particles of the frame after the grip, as close as
        // the RGB-D pipeline gets offline (CD ≈ 7.6 mm, EMD ≈ 4.4 mm between its 300 points and
        // the particles' FPS: docs/RESULTS.md, static-occ-gt).
        let last = episode["grips"][0]["frames"][1].as_u64().unwrap();
        let truth = tmp("truth.npy");
        success(&run(&[
            "fps",
            s(&data.join(format!("ep_0000/frames/{last:06}/particles.npy"))),
            "--k",
            "300",
            "--out",
            s(&truth),
        ]));
        let m = ok(&run(&[
            "metrics",
            s(&out.join("final_observed.npy")),
            s(&truth),
        ]));
        assert!(m["cd"].as_f64().unwrap() < 0.010, "{m}");
        assert!(m["emd"].as_f64().unwrap() < 0.006, "{m}");
        let html = std::fs::read_to_string(out.join("report.html")).unwrap();
        for part in html.split("src=\"").skip(1) {
            let name = part.split('"').next().unwrap();
            assert!(out.join(name).is_file(), "{name}");
        }
    }

    // A camera that never publishes: named, with its topic; the gripper still told to open.
    {
        let _player = start_player(&master, &data, &log, &["--silent", "top"]);
        let rig = rig_with("rig-short.toml", "timeout_s = 10.0", "timeout_s = 2.0");
        let out = tmp("silent");
        let err = one_line_error(&shape(&master, &rig, &out, &[]));
        assert!(
            err.contains("camera `top`: no message on /top/color/image_raw"),
            "{err}"
        );
        assert!(!out.join("metrics.json").exists());
        assert_eq!(commands(&log).last().unwrap()["data"], "open");
    }

    // A grip never acknowledged.
    {
        let _player = start_player(&master, &data, &log, &["--no-ack"]);
        let rig = rig_with(
            "rig-ack.toml",
            "grip_timeout_s = 120.0",
            "grip_timeout_s = 3.0",
        );
        let out = tmp("no-ack");
        let err = one_line_error(&shape(&master, &rig, &out, &[]));
        assert!(
            err.contains("grip 1: not acknowledged on /clayform/grip_done within 3 s"),
            "{err}"
        );
        let cmds = commands(&log);
        assert!(cmds.iter().any(|c| c["type"] == "grip"), "{cmds:?}");
        assert_eq!(cmds.last().unwrap()["data"], "open");
        assert!(!out.join("metrics.json").exists());
    }

    // Interrupted (Ctrl-C) while the robot holds the object: the gripper is told to open.
    {
        let _player = start_player(&master, &data, &log, &["--no-ack"]);
        let out = tmp("interrupted");
        let child = shape_cmd(&master, &rig, &out)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let end = Instant::now() + Duration::from_secs(60);
        while !commands(&log).iter().any(|c| c["type"] == "grip") {
            assert!(Instant::now() < end, "no grip arrived");
            std::thread::sleep(Duration::from_millis(100));
        }
        success(
            &Command::new("kill")
                .args(["-INT", &child.id().to_string()])
                .output()
                .unwrap(),
        );
        let done = child.wait_with_output().unwrap();
        assert_eq!(
            done.status.code(),
            Some(130),
            "{}",
            String::from_utf8_lossy(&done.stderr)
        );
        assert_eq!(commands(&log).last().unwrap()["data"], "open");
        assert!(!out.join("metrics.json").exists());
    }

    // A grip the robot reports failed.
    {
        let _player = start_player(&master, &data, &log, &["--fail"]);
        let out = tmp("failed");
        let err = one_line_error(&shape(&master, &rig, &out, &[]));
        assert!(
            err.contains("grip 1: the robot reported it failed: the arm is in a protective stop"),
            "{err}"
        );
        assert_eq!(commands(&log).last().unwrap()["data"], "open");
    }
}

#[test]
fn bad_rigs_are_refused_in_one_line() {
    let out = tmp("bad-rig");
    let master = format!("http://127.0.0.1:{}", free_port());
    let missing = tmp("no-such-rig.toml");
    let err = one_line_error(&shape(&master, &missing, &out, &[]));
    assert!(err.contains("no-such-rig.toml"), "{err}");
    let bad = rig_with(
        "bad.toml",
        "[[camera]]\nname = \"top\"",
        "[[camera]]\nname = \"top\"\nfov = 1",
    );
    let err = one_line_error(&shape(&master, &bad, &out, &[]));
    assert!(err.contains("bad.toml") && err.contains("fov"), "{err}");
    let err = one_line_error(&shape(&master, &missing, &out, &["--state", "oracle"]));
    assert!(err.contains("--state oracle needs the simulator"), "{err}");
    let err = one_line_error(&run(&[
        "shape",
        "--goal",
        "X",
        "--robot",
        "ur5",
        "--out",
        s(&out),
    ]));
    assert!(
        err.contains("invalid value 'ur5' for '--robot <ROBOT>' [possible values: sim, ros]"),
        "{err}"
    );
}

#[test]
fn the_shipped_rig_is_the_tabletop_cameras() {
    // configs/rig.toml is what `clayform rig` writes for the default scene (the player's
    // recordings are rendered from those cameras): regenerate it when the scene's cameras change.
    let out = tmp("rig.toml");
    success(&run(&[
        "rig",
        "--scene",
        "configs/tabletop.toml",
        "--out",
        s(&out),
    ]));
    let shipped =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/rig.toml")).unwrap();
    assert_eq!(std::fs::read_to_string(&out).unwrap(), shipped);
}
