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

use crate::chain::{chain_motion, chain_positions, ChainGeometry, FrameMotion, PointMotion};
use crate::error::{Error, Result};
use crate::scalar::{zero_vector, Real};
use crate::state::{StateLayout, THETA_Q, X_N, Y_N};
use crate::vehicle::{Vehicle, MAX_TRAILERS};

mod analysis;
mod derivatives;
mod lanes;
mod parameters;
mod single;

pub use analysis::Terms;
pub use derivatives::Jacobians;
pub(crate) use derivatives::{input_seed, seeded, state_seed, with_dual_sizes, DualSizedCall};
pub(crate) use lanes::{Isa, LaneModel};
pub use parameters::{
    parameter_keys, parameter_value, parse_parameter, with_parameter_values, ParameterKey,
};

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
pub(crate) const MAX_CASTERS: usize = 4 * MAX_TRAILERS;

/// Per-caster constants, precomputed once (in the model's scalar P).
#[derive(Debug, Clone, Copy)]
struct CasterSite<P> {
    trailer: usize,
    kingpin_x: P,
    kingpin_y: P,
    mass: P,
    trail: P,
    /// 1 / d_cw, 1/m (a product where the hot path would divide).
    inverse_trail: P,
    /// I_cw^y / ρ_cw², kg.
    spin_mass: P,
    /// I_cw^z / d_cw², kg.
    yaw_mass: P,
    rolling_resistance: P,
    rolling_resistance_coulomb: P,
    swivel_friction: P,
}

impl<P: Real> Default for CasterSite<P> {
    fn default() -> Self {
        let zero = P::zero();
        CasterSite {
            trailer: 0,
            kingpin_x: zero,
            kingpin_y: zero,
            mass: zero,
            trail: zero,
            inverse_trail: zero,
            spin_mass: zero,
            yaw_mass: zero,
            rolling_resistance: zero,
            rolling_resistance_coulomb: zero,
            swivel_friction: zero,
        }
    }
}

/// The robot's drive constants (Sec. II, eqs 20, 27).
#[derive(Debug, Clone, Copy)]
struct DriveConstants<P> {
    /// ρ_h, m.
    wheel_radius: P,
    /// w_q / 2, m.
    half_track: P,
    /// I_h^y, kg·m².
    wheel_spin_inertia: P,
    /// Viscous friction of each driving wheel, N·m·s.
    wheel_friction: P,
}

/// A trailer's fixed wheels (exact model's spin terms): w_n / 2, ρ_w and I_w^y.
#[derive(Debug, Clone, Copy)]
struct FixedWheels<P> {
    half_width: P,
    radius: P,
    spin_inertia: P,
}

/// What a caster's terms need of its kinematics: g = J_kᵀ e_Ψ and h = J_kᵀ e_Ψ⊥ (U-vectors),
/// the rolling speed v_k · e_Ψ, Ψ̇ (eqs 11–13) and the kingpin's velocity-product acceleration
/// along e_Ψ and e_Ψ⊥.
struct CasterKinematics<const U: usize, S> {
    along: SVector<S, U>,
    across: SVector<S, U>,
    rolling_speed: S,
    swivel_rate: S,
    bias_along: S,
    bias_across: S,
}

/// A rigid body lumped from point masses and rotors fixed in one frame: mass, centre of mass
/// (x forward, y left of the frame origin) and yaw inertia about that centre. Kane's terms of the
/// lump equal the sum of its parts' (the parallel-axis theorem), at a fraction of the cost.
#[derive(Debug, Clone, Copy)]
struct RigidBody<P> {
    mass: P,
    com_x: P,
    com_y: P,
    inertia: P,
}

impl<P: Real> RigidBody<P> {
    /// Lumps parts (mass, x, y, own yaw inertia).
    fn lump(parts: &[(P, P, P, P)]) -> Self {
        let mass: P = parts.iter().map(|p| p.0).sum();
        let (mut com_x, mut com_y) = (P::zero(), P::zero());
        if mass.re() > 0.0 {
            com_x = parts.iter().map(|p| p.0 * p.1).sum::<P>() / mass;
            com_y = parts.iter().map(|p| p.0 * p.2).sum::<P>() / mass;
        }
        let inertia = parts
            .iter()
            .map(|&(m, x, y, own)| {
                let (dx, dy) = (x - com_x, y - com_y);
                own + m * (dx * dx + dy * dy)
            })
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
/// call. Immutable, `Send + Sync`. Its constants are in the scalar `P`: `f64`, or a
/// [`crate::scalar::Dual`] carrying derivatives with respect to vehicle parameters
/// ([`Model::with_parameters`]); the state it is evaluated at may be in either.
#[derive(Debug, Clone)]
pub struct Model<P: Real = f64> {
    vehicle: Vehicle,
    layout: StateLayout,
    dynamics: Dynamics,
    swivel_disturbance: bool,
    casters: [CasterSite<P>; MAX_CASTERS],
    /// Robot body and driving wheels as one rigid body (their yaw inertias included).
    robot_body: RigidBody<P>,
    /// Each trailer's body, fixed wheels and kingpin point masses as one rigid body.
    trailer_bodies: [RigidBody<P>; MAX_TRAILERS],
    /// The robot's wheel radius, half track, wheel spin inertia and friction.
    drive: DriveConstants<P>,
    /// r_qp and each trailer's hitch offset and r_pn.
    geometry: ChainGeometry<P>,
    /// Each trailer's fixed wheels, if it has them.
    fixed_wheels: [Option<FixedWheels<P>>; MAX_TRAILERS],
    /// Constants of the one-trailer hot path (`model/single.rs`), if it applies.
    single: Option<single::SingleTrailer<P>>,
}

/// The U-dimensional dynamic terms at one state (hot path).
#[derive(Debug, Clone, Copy)]
pub(crate) struct DynamicTerms<const U: usize, S: Real = f64> {
    pub mass: SMatrix<S, U, U>,
    pub bias: SVector<S, U>,
    pub swivel_mass: SMatrix<S, U, U>,
    pub swivel_bias: SVector<S, U>,
    pub friction: SVector<S, U>,
}

/// a bᵀ, entry (i, j) = a_i b_j: what nalgebra's `a * b.transpose()` gives (bit for bit in
/// f64), without the generic product's multiplications by one (a dual number's are full
/// products) and its calls.
#[inline(always)]
pub(crate) fn outer<const U: usize, S: Real>(
    a: &SVector<S, U>,
    b: &SVector<S, U>,
) -> SMatrix<S, U, U> {
    SMatrix::from_fn(|i, j| a[i] * b[j])
}

impl<const U: usize, S: Real> DynamicTerms<U, S> {
    #[inline(always)]
    fn zero() -> Self {
        DynamicTerms {
            mass: SMatrix::zeros(),
            bias: SVector::zeros(),
            swivel_mass: SMatrix::zeros(),
            swivel_bias: SVector::zeros(),
            friction: SVector::zeros(),
        }
    }

    fn add_point_mass(&mut self, mass: S, point: &PointMotion<U, S>) {
        let jt = point.jacobian.transpose();
        let (x_row, y_row) = (jt.column(0).into_owned(), jt.column(1).into_owned());
        self.mass += (outer(&x_row, &x_row) + outer(&y_row, &y_row)) * mass;
        self.bias += jt * point.bias_acceleration * mass;
    }

    fn add_rotor(&mut self, inertia: S, rate_jacobian: &RowSVector<S, U>, bias_acceleration: S) {
        let jt = rate_jacobian.transpose();
        self.mass += outer(&jt, &jt) * inertia;
        self.bias += jt * (inertia * bias_acceleration);
    }
}

/// Everything computed from one state: kinematics and (unless kinematic) dynamics.
pub(crate) struct Evaluation<const U: usize, S: Real = f64> {
    /// Generalized speeds used (the state's, or the prescribed ones for kinematic runs).
    pub speeds: SVector<S, U>,
    /// World position of q.
    pub robot_position: Vector2<S>,
    /// Velocity (ẋ_n, ẏ_n) of the first trailer's n.
    pub trailer_velocity: Vector2<S>,
    /// θ̇_n of each trailer.
    pub yaw_rates: [S; MAX_TRAILERS],
    /// Ψ̇ of each caster.
    pub psi_dot: [S; MAX_CASTERS],
    /// M̄, n̄v, ΔM, Δn and friction.
    pub terms: DynamicTerms<U, S>,
}

/// Names a vehicle parameter while a model is built: `(None, field)` for the robot's
/// `field`, `(Some(i), field)` for trailer i's (`"caster.trail"` for its casters').
pub(crate) type ParameterName = (Option<usize>, &'static str);

impl Model {
    /// A model of `vehicle` (validated here) with the given dynamics, the casters' swivel effect
    /// τ̄_d modelled or ignored.
    pub fn new(vehicle: Vehicle, dynamics: Dynamics, swivel: Swivel) -> Result<Self> {
        Self::build(vehicle, dynamics, swivel, &|_, value| value)
    }

    /// World positions of the trailers' axle midpoints n_i at `state` (the first is (x_n, y_n)
    /// of ξ, eq 2; the others follow from the hitches, Sec. II), first trailer first; past the
    /// layout's trailers, zero.
    pub(crate) fn trailer_positions<const U: usize, const N: usize>(
        &self,
        state: &SVector<f64, N>,
    ) -> [Vector2<f64>; MAX_TRAILERS] {
        self.body_positions(state).1
    }
}

impl<P: Real> Model<P> {
    /// World positions of the robot's q and of every trailer's n (zero past the last) at a
    /// state, from one walk down the chain's positions (eq 4; no allocation). In any scalar
    /// (in lanes: each lane's state).
    #[inline(always)]
    pub(crate) fn body_positions<const N: usize, S: Real + From<P>>(
        &self,
        state: &SVector<S, N>,
    ) -> (Vector2<S>, [Vector2<S>; MAX_TRAILERS]) {
        chain_positions(&self.geometry, &self.layout, state)
    }
}

impl<P: Real> Model<P> {
    /// The model with every vehicle parameter lifted into P by `lift(name, value)` (the
    /// identity for `f64`; dual seeds for [`Model::with_parameters`]).
    pub(crate) fn build(
        vehicle: Vehicle,
        dynamics: Dynamics,
        swivel: Swivel,
        lift: &dyn Fn(ParameterName, f64) -> P,
    ) -> Result<Self> {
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
        let two = P::from(2.0);
        let robot = &vehicle.robot;
        let r = |field: &'static str, value: f64| lift((None, field), value);
        let half_track = r("wheel_separation", robot.wheel_separation) / two;
        let drive = DriveConstants {
            wheel_radius: r("wheel_radius", robot.wheel_radius),
            half_track,
            wheel_spin_inertia: r("wheel_spin_inertia", robot.wheel_spin_inertia),
            wheel_friction: r("wheel_friction", robot.wheel_friction),
        };
        let (wheel_mass, wheel_yaw_inertia) = (
            r("wheel_mass", robot.wheel_mass),
            r("wheel_yaw_inertia", robot.wheel_yaw_inertia),
        );
        let robot_body = RigidBody::lump(&[
            (
                r("body_mass", robot.body_mass),
                r("com_offset", robot.com_offset),
                P::zero(),
                r("body_inertia", robot.body_inertia),
            ),
            (wheel_mass, P::zero(), half_track, wheel_yaw_inertia),
            (wheel_mass, P::zero(), -half_track, wheel_yaw_inertia),
        ]);
        let zero_body = RigidBody {
            mass: P::zero(),
            com_x: P::zero(),
            com_y: P::zero(),
            inertia: P::zero(),
        };
        let mut geometry = ChainGeometry {
            robot_hitch_offset: r("hitch_offset", robot.hitch_offset),
            hitch_offsets: [P::zero(); MAX_TRAILERS],
            hitch_to_axle: [P::zero(); MAX_TRAILERS],
        };
        let mut casters = [CasterSite::default(); MAX_CASTERS];
        let mut trailer_bodies = [zero_body; MAX_TRAILERS];
        let mut fixed_wheels = [None; MAX_TRAILERS];
        let mut index = 0;
        for (t, trailer) in vehicle.trailers.iter().enumerate() {
            let v = |field: &'static str, value: f64| lift((Some(t), field), value);
            geometry.hitch_offsets[t] = v("hitch_offset", trailer.hitch_offset);
            geometry.hitch_to_axle[t] = v("hitch_to_axle", trailer.hitch_to_axle);
            let c = &trailer.caster;
            let (mass, trail) = (v("caster.mass", c.mass), v("caster.trail", c.trail));
            let wheel_radius = v("caster.wheel_radius", c.wheel_radius);
            let spin_mass =
                v("caster.spin_inertia", c.spin_inertia) / (wheel_radius * wheel_radius);
            let yaw_mass = v("caster.yaw_inertia", c.yaw_inertia) / (trail * trail);
            let (rolling_resistance, rolling_resistance_coulomb, swivel_friction) = (
                v("caster.rolling_resistance", c.rolling_resistance),
                v(
                    "caster.rolling_resistance_coulomb",
                    c.rolling_resistance_coulomb,
                ),
                v("caster.swivel_friction", c.swivel_friction),
            );
            let (length, width) = (v("length", trailer.length), v("width", trailer.width));
            let half_width = width / two;
            let mut parts = vec![(
                v("body_mass", trailer.body_mass),
                v("com_offset", trailer.com_offset),
                P::zero(),
                v("body_inertia", trailer.body_inertia),
            )];
            if trailer.layout.has_fixed_wheels() {
                let (wheel_mass, wheel_yaw_inertia) = (
                    v("fixed_wheel_mass", trailer.fixed_wheel_mass),
                    v("fixed_wheel_yaw_inertia", trailer.fixed_wheel_yaw_inertia),
                );
                for side in [1.0, -1.0] {
                    parts.push((
                        wheel_mass,
                        P::zero(),
                        P::from(side) * half_width,
                        wheel_yaw_inertia,
                    ));
                }
                if dynamics == Dynamics::Exact {
                    fixed_wheels[t] = Some(FixedWheels {
                        half_width,
                        radius: v("fixed_wheel_radius", trailer.fixed_wheel_radius),
                        spin_inertia: v(
                            "fixed_wheel_spin_inertia",
                            trailer.fixed_wheel_spin_inertia,
                        ),
                    });
                }
            }
            for (kingpin_x, kingpin_y) in
                crate::vehicle::kingpin_positions(trailer.layout, length, width)
            {
                casters[index] = CasterSite {
                    trailer: t,
                    kingpin_x,
                    kingpin_y,
                    mass,
                    trail,
                    inverse_trail: P::one() / trail,
                    spin_mass,
                    yaw_mass,
                    rolling_resistance,
                    rolling_resistance_coulomb,
                    swivel_friction,
                };
                index += 1;
                // The kingpin point masses of M̄, n̄v (the exact extras come in ΔM, Δn).
                parts.push((mass, kingpin_x, kingpin_y, P::zero()));
            }
            trailer_bodies[t] = RigidBody::lump(&parts);
        }
        let mut model = Model {
            vehicle,
            layout,
            dynamics,
            swivel_disturbance,
            casters,
            robot_body,
            trailer_bodies,
            drive,
            geometry,
            fixed_wheels,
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

    /// State derivative ẋ = f(x, u) for state `[x_n, y_n, θ_n, θ_q, Ψ…, v_q, ω_q, (ω_n)]` (see
    /// [`crate::state`]; eqs 4, 11–13, 19); `input` is τ = [τ_left, τ_right] (N·m) for the paper
    /// and exact dynamics and the prescribed velocity [v_q, ω_q] for the kinematic variant (whose
    /// speed components then have zero derivative). In any scalar S the model's constants lift
    /// into (`f64`, or dual numbers for derivatives). No allocation; N ≥ layout length.
    pub fn state_derivative<const N: usize, S: Real + From<P>>(
        &self,
        state: &SVector<S, N>,
        input: &Vector2<S>,
    ) -> SVector<S, N> {
        self.state_derivative_inlined(state, input)
    }

    /// [`Model::state_derivative`], always inlined into its caller: a SIMD kernel compiled for
    /// a wider instruction set than the build's (`#[target_feature]`) calls it so that the
    /// model's code is compiled inside the kernel, with its instructions.
    #[inline(always)]
    pub(crate) fn state_derivative_inlined<const N: usize, S: Real + From<P>>(
        &self,
        state: &SVector<S, N>,
        input: &Vector2<S>,
    ) -> SVector<S, N> {
        match self.layout.speeds {
            2 => match &self.single {
                Some(single) if Self::single_applies::<2>(single) => {
                    self.single_derivative::<2, N, S>(single, state, input)
                }
                _ => self.derivative::<2, N, S>(state, input),
            },
            3 => match &self.single {
                Some(single) if Self::single_applies::<3>(single) => {
                    self.single_derivative::<3, N, S>(single, state, input)
                }
                _ => self.derivative::<3, N, S>(state, input),
            },
            4 => self.derivative::<4, N, S>(state, input),
            5 => self.derivative::<5, N, S>(state, input),
            _ => self.derivative::<6, N, S>(state, input),
        }
    }

    fn derivative<const U: usize, const N: usize, S: Real + From<P>>(
        &self,
        state: &SVector<S, N>,
        input: &Vector2<S>,
    ) -> SVector<S, N> {
        let eval = self.evaluate_chain::<U, N, S>(state, input);
        self.derivative_of(&eval, input)
    }

    /// The state derivative from an evaluation at the same state and input.
    #[inline]
    pub(crate) fn derivative_of<const U: usize, const N: usize, S: Real + From<P>>(
        &self,
        eval: &Evaluation<U, S>,
        input: &Vector2<S>,
    ) -> SVector<S, N> {
        let mut derivative = zero_vector::<S, N>();
        let layout = &self.layout;
        derivative[X_N] = eval.trailer_velocity.x;
        derivative[Y_N] = eval.trailer_velocity.y;
        derivative[THETA_Q] = eval.speeds[1];
        for i in 0..layout.trailers {
            derivative[layout.theta_trailer(i)] = eval.yaw_rates[i];
        }
        for j in 0..layout.casters {
            derivative[layout.first_psi + j] = eval.psi_dot[j];
        }
        if self.dynamics != Dynamics::Kinematic {
            let acceleration = self.acceleration(&eval.terms, input);
            derivative.as_mut_slice()[layout.first_speed..layout.first_speed + U]
                .copy_from_slice(acceleration.as_slice());
        }
        derivative
    }

    /// B̄ τ (eq 20): B̄ = (1/ρ_h) [[1, 1], [−w_q/2, w_q/2]], zero rows for the trailers' ω_n.
    /// Always inlined, so that the lane kernels compile it with their instruction sets.
    #[inline(always)]
    fn generalized_input<const U: usize, S: Real + From<P>>(
        &self,
        torque: &Vector2<S>,
    ) -> SVector<S, U> {
        let radius = S::from(self.drive.wheel_radius);
        let mut q = SVector::<S, U>::zeros();
        q[0] = (torque[0] + torque[1]) / radius;
        q[1] = S::from(self.drive.half_track) * (torque[1] - torque[0]) / radius;
        q
    }

    /// v̇ = (M̄ + ΔM)⁻¹ (B̄τ + friction − n̄v − Δn) (eq 19); NaN unless the mass matrix is
    /// positive definite.
    #[inline(always)]
    fn acceleration<const U: usize, S: Real + From<P>>(
        &self,
        terms: &DynamicTerms<U, S>,
        torque: &Vector2<S>,
    ) -> SVector<S, U> {
        let rhs = self.generalized_input::<U, S>(torque) + terms.friction
            - terms.bias
            - terms.swivel_bias;
        let mass = terms.mass + terms.swivel_mass;
        if U == 2 {
            // Cramer's rule, one division (a 2 × 2 Cholesky needs two square roots and four
            // dependent divisions); positive definite iff m₁₁ > 0 and det > 0 (Sylvester).
            let (a, b, d) = (mass[(0, 0)], mass[(0, 1)], mass[(1, 1)]);
            let det = a * d - b * b;
            let inverse = S::one() / det;
            let mut v = SVector::<S, U>::zeros();
            v[0] = ((d * rhs[0] - b * rhs[1]) * inverse).positive_or_nan(a, det);
            v[1] = ((a * rhs[1] - b * rhs[0]) * inverse).positive_or_nan(a, det);
            return v;
        }
        S::solve_spd(&mass, &rhs).unwrap_or_else(|| SVector::repeat(S::from(f64::NAN)))
    }

    /// Kinematics and, unless kinematic, every dynamic term at one state: the one-trailer hot
    /// path where it applies, else the walk down the chain.
    #[inline]
    pub(crate) fn evaluate<const U: usize, const N: usize, S: Real + From<P>>(
        &self,
        state: &SVector<S, N>,
        input: &Vector2<S>,
    ) -> Evaluation<U, S> {
        self.evaluate_inlined(state, input)
    }

    /// [`Model::evaluate`], always inlined into its caller (the one-trailer hot path too), like
    /// [`Model::state_derivative_inlined`]: for SIMD kernels compiled with AVX2.
    #[inline(always)]
    pub(crate) fn evaluate_inlined<const U: usize, const N: usize, S: Real + From<P>>(
        &self,
        state: &SVector<S, N>,
        input: &Vector2<S>,
    ) -> Evaluation<U, S> {
        match &self.single {
            Some(single) if Self::single_applies::<U>(single) => {
                self.single_evaluate::<U, N, S>(single, state, input)
            }
            _ => self.evaluate_chain::<U, N, S>(state, input),
        }
    }

    /// Kinematics of the whole chain and, unless kinematic, every dynamic term, in one pass
    /// down the chain (each sin/cos once).
    pub(crate) fn evaluate_chain<const U: usize, const N: usize, S: Real + From<P>>(
        &self,
        state: &SVector<S, N>,
        input: &Vector2<S>,
    ) -> Evaluation<U, S> {
        let layout = &self.layout;
        let mut speeds = SVector::<S, U>::zeros();
        if self.dynamics == Dynamics::Kinematic {
            speeds[0] = input[0];
            speeds[1] = input[1];
        } else {
            speeds.copy_from_slice(&state.as_slice()[layout.first_speed..layout.first_speed + U]);
        }
        let dynamic = self.dynamics != Dynamics::Kinematic;
        // The frames of the whole chain (crate::chain), then every body's and caster's terms.
        let chain = chain_motion(&self.geometry, layout, state, &speeds);
        let robot_position = chain.robot.position;
        let mut terms = DynamicTerms::zero();
        if dynamic {
            self.add_robot_bodies(&chain.robot, &speeds, &mut terms);
        }
        let mut yaw_rates = [S::zero(); MAX_TRAILERS];
        let mut psi_dot = [S::zero(); MAX_CASTERS];
        let trailer_velocity = chain.trailers[0].origin.velocity;
        let mut caster_index = 0;
        for (i, trailer) in self.vehicle.trailers.iter().enumerate() {
            let frame = &chain.trailers[i];
            yaw_rates[i] = frame.yaw_rate;
            if dynamic {
                self.add_trailer_bodies(i, frame, &mut terms);
            }
            let count = trailer.layout.caster_count();
            for j in caster_index..caster_index + count {
                psi_dot[j] = self.add_caster(
                    &self.casters[j],
                    frame,
                    state[layout.first_psi + j].sin_cos(),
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
    fn add_caster<const U: usize, S: Real + From<P>>(
        &self,
        site: &CasterSite<P>,
        frame: &FrameMotion<U, S>,
        psi_sin_cos: (S, S),
        dynamic: bool,
        terms: &mut DynamicTerms<U, S>,
    ) -> S {
        let kingpin = frame.point(S::from(site.kingpin_x), S::from(site.kingpin_y));
        let (sin_psi, cos_psi) = psi_sin_cos;
        let heading = Vector2::new(cos_psi, sin_psi);
        let normal = Vector2::new(-sin_psi, cos_psi);
        // No lateral slip of the wheel centre c = k − d e_Ψ: Ψ̇ = (v_k · e_Ψ⊥)/d (eqs 11–13).
        let rolling_speed = kingpin.velocity.dot(&heading);
        let swivel_rate = kingpin.velocity.dot(&normal) / S::from(site.trail);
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
    fn add_caster_terms<const U: usize, S: Real + From<P>>(
        &self,
        site: &CasterSite<P>,
        caster: &CasterKinematics<U, S>,
        yaw_rate: S,
        yaw_row: &SVector<S, U>,
        friction: bool,
        terms: &mut DynamicTerms<U, S>,
    ) {
        let (along, across) = (&caster.along, &caster.across);
        let (rolling_speed, swivel_rate) = (caster.rolling_speed, caster.swivel_rate);
        let centripetal = S::from(site.trail) * swivel_rate * swivel_rate; // d Ψ̇²
        let mass = S::from(site.mass);
        if self.swivel_disturbance {
            if self.dynamics == Dynamics::Exact {
                let along_acceleration = caster.bias_along + centripetal;
                // Wheel centre moves along e_Ψ only: mass and spin inertia act along g, the yaw
                // inertia (Ψ̇ = h·u/d) across h; minus the kingpin point mass already in M̄, n̄v.
                let (spin_mass, yaw_mass) = (S::from(site.spin_mass), S::from(site.yaw_mass));
                let yaw_excess = S::from(site.yaw_mass - site.mass);
                terms.swivel_mass +=
                    outer(along, along) * spin_mass + outer(across, across) * yaw_excess;
                terms.swivel_bias += along * (mass * centripetal + spin_mass * along_acceleration)
                    + across
                        * (yaw_excess * caster.bias_across
                            - yaw_mass * swivel_rate * rolling_speed);
            } else {
                // Paper: m_cw c̈ = m_cw (k̈ + d Ψ̇² e_Ψ − d Ψ̈ e_Ψ⊥) with Ψ̈ neglected (eqs 21–23).
                terms.swivel_bias += along * (mass * centripetal);
            }
        }
        if !friction {
            return;
        }
        // Rolling resistance along the wheel heading, at the contact (velocity s e_Ψ). A zero
        // coefficient is skipped unless it carries a derivative (P dual).
        if !site.rolling_resistance.is_zero() || !site.rolling_resistance_coulomb.is_zero() {
            let resistance = S::from(site.rolling_resistance) * rolling_speed
                + S::from(site.rolling_resistance_coulomb)
                    * (rolling_speed / S::from(COULOMB_SMOOTHING_SPEED)).tanh();
            terms.friction -= along * resistance;
        }
        // Kingpin friction on the swivel rate relative to the trailer.
        if !site.swivel_friction.is_zero() {
            let relative_rate = swivel_rate - yaw_rate;
            let relative_row = across * S::from(site.inverse_trail) - yaw_row;
            terms.friction -= relative_row * (S::from(site.swivel_friction) * relative_rate);
        }
    }

    fn add_rigid_body<const U: usize, S: Real + From<P>>(
        body: &RigidBody<P>,
        frame: &FrameMotion<U, S>,
        terms: &mut DynamicTerms<U, S>,
    ) {
        terms.add_point_mass(
            S::from(body.mass),
            &frame.point(S::from(body.com_x), S::from(body.com_y)),
        );
        terms.add_rotor(
            S::from(body.inertia),
            &frame.yaw_jacobian,
            frame.yaw_bias_acceleration,
        );
    }

    fn add_robot_bodies<const U: usize, S: Real + From<P>>(
        &self,
        frame: &FrameMotion<U, S>,
        speeds: &SVector<S, U>,
        terms: &mut DynamicTerms<U, S>,
    ) {
        let drive = &self.drive;
        Self::add_rigid_body(&self.robot_body, frame, terms);
        // Wheel spin rates (eq 27): φ̇ = (v_q ∓ ω_q w_q/2)/ρ_h. Constant rows (no bias); the two
        // wheels' cross terms cancel: 2I_h^y/ρ_h² on v_q, I_h^y w_q²/(2ρ_h²) on ω_q.
        let (rho, half_track) = (drive.wheel_radius, drive.half_track);
        let two = P::from(2.0);
        terms.mass[(0, 0)] += S::from(two * drive.wheel_spin_inertia / (rho * rho));
        terms.mass[(1, 1)] +=
            S::from(two * drive.wheel_spin_inertia * half_track * half_track / (rho * rho));
        if !drive.wheel_friction.is_zero() {
            for side in [1.0, -1.0] {
                let mut row = RowSVector::<S, U>::zeros();
                row[0] = S::from(P::one() / rho);
                row[1] = S::from(-P::from(side) * half_track / rho);
                let spin_rate = (row * speeds)[0];
                terms.friction -= row.transpose() * (S::from(drive.wheel_friction) * spin_rate);
            }
        }
    }

    fn add_trailer_bodies<const U: usize, S: Real + From<P>>(
        &self,
        index: usize,
        frame: &FrameMotion<U, S>,
        terms: &mut DynamicTerms<U, S>,
    ) {
        Self::add_rigid_body(&self.trailer_bodies[index], frame, terms);
        if let Some(wheels) = &self.fixed_wheels[index] {
            let half_width = S::from(wheels.half_width);
            for side in [1.0, -1.0] {
                // Spin rate (v_w · e_n)/ρ_w of each fixed wheel; its derivative with u̇ = 0.
                let wheel = frame.point(S::zero(), S::from(side) * half_width);
                let radius = S::from(wheels.radius);
                let row = frame.heading.transpose() * wheel.jacobian / radius;
                let bias = (wheel.bias_acceleration.dot(&frame.heading)
                    + frame.yaw_rate * wheel.velocity.dot(&frame.normal))
                    / radius;
                terms.add_rotor(S::from(wheels.spin_inertia), &row, bias);
            }
        }
    }

    /// Checks a state's length against the layout.
    pub fn check_state_length(&self, len: usize) -> Result<()> {
        self.layout.check_length(len)
    }
}
