//! Velocity propagation along the robot–trailer chain, shared by the kinematics and the dynamics.
//!
//! For every body frame and every point of interest this computes, at one state, the Jacobian
//! J = ∂v/∂u of its velocity with respect to the generalized speeds u = [v_q, ω_q, (ω_n…)], the
//! velocity v = J u and the velocity-product acceleration a⁰ = J̇ u (the acceleration the point
//! would have with u̇ = 0). Kane's equations (docs/model.md, "Reduced dynamics") need exactly
//! these: M̄ = Σ m JᵀJ + I jᵀj and n̄v = Σ m Jᵀa⁰ + I jᵀα⁰. Each sin/cos is evaluated once.

use nalgebra::{RowSVector, SMatrix, SVector, Vector2};

use crate::state::{StateLayout, THETA_Q, X_N, Y_N};
use crate::trig::sin_cos;
use crate::vehicle::{Vehicle, MAX_TRAILERS};

/// Kinematics of one point: Jacobian, velocity and velocity-product acceleration (world frame).
#[derive(Debug, Clone, Copy)]
pub(crate) struct PointMotion<const U: usize> {
    /// J = ∂v/∂u (2 × U).
    pub jacobian: SMatrix<f64, 2, U>,
    /// v = J u, m/s.
    pub velocity: Vector2<f64>,
    /// a⁰ = J̇ u, m/s².
    pub bias_acceleration: Vector2<f64>,
}

/// Kinematics of one rigid body frame (robot or trailer).
#[derive(Debug, Clone, Copy)]
pub(crate) struct FrameMotion<const U: usize> {
    /// Motion of the frame origin (q for the robot, n for a trailer).
    pub origin: PointMotion<U>,
    /// World position of the origin, m.
    pub position: Vector2<f64>,
    /// Unit heading e = (cos θ, sin θ).
    pub heading: Vector2<f64>,
    /// Unit normal e⊥ = (−sin θ, cos θ).
    pub normal: Vector2<f64>,
    /// Yaw rate θ̇, rad/s.
    pub yaw_rate: f64,
    /// j = ∂θ̇/∂u (1 × U).
    pub yaw_jacobian: RowSVector<f64, U>,
    /// α⁰ = j̇ u, rad/s².
    pub yaw_bias_acceleration: f64,
}

impl<const U: usize> FrameMotion<U> {
    fn zero() -> Self {
        FrameMotion {
            origin: PointMotion {
                jacobian: SMatrix::zeros(),
                velocity: Vector2::zeros(),
                bias_acceleration: Vector2::zeros(),
            },
            position: Vector2::zeros(),
            heading: Vector2::x(),
            normal: Vector2::y(),
            yaw_rate: 0.0,
            yaw_jacobian: RowSVector::zeros(),
            yaw_bias_acceleration: 0.0,
        }
    }

    /// World offset of the body-frame point (x forward, y left).
    pub fn offset(&self, x: f64, y: f64) -> Vector2<f64> {
        self.heading * x + self.normal * y
    }

    /// Motion of the body-fixed point at (x forward, y left) of the origin.
    pub fn point(&self, x: f64, y: f64) -> PointMotion<U> {
        let r = self.offset(x, y);
        let r_perp = Vector2::new(-r.y, r.x); // z × r
        PointMotion {
            jacobian: self.origin.jacobian + r_perp * self.yaw_jacobian,
            velocity: self.origin.velocity + r_perp * self.yaw_rate,
            bias_acceleration: self.origin.bias_acceleration + r_perp * self.yaw_bias_acceleration
                - r * (self.yaw_rate * self.yaw_rate),
        }
    }
}

/// Motion of every frame of the chain at one state.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ChainMotion<const U: usize> {
    /// The robot, origin q.
    pub robot: FrameMotion<U>,
    /// The trailers, origin n; the first `count` entries are valid.
    pub trailers: [FrameMotion<U>; MAX_TRAILERS],
}

/// Unit vector e_U,i as a row.
fn unit_row<const U: usize>(i: usize) -> RowSVector<f64, U> {
    let mut row = RowSVector::zeros();
    row[i] = 1.0;
    row
}

/// The robot frame (origin q) at heading θ_q for speeds u: q̇ = v_q e_q, θ̇_q = ω_q.
#[inline(always)]
fn robot_frame<const U: usize>(
    q_position: Vector2<f64>,
    heading_sin_cos: (f64, f64),
    speeds: &SVector<f64, U>,
) -> FrameMotion<U> {
    let (v_q, omega_q) = (speeds[0], speeds[1]);
    let (s_q, c_q) = heading_sin_cos;
    let heading = Vector2::new(c_q, s_q);
    let normal = Vector2::new(-s_q, c_q);
    let mut jacobian = SMatrix::<f64, 2, U>::zeros();
    jacobian.set_column(0, &heading);
    FrameMotion {
        origin: PointMotion {
            jacobian,
            velocity: heading * v_q,
            bias_acceleration: normal * (v_q * omega_q),
        },
        position: q_position,
        heading,
        normal,
        yaw_rate: omega_q,
        yaw_jacobian: unit_row(1),
        yaw_bias_acceleration: 0.0,
    }
}

/// The frame of a trailer (origin n) hanging `hitch_back` behind the origin of `previous`, with
/// hitch-to-axle distance r_pn, heading θ_n, and yaw rate either from no lateral slip at n
/// (eq 4: θ̇_n = (v_p · e⊥)/r_pn) or the generalized speed `free_column`.
#[inline(always)]
fn trailer_frame<const U: usize>(
    previous: &FrameMotion<U>,
    hitch_back: f64,
    hitch_to_axle: f64,
    heading_sin_cos: (f64, f64),
    free_column: Option<usize>,
    speeds: &SVector<f64, U>,
) -> FrameMotion<U> {
    let hitch = previous.point(-hitch_back, 0.0);
    let hitch_position = previous.position - previous.heading * hitch_back;
    let (s, c) = heading_sin_cos;
    let e = Vector2::new(c, s);
    let e_perp = Vector2::new(-s, c);
    let r_pn = hitch_to_axle;
    let (yaw_rate, yaw_jacobian, yaw_bias_acceleration) = match free_column {
        None => {
            let rate = hitch.velocity.dot(&e_perp) / r_pn;
            (
                rate,
                e_perp.transpose() * hitch.jacobian / r_pn,
                (hitch.bias_acceleration.dot(&e_perp) - rate * hitch.velocity.dot(&e)) / r_pn,
            )
        }
        Some(column) => (speeds[column], unit_row(column), 0.0),
    };
    FrameMotion {
        origin: PointMotion {
            jacobian: hitch.jacobian - e_perp * yaw_jacobian * r_pn,
            velocity: hitch.velocity - e_perp * (yaw_rate * r_pn),
            bias_acceleration: hitch.bias_acceleration - e_perp * (yaw_bias_acceleration * r_pn)
                + e * (yaw_rate * yaw_rate * r_pn),
        },
        position: hitch_position - e * r_pn,
        heading: e,
        normal: e_perp,
        yaw_rate,
        yaw_jacobian,
        yaw_bias_acceleration,
    }
}

/// World position of q rebuilt from x_n of the first trailer: q = n + r_pn e_n + r_qp e_q.
#[inline(always)]
fn robot_position<const N: usize>(
    vehicle: &Vehicle,
    state: &SVector<f64, N>,
    first_heading: (f64, f64),
    robot_heading: (f64, f64),
) -> Vector2<f64> {
    let r_pn = vehicle.trailers[0].hitch_to_axle;
    let r_qp = vehicle.robot.hitch_offset;
    Vector2::new(
        state[X_N] + r_pn * first_heading.1 + r_qp * robot_heading.1,
        state[Y_N] + r_pn * first_heading.0 + r_qp * robot_heading.0,
    )
}

/// Propagates positions, velocities, Jacobians and bias accelerations from the robot down the
/// chain, for generalized speeds `speeds` (eq 4 generalized to chains and free trailers).
pub(crate) fn chain_motion<const U: usize, const N: usize>(
    vehicle: &Vehicle,
    layout: &StateLayout,
    state: &SVector<f64, N>,
    speeds: &SVector<f64, U>,
) -> ChainMotion<U> {
    let robot_heading = sin_cos(state[THETA_Q]);
    let first_heading = sin_cos(state[layout.theta_trailer(0)]);
    let q = robot_position(vehicle, state, first_heading, robot_heading);
    let robot = robot_frame(q, robot_heading, speeds);
    let mut trailers = [FrameMotion::zero(); MAX_TRAILERS];
    let mut previous = robot;
    let mut hitch_back = vehicle.robot.hitch_offset;
    for (i, trailer) in vehicle.trailers.iter().enumerate().take(layout.trailers) {
        let heading = if i == 0 {
            first_heading
        } else {
            sin_cos(state[layout.theta_trailer(i)])
        };
        let frame = trailer_frame(
            &previous,
            hitch_back,
            trailer.hitch_to_axle,
            heading,
            layout.free_yaw_column(i),
            speeds,
        );
        trailers[i] = frame;
        previous = frame;
        if let Some(next) = vehicle.trailers.get(i + 1) {
            hitch_back = next.hitch_offset;
        }
    }
    ChainMotion { robot, trailers }
}
