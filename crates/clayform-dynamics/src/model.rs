//! The dynamics model (paper Sec. III-C, Fig. 3): the voxel state graph rebuilt every step,
//! the propagation network over it, and — for `ours` — the sparse 3D CNN whose voxel set
//! abstraction features join the object nodes' inputs.
//!
//! One step advances the state by `stride` recorded frames. A node's input is its position,
//! its last `history` displacements, the fingers' displacement over the step (zero for object
//! nodes) and its type; an edge's is the offset sender − receiver, its length and the relation.
//! The predictor's per-node displacement is clamped smoothly to `max_motion` per step. Positions
//! stay tensors throughout, so a rollout is differentiable in the finger trajectory (the
//! planner's L-BFGS needs exactly that); only the graph's topology is decided on the host.

use burn::module::Module;
use burn::tensor::activation::tanh;
use burn::tensor::{Device, Tensor, TensorData};
use clayform_geom::metrics::LossWeights;
use clayform_geom::{GridSpec, Point};
use clayform_nn::backbone::{SparseBackbone, WIDTHS, voxel_set_abstraction};
use clayform_nn::gnn::{Batch, Graph, Mlp, PropNet, PropNetConfig, Relation, indices};
use clayform_nn::losses::to_points;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{DynamicsError, Result};

/// Which model, trained on which state representation (Tables II and III).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// Occupancy-based states, 3D CNN + GNN, EMD + DCD + CD.
    Ours,
    /// As `ours` without the CNN (Table III).
    NoCnn,
    /// As `ours` without the DCD term (Table III).
    NoDcd,
    /// RoboCraft: crop-based states, GNN only, EMD + CD.
    Robocraft,
    /// RoboCook: surface-based states, GNN only, EMD + CD.
    Robocook,
}

/// Where a variant's states come from: `OccGt`, `Crop` or `Surface`.
pub use clayform_geom::StateMethod;

impl Variant {
    /// Every variant, in the order of the results table.
    pub const ALL: [Variant; 5] = [
        Variant::Ours,
        Variant::NoCnn,
        Variant::NoDcd,
        Variant::Robocraft,
        Variant::Robocook,
    ];

    /// Its command-line and file name.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Ours => "ours",
            Variant::NoCnn => "no-cnn",
            Variant::NoDcd => "no-dcd",
            Variant::Robocraft => "robocraft",
            Variant::Robocook => "robocook",
        }
    }

    /// The variant called `name`.
    pub fn parse(name: &str) -> Result<Variant> {
        Variant::ALL
            .into_iter()
            .find(|v| v.name() == name)
            .ok_or_else(|| {
                DynamicsError::Input(format!(
                    "unknown variant `{name}` (known: {})",
                    Variant::ALL.map(|v| v.name()).join(", ")
                ))
            })
    }

    /// Whether the 3D CNN's features join the nodes.
    pub fn uses_cnn(self) -> bool {
        matches!(self, Variant::Ours | Variant::NoDcd)
    }

    /// Its state representation.
    pub fn state_method(self) -> StateMethod {
        match self {
            Variant::Ours | Variant::NoCnn | Variant::NoDcd => StateMethod::OccGt,
            Variant::Robocraft => StateMethod::Crop,
            Variant::Robocook => StateMethod::Surface,
        }
    }

    /// Training loss weights: the paper's 0.5·EMD + 0.4·DCD + 0.1·CD, or the baselines'
    /// 0.9·EMD + 0.1·CD (DCD's share goes to EMD in `no-dcd`).
    pub fn loss_weights(self) -> LossWeights {
        match self {
            Variant::Ours | Variant::NoCnn => LossWeights {
                emd: 0.5,
                dcd: 0.4,
                cd: 0.1,
            },
            _ => LossWeights {
                emd: 0.9,
                dcd: 0.0,
                cd: 0.1,
            },
        }
    }
}

impl std::fmt::Display for Variant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The model's hyper-parameters; stored in every model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DynamicsConfig {
    /// The variant.
    pub variant: Variant,
    /// Object nodes (k).
    pub points: usize,
    /// Nodes along each finger's axis (RoboCraft: 11).
    pub finger_nodes: usize,
    /// Length of the lowest part of each finger that carries them (m).
    pub finger_reach: f64,
    /// Hidden width of the propagation network (RoboCraft: 150).
    pub width: usize,
    /// Propagation rounds (RoboCraft: 2).
    pub propagation_steps: usize,
    /// Object–object edge radius (m).
    pub radius: f64,
    /// Finger→object edge radius (m), from the finger's axis.
    pub finger_radius: f64,
    /// Most object neighbours an object node receives from.
    pub neighbours: usize,
    /// Most nodes of each finger an object node receives from (files without it: all).
    #[serde(default = "all_finger_nodes")]
    pub finger_neighbours: usize,
    /// Recorded frames per model step.
    pub stride: usize,
    /// Past displacements in a node's input (t−3..t: 3).
    pub history: usize,
    /// Largest displacement of a node in one step (m).
    pub max_motion: f64,
    /// Node positions fed relative to the object's centroid in x and y (files without it:
    /// absolute): plasticine on a plane behaves the same wherever it lies, so the network
    /// need not learn that from data.
    #[serde(default)]
    pub centred: bool,
    /// Whether the propagation network has a graph-level block (files without it: no).
    #[serde(default)]
    pub global: bool,
    /// Radius of the fingers' capsules (m): a predicted node inside a finger at the step's
    /// end is pushed out to its surface. 0 (files without it): no such step.
    #[serde(default)]
    pub finger_capsule: f64,
    /// Whether a graph-level head predicts a planar rigid motion of the whole object (a
    /// slide in x, y and a turn about the vertical through its centroid) that every object
    /// node takes before its own displacement (files without it: no). Measured on the
    /// tabletop grips: an off-centre grip slides and turns the slab by up to 2.6 mm and 1.5°
    /// a step, the larger part of what a step moves, and a motion that per-node outputs of a
    /// radius graph did not learn (docs/HISTORY.md).
    #[serde(default)]
    pub rigid: bool,
    /// Whether the CNN takes the plane's voxels too (files without it: yes). The plane is the
    /// same layer under every object, a third of the occupied voxels and of the CNN's work,
    /// and tells a node nothing its height does not.
    #[serde(default = "yes")]
    pub cnn_plane: bool,
}

fn yes() -> bool {
    true
}

fn all_finger_nodes() -> usize {
    usize::MAX
}

impl DynamicsConfig {
    /// The defaults for `variant` at hidden `width`.
    pub fn new(variant: Variant, width: usize) -> DynamicsConfig {
        DynamicsConfig {
            variant,
            points: 300,
            finger_nodes: 11,
            // The tabletop object is under 30 mm tall; the tip sits at 10-50 % of it.
            finger_reach: 0.05,
            width,
            propagation_steps: 2,
            // About twice the 7 mm spacing of 300 nodes in the tabletop slab.
            radius: 0.015,
            // The capsule's 7.5 mm, the 12 mm a finger closes in a step, and a margin: every
            // node the finger meets during the step hears from it at its start.
            finger_radius: 0.03,
            neighbours: 12,
            // The nearest two of a finger give its position and motion; all eleven in range
            // made a fifth of the edges.
            finger_neighbours: 2,
            // A grip in eight steps (six closing, two opening): a finger moves 6-9 mm a step,
            // under the 15 mm edge radius, so that a step is a local push. (Ten-frame steps,
            // chosen when the training targets were re-sampled states, moved the fingers
            // 18 mm a step and trained to no better than predicting no motion.)
            stride: 5,
            // No past displacements: plasticine at a gripper's pace is quasi-static (the paper
            // assumes so), and observed states re-sampled every step make the past ~4 mm of
            // sampling noise a step against ~1 mm of motion (a model trained with RoboCraft's
            // t−3..t read it as motion: one-step EMD 4.54 mm against 4.39 for no motion).
            history: 0,
            max_motion: 0.02,
            centred: true,
            // Off-centre grips slide the whole slab by up to 8 mm (measured from the
            // particles), more than they deform it: every node must hear of both fingers.
            global: true,
            finger_capsule: 0.0075,
            rigid: true,
            cnn_plane: false,
        }
    }

    fn node_in(&self) -> usize {
        NODE_FEATURES_BASE + 3 * self.history + self.cnn_features()
    }

    /// A node's CNN features (the voxel set abstraction's columns; 0 for GNN-only variants),
    /// the last of its inputs.
    fn cnn_features(&self) -> usize {
        if self.variant.uses_cnn() {
            WIDTHS[1] + WIDTHS[2] + 2 * WIDTHS[3]
        } else {
            0
        }
    }
}

/// The edge features of [`Dynamics::step_projected`]'s tensor path (offset sender − receiver
/// in units of `radius`, its length, the relation one-hot), rows of [`EDGE_FEATURES`], from
/// the nodes' host positions (objects first, then fingers).
fn edge_features_host(
    graph: &Graph,
    objects: &[Point],
    fingers: &[Point],
    radius: f64,
) -> Vec<f32> {
    let node = |i: usize| {
        if i < objects.len() {
            objects[i]
        } else {
            fingers[i - objects.len()]
        }
    };
    let mut out = Vec::with_capacity(graph.len() * EDGE_FEATURES);
    for ((&s, &r), rel) in graph
        .senders
        .iter()
        .zip(&graph.receivers)
        .zip(&graph.relations)
    {
        let d = (node(s) - node(r)) / radius;
        let (x, y, z) = (d.x as f32, d.y as f32, d.z as f32);
        let length = (x * x + y * y + z * z + 1e-12).sqrt();
        let (oo, fo) = match rel {
            Relation::ObjectObject => (1.0, 0.0),
            Relation::FingerObject => (0.0, 1.0),
        };
        out.extend([x, y, z, length, oo, fo]);
    }
    out
}

/// Position, finger action and type one-hot (2): the node features besides the history.
const NODE_FEATURES_BASE: usize = 3 + 3 + 2;
/// Offset (3), length, relation one-hot (2).
const EDGE_FEATURES: usize = 6;
/// Positions are fed in units of 5 cm (the object spans about ±1).
const POSITION_UNIT: f64 = 0.05;
/// Displacements in units of 2 mm (a step moves nodes a few units at most).
const MOTION_UNIT: f64 = 0.002;
/// The rigid head's largest turn in one step (rad): twice the largest measured (1.5°).
const MAX_TURN: f64 = 0.05;

/// The non-empty voxels of one occupancy frame, the CNN's input: features x, y, z (grid
/// fractions), r, g, b (0–1) and class (0–1).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Voxels {
    /// Grid indices.
    pub coords: Vec<[i32; 3]>,
    /// Seven features per voxel, row-major.
    pub features: Vec<f32>,
    /// The grid.
    pub dims: [usize; 3],
}

/// Input features per voxel.
pub const VOXEL_FEATURES: usize = 7;
/// The occupancy class of the plane (empty 0, plasticine 1, gripper 2, plane 3).
const PLANE: u8 = 3;

/// A voxel's class as its last input feature (0–1).
fn class_feature(class: u8) -> f32 {
    class as f32 / PLANE as f32
}

impl Voxels {
    /// From a class grid and its colours (`[.., 3]` per voxel, or none: grey).
    pub fn from_grid(spec: &GridSpec, classes: &[u8], rgb: Option<&[u8]>) -> Voxels {
        let dims = spec.dims;
        let mut v = Voxels {
            dims,
            ..Voxels::default()
        };
        for (l, &c) in classes.iter().enumerate() {
            if c == 0 {
                continue;
            }
            let [i, j, k] = spec.unlinear(l);
            v.coords.push([i as i32, j as i32, k as i32]);
            let colour = rgb.map_or([128, 128, 128], |c| [c[3 * l], c[3 * l + 1], c[3 * l + 2]]);
            v.features.extend([
                i as f32 / dims[0] as f32,
                j as f32 / dims[1] as f32,
                k as f32 / dims[2] as f32,
                colour[0] as f32 / 255.0,
                colour[1] as f32 / 255.0,
                colour[2] as f32 / 255.0,
                class_feature(c),
            ]);
        }
        v
    }

    /// The voxels under symmetry `s` of the square grid (see [`crate::sequence::symmetric`]):
    /// exact, since the occupancy grid is centred on the origin in x and y.
    pub fn symmetric(&self, s: usize) -> Voxels {
        let [nx, ny, _] = self.dims;
        let mut v = self.clone();
        for (l, c) in v.coords.iter_mut().enumerate() {
            let (mut i, mut j) = (c[0], c[1]);
            if s & 4 != 0 {
                std::mem::swap(&mut i, &mut j);
            }
            if s & 1 != 0 {
                i = nx as i32 - 1 - i;
            }
            if s & 2 != 0 {
                j = ny as i32 - 1 - j;
            }
            c[0] = i;
            c[1] = j;
            v.features[VOXEL_FEATURES * l] = i as f32 / nx as f32;
            v.features[VOXEL_FEATURES * l + 1] = j as f32 / ny as f32;
        }
        v
    }

    /// The same without the voxels of `class`.
    pub fn without(&self, class: u8) -> Voxels {
        let code = class_feature(class);
        let mut v = Voxels {
            dims: self.dims,
            ..Voxels::default()
        };
        for (c, f) in self
            .coords
            .iter()
            .zip(self.features.chunks_exact(VOXEL_FEATURES))
        {
            if f[VOXEL_FEATURES - 1] != code {
                v.coords.push(*c);
                v.features.extend_from_slice(f);
            }
        }
        v
    }

    /// Number of voxels.
    pub fn len(&self) -> usize {
        self.coords.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.coords.is_empty()
    }
}

/// The networks of a dynamics model.
#[derive(Module, Debug)]
pub struct DynamicsNet {
    backbone: Option<SparseBackbone>,
    propnet: PropNet,
    rigid: Option<Mlp>,
}

/// A dynamics model: its configuration and its networks.
#[derive(Clone, Debug)]
pub struct Dynamics {
    /// Hyper-parameters.
    pub config: DynamicsConfig,
    /// Networks.
    pub net: DynamicsNet,
}

/// `nodes` (`[K, 3]`) with every node inside a finger moved out to the finger's surface along
/// the normal: the fingers are vertical capsules of `radius` whose lower axis ends are the first
/// of each run of `per_finger` rows of `fingers` (the tip node; the axis goes up from there).
/// Solid fingers are the one thing about a grip known without learning: material cannot be
/// where a finger is. Differentiable in the nodes and the finger positions, so the planner's
/// gradient sees the push directly.
pub fn push_out_of_fingers(
    nodes: Tensor<2>,
    fingers: &Tensor<2>,
    per_finger: usize,
    radius: f64,
) -> Tensor<2> {
    push_out_of_fingers_batch(nodes, fingers, per_finger, radius, 1)
}

/// [`push_out_of_fingers`] of `graphs` states at once: `nodes` holds each graph's object
/// nodes after the other (`[G·K, 3]`), `fingers` each graph's finger nodes (`[G·F, 3]`), and
/// each graph's nodes meet only its own fingers.
pub fn push_out_of_fingers_batch(
    nodes: Tensor<2>,
    fingers: &Tensor<2>,
    per_finger: usize,
    radius: f64,
    graphs: usize,
) -> Tensor<2> {
    let [rows, _] = nodes.dims();
    let f = fingers.dims()[0] / graphs;
    let device = nodes.device();
    let per = per_graph(graphs, rows / graphs);
    let mut out = nodes;
    for start in (0..f).step_by(per_finger.max(1)) {
        let tips: Vec<usize> = (0..graphs).map(|g| g * f + start).collect();
        let tip = per(fingers.clone().select(0, indices(&tips, &device))); // [G·K, 3]
        let (tx, ty, tz) = (
            tip.clone().slice([0..rows, 0..1]),
            tip.clone().slice([0..rows, 1..2]),
            tip.slice([0..rows, 2..3]),
        );
        let z = out.clone().slice([0..rows, 2..3]);
        // The nearest point of the axis: at the node's height, or the tip below it.
        let q = Tensor::cat(vec![tx, ty, z.max_pair(tz)], 1);
        let d = out.clone() - q.clone();
        let dist = d
            .clone()
            .powf_scalar(2.0)
            .sum_dim(1)
            .add_scalar(1e-12)
            .sqrt();
        let scale = dist.recip().mul_scalar(radius as f32);
        let inside = scale.clone().greater_elem(1.0).expand([rows, 3]);
        // Nodes outside keep their exact values (q + d is not bit-equal to the node).
        out = out.mask_where(inside, q + d * scale);
    }
    out
}

/// Spreads one row per graph (`[G, C]`) over the graph's `k` rows (`[G·k, C]`).
fn per_graph(graphs: usize, k: usize) -> impl Fn(Tensor<2>) -> Tensor<2> {
    move |t: Tensor<2>| {
        let c = t.dims()[1];
        t.reshape([graphs, 1, c])
            .expand([graphs, k, c])
            .reshape([graphs * k, c])
    }
}

/// The displacement `[K, 3]` of every node of `nodes` (`[K, 3]`) under a planar rigid motion
/// of the whole object: a turn by `turn` (`[1, 1]`, rad, counter-clockwise seen from above)
/// about the vertical through the nodes' centroid, then a slide by `slide` (`[1, 2]`, x and
/// y). Heights stay. Differentiable in all three. With `G` rows of `slide` and `turn`, `nodes`
/// holds `G` objects after each other (`[G·K, 3]`), each moved by its own.
pub fn planar_motion(nodes: &Tensor<2>, slide: Tensor<2>, turn: Tensor<2>) -> Tensor<2> {
    let g = slide.dims()[0];
    let [rows, _] = nodes.dims();
    let per = per_graph(g, rows / g);
    let (cos, sin) = (per(turn.clone().cos()), per(turn.sin()));
    let xy = nodes.clone().slice([0..rows, 0..2]);
    let centre = xy
        .clone()
        .reshape([g, rows / g, 2])
        .mean_dim(1)
        .reshape([g, 2]);
    let rel = xy - per(centre);
    let (rx, ry) = (
        rel.clone().slice([0..rows, 0..1]),
        rel.slice([0..rows, 1..2]),
    );
    let dx = cos.clone() * rx.clone() - sin.clone() * ry.clone() - rx.clone();
    let dy = sin * rx + cos * ry.clone() - ry;
    let planar = Tensor::cat(vec![dx, dy], 1) + per(slide);
    Tensor::cat(vec![planar, Tensor::zeros([rows, 1], &nodes.device())], 1)
}

/// `[N, 3]` tensor of points.
pub fn points_tensor(points: &[Point], device: &Device) -> Tensor<2> {
    let v: Vec<f32> = points
        .iter()
        .flat_map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect();
    Tensor::from_data(TensorData::new(v, [points.len(), 3]), device)
}

impl Dynamics {
    /// A freshly initialised model.
    pub fn new(config: DynamicsConfig, device: &Device) -> Dynamics {
        let net = DynamicsNet {
            backbone: config
                .variant
                .uses_cnn()
                .then(|| SparseBackbone::new(VOXEL_FEATURES, device)),
            propnet: PropNet::new(
                PropNetConfig {
                    node_in: config.node_in(),
                    edge_in: EDGE_FEATURES,
                    width: config.width,
                    steps: config.propagation_steps,
                    out: 3,
                    global: config.global,
                },
                device,
            )
            .zero_output()
            // The CNN's features start out unheard, the node's own inputs initialised as
            // `no-cnn`'s: the CNN variants' GNN warm-up is then `no-cnn`'s training.
            .zero_tail(config.cnn_features()),
            // Starts at "no rigid motion", as the per-node predictor starts at no motion.
            rigid: config
                .rigid
                .then(|| Mlp::new(&[config.width, config.width, 3], device).zero_last()),
        };
        Dynamics { config, net }
    }

    /// The voxel set abstraction features `[K, C]` of object nodes at `objects` (world, host
    /// values) from the CNN over `voxels`; `None` for GNN-only variants. Computed once, at a
    /// rollout's first step; each node keeps its features through the rollout (the nodes are
    /// the same material points throughout).
    pub fn voxel_features(
        &self,
        voxels: &Voxels,
        objects: &[Point],
        spec: &GridSpec,
        device: &Device,
    ) -> Result<Option<Tensor<2>>> {
        let Some(backbone) = &self.net.backbone else {
            return Ok(None);
        };
        let kept;
        let voxels = if self.config.cnn_plane {
            voxels
        } else {
            kept = voxels.without(PLANE);
            &kept
        };
        if voxels.is_empty() {
            return Err(DynamicsError::Input(
                "no occupied voxels for the CNN".into(),
            ));
        }
        let x = Tensor::<2>::from_data(
            TensorData::new(voxels.features.clone(), [voxels.len(), VOXEL_FEATURES]),
            device,
        );
        let levels = backbone.forward(&voxels.coords, voxels.dims, x);
        // Level-1 voxel units, continuous (VSA floors them per level).
        let nodes: Vec<[f64; 3]> = objects
            .iter()
            .map(|p| {
                let d = p - spec.origin;
                [d.x / spec.voxel, d.y / spec.voxel, d.z / spec.voxel]
            })
            .collect();
        Ok(Some(voxel_set_abstraction(&levels, &nodes)))
    }

    /// Zero CNN features for `k` object nodes (`None` for GNN-only variants): what the
    /// propagation network trains on in the warm-up epochs, before the CNN runs.
    pub fn blank_features(&self, k: usize, device: &Device) -> Option<Tensor<2>> {
        self.net
            .backbone
            .is_some()
            .then(|| Tensor::zeros([k, self.config.cnn_features()], device))
    }

    /// The CNN features of `seq`'s object nodes at step `j`, from that step's occupancy
    /// (`None` for GNN-only variants, whose sequences carry no voxels).
    pub fn features_at(
        &self,
        seq: &crate::GripSequence,
        j: usize,
        spec: &GridSpec,
        device: &Device,
    ) -> Result<Option<Tensor<2>>> {
        match seq.voxels.get(j) {
            Some(v) => self.voxel_features(v, &seq.states[j], spec, device),
            None => Ok(None),
        }
    }

    /// One step: `past` holds the object nodes at t − history … t (oldest first, `[K, 3]`
    /// each), `fingers` the finger nodes at t and t + 1 (`[F, 3]`), `features` the nodes' CNN
    /// features. Returns the object nodes at t + 1.
    pub fn step(
        &self,
        past: &[Tensor<2>],
        fingers: (&Tensor<2>, &Tensor<2>),
        features: Option<&Tensor<2>>,
    ) -> Result<Tensor<2>> {
        let projected = self.project(features)?;
        self.step_projected(past, fingers, projected.as_ref())
    }

    /// The node encoder's product with the object nodes' CNN features (`[K, width]`): what
    /// [`Dynamics::step_projected`] takes, computed once per rollout since the features stay
    /// the same through it. Errors if the variant needs features and has none.
    pub fn project(&self, features: Option<&Tensor<2>>) -> Result<Option<Tensor<2>>> {
        if !self.config.variant.uses_cnn() {
            return Ok(None);
        }
        let feat = features.ok_or_else(|| {
            DynamicsError::Input(format!(
                "variant {} needs voxel features",
                self.config.variant
            ))
        })?;
        Ok(Some(self.net.propnet.project_tail(feat.clone())))
    }

    /// [`Dynamics::step`] with the CNN features already projected ([`Dynamics::project`]).
    pub fn step_projected(
        &self,
        past: &[Tensor<2>],
        fingers: (&Tensor<2>, &Tensor<2>),
        projected: Option<&Tensor<2>>,
    ) -> Result<Tensor<2>> {
        self.step_batch(past, fingers, projected, 1)
    }

    /// [`Dynamics::step_projected`] of `graphs` states at once, as one disjoint graph: every
    /// tensor holds the graphs' rows one graph after the other (object nodes `[G·K, 3]`, finger
    /// nodes `[G·F, 3]`, projected features `[G·K, width]`), and each graph is stepped as it
    /// would be alone (its own edges, centroid, graph-level mean, rigid motion and fingers).
    /// Returns the object nodes at t + 1, `[G·K, 3]`.
    pub fn step_batch(
        &self,
        past: &[Tensor<2>],
        fingers: (&Tensor<2>, &Tensor<2>),
        projected: Option<&Tensor<2>>,
        graphs: usize,
    ) -> Result<Tensor<2>> {
        let c = &self.config;
        if past.len() != c.history + 1 {
            return Err(DynamicsError::Input(format!(
                "a step needs {} past states, got {}",
                c.history + 1,
                past.len()
            )));
        }
        let now = past.last().expect("non-empty").clone();
        let device = now.device();
        let [k, _] = now.dims();
        let [f, _] = fingers.0.dims();
        if graphs == 0 || k % graphs != 0 || f % graphs != 0 {
            return Err(DynamicsError::Input(format!(
                "{k} object and {f} finger nodes are not {graphs} graphs of equal size"
            )));
        }
        let batch = Batch {
            graphs,
            objects: k / graphs,
            fingers: f / graphs,
        };
        let host_objects = to_points(&now)?;
        let host_fingers = to_points(fingers.0)?;
        let one = |objects: &[Point], fingers: &[Point]| {
            Graph::radius_split(
                objects,
                fingers,
                c.radius,
                c.finger_radius,
                c.neighbours,
                (c.finger_nodes, c.finger_neighbours),
            )
        };
        let (per_k, per_f) = (batch.objects, batch.fingers);
        let each: Vec<Graph> = (0..graphs)
            .into_par_iter()
            .map(|g| {
                one(
                    &host_objects[g * per_k..(g + 1) * per_k],
                    &host_fingers[g * per_f..(g + 1) * per_f],
                )
            })
            .collect();
        let graph = batch.merge(&each);

        // Node features.
        let unit_p = (1.0 / POSITION_UNIT) as f32;
        let unit_m = (1.0 / MOTION_UNIT) as f32;
        let (origin_objects, origin_fingers) = if c.centred {
            let xy = Tensor::<1>::from_data(TensorData::new(vec![1.0f32, 1.0, 0.0], [3]), &device);
            let centroid = batch.object_means(now.clone()) * xy.unsqueeze_dim::<2>(0);
            (
                per_graph(graphs, batch.objects)(centroid.clone()),
                per_graph(graphs, batch.fingers)(centroid),
            )
        } else {
            (
                Tensor::zeros([k, 3], &device),
                Tensor::zeros([f, 3], &device),
            )
        };
        let mut object_cols = vec![(now.clone() - origin_objects).mul_scalar(unit_p)];
        for w in past.windows(2).rev() {
            object_cols.push((w[1].clone() - w[0].clone()).mul_scalar(unit_m));
        }
        object_cols.push(Tensor::zeros([k, 3], &device));
        object_cols.push(Tensor::ones([k, 1], &device));
        object_cols.push(Tensor::zeros([k, 1], &device));
        let mut finger_cols = vec![(fingers.0.clone() - origin_fingers).mul_scalar(unit_p)];
        if c.history > 0 {
            finger_cols.push(Tensor::zeros([f, 3 * c.history], &device));
        }
        finger_cols.push((fingers.1.clone() - fingers.0.clone()).mul_scalar(unit_m));
        finger_cols.push(Tensor::zeros([f, 1], &device));
        finger_cols.push(Tensor::ones([f, 1], &device));
        // The CNN features are the node input's last columns (zero for finger nodes); they
        // enter through their projection by the encoder's first layer.
        let tail = match (c.variant.uses_cnn(), projected) {
            (false, _) => None,
            (true, Some(p)) => {
                let width = p.dims()[1];
                Some(Tensor::cat(
                    vec![p.clone(), Tensor::zeros([f, width], &device)],
                    0,
                ))
            }
            (true, None) => {
                return Err(DynamicsError::Input(format!(
                    "variant {} needs voxel features",
                    c.variant
                )));
            }
        };
        let nodes = Tensor::cat(
            vec![Tensor::cat(object_cols, 1), Tensor::cat(finger_cols, 1)],
            0,
        );

        // Edge features from the positions, so that gradients reach the fingers.
        let all = Tensor::cat(vec![now.clone(), fingers.0.clone()], 0);
        let edges = if graph.is_empty() {
            Tensor::zeros([0, EDGE_FEATURES], &device)
        } else if !device.is_autodiff() {
            // No gradient wanted: the same values from the host positions, without nine
            // edge-sized tensor operations.
            let e = graph.len();
            let f = edge_features_host(&graph, &host_objects, &host_fingers, c.radius);
            Tensor::<2>::from_data(TensorData::new(f, [e, EDGE_FEATURES]), &device)
        } else {
            let e = graph.len();
            let offset = (all.clone().select(0, indices(&graph.senders, &device))
                - all.select(0, indices(&graph.receivers, &device)))
            .mul_scalar((1.0 / c.radius) as f32);
            let length = offset
                .clone()
                .powf_scalar(2.0)
                .sum_dim(1)
                .add_scalar(1e-12)
                .sqrt();
            let rel: Vec<f32> = graph
                .relations
                .iter()
                .flat_map(|r| match r {
                    Relation::ObjectObject => [1.0, 0.0],
                    Relation::FingerObject => [0.0, 1.0],
                })
                .collect();
            let rel = Tensor::<2>::from_data(TensorData::new(rel, [e, 2]), &device);
            Tensor::cat(vec![offset, length, rel], 1)
        };
        let h = self
            .net
            .propnet
            .forward_states_batch(nodes, tail, edges, &graph, batch);
        let out = self.net.propnet.predict(h.clone());
        let motion = tanh(out.slice([0..k, 0..3])).mul_scalar(c.max_motion as f32);
        let mut next = now.clone() + motion;
        if let Some(head) = &self.net.rigid {
            let width = h.dims()[1];
            let o = tanh(head.forward(batch.object_means(h.slice([0..k, 0..width])))); // [G, 3]
            let slide = o
                .clone()
                .slice([0..graphs, 0..2])
                .mul_scalar(c.max_motion as f32);
            let turn = o.slice([0..graphs, 2..3]).mul_scalar(MAX_TURN as f32);
            next = next + planar_motion(&now, slide, turn);
        }
        Ok(if c.finger_capsule > 0.0 {
            push_out_of_fingers_batch(next, fingers.1, c.finger_nodes, c.finger_capsule, graphs)
        } else {
            next
        })
    }

    /// Rolls out over the finger trajectory `fingers` (t = 0 … T, `[F, 3]` each) from `past`
    /// (`history + 1` states ending at t = 0): the predicted object nodes at t = 1 … T.
    pub fn rollout(
        &self,
        past: Vec<Tensor<2>>,
        fingers: &[Tensor<2>],
        features: Option<&Tensor<2>>,
    ) -> Result<Vec<Tensor<2>>> {
        self.rollout_batch(past, fingers, features, 1)
    }

    /// [`Dynamics::rollout`] of `graphs` states at once, laid out as [`Dynamics::step_batch`]
    /// takes them.
    pub fn rollout_batch(
        &self,
        mut past: Vec<Tensor<2>>,
        fingers: &[Tensor<2>],
        features: Option<&Tensor<2>>,
        graphs: usize,
    ) -> Result<Vec<Tensor<2>>> {
        let mut out = Vec::with_capacity(fingers.len().saturating_sub(1));
        let projected = self.project(features)?;
        for w in fingers.windows(2) {
            let next = self.step_batch(&past, (&w[0], &w[1]), projected.as_ref(), graphs)?;
            past.remove(0);
            past.push(next.clone());
            out.push(next);
        }
        Ok(out)
    }

    /// The whole of `seq`'s grip rolled out from its first state (CNN features from its first
    /// occupancy, if the variant has a CNN): the predicted object nodes after every step.
    pub fn rollout_grip(
        &self,
        seq: &crate::GripSequence,
        spec: &GridSpec,
        device: &Device,
    ) -> Result<Vec<Tensor<2>>> {
        let features = self.features_at(seq, 0, spec, device)?;
        let past = seq
            .past(0, self.config.history)
            .into_iter()
            .map(|s| points_tensor(s, device))
            .collect();
        let fingers: Vec<Tensor<2>> = seq
            .fingers
            .iter()
            .map(|f| points_tensor(f, device))
            .collect();
        self.rollout(past, &fingers, features.as_ref())
    }

    /// The `history + 1` past states of a rollout starting from rest at `start`.
    pub fn at_rest(&self, start: &Tensor<2>) -> Vec<Tensor<2>> {
        vec![start.clone(); self.config.history + 1]
    }
}
