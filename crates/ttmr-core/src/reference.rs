//! Reference trajectories for tracking control: a path of lines and arcs traversed with a speed
//! profile (circle, waypoints with rounded corners, figure eight, lane change, line, reverse
//! line), or time-stamped samples (CSV). Each gives the reference pose, speed and yaw rate at t.

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Turning direction of a circle (`reference.direction`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Direction {
    /// Counter-clockwise.
    #[default]
    Left,
    /// Clockwise.
    Right,
}

/// Which way the vehicle moves along a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Travel {
    /// Facing the direction of travel.
    #[default]
    Forward,
    /// Backing up: the heading is the path tangent + π and the speed negative (pushing the
    /// trailer).
    Reverse,
}

/// One reference sample at time t: pose of the tracked point, its forward speed and yaw rate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReferenceSample {
    /// x_r, m.
    pub x: f64,
    /// y_r, m.
    pub y: f64,
    /// θ_r: heading of the vehicle (not of its motion when reversing), rad, continuous.
    pub theta: f64,
    /// v_r: forward speed along θ_r (negative when reversing), m/s.
    pub speed: f64,
    /// ω_r = θ̇_r, rad/s.
    pub yaw_rate: f64,
}

/// A piece of a path.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Segment {
    /// Straight piece from (x, y) with heading, of the given length (may be infinite).
    Line {
        x: f64,
        y: f64,
        heading: f64,
        length: f64,
    },
    /// Arc from (x, y) with initial heading, signed curvature κ (left > 0), of the given length.
    Arc {
        x: f64,
        y: f64,
        heading: f64,
        curvature: f64,
        length: f64,
    },
}

impl Segment {
    fn length(&self) -> f64 {
        match *self {
            Segment::Line { length, .. } | Segment::Arc { length, .. } => length,
        }
    }

    /// Pose (x, y, heading) and curvature at arc length `s` from the segment start.
    fn at(&self, s: f64) -> (f64, f64, f64, f64) {
        match *self {
            Segment::Line { x, y, heading, .. } => {
                let (sin_h, cos_h) = crate::trig::sin_cos(heading);
                (x + s * cos_h, y + s * sin_h, heading, 0.0)
            }
            Segment::Arc {
                x,
                y,
                heading,
                curvature,
                ..
            } => {
                let angle = heading + curvature * s;
                let (sin_h, cos_h) = crate::trig::sin_cos(heading);
                let (px, py) = if curvature.abs() * s < 1e-9 {
                    (x + s * cos_h, y + s * sin_h)
                } else {
                    let (sin_a, cos_a) = crate::trig::sin_cos(angle);
                    (
                        x + (sin_a - sin_h) / curvature,
                        y - (cos_a - cos_h) / curvature,
                    )
                };
                (px, py, angle, curvature)
            }
        }
    }

    fn end(&self) -> (f64, f64, f64) {
        let (x, y, h, _) = self.at(self.length());
        (x, y, h)
    }
}

/// A path made of segments, optionally repeated (closed paths), with cumulative arc lengths.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    segments: Vec<Segment>,
    starts: Vec<f64>,
    total: f64,
    closed: bool,
    /// Heading change over one lap, rad (added per lap of a closed path).
    lap_turn: f64,
}

impl Path {
    fn new(segments: Vec<Segment>, closed: bool) -> Self {
        let mut starts = Vec::with_capacity(segments.len());
        let mut total = 0.0;
        for s in &segments {
            starts.push(total);
            total += s.length();
        }
        let lap_turn = segments
            .iter()
            .map(|s| match *s {
                Segment::Arc {
                    curvature, length, ..
                } => curvature * length,
                Segment::Line { .. } => 0.0,
            })
            .sum();
        Path {
            segments,
            starts,
            total,
            closed,
            lap_turn,
        }
    }

    /// Total length of one lap (or of the open path), m.
    pub fn length(&self) -> f64 {
        self.total
    }

    /// Pose and curvature at arc length s (wrapping for closed paths, extending the last heading
    /// straight past the end of an open path). Headings are continuous across laps.
    pub fn at(&self, s: f64) -> (f64, f64, f64, f64) {
        let (mut s_local, mut laps) = (s, 0.0);
        if self.closed && self.total.is_finite() && self.total > 0.0 {
            laps = (s_local / self.total).floor();
            s_local -= laps * self.total;
        }
        if s_local < 0.0 {
            // Before the start of an open path: straight back along the first heading.
            let (x, y, h, _) = self.segments[0].at(0.0);
            return (x + s_local * h.cos(), y + s_local * h.sin(), h, 0.0);
        }
        if s_local >= self.total {
            let last = self.segments[self.segments.len() - 1];
            let (x, y, h) = last.end();
            let extra = s_local - self.total;
            return (x + extra * h.cos(), y + extra * h.sin(), h, 0.0);
        }
        let index = match self
            .starts
            .binary_search_by(|start| start.total_cmp(&s_local))
        {
            Ok(i) => i,
            Err(i) => i.saturating_sub(1),
        };
        let (x, y, h, k) = self.segments[index].at(s_local - self.starts[index]);
        (x, y, h + laps * self.lap_turn, k)
    }
}

/// Speed along the path over time: constant `speed`, reached from rest with `accel` (if > 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedProfile {
    /// Cruise speed, m/s (> 0).
    pub speed: f64,
    /// Acceleration from rest, m/s² (0: start at cruise speed).
    pub accel: f64,
    /// Deceleration to rest at the end of an open path, m/s² (0: none; the path's last heading
    /// is driven on at cruise speed).
    pub decel: f64,
}

impl SpeedProfile {
    /// Distance travelled and speed at time t along a path of `length` m: from rest at `accel`
    /// (or at speed), at cruise speed, then at `decel` to rest at s = `length` (where it stays),
    /// if `decel` > 0 and the path is open. The path must be long enough to reach cruise speed
    /// and stop ([`SpeedProfile::distance_to_cruise_and_stop`]).
    fn at(&self, t: f64, length: f64) -> (f64, f64) {
        if self.decel <= 0.0 || !length.is_finite() || t < 0.0 {
            return self.unbounded(t);
        }
        let v = self.speed;
        let braking = length - v * v / (2.0 * self.decel);
        let ramp = if self.accel > 0.0 {
            v * v / (2.0 * self.accel)
        } else {
            0.0
        };
        let t_brake = if self.accel > 0.0 {
            v / self.accel
        } else {
            0.0
        } + (braking - ramp) / v;
        if t < t_brake {
            return self.unbounded(t);
        }
        let tau = t - t_brake;
        if tau >= v / self.decel {
            return (length, 0.0);
        }
        (
            braking + v * tau - 0.5 * self.decel * tau * tau,
            v - self.decel * tau,
        )
    }

    /// The distance the profile needs to reach cruise speed and to stop from it, m.
    pub fn distance_to_cruise_and_stop(&self) -> f64 {
        let v2 = self.speed * self.speed;
        let ramp = if self.accel > 0.0 {
            v2 / (2.0 * self.accel)
        } else {
            0.0
        };
        ramp + if self.decel > 0.0 {
            v2 / (2.0 * self.decel)
        } else {
            0.0
        }
    }

    /// Distance and speed at time t without the stop at the end (before t = 0: at cruise speed,
    /// for path-error look-ups behind the start).
    fn unbounded(&self, t: f64) -> (f64, f64) {
        if t < 0.0 {
            return (self.speed * t, self.speed);
        }
        if self.accel > 0.0 {
            let ramp = self.speed / self.accel;
            if t < ramp {
                return (0.5 * self.accel * t * t, self.accel * t);
            }
            return (
                0.5 * self.accel * ramp * ramp + self.speed * (t - ramp),
                self.speed,
            );
        }
        (self.speed * t, self.speed)
    }
}

/// A reference trajectory.
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    /// A path traversed forward (or backward: the vehicle faces against the direction of travel).
    Path {
        /// The geometry.
        path: Path,
        /// Speed over time.
        profile: SpeedProfile,
        /// Forward, or reversing (heading is the path tangent + π and the speed negative).
        travel: Travel,
    },
    /// Time-stamped samples, linearly interpolated (held constant past the last one).
    Samples {
        /// Sample times, s, strictly increasing.
        times: Vec<f64>,
        /// The samples.
        samples: Vec<ReferenceSample>,
    },
}

impl Reference {
    /// A circle of `radius` starting at (x0, y0) with heading `heading`, turning `direction`.
    pub fn circle(
        x0: f64,
        y0: f64,
        heading: f64,
        radius: f64,
        direction: Direction,
        profile: SpeedProfile,
    ) -> Self {
        let curvature = match direction {
            Direction::Left => 1.0 / radius,
            Direction::Right => -1.0 / radius,
        };
        let arc = Segment::Arc {
            x: x0,
            y: y0,
            heading,
            curvature,
            length: 2.0 * PI * radius,
        };
        Reference::Path {
            path: Path::new(vec![arc], true),
            profile,
            travel: Travel::Forward,
        }
    }

    /// A figure eight of two tangent circles of `radius`: first the left lobe, then the right.
    pub fn figure_eight(
        x0: f64,
        y0: f64,
        heading: f64,
        radius: f64,
        profile: SpeedProfile,
    ) -> Self {
        let lap = 2.0 * PI * radius;
        let left = Segment::Arc {
            x: x0,
            y: y0,
            heading,
            curvature: 1.0 / radius,
            length: lap,
        };
        let right = Segment::Arc {
            x: x0,
            y: y0,
            heading,
            curvature: -1.0 / radius,
            length: lap,
        };
        Reference::Path {
            path: Path::new(vec![left, right], true),
            profile,
            travel: Travel::Forward,
        }
    }

    /// A straight line from (x0, y0) along `heading`, driven forward or backward.
    pub fn line(x0: f64, y0: f64, heading: f64, profile: SpeedProfile, travel: Travel) -> Self {
        let direction = match travel {
            Travel::Forward => heading,
            Travel::Reverse => heading + PI,
        };
        let line = Segment::Line {
            x: x0,
            y: y0,
            heading: direction,
            length: f64::INFINITY,
        };
        Reference::Path {
            path: Path::new(vec![line], false),
            profile,
            travel,
        }
    }

    /// A lane change: `lead` m straight, an S-curve of two arcs moving `offset` m sideways (left
    /// if positive) over `length` m, then straight.
    pub fn lane_change(
        x0: f64,
        y0: f64,
        heading: f64,
        lead: f64,
        length: f64,
        offset: f64,
        profile: SpeedProfile,
    ) -> Result<Self> {
        if !(length > 0.0 && offset.abs() < length && lead >= 0.0) {
            return Err(Error::invalid(
                "reference.offset",
                offset,
                "a lane change needs |offset| < length and lead ≥ 0",
            ));
        }
        let half_angle = 2.0 * (offset.abs() / length).atan(); // tan(φ/2) = offset / length
        let radius = length / (2.0 * half_angle.sin());
        let sign = offset.signum();
        let mut segments = vec![];
        let mut start = (x0, y0, heading);
        if lead > 0.0 {
            segments.push(Segment::Line {
                x: x0,
                y: y0,
                heading,
                length: lead,
            });
            start = segments[0].end();
        }
        let first = Segment::Arc {
            x: start.0,
            y: start.1,
            heading: start.2,
            curvature: sign / radius,
            length: radius * half_angle,
        };
        let mid = first.end();
        let second = Segment::Arc {
            x: mid.0,
            y: mid.1,
            heading: mid.2,
            curvature: -sign / radius,
            length: radius * half_angle,
        };
        let end = second.end();
        segments.push(first);
        segments.push(second);
        segments.push(Segment::Line {
            x: end.0,
            y: end.1,
            heading: end.2,
            length: f64::INFINITY,
        });
        Ok(Reference::Path {
            path: Path::new(segments, false),
            profile,
            travel: Travel::Forward,
        })
    }

    /// A polyline through `points` with every corner rounded by an arc of `corner_radius` (reduced
    /// where two corners are too close for it); `closed` joins the last point to the first.
    pub fn waypoints(
        points: &[[f64; 2]],
        corner_radius: f64,
        closed: bool,
        profile: SpeedProfile,
    ) -> Result<Self> {
        let mut pts: Vec<[f64; 2]> = points.to_vec();
        pts.dedup();
        if pts.len() < 2 {
            return Err(Error::invalid(
                "reference.points",
                format!("{} distinct points", pts.len()),
                "at least two distinct points are needed",
            ));
        }
        if closed {
            let first = pts[0];
            pts.push(first);
        }
        let n = pts.len();
        let direction = |a: [f64; 2], b: [f64; 2]| (b[1] - a[1]).atan2(b[0] - a[0]);
        let distance = |a: [f64; 2], b: [f64; 2]| (b[0] - a[0]).hypot(b[1] - a[1]);
        // Corner i (at pts[i], 0 < i < n-1, plus the closing corner) and its tangent length.
        let mut corner_turn = vec![0.0; n];
        let mut tangent = vec![0.0; n];
        let corners: Vec<usize> = (1..n - 1).collect();
        for &i in &corners {
            let turn = wrap(direction(pts[i], pts[i + 1]) - direction(pts[i - 1], pts[i]));
            corner_turn[i] = turn;
            tangent[i] = corner_radius * (turn.abs() / 2.0).tan();
        }
        // Shrink tangents that do not fit on their legs (each leg is shared by two corners).
        for i in 1..n - 1 {
            for (leg_start, leg_end) in [(i - 1, i), (i, i + 1)] {
                let leg = distance(pts[leg_start], pts[leg_end]);
                let used = tangent[leg_start] + tangent[leg_end];
                if used > leg {
                    let scale = leg / used;
                    tangent[leg_start] *= scale;
                    tangent[leg_end] *= scale;
                }
            }
        }
        let mut segments = Vec::new();
        let mut cursor = pts[0];
        for i in 0..n - 1 {
            let heading = direction(pts[i], pts[i + 1]);
            let leg_end_trim = if i + 1 < n - 1 { tangent[i + 1] } else { 0.0 };
            let end = [
                pts[i + 1][0] - leg_end_trim * heading.cos(),
                pts[i + 1][1] - leg_end_trim * heading.sin(),
            ];
            let length = distance(cursor, end);
            if length > 1e-12 {
                segments.push(Segment::Line {
                    x: cursor[0],
                    y: cursor[1],
                    heading,
                    length,
                });
            }
            cursor = end;
            if i + 1 < n - 1 && corner_turn[i + 1] != 0.0 {
                let turn = corner_turn[i + 1];
                let radius = tangent[i + 1] / (turn.abs() / 2.0).tan();
                let arc = Segment::Arc {
                    x: cursor[0],
                    y: cursor[1],
                    heading,
                    curvature: turn.signum() / radius,
                    length: radius * turn.abs(),
                };
                let (x, y, _) = arc.end();
                segments.push(arc);
                cursor = [x, y];
            }
        }
        Ok(Reference::Path {
            path: Path::new(segments, closed),
            profile,
            travel: Travel::Forward,
        })
    }

    /// Samples from rows (t, x, y, θ?, v?, ω?) with t strictly increasing; a missing heading is
    /// the direction of travel, a missing speed |Δp|/Δt, a missing yaw rate Δθ/Δt.
    /// `reverse` (`reference.reverse = true`): the vehicle backs along the rows (trailer first); a
    /// missing θ is then the direction of travel + π and a missing v minus the path speed, while
    /// given θ and v are taken as they are (the vehicle's heading, its signed forward speed).
    pub fn from_rows(rows: &[ReferenceRow], travel: Travel) -> Result<Self> {
        if rows.len() < 2 {
            return Err(Error::invalid(
                "reference.file",
                format!("{} rows", rows.len()),
                "at least two samples are needed",
            ));
        }
        for (i, pair) in rows.windows(2).enumerate() {
            if pair[1].t.partial_cmp(&pair[0].t) != Some(std::cmp::Ordering::Greater) {
                return Err(Error::invalid(
                    "reference.file",
                    format!("t = {} after t = {} (row {})", pair[1].t, pair[0].t, i + 2),
                    "times must increase strictly",
                ));
            }
        }
        let n = rows.len();
        let neighbours = |i: usize| if i + 1 < n { (i, i + 1) } else { (i - 1, i) };
        let mut thetas = Vec::with_capacity(n);
        let mut previous = 0.0;
        for i in 0..n {
            let theta = match rows[i].theta {
                Some(theta) => theta,
                None => {
                    let (a, b) = neighbours(i);
                    let direction = (rows[b].y - rows[a].y).atan2(rows[b].x - rows[a].x);
                    match travel {
                        Travel::Forward => direction,
                        Travel::Reverse => direction + PI,
                    }
                }
            };
            // Keep headings continuous.
            let theta = if i == 0 {
                theta
            } else {
                previous + wrap(theta - previous)
            };
            previous = theta;
            thetas.push(theta);
        }
        let mut samples = Vec::with_capacity(n);
        for i in 0..n {
            let (a, b) = neighbours(i);
            let dt = rows[b].t - rows[a].t;
            let speed = rows[i].v.unwrap_or_else(|| {
                let path_speed = (rows[b].x - rows[a].x).hypot(rows[b].y - rows[a].y) / dt;
                match travel {
                    Travel::Forward => path_speed,
                    Travel::Reverse => -path_speed,
                }
            });
            let yaw_rate = rows[i].omega.unwrap_or((thetas[b] - thetas[a]) / dt);
            samples.push(ReferenceSample {
                x: rows[i].x,
                y: rows[i].y,
                theta: thetas[i],
                speed,
                yaw_rate,
            });
        }
        Ok(Reference::Samples {
            times: rows.iter().map(|r| r.t).collect(),
            samples,
        })
    }

    /// This path driven `travel`: the path is where the tracked point goes; reversing, the
    /// vehicle faces against the direction of travel (heading + π, speed negative). Samples
    /// are left as they are (see [`Reference::from_rows`]).
    pub fn driven(self, travel: Travel) -> Self {
        match self {
            Reference::Path { path, profile, .. } => Reference::Path {
                path,
                profile,
                travel,
            },
            samples => samples,
        }
    }

    /// Whether the vehicle is driven backwards along it: a reversed path, or samples whose first
    /// non-zero speed is negative.
    pub fn reverses(&self) -> bool {
        match self {
            Reference::Path { travel, .. } => *travel == Travel::Reverse,
            Reference::Samples { samples, .. } => samples
                .iter()
                .find(|s| s.speed != 0.0)
                .is_some_and(|s| s.speed < 0.0),
        }
    }

    /// The reference at time t.
    pub fn sample(&self, t: f64) -> ReferenceSample {
        match self {
            Reference::Path {
                path,
                profile,
                travel,
            } => {
                let (s, v) = profile.at(t, path.length());
                let (x, y, heading, curvature) = path.at(s);
                if *travel == Travel::Reverse {
                    ReferenceSample {
                        x,
                        y,
                        theta: heading - PI,
                        speed: -v,
                        yaw_rate: v * curvature,
                    }
                } else {
                    ReferenceSample {
                        x,
                        y,
                        theta: heading,
                        speed: v,
                        yaw_rate: v * curvature,
                    }
                }
            }
            Reference::Samples { times, samples } => interpolate(times, samples, t),
        }
    }
}

/// One row of a reference CSV: t, x, y and optionally θ, v, ω.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceRow {
    /// Time, s.
    pub t: f64,
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Heading, rad.
    pub theta: Option<f64>,
    /// Forward speed, m/s.
    pub v: Option<f64>,
    /// Yaw rate, rad/s.
    pub omega: Option<f64>,
}

fn interpolate(times: &[f64], samples: &[ReferenceSample], t: f64) -> ReferenceSample {
    if t <= times[0] {
        return samples[0];
    }
    let last = times.len() - 1;
    if t >= times[last] {
        return ReferenceSample {
            speed: 0.0,
            yaw_rate: 0.0,
            ..samples[last]
        };
    }
    let i = match times.binary_search_by(|x| x.total_cmp(&t)) {
        Ok(i) => return samples[i],
        Err(i) => i - 1,
    };
    let w = (t - times[i]) / (times[i + 1] - times[i]);
    let (a, b) = (&samples[i], &samples[i + 1]);
    let mix = |p: f64, q: f64| p + w * (q - p);
    ReferenceSample {
        x: mix(a.x, b.x),
        y: mix(a.y, b.y),
        theta: mix(a.theta, b.theta),
        speed: mix(a.speed, b.speed),
        yaw_rate: mix(a.yaw_rate, b.yaw_rate),
    }
}

/// Wraps an angle to (−π, π].
#[inline]
pub fn wrap(angle: f64) -> f64 {
    // fmod is exact and returns its argument below one period (−0.0 included), so the test
    // only spares the call (a software fmod: 1.6 % of an MPPI cycle), never changes a bit.
    let mut a = if angle.abs() < 2.0 * PI {
        angle
    } else {
        angle % (2.0 * PI)
    };
    if a > PI {
        a -= 2.0 * PI;
    } else if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `wrap` as it was before its fast path: fmod on every angle.
    fn wrap_by_fmod(angle: f64) -> f64 {
        let mut a = angle % (2.0 * PI);
        if a > PI {
            a -= 2.0 * PI;
        } else if a <= -PI {
            a += 2.0 * PI;
        }
        a
    }

    #[test]
    fn wrap_spares_fmod_below_a_period_without_changing_a_bit() {
        let period = 2.0 * PI;
        let mut angles = vec![
            0.0,
            -0.0,
            PI,
            -PI,
            period,
            -period,
            1e300,
            -1e300,
            f64::MIN_POSITIVE,
        ];
        // Each side of ±π and ±2π by a few ulps, and a dense sweep over ±5 periods.
        for edge in [PI, -PI, period, -period] {
            let mut below = edge;
            let mut above = edge;
            for _ in 0..4 {
                below = below.next_down();
                above = above.next_up();
                angles.extend([below, above]);
            }
        }
        angles.extend((-100_000..=100_000).map(|k| k as f64 * 5.0 * period / 100_000.0 + 1e-7));
        for angle in angles {
            let (fast, slow) = (wrap(angle), wrap_by_fmod(angle));
            assert_eq!(
                fast.to_bits(),
                slow.to_bits(),
                "wrap({angle:e}): {fast:e} vs {slow:e}"
            );
            assert!(fast > -PI && fast <= PI, "wrap({angle:e}) = {fast:e}");
        }
        assert!(wrap(f64::NAN).is_nan() && wrap(f64::INFINITY).is_nan());
    }
}
