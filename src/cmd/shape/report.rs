//! The pictures and the HTML report of a `clayform shape` run.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clayform_geom::Point;
use clayform_geom::math::bounds;

use crate::preview::{Panel, write_panels};

/// Top and side views of a state (blue) over the goal (orange).
pub(super) fn write_state_panels(
    path: &Path,
    state: &[Point],
    goal: &[Point],
) -> anyhow::Result<()> {
    let (mut lo, mut hi) = bounds(state.iter().chain(goal));
    for a in 0..3 {
        lo[a] -= 0.005;
        hi[a] += 0.005;
    }
    fn row(pts: &[Point], color: [u8; 3]) -> Vec<Panel<'_>> {
        vec![
            Panel {
                points: pts,
                axes: (0, 1),
                color,
            },
            Panel {
                points: pts,
                axes: (0, 2),
                color,
            },
        ]
    }
    write_panels(
        path,
        &[row(goal, [230, 130, 40]), row(state, [40, 90, 220])],
        lo,
        hi,
        240,
    )
}

/// `DIR/report.html`: the CD curve, the per-grip table and the pictures of every grip.
pub(super) fn write_report(
    dir: &Path,
    goal: &str,
    metrics: &serde_json::Value,
    pictures: &[(String, String)],
) -> anyhow::Result<()> {
    let per = metrics["per_grip"].as_array().cloned().unwrap_or_default();
    let mut cds: Vec<f64> = vec![metrics["initial"]["cd"].as_f64().unwrap_or(0.0)];
    cds.extend(per.iter().map(|g| g["cd"].as_f64().unwrap_or(0.0)));
    let max = cds.iter().cloned().fold(1e-9, f64::max);
    let (w, h) = (420.0, 160.0);
    let pts: Vec<String> = cds
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let x = 20.0 + i as f64 * (w - 40.0) / (cds.len().max(2) - 1) as f64;
            let y = h - 20.0 - c / max * (h - 40.0);
            format!("{x:.1},{y:.1}")
        })
        .collect();
    let mut html = format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>clayform shape {goal}</title>\
         <style>body{{font-family:sans-serif;margin:2em}}td{{padding:4px 10px}}img{{max-width:480px}}</style></head><body>\
         <h1>clayform shape — {goal}</h1><p>planner {}, state {}, init {}, seed {}; {}</p>\
         <h2>CD to the goal after each grip (mm)</h2>\
         <svg width=\"{w}\" height=\"{h}\" style=\"border:1px solid #ccc\"><polyline fill=\"none\" stroke=\"#2a5ad8\" stroke-width=\"2\" points=\"{}\"/></svg>\
         <table><tr><th>after grip</th><th>grip [x, y, z, rz, l]</th><th>EMD mm</th><th>CD mm</th><th>DCD</th><th>plan s</th></tr>\
         <tr><td>0</td><td>—</td><td>{:.2}</td><td>{:.2}</td><td>{:.4}</td><td></td></tr>",
        metrics["planner"].as_str().unwrap_or(""),
        metrics["state"].as_str().unwrap_or(""),
        metrics["init"].as_str().unwrap_or(""),
        metrics["seed"],
        metrics["stopped"].as_str().unwrap_or(""),
        pts.join(" "),
        metrics["initial"]["emd"].as_f64().unwrap_or(f64::NAN) * 1e3,
        metrics["initial"]["cd"].as_f64().unwrap_or(f64::NAN) * 1e3,
        metrics["initial"]["dcd"].as_f64().unwrap_or(f64::NAN),
    );
    for (i, g) in per.iter().enumerate() {
        let grip: Vec<String> = g["grip"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|v| format!("{:.3}", v.as_f64().unwrap_or(0.0)))
                    .collect()
            })
            .unwrap_or_default();
        html += &format!(
            "<tr><td>{}</td><td>[{}]</td><td>{:.2}</td><td>{:.2}</td><td>{:.4}</td><td>{:.1}</td></tr>",
            i + 1,
            grip.join(", "),
            g["emd"].as_f64().unwrap_or(f64::NAN) * 1e3,
            g["cd"].as_f64().unwrap_or(f64::NAN) * 1e3,
            g["dcd"].as_f64().unwrap_or(f64::NAN),
            g["plan_seconds"].as_f64().unwrap_or(f64::NAN)
        );
    }
    html += "</table><h2>Before each grip and at the end: top camera; goal (orange) and state (blue), top and side</h2>";
    for (i, (top, panels)) in pictures.iter().enumerate() {
        let label = if i + 1 == pictures.len() {
            "final".to_string()
        } else {
            format!("before grip {}", i + 1)
        };
        html += &format!("<h3>{label}</h3><img src=\"{top}\"> <img src=\"{panels}\">");
    }
    html += "</body></html>\n";
    let path: PathBuf = dir.join("report.html");
    std::fs::write(&path, html).with_context(|| path.display().to_string())?;
    Ok(())
}
