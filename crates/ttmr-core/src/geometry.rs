//! Plane geometry for footprints: rectangles, inline convex polygons (hull, area, containment,
//! distance) and the exact area of a union of convex polygons (slab method).

use nalgebra::Vector2;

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

/// The farthest a [`rectangle`]'s corners lie from its (x, y), m, at every heading (the corners
/// turn about (x, y) with θ): √((|center_ahead| + length/2)² + (width/2)²), widened by a margin
/// for the corners' rounding, so that the disc of this radius about (x, y) holds them as
/// computed.
pub(crate) fn rectangle_reach(center_ahead: f64, length: f64, width: f64) -> f64 {
    let reach = (center_ahead.abs() + 0.5 * length).hypot(0.5 * width);
    reach * (1.0 + 1e-12) + 1e-12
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
    pub(crate) fn contains_strictly(&self, point: Vector2<f64>) -> bool {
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

    pub(crate) fn bounds(&self) -> Bounds {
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
pub(crate) struct Bounds {
    x_min: f64,
    x_max: f64,
    y_min: f64,
    y_max: f64,
}

impl Bounds {
    pub(crate) fn of(points: &[Vector2<f64>]) -> Self {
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

    /// The box of the disc of `radius` about `centre`.
    pub(crate) fn around(centre: Vector2<f64>, radius: f64) -> Self {
        Bounds {
            x_min: centre.x - radius,
            x_max: centre.x + radius,
            y_min: centre.y - radius,
            y_max: centre.y + radius,
        }
    }

    pub(crate) fn overlaps(&self, other: &Bounds) -> bool {
        self.x_min <= other.x_max
            && other.x_min <= self.x_max
            && self.y_min <= other.y_max
            && other.y_min <= self.y_max
    }

    fn contains(&self, p: Vector2<f64>) -> bool {
        self.x_min <= p.x && p.x <= self.x_max && self.y_min <= p.y && p.y <= self.y_max
    }

    pub(crate) fn covers(&self, other: &Bounds) -> bool {
        self.x_min <= other.x_min
            && other.x_max <= self.x_max
            && self.y_min <= other.y_min
            && other.y_max <= self.y_max
    }
}

/// (b − a) × (p − a): > 0 when p is left of the line a → b.
pub(crate) fn cross(a: Vector2<f64>, b: Vector2<f64>, p: Vector2<f64>) -> f64 {
    (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x)
}

pub(crate) fn point_segment_distance(p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>) -> f64 {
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
pub(crate) fn polygon_contains_strictly(ring: &[Vector2<f64>], p: Vector2<f64>) -> bool {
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
pub(crate) fn polygon_contains(ring: &[Vector2<f64>], p: Vector2<f64>) -> bool {
    on_boundary(ring, p) || polygon_contains_strictly(ring, p)
}

/// Whether an edge of `polygon` and an edge of `ring` cross at a point interior to both.
pub(crate) fn edges_cross(polygon: &ConvexPolygon, ring: &[Vector2<f64>]) -> bool {
    polygon.edges().any(|(a, b)| {
        ring_edges(ring).any(|(c, d)| {
            let (d1, d2) = (cross(a, b, c), cross(a, b, d));
            let (d3, d4) = (cross(c, d, a), cross(c, d, b));
            d1 * d2 < 0.0 && d3 * d4 < 0.0
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::Stream;

    #[test]
    fn a_rectangles_reach_holds_its_corners_and_is_tight() {
        let mut stream = Stream::new(16);
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * stream.next_uniform();
        for _ in 0..2000 {
            let (x, y, theta) = (u(-100.0, 100.0), u(-100.0, 100.0), u(-10.0, 10.0));
            let (ahead, length, width) = (u(-2.0, 2.0), u(0.01, 3.0), u(0.01, 3.0));
            let reach = rectangle_reach(ahead, length, width);
            let corners = rectangle(x, y, theta, ahead, length, width);
            // The planner's pre-test: the corners' box lies in the box of the reach's disc.
            let around = Bounds::around(Vector2::new(x, y), reach);
            let outline = Bounds::of(&corners);
            assert!(
                around.x_min <= outline.x_min
                    && outline.x_max <= around.x_max
                    && around.y_min <= outline.y_min
                    && outline.y_max <= around.y_max,
                "corners {corners:?} outside the reach {reach} of ({x}, {y})"
            );
            // The reach is the far corners' distance, whatever the heading.
            let farthest = corners
                .iter()
                .map(|c| (c - Vector2::new(x, y)).norm())
                .fold(0.0, f64::max);
            assert!(farthest <= reach, "{farthest} > {reach}");
            assert!(reach - farthest < 1e-9, "{farthest} far short of {reach}");
        }
        assert!((rectangle_reach(0.0, 3.0, 4.0) - 2.5).abs() < 1e-11);
        assert!((rectangle_reach(-1.0, 4.0, 8.0) - 5.0).abs() < 1e-11);
    }
}
