//! The state graph and the propagation network (RoboCraft's dynamics model, after Li et al.'s
//! DPI-Net): node and relation encoders, `steps` rounds of relation and node propagation with
//! the effects summed at the receivers, and a per-node predictor.

use burn::module::{Module, Param};
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::relu;
use burn::tensor::{Device, IndexingUpdateOp, Int, Tensor, TensorData};
use clayform_geom::{Point, PointIndex};

use crate::host::{self, HostLinear, host_values};

/// Relation types of the state graph (RoboCraft's).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Relation {
    /// Object node to object node.
    ObjectObject = 0,
    /// Finger node to object node.
    FingerObject = 1,
}

/// Directed edges `sender → receiver` with their relation type.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Graph {
    /// Sending node per edge.
    pub senders: Vec<usize>,
    /// Receiving node per edge.
    pub receivers: Vec<usize>,
    /// Relation per edge.
    pub relations: Vec<Relation>,
}

impl Graph {
    /// Radius edges among `object` nodes (both directions, no self loops) and from every
    /// `finger` node to the object nodes within `radius`. Nodes are numbered objects first, then
    /// fingers. Rebuilt every step: the k-d tree makes it cheap.
    pub fn radius(object: &[Point], finger: &[Point], radius: f64) -> Graph {
        Self::radius_capped(object, finger, radius, usize::MAX)
    }

    /// As [`Graph::radius`], each object node receiving from at most its `cap` nearest object
    /// neighbours (fingers always reach every object node in range): bounds the edge count,
    /// and with it the cost of a propagation step, whatever the density.
    pub fn radius_capped(object: &[Point], finger: &[Point], radius: f64, cap: usize) -> Graph {
        Self::radius_split(
            object,
            finger,
            radius,
            radius,
            cap,
            (finger.len(), usize::MAX),
        )
    }

    /// As [`Graph::radius_capped`] with finger→object edges out to `finger_radius`: a finger
    /// that moves far in one step must reach the nodes it will meet during it. `finger` is
    /// `fingers.0` consecutive runs of nodes, one run per finger; each object node hears from
    /// at most the `fingers.1` nearest nodes of each finger within range (the nearest tell it
    /// where the finger is and how it moves; a whole finger's worth per node triples the edges).
    pub fn radius_split(
        object: &[Point],
        finger: &[Point],
        radius: f64,
        finger_radius: f64,
        cap: usize,
        fingers: (usize, usize),
    ) -> Graph {
        let index = PointIndex::new(object);
        let mut g = Graph::default();
        for (i, p) in object.iter().enumerate() {
            // The node itself is dropped: the nearest `cap + 1` (by distance, ties by index)
            // hold the `cap` nearest others, the same as the whole neighbourhood would.
            for n in index
                .nearest_within(p, radius, cap.saturating_add(1))
                .into_iter()
                .filter(|n| n.index != i)
                .take(cap)
            {
                g.senders.push(n.index);
                g.receivers.push(i);
                g.relations.push(Relation::ObjectObject);
            }
        }
        let n = object.len();
        let (per, keep) = (fingers.0.max(1), fingers.1);
        let mut near: Vec<(f64, usize)> = Vec::with_capacity(per);
        for (i, p) in object.iter().enumerate() {
            for (run, nodes) in finger.chunks(per).enumerate() {
                near.clear();
                near.extend(
                    nodes
                        .iter()
                        .enumerate()
                        .map(|(j, q)| ((q - p).norm(), run * per + j))
                        .filter(|&(d, _)| d <= finger_radius),
                );
                near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                for &(_, f) in near.iter().take(keep) {
                    g.senders.push(n + f);
                    g.receivers.push(i);
                    g.relations.push(Relation::FingerObject);
                }
            }
        }
        g
    }

    /// Number of edges.
    pub fn len(&self) -> usize {
        self.senders.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.senders.is_empty()
    }
}

/// How a batch of equal-sized state graphs is laid out as one disjoint graph: the object nodes
/// of every graph (`objects` each, graph after graph), then the finger nodes of every graph
/// (`fingers` each, in the same order). Objects first keeps the per-node predictions of all
/// graphs one slice, as in a single graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Batch {
    /// Graphs.
    pub graphs: usize,
    /// Object nodes per graph.
    pub objects: usize,
    /// Finger nodes per graph.
    pub fingers: usize,
}

impl Batch {
    /// Total object nodes.
    pub fn object_rows(&self) -> usize {
        self.graphs * self.objects
    }

    /// Every row of `rows` (`[G·(objects + fingers), C]`, laid out as the batch) replaced by
    /// the mean of its graph's rows.
    pub fn graph_means(&self, rows: &Tensor<2>) -> Tensor<2> {
        let (g, k, f) = (self.graphs, self.objects, self.fingers);
        let [v, c] = rows.dims();
        let objects = rows.clone().slice([0..g * k, 0..c]).reshape([g, k, c]);
        let mut sum = objects.sum_dim(1);
        if f > 0 {
            let fingers = rows.clone().slice([g * k..v, 0..c]).reshape([g, f, c]);
            sum = sum + fingers.sum_dim(1);
        }
        let mean = sum.div_scalar((k + f) as f32); // [G, 1, C]
        let mut parts = vec![mean.clone().expand([g, k, c]).reshape([g * k, c])];
        if f > 0 {
            parts.push(mean.expand([g, f, c]).reshape([g * f, c]));
        }
        Tensor::cat(parts, 0)
    }

    /// The per-graph mean `[G, C]` of the object rows `[G·objects, C]`.
    pub fn object_means(&self, rows: Tensor<2>) -> Tensor<2> {
        let c = rows.dims()[1];
        rows.reshape([self.graphs, self.objects, c])
            .mean_dim(1)
            .reshape([self.graphs, c])
    }

    /// The graphs' own edges merged into one graph of the batch: `graphs[g]` numbers its nodes
    /// as a single graph does (its objects, then its fingers).
    pub fn merge(&self, graphs: &[Graph]) -> Graph {
        let (k, f) = (self.objects, self.fingers);
        let fingers_start = self.object_rows();
        let node = |g: usize, i: usize| {
            if i < k {
                g * k + i
            } else {
                fingers_start + g * f + (i - k)
            }
        };
        let mut out = Graph::default();
        for (g, one) in graphs.iter().enumerate() {
            out.senders.extend(one.senders.iter().map(|&i| node(g, i)));
            out.receivers
                .extend(one.receivers.iter().map(|&i| node(g, i)));
            out.relations.extend_from_slice(&one.relations);
        }
        out
    }
}

/// A multi-layer perceptron with ReLU between layers (none after the last).
#[derive(Module, Debug)]
pub struct Mlp {
    layers: Vec<Linear>,
}

impl Mlp {
    /// `sizes[0] → sizes[1] → … → sizes[last]`.
    pub fn new(sizes: &[usize], device: &Device) -> Mlp {
        Mlp {
            layers: sizes
                .windows(2)
                .map(|w| LinearConfig::new(w[0], w[1]).init(device))
                .collect(),
        }
    }

    /// The same with the last layer's weights and bias zero: its output starts at exactly 0.
    pub fn zero_last(mut self) -> Mlp {
        if let Some(l) = self.layers.pop() {
            let [d_in, d_out] = l.weight.dims();
            let device = l.weight.device();
            self.layers.push(
                LinearConfig::new(d_in, d_out)
                    .with_initializer(burn::nn::Initializer::Zeros)
                    .init(&device),
            );
        }
        self
    }

    /// The same with the first layer's weights on the last `c` input columns zero and the
    /// others (and the bias) initialised as for an input of the first columns alone: at first
    /// it is the network of the first columns, whatever the last `c` hold, and those (features
    /// learnt alongside it, such as a CNN's) come in as far as the loss wants them. Initialised
    /// over all columns instead, the first columns' weights would be smaller by the square root
    /// of the columns' ratio (5.4 for a node's 8 inputs beside 224 CNN features), a network that
    /// learnt measurably slower.
    pub fn zero_tail(mut self, c: usize) -> Mlp {
        if c == 0 {
            // Nothing to change (and no fresh draw of weights: GNN-only networks stay as
            // their seeds made them).
            return self;
        }
        if let Some(l0) = self.layers.first_mut() {
            let [d_in, d_out] = l0.weight.dims();
            let c = c.min(d_in);
            let device = l0.weight.device();
            let head = LinearConfig::new(d_in - c, d_out).init(&device);
            let weight = Tensor::cat(
                vec![head.weight.val(), Tensor::zeros([c, d_out], &device)],
                0,
            );
            // Detached: a leaf again (on an autodiff device `cat` records an operation).
            l0.weight = Param::from_tensor(weight.detach());
            l0.bias = head.bias;
        }
        self
    }

    /// Applies it to rows whose input is split in two: `x` holds the first input columns, and
    /// `tail` (`[N, out of the first layer]`, from [`Mlp::project_tail`]) the first layer's
    /// product with the remaining ones. Equal to `forward` on the concatenated input; a tail
    /// that stays the same over many calls is projected once.
    pub fn forward_split(&self, x: Tensor<2>, tail: Option<Tensor<2>>) -> Tensor<2> {
        let Some((l0, rest)) = self.layers.split_first() else {
            return x;
        };
        let w = l0.weight.val();
        let [d_in, d_out] = w.dims();
        let cols = x.dims()[1];
        let w = if cols == d_in {
            w
        } else {
            w.slice([0..cols, 0..d_out])
        };
        let mut y = x.matmul(w);
        if let Some(b) = &l0.bias {
            y = y + b.val().unsqueeze_dim::<2>(0);
        }
        if let Some(t) = tail {
            y = y + t;
        }
        for l in rest {
            y = l.forward(relu(y));
        }
        y
    }

    /// The first layer's product with the last `t.dims()[1]` input columns (no bias): the
    /// `tail` of [`Mlp::forward_split`].
    pub fn project_tail(&self, t: Tensor<2>) -> Tensor<2> {
        let w = self.layers[0].weight.val();
        let [d_in, d_out] = w.dims();
        let c = t.dims()[1];
        t.matmul(w.slice([d_in - c..d_in, 0..d_out]))
    }

    /// Its only layer, if it has exactly one (then it is a plain linear map).
    pub fn single(&self) -> Option<&Linear> {
        match self.layers.as_slice() {
            [l] => Some(l),
            _ => None,
        }
    }

    /// Applies it to rows `[N, in]`.
    pub fn forward(&self, mut x: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len().saturating_sub(1);
        for (i, l) in self.layers.iter().enumerate() {
            x = l.forward(x);
            if i < last {
                x = relu(x);
            }
        }
        x
    }
}

/// Sizes of a [`PropNet`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PropNetConfig {
    /// Node input features.
    pub node_in: usize,
    /// Edge input features.
    pub edge_in: usize,
    /// Hidden width (RoboCraft: 150).
    pub width: usize,
    /// Propagation rounds (RoboCraft: 2).
    pub steps: usize,
    /// Outputs per node (a displacement: 3).
    pub out: usize,
    /// Whether every node's update also sees the mean of all nodes' states (a graph-level
    /// block): radius edges carry a push a few centimetres in two rounds, while a slab pushed
    /// by one finger slides as a whole.
    pub global: bool,
}

/// The propagation network.
///
/// The relation propagator's first layer acts on `[edge code, h_sender, h_receiver]`; it is
/// split into its three blocks so that the node blocks are applied once per node and gathered
/// per edge (`W·[e, h_s, h_r] = W_e·e + (W_s·h)[s] + (W_r·h)[r]`), and the edge block once per
/// rollout step: the same function, a fraction of the work on graphs with many more edges than
/// nodes.
#[derive(Module, Debug)]
pub struct PropNet {
    node_encoder: Mlp,
    edge_encoder: Mlp,
    relation_edge: Linear,
    relation_sender: Linear,
    relation_receiver: Linear,
    relation_rest: Mlp,
    node_propagator: Mlp,
    predictor: Mlp,
    steps: usize,
    global: bool,
}

/// Row indices as an integer tensor (for `select` / `select_assign`).
pub fn indices(v: &[usize], device: &Device) -> Tensor<1, Int> {
    let v: Vec<i64> = v.iter().map(|&i| i as i64).collect();
    let n = v.len();
    Tensor::from_data(TensorData::new(v, [n]), device)
}

impl Mlp {
    /// Its two layers on the host, if it has exactly two.
    fn host_pair(&self) -> Option<(HostLinear, HostLinear)> {
        match self.layers.as_slice() {
            [a, b] => Some((HostLinear::new(a), HostLinear::new(b))),
            _ => None,
        }
    }
}

impl PropNet {
    /// A freshly initialised network.
    pub fn new(c: PropNetConfig, device: &Device) -> PropNet {
        let w = c.width;
        PropNet {
            node_encoder: Mlp::new(&[c.node_in, w, w], device),
            edge_encoder: Mlp::new(&[c.edge_in, w, w], device),
            relation_edge: LinearConfig::new(w, w).init(device),
            relation_sender: LinearConfig::new(w, w).with_bias(false).init(device),
            relation_receiver: LinearConfig::new(w, w).with_bias(false).init(device),
            relation_rest: Mlp::new(&[w, w], device),
            node_propagator: Mlp::new(&[if c.global { 4 } else { 3 } * w, w, w], device),
            predictor: Mlp::new(&[w, w, c.out], device),
            steps: c.steps,
            global: c.global,
        }
    }

    /// The same with a zero predictor output layer: a displacement predictor then starts as
    /// "nothing moves", the strong baseline when states are noisy, and learns motion only where
    /// the data support it (random initial outputs would be millimetres of random motion a
    /// step, which a rollout accumulates).
    pub fn zero_output(mut self) -> PropNet {
        self.predictor = self.predictor.zero_last();
        self
    }

    /// The same with the node encoder's weights on the last `c` node inputs zero
    /// ([`Mlp::zero_tail`]).
    pub fn zero_tail(mut self, c: usize) -> PropNet {
        self.node_encoder = self.node_encoder.zero_tail(c);
        self
    }

    /// Per-node outputs `[V, out]` from node features `[V, node_in]` and edge features
    /// `[E, edge_in]` over `graph`.
    ///
    /// Two exact rewrites keep the per-edge work to one `[E, w] × [w, w]` product: the edge
    /// encoder's last layer and `relation_edge` are consecutive linear maps, applied as their
    /// product; and the relation propagator's last layer is linear, so it is applied after the
    /// sum over each receiver's edges (`Σ_e (W·x_e + b) = W·Σ_e x_e + deg·b`) — per node, not
    /// per edge. The function (and the parameters) are those of the unfused network.
    pub fn forward(&self, nodes: Tensor<2>, edges: Tensor<2>, graph: &Graph) -> Tensor<2> {
        self.forward_split(nodes, None, edges, graph)
    }

    /// [`PropNet::forward`] with the node input split: `nodes` holds its first columns and
    /// `tail` the node encoder's projection of the rest ([`PropNet::project_tail`]), e.g. CNN
    /// features that stay the same through a rollout.
    pub fn forward_split(
        &self,
        nodes: Tensor<2>,
        tail: Option<Tensor<2>>,
        edges: Tensor<2>,
        graph: &Graph,
    ) -> Tensor<2> {
        self.predict(self.forward_states(nodes, tail, edges, graph))
    }

    /// The nodes' states `[V, width]` after the propagation rounds, before the predictor:
    /// what a graph-level head pools ([`PropNet::forward_split`] is `predict` of them).
    pub fn forward_states(
        &self,
        nodes: Tensor<2>,
        tail: Option<Tensor<2>>,
        edges: Tensor<2>,
        graph: &Graph,
    ) -> Tensor<2> {
        self.states(nodes, tail, edges, graph, None)
    }

    /// [`PropNet::forward_states`] of a batch of graphs laid out as `batch` says: the same
    /// function of each graph, its graph-level block the mean over that graph's own nodes.
    /// Equal to `forward_states` of every graph alone, in one pass of tensor operations.
    pub fn forward_states_batch(
        &self,
        nodes: Tensor<2>,
        tail: Option<Tensor<2>>,
        edges: Tensor<2>,
        graph: &Graph,
        batch: Batch,
    ) -> Tensor<2> {
        if batch.graphs == 1 {
            return self.forward_states(nodes, tail, edges, graph);
        }
        self.states(nodes, tail, edges, graph, Some(batch))
    }

    /// The propagation rounds: over one graph (`batch` `None`; on the host where no gradient is
    /// wanted) or a batch of them.
    fn states(
        &self,
        nodes: Tensor<2>,
        tail: Option<Tensor<2>>,
        edges: Tensor<2>,
        graph: &Graph,
        batch: Option<Batch>,
    ) -> Tensor<2> {
        let device = nodes.device();
        let [v, _] = nodes.dims();
        let node_code = self.node_encoder.forward_split(nodes, tail);
        let mut h = node_code.clone();
        if graph.is_empty() {
            return h;
        }
        // In-degree of every node, for the summed bias.
        let mut deg = vec![0f32; v];
        for &i in &graph.receivers {
            deg[i] += 1.0;
        }
        if !device.is_autodiff() && batch.is_none() {
            return self.rounds_on_host(node_code, edges, graph, &deg);
        }
        let width = node_code.dims()[1];
        let rest = self
            .relation_rest
            .single()
            .expect("relation_rest is one layer");
        let (s, r) = (
            indices(&graph.senders, &device),
            indices(&graph.receivers, &device),
        );
        let deg = Tensor::<2>::from_data(TensorData::new(deg, [v, 1]), &device);
        let edge_term = self.edge_term(edges);
        for _ in 0..self.steps {
            let hs = self.relation_sender.forward(h.clone()).select(0, s.clone());
            let hr = self
                .relation_receiver
                .forward(h.clone())
                .select(0, r.clone());
            let pre = relu(edge_term.clone() + hs + hr);
            let pooled = Tensor::<2>::zeros([v, width], &device).select_assign(
                0,
                r.clone(),
                pre,
                IndexingUpdateOp::Add,
            );
            let mut summed = pooled.matmul(rest.weight.val());
            if let Some(b) = &rest.bias {
                summed = summed + deg.clone() * b.val().unsqueeze_dim::<2>(0);
            }
            let mut input = vec![node_code.clone(), summed, h.clone()];
            if self.global {
                input.push(match batch {
                    None => h.clone().mean_dim(0).expand([v, width]),
                    Some(b) => b.graph_means(&h),
                });
            }
            // Residual: each round refines the nodes' state.
            h = h + self.node_propagator.forward(Tensor::cat(input, 1));
        }
        h
    }

    /// The propagation rounds of [`PropNet::forward_states`] where no gradient is wanted,
    /// from the node encoding `node_code` and the receivers' in-degrees `deg`: the edge
    /// encoder, a round's gather, ReLU and scatter-add, and the node propagator run on the
    /// host ([`host`]), as do the rounds' products of node states with a weight matrix. As
    /// tensors, every round made five edge-sized tensors (a fresh megabyte each here), and the
    /// propagator and the small products cost a third of the step (docs/BENCHMARKS.md).
    fn rounds_on_host(
        &self,
        node_code: Tensor<2>,
        edges: Tensor<2>,
        graph: &Graph,
        deg: &[f32],
    ) -> Tensor<2> {
        let device = node_code.device();
        let [v, width] = node_code.dims();
        let tensor = |x: Vec<f32>, cols: usize| -> Tensor<2> {
            Tensor::from_data(TensorData::new(x, [v, cols]), &device)
        };
        let term = self.edge_term_host(edges);
        let rest = self
            .relation_rest
            .single()
            .expect("relation_rest is one layer");
        let rest = HostLinear::new(rest);
        let (sender, receiver) = (
            HostLinear::new(&self.relation_sender),
            HostLinear::new(&self.relation_receiver),
        );
        let propagator = self.node_propagator.host_pair();
        let code = host_values(node_code);
        let mut h = code.clone();
        let cols = if self.global { 4 } else { 3 } * width;
        let mut input = vec![0f32; v * cols];
        let zero = vec![0f32; width];
        for _ in 0..self.steps {
            let pooled = host::pool_relations(
                (&term, width),
                (&graph.senders, &graph.receivers),
                &host::dense(&h, width, (&sender.w, &sender.b)),
                &host::dense(&h, width, (&receiver.w, &receiver.b)),
                v,
            );
            let mut summed = host::dense(&pooled, width, (&rest.w, &zero));
            for (row, &d) in summed.chunks_exact_mut(width).zip(deg) {
                for (x, &b) in row.iter_mut().zip(&rest.b) {
                    *x += d * b;
                }
            }
            let mut mean = vec![0f32; width];
            if self.global {
                for row in h.chunks_exact(width) {
                    for (m, &x) in mean.iter_mut().zip(row) {
                        *m += x;
                    }
                }
                mean.iter_mut().for_each(|m| *m /= v as f32);
            }
            for (i, row) in input.chunks_exact_mut(cols).enumerate() {
                let node = i * width..(i + 1) * width;
                row[..width].copy_from_slice(&code[node.clone()]);
                row[width..2 * width].copy_from_slice(&summed[node.clone()]);
                row[2 * width..3 * width].copy_from_slice(&h[node]);
                if self.global {
                    row[3 * width..].copy_from_slice(&mean);
                }
            }
            let delta = match &propagator {
                Some((l1, l2)) => {
                    host::dense_relu_dense(&input, cols, (&l1.w, &l1.b), (&l2.w, &l2.b))
                }
                None => host_values(self.node_propagator.forward(tensor(input.clone(), cols))),
            };
            // Residual: each round refines the nodes' state.
            for (x, d) in h.iter_mut().zip(delta) {
                *x += d;
            }
        }
        tensor(h, width)
    }

    /// The per-node outputs `[V, out]` of states from [`PropNet::forward_states`].
    pub fn predict(&self, h: Tensor<2>) -> Tensor<2> {
        self.predictor.forward(h)
    }

    /// The node encoder's first-layer product with the last `t.dims()[1]` node input columns,
    /// for [`PropNet::forward_split`].
    pub fn project_tail(&self, t: Tensor<2>) -> Tensor<2> {
        self.node_encoder.project_tail(t)
    }

    /// [`PropNet::edge_term`] on the host ([`host::dense_relu_dense`]), rows of `width`.
    fn edge_term_host(&self, edges: Tensor<2>) -> Vec<f32> {
        let [_, d_in] = edges.dims();
        match self.edge_encoder.layers.as_slice() {
            [first, last] => {
                let (w, b) = self.fused_edge_map(last);
                let first = HostLinear::new(first);
                host::dense_relu_dense(
                    &host_values(edges),
                    d_in,
                    (&first.w, &first.b),
                    (&host_values(w), &host_values(b.unsqueeze_dim::<2>(0))),
                )
            }
            _ => host_values(self.edge_term(edges)),
        }
    }

    /// `relation_edge ∘ last` as one linear map: its weight `[in, width]` and bias.
    fn fused_edge_map(&self, last: &Linear) -> (Tensor<2>, Tensor<1>) {
        let re = &self.relation_edge;
        let w = last.weight.val().matmul(re.weight.val());
        let [_, width] = w.dims();
        let mut b = Tensor::<1>::zeros([width], &w.device());
        if let Some(b2) = &last.bias {
            b = b + b2
                .val()
                .unsqueeze_dim::<2>(0)
                .matmul(re.weight.val())
                .squeeze_dim::<1>(0);
        }
        if let Some(br) = &re.bias {
            b = b + br.val();
        }
        (w, b)
    }

    /// `relation_edge(edge_encoder(edges))` with the two consecutive linear maps multiplied
    /// into one.
    fn edge_term(&self, edges: Tensor<2>) -> Tensor<2> {
        let layers = &self.edge_encoder.layers;
        let Some((last, first)) = layers.split_last() else {
            return self.relation_edge.forward(edges);
        };
        let mut x = edges;
        for l in first {
            x = relu(l.forward(x));
        }
        let (w, b) = self.fused_edge_map(last);
        x.matmul(w) + b.unsqueeze_dim::<2>(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unfused forward pass, layer by layer as the network is defined: the reference the
    /// fused `PropNet::forward` is tested against.
    fn forward_reference(
        net: &PropNet,
        nodes: Tensor<2>,
        edges: Tensor<2>,
        graph: &Graph,
    ) -> Tensor<2> {
        let device = nodes.device();
        let [v, _] = nodes.dims();
        let node_code = net.node_encoder.forward(nodes);
        let mut h = node_code.clone();
        if graph.is_empty() {
            return net.predictor.forward(h);
        }
        let edge_term = net.relation_edge.forward(net.edge_encoder.forward(edges));
        let (s, r) = (
            indices(&graph.senders, &device),
            indices(&graph.receivers, &device),
        );
        let width = node_code.dims()[1];
        for _ in 0..net.steps {
            let hs = net.relation_sender.forward(h.clone()).select(0, s.clone());
            let hr = net
                .relation_receiver
                .forward(h.clone())
                .select(0, r.clone());
            let effect = net.relation_rest.forward(relu(edge_term.clone() + hs + hr));
            let summed = Tensor::<2>::zeros([v, width], &device).select_assign(
                0,
                r.clone(),
                effect,
                IndexingUpdateOp::Add,
            );
            let mut input = vec![node_code.clone(), summed, h.clone()];
            if net.global {
                input.push(h.clone().mean_dim(0).expand([v, width]));
            }
            h = h + net.node_propagator.forward(Tensor::cat(input, 1));
        }
        net.predictor.forward(h)
    }

    #[test]
    fn radius_graph_edges() {
        let object = [
            Point::new(0.0, 0.0, 0.0),
            Point::new(0.01, 0.0, 0.0),
            Point::new(0.05, 0.0, 0.0),
        ];
        let finger = [Point::new(0.0, 0.008, 0.0)];
        let g = Graph::radius(&object, &finger, 0.012);
        // 0 ↔ 1, finger → 0 and → 1 (1 is at √(0.01² + 0.008²) = 0.0128 > 0.012: no).
        assert_eq!(g.len(), 3);
        assert!(
            g.relations[..2]
                .iter()
                .all(|&r| r == Relation::ObjectObject)
        );
        assert_eq!((g.senders[2], g.receivers[2]), (3, 0));
        assert_eq!(g.relations[2], Relation::FingerObject);
        // Capped at one neighbour: the nearer of two keeps its edge.
        let object = [
            Point::new(0.0, 0.0, 0.0),
            Point::new(0.004, 0.0, 0.0),
            Point::new(-0.006, 0.0, 0.0),
        ];
        let g = Graph::radius_capped(&object, &[], 0.012, 1);
        let into0: Vec<usize> = (0..g.len())
            .filter(|&e| g.receivers[e] == 0)
            .map(|e| g.senders[e])
            .collect();
        assert_eq!(into0, vec![1]);
        assert_eq!(g.len(), 3);
        // Two fingers of three nodes, one object node between them: it hears from the two
        // nearest of each finger in range, not from the third of either.
        let object = [Point::new(0.0, 0.0, 0.0)];
        let finger: Vec<Point> = [-0.01, 0.01]
            .iter()
            .flat_map(|&x| [0.0, 0.005, 0.02].map(|z| Point::new(x, 0.0, z)))
            .collect();
        let g = Graph::radius_split(&object, &finger, 0.012, 0.03, 12, (3, 2));
        let mut heard: Vec<usize> = g.senders.clone();
        heard.sort_unstable();
        assert_eq!(heard, vec![1, 2, 4, 5]);
        assert!(g.relations.iter().all(|&r| r == Relation::FingerObject));
    }

    #[test]
    fn a_zero_tail_hears_only_the_first_columns() {
        use burn::tensor::Distribution;
        let device = Device::flex();
        device.seed(3);
        let mlp = Mlp::new(&[40, 16, 4], &device).zero_tail(32);
        let x = Tensor::<2>::random([10, 40], Distribution::Normal(0.0, 1.0), &device);
        let head = x.clone().slice([0..10, 0..8]);
        let other = Tensor::cat(
            vec![
                head.clone(),
                Tensor::random([10, 32], Distribution::Normal(0.0, 1.0), &device),
            ],
            1,
        );
        let values = host_values;
        let y = values(mlp.forward(x));
        assert_eq!(y, values(mlp.forward(other)));
        // … and equals the network on the first columns alone.
        let alone = values(mlp.forward_split(head, None));
        assert!(y.iter().zip(&alone).all(|(a, b)| (a - b).abs() <= 1e-5));
        // The first columns' weights are as for an 8-column input (Kaiming-uniform bound
        // 1/√8), not for 40 (1/√40 = 0.158).
        let w = values(mlp.layers[0].weight.val());
        let largest = w.iter().fold(0f32, |m, v| m.max(v.abs()));
        assert!(largest > 0.25 && largest <= 1.0 / 8f32.sqrt(), "{largest}");
        assert!(w[8 * 16..].iter().all(|&v| v == 0.0));
    }

    #[test]
    fn fused_forward_is_the_network() {
        use burn::tensor::Distribution;
        let device = Device::flex().autodiff();
        // Seeded: with fresh random weights and inputs every run, one run in about fifteen here
        // failed (a gradient 4e-3 off, relative): likely a pre-activation within rounding of
        // zero, where the fused and the layer-by-layer sums fall on opposite sides of a ReLU.
        device.seed(11);
        // A random cloud and one finger column: object–object and finger–object edges.
        let mut seed = 7u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let object: Vec<Point> = (0..60)
            .map(|_| Point::new(0.04 * next(), 0.04 * next(), 0.02 * next()))
            .collect();
        let finger: Vec<Point> = (0..5)
            .map(|i| Point::new(0.02, -0.003, 0.005 * i as f64))
            .collect();
        let graph = Graph::radius(&object, &finger, 0.012);
        assert!(graph.len() > 200, "{} edges", graph.len());
        let max_abs = |t: Tensor<2>| -> f32 {
            let v: Vec<f32> = t
                .abs()
                .max()
                .to_data()
                .convert::<f32>()
                .try_into_vec()
                .unwrap();
            v[0]
        };
        for global in [false, true] {
            let net = PropNet::new(
                PropNetConfig {
                    node_in: 9,
                    edge_in: 6,
                    width: 32,
                    steps: 2,
                    out: 3,
                    global,
                },
                &device,
            );
            let v = object.len() + finger.len();
            let nodes =
                Tensor::<2>::random([v, 9], Distribution::Normal(0.0, 1.0), &device).require_grad();
            let edges =
                Tensor::<2>::random([graph.len(), 6], Distribution::Normal(0.0, 1.0), &device)
                    .require_grad();
            // The node input split after column 6, its tail projected: the same network.
            let split = net.forward_split(
                nodes.clone().slice([0..v, 0..6]),
                Some(net.project_tail(nodes.clone().slice([0..v, 6..9]))),
                edges.clone(),
                &graph,
            );
            let fused = net.forward(nodes.clone(), edges.clone(), &graph);
            let reference = forward_reference(&net, nodes.clone(), edges.clone(), &graph);
            assert!(max_abs(split - fused.clone()) <= 1e-5 * max_abs(fused.clone()).max(1.0));
            let scale = max_abs(reference.clone());
            let diff = max_abs(fused.clone() - reference.clone());
            assert!(
                diff <= 1e-5 * scale.max(1.0),
                "global {global}: {diff} of {scale}"
            );
            // Without autodiff the rounds pool on the host: the same function.
            let host = net.valid().forward(
                nodes.clone().without_autodiff(),
                edges.clone().without_autodiff(),
                &graph,
            );
            assert!(!host.device().is_autodiff());
            let diff = max_abs(fused.clone().without_autodiff() - host);
            assert!(
                diff <= 1e-5 * scale.max(1.0),
                "global {global}, host: {diff} of {scale}"
            );
            // The same gradients, for the nodes and the edges.
            let g1 = fused.sum().backward();
            let g2 = reference.sum().backward();
            for (a, b) in [
                (nodes.grad(&g1).unwrap(), nodes.grad(&g2).unwrap()),
                (edges.grad(&g1).unwrap(), edges.grad(&g2).unwrap()),
            ] {
                let scale = max_abs(b.clone());
                let diff = max_abs(a - b);
                assert!(
                    diff <= 1e-4 * scale.max(1e-3),
                    "global {global}: {diff} of {scale}"
                );
            }
        }
    }
}
