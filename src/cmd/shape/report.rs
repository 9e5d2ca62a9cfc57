//! The pictures and the HTML report of a `clayform shape` run: before every grip and at the end,
//! the top camera with the goal's outline and the grip over it, the state's and the goal's
//! heightmaps on one colour scale and their difference; the scores' curves; the table.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use clayform_geom::io::png::write_rgb;
use clayform_loop::LoopResult;

use clayform_loop::scores::heightmap;

use crate::figures::{
    ColourScale, Series, Window, camera_image, difference_image, heightmap_image, line_chart,
};

/// Heights on every report's pictures: 0 to 50 mm (the slab is 21–29 mm tall; a letter of its volume and a stamp's
/// upper layer adds to it), so that pictures of different runs compare.
pub const HEIGHT_MAX_MM: f64 = 50.0;
/// Differences of heights on every report's pictures: ±15 mm.
pub const DIFFERENCE_MAX_MM: f64 = 15.0;

/// The pictures of one point of a run (file names in the run's directory).
#[derive(Clone, Debug, Default)]
pub struct Pictures {
    /// "before grip n" or "final".
    pub label: String,
    /// The top camera, the goal's outline and the next grip over it.
    pub top: String,
    /// The state's heightmap (where its occupancy is known).
    pub height: Option<String>,
    /// State − goal heights (where both are known).
    pub difference: Option<String>,
}

/// The stylesheet of the reports: pictures in a row, legends under them.
pub const STYLE: &str = "body{font-family:sans-serif;margin:2em;color:#222}\
    td,th{padding:3px 8px;text-align:right}td:first-child,th:first-child{text-align:left}\
    table{border-collapse:collapse}tr:nth-child(even){background:#f4f4f4}\
    .pics{white-space:nowrap}figure{display:inline-block;margin:0 12px 8px 0;vertical-align:top;white-space:normal}\
    figcaption{font-size:12px;color:#555;max-width:340px}\
    .pics img{height:260px;image-rendering:pixelated;border:1px solid #ccc}\
    .legend{display:inline-block;margin:4px 24px 4px 0;font-size:12px}\
    .legend-bar{width:240px;height:12px;border:1px solid #999}\
    .legend-ticks{display:flex;justify-content:space-between;width:242px}\
    .legend-label{display:block}.chart{margin:0 12px 12px 0;border:1px solid #ddd}";

/// The height and difference legends and what the marks mean.
pub fn legends_html() -> String {
    format!(
        "<div>{}{}</div><p class=\"key\" style=\"font-size:12px;color:#555\">Top views: x to the right, y up, 2 mm a cell, \
         the black bar 10 mm. Black (camera: magenta) line: the goal's outline. Red: the fingers' path during the next grip, \
         a ring where they start, a dot where they close.</p>",
        ColourScale::heights(HEIGHT_MAX_MM).legend_html("height above the table", "mm"),
        ColourScale::difference(DIFFERENCE_MAX_MM)
            .legend_html("state − goal (blue: too low, red: too high)", "mm"),
    )
}

/// Writes the run's pictures into `out`: `goal_height.png`, and before each grip
/// (`grip{k}_before_*.png`) and at the end (`final_*.png`) `_top.png`, `_height.png`,
/// `_difference.png`.
pub(super) fn write_pictures(
    out: &Path,
    run: &LoopResult,
    goal_occupancy: Option<&[u8]>,
) -> anyhow::Result<Vec<Pictures>> {
    let spec = clayform_geom::GridSpec::occupancy();
    let goal_h = goal_occupancy.map(|g| heightmap(g, &spec));
    let states: Vec<Option<Vec<f64>>> = run
        .snapshots
        .iter()
        .map(|s| s.occupancy.as_deref().map(|o| heightmap(o, &spec)))
        .collect();
    let all: Vec<&[f64]> = states
        .iter()
        .flatten()
        .chain(goal_h.iter())
        .map(Vec::as_slice)
        .collect();
    let window = Window::around(&all, &spec, 4);
    let heights = ColourScale::heights(HEIGHT_MAX_MM);
    let difference = ColourScale::difference(DIFFERENCE_MAX_MM);
    if let Some(g) = &goal_h {
        write_rgb(
            &out.join("goal_height.png"),
            &heightmap_image(g, window, &heights, None, None),
        )?;
    }
    let last = run.snapshots.len().saturating_sub(1);
    let mut pictures = Vec::new();
    for (k, (s, state_h)) in run.snapshots.iter().zip(&states).enumerate() {
        let (label, stem) = if k == last {
            ("final".to_string(), "final".to_string())
        } else if k < run.executed.len() {
            (format!("before grip {}", k + 1), format!("grip{k}_before"))
        } else {
            (
                format!("before grip {} (not made: the loop stopped)", k + 1),
                format!("grip{k}_before"),
            )
        };
        // The grip made from this point: the one after it.
        let fingers = (k < last)
            .then(|| run.executed.get(k).map(|(_, done)| done.fingers.as_slice()))
            .flatten();
        let top = s.top()?;
        let mut p = Pictures {
            label,
            top: format!("{stem}_top.png"),
            ..Pictures::default()
        };
        write_rgb(
            &out.join(&p.top),
            &camera_image(&top.rgb, &top.camera, window, goal_h.as_deref(), fingers),
        )?;
        if let Some(h) = state_h {
            let name = format!("{stem}_height.png");
            write_rgb(
                &out.join(&name),
                &heightmap_image(h, window, &heights, goal_h.as_deref(), fingers),
            )?;
            p.height = Some(name);
            if let Some(g) = &goal_h {
                let name = format!("{stem}_difference.png");
                write_rgb(
                    &out.join(&name),
                    &difference_image(h, g, window, &difference, fingers),
                )?;
                p.difference = Some(name);
            }
        }
        pictures.push(p);
    }
    Ok(pictures)
}

/// One figure: an image and its caption.
pub fn figure(src: &str, caption: &str) -> String {
    format!(
        "<figure><img src=\"{src}\" alt=\"{caption}\"><figcaption>{caption}</figcaption></figure>"
    )
}

/// A number of a JSON value with `d` decimals, scaled by `scale` ("—" where missing).
fn num(v: &serde_json::Value, scale: f64, d: usize) -> String {
    v.as_f64()
        .filter(|x| x.is_finite())
        .map_or("—".into(), |x| format!("{:.d$}", x * scale))
}

/// A grip `[x, y, z, rz, l]` as the table shows it: mm, degrees, mm.
fn grip_text(g: &serde_json::Value) -> String {
    match g.as_array() {
        Some(a) if a.len() == 5 => {
            let v: Vec<f64> = a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect();
            // Rounded first, so that −0.4 mm reads 0, not −0.
            let r = |x: f64| x.round() + 0.0;
            format!(
                "({}, {}, {}) mm, {}°, {} mm",
                r(v[0] * 1e3),
                r(v[1] * 1e3),
                r(v[2] * 1e3),
                r(v[3].to_degrees()),
                r(v[4] * 1e3)
            )
        }
        _ => "—".into(),
    }
}

/// `DIR/report.html`: the run's summary, the curves, the per-grip table and the pictures of
/// every grip.
pub(super) fn write_report(
    dir: &Path,
    goal: &str,
    metrics: &serde_json::Value,
    pictures: &[Pictures],
) -> anyhow::Result<()> {
    let per = metrics["per_grip"].as_array().cloned().unwrap_or_default();
    let score = |key: &str| -> Vec<Option<f64>> {
        std::iter::once(metrics["scores"]["initial"][key].as_f64())
            .chain(per.iter().map(|g| g["scores"][key].as_f64()))
            .collect()
    };
    let dist = |key: &str| -> Vec<Option<f64>> {
        std::iter::once(metrics["initial"][key].as_f64())
            .chain(per.iter().map(|g| g[key].as_f64()))
            .map(|v| v.filter(|x| x.is_finite()).map(|x| x * 1e3))
            .collect()
    };
    let has_scores = metrics["scores"].is_object();
    let mut html = format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>clayform shape {goal}</title>\
         <style>{STYLE}</style></head><body><h1>clayform shape — {goal}</h1>\
         <p>planner <b>{}</b>, state {}, init {}, seed {}, {} grips: {}.</p>",
        metrics["planner"].as_str().unwrap_or(""),
        metrics["state"].as_str().unwrap_or(""),
        metrics["init"].as_str().unwrap_or(""),
        metrics["seed"],
        per.len(),
        metrics["stopped"].as_str().unwrap_or(""),
    );
    if has_scores {
        let s = &metrics["scores"];
        let _ = write!(
            html,
            "<p>Occupancy IoU (2 mm) <b>{} → {}</b>{}; 4 mm {} → {}; top view {} → {}; heightmap error {} → {} mm. \
             CD {} → {} mm, EMD {} → {} mm (300 points). Scored on {}.</p>",
            num(&s["initial"]["iou_2mm"], 1.0, 3),
            num(&s["final"]["iou_2mm"], 1.0, 3),
            metrics["gap_closed"]
                .as_f64()
                .map_or(String::new(), |g| format!(", gap closed <b>{g:.2}</b>")),
            num(&s["initial"]["iou_4mm"], 1.0, 3),
            num(&s["final"]["iou_4mm"], 1.0, 3),
            num(&s["initial"]["silhouette_iou"], 1.0, 3),
            num(&s["final"]["silhouette_iou"], 1.0, 3),
            num(&s["initial"]["height_mae_mm"], 1.0, 2),
            num(&s["final"]["height_mae_mm"], 1.0, 2),
            num(&metrics["initial"]["cd"], 1e3, 2),
            num(&metrics["final_cd"], 1e3, 2),
            num(&metrics["initial"]["emd"], 1e3, 2),
            num(&metrics["final_emd"], 1e3, 2),
            s["scored_on"].as_str().unwrap_or(""),
        );
    }
    if let Some(final_pics) = pictures.last() {
        html += "<div class=\"pics\">";
        html += &figure(&final_pics.top, "final: top camera, the goal's outline");
        if let Some(h) = &final_pics.height {
            html += &figure(h, "final: heightmap");
            html += &figure("goal_height.png", "goal: heightmap");
        }
        if let Some(d) = &final_pics.difference {
            html += &figure(d, "final: state − goal");
        }
        html += "</div>";
        html += &legends_html();
    }
    html += "<h2>After each grip</h2><div>";
    if has_scores {
        html += &line_chart(
            "Sampling-free scores",
            "IoU",
            &[
                Series {
                    name: "occupancy 2 mm",
                    colour: "#1f5fbf",
                    values: score("iou_2mm"),
                },
                Series {
                    name: "occupancy 4 mm",
                    colour: "#67a9cf",
                    values: score("iou_4mm"),
                },
                Series {
                    name: "top view",
                    colour: "#e08214",
                    values: score("silhouette_iou"),
                },
            ],
            Some((0.0, 1.0)),
        );
        html += &line_chart(
            "Heightmap error",
            "mean |state − goal| (mm)",
            &[Series {
                name: "heightmap error",
                colour: "#7b3294",
                values: score("height_mae_mm"),
            }],
            None,
        );
    }
    html += &line_chart(
        "Point-set distances (300 points)",
        "distance (mm)",
        &[
            Series {
                name: "EMD",
                colour: "#1b7837",
                values: dist("emd"),
            },
            Series {
                name: "CD",
                colour: "#c51b7d",
                values: dist("cd"),
            },
        ],
        None,
    );
    html += "</div><table><tr><th>after grip</th><th>planned (x, y, z), rz, l</th><th>executed</th>\
             <th>IoU 2 mm</th><th>IoU 4 mm</th><th>top view</th><th>height error mm</th>\
             <th>EMD mm</th><th>CD mm</th><th>DCD</th><th>plan s</th></tr>";
    let row = |k: String,
               planned: &serde_json::Value,
               grip: &serde_json::Value,
               s: &serde_json::Value,
               d: &serde_json::Value,
               plan: &serde_json::Value| {
        format!(
            "<tr><td>{k}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            if planned.is_null() {
                "—".into()
            } else {
                grip_text(planned)
            },
            if grip.is_null() {
                "—".into()
            } else {
                grip_text(grip)
            },
            num(&s["iou_2mm"], 1.0, 3),
            num(&s["iou_4mm"], 1.0, 3),
            num(&s["silhouette_iou"], 1.0, 3),
            num(&s["height_mae_mm"], 1.0, 2),
            num(&d["emd"], 1e3, 2),
            num(&d["cd"], 1e3, 2),
            num(&d["dcd"], 1.0, 4),
            num(plan, 1.0, 1),
        )
    };
    let null = serde_json::Value::Null;
    html += &row(
        "0 (start)".into(),
        &null,
        &null,
        &metrics["scores"]["initial"],
        &metrics["initial"],
        &null,
    );
    for (i, g) in per.iter().enumerate() {
        html += &row(
            (i + 1).to_string(),
            &g["planned"],
            &g["grip"],
            &g["scores"],
            g,
            &g["plan_seconds"],
        );
    }
    html += "</table><h2>Before each grip, and at the end</h2>";
    html += &legends_html();
    for p in pictures {
        let _ = write!(html, "<h3>{}</h3><div class=\"pics\">", p.label);
        html += &figure(&p.top, "top camera, the goal's outline, the grip");
        if let Some(h) = &p.height {
            html += &figure(h, "heightmap, the goal's outline, the grip");
        }
        if let Some(d) = &p.difference {
            html += &figure(d, "state − goal");
        }
        html += "</div>";
    }
    html += "</body></html>\n";
    let path = dir.join("report.html");
    std::fs::write(&path, html).with_context(|| path.display().to_string())?;
    Ok(())
}
