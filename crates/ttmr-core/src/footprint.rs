//! Footprints: the robot and trailer outlines as rectangles, their corners at any pose or state
//! ([`outlines`]), and the region a rollout sweeps ([`SweptRegion`]) — the thing a planner checks
//! against aisles and obstacles.
//!
//! The robot outline (`robot.length` × `robot.width`) is centred on the body's centre of mass,
//! r_qcm ahead of q; a trailer's (`trailer.body_length` × `trailer.body_width`) on
//! [`Trailer::outline_center`] ahead of n. Corners are counter-clockwise from front-left.
//! Positions come from [`crate::kinematics::poses`].

use nalgebra::Vector2;

use crate::kinematics::poses;
use crate::state::{StateLayout, THETA_Q};
use crate::stepper::Trajectory;
use crate::vehicle::{Robot, Trailer, Vehicle, MAX_TRAILERS};
use crate::{Error, Result};

/// Corners of a `length` × `width` rectangle centred `center_ahead` ahead of (x, y) along θ,
/// counter-clockwise from front-left.
pub fn rectangle(
    x: f64,
    y: f64,
    theta: f64,
    center_ahead: f64,
    length: f64,
    width: f64,
) -> [Vector2<f64>; 4] {
    let (s, c) = theta.sin_cos();
    let e = Vector2::new(c, s);
    let n = Vector2::new(-s, c);
    let centre = Vector2::new(x, y) + e * center_ahead;
    let (hl, hw) = (length / 2.0, width / 2.0);
    [
        centre + e * hl + n * hw,
        centre - e * hl + n * hw,
        centre - e * hl - n * hw,
        centre + e * hl - n * hw,
    ]
}

/// The robot's outline with q at (x_q, y_q) and heading θ_q.
pub fn robot_outline(robot: &Robot, x_q: f64, y_q: f64, theta_q: f64) -> [Vector2<f64>; 4] {
    rectangle(
        x_q,
        y_q,
        theta_q,
        robot.com_offset,
        robot.length,
        robot.width,
    )
}

/// A trailer's outline with n at (x_n, y_n) and heading θ_n.
pub fn trailer_outline(trailer: &Trailer, x_n: f64, y_n: f64, theta_n: f64) -> [Vector2<f64>; 4] {
    rectangle(
        x_n,
        y_n,
        theta_n,
        trailer.outline_center(),
        trailer.body_length,
        trailer.body_width,
    )
}

/// The four corners of one body's outline, counter-clockwise from front-left.
pub type Corners = [Vector2<f64>; 4];

/// Outline corners of the robot and every trailer at one state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outlines {
    /// The robot's outline ([`robot_outline`]).
    pub robot: Corners,
    trailers: [Corners; MAX_TRAILERS],
    trailer_count: usize,
}

impl Outlines {
    /// Every trailer's outline ([`trailer_outline`]), first trailer first.
    pub fn trailers(&self) -> &[Corners] {
        &self.trailers[..self.trailer_count]
    }

    /// The outline of `body` (`None` for [`Body::All`] or a trailer that does not exist).
    pub fn of(&self, body: Body) -> Option<&Corners> {
        match body {
            Body::Robot => Some(&self.robot),
            Body::Trailer(i) => self.trailers().get(i),
            Body::All => None,
        }
    }
}

/// Outline corners of every body at `state` (layout order, see [`crate::state`]); a state of the
/// wrong length is an [`Error::StateLength`].
pub fn outlines(vehicle: &Vehicle, state: &[f64]) -> Result<Outlines> {
    let layout = StateLayout::new(vehicle);
    if state.len() != layout.len() {
        return Err(Error::StateLength {
            expected: layout.len(),
            got: state.len(),
            layout: layout.describe(),
        });
    }
    let poses = poses(vehicle, &layout, state);
    let q = &poses.robot;
    let mut result = Outlines {
        robot: robot_outline(&vehicle.robot, q.position.x, q.position.y, q.heading),
        ..Outlines::default()
    };
    for (i, (trailer, n)) in vehicle.trailers.iter().zip(&poses.trailers).enumerate() {
        result.trailers[i] = trailer_outline(trailer, n.position.x, n.position.y, n.heading);
        result.trailer_count = i + 1;
    }
    Ok(result)
}

/// Which bodies a [`SweptRegion`] covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Body {
    /// The robot.
    Robot,
    /// Trailer `i` (0: the one hitched to the robot).
    Trailer(usize),
    /// The robot and every trailer.
    All,
}

/// A convex polygon of at most [`ConvexPolygon::MAX_VERTICES`] vertices, counter-clockwise, stored
/// inline (no heap).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvexPolygon {
    vertices: [Vector2<f64>; ConvexPolygon::MAX_VERTICES],
    len: usize,
}

impl ConvexPolygon {
    /// Capacity: the hull of two rectangles.
    pub const MAX_VERTICES: usize = 8;

    /// The convex hull of at most [`Self::MAX_VERTICES`] finite points (collinear points
    /// dropped); `None` for no point, too many or a non-finite one.
    pub fn hull(points: &[Vector2<f64>]) -> Option<Self> {
        let n = points.len();
        if n == 0
            || n > Self::MAX_VERTICES
            || points.iter().any(|p| !p.iter().all(|v| v.is_finite()))
        {
            return None;
        }
        let mut sorted = [Vector2::zeros(); Self::MAX_VERTICES];
        sorted[..n].copy_from_slice(points);
        let sorted = &mut sorted[..n];
        sorted.sort_unstable_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        // Andrew's monotone chain: lower hull left to right, then upper hull right to left.
        let mut hull = [Vector2::zeros(); 2 * Self::MAX_VERTICES];
        let mut k = 0;
        for pass in 0..2 {
            let start = k;
            for i in 0..n {
                let p = if pass == 0 {
                    sorted[i]
                } else {
                    sorted[n - 1 - i]
                };
                while k >= start + 2 && cross(hull[k - 2], hull[k - 1], p) <= 0.0 {
                    k -= 1;
                }
                hull[k] = p;
                k += 1;
            }
            k -= 1; // the last point starts the other chain
        }
        let len = k.max(1);
        let mut vertices = [Vector2::zeros(); Self::MAX_VERTICES];
        vertices[..len].copy_from_slice(&hull[..len]);
        Some(ConvexPolygon { vertices, len })
    }

    /// The vertices, counter-clockwise.
    pub fn vertices(&self) -> &[Vector2<f64>] {
        &self.vertices[..self.len]
    }

    /// Edges (a, b) in order, the last one closing the polygon.
    fn edges(&self) -> impl Iterator<Item = (Vector2<f64>, Vector2<f64>)> + '_ {
        let v = self.vertices();
        (0..v.len()).map(move |i| (v[i], v[(i + 1) % v.len()]))
    }

    /// Area, m² (shoelace formula).
    pub fn area(&self) -> f64 {
        0.5 * self
            .edges()
            .map(|(a, b)| a.x * b.y - a.y * b.x)
            .sum::<f64>()
    }

    /// Whether `point` is inside or on the boundary.
    pub fn contains(&self, point: Vector2<f64>) -> bool {
        match self.len {
            1 => self.vertices[0] == point,
            2 => point_segment_distance(point, self.vertices[0], self.vertices[1]) == 0.0,
            _ => self.edges().all(|(a, b)| cross(a, b, point) >= 0.0),
        }
    }

    /// Whether `point` is strictly inside (not on the boundary).
    fn contains_strictly(&self, point: Vector2<f64>) -> bool {
        self.len >= 3 && self.edges().all(|(a, b)| cross(a, b, point) > 0.0)
    }

    /// Distance from `point` to the polygon, m (0 inside).
    pub fn distance_to(&self, point: Vector2<f64>) -> f64 {
        if self.contains(point) {
            return 0.0;
        }
        self.edges()
            .map(|(a, b)| point_segment_distance(point, a, b))
            .fold(f64::INFINITY, f64::min)
    }

    fn bounds(&self) -> Bounds {
        Bounds::of(self.vertices())
    }

    /// The interval [y_low, y_high] of the vertical line at `x` inside the polygon, if it meets
    /// the polygon away from vertical edges.
    fn section(&self, x: f64) -> Option<(f64, f64)> {
        let mut low = f64::INFINITY;
        let mut high = f64::NEG_INFINITY;
        for (a, b) in self.edges() {
            if a.x == b.x || x < a.x.min(b.x) || x > a.x.max(b.x) {
                continue;
            }
            let y = a.y + (x - a.x) * (b.y - a.y) / (b.x - a.x);
            low = low.min(y);
            high = high.max(y);
        }
        (low <= high).then_some((low, high))
    }
}

/// The region swept by bodies along a trajectory, as a conservative list of convex polygons: the
/// convex hull of each body's outline at two consecutive used samples.
///
/// The hull of two poses covers every straight-line interpolation between them; when the body
/// also rotates by Δθ over the step, a point moving on an arc of chord c bulges beyond the hull by
/// at most the sagitta (c/2)·tan(Δθ/4) = r(1 − cos(Δθ/2)), recorded as [`SweptRegion::bulge`] (for
/// planner steps of a few centimetres it is micrometres; pad obstacles by it to be strictly
/// conservative). On the inside of a turn a hull fills the notch between its two outlines, so it
/// over-covers (safely) by about (L/2)·sin(Δθ/2) across an edge of length L, and never by more
/// than the largest corner displacement between its samples. Accuracy: docs/embedding.md.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SweptRegion {
    hulls: Vec<ConvexPolygon>,
    bulge: f64,
}

impl SweptRegion {
    /// An empty sweep (no allocation until filled).
    pub fn new() -> Self {
        Self::default()
    }

    /// The sweep of `body` along `trajectory` using every `stride`-th sample (and the last).
    pub fn of(
        vehicle: &Vehicle,
        trajectory: &Trajectory,
        body: Body,
        stride: usize,
    ) -> Result<Self> {
        let mut sweep = SweptRegion::new();
        sweep.compute(vehicle, trajectory, body, stride)?;
        Ok(sweep)
    }

    /// Recomputes the sweep in place, reusing its buffer: the hulls of `body`'s outline at samples
    /// 0, stride, 2·stride, … and the last sample of `trajectory` taken pairwise (one sample: its
    /// outline). A state of the wrong length is an [`Error::StateLength`]; a trailer index beyond
    /// the chain an [`Error::InvalidParameter`].
    pub fn compute(
        &mut self,
        vehicle: &Vehicle,
        trajectory: &Trajectory,
        body: Body,
        stride: usize,
    ) -> Result<()> {
        self.hulls.clear();
        self.bulge = 0.0;
        if let Body::Trailer(i) = body {
            if i >= vehicle.trailers.len() {
                return Err(Error::invalid(
                    "body",
                    format!("Trailer({i})"),
                    format!("the vehicle has {} trailer(s)", vehicle.trailers.len()),
                ));
            }
        }
        let count = trajectory.len();
        if count == 0 {
            return Ok(());
        }
        let stride = stride.max(1);
        let used = (count - 1).div_ceil(stride) + 1;
        let bodies = match body {
            Body::All => 1 + vehicle.trailers.len(),
            _ => 1,
        };
        self.hulls.reserve(used.saturating_sub(1).max(1) * bodies);
        let sample = |k: usize| (k * stride).min(count - 1);
        let mut previous = outlines(vehicle, trajectory.state(0))?;
        let mut previous_headings = headings(vehicle, trajectory.state(0));
        if used == 1 {
            for corners in selected(&previous, body) {
                self.push_hull(corners, corners);
            }
            return Ok(());
        }
        for k in 1..used {
            let state = trajectory.state(sample(k));
            let current = outlines(vehicle, state)?;
            let current_headings = headings(vehicle, state);
            for (index, (a, b)) in selected(&previous, body)
                .zip(selected(&current, body))
                .enumerate()
            {
                self.push_hull(a, b);
                let slot = match body {
                    Body::Robot => 0,
                    Body::Trailer(i) => i + 1,
                    Body::All => index,
                };
                let turn = (current_headings[slot] - previous_headings[slot]).abs();
                for (p, q) in a.iter().zip(b) {
                    self.bulge = self.bulge.max((q - p).norm() / 2.0 * (turn / 4.0).tan());
                }
            }
            previous = current;
            previous_headings = current_headings;
        }
        Ok(())
    }

    fn push_hull(&mut self, a: &Corners, b: &Corners) {
        let points = [a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3]];
        // Finite corners of finite states: the hull always exists.
        if let Some(hull) = ConvexPolygon::hull(&points) {
            self.hulls.push(hull);
        }
    }

    /// The convex polygons, in time order (for [`Body::All`]: robot, then trailers, per step).
    pub fn hulls(&self) -> &[ConvexPolygon] {
        &self.hulls
    }

    /// Upper bound of how far the true swept region can reach beyond the hulls (arc sagitta of
    /// the rotating steps), m.
    pub fn bulge(&self) -> f64 {
        self.bulge
    }

    /// Area of the union of the hulls, m² (exact up to rounding; see [`union_area`]).
    pub fn area(&self) -> f64 {
        union_area(&self.hulls, None)
    }

    /// Area of the union of the hulls that lies outside the simple polygon `region` (any
    /// orientation), m²: 0 when the sweep fits inside it.
    pub fn area_outside(&self, region: &[Vector2<f64>]) -> f64 {
        union_area(&self.hulls, Some(region))
    }

    /// Whether every hull lies inside the simple polygon `region` (a corridor, any orientation;
    /// touching its boundary counts as inside).
    pub fn fits_inside(&self, region: &[Vector2<f64>]) -> bool {
        let bounds = Bounds::of(region);
        self.hulls.iter().all(|h| {
            let b = h.bounds();
            bounds.covers(&b)
                && h.vertices().iter().all(|&v| polygon_contains(region, v))
                && !region.iter().any(|&r| h.contains_strictly(r))
                && !edges_cross(h, region)
        })
    }

    /// Whether any hull overlaps the simple polygon `obstacle` (any orientation; touching is not
    /// overlapping).
    pub fn intersects(&self, obstacle: &[Vector2<f64>]) -> bool {
        let bounds = Bounds::of(obstacle);
        self.hulls.iter().any(|h| {
            bounds.overlaps(&h.bounds())
                && (h
                    .vertices()
                    .iter()
                    .any(|&v| polygon_contains_strictly(obstacle, v))
                    || obstacle.iter().any(|&o| h.contains_strictly(o))
                    || edges_cross(h, obstacle))
        })
    }

    /// Whether `point` is inside (or on) any hull.
    pub fn contains(&self, point: Vector2<f64>) -> bool {
        self.hulls.iter().any(|h| h.contains(point))
    }

    /// Distance from `point` to the swept region, m (0 inside; ∞ for an empty sweep).
    pub fn distance_to(&self, point: Vector2<f64>) -> f64 {
        self.hulls
            .iter()
            .map(|h| h.distance_to(point))
            .fold(f64::INFINITY, f64::min)
    }
}

/// Headings [θ_q, θ_n1, …] at a state of the right length.
fn headings(vehicle: &Vehicle, state: &[f64]) -> [f64; 1 + MAX_TRAILERS] {
    let layout = StateLayout::new(vehicle);
    let mut h = [0.0; 1 + MAX_TRAILERS];
    h[0] = state[THETA_Q];
    for i in 0..layout.trailers {
        h[i + 1] = state[layout.theta_trailer(i)];
    }
    h
}

/// The outlines of `body` in the order robot, trailers.
fn selected(outlines: &Outlines, body: Body) -> impl Iterator<Item = &Corners> + '_ {
    let (robot, trailers): (bool, &[Corners]) = match body {
        Body::Robot => (true, &[]),
        Body::Trailer(i) => (false, &outlines.trailers()[i..=i]),
        Body::All => (true, outlines.trailers()),
    };
    robot
        .then_some(&outlines.robot)
        .into_iter()
        .chain(trailers.iter())
}

/// Area of the union of convex polygons, minus the part inside `region` when given, m².
///
/// Slab method: the plane is cut into vertical slabs at every x where the boundary of the union
/// (or of `region`) has a vertex: the polygons' vertices and the crossings of their edges (and of
/// `region`'s), except those strictly inside a neighbouring polygon. Inside a slab the union's
/// section is bounded by fixed edges, so its length (minus `region`'s part) is linear in x and
/// the midpoint rule integrates it exactly: the result is exact up to floating-point rounding
/// (relative error ~1e-15 per slab). Cost: O(B·A log A) for B breakpoints and A polygons
/// overlapping a slab, plus the pairwise edge crossings; allocates work space.
pub fn union_area(polygons: &[ConvexPolygon], region: Option<&[Vector2<f64>]>) -> f64 {
    if polygons.is_empty() {
        return 0.0;
    }
    let bounds: Vec<Bounds> = polygons.iter().map(ConvexPolygon::bounds).collect();
    let mut order: Vec<usize> = (0..polygons.len()).collect();
    order.sort_unstable_by(|&a, &b| bounds[a].x_min.total_cmp(&bounds[b].x_min));

    // Only vertices of the union's boundary bend the section length: skip the (many) polygon
    // vertices and crossings that lie strictly inside a polygon neighbouring in index order
    // (a sweep's hulls come in time order). Keeping one too many is harmless.
    let mut breaks: Vec<f64> = Vec::new();
    for (i, polygon) in polygons.iter().enumerate() {
        for v in polygon.vertices() {
            if !covered_nearby(polygons, &bounds, *v, i, i) {
                breaks.push(v.x);
            }
        }
    }
    for (position, &i) in order.iter().enumerate() {
        for &j in &order[position + 1..] {
            if bounds[j].x_min > bounds[i].x_max {
                break;
            }
            if !bounds[i].overlaps(&bounds[j]) {
                continue;
            }
            for (a, b) in polygons[i].edges() {
                if !bounds[j].overlaps(&Bounds::of(&[a, b])) {
                    continue;
                }
                for (c, d) in polygons[j].edges() {
                    if let Some(p) = crossing(a, b, c, d) {
                        if !covered_nearby(polygons, &bounds, p, i, j) {
                            breaks.push(p.x);
                        }
                    }
                }
            }
        }
    }
    if let Some(region) = region {
        breaks.extend(region.iter().map(|v| v.x));
        for (c, d) in ring_edges(region) {
            let edge = Bounds::of(&[c, d]);
            for (i, polygon) in polygons.iter().enumerate() {
                if !bounds[i].overlaps(&edge) {
                    continue;
                }
                for (a, e) in polygon.edges() {
                    if let Some(p) = crossing(a, e, c, d) {
                        if !covered_nearby(polygons, &bounds, p, i, i) {
                            breaks.push(p.x);
                        }
                    }
                }
            }
        }
    }
    breaks.sort_unstable_by(f64::total_cmp);
    breaks.dedup();

    let mut active: Vec<usize> = Vec::new();
    let mut sections: Vec<(f64, f64)> = Vec::new();
    let mut union: Vec<(f64, f64)> = Vec::new();
    let mut region_ys: Vec<f64> = Vec::new();
    let mut next = 0;
    let mut area = 0.0;
    for pair in breaks.windows(2) {
        let (left, right) = (pair[0], pair[1]);
        let x = 0.5 * (left + right);
        while next < order.len() && bounds[order[next]].x_min < x {
            active.push(order[next]);
            next += 1;
        }
        active.retain(|&i| bounds[i].x_max > x);
        sections.clear();
        sections.extend(active.iter().filter_map(|&i| polygons[i].section(x)));
        if sections.is_empty() {
            continue;
        }
        sections.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        union.clear();
        for &(low, high) in &sections {
            match union.last_mut() {
                Some(last) if low <= last.1 => last.1 = last.1.max(high),
                _ => union.push((low, high)),
            }
        }
        let mut length: f64 = union.iter().map(|(l, h)| h - l).sum();
        if let Some(region) = region {
            region_ys.clear();
            for (c, d) in ring_edges(region) {
                if (c.x < x) != (d.x < x) {
                    region_ys.push(c.y + (x - c.x) * (d.y - c.y) / (d.x - c.x));
                }
            }
            region_ys.sort_unstable_by(f64::total_cmp);
            length -= overlap_length(&union, &region_ys);
        }
        area += (right - left) * length;
    }
    area
}

/// Length of the intersection of sorted disjoint intervals with the inside of a polygon given as
/// its sorted crossing ordinates (even-odd pairs).
fn overlap_length(intervals: &[(f64, f64)], ys: &[f64]) -> f64 {
    let mut total = 0.0;
    let mut i = 0;
    for inside in ys.chunks_exact(2) {
        let (low, high) = (inside[0], inside[1]);
        while i < intervals.len() && intervals[i].1 <= low {
            i += 1;
        }
        let mut j = i;
        while j < intervals.len() && intervals[j].0 < high {
            total += intervals[j].1.min(high) - intervals[j].0.max(low);
            j += 1;
        }
    }
    total
}

/// The intersection of segments ab and cd, if they meet and are not parallel.
fn crossing(
    a: Vector2<f64>,
    b: Vector2<f64>,
    c: Vector2<f64>,
    d: Vector2<f64>,
) -> Option<Vector2<f64>> {
    let r = b - a;
    let s = d - c;
    let denominator = r.x * s.y - r.y * s.x;
    if denominator == 0.0 {
        return None;
    }
    let w = c - a;
    let t = (w.x * s.y - w.y * s.x) / denominator;
    let u = (w.x * r.y - w.y * r.x) / denominator;
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)).then(|| a + r * t)
}

/// Whether `point` lies strictly inside one of the polygons within a few places of `i` or `j`
/// in index order (other than `i` and `j`): then it is no vertex of the union's boundary.
fn covered_nearby(
    polygons: &[ConvexPolygon],
    bounds: &[Bounds],
    point: Vector2<f64>,
    i: usize,
    j: usize,
) -> bool {
    const WINDOW: usize = 4;
    [i, j].iter().any(|&base| {
        let last = (base + WINDOW).min(polygons.len() - 1);
        (base.saturating_sub(WINDOW)..=last).any(|k| {
            k != i && k != j && bounds[k].contains(point) && polygons[k].contains_strictly(point)
        })
    })
}

/// Axis-aligned bounding box.
#[derive(Debug, Clone, Copy)]
struct Bounds {
    x_min: f64,
    x_max: f64,
    y_min: f64,
    y_max: f64,
}

impl Bounds {
    fn of(points: &[Vector2<f64>]) -> Self {
        let mut b = Bounds {
            x_min: f64::INFINITY,
            x_max: f64::NEG_INFINITY,
            y_min: f64::INFINITY,
            y_max: f64::NEG_INFINITY,
        };
        for p in points {
            b.x_min = b.x_min.min(p.x);
            b.x_max = b.x_max.max(p.x);
            b.y_min = b.y_min.min(p.y);
            b.y_max = b.y_max.max(p.y);
        }
        b
    }

    fn overlaps(&self, other: &Bounds) -> bool {
        self.x_min <= other.x_max
            && other.x_min <= self.x_max
            && self.y_min <= other.y_max
            && other.y_min <= self.y_max
    }

    fn contains(&self, p: Vector2<f64>) -> bool {
        self.x_min <= p.x && p.x <= self.x_max && self.y_min <= p.y && p.y <= self.y_max
    }

    fn covers(&self, other: &Bounds) -> bool {
        self.x_min <= other.x_min
            && other.x_max <= self.x_max
            && self.y_min <= other.y_min
            && other.y_max <= self.y_max
    }
}

/// (b − a) × (p − a): > 0 when p is left of the line a → b.
fn cross(a: Vector2<f64>, b: Vector2<f64>, p: Vector2<f64>) -> f64 {
    (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x)
}

fn point_segment_distance(p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    let ab = b - a;
    let length_sq = ab.norm_squared();
    let t = if length_sq > 0.0 {
        ((p - a).dot(&ab) / length_sq).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

/// Edges of a closed ring of vertices.
fn ring_edges(ring: &[Vector2<f64>]) -> impl Iterator<Item = (Vector2<f64>, Vector2<f64>)> + '_ {
    (0..ring.len()).map(move |i| (ring[i], ring[(i + 1) % ring.len()]))
}

fn on_boundary(ring: &[Vector2<f64>], p: Vector2<f64>) -> bool {
    ring_edges(ring).any(|(a, b)| {
        cross(a, b, p) == 0.0
            && p.x >= a.x.min(b.x)
            && p.x <= a.x.max(b.x)
            && p.y >= a.y.min(b.y)
            && p.y <= a.y.max(b.y)
    })
}

/// Even-odd test, boundary excluded.
fn polygon_contains_strictly(ring: &[Vector2<f64>], p: Vector2<f64>) -> bool {
    if on_boundary(ring, p) {
        return false;
    }
    let mut inside = false;
    for (a, b) in ring_edges(ring) {
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
            if p.x < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// Even-odd test, boundary included.
fn polygon_contains(ring: &[Vector2<f64>], p: Vector2<f64>) -> bool {
    on_boundary(ring, p) || polygon_contains_strictly(ring, p)
}

/// Whether an edge of `polygon` and an edge of `ring` cross at a point interior to both.
fn edges_cross(polygon: &ConvexPolygon, ring: &[Vector2<f64>]) -> bool {
    polygon.edges().any(|(a, b)| {
        ring_edges(ring).any(|(c, d)| {
            let (d1, d2) = (cross(a, b, c), cross(a, b, d));
            let (d3, d4) = (cross(c, d, a), cross(c, d, b));
            d1 * d2 < 0.0 && d3 * d4 < 0.0
        })
    })
}
