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
        let (c1, c2) = (centroid(&s1), centroid(&s2));
        let axis = c2 - c1;
        let len = axis.norm();
        if len < 1e-9 {
            return None;
        }
        let u = axis / len;
        // The goal's centres in the two slabs (the state's where the goal has none there).
        let (m1, m2) = (
            if g1.is_empty() { c1 } else { centroid(&g1) },
            if g2.is_empty() { c2 } else { centroid(&g2) },
        );
        let mid = Point::from((m1.coords + m2.coords) / 2.0);
        let centre = c1 + u * (mid - c1).dot(&u);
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
