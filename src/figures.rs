//! The pictures of a run's report: heightmaps of the state and the goal on one colour scale,
//! their difference, the top camera's image with the goal's outline and the grip drawn over it,
//! and line charts with axes (SVG). Plain pixels and strings: `report.html` and `bench shape`'s
//! `summary.html` place them.

use clayform_geom::io::png::RgbImage;
use clayform_geom::{Camera, GridSpec, Point};
use clayform_robot::FingerSample;

/// Pixels a 2 mm column of the occupancy grid takes in a heightmap picture.
pub const COLUMN_PX: usize = 6;

/// The columns a set of heightmap pictures shows: every column any of them holds material in,
/// with a margin, the same for all so that they compare.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Window {
    /// First and one-past-last x column.
    pub i: (usize, usize),
    /// First and one-past-last y column.
    pub j: (usize, usize),
}

impl Window {
    /// The window around the material of `heights` (each a heightmap of `spec`), `margin`
    /// columns wide; the grid's middle where all are empty.
    pub fn around(heights: &[&[f64]], spec: &GridSpec, margin: usize) -> Window {
        let [nx, ny, _] = spec.dims;
        let (mut lo, mut hi) = ([usize::MAX; 2], [0usize; 2]);
        for h in heights {
            for (c, &v) in h.iter().enumerate() {
                if v > 0.0 {
                    let (i, j) = (c / ny, c % ny);
                    lo = [lo[0].min(i), lo[1].min(j)];
                    hi = [hi[0].max(i + 1), hi[1].max(j + 1)];
                }
            }
        }
        if lo[0] == usize::MAX {
            return Window {
                i: (nx / 4, 3 * nx / 4),
                j: (ny / 4, 3 * ny / 4),
            };
        }
        Window {
            i: (lo[0].saturating_sub(margin), (hi[0] + margin).min(nx)),
            j: (lo[1].saturating_sub(margin), (hi[1] + margin).min(ny)),
        }
    }

    fn width(&self) -> usize {
        (self.i.1 - self.i.0) * COLUMN_PX
    }

    fn height(&self) -> usize {
        (self.j.1 - self.j.0) * COLUMN_PX
    }

    /// The picture's pixel of a world point (x to the right, y up).
    fn pixel(&self, spec: &GridSpec, x: f64, y: f64) -> (f64, f64) {
        let px = COLUMN_PX as f64;
        (
            (x - spec.origin.x) / spec.voxel * px - (self.i.0 * COLUMN_PX) as f64,
            (self.j.1 * COLUMN_PX) as f64 - (y - spec.origin.y) / spec.voxel * px,
        )
    }
}

/// An RGB picture being drawn.
pub struct Canvas {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

impl Canvas {
    /// A canvas of one colour.
    pub fn new(width: usize, height: usize, fill: [u8; 3]) -> Canvas {
        Canvas {
            width,
            height,
            data: fill.repeat(width * height),
        }
    }

    /// The part `x0..x0 + w, y0..y0 + h` of `image` scaled up `scale` times (nearest
    /// neighbour): room for sharp lines over it.
    pub fn from_image(
        image: &RgbImage,
        (x0, y0, w, h): (usize, usize, usize, usize),
        scale: usize,
    ) -> Canvas {
        let iw = image.width as usize;
        let mut c = Canvas::new(w * scale, h * scale, [0; 3]);
        for y in 0..h * scale {
            for x in 0..w * scale {
                let o = ((y0 + y / scale) * iw + x0 + x / scale) * 3;
                c.set(
                    x as i64,
                    y as i64,
                    [image.data[o], image.data[o + 1], image.data[o + 2]],
                );
            }
        }
        c
    }

    /// Sets one pixel (outside the canvas: nothing).
    pub fn set(&mut self, x: i64, y: i64, rgb: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let o = (y as usize * self.width + x as usize) * 3;
            self.data[o..o + 3].copy_from_slice(&rgb);
        }
    }

    /// A filled rectangle.
    pub fn rect(&mut self, x0: usize, y0: usize, w: usize, h: usize, rgb: [u8; 3]) {
        for y in y0..y0 + h {
            for x in x0..x0 + w {
                self.set(x as i64, y as i64, rgb);
            }
        }
    }

    /// A line `thick` pixels wide.
    pub fn line(&mut self, a: (f64, f64), b: (f64, f64), thick: f64, rgb: [u8; 3]) {
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let steps = (len * 2.0).ceil().max(1.0) as usize;
        let r = (thick / 2.0).max(0.5);
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            self.disc((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)), r, rgb, true);
        }
    }

    /// A disc (or, not `filled`, a ring one pixel and a half wide) of radius `r`.
    pub fn disc(&mut self, c: (f64, f64), r: f64, rgb: [u8; 3], filled: bool) {
        let n = r.ceil() as i64 + 1;
        let (cx, cy) = (c.0.floor() as i64, c.1.floor() as i64);
        for dy in -n..=n {
            for dx in -n..=n {
                let (x, y) = (cx + dx, cy + dy);
                let d = ((x as f64 + 0.5 - c.0).powi(2) + (y as f64 + 0.5 - c.1).powi(2)).sqrt();
                if d <= r && (filled || d >= r - 1.5) {
                    self.set(x, y, rgb);
                }
            }
        }
    }

    /// The picture.
    pub fn into_image(self) -> RgbImage {
        RgbImage {
            width: self.width as u32,
            height: self.height as u32,
            data: self.data,
        }
    }
}

/// A colour scale: stops from its low end to its high end.
#[derive(Clone, Copy, Debug)]
pub struct ColourScale {
    stops: &'static [[u8; 3]],
    /// The value at the low end and at the high end.
    pub range: (f64, f64),
}

/// Viridis at eight stops (dark blue → green → yellow): heights.
const VIRIDIS: &[[u8; 3]] = &[
    [68, 1, 84],
    [70, 50, 127],
    [54, 92, 141],
    [39, 127, 142],
    [31, 161, 135],
    [74, 194, 109],
    [159, 218, 58],
    [253, 231, 37],
];

/// Blue → white → red: differences, zero white.
const DIVERGING: &[[u8; 3]] = &[
    [33, 102, 172],
    [103, 169, 207],
    [209, 229, 240],
    [247, 247, 247],
    [253, 219, 199],
    [239, 138, 98],
    [178, 24, 43],
];

/// Columns without material in a heightmap.
const EMPTY: [u8; 3] = [236, 236, 236];
/// The goal's outline on the heightmaps.
const OUTLINE_DARK: [u8; 3] = [20, 20, 20];
/// The goal's outline on the camera's image.
const OUTLINE_BRIGHT: [u8; 3] = [255, 0, 200];
/// The fingers' path.
const FINGER: [u8; 3] = [255, 60, 30];

impl ColourScale {
    /// Heights from 0 to `max_mm`.
    pub fn heights(max_mm: f64) -> ColourScale {
        ColourScale {
            stops: VIRIDIS,
            range: (0.0, max_mm),
        }
    }

    /// Differences from −`max_mm` to +`max_mm`.
    pub fn difference(max_mm: f64) -> ColourScale {
        ColourScale {
            stops: DIVERGING,
            range: (-max_mm, max_mm),
        }
    }

    /// The colour of `v` (clamped to the range).
    pub fn colour(&self, v: f64) -> [u8; 3] {
        let (lo, hi) = self.range;
        let t = ((v - lo) / (hi - lo).max(1e-12)).clamp(0.0, 1.0) * (self.stops.len() - 1) as f64;
        let k = (t.floor() as usize).min(self.stops.len() - 2);
        let f = t - k as f64;
        let (a, b) = (self.stops[k], self.stops[k + 1]);
        [0, 1, 2].map(|c| (a[c] as f64 + f * (b[c] as f64 - a[c] as f64)).round() as u8)
    }

    /// The scale as an HTML legend: a gradient bar, its ends and middle labelled in `unit`.
    pub fn legend_html(&self, label: &str, unit: &str) -> String {
        let stops: Vec<String> = (0..=16)
            .map(|s| {
                let v = self.range.0 + (self.range.1 - self.range.0) * s as f64 / 16.0;
                let [r, g, b] = self.colour(v);
                format!("rgb({r},{g},{b})")
            })
            .collect();
        let (lo, hi) = self.range;
        format!(
            "<div class=\"legend\"><span class=\"legend-label\">{label}</span>\
             <div class=\"legend-bar\" style=\"background:linear-gradient(to right,{})\"></div>\
             <div class=\"legend-ticks\"><span>{lo:.0}</span><span>{:.0}</span><span>{hi:.0} {unit}</span></div></div>",
            stops.join(","),
            0.5 * (lo + hi)
        )
    }
}

/// An outline's edge: its two ends (x, y) and its height (m).
type Edge = ((f64, f64), (f64, f64), f64);

/// The edges of a heightmap's top view (columns holding material against those without), as
/// world segments at the material's height: `((x, y), (x, y), z)`.
fn outline(heights: &[f64], spec: &GridSpec) -> Vec<Edge> {
    let [nx, ny, _] = spec.dims;
    let v = spec.voxel;
    let filled = |i: i64, j: i64| {
        i >= 0
            && j >= 0
            && (i as usize) < nx
            && (j as usize) < ny
            && heights[i as usize * ny + j as usize] > 0.0
    };
    let mut edges = Vec::new();
    for i in 0..nx as i64 {
        for j in 0..ny as i64 {
            if !filled(i, j) {
                continue;
            }
            let z = heights[i as usize * ny + j as usize];
            let (x0, y0) = (spec.origin.x + i as f64 * v, spec.origin.y + j as f64 * v);
            let (x1, y1) = (x0 + v, y0 + v);
            if !filled(i - 1, j) {
                edges.push(((x0, y0), (x0, y1), z));
            }
            if !filled(i + 1, j) {
                edges.push(((x1, y0), (x1, y1), z));
            }
            if !filled(i, j - 1) {
                edges.push(((x0, y0), (x1, y0), z));
            }
            if !filled(i, j + 1) {
                edges.push(((x0, y1), (x1, y1), z));
            }
        }
    }
    edges
}

/// The fingers' path of a grip: where they started, where they came closest, the path between.
fn draw_fingers<F: Fn(&[f64; 3]) -> Option<(f64, f64)>>(
    canvas: &mut Canvas,
    fingers: &[FingerSample],
    to_pixel: F,
    radius: f64,
) {
    let Some(first) = fingers.first() else {
        return;
    };
    let width = |s: &FingerSample| {
        (0..3)
            .map(|a| (s.left[a] - s.right[a]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let closest = fingers
        .iter()
        .min_by(|a, b| width(a).total_cmp(&width(b)))
        .unwrap_or(first);
    for finger in [|s: &FingerSample| s.left, |s: &FingerSample| s.right] {
        let path: Vec<(f64, f64)> = fingers
            .iter()
            .filter_map(|s| to_pixel(&finger(s)))
            .collect();
        for w in path.windows(2) {
            canvas.line(w[0], w[1], 2.0, FINGER);
        }
        if let Some(p) = to_pixel(&finger(first)) {
            canvas.disc(p, radius, [255, 255, 255], false);
            canvas.disc(p, radius - 1.5, FINGER, false);
        }
        if let Some(p) = to_pixel(&finger(closest)) {
            canvas.disc(p, radius, FINGER, true);
        }
    }
}

/// A heightmap (m) in `window`, coloured on `scale` (mm), the goal's outline over it where
/// given, the grip's finger path where given, and a 10 mm scale bar at the bottom left.
pub fn heightmap_image(
    heights: &[f64],
    window: Window,
    scale: &ColourScale,
    goal_outline: Option<&[f64]>,
    fingers: Option<&[FingerSample]>,
) -> RgbImage {
    values_image(
        |c| (heights[c] > 0.0).then(|| heights[c] * 1e3),
        window,
        scale,
        goal_outline,
        fingers,
    )
}

/// `state − goal` (mm) where either holds material, on `scale`.
pub fn difference_image(
    state: &[f64],
    goal: &[f64],
    window: Window,
    scale: &ColourScale,
    fingers: Option<&[FingerSample]>,
) -> RgbImage {
    values_image(
        |c| (state[c] > 0.0 || goal[c] > 0.0).then(|| (state[c] - goal[c]) * 1e3),
        window,
        scale,
        Some(goal),
        fingers,
    )
}

fn values_image(
    value: impl Fn(usize) -> Option<f64>,
    window: Window,
    scale: &ColourScale,
    goal_outline: Option<&[f64]>,
    fingers: Option<&[FingerSample]>,
) -> RgbImage {
    let spec = GridSpec::occupancy();
    let ny = spec.dims[1];
    let mut canvas = Canvas::new(window.width(), window.height(), EMPTY);
    for i in window.i.0..window.i.1 {
        for j in window.j.0..window.j.1 {
            if let Some(v) = value(i * ny + j) {
                canvas.rect(
                    (i - window.i.0) * COLUMN_PX,
                    (window.j.1 - 1 - j) * COLUMN_PX,
                    COLUMN_PX,
                    COLUMN_PX,
                    scale.colour(v),
                );
            }
        }
    }
    if let Some(goal) = goal_outline {
        for (a, b, _) in outline(goal, &spec) {
            canvas.line(
                window.pixel(&spec, a.0, a.1),
                window.pixel(&spec, b.0, b.1),
                2.0,
                OUTLINE_DARK,
            );
        }
    }
    if let Some(f) = fingers {
        draw_fingers(
            &mut canvas,
            f,
            |p| Some(window.pixel(&spec, p[0], p[1])),
            7.0,
        );
    }
    // 10 mm.
    let bar = (0.010 / spec.voxel) as usize * COLUMN_PX;
    let y = window.height().saturating_sub(8);
    canvas.rect(6, y, bar, 3, [0, 0, 0]);
    canvas.into_image()
}

/// The top camera's image around `window` (the part its columns project to, up to 40 mm
/// above the table), scaled up to about 360 pixels tall, with the goal's outline (at the
/// goal's height) and the grip's finger path projected into it.
pub fn camera_image(
    image: &RgbImage,
    camera: &Camera,
    window: Window,
    goal_heights: Option<&[f64]>,
    fingers: Option<&[FingerSample]>,
) -> RgbImage {
    let spec = GridSpec::occupancy();
    let (iw, ih) = (image.width as f64, image.height as f64);
    let (mut lo, mut hi) = ([iw, ih], [0.0f64, 0.0f64]);
    for i in [window.i.0, window.i.1] {
        for j in [window.j.0, window.j.1] {
            for z in [0.0, 0.04] {
                let p = Point::new(
                    spec.origin.x + i as f64 * spec.voxel,
                    spec.origin.y + j as f64 * spec.voxel,
                    z,
                );
                if let Some(q) = camera.project(&p) {
                    lo = [lo[0].min(q.u), lo[1].min(q.v)];
                    hi = [hi[0].max(q.u), hi[1].max(q.v)];
                }
            }
        }
    }
    // The whole image where the window does not project into it.
    let crop = if hi[0] > lo[0] && hi[1] > lo[1] {
        let x0 = lo[0].floor().clamp(0.0, iw - 1.0) as usize;
        let y0 = lo[1].floor().clamp(0.0, ih - 1.0) as usize;
        let x1 = (hi[0].ceil() as usize).clamp(x0 + 1, image.width as usize);
        let y1 = (hi[1].ceil() as usize).clamp(y0 + 1, image.height as usize);
        (x0, y0, x1 - x0, y1 - y0)
    } else {
        (0, 0, image.width as usize, image.height as usize)
    };
    let scale = (360 / crop.3).clamp(1, 8);
    let mut canvas = Canvas::from_image(image, crop, scale);
    let to_pixel = |p: &Point| {
        camera.project(p).map(|q| {
            (
                (q.u - crop.0 as f64) * scale as f64,
                (q.v - crop.1 as f64) * scale as f64,
            )
        })
    };
    if let Some(goal) = goal_heights {
        for (a, b, z) in outline(goal, &spec) {
            if let (Some(pa), Some(pb)) = (
                to_pixel(&Point::new(a.0, a.1, z)),
                to_pixel(&Point::new(b.0, b.1, z)),
            ) {
                canvas.line(pa, pb, 2.0, OUTLINE_BRIGHT);
            }
        }
    }
    if let Some(f) = fingers {
        draw_fingers(
            &mut canvas,
            f,
            |p| to_pixel(&Point::new(p[0], p[1], p[2])),
            7.0,
        );
    }
    canvas.into_image()
}

/// One line of a chart: its name, colour and a value at each x (none where missing).
pub struct Series<'a> {
    /// Shown in the legend.
    pub name: &'a str,
    /// CSS colour.
    pub colour: &'a str,
    /// One value per grip number, from 0.
    pub values: Vec<Option<f64>>,
}

/// A step of 1, 2 or 5 × 10ⁿ that cuts `span` into about `n` parts.
fn nice_step(span: f64, n: f64) -> f64 {
    let raw = (span / n).max(1e-12);
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p)
}

/// An SVG line chart of `series` against the grip number (0 = before the first grip), with
/// both axes labelled and ticked; `y` spans `range`, or the data (from 0) where `None`.
pub fn line_chart(
    title: &str,
    y_label: &str,
    series: &[Series<'_>],
    range: Option<(f64, f64)>,
) -> String {
    let (w, h) = (460.0, 250.0);
    let (left, right, top, bottom) = (58.0, 12.0, 28.0, 46.0);
    let n = series
        .iter()
        .map(|s| s.values.len())
        .max()
        .unwrap_or(1)
        .max(2);
    let (lo, hi) = range.unwrap_or_else(|| {
        let max = series
            .iter()
            .flat_map(|s| s.values.iter().flatten())
            .fold(0.0f64, |a, &b| a.max(b));
        (0.0, if max > 0.0 { max * 1.08 } else { 1.0 })
    });
    let step = nice_step(hi - lo, 5.0);
    let hi = (hi / step).ceil() * step;
    let sx = |i: usize| left + i as f64 * (w - left - right) / (n - 1) as f64;
    let sy = |v: f64| top + (hi - v) / (hi - lo).max(1e-12) * (h - top - bottom);
    let mut svg = format!(
        "<svg class=\"chart\" xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"11\">\
         <text x=\"{}\" y=\"16\" font-size=\"13\" font-weight=\"bold\">{title}</text>",
        left
    );
    let mut v = lo;
    while v <= hi + step * 1e-6 {
        let y = sy(v);
        let label = if step >= 1.0 {
            format!("{v:.0}")
        } else {
            format!("{v:.*}", (-step.log10().floor()) as usize)
        };
        svg += &format!(
            "<line x1=\"{left}\" x2=\"{}\" y1=\"{y:.1}\" y2=\"{y:.1}\" stroke=\"#e4e4e4\"/>\
             <text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{label}</text>",
            w - right,
            left - 5.0,
            y + 4.0
        );
        v += step;
    }
    let every = n.div_ceil(12);
    for i in (0..n).step_by(every) {
        svg += &format!(
            "<line x1=\"{x:.1}\" x2=\"{x:.1}\" y1=\"{}\" y2=\"{}\" stroke=\"#333\"/><text x=\"{x:.1}\" y=\"{}\" text-anchor=\"middle\">{i}</text>",
            h - bottom,
            h - bottom + 4.0,
            h - bottom + 16.0,
            x = sx(i)
        );
    }
    svg += &format!(
        "<line x1=\"{left}\" x2=\"{left}\" y1=\"{top}\" y2=\"{}\" stroke=\"#333\"/>\
         <line x1=\"{left}\" x2=\"{}\" y1=\"{}\" y2=\"{}\" stroke=\"#333\"/>\
         <text x=\"{}\" y=\"{}\" text-anchor=\"middle\">grip (0 = before the first)</text>\
         <text transform=\"translate(14 {}) rotate(-90)\" text-anchor=\"middle\">{y_label}</text>",
        h - bottom,
        w - right,
        h - bottom,
        h - bottom,
        0.5 * (left + w - right),
        h - 8.0,
        0.5 * (top + h - bottom),
    );
    for (k, s) in series.iter().enumerate() {
        let pts: Vec<String> = s
            .values
            .iter()
            .enumerate()
            .filter_map(|(i, v)| v.map(|v| format!("{:.1},{:.1}", sx(i), sy(v))))
            .collect();
        svg += &format!(
            "<polyline fill=\"none\" stroke=\"{c}\" stroke-width=\"2\" points=\"{}\"/>",
            pts.join(" "),
            c = s.colour
        );
        for p in &pts {
            let (x, y) = p.split_once(',').unwrap_or(("0", "0"));
            svg += &format!(
                "<circle cx=\"{x}\" cy=\"{y}\" r=\"3\" fill=\"{}\"/>",
                s.colour
            );
        }
        let lx = left + 8.0 + k as f64 * 130.0;
        svg += &format!(
            "<rect x=\"{lx}\" y=\"{}\" width=\"12\" height=\"3\" fill=\"{c}\"/><text x=\"{}\" y=\"{}\">{}</text>",
            top + 2.0,
            lx + 16.0,
            top + 6.0,
            s.name,
            c = s.colour
        );
    }
    svg + "</svg>"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_hit_their_ends_and_middle() {
        let h = ColourScale::heights(30.0);
        assert_eq!(h.colour(0.0), VIRIDIS[0]);
        assert_eq!(h.colour(30.0), VIRIDIS[7]);
        assert_eq!(h.colour(99.0), VIRIDIS[7]);
        let d = ColourScale::difference(5.0);
        assert_eq!(d.colour(0.0), [247, 247, 247]);
        assert_eq!(d.colour(-5.0), DIVERGING[0]);
    }

    #[test]
    fn a_square_has_four_outline_edges_a_side() {
        let spec = GridSpec::occupancy();
        let ny = spec.dims[1];
        let mut h = vec![0.0; spec.dims[0] * ny];
        for i in 10..14 {
            for j in 20..24 {
                h[i * ny + j] = 0.01;
            }
        }
        let e = outline(&h, &spec);
        assert_eq!(e.len(), 16);
        let perimeter: f64 = e
            .iter()
            .map(|(a, b, _)| ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt())
            .sum();
        assert!((perimeter - 16.0 * spec.voxel).abs() < 1e-12);
        let w = Window::around(&[&h], &spec, 2);
        assert_eq!(
            w,
            Window {
                i: (8, 16),
                j: (18, 26)
            }
        );
        // The window's corner columns map to the picture's corners (y up).
        let (x, y) = w.pixel(
            &spec,
            spec.origin.x + 8.0 * spec.voxel,
            spec.origin.y + 26.0 * spec.voxel,
        );
        assert!(x.abs() < 1e-9 && y.abs() < 1e-9);
    }

    #[test]
    fn ticks_are_round() {
        assert_eq!(nice_step(1.0, 5.0), 0.2);
        assert_eq!(nice_step(13.0, 5.0), 5.0);
        assert_eq!(nice_step(0.07, 5.0), 0.02);
        let svg = line_chart(
            "t",
            "IoU",
            &[Series {
                name: "a",
                colour: "#000",
                values: vec![Some(0.2), None, Some(0.5)],
            }],
            Some((0.0, 1.0)),
        );
        assert_eq!(svg.matches("<circle").count(), 2);
        assert!(svg.contains(">0.8<") && svg.contains(">1.0<"));
    }
}
