//! The reduced dynamics M̄(ξ) v̇ + n̄(ξ, ξ̇) v + τ̄_d = B̄ τ (eq 19) in three variants and the state
//! derivative used by every integrator.
//!
//! * [`Dynamics::Paper`]: the paper's model, derived (docs/model.md): caster mass lumped at the
//!   kingpin, no caster or fixed-wheel spin inertia, and τ̄_d the centripetal force of the caster
//!   wheels with Ψ̈ neglected (eqs 21–23, corrected).
//! * [`Dynamics::Exact`]: every caster wheel's mass at its centre (d_cw behind the kingpin) with
//!   spin and yaw inertia, fixed-wheel spin inertia; exactly energy-consistent.
//! * [`Dynamics::Kinematic`]: the speeds are prescribed (eq 4 and eqs 12–13 only).
//!
//! All variants share one projection (Kane's method): for every body, M̄ += m JᵀJ + I jᵀj and
//! n̄v += m Jᵀa⁰ + I jᵀα⁰ with J, a⁰ from `crate::chain`. The split between M̄, n̄v and τ̄_d is
//! the paper's: M̄ and n̄v carry each caster as a point mass at its kingpin, and
//! τ̄_d(u̇) = ΔM u̇ + Δn is everything the caster wheels add beyond that.

use nalgebra::{RowSVector, SMatrix, SVector, Vector2};
use serde::{Deserialize, Serialize};

use crate::chain::{chain_motion, FrameMotion, PointMotion};
use crate::error::{Error, Result};
use crate::state::{StateLayout, THETA_Q, X_N, Y_N};
use crate::trig::sin_cos;
use crate::vehicle::{Trailer, Vehicle, MAX_TRAILERS};

mod analysis;
mod single;

pub use analysis::Terms;

/// Which dynamics to integrate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Dynamics {
    /// The paper's reduced model (eqs 19–23, 28–31), corrected.
    #[default]
    Paper,
    /// The exact, energy-consistent model with caster wheel mass, spin and yaw inertia.
    Exact,
    /// Kinematics only: the input is the velocity [v_q, ω_q] (eq 4).
    Kinematic,
}

impl Dynamics {
    /// The TOML spelling.
    pub fn name(self) -> &'static str {
        match self {
            Dynamics::Paper => "paper",
            Dynamics::Exact => "exact",
            Dynamics::Kinematic => "kinematic",
        }
    }
}

/// Whether the casters' swivel effect τ̄_d (eqs 21–23; ΔM, Δn in the exact model) is modelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Swivel {
    /// Casters carry their wheel mass off the kingpin: τ̄_d enters the dynamics.
    #[default]
    Modelled,
    /// Casters are point masses at their kingpins: τ̄_d = 0.
    Ignored,
}

impl From<bool> for Swivel {
    /// `model.swivel_disturbance = true` → [`Swivel::Modelled`].
    fn from(modelled: bool) -> Self {
        if modelled {
            Swivel::Modelled
        } else {
            Swivel::Ignored
        }
    }
}

/// Smoothing speed of the Coulomb rolling resistance, m/s: F = F_c tanh(s / V).
pub const COULOMB_SMOOTHING_SPEED: f64 = 1e-3;

/// Most casters over the whole chain.
const MAX_CASTERS: usize = 4 * MAX_TRAILERS;

/// Per-caster constants, precomputed once.
#[derive(Debug, Clone, Copy, Default)]
struct CasterSite {
    trailer: usize,
    kingpin_x: f64,
    kingpin_y: f64,
    mass: f64,
    trail: f64,
    /// 1 / d_cw, 1/m (a product where the hot path would divide).
    inverse_trail: f64,
    /// I_cw^y / ρ_cw², kg.
    spin_mass: f64,
    /// I_cw^z / d_cw², kg.
    yaw_mass: f64,
    rolling_resistance: f64,
    rolling_resistance_coulomb: f64,
    swivel_friction: f64,
}

/// What a caster's terms need of its kinematics: g = J_kᵀ e_Ψ and h = J_kᵀ e_Ψ⊥ (U-vectors),
/// the rolling speed v_k · e_Ψ, Ψ̇ (eqs 11–13) and the kingpin's velocity-product acceleration
/// along e_Ψ and e_Ψ⊥.
struct CasterKinematics<const U: usize> {
    along: SVector<f64, U>,
    across: SVector<f64, U>,
    rolling_speed: f64,
    swivel_rate: f64,
    bias_along: f64,
    bias_across: f64,
}

/// A rigid body lumped from point masses and rotors fixed in one frame: mass, centre of mass
/// (x forward, y left of the frame origin) and yaw inertia about that centre. Kane's terms of the
/// lump equal the sum of its parts' (the parallel-axis theorem), at a fraction of the cost.
#[derive(Debug, Clone, Copy, Default)]
struct RigidBody {
    mass: f64,
    com_x: f64,
    com_y: f64,
    inertia: f64,
}

impl RigidBody {
    /// Lumps parts (mass, x, y, own yaw inertia).
    fn lump(parts: &[(f64, f64, f64, f64)]) -> Self {
        let mass: f64 = parts.iter().map(|p| p.0).sum();
        let (mut com_x, mut com_y) = (0.0, 0.0);
        if mass > 0.0 {
            com_x = parts.iter().map(|p| p.0 * p.1).sum::<f64>() / mass;
            com_y = parts.iter().map(|p| p.0 * p.2).sum::<f64>() / mass;
        }
        let inertia = parts
            .iter()
            .map(|&(m, x, y, own)| own + m * ((x - com_x).powi(2) + (y - com_y).powi(2)))
            .sum();
        RigidBody {
            mass,
            com_x,
            com_y,
            inertia,
        }
    }
}

/// A vehicle with a choice of dynamics: the object whose [`Model::state_derivative`] integrators
/// call. Immutable, `Send + Sync`.
#[derive(Debug, Clone)]
pub struct Model {
    vehicle: Vehicle,
    layout: StateLayout,
    dynamics: Dynamics,
    swivel_disturbance: bool,
    casters: [CasterSite; MAX_CASTERS],
    /// Robot body and driving wheels as one rigid body (their yaw inertias included).
    robot_body: RigidBody,
    /// Each trailer's body, fixed wheels and kingpin point masses as one rigid body.
    trailer_bodies: [RigidBody; MAX_TRAILERS],
    /// Constants of the one-trailer hot path (`model/single.rs`), if it applies.
    single: Option<single::SingleTrailer>,
}

/// The U-dimensional dynamic terms at one state (hot path).
#[derive(Debug, Clone, Copy)]
pub(crate) struct DynamicTerms<const U: usize> {
    pub mass: SMatrix<f64, U, U>,
    pub bias: SVector<f64, U>,
    pub swivel_mass: SMatrix<f64, U, U>,
    pub swivel_bias: SVector<f64, U>,
    pub friction: SVector<f64, U>,
}

impl<const U: usize> DynamicTerms<U> {
    fn zero() -> Self {
        DynamicTerms {
            mass: SMatrix::zeros(),
            bias: SVector::zeros(),
            swivel_mass: SMatrix::zeros(),
            swivel_bias: SVector::zeros(),
            friction: SVector::zeros(),
        }
    }

    fn add_point_mass(&mut self, mass: f64, point: &PointMotion<U>) {
        let jt = point.jacobian.transpose();
        self.mass += jt * point.jacobian * mass;
        self.bias += jt * point.bias_acceleration * mass;
    }

    fn add_rotor(
        &mut self,
        inertia: f64,
        rate_jacobian: &RowSVector<f64, U>,
        bias_acceleration: f64,
    ) {
        let jt = rate_jacobian.transpose();
        self.mass += jt * rate_jacobian * inertia;
        self.bias += jt * (inertia * bias_acceleration);
    }
}

/// Everything computed from one state: kinematics and (unless kinematic) dynamics.
pub(crate) struct Evaluation<const U: usize> {
    /// Generalized speeds used (the state's, or the prescribed ones for kinematic runs).
    pub speeds: SVector<f64, U>,
    /// World position of q.
    pub robot_position: Vector2<f64>,
    /// Velocity (ẋ_n, ẏ_n) of the first trailer's n.
    pub trailer_velocity: Vector2<f64>,
    /// θ̇_n of each trailer.
    pub yaw_rates: [f64; MAX_TRAILERS],
    /// Ψ̇ of each caster.
    pub psi_dot: [f64; MAX_CASTERS],
    /// M̄, n̄v, ΔM, Δn and friction.
    pub terms: DynamicTerms<U>,
}

impl Model {
    /// A model of `vehicle` (validated here) with the given dynamics, the casters' swivel effect
    /// τ̄_d modelled or ignored.
    pub fn new(vehicle: Vehicle, dynamics: Dynamics, swivel: Swivel) -> Result<Self> {
        let swivel_disturbance = swivel == Swivel::Modelled;
        vehicle.validate()?;
        if dynamics == Dynamics::Kinematic
            && vehicle
                .trailers
                .iter()
                .any(|t| !t.layout.constrains_lateral_slip_at_n())
        {
            return Err(Error::invalid(
                "model.dynamics",
                "\"kinematic\"",
                "a four-casters-free trailer has no kinematic model (its yaw is a dynamic degree \
                 of freedom); use \"exact\" or \"paper\"",
            ));
        }
        let layout = StateLayout::new(&vehicle);
        let mut casters = [CasterSite::default(); MAX_CASTERS];
        let mut index = 0;
        for (t, trailer) in vehicle.trailers.iter().enumerate() {
            let c = &trailer.caster;
            for (kingpin_x, kingpin_y) in trailer.caster_positions() {
                casters[index] = CasterSite {
                    trailer: t,
                    kingpin_x,
                    kingpin_y,
                    mass: c.mass,
                    trail: c.trail,
                    inverse_trail: 1.0 / c.trail,
                    spin_mass: c.spin_inertia / (c.wheel_radius * c.wheel_radius),
                    yaw_mass: c.yaw_inertia / (c.trail * c.trail),
                    rolling_resistance: c.rolling_resistance,
                    rolling_resistance_coulomb: c.rolling_resistance_coulomb,
                    swivel_friction: c.swivel_friction,
                };
                index += 1;
            }
        }
        let robot = &vehicle.robot;
        let half_track = robot.wheel_separation / 2.0;
        let robot_body = RigidBody::lump(&[
            (robot.body_mass, robot.com_offset, 0.0, robot.body_inertia),
            (robot.wheel_mass, 0.0, half_track, robot.wheel_yaw_inertia),
            (robot.wheel_mass, 0.0, -half_track, robot.wheel_yaw_inertia),
        ]);
        let mut trailer_bodies = [RigidBody::default(); MAX_TRAILERS];
        for (body, trailer) in trailer_bodies.iter_mut().zip(&vehicle.trailers) {
            let mut parts = vec![(
                trailer.body_mass,
                trailer.com_offset,
                0.0,
                trailer.body_inertia,
            )];
            if trailer.layout.has_fixed_wheels() {
                let half = trailer.width / 2.0;
                for side in [1.0, -1.0] {
                    parts.push((
                        trailer.fixed_wheel_mass,
                        0.0,
                        side * half,
                        trailer.fixed_wheel_yaw_inertia,
                    ));
                }
            }
            // The kingpin point masses of M̄, n̄v (the exact extras come in ΔM, Δn).
            for (a, b) in trailer.caster_positions() {
                parts.push((trailer.caster.mass, a, b, 0.0));
            }
            *body = RigidBody::lump(&parts);
        }
        let mut model = Model {
            vehicle,
            layout,
            dynamics,
            swivel_disturbance,
            casters,
            robot_body,
            trailer_bodies,
            single: None,
        };
        model.single = single::SingleTrailer::of(&model);
        Ok(model)
    }

    /// The vehicle.
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// The state layout.
    pub fn layout(&self) -> &StateLayout {
        &self.layout
    }

    /// The dynamics variant.
    pub fn dynamics(&self) -> Dynamics {
        self.dynamics
    }

    /// Whether τ̄_d (the caster wheels' swivel effect) is modelled.
    pub fn swivel_disturbance(&self) -> bool {
        self.swivel_disturbance
    }

    /// Number of generalized speeds U (2, plus one per `four-casters-free` trailer).
    pub fn speed_count(&self) -> usize {
        self.layout.speeds
    }

    /// State derivative for state `[x_n, y_n, θ_n, θ_q, Ψ…, v_q, ω_q, (ω_n)]` (see
    /// [`crate::state`]); `input` is τ = [τ_left, τ_right] (N·m) for the paper and exact
    /// dynamics and the prescribed velocity [v_q, ω_q] for the kinematic variant (whose speed
    /// components then have zero derivative). No allocation; N ≥ layout length.
    pub fn state_derivative<const N: usize>(
        &self,
        state: &SVector<f64, N>,
        input: &Vector2<f64>,
    ) -> SVector<f64, N> {
        match self.layout.speeds {
            2 => match &self.single {
                Some(single) if Self::single_applies::<2>(single) => {
                    self.single_derivative::<2, N>(single, state, input)
                }
                _ => self.derivative::<2, N>(state, input),
            },
            3 => match &self.single {
                Some(single) if Self::single_applies::<3>(single) => {
                    self.single_derivative::<3, N>(single, state, input)
                }
                _ => self.derivative::<3, N>(state, input),
            },
            4 => self.derivative::<4, N>(state, input),
            5 => self.derivative::<5, N>(state, input),
            _ => self.derivative::<6, N>(state, input),
        }
    }

    fn derivative<const U: usize, const N: usize>(
        &self,
        state: &SVector<f64, N>,
        input: &Vector2<f64>,
    ) -> SVector<f64, N> {
        let eval = self.evaluate_chain::<U, N>(state, input);
        self.derivative_of(&eval, input)
    }

    /// The state derivative from an evaluation at the same state and input.
    #[inline]
    pub(crate) fn derivative_of<const U: usize, const N: usize>(
        &self,
        eval: &Evaluation<U>,
        input: &Vector2<f64>,
    ) -> SVector<f64, N> {
        let mut derivative = SVector::<f64, N>::zeros();
        let layout = &self.layout;
        derivative[X_N] = eval.trailer_velocity.x;
        derivative[Y_N] = eval.trailer_velocity.y;
        derivative[THETA_Q] = eval.speeds[1];
        for i in 0..layout.trailers {
            derivative[layout.theta_trailer(i)] = eval.yaw_rates[i];
        }
        derivative.as_mut_slice()[layout.first_psi..layout.first_psi + layout.casters]
            .copy_from_slice(&eval.psi_dot[..layout.casters]);
        if self.dynamics != Dynamics::Kinematic {
            let acceleration = self.acceleration(&eval.terms, input);
            derivative.as_mut_slice()[layout.first_speed..layout.first_speed + U]
                .copy_from_slice(acceleration.as_slice());
        }
        derivative
    }

    /// B̄ τ (eq 20): B̄ = (1/ρ_h) [[1, 1], [−w_q/2, w_q/2]], zero rows for the trailers' ω_n.
    fn generalized_input<const U: usize>(&self, torque: &Vector2<f64>) -> SVector<f64, U> {
        let robot = &self.vehicle.robot;
        let mut q = SVector::<f64, U>::zeros();
        q[0] = (torque[0] + torque[1]) / robot.wheel_radius;
        q[1] = robot.wheel_separation / 2.0 * (torque[1] - torque[0]) / robot.wheel_radius;
        q
    }

    /// v̇ = (M̄ + ΔM)⁻¹ (B̄τ + friction − n̄v − Δn) (eq 19); NaN unless the mass matrix is
    /// positive definite.
    #[inline]
    fn acceleration<const U: usize>(
        &self,
        terms: &DynamicTerms<U>,
        torque: &Vector2<f64>,
    ) -> SVector<f64, U> {
        let rhs =
            self.generalized_input::<U>(torque) + terms.friction - terms.bias - terms.swivel_bias;
        let mass = terms.mass + terms.swivel_mass;
        if U == 2 {
            // Cramer's rule, one division (a 2 × 2 Cholesky needs two square roots and four
            // dependent divisions); positive definite iff m₁₁ > 0 and det > 0 (Sylvester).
            let (a, b, d) = (mass[(0, 0)], mass[(0, 1)], mass[(1, 1)]);
            let det = a * d - b * b;
            let mut v = SVector::<f64, U>::repeat(f64::NAN);
            if a > 0.0 && det > 0.0 {
                let inverse = 1.0 / det;
                v[0] = (d * rhs[0] - b * rhs[1]) * inverse;
                v[1] = (a * rhs[1] - b * rhs[0]) * inverse;
            }
            return v;
        }
        match mass.cholesky() {
            Some(cholesky) => cholesky.solve(&rhs),
            None => SVector::repeat(f64::NAN),
        }
    }

    /// Kinematics and, unless kinematic, every dynamic term at one state: the one-trailer hot
    /// path where it applies, else the walk down the chain.
    #[inline]
    pub(crate) fn evaluate<const U: usize, const N: usize>(
        &self,
        state: &SVector<f64, N>,
        input: &Vector2<f64>,
    ) -> Evaluation<U> {
        match &self.single {
            Some(single) if Self::single_applies::<U>(single) => {
                self.single_evaluate::<U, N>(single, state, input)
            }
            _ => self.evaluate_chain::<U, N>(state, input),
        }
    }

    /// Kinematics of the whole chain and, unless kinematic, every dynamic term, in one pass
    /// down the chain (each sin/cos once).
    pub(crate) fn evaluate_chain<const U: usize, const N: usize>(
        &self,
        state: &SVector<f64, N>,
        input: &Vector2<f64>,
    ) -> Evaluation<U> {
        let layout = &self.layout;
        let mut speeds = SVector::<f64, U>::zeros();
        if self.dynamics == Dynamics::Kinematic {
            speeds[0] = input[0];
            speeds[1] = input[1];
        } else {
            speeds.copy_from_slice(&state.as_slice()[layout.first_speed..layout.first_speed + U]);
        }
        let dynamic = self.dynamics != Dynamics::Kinematic;
        // The frames of the whole chain (crate::chain), then every body's and caster's terms.
        let chain = chain_motion(&self.vehicle, layout, state, &speeds);
        let robot_position = chain.robot.position;
        let mut terms = DynamicTerms::zero();
        if dynamic {
            self.add_robot_bodies(&chain.robot, &speeds, &mut terms);
        }
        let mut yaw_rates = [0.0; MAX_TRAILERS];
        let mut psi_dot = [0.0; MAX_CASTERS];
        let trailer_velocity = chain.trailers[0].origin.velocity;
        let mut caster_index = 0;
        for (i, trailer) in self.vehicle.trailers.iter().enumerate() {
            let frame = &chain.trailers[i];
            yaw_rates[i] = frame.yaw_rate;
            if dynamic {
                self.add_trailer_bodies(i, trailer, frame, &mut terms);
            }
            let count = trailer.layout.caster_count();
            for j in caster_index..caster_index + count {
                psi_dot[j] = self.add_caster(
                    &self.casters[j],
                    frame,
                    sin_cos(state[layout.first_psi + j]),
                    dynamic,
                    &mut terms,
                );
            }
            caster_index += count;
        }
        Evaluation {
            speeds,
            robot_position,
            trailer_velocity,
            yaw_rates,
            psi_dot,
            terms,
        }
    }

    /// Swivel rate of one caster (eqs 11–13) and, if `dynamic`, its contributions to the terms.
    #[inline(always)]
    fn add_caster<const U: usize>(
        &self,
        site: &CasterSite,
        frame: &FrameMotion<U>,
        psi_sin_cos: (f64, f64),
        dynamic: bool,
        terms: &mut DynamicTerms<U>,
    ) -> f64 {
        let kingpin = frame.point(site.kingpin_x, site.kingpin_y);
        let (sin_psi, cos_psi) = psi_sin_cos;
        let heading = Vector2::new(cos_psi, sin_psi);
        let normal = Vector2::new(-sin_psi, cos_psi);
        // No lateral slip of the wheel centre c = k − d e_Ψ: Ψ̇ = (v_k · e_Ψ⊥)/d (eqs 11–13).
        let rolling_speed = kingpin.velocity.dot(&heading);
        let swivel_rate = kingpin.velocity.dot(&normal) / site.trail;
        if !dynamic {
            return swivel_rate;
        }
        // The kingpin point mass is in the trailer's lumped rigid body.
        let along = kingpin.jacobian.transpose() * heading; // g = J_kᵀ e_Ψ
        let across = kingpin.jacobian.transpose() * normal; // h = J_kᵀ e_Ψ⊥
        let kinematics = CasterKinematics {
            along,
            across,
            rolling_speed,
            swivel_rate,
            bias_along: kingpin.bias_acceleration.dot(&heading),
            bias_across: kingpin.bias_acceleration.dot(&normal),
        };
        let yaw_row = frame.yaw_jacobian.transpose();
        self.add_caster_terms(site, &kinematics, frame.yaw_rate, &yaw_row, true, terms);
        swivel_rate
    }

    /// A caster's τ̄_d (paper: eqs 21–23 corrected; exact: ΔM, Δn) and friction, from its
    /// kinematics and the trailer's yaw rate θ̇_n = j·u; `friction` false skips the friction
    /// terms (no caster friction anywhere). Shared by the chain walk and the one-trailer path.
    #[inline(always)]
    fn add_caster_terms<const U: usize>(
        &self,
        site: &CasterSite,
        caster: &CasterKinematics<U>,
        yaw_rate: f64,
        yaw_row: &SVector<f64, U>,
        friction: bool,
        terms: &mut DynamicTerms<U>,
    ) {
        let (along, across) = (&caster.along, &caster.across);
        let (rolling_speed, swivel_rate) = (caster.rolling_speed, caster.swivel_rate);
        let centripetal = site.trail * swivel_rate * swivel_rate; // d Ψ̇²
        if self.swivel_disturbance {
            if self.dynamics == Dynamics::Exact {
                let along_acceleration = caster.bias_along + centripetal;
                // Wheel centre moves along e_Ψ only: mass and spin inertia act along g, the yaw
                // inertia (Ψ̇ = h·u/d) across h; minus the kingpin point mass already in M̄, n̄v.
                let yaw_excess = site.yaw_mass - site.mass;
                terms.swivel_mass += along * along.transpose() * site.spin_mass
                    + across * across.transpose() * yaw_excess;
                terms.swivel_bias += along
                    * (site.mass * centripetal + site.spin_mass * along_acceleration)
                    + across
                        * (yaw_excess * caster.bias_across
                            - site.yaw_mass * swivel_rate * rolling_speed);
            } else {
                // Paper: m_cw c̈ = m_cw (k̈ + d Ψ̇² e_Ψ − d Ψ̈ e_Ψ⊥) with Ψ̈ neglected (eqs 21–23).
                terms.swivel_bias += along * (site.mass * centripetal);
            }
        }
        if !friction {
            return;
        }
        // Rolling resistance along the wheel heading, at the contact (velocity s e_Ψ).
        if site.rolling_resistance > 0.0 || site.rolling_resistance_coulomb > 0.0 {
            let resistance = site.rolling_resistance * rolling_speed
                + site.rolling_resistance_coulomb
                    * (rolling_speed / COULOMB_SMOOTHING_SPEED).tanh();
            terms.friction -= along * resistance;
        }
        // Kingpin friction on the swivel rate relative to the trailer.
        if site.swivel_friction > 0.0 {
            let relative_rate = swivel_rate - yaw_rate;
            let relative_row = across * site.inverse_trail - yaw_row;
            terms.friction -= relative_row * (site.swivel_friction * relative_rate);
        }
    }

    fn add_rigid_body<const U: usize>(
        body: &RigidBody,
        frame: &FrameMotion<U>,
        terms: &mut DynamicTerms<U>,
    ) {
        terms.add_point_mass(body.mass, &frame.point(body.com_x, body.com_y));
        terms.add_rotor(
            body.inertia,
            &frame.yaw_jacobian,
            frame.yaw_bias_acceleration,
        );
    }

    fn add_robot_bodies<const U: usize>(
        &self,
        frame: &FrameMotion<U>,
        speeds: &SVector<f64, U>,
        terms: &mut DynamicTerms<U>,
    ) {
        let robot = &self.vehicle.robot;
        Self::add_rigid_body(&self.robot_body, frame, terms);
        // Wheel spin rates (eq 27): φ̇ = (v_q ∓ ω_q w_q/2)/ρ_h. Constant rows (no bias); the two
        // wheels' cross terms cancel: 2I_h^y/ρ_h² on v_q, I_h^y w_q²/(2ρ_h²) on ω_q.
        let (rho, half_track) = (robot.wheel_radius, robot.wheel_separation / 2.0);
        terms.mass[(0, 0)] += 2.0 * robot.wheel_spin_inertia / (rho * rho);
        terms.mass[(1, 1)] +=
            2.0 * robot.wheel_spin_inertia * half_track * half_track / (rho * rho);
        if robot.wheel_friction > 0.0 {
            for side in [1.0, -1.0] {
                let mut row = RowSVector::<f64, U>::zeros();
                row[0] = 1.0 / rho;
                row[1] = -side * half_track / rho;
                let spin_rate = (row * speeds)[0];
                terms.friction -= row.transpose() * (robot.wheel_friction * spin_rate);
            }
        }
    }

    fn add_trailer_bodies<const U: usize>(
        &self,
        index: usize,
        trailer: &Trailer,
        frame: &FrameMotion<U>,
        terms: &mut DynamicTerms<U>,
    ) {
        Self::add_rigid_body(&self.trailer_bodies[index], frame, terms);
        if self.dynamics == Dynamics::Exact && trailer.layout.has_fixed_wheels() {
            let half_width = trailer.width / 2.0;
            for side in [1.0, -1.0] {
                // Spin rate (v_w · e_n)/ρ_w of each fixed wheel; its derivative with u̇ = 0.
                let wheel = frame.point(0.0, side * half_width);
                let radius = trailer.fixed_wheel_radius;
                let row = frame.heading.transpose() * wheel.jacobian / radius;
                let bias = (wheel.bias_acceleration.dot(&frame.heading)
                    + frame.yaw_rate * wheel.velocity.dot(&frame.normal))
                    / radius;
                terms.add_rotor(trailer.fixed_wheel_spin_inertia, &row, bias);
            }
        }
    }

    /// Checks a state's length against the layout.
    pub fn check_state_length(&self, len: usize) -> Result<()> {
        self.layout.check_length(len)
    }
}
