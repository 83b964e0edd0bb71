//! Controllers that steer a chain of off-axle trailers along the path of its **last** trailer's
//! point n, forwards or backing up: a hitch-angle cascade and LQR on the linearized chain. Both
//! give the robot's velocity command (v_c, ω_c), which the inner loops of `control` turn into
//! wheel torques (docs/reversing.md).
//!
//! Notation: body 0 is the robot, body i the i-th trailer; link i joins body i − 1 to trailer i
//! with hitch offset a_i (the robot's r_qp for i = 1, else trailer i's `hitch_offset`), drawbar
//! b_i = r_pn of trailer i and hitch angle Δθ_i = θ_i − θ_{i−1}. Eq (4) gives trailer i's
//! (v_i, ω_i) from body i − 1's ([`trailer_velocity_for_robot`]), and Δθ̇_i = ω_i − ω_{i−1}
//! = −(sin Δθ_i v_{i−1} + (b_i + a_i cos Δθ_i) ω_{i−1})/b_i.

use nalgebra::{SMatrix, SVector, Vector2};

use crate::chain::ChainGeometry;
use crate::kanayama::{kanayama, tracking_error, KanayamaGains, TrackingError};
use crate::kinematics::{steady_hitch_angle, trailer_velocity_for_robot};
use crate::reference::ReferenceSample;
use crate::scalar::{Dual, Real};
use crate::vehicle::{Vehicle, MAX_TRAILERS};

/// Gains of the hitch-angle cascade (`control.type = "hitch-cascade"`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CascadeGains {
    /// Kanayama gains of the outer loop on the last trailer's pose.
    pub path: KanayamaGains,
    /// k_Δ: rate of the hitch-angle loop of the last link, 1/s (link i of N: (N − i + 1) k_Δ).
    pub hitch_gain: f64,
    /// |Δθ_i*| ≤ this: the limit on every desired hitch angle, rad.
    pub max_hitch_angle: f64,
}

impl Default for CascadeGains {
    /// Kanayama's default gains, k_Δ = 1 1/s, |Δθ*| ≤ 1.2 rad (docs/scenario.md).
    fn default() -> Self {
        CascadeGains {
            path: KanayamaGains::default(),
            hitch_gain: 1.0,
            max_hitch_angle: 1.2,
        }
    }
}

/// Weights of the LQR (`control.type = "lqr"`): the cost Σ_k zᵀQz + δuᵀRδu per control period,
/// Q = diag(q_position, q_position, q_heading, q_hitch…), R = diag(r_speed, r_yaw_rate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqrWeights {
    /// On the last trailer's position error (both components), 1/m².
    pub position: f64,
    /// On its heading error, 1/rad².
    pub heading: f64,
    /// On each hitch angle's deviation from its steady value, 1/rad².
    pub hitch: f64,
    /// On the robot speed's deviation from the reference's, s²/m².
    pub speed: f64,
    /// On the robot yaw rate's deviation, s²/rad².
    pub yaw_rate: f64,
    /// |Δθ_i*| ≤ this: the limit on the steady hitch angles linearized about, rad.
    pub max_hitch_angle: f64,
}

impl Default for LqrWeights {
    /// The weights of a scenario whose `[control]` sets none (docs/scenario.md).
    fn default() -> Self {
        LqrWeights {
            position: 1000.0,
            heading: 100.0,
            hitch: 1.0,
            speed: 1.0,
            yaw_rate: 1.0,
            max_hitch_angle: 1.0,
        }
    }
}

/// The least |v_r| the LQR linearizes about, m/s: at rest the lateral error is not controllable
/// to first order, so a standing reference is linearized as if creeping at this speed.
pub const LQR_MIN_SPEED: f64 = 0.05;

/// Pose (x, y, θ) of every body, robot first, and the hitch angles, in the scalar S.
#[derive(Debug, Clone, Copy)]
pub struct ChainPoses<S> {
    /// Pose of the last trailer's n.
    pub last: [S; 3],
    /// Δθ_i of link i (index 0: robot–first trailer).
    pub hitch: [S; MAX_TRAILERS],
    /// Number of trailers.
    pub count: usize,
    /// The chain's lengths the poses were found with.
    pub(crate) geometry: ChainGeometry<f64>,
}

impl<S: Real> ChainPoses<S> {
    /// From the first trailer's pose (x_n, y_n, θ_1), the robot heading θ_q and the trailer
    /// headings θ_1… (n_i = n_{i−1} − a_i e_{i−1} − b_i e_i).
    pub(crate) fn of(
        geometry: &ChainGeometry<f64>,
        count: usize,
        first: [S; 3],
        theta_q: S,
        headings: &[S; MAX_TRAILERS],
    ) -> Self {
        let mut hitch = [S::zero(); MAX_TRAILERS];
        let (mut x, mut y) = (first[0], first[1]);
        hitch[0] = headings[0] - theta_q;
        // Each heading's sine and cosine once: trailer i's are the next link's "previous".
        let (mut s_p, mut c_p) = headings[0].sin_cos_std();
        for i in 1..count {
            hitch[i] = headings[i] - headings[i - 1];
            let (s_i, c_i) = headings[i].sin_cos_std();
            let (a, b) = (
                S::from(geometry.hitch_offsets[i]),
                S::from(geometry.hitch_to_axle[i]),
            );
            x -= a * c_p + b * c_i;
            y -= a * s_p + b * s_i;
            (s_p, c_p) = (s_i, c_i);
        }
        ChainPoses {
            last: [x, y, headings[count - 1]],
            hitch,
            count,
            geometry: *geometry,
        }
    }
}

/// Hitch offset a_i of link i (index 0: the robot's r_qp).
fn link_offset(geometry: &ChainGeometry<f64>, link: usize) -> f64 {
    if link == 0 {
        geometry.robot_hitch_offset
    } else {
        geometry.hitch_offsets[link]
    }
}

/// One link of the cascade: the velocity of body i − 1 that drives trailer i at its desired
/// (v_i*, ω_i*). The desired hitch angle is the steady one of that curvature, limited:
/// Δθ* = clamp([`steady_hitch_angle`], ±Δθ_max); body i − 1 gets v_{i−1} = cos Δθ v_i* − b sin Δθ
/// ω_i* (eq 4 inverted at the actual hitch) and the yaw rate that makes the hitch angle obey
/// Δθ̇ = −k (Δθ − Δθ*): ω_{i−1} = −(sin Δθ v_{i−1} − b k (Δθ − Δθ*))/(b + a cos Δθ).
fn cascade_link<S: Real>(
    desired: Vector2<S>,
    hitch_angle: S,
    hitch_offset: f64,
    hitch_to_axle: f64,
    gain: f64,
    max_hitch_angle: f64,
) -> Vector2<S> {
    let target = steady_hitch_angle(desired, hitch_offset, hitch_to_axle)
        .clamp_to(-max_hitch_angle, max_hitch_angle);
    let (s, c) = hitch_angle.sin_cos_std();
    let (a, b) = (S::from(hitch_offset), S::from(hitch_to_axle));
    let speed = c * desired[0] - b * s * desired[1];
    let rate = S::from(-gain) * (hitch_angle - target);
    Vector2::new(speed, -(s * speed + b * rate) / (b + a * c))
}

/// The hitch-angle cascade: Kanayama's law on the last trailer's pose gives its desired
/// (v_N*, ω_N*); each link from the last to the first turns its trailer's desired velocity into
/// body i − 1's through [`cascade_link`], down to the robot's (v_c, ω_c). Returns the command
/// and the last trailer's tracking error.
pub fn cascade<S: Real>(
    gains: &CascadeGains,
    reference: &ReferenceSample,
    poses: &ChainPoses<S>,
) -> (Vector2<S>, TrackingError<S>) {
    let geometry = &poses.geometry;
    let [x, y, theta] = poses.last;
    let error = tracking_error(x, y, theta, reference);
    let mut desired = kanayama(&gains.path, &error, reference);
    for link in (0..poses.count).rev() {
        let gain = gains.hitch_gain * (poses.count - link) as f64;
        desired = cascade_link(
            desired,
            poses.hitch[link],
            link_offset(geometry, link),
            geometry.hitch_to_axle[link],
            gain,
            gains.max_hitch_angle,
        );
    }
    (desired, error)
}

/// Error states of the LQR: the last trailer's position error in the reference frame, its
/// heading error, and each hitch angle's deviation from its steady value.
pub const LQR_STATES: usize = 3 + MAX_TRAILERS;

/// The linearization of the chain about a reference moving at (v_r, ω_r) along the last trailer's
/// path, and its LQR gain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqrDesign {
    /// Steady hitch angles Δθ_i* (limited), rad.
    pub hitch: [f64; MAX_TRAILERS],
    /// The robot velocity (v_q*, ω_q*) that moves the chain along the reference at them.
    pub input: Vector2<f64>,
    /// A = ∂ż/∂z of the error dynamics (continuous time; unused rows zero).
    pub state_jacobian: SMatrix<f64, LQR_STATES, LQR_STATES>,
    /// B = ∂ż/∂u.
    pub input_jacobian: SMatrix<f64, LQR_STATES, 2>,
    /// K of δu = −K z, for the dynamics sampled with the control period.
    pub gain: SMatrix<f64, 2, LQR_STATES>,
}

/// Rates ż of the error state z = (p_x, p_y, e_θ, δ_1…) for robot input u, about a reference
/// moving at (v_r, ω_r): p = R(−θ_r)(n_N − r), e_θ = θ_N − θ_r, δ_i = Δθ_i − Δθ_i*;
/// ṗ = ω_r (p_y, −p_x) + v_N (cos e_θ, sin e_θ) − (v_r, 0), ė_θ = ω_N − ω_r, δ̇_i = ω_i − ω_{i−1}.
fn error_rates<S: Real>(
    z: &SVector<S, LQR_STATES>,
    input: Vector2<S>,
    reference: (f64, f64),
    hitch: &[f64; MAX_TRAILERS],
    geometry: &ChainGeometry<f64>,
    count: usize,
) -> SVector<S, LQR_STATES> {
    let (v_r, omega_r) = (S::from(reference.0), S::from(reference.1));
    let mut rates = SVector::<S, LQR_STATES>::zeros();
    let mut velocity = input;
    for link in 0..count {
        let next = trailer_velocity_for_robot(
            velocity,
            S::from(hitch[link]) + z[3 + link],
            link_offset(geometry, link),
            geometry.hitch_to_axle[link],
        );
        rates[3 + link] = next[1] - velocity[1];
        velocity = next;
    }
    let (s, c) = z[2].sin_cos_std();
    rates[0] = omega_r * z[1] + velocity[0] * c - v_r;
    rates[1] = -omega_r * z[0] + velocity[0] * s;
    rates[2] = velocity[1] - omega_r;
    rates
}

/// e^M by scaling and squaring of its Taylor series (M small: a control period's dynamics).
fn exponential<const K: usize>(m: &SMatrix<f64, K, K>) -> SMatrix<f64, K, K> {
    let norm = m.abs().row_sum().max();
    let squarings = if norm > 0.5 {
        (norm / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let scaled = m / 2f64.powi(squarings);
    let mut sum = SMatrix::<f64, K, K>::identity();
    let mut term = SMatrix::<f64, K, K>::identity();
    for k in 1..=14 {
        term = term * scaled / k as f64;
        sum += term;
    }
    for _ in 0..squarings {
        sum = sum * sum;
    }
    sum
}

/// The stabilizing solution P of the discrete algebraic Riccati equation
/// P = AᵀPA − AᵀPB(R + BᵀPB)⁻¹BᵀPA + Q, by the structured doubling algorithm (Chu, Fan, Lin &
/// Wang, 2004); `None` if it does not converge in 60 doublings.
pub fn discrete_riccati<const K: usize>(
    a: &SMatrix<f64, K, K>,
    b: &SMatrix<f64, K, 2>,
    q: &SMatrix<f64, K, K>,
    r: &SMatrix<f64, 2, 2>,
) -> Option<SMatrix<f64, K, K>> {
    let r_inv = r.try_inverse()?;
    let (mut a_k, mut g, mut h) = (*a, b * r_inv * b.transpose(), *q);
    let identity = SMatrix::<f64, K, K>::identity();
    for _ in 0..60 {
        let w_inv = (identity + g * h).try_inverse()?;
        let next_h = h + a_k.transpose() * h * w_inv * a_k;
        let next_g = g + a_k * w_inv * g * a_k.transpose();
        a_k = a_k * w_inv * a_k;
        let change = (next_h - h).abs().max();
        h = next_h;
        g = next_g;
        if !h.iter().all(|v| v.is_finite()) {
            return None;
        }
        if change <= 1e-12 * h.abs().max().max(f64::MIN_POSITIVE) {
            return Some((h + h.transpose()) / 2.0);
        }
    }
    None
}

/// The error dynamics sampled over `period` with the input held (zero-order hold):
/// [A_d B_d] = the top rows of e^{[A B; 0 0] h}; the states of absent links (index ≥ 3 + count)
/// are decoupled and at rest (A_d = 0 there).
fn sampled(
    state_jacobian: &SMatrix<f64, LQR_STATES, LQR_STATES>,
    input_jacobian: &SMatrix<f64, LQR_STATES, 2>,
    period: f64,
    count: usize,
) -> (
    SMatrix<f64, LQR_STATES, LQR_STATES>,
    SMatrix<f64, LQR_STATES, 2>,
) {
    let mut augmented = SMatrix::<f64, { LQR_STATES + 2 }, { LQR_STATES + 2 }>::zeros();
    augmented
        .fixed_view_mut::<LQR_STATES, LQR_STATES>(0, 0)
        .copy_from(&(state_jacobian * period));
    augmented
        .fixed_view_mut::<LQR_STATES, 2>(0, LQR_STATES)
        .copy_from(&(input_jacobian * period));
    let exponential = exponential(&augmented);
    let mut a_d: SMatrix<f64, LQR_STATES, LQR_STATES> = exponential
        .fixed_view::<LQR_STATES, LQR_STATES>(0, 0)
        .into();
    let b_d: SMatrix<f64, LQR_STATES, 2> = exponential
        .fixed_view::<LQR_STATES, 2>(0, LQR_STATES)
        .into();
    for i in 3 + count..LQR_STATES {
        a_d[(i, i)] = 0.0;
    }
    (a_d, b_d)
}

/// Q = diag(q_position, q_position, q_heading, q_hitch × count, 0…) and R = diag(r_speed,
/// r_yaw_rate).
fn cost(
    weights: &LqrWeights,
    count: usize,
) -> (SMatrix<f64, LQR_STATES, LQR_STATES>, SMatrix<f64, 2, 2>) {
    let mut q = SMatrix::<f64, LQR_STATES, LQR_STATES>::zeros();
    q[(0, 0)] = weights.position;
    q[(1, 1)] = weights.position;
    q[(2, 2)] = weights.heading;
    for i in 0..count {
        q[(3 + i, 3 + i)] = weights.hitch;
    }
    let r = SMatrix::<f64, 2, 2>::new(weights.speed, 0.0, 0.0, weights.yaw_rate);
    (q, r)
}

/// The LQR design about the reference moving at (v_r, ω_r) (|v_r| raised to [`LQR_MIN_SPEED`] in
/// the travel direction, `reverse` for a standing reference): the steady hitch angles and robot
/// velocity, the exact Jacobians A, B of the error dynamics (dual numbers), their exact
/// sampling over `period` (zero-order hold, e^{[A B; 0 0] h}) and the gain K = (R + BᵀPB)⁻¹BᵀPA
/// of the discrete Riccati solution. `None` if the Riccati equation has no stabilizing solution.
pub fn lqr_design(
    weights: &LqrWeights,
    reference: (f64, f64),
    reverse: bool,
    vehicle: &Vehicle,
    period: f64,
) -> Option<LqrDesign> {
    const D: usize = LQR_STATES + 2;
    let geometry = ChainGeometry::of(vehicle);
    let count = vehicle.trailers.len().min(MAX_TRAILERS);
    let (mut v_r, omega_r) = reference;
    if v_r.abs() < LQR_MIN_SPEED {
        v_r = if v_r < 0.0 || (v_r == 0.0 && reverse) {
            -LQR_MIN_SPEED
        } else {
            LQR_MIN_SPEED
        };
    }
    // The steady chain, from the last trailer forwards: every body turns at ω_r.
    let mut hitch = [0.0; MAX_TRAILERS];
    let mut desired = Vector2::new(v_r, omega_r);
    for link in (0..count).rev() {
        let (a, b) = (link_offset(&geometry, link), geometry.hitch_to_axle[link]);
        hitch[link] = steady_hitch_angle(desired, a, b)
            .clamp(-weights.max_hitch_angle, weights.max_hitch_angle);
        let (s, c) = hitch[link].sin_cos();
        desired = Vector2::new(c * desired[0] - b * s * desired[1], desired[1]);
    }
    let input = desired;
    let z = SVector::<Dual<D>, LQR_STATES>::from_fn(|i, _| Dual::variable(0.0, i));
    let u = Vector2::new(
        Dual::variable(input[0], LQR_STATES),
        Dual::variable(input[1], LQR_STATES + 1),
    );
    let rates = error_rates(&z, u, (v_r, omega_r), &hitch, &geometry, count);
    let used = |i: usize| i < 3 + count;
    let state_jacobian = SMatrix::<f64, LQR_STATES, LQR_STATES>::from_fn(|i, j| {
        if used(i) && used(j) {
            rates[i].eps[j]
        } else {
            0.0
        }
    });
    let input_jacobian = SMatrix::<f64, LQR_STATES, 2>::from_fn(|i, j| {
        if used(i) {
            rates[i].eps[LQR_STATES + j]
        } else {
            0.0
        }
    });
    let (a_d, b_d) = sampled(&state_jacobian, &input_jacobian, period, count);
    let (q, r) = cost(weights, count);
    let p = discrete_riccati(&a_d, &b_d, &q, &r)?;
    let gain = (r + b_d.transpose() * p * b_d).try_inverse()? * b_d.transpose() * p * a_d;
    Some(LqrDesign {
        hitch,
        input,
        state_jacobian,
        input_jacobian,
        gain,
    })
}

/// The LQR command u = u* − K z at the measured chain with `design`, the [`lqr_design`] for the
/// reference sample; returns the command and the last trailer's tracking error (as Kanayama's,
/// for the summary). Without a design (no stabilizing gain: a scenario's reference is checked for
/// one before it runs) the command is NaN, which stops a run with an error.
pub fn lqr<S: Real>(
    design: Option<&LqrDesign>,
    reference: &ReferenceSample,
    poses: &ChainPoses<S>,
) -> (Vector2<S>, TrackingError<S>) {
    let [x, y, theta] = poses.last;
    let error = tracking_error(x, y, theta, reference);
    let Some(design) = design else {
        return (Vector2::new(S::from(f64::NAN), S::from(f64::NAN)), error);
    };
    let (s_r, c_r) = reference.theta.sin_cos();
    let (dx, dy) = (x - S::from(reference.x), y - S::from(reference.y));
    let heading = theta - S::from(reference.theta);
    let mut z = SVector::<S, LQR_STATES>::zeros();
    z[0] = S::from(c_r) * dx + S::from(s_r) * dy;
    z[1] = S::from(-s_r) * dx + S::from(c_r) * dy;
    z[2] = heading.wrap_angle();
    for i in 0..poses.count {
        z[3 + i] = poses.hitch[i] - S::from(design.hitch[i]);
    }
    let mut command = design.input.map(S::from);
    for k in 0..2 {
        for j in 0..LQR_STATES {
            command[k] -= S::from(design.gain[(k, j)]) * z[j];
        }
    }
    (command, error)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::{Layout, Trailer};

    /// The paper's vehicle with `trailers` fixed-caster trailers.
    fn chain(trailers: usize) -> Vehicle {
        let mut vehicle = Vehicle::paper(Layout::FixedCasters);
        let trailer: Trailer = vehicle.trailers[0].clone();
        vehicle.trailers = vec![trailer; trailers];
        vehicle
    }

    /// Spectral radius of a square matrix.
    fn spectral_radius(m: &SMatrix<f64, LQR_STATES, LQR_STATES>) -> f64 {
        m.complex_eigenvalues()
            .iter()
            .map(|e| e.norm())
            .fold(0.0, f64::max)
    }

    /// The paper's trailer on the robot: the steady hitch angle of eq (4)'s steady turn is a
    /// root of sin Δθ + κ (r_qp + r_pn cos Δθ) = 0, and holding it turns the trailer at κ.
    #[test]
    fn steady_hitch_angle_holds_the_curvature() {
        let (a, b) = (0.5, 0.75);
        for (v, w) in [(0.3, 0.12), (-0.3, 0.12), (0.5, -0.4), (-0.2, 0.2)] {
            let hitch = steady_hitch_angle(Vector2::new(v, w), a, b);
            let kappa = w / v;
            let residual = hitch.sin() + kappa * (a + b * hitch.cos());
            assert!(residual.abs() < 1e-14, "{residual}");
            // The robot velocity that drives the trailer at (v, w) at that hitch turns at w too.
            let (s, c) = hitch.sin_cos();
            let robot = Vector2::new(c * v - b * s * w, w);
            let trailer = trailer_velocity_for_robot(robot, hitch, a, b);
            assert!((trailer - Vector2::new(v, w)).norm() < 1e-14, "{trailer}");
        }
    }

    /// One link of the cascade makes the hitch angle obey Δθ̇ = −k (Δθ − Δθ*) exactly, forwards
    /// and backwards; at Δθ = Δθ* (not limited) the trailer moves at its desired (v, ω).
    #[test]
    fn cascade_link_sets_the_hitch_rate() {
        let (a, b, k) = (0.5, 0.75, 3.0);
        for hitch in [-0.9, -0.2, 0.0, 0.4, 1.1] {
            for desired in [Vector2::new(0.3, 0.1), Vector2::new(-0.3, 0.25)] {
                let target = steady_hitch_angle(desired, a, b).clamp(-1.2, 1.2);
                let robot = cascade_link(desired, hitch, a, b, k, 1.2);
                let trailer = trailer_velocity_for_robot(robot, hitch, a, b);
                let hitch_rate = trailer[1] - robot[1];
                assert!(
                    (hitch_rate + k * (hitch - target)).abs() < 1e-13,
                    "{hitch_rate}"
                );
                let settled = cascade_link(desired, target, a, b, k, 1.2);
                let moved = trailer_velocity_for_robot(settled, target, a, b);
                assert!((moved - desired).norm() < 1e-14, "{moved} vs {desired}");
            }
        }
    }

    /// The closed loop of the cascade on the kinematic chain, linearized on a straight path by
    /// central differences: (e_y, e_θ, Δθ) for one trailer. Backing up it is stable for every
    /// hitch gain; towing forwards with an off-axle hitch (r_qp > 0) it is not: the robot's yaw
    /// rate reaches the trailer's yaw rate directly (−r_qp/r_pn ω_q), with the sign that
    /// destabilises the outer loop when v > 0 (docs/reversing.md).
    #[test]
    fn cascade_is_stable_backing_up_and_not_forwards_off_axle() {
        let vehicle = chain(1);
        let geometry = ChainGeometry::of(&vehicle);
        let rates = |x: [f64; 3], speed: f64, gain: f64| -> [f64; 3] {
            let [e_y, heading, hitch] = x;
            let gains = CascadeGains {
                hitch_gain: gain,
                ..CascadeGains::default()
            };
            // The reference: along +x at `speed`; the trailer at (0, −e_y) heading −e_θ.
            let reference = ReferenceSample {
                x: 0.0,
                y: 0.0,
                theta: 0.0,
                speed,
                yaw_rate: 0.0,
            };
            let poses = ChainPoses {
                last: [0.0, -e_y, -heading],
                hitch: [hitch, 0.0, 0.0, 0.0],
                count: 1,
                geometry,
            };
            let (robot, _) = cascade(&gains, &reference, &poses);
            let trailer = trailer_velocity_for_robot(
                robot,
                hitch,
                geometry.robot_hitch_offset,
                geometry.hitch_to_axle[0],
            );
            let theta = -heading;
            // ė_y = −(ẏ of the trailer), ė_θ = −θ̇_n, Δθ̇ = ω_n − ω_q.
            [
                -(trailer[0] * theta.sin()),
                -trailer[1],
                trailer[1] - robot[1],
            ]
        };
        for gain in [0.5, 1.0, 2.0, 4.0, 16.0] {
            for (speed, stable) in [(-0.3, true), (0.3, false)] {
                let h = 1e-6;
                let mut jacobian = nalgebra::Matrix3::<f64>::zeros();
                for j in 0..3 {
                    let (mut plus, mut minus) = ([0.0; 3], [0.0; 3]);
                    plus[j] = h;
                    minus[j] = -h;
                    let (p, m) = (rates(plus, speed, gain), rates(minus, speed, gain));
                    for i in 0..3 {
                        jacobian[(i, j)] = (p[i] - m[i]) / (2.0 * h);
                    }
                }
                let largest = jacobian
                    .complex_eigenvalues()
                    .iter()
                    .map(|e| e.re)
                    .fold(f64::NEG_INFINITY, f64::max);
                assert_eq!(largest < 0.0, stable, "v {speed} k {gain}: {largest}");
            }
        }
    }

    /// The LQR: A and B of the error dynamics agree with central differences of
    /// `error_rates`, P solves the discrete Riccati equation, and the sampled closed loop is
    /// stable, for one and two trailers, forwards and backwards, straight and turning.
    #[test]
    fn lqr_design_is_exact_and_stabilizing() {
        let period = 0.002;
        for trailers in [1, 2] {
            let vehicle = chain(trailers);
            let geometry = ChainGeometry::of(&vehicle);
            for (v, w) in [
                (0.3, 0.0),
                (-0.3, 0.0),
                (0.3, 0.12),
                (-0.3, 0.12),
                (-0.8, -0.3),
            ] {
                let weights = LqrWeights::default();
                let design = lqr_design(&weights, (v, w), v < 0.0, &vehicle, period).unwrap();
                let rates = |z: &SVector<f64, LQR_STATES>, u: Vector2<f64>| {
                    error_rates(z, u, (v, w), &design.hitch, &geometry, trailers)
                };
                let zero = SVector::<f64, LQR_STATES>::zeros();
                assert!(
                    rates(&zero, design.input).norm() < 1e-14,
                    "not an equilibrium"
                );
                let h = 1e-6;
                for j in 0..3 + trailers {
                    let mut dz = zero;
                    dz[j] = h;
                    let fd = (rates(&dz, design.input) - rates(&(-dz), design.input)) / (2.0 * h);
                    let exact = design.state_jacobian.column(j);
                    assert!((fd - exact).norm() < 1e-8, "A column {j}: {fd} vs {exact}");
                }
                for j in 0..2 {
                    let mut du = Vector2::zeros();
                    du[j] = h;
                    let fd = (rates(&zero, design.input + du) - rates(&zero, design.input - du))
                        / (2.0 * h);
                    let exact = design.input_jacobian.column(j);
                    assert!((fd - exact).norm() < 1e-8, "B column {j}");
                }
                // The sampled system, the Riccati residual and the closed loop.
                let (a, b) = sampled(
                    &design.state_jacobian,
                    &design.input_jacobian,
                    period,
                    trailers,
                );
                let (q, r) = cost(&weights, trailers);
                let p = discrete_riccati(&a, &b, &q, &r).unwrap();
                let residual = a.transpose() * p * a
                    - a.transpose()
                        * p
                        * b
                        * (r + b.transpose() * p * b).try_inverse().unwrap()
                        * b.transpose()
                        * p
                        * a
                    + q
                    - p;
                assert!(residual.abs().max() < 1e-9 * p.abs().max(), "{residual}");
                let closed = a - b * design.gain;
                let radius = spectral_radius(&closed);
                assert!(
                    radius < 1.0,
                    "trailers {trailers} v {v} w {w}: ρ = {radius}"
                );
            }
        }
    }

    /// e^M by the series agrees with squaring (e^{M/2})² and with the identity at M = 0.
    #[test]
    fn exponential_is_consistent() {
        let m = SMatrix::<f64, 3, 3>::new(0.1, -2.0, 0.3, 1.5, -0.2, 0.0, 0.4, 0.7, -1.1);
        let half = exponential(&(m / 2.0));
        assert!((exponential(&m) - half * half).abs().max() < 1e-13);
        let identity = exponential(&SMatrix::<f64, 3, 3>::zeros());
        assert_eq!(identity, SMatrix::<f64, 3, 3>::identity());
    }
}
