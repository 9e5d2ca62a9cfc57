//! `clayform generate`, `verify` and `view` as a user runs them (issue #4): a two-episode
//! dataset at 160×120, made again as two concurrent shards, one killed and resumed,
//! byte-identical to the uninterrupted run; checksums that catch a flipped byte; files that numpy
//! and an independent PNG decoder read.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use clayform_geom::io::npy::read_array;
use clayform_geom::io::png::{read_depth, read_rgb};
use serde_json::Value;

mod common;
use common::{bin, ok, one_line_error, run, s};

fn tmp(name: &str) -> PathBuf {
    common::tmp("cli-data", name)
}

/// Every file under `dir`, relative, sorted.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

const GEN: &[&str] = &[
    "generate",
    "--episodes",
    "2",
    "--resolution",
    "160x120",
    "--seed",
    "5",
];

#[test]
fn generate_kill_resume_verify_view() {
    let a = tmp("a");
    let b = tmp("b");
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);

    // Uninterrupted.
    let summary = ok(&run(&[GEN, &["--out", s(&a)]].concat()));
    assert_eq!(summary["generated"], serde_json::json!([0, 1]));
    assert_eq!(summary["frames"], 242);

    // The same dataset as two shards running at once into one directory, shard 1 killed in
    // the middle of its episode and resumed with the same arguments.
    let spawn = |shard: &str| {
        bin()
            .args([GEN, &["--out", s(&b), "--shard", shard]].concat())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    };
    let shard0 = spawn("0/2");
    let mut shard1 = spawn("1/2");
    let marker = b.join("ep_0001.partial/frames/000030/particles.npy");
    let t0 = Instant::now();
    while !marker.exists() {
        assert!(t0.elapsed() < Duration::from_secs(600), "no progress");
        assert!(
            shard1.try_wait().unwrap().is_none(),
            "finished before it could be killed"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    shard1.kill().unwrap();
    shard1.wait().unwrap();
    let first = ok(&shard0.wait_with_output().unwrap());
    assert_eq!(first["generated"], serde_json::json!([0]));
    assert!(b.join("ep_0000/episode.json").is_file());
    assert!(b.join("ep_0001.partial").is_dir());
    let resumed = ok(&run(&[GEN, &["--out", s(&b), "--shard", "1/2"]].concat()));
    assert_eq!(resumed["redone"], serde_json::json!([1]));
    assert_eq!(resumed["generated"], serde_json::json!([1]));
    let again = ok(&run(&[GEN, &["--out", s(&b), "--shard", "1/2"]].concat()));
    assert_eq!(again["skipped"], serde_json::json!([1]));
    assert_eq!(again["generated"], serde_json::json!([]));

    // Byte-identical to the uninterrupted, unsharded run, file for file; each shard wrote its
    // own preview.
    let (fa, fb) = (files(&a), files(&b));
    let data = |f: &Vec<PathBuf>| -> Vec<PathBuf> {
        f.iter()
            .filter(|p| !p.to_string_lossy().starts_with("preview"))
            .cloned()
            .collect()
    };
    assert_eq!(data(&fa), data(&fb));
    assert_eq!(data(&fa).len(), 2 * 121 * 14 + 2 + 3, "{:?}", &fa[..5]);
    for f in &data(&fa) {
        assert!(
            std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(),
            "{} differs",
            f.display()
        );
    }
    assert_eq!(
        std::fs::read(a.join("preview.png")).unwrap(),
        std::fs::read(b.join("preview.shard-0-of-2.png")).unwrap()
    );
    assert!(b.join("preview.shard-1-of-2.png").is_file());

    // A run with other arguments into the same directory is refused.
    let err = one_line_error(&run(&[
        "generate",
        "--episodes",
        "2",
        "--resolution",
        "160x120",
        "--seed",
        "6",
        "--out",
        s(&b),
    ]));
    assert!(
        err.contains("dataset.json") && err.contains("other arguments"),
        "{err}"
    );

    // verify: clean, then a flipped byte is caught and named.
    let report = ok(&run(&["verify", s(&b)]));
    assert_eq!(report["problems"], serde_json::json!([]));
    assert_eq!(report["files_checked"], 2 * 121 * 14 + 2);
    let victim = b.join("ep_0000/frames/000005/cam2.rgb.png");
    let mut bytes = std::fs::read(&victim).unwrap();
    let k = bytes.len() / 2;
    bytes[k] ^= 0x01;
    std::fs::write(&victim, &bytes).unwrap();
    let out = run(&["verify", s(&b)]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("ep_0000/frames/000005/cam2.rgb.png") && err.contains("sha256"),
        "{err}"
    );
    std::fs::remove_file(b.join("ep_0001/frames/000100/particles.npy")).unwrap();
    let err = String::from_utf8_lossy(&run(&["verify", s(&b)]).stderr).into_owned();
    assert!(err.contains("ep_0001/frames/000100/particles.npy"), "{err}");

    // view: a sheet of 6 RGB + 6 depth + oracle views.
    let sheet = tmp("sheet.png");
    let out = run(&[
        "view",
        s(&a),
        "--episode",
        "1",
        "--frame",
        "45",
        "--out",
        s(&sheet),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let img = read_rgb(&sheet).unwrap();
    assert_eq!((img.width, img.height), (6 * 164 + 4, 3 * 124 + 4));
    let err = one_line_error(&run(&[
        "view",
        s(&a),
        "--episode",
        "1",
        "--frame",
        "121",
        "--out",
        s(&sheet),
    ]));
    assert!(err.contains("no frame 121"), "{err}");
    let err = one_line_error(&run(&["view", s(&a), "--episode", "7", "--out", s(&sheet)]));
    assert!(err.contains("ep_0007"), "{err}");

    check_contents(&a);
    check_with_python(&a);
}

/// The records and arrays say what the issue asks: 121 frames, three grips of 40 frames, the
/// fingers down in grip frames, particles conserved, oracle classes in range and touching.
fn check_contents(dir: &Path) {
    let manifest: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["cameras"].as_array().unwrap().len(), 6);
    let k = &manifest["cameras"][0]["intrinsics"];
    assert_eq!(k[2][2], 1.0);
    assert_eq!(manifest["cameras"][0]["width"], 160);
    let ep: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("ep_0001/episode.json")).unwrap())
            .unwrap();
    assert_eq!(ep["frames"].as_array().unwrap().len(), 121);
    assert_eq!(ep["grips"].as_array().unwrap().len(), 3);
    assert_eq!(ep["grips"][1]["frames"], serde_json::json!([41, 80]));
    let f45 = &ep["frames"][45];
    assert_eq!(f45["grip"], 1);
    assert_eq!(f45["phase"], "close");
    assert!(f45["left"].is_array());
    let n = ep["particles"].as_u64().unwrap() as usize;
    for f in [0, 68, 120] {
        let fdir = dir.join(format!("ep_0001/frames/{f:06}"));
        let p = read_array::<f32>(&fdir.join("particles.npy")).unwrap();
        assert_eq!(p.shape, vec![n, 3]);
        let occ = read_array::<u8>(&fdir.join("occ_oracle.npy")).unwrap();
        assert_eq!(occ.shape, vec![100, 100, 40]);
        assert!(occ.data.iter().all(|&c| c <= 3));
        let count = |c: u8| occ.data.iter().filter(|&&v| v == c).count();
        // About the object's volume in 2 mm voxels (a 70 × 70 × 25 mm slab, scaled ±15 %).
        assert!(count(1) > 6000 && count(1) < 25000, "{}", count(1));
        assert_eq!(
            count(3)
                + (0..100 * 100)
                    .filter(|&ij| occ.data[ij * 40 + 4] != 3)
                    .count(),
            10000
        );
        if f == 68 {
            // Near the end of the second grip's closing: in contact, a gripper voxel next to a
            // plasticine voxel.
            assert!(count(2) > 0);
            let touching = (0..occ.data.len()).any(|l| {
                occ.data[l] == 2
                    && [1usize, 40, 4000].iter().any(|&d| {
                        occ.data.get(l + d) == Some(&1) || (l >= d && occ.data[l - d] == 1)
                    })
            });
            assert!(touching);
        } else if f == 0 {
            // The initial state: gripper away.
            assert_eq!(count(2), 0);
        }
    }
}

fn check_with_python(dir: &Path) {
    let has = Command::new("python3")
        .args(["-c", "import numpy"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !has {
        eprintln!("numpy not installed: skipping the Python cross-check");
        return;
    }
    let fdir = dir.join("ep_0000/frames/000031");
    let rgb = read_rgb(&fdir.join("cam4.rgb.png")).unwrap();
    let depth = read_depth(&fdir.join("cam4.depth.png")).unwrap();
    let rgb_sum: u64 = rgb.data.iter().map(|&v| v as u64).sum();
    let depth_sum: u64 = depth.data.iter().map(|&v| v as u64).sum();
    // numpy for the arrays; zlib and the PNG filters by the spec for the images.
    let code = format!(
        r#"
import numpy as np, zlib, struct
d = '{}'
p = np.load(d + '/particles.npy'); o = np.load(d + '/occ_oracle.npy')
assert p.dtype == np.float32 and p.ndim == 2 and p.shape[1] == 3, p.shape
assert o.dtype == np.uint8 and o.shape == (100, 100, 40)
def png(path):
    b = open(path, 'rb').read(); assert b[:8] == b'\x89PNG\r\n\x1a\n'
    i, idat = 8, b''
    while i < len(b):
        n, t = struct.unpack('>I4s', b[i:i+8]); c = b[i+8:i+8+n]; i += 12 + n
        if t == b'IHDR': w, h, depth, ctype = struct.unpack('>IIBB', c[:10])
        if t == b'IDAT': idat += c
    bpp = {{(8, 2): 3, (16, 0): 2}}[(depth, ctype)]
    raw = zlib.decompress(idat); stride = w * bpp; out = bytearray(); prev = bytearray(stride)
    for y in range(h):
        f = raw[y * (stride + 1)]; line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for x in range(stride):
            a = line[x - bpp] if x >= bpp else 0; up = prev[x]; cc = prev[x - bpp] if x >= bpp else 0
            if f == 1: line[x] = (line[x] + a) & 255
            elif f == 2: line[x] = (line[x] + up) & 255
            elif f == 3: line[x] = (line[x] + (a + up) // 2) & 255
            elif f == 4:
                pa, pb, pc = abs(up - cc), abs(a - cc), abs(a + up - 2 * cc)
                pr = a if pa <= pb and pa <= pc else (up if pb <= pc else cc)
                line[x] = (line[x] + pr) & 255
        out += line; prev = line
    vals = list(out) if depth == 8 else [out[k] << 8 | out[k + 1] for k in range(0, len(out), 2)]
    return w, h, sum(vals)
print(int(np.isfinite(p).all()), png(d + '/cam4.rgb.png'), png(d + '/cam4.depth.png'))
"#,
        fdir.display()
    );
    let out = Command::new("python3")
        .args(["-c", &code])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got = String::from_utf8_lossy(&out.stdout).trim().to_string();
    assert_eq!(
        got,
        format!("1 (160, 120, {rgb_sum}) (160, 120, {depth_sum})")
    );
}

#[test]
fn bad_input_is_one_line() {
    let out = tmp("bad");
    let err = one_line_error(&run(&[
        "generate",
        "--scene",
        "robocraft",
        "--episodes",
        "1",
        "--out",
        s(&out),
    ]));
    assert!(
        err.contains("configs/robocraft.toml") && err.contains("[[cameras]]"),
        "{err}"
    );
    // Argument errors are clap's (a usage hint follows the message).
    for (flag, value) in [("--shard", "2/2"), ("--resolution", "0x9")] {
        let out = run(&["generate", "--episodes", "1", "--out", s(&out), flag, value]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.lines().next().unwrap().contains(value), "{err}");
    }
    let text = std::fs::read_to_string("configs/tabletop.toml")
        .unwrap()
        .replace("look_at = [0.0, 0.0, 0.01]", "look_at = [0.0, -0.5, 0.6]");
    let scene = tmp("away.toml");
    std::fs::write(&scene, text).unwrap();
    let err = one_line_error(&run(&[
        "generate",
        "--scene",
        s(&scene),
        "--episodes",
        "1",
        "--out",
        s(&out),
    ]));
    assert!(
        err.contains("away.toml") && err.contains("cameras[0]") && err.contains("looks away"),
        "{err}"
    );
    assert!(!out.join("dataset.json").exists());
    let err = one_line_error(&run(&["verify", s(&tmp("nothing-here"))]));
    assert!(err.contains("nothing-here"), "{err}");
    std::fs::create_dir_all(tmp("empty-dir")).unwrap();
    let out = run(&["verify", s(&tmp("empty-dir"))]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("dataset.json"));
}
