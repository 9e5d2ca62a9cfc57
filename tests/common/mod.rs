//! Helpers shared by the command-line tests: run the built binary, read its JSON line, check its
//! one-line errors.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

/// The binary under test.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_clayform"))
}

/// Runs it to completion.
pub fn run(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

pub mod scratch;

/// A path in this test binary's own temporary directory, removed when the binary exits.
pub fn tmp(suite: &str, name: &str) -> PathBuf {
    scratch::path(suite, name)
}

/// A path as `&str`.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The run succeeded (else its stderr is the failure message).
pub fn success(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The run succeeded; its last stdout line parsed as JSON.
pub fn ok(out: &Output) -> Value {
    success(out);
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(text.lines().last().unwrap()).unwrap()
}

/// The run failed with exactly one line on stderr; returns it.
pub fn one_line_error(out: &Output) -> String {
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    err
}

/// Asserts that `clayform CMD ARGS --out OUT` fails with one line containing `want`.
pub fn refused(cmd: &str, args: &[&str], out: &Path, want: &str) {
    let all: Vec<&str> = std::iter::once(cmd)
        .chain(args.iter().copied())
        .chain(["--out", s(out)])
        .collect();
    let err = one_line_error(&run(&all));
    assert!(err.contains(want), "{err}");
}

/// `clayform shape --goal GOAL --state STATE` for one grip (at least one: `--min-grips 1`),
/// with a 1 s planning budget, into `out`, with `extra` arguments.
pub fn one_grip_run(goal: &str, state: &str, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "shape",
        "--goal",
        goal,
        "--grips",
        "1",
        "--min-grips",
        "1",
        "--state",
        state,
        "--plan-budget",
        "1",
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    run(&args)
}

/// A fresh dataset in `dir` of `episodes` one-grip episodes of the tabletop scene, 160 × 120
/// views, seed 4 (the scene file goes beside it as `one-grip.toml`).
pub fn one_grip_dataset(dir: &Path, episodes: usize) {
    one_grip_dataset_with(dir, episodes, 4, &[]);
}

/// [`one_grip_dataset`] with another seed and further `generate` arguments.
pub fn one_grip_dataset_with(dir: &Path, episodes: usize, seed: u64, extra: &[&str]) {
    let _ = std::fs::remove_dir_all(dir);
    let scene = dir.with_file_name("one-grip.toml");
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/tabletop.toml"
    ))
    .unwrap()
    .replace("grips = 3", "grips = 1");
    std::fs::write(&scene, text).unwrap();
    let (n, seed) = (episodes.to_string(), seed.to_string());
    let mut args = vec![
        "generate",
        "--scene",
        s(&scene),
        "--episodes",
        &n,
        "--resolution",
        "160x120",
        "--seed",
        &seed,
        "--out",
        s(dir),
    ];
    args.extend_from_slice(extra);
    ok(&run(&args));
}
