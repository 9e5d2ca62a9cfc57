//! Generates the ROS 1 message types from the vendored `.msg` files (`msg/`), so the crate builds
//! without a ROS installation.

use std::path::PathBuf;

fn main() {
    let dir =
        PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it")).join("msg");
    println!("cargo:rerun-if-changed={}", dir.display());
    let (tokens, files) =
        roslibrust_codegen::find_and_generate_ros_messages_without_ros_package_path(vec![
            dir.clone(),
        ])
        .unwrap_or_else(|e| panic!("generating ROS messages from {}: {e}", dir.display()));
    for f in files {
        println!("cargo:rerun-if-changed={}", f.display());
    }
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets it")).join("ros_msgs.rs");
    std::fs::write(&out, tokens.to_string())
        .unwrap_or_else(|e| panic!("writing {}: {e}", out.display()));
}
