//! Footprints: the robot and trailer outlines as rectangles, their corners at any pose or state
//! ([`outlines`]), and the region a rollout sweeps ([`SweptRegion`]) — the thing a planner checks
//! against aisles and obstacles.
//!
//! The robot outline (`robot.length` × `robot.width`) is centred on the body's centre of mass,
//! r_qcm ahead of q; a trailer's (`trailer.body_length` × `trailer.body_width`) on
//! [`Trailer::outline_center`] ahead of n. Corners are counter-clockwise from front-left.
//! Positions come from [`crate::kinematics::poses`].

use nalgebra::Vector2;

use crate::error::{Error, Result};
use crate::geometry::{
    edges_cross, polygon_contains, polygon_contains_strictly, rectangle_reach, Bounds,
};
pub use crate::geometry::{rectangle, union_area, ConvexPolygon};
use crate::kinematics::poses;
use crate::state::{StateLayout, THETA_Q};
use crate::trajectory::Trajectory;
use crate::vehicle::{Robot, Trailer, Vehicle, MAX_TRAILERS};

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

/// The farthest [`robot_outline`]'s corners lie from q, m (any heading).
pub(crate) fn robot_reach(robot: &Robot) -> f64 {
    rectangle_reach(robot.com_offset, robot.length, robot.width)
}

/// The farthest [`trailer_outline`]'s corners lie from n, m (any heading).
pub(crate) fn trailer_reach(trailer: &Trailer) -> f64 {
    rectangle_reach(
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
    layout.check_length(state.len())?;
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
        self.hulls.iter().any(|h| overlaps(h, obstacle, &bounds))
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

/// Whether the convex polygon `hull` overlaps the simple polygon `obstacle` whose bounding box
/// is `bounds` (touching is not overlapping): the one test of [`SweptRegion::intersects`] and
/// of the planner's collision cost.
pub(crate) fn overlaps(hull: &ConvexPolygon, obstacle: &[Vector2<f64>], bounds: &Bounds) -> bool {
    bounds.overlaps(&hull.bounds())
        && (hull
            .vertices()
            .iter()
            .any(|&v| polygon_contains_strictly(obstacle, v))
            || obstacle.iter().any(|&o| hull.contains_strictly(o))
            || edges_cross(hull, obstacle))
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
