//! Temporary directories for tests, one per suite and process, removed when the test process
//! exits — passing or failing, since the harness ends failed runs with `exit` too — so repeated
//! runs do not fill the disk. Set `CLAYFORM_KEEP_TMP` to keep them for a look after a failure.
//!
//! Shared by the workspace's test binaries through `#[path]`: the crates' own tests include it
//! from here.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Mutex;

static DIRS: Mutex<BTreeMap<String, PathBuf>> = Mutex::new(BTreeMap::new());

unsafe extern "C" {
    /// The C library's exit hook (std links it on every platform the project builds for).
    fn atexit(callback: extern "C" fn()) -> std::ffi::c_int;
}

extern "C" fn remove_all() {
    if let Ok(dirs) = DIRS.lock() {
        for dir in dirs.values() {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

/// `name` inside this process's directory for `suite`, which exists.
pub fn path(suite: &str, name: &str) -> PathBuf {
    let mut dirs = DIRS.lock().unwrap_or_else(|e| e.into_inner());
    if dirs.is_empty() && std::env::var_os("CLAYFORM_KEEP_TMP").is_none() {
        // SAFETY: `remove_all` is a plain function that neither unwinds nor calls `exit`.
        unsafe { atexit(remove_all) };
    }
    let dir = dirs
        .entry(suite.to_owned())
        .or_insert_with(|| {
            std::env::temp_dir().join(format!("clayform-{suite}-{}", std::process::id()))
        })
        .clone();
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}
