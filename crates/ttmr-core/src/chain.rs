//! Velocity propagation along the robot–trailer chain, shared by the kinematics and the dynamics.
//!
//! For every body frame and every point of interest this computes, at one state, the Jacobian
//! J = ∂v/∂u of its velocity with respect to the generalized speeds u = [v_q, ω_q, (ω_n…)], the
//! velocity v = J u and the velocity-product acceleration a⁰ = J̇ u (the acceleration the point
//! would have with u̇ = 0). Kane's equations (docs/model.md, "Reduced dynamics") need exactly
//! these: M̄ = Σ m JᵀJ + I jᵀj and n̄v = Σ m Jᵀa⁰ + I jᵀα⁰. Each sin/cos is evaluated once.

use nalgebra::{RowSVector, SMatrix, SVector, Vector2};

use crate::state::{StateLayout, THETA_Q, X_N, Y_N};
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

/// Propagates positions, velocities, Jacobians and bias accelerations from the robot down the
/// chain, for generalized speeds `speeds` (eq 4 generalized to chains and free trailers).
pub(crate) fn chain_motion<const U: usize, const N: usize>(
    vehicle: &Vehicle,
    layout: &StateLayout,
    state: &SVector<f64, N>,
    speeds: &SVector<f64, U>,
) -> ChainMotion<U> {
    let (v_q, omega_q) = (speeds[0], speeds[1]);
    let (s_q, c_q) = state[THETA_Q].sin_cos();
    let heading_q = Vector2::new(c_q, s_q);
    let normal_q = Vector2::new(-s_q, c_q);

    let mut trailers = [FrameMotion::zero(); MAX_TRAILERS];
    // Headings first, so the robot position can be rebuilt from x_n (q = n + r_pn e_n + r_qp e_q).
    for (i, frame) in trailers.iter_mut().enumerate().take(layout.trailers) {
        let (s, c) = state[layout.theta_trailer(i)].sin_cos();
        frame.heading = Vector2::new(c, s);
        frame.normal = Vector2::new(-s, c);
    }
    let n_first = Vector2::new(state[X_N], state[Y_N]);
    let first = &vehicle.trailers[0];
    let q_position = n_first
        + trailers[0].heading * first.hitch_to_axle
        + heading_q * vehicle.robot.hitch_offset;

    let mut robot_jacobian = SMatrix::<f64, 2, U>::zeros();
    robot_jacobian.set_column(0, &heading_q);
    let robot = FrameMotion {
        origin: PointMotion {
            jacobian: robot_jacobian,
            velocity: heading_q * v_q,
            bias_acceleration: normal_q * (v_q * omega_q),
        },
        position: q_position,
        heading: heading_q,
        normal: normal_q,
        yaw_rate: omega_q,
        yaw_jacobian: unit_row(1),
        yaw_bias_acceleration: 0.0,
    };

    let mut previous = robot;
    let mut hitch_back = vehicle.robot.hitch_offset;
    for i in 0..layout.trailers {
        let trailer = &vehicle.trailers[i];
        let hitch = previous.point(-hitch_back, 0.0);
        let hitch_position = previous.position - previous.heading * hitch_back;
        let frame = &mut trailers[i];
        let (e, e_perp) = (frame.heading, frame.normal);
        let r_pn = trailer.hitch_to_axle;
        match layout.free_yaw_column(i) {
            None => {
                // No lateral slip at n: θ̇_n = (v_p · e⊥)/r_pn (eq 4, row 3).
                frame.yaw_rate = hitch.velocity.dot(&e_perp) / r_pn;
                frame.yaw_jacobian = e_perp.transpose() * hitch.jacobian / r_pn;
                frame.yaw_bias_acceleration = (hitch.bias_acceleration.dot(&e_perp)
                    - frame.yaw_rate * hitch.velocity.dot(&e))
                    / r_pn;
            }
            Some(column) => {
                frame.yaw_rate = speeds[column];
                frame.yaw_jacobian = unit_row(column);
                frame.yaw_bias_acceleration = 0.0;
            }
        }
        let omega = frame.yaw_rate;
        frame.origin = PointMotion {
            jacobian: hitch.jacobian - e_perp * frame.yaw_jacobian * r_pn,
            velocity: hitch.velocity - e_perp * (omega * r_pn),
            bias_acceleration: hitch.bias_acceleration
                - e_perp * (frame.yaw_bias_acceleration * r_pn)
                + e * (omega * omega * r_pn),
        };
        frame.position = hitch_position - e * r_pn;
        previous = *frame;
        if let Some(next) = vehicle.trailers.get(i + 1) {
            hitch_back = next.hitch_offset;
        }
    }
    ChainMotion { robot, trailers }
}
