//! Velocity propagation along the robot–trailer chain, shared by the kinematics and the dynamics.
//!
//! For every body frame and every point of interest this computes, at one state, the Jacobian
//! J = ∂v/∂u of its velocity with respect to the generalized speeds u = [v_q, ω_q, (ω_n…)], the
//! velocity v = J u and the velocity-product acceleration a⁰ = J̇ u (the acceleration the point
//! would have with u̇ = 0). Kane's equations (docs/model.md, "Reduced dynamics") need exactly
//! these: M̄ = Σ m JᵀJ + I jᵀj and n̄v = Σ m Jᵀa⁰ + I jᵀα⁰. Each sin/cos is evaluated once.

use nalgebra::{RowSVector, SMatrix, SVector, Vector2};

use crate::scalar::Real;
use crate::state::{StateLayout, THETA_Q, X_N, Y_N};
use crate::vehicle::{Vehicle, MAX_TRAILERS};

/// Kinematics of one point: Jacobian, velocity and velocity-product acceleration (world frame).
#[derive(Debug, Clone, Copy)]
pub(crate) struct PointMotion<const U: usize, S: Real = f64> {
    /// J = ∂v/∂u (2 × U).
    pub jacobian: SMatrix<S, 2, U>,
    /// v = J u, m/s.
    pub velocity: Vector2<S>,
    /// a⁰ = J̇ u, m/s².
    pub bias_acceleration: Vector2<S>,
}

/// Kinematics of one rigid body frame (robot or trailer).
#[derive(Debug, Clone, Copy)]
pub(crate) struct FrameMotion<const U: usize, S: Real = f64> {
    /// Motion of the frame origin (q for the robot, n for a trailer).
    pub origin: PointMotion<U, S>,
    /// World position of the origin, m.
    pub position: Vector2<S>,
    /// Unit heading e = (cos θ, sin θ).
    pub heading: Vector2<S>,
    /// Unit normal e⊥ = (−sin θ, cos θ).
    pub normal: Vector2<S>,
    /// Yaw rate θ̇, rad/s.
    pub yaw_rate: S,
    /// j = ∂θ̇/∂u (1 × U).
    pub yaw_jacobian: RowSVector<S, U>,
    /// α⁰ = j̇ u, rad/s².
    pub yaw_bias_acceleration: S,
}

impl<const U: usize, S: Real> FrameMotion<U, S> {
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
            yaw_rate: S::zero(),
            yaw_jacobian: RowSVector::zeros(),
            yaw_bias_acceleration: S::zero(),
        }
    }

    /// World offset of the body-frame point (x forward, y left).
    pub fn offset(&self, x: S, y: S) -> Vector2<S> {
        self.heading * x + self.normal * y
    }

    /// Motion of the body-fixed point at (x forward, y left) of the origin.
    pub fn point(&self, x: S, y: S) -> PointMotion<U, S> {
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
pub(crate) struct ChainMotion<const U: usize, S: Real = f64> {
    /// The robot, origin q.
    pub robot: FrameMotion<U, S>,
    /// The trailers, origin n; the first `count` entries are valid.
    pub trailers: [FrameMotion<U, S>; MAX_TRAILERS],
}

/// The chain's lengths: the robot's r_qp and, per trailer, its hitch offset behind the previous
/// trailer's n and its r_pn (Sec. II), in the scalar of the model.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ChainGeometry<P> {
    /// r_qp: q back to the first hitch, m.
    pub robot_hitch_offset: P,
    /// Trailer i's hitch behind trailer i − 1's n (i ≥ 1), m.
    pub hitch_offsets: [P; MAX_TRAILERS],
    /// Trailer i's r_pn, m.
    pub hitch_to_axle: [P; MAX_TRAILERS],
}

impl ChainGeometry<f64> {
    /// The lengths of `vehicle`.
    pub fn of(vehicle: &Vehicle) -> Self {
        let mut geometry = ChainGeometry {
            robot_hitch_offset: vehicle.robot.hitch_offset,
            hitch_offsets: [0.0; MAX_TRAILERS],
            hitch_to_axle: [0.0; MAX_TRAILERS],
        };
        for (i, trailer) in vehicle.trailers.iter().enumerate().take(MAX_TRAILERS) {
            geometry.hitch_offsets[i] = trailer.hitch_offset;
            geometry.hitch_to_axle[i] = trailer.hitch_to_axle;
        }
        geometry
    }
}

/// Unit vector e_U,i as a row.
fn unit_row<const U: usize, S: Real>(i: usize) -> RowSVector<S, U> {
    let mut row = RowSVector::zeros();
    row[i] = S::one();
    row
}

/// The robot frame (origin q) at heading θ_q for speeds u: q̇ = v_q e_q, θ̇_q = ω_q.
#[inline(always)]
fn robot_frame<const U: usize, S: Real>(
    q_position: Vector2<S>,
    heading_sin_cos: (S, S),
    speeds: &SVector<S, U>,
) -> FrameMotion<U, S> {
    let (v_q, omega_q) = (speeds[0], speeds[1]);
    let (s_q, c_q) = heading_sin_cos;
    let heading = Vector2::new(c_q, s_q);
    let normal = Vector2::new(-s_q, c_q);
    let mut jacobian = SMatrix::<S, 2, U>::zeros();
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
        yaw_bias_acceleration: S::zero(),
    }
}

/// The frame of a trailer (origin n) hanging `hitch_back` behind the origin of `previous`, with
/// hitch-to-axle distance r_pn, heading θ_n, and yaw rate either from no lateral slip at n
/// (eq 4: θ̇_n = (v_p · e⊥)/r_pn) or the generalized speed `free_column`.
#[inline(always)]
fn trailer_frame<const U: usize, S: Real>(
    previous: &FrameMotion<U, S>,
    hitch_back: S,
    hitch_to_axle: S,
    heading_sin_cos: (S, S),
    free_column: Option<usize>,
    speeds: &SVector<S, U>,
) -> FrameMotion<U, S> {
    let hitch = previous.point(-hitch_back, S::zero());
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
        Some(column) => (speeds[column], unit_row(column), S::zero()),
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
fn robot_position<const N: usize, S: Real>(
    r_pn: S,
    r_qp: S,
    state: &SVector<S, N>,
    first_heading: (S, S),
    robot_heading: (S, S),
) -> Vector2<S> {
    Vector2::new(
        state[X_N] + r_pn * first_heading.1 + r_qp * robot_heading.1,
        state[Y_N] + r_pn * first_heading.0 + r_qp * robot_heading.0,
    )
}

/// World positions of the robot's q and of every trailer's n (zero past the last) at `state`
/// (eq 4's positions alone): the positions of [`chain_motion`], bit for bit (the same
/// operations), without the velocities and Jacobians. In any scalar: in lanes, each lane's
/// positions are those of its own state.
#[inline(always)]
pub(crate) fn chain_positions<const N: usize, P: Copy, S: Real + From<P>>(
    geometry: &ChainGeometry<P>,
    layout: &StateLayout,
    state: &SVector<S, N>,
) -> (Vector2<S>, [Vector2<S>; MAX_TRAILERS]) {
    // `Real::sin_cos` (crate::trig) as the walk takes it, not `f64::sin_cos`.
    let robot_heading = state[THETA_Q].sin_cos();
    let first_heading = state[layout.theta_trailer(0)].sin_cos();
    let r_qp = S::from(geometry.robot_hitch_offset);
    let q = robot_position(
        S::from(geometry.hitch_to_axle[0]),
        r_qp,
        state,
        first_heading,
        robot_heading,
    );
    let mut trailers = [Vector2::zeros(); MAX_TRAILERS];
    let (mut previous, mut previous_heading) = (q, Vector2::new(robot_heading.1, robot_heading.0));
    let mut hitch_back = r_qp;
    for i in 0..layout.trailers {
        let (s, c) = if i == 0 {
            first_heading
        } else {
            state[layout.theta_trailer(i)].sin_cos()
        };
        let e = Vector2::new(c, s);
        let hitch_position = previous - previous_heading * hitch_back;
        trailers[i] = hitch_position - e * S::from(geometry.hitch_to_axle[i]);
        (previous, previous_heading) = (trailers[i], e);
        if i + 1 < layout.trailers {
            hitch_back = S::from(geometry.hitch_offsets[i + 1]);
        }
    }
    (q, trailers)
}

/// Propagates positions, velocities, Jacobians and bias accelerations from the robot down the
/// chain, for generalized speeds `speeds` (eq 4 generalized to chains and free trailers).
pub(crate) fn chain_motion<const U: usize, const N: usize, P: Copy, S: Real + From<P>>(
    geometry: &ChainGeometry<P>,
    layout: &StateLayout,
    state: &SVector<S, N>,
    speeds: &SVector<S, U>,
) -> ChainMotion<U, S> {
    let robot_heading = state[THETA_Q].sin_cos();
    let first_heading = state[layout.theta_trailer(0)].sin_cos();
    let r_qp = S::from(geometry.robot_hitch_offset);
    let r_pn = S::from(geometry.hitch_to_axle[0]);
    let q = robot_position(r_pn, r_qp, state, first_heading, robot_heading);
    let robot = robot_frame(q, robot_heading, speeds);
    let mut trailers = [FrameMotion::zero(); MAX_TRAILERS];
    let mut previous = robot;
    let mut hitch_back = r_qp;
    for i in 0..layout.trailers {
        let heading = if i == 0 {
            first_heading
        } else {
            state[layout.theta_trailer(i)].sin_cos()
        };
        let frame = trailer_frame(
            &previous,
            hitch_back,
            S::from(geometry.hitch_to_axle[i]),
            heading,
            layout.free_yaw_column(i),
            speeds,
        );
        trailers[i] = frame;
        previous = frame;
        if i + 1 < layout.trailers {
            hitch_back = S::from(geometry.hitch_offsets[i + 1]);
        }
    }
    ChainMotion { robot, trailers }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{pack, Lanes};
    use crate::model::{Dynamics, Model, Swivel};
    use crate::state::State;
    use crate::vehicle::{Layout, Trailer, Vehicle};

    #[test]
    fn chain_positions_are_the_chain_walks_positions_bit_for_bit_in_f64_and_in_lanes() {
        // One to three trailers of mixed wheel arrangements and lengths, at states of large
        // hitch angles and headings beyond ±π.
        let layouts = [
            Layout::FixedCasters,
            Layout::FourCastersFree,
            Layout::FourCasters,
        ];
        for trailers in 1..=3 {
            let mut vehicle = Vehicle::paper(layouts[0]);
            for (i, layout) in layouts.iter().enumerate().take(trailers).skip(1) {
                let mut trailer = Trailer::paper(*layout);
                trailer.hitch_to_axle *= 1.0 + 0.3 * i as f64;
                trailer.hitch_offset = 0.1 * i as f64;
                vehicle.trailers.push(trailer);
            }
            let model = Model::new(vehicle.clone(), Dynamics::Exact, Swivel::default())
                .expect("a valid chain");
            let layout = model.layout();
            let geometry = ChainGeometry::of(&vehicle);
            for k in 0..50 {
                let mut state = State::zeros();
                for (i, v) in state.as_mut_slice()[..layout.len()].iter_mut().enumerate() {
                    *v = 4.0 * ((k * 7 + i * 3) as f64 * 0.61).sin() + 0.1 * k as f64;
                }
                let speeds = SVector::<f64, 6>::zeros();
                let walk = chain_motion::<6, { crate::state::STATE_CAPACITY }, f64, f64>(
                    &geometry, layout, &state, &speeds,
                );
                let (robot, trailers) = chain_positions(&geometry, layout, &state);
                let bits = |v: &Vector2<f64>| [v.x.to_bits(), v.y.to_bits()];
                assert_eq!(
                    bits(&robot),
                    bits(&walk.robot.position),
                    "{trailers:?}, {k}"
                );
                for (i, frame) in walk.trailers.iter().enumerate() {
                    assert_eq!(
                        bits(&trailers[i]),
                        bits(&frame.position),
                        "trailer {i}, {k}"
                    );
                }
                // In lanes (the MPPI samples' state cost): each lane its own state's walk.
                let states: [State; 4] =
                    std::array::from_fn(|c| state.map(|v| [v, 1.7 * v, -v, v + 0.3 * c as f64][c]));
                let (robots, lane_trailers) = chain_positions(&geometry, layout, &pack(&states));
                for (c, lane_state) in states.iter().enumerate() {
                    let (robot, trailers) = chain_positions(&geometry, layout, lane_state);
                    let of_lane = |v: &Vector2<Lanes<4>>| [v.x.0[c].to_bits(), v.y.0[c].to_bits()];
                    assert_eq!(of_lane(&robots), bits(&robot), "lane {c}, {k}");
                    for (i, position) in trailers.iter().enumerate() {
                        assert_eq!(of_lane(&lane_trailers[i]), bits(position), "lane {c}, {i}");
                    }
                }
            }
        }
    }
}
