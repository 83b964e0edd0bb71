//! Footprints: the robot and trailer outlines as rectangles, their corners at any pose.
//!
//! The robot outline (`robot.length` × `robot.width`) is centred on the body's centre of mass,
//! r_qcm ahead of q; a trailer's (`trailer.body_length` × `trailer.body_width`) on
//! [`Trailer::outline_center`] ahead of n. Corners are counter-clockwise from front-left.

use nalgebra::Vector2;

use crate::vehicle::{Robot, Trailer};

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
