//! The hot path for the common vehicle: one trailer, either with no lateral slip at its axle
//! point n (layouts `fixed-casters` and `four-casters`, eq 4, U = 2 speeds [v_q, ω_q]) or with
//! its yaw free (`four-casters-free`, U = 3, [v_q, ω_q, ω_n]).
//!
//! Kane's projection of [`super`] done by hand in the trailer basis (e_n, e_n⊥): every vector
//! below is a world vector written in that basis, so only the hitch angle φ = θ_q − θ_n and the
//! caster angles β_i = Ψ_i − θ_n enter (sin/cos of each once), n's Jacobian has a zero lateral
//! row under eq 4, and the robot's terms are constants. Same equations, same split into M̄, n̄v
//! (eqs 28, 30) and τ̄_d (eqs 21–23 corrected, or the exact ΔM, Δn) as the general chain walk,
//! which the tests below check it against for every variant, layout and friction setting.

use nalgebra::{Matrix2, SVector, Vector2};

use super::{outer, CasterKinematics, CasterSite, DynamicTerms, Dynamics, Evaluation, Model};
use crate::scalar::{zero_vector, Real};
use crate::state::{THETA_N, THETA_Q, X_N, Y_N};
use crate::vehicle::MAX_TRAILERS;

/// Constants of the one-trailer hot path, precomputed by [`Model::new`] (in the model's scalar).
#[derive(Debug, Clone, Copy)]
pub(super) struct SingleTrailer<P> {
    /// Robot side of M̄ (eq 28): lumped body, driving-wheel spin (eq 27); constant.
    robot_mass: Matrix2<P>,
    /// Robot lumped body: mass, centre of mass (x, y) from q in the robot frame.
    robot_body: (P, P, P),
    /// Driving-wheel viscous friction, diagonal in (v_q, ω_q): −(2/ρ_h², w_q²/(2ρ_h²)) c_h.
    wheel_friction: (P, P),
    /// r_qp, m.
    hitch_offset: P,
    /// r_pn, m.
    hitch_to_axle: P,
    /// 1 / r_pn, 1/m.
    inverse_hitch_to_axle: P,
    /// Trailer lumped body: mass, centre of mass (x, y) from n, yaw inertia about it.
    trailer_body: (P, P, P, P),
    /// Exact model's fixed-wheel spin: (lateral offset w_n/2, radius ρ_w, spin inertia), if any.
    fixed_wheels: Option<(P, P, P)>,
    /// Number of casters (2 or 4).
    casters: usize,
    /// Whether the trailer's yaw is free (`four-casters-free`, U = 3) rather than set by eq 4.
    free_yaw: bool,
    /// Whether any caster has rolling resistance or kingpin friction.
    caster_friction: bool,
}

/// Motion of a trailer-fixed point, trailer basis: rows of J = ∂v/∂u along e_n and e_n⊥,
/// velocity and velocity-product acceleration a⁰ = J̇u.
#[derive(Clone, Copy)]
struct Point<const U: usize, S> {
    along: SVector<S, U>,
    across: SVector<S, U>,
    velocity: Vector2<S>,
    bias: Vector2<S>,
}

/// Trailer frame motion, trailer basis: the origin n (with eq 4, FREE = false: it moves along
/// e_n only, its lateral row and velocity are zero) and the yaw rate θ̇_n = j·u.
#[derive(Clone, Copy)]
struct Frame<const U: usize, const FREE: bool, S> {
    /// Row of ∂v_n/∂u along e_n.
    along: SVector<S, U>,
    /// Row of ∂v_n/∂u along e_n⊥ (used only if FREE).
    across: SVector<S, U>,
    /// v_n (lateral component zero unless FREE).
    velocity: Vector2<S>,
    bias: Vector2<S>,
    yaw_rate: S,
    yaw_row: SVector<S, U>,
    yaw_bias: S,
}

impl<const U: usize, const FREE: bool, S: Real> Frame<U, FREE, S> {
    #[inline(always)]
    fn point(&self, x: S, y: S) -> Point<U, S> {
        let w = self.yaw_rate;
        let (across, lateral) = if FREE {
            (self.across + self.yaw_row * x, self.velocity.y + x * w)
        } else {
            (self.yaw_row * x, x * w)
        };
        Point {
            along: self.along - self.yaw_row * y,
            across,
            velocity: Vector2::new(self.velocity.x - y * w, lateral),
            bias: Vector2::new(
                self.bias.x - y * self.yaw_bias - x * w * w,
                self.bias.y + x * self.yaw_bias - y * w * w,
            ),
        }
    }
}

/// Every sin/cos of one stage, (sin, cos): the hitch angle φ = θ_q − θ_n, the heading θ_n and
/// the casters' β_i = Ψ_i − θ_n.
struct Angles<S> {
    phi: (S, S),
    heading: (S, S),
    beta: [(S, S); 4],
}

impl<S: Real> Angles<S> {
    #[inline(always)]
    fn of<const N: usize>(state: &SVector<S, N>, first_psi: usize, casters: usize) -> Self {
        let theta_n = state[THETA_N];
        let beta = |j: usize| state[first_psi + j] - theta_n;
        let phi = state[THETA_Q] - theta_n;
        if casters == 4 {
            let (s, c) = S::sin_cos_array([phi, theta_n, beta(0), beta(1), beta(2), beta(3)]);
            Angles {
                phi: (s[0], c[0]),
                heading: (s[1], c[1]),
                beta: [(s[2], c[2]), (s[3], c[3]), (s[4], c[4]), (s[5], c[5])],
            }
        } else {
            // Four angles: scalar calls measured faster than one packed call (44 against 48 ns
            // per right-hand side, 55 against 64 ns latency); six angles the other way round.
            let unused = (S::zero(), S::one());
            Angles {
                phi: phi.sin_cos(),
                heading: theta_n.sin_cos(),
                beta: [beta(0).sin_cos(), beta(1).sin_cos(), unused, unused],
            }
        }
    }
}

/// What the hot path computes at one state (trailer basis where a vector).
pub(super) struct SingleEvaluation<const U: usize, S: Real> {
    /// Velocity of n, m/s (trailer basis).
    velocity: Vector2<S>,
    /// θ̇_n, rad/s.
    yaw_rate: S,
    /// Ψ̇ of each caster.
    psi_dot: [S; 4],
    terms: DynamicTerms<U, S>,
}

impl<P: Real> SingleTrailer<P> {
    /// The constants for `model` if its vehicle is one trailer.
    pub(super) fn of(model: &Model<P>) -> Option<Self> {
        let [trailer] = model.vehicle.trailers.as_slice() else {
            return None;
        };
        let drive = &model.drive;
        let body = &model.robot_body;
        let (rho, half_track) = (drive.wheel_radius, drive.half_track);
        let two = P::from(2.0);
        let spin = drive.wheel_spin_inertia / (rho * rho);
        // m JᵀJ + I jᵀj of the lumped robot body, J = [[1, −y], [0, x]] in the robot basis.
        let robot_mass = Matrix2::new(
            body.mass + two * spin,
            -body.mass * body.com_y,
            -body.mass * body.com_y,
            body.mass * (body.com_x * body.com_x + body.com_y * body.com_y)
                + body.inertia
                + two * spin * half_track * half_track,
        );
        let t = &model.trailer_bodies[0];
        let fixed_wheels = model.fixed_wheels[0].map(|w| (w.half_width, w.radius, w.spin_inertia));
        let minus_two = P::from(-2.0);
        let site = &model.casters[0];
        Some(SingleTrailer {
            robot_mass,
            robot_body: (body.mass, body.com_x, body.com_y),
            wheel_friction: (
                minus_two * drive.wheel_friction / (rho * rho),
                minus_two * drive.wheel_friction * half_track * half_track / (rho * rho),
            ),
            hitch_offset: model.geometry.robot_hitch_offset,
            hitch_to_axle: model.geometry.hitch_to_axle[0],
            inverse_hitch_to_axle: P::one() / model.geometry.hitch_to_axle[0],
            trailer_body: (t.mass, t.com_x, t.com_y, t.inertia),
            fixed_wheels,
            casters: trailer.layout.caster_count(),
            free_yaw: !trailer.layout.constrains_lateral_slip_at_n(),
            caster_friction: !site.rolling_resistance.is_zero()
                || !site.rolling_resistance_coulomb.is_zero()
                || !site.swivel_friction.is_zero(),
        })
    }
}

/// m JᵀJ and m Jᵀa⁰ of a point mass (rows `along`, `across`).
#[inline(always)]
fn add_point_mass<const U: usize, S: Real>(
    terms: &mut DynamicTerms<U, S>,
    mass: S,
    p: &Point<U, S>,
) {
    terms.mass += (outer(&p.along, &p.along) + outer(&p.across, &p.across)) * mass;
    terms.bias += (p.along * p.bias.x + p.across * p.bias.y) * mass;
}

/// I jᵀj and I jᵀα⁰ of a rotor with rate row j.
#[inline(always)]
fn add_rotor<const U: usize, S: Real>(
    terms: &mut DynamicTerms<U, S>,
    inertia: S,
    row: &SVector<S, U>,
    bias: S,
) {
    terms.mass += outer(row, row) * inertia;
    terms.bias += row * (inertia * bias);
}

impl<P: Real> Model<P> {
    /// Kinematics (eqs 4, 11–13) and, unless kinematic, M̄, n̄v, ΔM, Δn and friction of the
    /// one-trailer vehicle at speeds u = [v_q, ω_q] (U = 2, eq 4) or [v_q, ω_q, ω_n] (U = 3,
    /// FREE: trailer yaw free), eq 19 terms in the trailer basis.
    #[inline(always)]
    fn single_evaluation<const U: usize, const FREE: bool, S: Real + From<P>>(
        &self,
        single: &SingleTrailer<P>,
        speeds: &SVector<S, U>,
        angles: &Angles<S>,
    ) -> SingleEvaluation<U, S> {
        let (v, w) = (speeds[0], speeds[1]);
        let (s, c) = angles.phi;
        let (r, length) = (S::from(single.hitch_offset), S::from(single.hitch_to_axle));
        let inverse_length = S::from(single.inverse_hitch_to_axle);
        // Hitch p = q − r_qp e_q: v_p = v e_q − r_qp ω e_q⊥, a⁰_p = vω e_q⊥ + r_qp ω² e_q.
        let mut hitch_along = SVector::<S, U>::zeros();
        let mut hitch_across = SVector::<S, U>::zeros();
        (hitch_along[0], hitch_along[1]) = (c, r * s);
        (hitch_across[0], hitch_across[1]) = (s, -r * c);
        let speed = c * v + r * s * w;
        let lateral = s * v - r * c * w;
        let hitch_bias = Vector2::new(-v * w * s + r * w * w * c, v * w * c + r * w * w * s);
        let frame = if FREE {
            // θ̇_n = ω_n: n = p − r_pn e_n moves with v_p − r_pn ω_n e_n⊥.
            let yaw_rate = speeds[2];
            let mut yaw_row = SVector::<S, U>::zeros();
            yaw_row[2] = S::one();
            Frame::<U, FREE, S> {
                along: hitch_along,
                across: hitch_across - yaw_row * length,
                velocity: Vector2::new(speed, lateral - length * yaw_rate),
                bias: Vector2::new(hitch_bias.x + length * yaw_rate * yaw_rate, hitch_bias.y),
                yaw_rate,
                yaw_row,
                yaw_bias: S::zero(),
            }
        } else {
            // Eq 4: no lateral slip at n, θ̇_n = (v_p · e_n⊥)/r_pn; n moves along e_n.
            let yaw_rate = lateral * inverse_length;
            Frame::<U, FREE, S> {
                along: hitch_along,
                across: SVector::zeros(),
                velocity: Vector2::new(speed, S::zero()),
                bias: Vector2::new(
                    hitch_bias.x + length * yaw_rate * yaw_rate,
                    yaw_rate * speed,
                ),
                yaw_rate,
                yaw_row: hitch_across * inverse_length,
                yaw_bias: (hitch_bias.y - yaw_rate * speed) * inverse_length,
            }
        };
        let yaw_rate = frame.yaw_rate;
        let dynamic = self.dynamics != Dynamics::Kinematic;
        let mut terms = DynamicTerms::<U, S>::zero();
        if dynamic {
            // Robot: constant M̄ part; m Jᵀa⁰ with a⁰ = (−ω² x, vω − ω² y) in the robot basis.
            let (m, x, y) = single.robot_body;
            let (m, x, y) = (S::from(m), S::from(x), S::from(y));
            let ax = -w * w * x;
            let ay = v * w - w * w * y;
            terms
                .mass
                .fixed_view_mut::<2, 2>(0, 0)
                .copy_from(&single.robot_mass.map(S::from));
            (terms.bias[0], terms.bias[1]) = (m * ax, m * (x * ay - y * ax));
            terms.friction[0] = S::from(single.wheel_friction.0) * v;
            terms.friction[1] = S::from(single.wheel_friction.1) * w;
            let (m, x, y, inertia) = single.trailer_body;
            add_point_mass(&mut terms, S::from(m), &frame.point(S::from(x), S::from(y)));
            add_rotor(&mut terms, S::from(inertia), &frame.yaw_row, frame.yaw_bias);
            if let Some((half_width, radius, spin_inertia)) = single.fixed_wheels {
                let radius = S::from(radius);
                for side in [1.0, -1.0] {
                    // Spin rate (v_w · e_n)/ρ_w; its derivative with u̇ = 0.
                    let wheel = frame.point(S::zero(), S::from(P::from(side) * half_width));
                    let row = wheel.along / radius;
                    let bias = (wheel.bias.x + yaw_rate * wheel.velocity.y) / radius;
                    add_rotor(&mut terms, S::from(spin_inertia), &row, bias);
                }
            }
        }
        let mut psi_dot = [S::zero(); 4];
        for (j, rate) in psi_dot.iter_mut().enumerate().take(single.casters) {
            let beta = angles.beta[j];
            *rate = self.single_caster(
                &self.casters[j],
                &frame,
                beta,
                dynamic,
                single.caster_friction,
                &mut terms,
            );
        }
        SingleEvaluation {
            velocity: frame.velocity,
            yaw_rate,
            psi_dot,
            terms,
        }
    }

    /// Swivel rate of one caster (eqs 11–13) and its terms, trailer basis; β = Ψ − θ_n.
    #[inline(always)]
    fn single_caster<const U: usize, const FREE: bool, S: Real + From<P>>(
        &self,
        site: &CasterSite<P>,
        frame: &Frame<U, FREE, S>,
        beta: (S, S),
        dynamic: bool,
        friction: bool,
        terms: &mut DynamicTerms<U, S>,
    ) -> S {
        let kingpin = frame.point(S::from(site.kingpin_x), S::from(site.kingpin_y));
        let (sin_beta, cos_beta) = beta;
        let heading = Vector2::new(cos_beta, sin_beta);
        let normal = Vector2::new(-sin_beta, cos_beta);
        let rolling_speed = kingpin.velocity.dot(&heading);
        let swivel_rate = kingpin.velocity.dot(&normal) * S::from(site.inverse_trail);
        if !dynamic {
            return swivel_rate;
        }
        let kinematics = CasterKinematics {
            along: kingpin.along * cos_beta + kingpin.across * sin_beta, // g = J_kᵀ e_Ψ
            across: kingpin.across * cos_beta - kingpin.along * sin_beta, // h = J_kᵀ e_Ψ⊥
            rolling_speed,
            swivel_rate,
            bias_along: kingpin.bias.dot(&heading),
            bias_across: kingpin.bias.dot(&normal),
        };
        self.add_caster_terms(
            site,
            &kinematics,
            frame.yaw_rate,
            &frame.yaw_row,
            friction,
            terms,
        );
        swivel_rate
    }

    /// The speeds the state or, for kinematic runs, the input prescribes.
    #[inline(always)]
    fn single_speeds<const U: usize, const N: usize, S: Real>(
        &self,
        state: &SVector<S, N>,
        input: &Vector2<S>,
    ) -> SVector<S, U> {
        let mut speeds = SVector::<S, U>::zeros();
        if self.dynamics == Dynamics::Kinematic {
            (speeds[0], speeds[1]) = (input.x, input.y);
        } else {
            let first = self.layout.first_speed;
            for k in 0..U {
                speeds[k] = state[first + k];
            }
        }
        speeds
    }

    /// Kinematics and terms on the hot path, with FREE (trailer yaw free) = U == 3.
    #[inline(always)]
    fn single_terms<const U: usize, S: Real + From<P>>(
        &self,
        single: &SingleTrailer<P>,
        speeds: &SVector<S, U>,
        angles: &Angles<S>,
    ) -> SingleEvaluation<U, S> {
        if U == 3 {
            self.single_evaluation::<U, true, S>(single, speeds, angles)
        } else {
            self.single_evaluation::<U, false, S>(single, speeds, angles)
        }
    }

    /// [`Model::state_derivative`] on the one-trailer hot path (U = 2 + free trailer yaw).
    /// Always inlined: into `state_derivative` as before, and into the AVX2 rollout kernel.
    #[inline(always)]
    pub(super) fn single_derivative<const U: usize, const N: usize, S: Real + From<P>>(
        &self,
        single: &SingleTrailer<P>,
        state: &SVector<S, N>,
        input: &Vector2<S>,
    ) -> SVector<S, N> {
        let speeds = self.single_speeds::<U, N, S>(state, input);
        let angles = Angles::of(state, self.layout.first_psi, single.casters);
        let eval = self.single_terms(single, &speeds, &angles);
        let layout = &self.layout;
        let mut derivative = zero_vector::<S, N>();
        (derivative[X_N], derivative[Y_N]) = world(&eval.velocity, angles.heading, U == 3);
        derivative[THETA_N] = eval.yaw_rate;
        derivative[THETA_Q] = speeds[1];
        for j in 0..single.casters {
            derivative[layout.first_psi + j] = eval.psi_dot[j];
        }
        if self.dynamics != Dynamics::Kinematic {
            let acceleration = self.acceleration::<U, S>(&eval.terms, input);
            for k in 0..U {
                derivative[layout.first_speed + k] = acceleration[k];
            }
        }
        derivative
    }

    /// [`Model::evaluate`] on the one-trailer hot path (world position of q and velocity of n
    /// rotated out of the trailer basis). Always inlined: into `evaluate` as before, and into
    /// the AVX2 MPPI kernel.
    #[inline(always)]
    pub(super) fn single_evaluate<const U: usize, const N: usize, S: Real + From<P>>(
        &self,
        single: &SingleTrailer<P>,
        state: &SVector<S, N>,
        input: &Vector2<S>,
    ) -> Evaluation<U, S> {
        let speeds = self.single_speeds::<U, N, S>(state, input);
        let angles = Angles::of(state, self.layout.first_psi, single.casters);
        let eval = self.single_terms(single, &speeds, &angles);
        let (sin_n, cos_n) = angles.heading;
        // e_q = cos φ e_n + sin φ e_n⊥; q = n + r_pn e_n + r_qp e_q.
        let (sin_phi, cos_phi) = angles.phi;
        let (sin_q, cos_q) = (
            sin_n * cos_phi + cos_n * sin_phi,
            cos_n * cos_phi - sin_n * sin_phi,
        );
        let (r_pn, r_qp) = (S::from(single.hitch_to_axle), S::from(single.hitch_offset));
        let robot_position = Vector2::new(
            state[X_N] + r_pn * cos_n + r_qp * cos_q,
            state[Y_N] + r_pn * sin_n + r_qp * sin_q,
        );
        let mut yaw_rates = [S::zero(); MAX_TRAILERS];
        yaw_rates[0] = eval.yaw_rate;
        let mut psi_dot = [S::zero(); super::MAX_CASTERS];
        psi_dot[..4].copy_from_slice(&eval.psi_dot);
        let (x, y) = world(&eval.velocity, angles.heading, U == 3);
        Evaluation {
            speeds,
            robot_position,
            trailer_velocity: Vector2::new(x, y),
            yaw_rates,
            psi_dot,
            terms: eval.terms,
        }
    }

    /// Whether the hot path applies to evaluations with U speeds.
    #[inline(always)]
    pub(super) fn single_applies<const U: usize>(single: &SingleTrailer<P>) -> bool {
        U == 2 + single.free_yaw as usize
    }
}

/// World components of a trailer-basis vector (its lateral part is zero unless `lateral`).
#[inline(always)]
fn world<S: Real>(v: &Vector2<S>, heading: (S, S), lateral: bool) -> (S, S) {
    let (sin_n, cos_n) = heading;
    if lateral {
        (v.x * cos_n - v.y * sin_n, v.x * sin_n + v.y * cos_n)
    } else {
        (v.x * cos_n, v.x * sin_n)
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector2;

    use crate::state::State;
    use crate::vehicle::{Layout, Vehicle};
    use crate::{Dynamics, Model};

    /// Deterministic pseudo-random numbers in [lo, hi).
    struct Lcg(u64);
    impl Lcg {
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
        }
    }

    fn vehicle(layout: Layout, rng: &mut Lcg, friction: bool) -> Vehicle {
        let mut v = Vehicle::paper(layout);
        let r = &mut v.robot;
        r.hitch_offset = rng.uniform(0.1, 0.8);
        r.com_offset = rng.uniform(-0.2, 0.2);
        r.body_mass = rng.uniform(5.0, 40.0);
        r.wheel_spin_inertia = rng.uniform(0.0, 0.05);
        let t = &mut v.trailers[0];
        t.hitch_to_axle = rng.uniform(0.3, 1.2);
        t.com_offset = rng.uniform(-0.3, 0.6);
        t.body_mass = rng.uniform(5.0, 60.0);
        t.caster.mass = rng.uniform(0.1, 3.0);
        t.caster.trail = rng.uniform(0.02, 0.1);
        if friction {
            r.wheel_friction = 0.3;
            t.caster.rolling_resistance = 2.0;
            t.caster.rolling_resistance_coulomb = 0.5;
            t.caster.swivel_friction = 0.05;
        }
        v
    }

    /// Largest relative difference between the hot path and the general chain walk (state
    /// derivative and every evaluated term) at U speeds.
    fn difference<const U: usize>(
        model: &Model,
        single: &super::SingleTrailer<f64>,
        y: &State,
        input: &Vector2<f64>,
    ) -> f64 {
        const N: usize = crate::STATE_CAPACITY;
        let fast = model.single_derivative::<U, N, f64>(single, y, input);
        let general = model.derivative::<U, N, f64>(y, input);
        let mut worst = (fast - general).amax() / general.amax().max(1.0);
        let a = model.single_evaluate::<U, N, f64>(single, y, input);
        let b = model.evaluate_chain::<U, N, f64>(y, input);
        let t = (&a.terms, &b.terms);
        let differences = [
            (t.0.mass - t.1.mass).amax() / t.1.mass.amax().max(1.0),
            (t.0.bias - t.1.bias).amax() / t.1.bias.amax().max(1.0),
            (t.0.swivel_mass - t.1.swivel_mass).amax(),
            (t.0.swivel_bias - t.1.swivel_bias).amax() / t.1.swivel_bias.amax().max(1.0),
            (t.0.friction - t.1.friction).amax(),
            (a.robot_position - b.robot_position).amax(),
            (a.trailer_velocity - b.trailer_velocity).amax(),
            (a.yaw_rates[0] - b.yaw_rates[0]).abs(),
            (a.speeds - b.speeds).amax(),
        ];
        for d in differences {
            worst = worst.max(d);
        }
        for j in 0..model.layout().casters {
            let scale = b.psi_dot[j].abs().max(1.0);
            worst = worst.max((a.psi_dot[j] - b.psi_dot[j]).abs() / scale);
        }
        worst
    }

    /// The hot path equals the general chain walk for each variant, layout (free trailer yaw
    /// included), swivel switch and friction setting, at random vehicles and states.
    #[test]
    fn one_trailer_path_matches_the_general_chain_walk() {
        let mut rng = Lcg(7);
        let mut worst: f64 = 0.0;
        let mut cases = 0;
        for layout in [
            Layout::FixedCasters,
            Layout::FourCasters,
            Layout::FourCastersFree,
        ] {
            for dynamics in [Dynamics::Paper, Dynamics::Exact, Dynamics::Kinematic] {
                if dynamics == Dynamics::Kinematic && layout == Layout::FourCastersFree {
                    continue; // no kinematic model (Model::new refuses it)
                }
                for swivel in [true, false] {
                    for friction in [false, true] {
                        for _ in 0..40 {
                            let vehicle = vehicle(layout, &mut rng, friction);
                            let model =
                                Model::new(vehicle, dynamics, swivel.into()).expect("model");
                            let single = model.single.expect("one-trailer path");
                            let mut y = State::zeros();
                            for k in 0..model.layout().len() {
                                y[k] = rng.uniform(-3.0, 3.0);
                            }
                            let input =
                                Vector2::new(rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0));
                            let d = match model.speed_count() {
                                2 => difference::<2>(&model, &single, &y, &input),
                                _ => difference::<3>(&model, &single, &y, &input),
                            };
                            worst = worst.max(d);
                            cases += 1;
                        }
                    }
                }
            }
        }
        assert_eq!(cases, 1280);
        assert!(worst < 1e-12, "largest relative difference {worst:e}");
    }
}
