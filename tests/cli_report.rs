//! `report.html` as a person opens it (issue #33): a one-grip run's report in headless
//! Chromium — every image loaded, the charts drawn, the screenshot not blank. Skipped where no
//! Chromium is installed, unless `CLAYFORM_REQUIRE_BROWSER` is set (`.ci/run` sets it and
//! installs Debian's `chromium`): then it fails.

mod common;
use std::path::{Path, PathBuf};
use std::process::Command;

use common::{ok, tmp};

/// The browser: `$CHROMIUM`, else Debian's `chromium` or `chromium-browser` on the PATH.
fn browser() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|d| ["chromium", "chromium-browser"].map(|n| d.join(n)))
        .find(|p| p.is_file())
}

/// Headless Chromium on `page` with `args`, a fresh profile, and none of the background
/// connections a closed network refuses; its stdout.
fn chromium(exe: &Path, profile: &Path, page: &Path, args: &[&str]) -> String {
    let out = Command::new(exe)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            // Let the images load before the page is dumped or shot.
            "--virtual-time-budget=10000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("starting chromium");
    assert!(
        out.status.success(),
        "chromium: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The value of `name="…"` on the dumped `<body>`.
fn body_attribute<'a>(dom: &'a str, name: &str) -> &'a str {
    let body = &dom[dom.find("<body").expect("a body")..];
    let body = &body[..body.find('>').unwrap()];
    let key = format!("{name}=\"");
    let start = body
        .find(&key)
        .unwrap_or_else(|| panic!("no {name} on {body}"))
        + key.len();
    &body[start..start + body[start..].find('"').unwrap()]
}

#[test]
fn the_report_opens_in_a_browser_with_every_image() {
    let Some(exe) = browser() else {
        assert!(
            std::env::var_os("CLAYFORM_REQUIRE_BROWSER").is_none(),
            "CLAYFORM_REQUIRE_BROWSER is set but no chromium is installed"
        );
        eprintln!("no chromium: the browser test is skipped");
        return;
    };
    let out = tmp("cli-report", "t");
    let j = ok(&common::one_grip_run("T", "oracle", &out, &[]));
    assert_eq!(j["per_grip"].as_array().unwrap().len(), 1);
    // The page as written, with a script that writes onto <body> what the browser loaded.
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let probe = out.join("probe.html");
    let script = "<script>window.addEventListener('load',()=>{const im=[...document.images];\
        document.body.setAttribute('data-images',im.length);\
        document.body.setAttribute('data-broken',im.filter(i=>!i.complete||i.naturalWidth===0).map(i=>i.getAttribute('src')).join(' '));\
        document.body.setAttribute('data-charts',document.querySelectorAll('svg polyline').length);\
        document.body.setAttribute('data-checked','yes');});</script>";
    std::fs::write(&probe, html.replace("</body>", &format!("{script}</body>"))).unwrap();
    let profile = tmp("cli-report", "profile");
    let dom = chromium(&exe, &profile, &probe, &["--dump-dom"]);
    assert_eq!(body_attribute(&dom, "data-checked"), "yes", "{dom}");
    assert_eq!(
        body_attribute(&dom, "data-broken"),
        "",
        "images that did not load"
    );
    // The final row (top camera, heightmap, goal, difference) and two per snapshot after it.
    let images: usize = body_attribute(&dom, "data-images").parse().unwrap();
    let shown = html.matches("<img ").count();
    assert_eq!(images, shown);
    assert!(images >= 4 + 2 * 3, "{images} images");
    // Scores, heightmap error, EMD and CD.
    let lines: usize = body_attribute(&dom, "data-charts").parse().unwrap();
    assert_eq!(lines, 3 + 1 + 2);

    // A screenshot of the page itself: not blank, and in colour.
    let shot = out.join("screenshot.png");
    chromium(
        &exe,
        &profile,
        &out.join("report.html"),
        &[
            &format!("--screenshot={}", shot.display()),
            "--window-size=1400,1600",
        ],
    );
    let img = clayform_geom::io::png::read_rgb(&shot).unwrap();
    assert_eq!((img.width, img.height), (1400, 1600));
    let px: Vec<[u8; 3]> = img.data.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    let white = px.iter().filter(|p| p.iter().all(|&c| c > 245)).count();
    assert!(
        (white as f64) < 0.9 * px.len() as f64,
        "{white} of {} pixels white",
        px.len()
    );
    let mut colours: Vec<[u8; 3]> = px.clone();
    colours.sort_unstable();
    colours.dedup();
    assert!(colours.len() > 200, "{} colours", colours.len());
    // The heightmaps' viridis shows: some clearly green pixels.
    let green = px
        .iter()
        .filter(|p| p[1] > 120 && p[1] as i32 - p[0] as i32 > 40 && p[1] as i32 - p[2] as i32 > 10)
        .count();
    assert!(green > 1000, "{green} green pixels");
}
