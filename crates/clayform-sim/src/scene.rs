//! Scenes: the simulation domain, material, gravity, floor, fingers, grip timing and the initial
//! object, read from TOML (`configs/*.toml`). Unknown keys and out-of-range values are refused
//! with the file and the dotted key.

use std::path::Path;

use serde::Deserialize;

use crate::elasticity_fixed_corotated::Lame;
use crate::error::{Result, SimError};

/// Largest accepted CFL number `dt · c / dx` (c the P-wave speed). Explicit MLS-MPM with
/// quadratic B-splines goes unstable a little above 0.5; PlasticineLab runs at 0.48.
pub const MAX_CFL: f64 = 0.6;

/// Fewest particles per occupied grid cell accepted: below ~4 the material tears numerically.
pub const MIN_PARTICLES_PER_CELL: f64 = 4.0;

/// A whole scene.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Name, for reports.
    pub name: String,
    /// Free text: where the numbers come from.
    #[serde(default)]
    pub description: String,
    /// The MPM grid.
    pub grid: GridConfig,
    /// Time stepping.
    pub time: TimeConfig,
    /// The elasto-plastic material.
    pub material: Material,
    /// Gravity and floor.
    pub world: World,
    /// The two capsule fingers.
    pub fingers: Fingers,
    /// How a grip is executed.
    pub grip: GripTiming,
    /// The initial object.
    pub object: ObjectConfig,
    /// `[[cameras]]`, `[render]`, `[generate]` and `[occgt]` belong to the rendering, dataset and
    /// occupancy stages, which read them from the same file; the simulator only lets them through.
    #[serde(default, rename = "cameras")]
    _cameras: serde::de::IgnoredAny,
    #[serde(default, rename = "render")]
    _render: serde::de::IgnoredAny,
    #[serde(default, rename = "generate")]
    _generate: serde::de::IgnoredAny,
    #[serde(default, rename = "occgt")]
    _occgt: serde::de::IgnoredAny,
}

/// The background grid. Node `I` sits at world `origin + I·dx`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GridConfig {
    /// Node spacing (m).
    pub dx: f64,
    /// Nodes per axis.
    pub size: [usize; 3],
    /// World position of node (0, 0, 0) (m).
    pub origin: [f64; 3],
    /// Width of the boundary band (nodes) where velocities into the wall are removed.
    #[serde(default = "default_boundary")]
    pub boundary: usize,
}

fn default_boundary() -> usize {
    3
}

/// Time stepping.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TimeConfig {
    /// Substep (s).
    pub dt: f64,
    /// Substeps per frame (a frame is what is recorded and rendered).
    pub substeps_per_frame: usize,
}

/// Material parameters.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Young's modulus E (Pa).
    pub youngs_modulus: f64,
    /// Poisson's ratio ν.
    pub poisson_ratio: f64,
    /// Von Mises yield stress τ_y (Pa).
    pub yield_stress: f64,
    /// Density (kg/m³).
    pub density: f64,
    /// Colour for rendering: "blue", "pink", "yellow" or "#rrggbb".
    #[serde(default = "default_color")]
    pub color: String,
}

fn default_color() -> String {
    "blue".into()
}

/// Gravity and the floor.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct World {
    /// Gravity vector (m/s²) before `gravity_scale`.
    pub gravity: [f64; 3],
    /// Factor on gravity (PlasticineLab applies `dt · gravity · 30`).
    #[serde(default = "one")]
    pub gravity_scale: f64,
    /// Floor friction: ≥ 10 is sticky (v = 0), otherwise Coulomb.
    pub floor_friction: f64,
    /// Whether the domain walls (side and top bands) stop material; the floor is separate.
    #[serde(default = "yes")]
    pub walls: bool,
    /// Whether the floor band stops material.
    #[serde(default = "yes")]
    pub floor: bool,
}

fn one() -> f64 {
    1.0
}
fn yes() -> bool {
    true
}

/// The two identical capsule fingers of the parallel gripper; axes along world z.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Fingers {
    /// Radius (m).
    pub radius: f64,
    /// Total tip-to-tip length (m); the axis segment is `length − 2·radius`.
    pub length: f64,
    /// Coulomb friction with the material.
    pub friction: f64,
    /// Softness of the coupling (1/m).
    pub softness: f64,
    /// Distance between finger centres when open (m).
    pub open_width: f64,
}

/// Frames of a grip.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GripTiming {
    /// Frames to close from the open width to `l`.
    pub closing_frames: usize,
    /// Frames to open back to the open width.
    pub opening_frames: usize,
}

/// The initial object: a prism standing on the plane.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectConfig {
    /// The footprint and height.
    pub shape: Shape,
    /// World (x, y) of the footprint's centre (m).
    pub center: [f64; 2],
    /// Rotation of the footprint about world z (rad).
    pub rotation: f64,
    /// Height of the bottom face above the plane (m).
    pub elevation: f64,
    /// Number of particles.
    pub particles: usize,
    /// Sampling of the particles.
    pub sampling: Sampling,
    /// Seed of the sampling jitter.
    pub seed: u64,
}

/// The `[object]` table as written: the shape's keys are checked against `shape` when the
/// object is built (serde cannot combine a tagged enum with unknown-key checks).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObject {
    shape: String,
    size: Option<[f64; 3]>,
    radius: Option<f64>,
    side: Option<f64>,
    vertices: Option<Vec<[f64; 2]>>,
    height: Option<f64>,
    #[serde(default)]
    center: [f64; 2],
    #[serde(default)]
    rotation: f64,
    #[serde(default)]
    elevation: f64,
    particles: usize,
    #[serde(default)]
    sampling: Sampling,
    #[serde(default)]
    seed: u64,
}

impl<'de> Deserialize<'de> for ObjectConfig {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::Error;
        let r = RawObject::deserialize(d)?;
        let need = |v: Option<f64>, key: &str| {
            v.ok_or_else(|| {
                D::Error::custom(format!(
                    "object.{key} is required for shape \"{}\"",
                    r.shape
                ))
            })
        };
        let allowed: &[&str] = match r.shape.as_str() {
            "box" => &["size"],
            "cylinder" | "circle" => &["radius", "height"],
            "triangle" => &["side", "height"],
            "polygon" => &["vertices", "height"],
            other => {
                return Err(D::Error::custom(format!(
                    "object.shape: unknown shape \"{other}\" (box, cylinder, triangle, polygon)"
                )));
            }
        };
        let present = [
            ("size", r.size.is_some()),
            ("radius", r.radius.is_some()),
            ("side", r.side.is_some()),
            ("vertices", r.vertices.is_some()),
            ("height", r.height.is_some()),
        ];
        for (key, given) in present {
            if given && !allowed.contains(&key) {
                return Err(D::Error::custom(format!(
                    "object.{key} is not a parameter of shape \"{}\" (it takes {})",
                    r.shape,
                    allowed.join(", ")
                )));
            }
        }
        let shape = match r.shape.as_str() {
            "box" => Shape::Box {
                size: r
                    .size
                    .ok_or_else(|| D::Error::custom("object.size is required for shape \"box\""))?,
            },
            "cylinder" | "circle" => Shape::Cylinder {
                radius: need(r.radius, "radius")?,
                height: need(r.height, "height")?,
            },
            "triangle" => Shape::Triangle {
                side: need(r.side, "side")?,
                height: need(r.height, "height")?,
            },
            _ => Shape::Polygon {
                vertices: r.vertices.clone().ok_or_else(|| {
                    D::Error::custom("object.vertices is required for shape \"polygon\"")
                })?,
                height: need(r.height, "height")?,
            },
        };
        Ok(ObjectConfig {
            shape,
            center: r.center,
            rotation: r.rotation,
            elevation: r.elevation,
            particles: r.particles,
            sampling: r.sampling,
            seed: r.seed,
        })
    }
}

/// Footprint shapes (each extruded to `height`).
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A box of `size = [x, y, z]`.
    Box {
        /// Edge lengths (m).
        size: [f64; 3],
    },
    /// A cylinder ("circle").
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Height (m).
        height: f64,
    },
    /// An equilateral triangular prism.
    Triangle {
        /// Side length (m).
        side: f64,
        /// Height (m).
        height: f64,
    },
    /// A prism over a simple polygon (vertices in order, either orientation).
    Polygon {
        /// Vertices `[x, y]` (m), relative to `center`.
        vertices: Vec<[f64; 2]>,
        /// Height (m).
        height: f64,
    },
}

/// How particles fill the object.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Sampling {
    /// A regular lattice with each point jittered within its cell (stratified).
    #[default]
    JitteredGrid,
    /// Uniform random points (PlasticineLab's way).
    Random,
}

impl Shape {
    /// Height of the prism (m).
    pub fn height(&self) -> f64 {
        match self {
            Shape::Box { size } => size[2],
            Shape::Cylinder { height, .. }
            | Shape::Triangle { height, .. }
            | Shape::Polygon { height, .. } => *height,
        }
    }

    /// The footprint polygon (local, counter-clockwise) or `None` for the cylinder.
    pub fn footprint(&self) -> Option<Vec<[f64; 2]>> {
        match self {
            Shape::Box { size } => {
                let (a, b) = (size[0] / 2.0, size[1] / 2.0);
                Some(vec![[-a, -b], [a, -b], [a, b], [-a, b]])
            }
            Shape::Cylinder { .. } => None,
            Shape::Triangle { side, .. } => {
                let r = side / 3f64.sqrt();
                Some(
                    (0..3)
                        .map(|k| {
                            let t = std::f64::consts::FRAC_PI_2
                                + k as f64 * 2.0 * std::f64::consts::PI / 3.0;
                            [r * t.cos(), r * t.sin()]
                        })
                        .collect(),
                )
            }
            Shape::Polygon { vertices, .. } => {
                let mut v = vertices.clone();
                if signed_area(&v) < 0.0 {
                    v.reverse();
                }
                Some(v)
            }
        }
    }

    /// Area of the footprint (m²).
    pub fn area(&self) -> f64 {
        match self {
            Shape::Cylinder { radius, .. } => std::f64::consts::PI * radius * radius,
            _ => signed_area(&self.footprint().expect("polygonal")).abs(),
        }
    }

    /// Whether local `(x, y)` lies in the footprint.
    pub fn footprint_contains(&self, x: f64, y: f64) -> bool {
        match self {
            Shape::Cylinder { radius, .. } => x * x + y * y <= radius * radius,
            _ => point_in_polygon(&self.footprint().expect("polygonal"), x, y),
        }
    }

    /// Radius of the smallest origin-centred disc containing the footprint.
    pub fn footprint_radius(&self) -> f64 {
        match self {
            Shape::Cylinder { radius, .. } => *radius,
            _ => self
                .footprint()
                .expect("polygonal")
                .iter()
                .map(|p| p[0].hypot(p[1]))
                .fold(0.0, f64::max),
        }
    }
}

fn signed_area(v: &[[f64; 2]]) -> f64 {
    let n = v.len();
    (0..n)
        .map(|i| {
            let (a, b) = (v[i], v[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        / 2.0
}

/// Even-odd point-in-polygon test.
pub fn point_in_polygon(v: &[[f64; 2]], x: f64, y: f64) -> bool {
    let n = v.len();
    let mut inside = false;
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (v[i], v[j]);
        if (a[1] > y) != (b[1] > y) && x < (b[0] - a[0]) * (y - a[1]) / (b[1] - a[1]) + a[0] {
            inside = !inside;
        }
        j = i;
    }
    inside
}

fn segments_cross(p1: [f64; 2], p2: [f64; 2], q1: [f64; 2], q2: [f64; 2]) -> bool {
    let o = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    };
    let (d1, d2) = (o(q1, q2, p1), o(q1, q2, p2));
    let (d3, d4) = (o(p1, p2, q1), o(p1, p2, q2));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

impl Scene {
    /// Reads and validates a scene file.
    pub fn from_file(path: &Path) -> Result<Scene> {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Scene::from_toml(&text, path)
    }

    /// Parses and validates TOML text; `path` is used in messages.
    pub fn from_toml(text: &str, path: &Path) -> Result<Scene> {
        let scene: Scene = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            let message = e.message().replace('\n', " ");
            SimError::Scene {
                path: path.to_path_buf(),
                key: line.map_or("toml".into(), |l| format!("line {l}")),
                message,
            }
        })?;
        scene.validate(path)?;
        Ok(scene)
    }

    /// Lamé parameters of the material.
    pub fn lame(&self) -> Lame {
        Lame::from_young_poisson(
            self.material.youngs_modulus as crate::Real,
            self.material.poisson_ratio as crate::Real,
        )
    }

    /// CFL number `dt · c / dx`.
    pub fn cfl(&self) -> f64 {
        let m = &self.material;
        let mu = m.youngs_modulus / (2.0 * (1.0 + m.poisson_ratio));
        let la = m.youngs_modulus * m.poisson_ratio
            / ((1.0 + m.poisson_ratio) * (1.0 - 2.0 * m.poisson_ratio));
        let c = ((la + 2.0 * mu) / m.density).sqrt();
        self.time.dt * c / self.grid.dx
    }

    /// World-space box of the interior (inside the boundary band), min and max corners.
    pub fn interior(&self) -> ([f64; 3], [f64; 3]) {
        let g = &self.grid;
        let b = g.boundary as f64;
        let lo = [0, 1, 2].map(|a| g.origin[a] + b * g.dx);
        let hi = [0, 1, 2].map(|a| g.origin[a] + (g.size[a] as f64 - 1.0 - b) * g.dx);
        (lo, hi)
    }

    /// The paper's DCD α (`paper`, for its 0.25 m wide object) at this scene's object size,
    /// its footprint's side: α multiplies a squared length, so it scales by (0.25 / side)².
    pub fn scaled_dcd_alpha(&self, paper: f64) -> f64 {
        let w = self.object.shape.area().sqrt();
        paper * (0.25 / w).powi(2)
    }

    /// World z of the operating plane as the grid sees it (top of the floor band).
    pub fn floor_z(&self) -> f64 {
        self.grid.origin[2] + self.grid.boundary as f64 * self.grid.dx
    }

    /// Checks every value of the scene; errors name `path` and the dotted key.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let err = |key: &str, message: String| SimError::Scene {
            path: path.to_path_buf(),
            key: key.to_string(),
            message,
        };
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(err(key, format!("must be positive, got {v}")))
            }
        };
        let finite = |key: &str, v: &[f64]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(err(key, "must be finite".into()))
            }
        };
        let g = &self.grid;
        positive("grid.dx", g.dx)?;
        finite("grid.origin", &g.origin)?;
        if g.size.iter().any(|&n| n < 2 * g.boundary + 4 || n > 1024) {
            return Err(err(
                "grid.size",
                format!(
                    "each axis needs {}..=1024 nodes for a boundary of {}, got {:?}",
                    2 * g.boundary + 4,
                    g.boundary,
                    g.size
                ),
            ));
        }
        if g.boundary < 2 {
            return Err(err(
                "grid.boundary",
                format!(
                    "must be ≥ 2 nodes (the B-spline stencil), got {}",
                    g.boundary
                ),
            ));
        }
        positive("time.dt", self.time.dt)?;
        if self.time.substeps_per_frame == 0 {
            return Err(err("time.substeps_per_frame", "must be ≥ 1".into()));
        }
        let m = &self.material;
        positive("material.youngs_modulus", m.youngs_modulus)?;
        positive("material.density", m.density)?;
        positive("material.yield_stress", m.yield_stress)?;
        if !(m.poisson_ratio.is_finite() && m.poisson_ratio > -1.0 && m.poisson_ratio < 0.5) {
            return Err(err(
                "material.poisson_ratio",
                format!("must be in (-1, 0.5), got {}", m.poisson_ratio),
            ));
        }
        crate::sampling::parse_color(&m.color).map_err(|e| err("material.color", e))?;
        let cfl = self.cfl();
        if cfl > MAX_CFL {
            return Err(err(
                "time.dt",
                format!(
                    "dt = {} s violates the CFL condition: dt·c/dx = {cfl:.3} > {MAX_CFL} (c = elastic wave speed); use dt ≤ {:.3e}",
                    self.time.dt,
                    self.time.dt * MAX_CFL / cfl
                ),
            ));
        }
        let w = &self.world;
        finite("world.gravity", &w.gravity)?;
        finite("world.gravity_scale", &[w.gravity_scale])?;
        if !(w.floor_friction.is_finite() && w.floor_friction >= 0.0) {
            return Err(err("world.floor_friction", "must be ≥ 0".into()));
        }
        let f = &self.fingers;
        positive("fingers.radius", f.radius)?;
        positive("fingers.length", f.length)?;
        if f.length < 2.0 * f.radius {
            return Err(err(
                "fingers.length",
                format!(
                    "{} is shorter than the diameter {}",
                    f.length,
                    2.0 * f.radius
                ),
            ));
        }
        positive("fingers.open_width", f.open_width)?;
        if f.open_width <= 2.0 * f.radius {
            return Err(err(
                "fingers.open_width",
                "fingers overlap when open".into(),
            ));
        }
        if !(f.friction.is_finite() && f.friction >= 0.0) {
            return Err(err("fingers.friction", "must be ≥ 0".into()));
        }
        if !(f.softness.is_finite() && f.softness >= 0.0) {
            return Err(err("fingers.softness", "must be ≥ 0".into()));
        }
        if self.grip.closing_frames == 0 {
            return Err(err("grip.closing_frames", "must be ≥ 1".into()));
        }
        self.validate_object(path)
    }

    fn validate_object(&self, path: &Path) -> Result<()> {
        let err = |key: &str, message: String| SimError::Scene {
            path: path.to_path_buf(),
            key: key.to_string(),
            message,
        };
        let o = &self.object;
        match &o.shape {
            Shape::Box { size } => {
                if size.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
                    return Err(err(
                        "object.size",
                        format!("must be positive, got {size:?}"),
                    ));
                }
            }
            Shape::Cylinder { radius, .. } => {
                if !(radius.is_finite() && *radius > 0.0) {
                    return Err(err(
                        "object.radius",
                        format!("must be positive, got {radius}"),
                    ));
                }
            }
            Shape::Triangle { side, .. } => {
                if !(side.is_finite() && *side > 0.0) {
                    return Err(err("object.side", format!("must be positive, got {side}")));
                }
            }
            Shape::Polygon { vertices, .. } => {
                if vertices.len() < 3 || vertices.iter().flatten().any(|c| !c.is_finite()) {
                    return Err(err("object.vertices", "needs ≥ 3 finite vertices".into()));
                }
                let n = vertices.len();
                for i in 0..n {
                    for j in i + 2..n {
                        if i == 0 && j == n - 1 {
                            continue;
                        }
                        if segments_cross(
                            vertices[i],
                            vertices[(i + 1) % n],
                            vertices[j],
                            vertices[(j + 1) % n],
                        ) {
                            return Err(err(
                                "object.vertices",
                                format!("edges {i} and {j} cross: not a simple polygon"),
                            ));
                        }
                    }
                }
                if signed_area(vertices).abs() < 1e-12 {
                    return Err(err("object.vertices", "polygon has zero area".into()));
                }
            }
        }
        let h = o.shape.height();
        if !(h.is_finite() && h > 0.0) {
            return Err(err("object.height", format!("must be positive, got {h}")));
        }
        if !(o.elevation.is_finite() && o.elevation >= 0.0) {
            return Err(err("object.elevation", "must be ≥ 0".into()));
        }
        if o.center.iter().any(|c| !c.is_finite()) || !o.rotation.is_finite() {
            return Err(err("object.center", "must be finite".into()));
        }
        // Inside the interior, with one node of margin for the stencil.
        let (lo, hi) = self.interior();
        let r = o.shape.footprint_radius();
        let margin = self.grid.dx;
        let fits_xy =
            (0..2).all(|a| o.center[a] - r >= lo[a] + margin && o.center[a] + r <= hi[a] - margin);
        if !fits_xy {
            return Err(err(
                "object.center",
                format!(
                    "the object (footprint radius {r:.4} m around {:?}) leaves the domain interior x ∈ [{:.4}, {:.4}], y ∈ [{:.4}, {:.4}]",
                    o.center, lo[0], hi[0], lo[1], hi[1]
                ),
            ));
        }
        let z0 = self.floor_z() + o.elevation;
        if z0 + h > hi[2] - margin {
            return Err(err(
                "object.height",
                format!(
                    "the object's top at z = {:.4} m is above the domain interior (z ≤ {:.4})",
                    z0 + h,
                    hi[2] - margin
                ),
            ));
        }
        let cells = o.shape.area() * h / self.grid.dx.powi(3);
        let ppc = o.particles as f64 / cells;
        if ppc < MIN_PARTICLES_PER_CELL {
            return Err(err(
                "object.particles",
                format!(
                    "{} particles in {cells:.0} cells is {ppc:.1} per cell; need ≥ {MIN_PARTICLES_PER_CELL}",
                    o.particles
                ),
            ));
        }
        Ok(())
    }

    /// A grip that squeezes the initial object across its middle along world x: centred on
    /// the object, finger tips 10 % of its height above the plane, closing the gap between the
    /// fingers' inner surfaces to 60 % of the object's width. The benchmark's and the default
    /// `sim` command's grip.
    pub fn standard_grip(&self) -> crate::Grip {
        let o = &self.object;
        let f = &self.fingers;
        let width = 2.0
            * o.shape.footprint_radius().min(match &o.shape {
                Shape::Box { size } => 0.5 * size[0],
                _ => f64::INFINITY,
            });
        crate::Grip {
            x: o.center[0],
            y: o.center[1],
            z: self.floor_z() + 0.5 * f.length + 0.1 * o.shape.height(),
            rz: 0.0,
            l: (0.6 * width + 2.0 * f.radius).min(f.open_width),
        }
    }
}
