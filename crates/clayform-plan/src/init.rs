//! Shape-based action initialization (paper Sec. III-D, Fig. 6): where a grip should squeeze
//! to move the material that lies outside the goal.
//!
//! The state is shifted so that its centre meets the goal's; its points within `near` of the
//! goal are dropped; the rest is cut into `m` slabs along x and `m` along y (the two branches
//! of Fig. 6c), and each slab's cost is the summed distance of its points to the goal. The two
//! costliest slabs give the grip: its axis (rz) is the line through their centres of the
//! remaining state points, its centre the projection onto that line of the midpoint of the
//! goal's centres in the same two slabs. The paper's text picks "the two largest cost regions";
//! its caption one per branch — taking the two largest overall is what squeezes a block
//! symmetrically when the goal is narrower along one axis, so that is what this does.
//!
//! [`around_centre`] reads the same construction in 3D, over axes through the goal's centre,
//! for material that lies on top of the goal rather than beside it (a two-layer stamp).

use clayform_geom::{Point, PointIndex};

use crate::{PlanError, Result};

/// Parameters of the initialization.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InitParams {
    /// Slabs per axis (the paper: 3 to 6).
    pub m: usize,
    /// State points closer than this to the goal stay where they are (m).
    pub near: f64,
    /// Narrowest finger distance (centre to centre) the gripper reaches (m).
    pub min_width: f64,
}

/// An initial grip: `[x, y, z, rz, l]` with z the height of the contact (the middle of the
/// material the fingers meet; the caller places the fingers' centres from it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InitialGrip {
    /// Grip centre (world, m).
    pub centre: Point,
    /// Rotation about z, in [0, π).
    pub rz: f64,
    /// Final distance between the finger centres (m).
    pub l: f64,
}

fn centroid(p: &[Point]) -> Point {
    let s = p
        .iter()
        .fold(nalgebra::Vector3::zeros(), |a, q| a + q.coords);
    Point::from(s / p.len().max(1) as f64)
}

/// Fig. 6's grip line from two regions: the axis through the centres of the state's material
/// to move in them (`s1`, `s2`; level with `planar`), the centre the projection onto it of the
/// midpoint of the goal's centres there (`m1`, `m2`: of `g1`, `g2`, the state's where the goal
/// has none there). `None` where the two centres meet.
struct Line {
    centre: Point,
    u: nalgebra::Vector3<f64>,
    m1: Point,
    m2: Point,
}

impl Line {
    fn through(
        s1: &[Point],
        s2: &[Point],
        g1: &[Point],
        g2: &[Point],
        planar: bool,
    ) -> Option<Line> {
        let (c1, c2) = (centroid(s1), centroid(s2));
        let mut axis = c2 - c1;
        if planar {
            axis.z = 0.0;
        }
        let len = axis.norm();
        if len < 1e-9 {
            return None;
        }
        let u = axis / len;
        let (m1, m2) = (
            if g1.is_empty() { c1 } else { centroid(g1) },
            if g2.is_empty() { c2 } else { centroid(g2) },
        );
        let mid = Point::from((m1.coords + m2.coords) / 2.0);
        Some(Line {
            centre: c1 + u * (mid - c1).dot(&u),
            u,
            m1,
            m2,
        })
    }
}

/// The initial grip that moves `state` toward `goal`; `None` when nothing of the state lies
/// outside the goal (no grip is needed). The first of [`shape_based_candidates`].
pub fn shape_based(state: &[Point], goal: &[Point], p: InitParams) -> Result<Option<InitialGrip>> {
    Ok(shape_based_candidates(state, goal, p)?.into_iter().next())
}

/// The grips of the shape-based initialization, best first: the line through the two
/// costliest slabs of either branch, then the line through the two costliest slabs along x
/// and that along y (the caption's reading of Fig. 6e, a pair "from two branches
/// respectively"), where they differ from the first. Where the goal is symmetric the slabs'
/// costs tie, and the first grip depends on which tie sampling noise breaks (a slab along x
/// and one along y: a diagonal, off-centre squeeze); the per-branch lines squeeze across the
/// middle instead, which is what building up a centred stamp needs. Empty when nothing of
/// the state lies outside the goal.
pub fn shape_based_candidates(
    state: &[Point],
    goal: &[Point],
    p: InitParams,
) -> Result<Vec<InitialGrip>> {
    if state.is_empty() || goal.is_empty() {
        return Err(PlanError::Input("empty state or goal".into()));
    }
    if !(3..=6).contains(&p.m) {
        return Err(PlanError::Input(format!(
            "m = {}: the paper uses 3 to 6",
            p.m
        )));
    }
    let shift = centroid(goal) - centroid(state);
    let aligned: Vec<Point> = state.iter().map(|q| q + shift).collect();
    let goal_index = PointIndex::new(goal);
    // (point, distance to the goal) of the points outside it.
    let rest: Vec<(Point, f64)> = aligned
        .iter()
        .filter_map(|q| {
            let d = goal_index.nearest(q).map(|n| n.distance)?;
            (d > p.near).then_some((*q, d))
        })
        .collect();
    if rest.len() < 2 {
        return Ok(Vec::new());
    }
    // The slabs: m along x, then m along y, over the aligned state's extent.
    let (lo, hi) = aligned.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), q| {
            (
                [lo[0].min(q.x), lo[1].min(q.y)],
                [hi[0].max(q.x), hi[1].max(q.y)],
            )
        },
    );
    let slab = |q: &Point, axis: usize| {
        let v = if axis == 0 { q.x } else { q.y };
        let t = (v - lo[axis]) / (hi[axis] - lo[axis]).max(1e-12);
        ((t * p.m as f64).floor() as isize).clamp(0, p.m as isize - 1) as usize
    };
    let mut cost = vec![0.0; 2 * p.m];
    for (q, d) in &rest {
        cost[slab(q, 0)] += d;
        cost[p.m + slab(q, 1)] += d;
    }
    let costliest = |regions: std::ops::Range<usize>| -> (usize, usize) {
        let mut order: Vec<usize> = regions.collect();
        order.sort_by(|&a, &b| cost[b].total_cmp(&cost[a]).then(a.cmp(&b)));
        (order[0], order[1])
    };
    let in_region = |q: &Point, r: usize| {
        if r < p.m {
            slab(q, 0) == r
        } else {
            slab(q, 1) == r - p.m
        }
    };
    let rest: Vec<Point> = rest.into_iter().map(|(q, _)| q).collect();
    let members = |pts: &[Point], r: usize| -> Vec<Point> {
        pts.iter().copied().filter(|q| in_region(q, r)).collect()
    };
    let grip = |(r1, r2): (usize, usize)| -> Option<InitialGrip> {
        let (s1, s2) = (members(&rest, r1), members(&rest, r2));
        let (g1, g2) = (members(goal, r1), members(goal, r2));
        if s1.is_empty() || s2.is_empty() {
            return None;
        }
        let Line { centre, u, m1, m2 } = Line::through(&s1, &s2, &g1, &g2, false)?;
        // The fingers close to where the goal's material ends along the axis.
        let l = ((m2 - m1).dot(&u)).abs().max(p.min_width);
        let rz = u.y.atan2(u.x).rem_euclid(std::f64::consts::PI);
        Some(InitialGrip {
            centre: centre - shift,
            rz,
            l,
        })
    };
    let pairs = [
        costliest(0..2 * p.m),
        costliest(0..p.m),
        costliest(p.m..2 * p.m),
    ];
    let mut out: Vec<InitialGrip> = Vec::new();
    for (i, &pair) in pairs.iter().enumerate() {
        if pairs[..i]
            .iter()
            .any(|&q| q == pair || q == (pair.1, pair.0))
        {
            continue;
        }
        // Without the overall pair's grip there is none to offer.
        match grip(pair) {
            Some(g) => out.push(g),
            None if i == 0 => return Ok(Vec::new()),
            None => {}
        }
    }
    Ok(out)
}

/// A grip across the goal's centre: the third partition, sectors about the goal's centre
/// instead of slabs, for goals whose material gathers toward the middle (a two-layer stamp:
/// the rim's top has to go up onto the upper layer from every side).
///
/// The paper's slabs along x and y only ever line up at 0° or 90° there, and a pinch across
/// the same strip twice moves little the second time (docs/HISTORY.md, "Two-layer stamp"):
/// the sequence that builds a stamp turns a little each grip. So the axes are `4m` lines
/// through the centre (11.25° apart for m = 4), each scored by the points outside the goal
/// within half a step of it on either side; the costliest gives the grip as in Fig. 6 (the
/// line through the two halves' centres, the centre the projection of the goal's centres'
/// midpoint) and, in 3D, `tip`: the goal's top under that material, so that the fingers push
/// what lies above the goal and leave the layer below it; the fingers stop where the goal's
/// material above the tips ends along the axis. Two departures from the slabs, both because
/// the goal is a volume here: the state is aligned to the goal on the plane only (it stands
/// on the table; aligned in z, a slab's bottom under a taller goal would count as material
/// to move), and a point is outside the goal only past the goal's own point spacing as well
/// as `near` (300 points fill a stamp 7 mm apart, so most points inside it are 4–5 mm from
/// the nearest).
pub fn around_centre(
    state: &[Point],
    goal: &[Point],
    p: InitParams,
) -> Result<Option<CentredGrip>> {
    if state.is_empty() || goal.len() < 2 {
        return Err(PlanError::Input("empty state or goal".into()));
    }
    if !(3..=6).contains(&p.m) {
        return Err(PlanError::Input(format!(
            "m = {}: the paper uses 3 to 6",
            p.m
        )));
    }
    let gc = centroid(goal);
    let mut shift = gc - centroid(state);
    shift.z = 0.0;
    let goal_index = PointIndex::new(goal);
    let mut gaps: Vec<f64> = goal
        .iter()
        .filter_map(|q| goal_index.k_nearest(q, 2).get(1).map(|n| n.distance))
        .collect();
    gaps.sort_by(f64::total_cmp);
    let spacing = gaps[gaps.len() / 2];
    let outside = p.near.max(spacing);
    let rest: Vec<(Point, f64)> = state
        .iter()
        .map(|q| q + shift)
        .filter_map(|q| {
            let d = goal_index.nearest(&q).map(|n| n.distance)?;
            (d > outside).then_some((q, d))
        })
        .collect();
    // The goal's top under q: its highest point within a spacing of q's column and below q.
    let top_under = |q: &Point| {
        goal.iter()
            .filter(|g| (g.x - q.x).hypot(g.y - q.y) < spacing && g.z < q.z)
            .map(|g| g.z)
            .reduce(f64::max)
    };
    // The share of that material which lies above the goal (goal under it) rather than
    // beside it: what tells a layer to build from a footprint to narrow.
    let total: f64 = rest.iter().map(|(_, d)| d).sum();
    let above = if total > 0.0 {
        rest.iter()
            .filter(|(q, _)| top_under(q).is_some())
            .map(|(_, d)| d)
            .sum::<f64>()
            / total
    } else {
        0.0
    };
    let axes = 4 * p.m;
    let step = std::f64::consts::PI / axes as f64;
    // Whether q's bearing from the centre is within half a step of axis j's line.
    let near_axis = |q: &Point, j: usize| {
        let a = ((q.y - gc.y).atan2(q.x - gc.x) - j as f64 * step).rem_euclid(std::f64::consts::PI);
        a.min(std::f64::consts::PI - a) < 0.5 * step
    };
    let cost: Vec<f64> = (0..axes)
        .map(|j| {
            rest.iter()
                .filter(|(q, _)| near_axis(q, j))
                .map(|(_, d)| d)
                .sum()
        })
        .collect();
    // The costliest axis; the lowest index among equals.
    let j = (0..axes).fold(0, |b, a| if cost[a] > cost[b] { a } else { b });
    if cost[j] <= 0.0 {
        return Ok(None);
    }
    let dir = nalgebra::Vector3::new((j as f64 * step).cos(), (j as f64 * step).sin(), 0.0);
    let on_axis: Vec<Point> = rest
        .iter()
        .map(|(q, _)| *q)
        .filter(|q| near_axis(q, j))
        .collect();
    // The two halves of the axis, by the side of the centre a point lies on.
    let halves = |pts: &mut dyn Iterator<Item = Point>| -> (Vec<Point>, Vec<Point>) {
        pts.partition(|q| (q - gc).dot(&dir) < 0.0)
    };
    let (s1, s2) = halves(&mut on_axis.iter().copied());
    if s1.is_empty() || s2.is_empty() {
        return Ok(None);
    }
    let (g1, g2) = halves(&mut goal.iter().copied().filter(|q| near_axis(q, j)));
    let Some(Line { centre, u, m1, m2 }) = Line::through(&s1, &s2, &g1, &g2, true) else {
        return Ok(None);
    };
    // The goal's top under each point to move (the table where the goal has nothing under
    // it), and the median of those.
    let floor = state.iter().map(|q| q.z).fold(f64::INFINITY, f64::min);
    let mut tops: Vec<f64> = on_axis
        .iter()
        .map(|q| top_under(q).map_or(floor, |t| t.max(floor)))
        .collect();
    tops.sort_by(f64::total_cmp);
    let tip = tops[tops.len() / 2];
    // The fingers stop where the goal's material above the tips ends along the axis (its
    // centres' distance, as the slabs take it, would close them onto the upper layer).
    let reach = goal
        .iter()
        .filter(|g| g.z > tip && near_axis(g, j))
        .map(|g| (g - centre).dot(&u).abs())
        .fold(0.0, f64::max);
    let l = if reach > 0.0 {
        2.0 * reach
    } else {
        ((m2 - m1).dot(&u)).abs()
    }
    .max(p.min_width);
    Ok(Some(CentredGrip {
        grip: InitialGrip {
            centre: centre - shift,
            rz: u.y.atan2(u.x).rem_euclid(std::f64::consts::PI),
            l,
        },
        tip,
        cost,
        above,
    }))
}

/// A grip of [`around_centre`].
#[derive(Clone, Debug, PartialEq)]
pub struct CentredGrip {
    /// The grip.
    pub grip: InitialGrip,
    /// The height the finger tips go down to: the goal's top under the material the grip
    /// moves (world z, m).
    pub tip: f64,
    /// The cost of every axis, the k-th at k · π / (4m) from x.
    pub cost: Vec<f64>,
    /// The share of the cost of all the material outside the goal (not only this axis's)
    /// that lies above the goal, with goal material under it, rather than beside it.
    pub above: f64,
}
