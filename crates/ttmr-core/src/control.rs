//! Controllers: open-loop torque and velocity schedules, Kanayama tracking of the robot or the
//! trailer, command saturation, and the inner loops that turn (v_c, ω_c) into wheel torques.

use nalgebra::{SVector, Vector2};
use serde::{Deserialize, Serialize};

use crate::chain::ChainGeometry;
use crate::kanayama::{kanayama, tracking_error, KanayamaGains, TrackingError};
use crate::kinematics::robot_velocity_for_trailer;
use crate::model::DynamicTerms;
use crate::reference::ReferenceSample;
use crate::reversing::{cascade, lqr, lqr_design, CascadeGains, ChainPoses, LqrDesign, LqrWeights};
use crate::scalar::Real;
use crate::vehicle::{Robot, Vehicle, MAX_TRAILERS};

/// Which body Kanayama tracks (`control.track`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Track {
    /// The robot's q and θ_q.
    #[default]
    Robot,
    /// The (first) trailer's n and θ_n; the robot command inverts eq (4).
    Trailer,
}

/// Inner loop from commanded (v_c, ω_c) to wheel torques (`control.inner`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum InnerLoop {
    /// Inverse dynamics that reaches the command in one control period (full τ̄_d compensation).
    #[default]
    Ideal,
    /// PI on each wheel's speed.
    Pi,
    /// Computed torque: M̄ (bandwidth (v_c − v)) + n̄v (+ τ̄_d if `compensate_swivel`).
    ComputedTorque,
}

/// Saturation of the velocity command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// |v_c| ≤ this, m/s.
    pub max_speed: f64,
    /// |ω_c| ≤ this, rad/s.
    pub max_yaw_rate: f64,
    /// |φ̇_c| ≤ this for each wheel, rad/s (both commands scaled together).
    pub max_wheel_speed: f64,
}

impl Default for Limits {
    /// The limits of a scenario whose `[control]` sets none (docs/scenario.md).
    fn default() -> Self {
        Limits {
            max_speed: 1.5,
            max_yaw_rate: 3.0,
            max_wheel_speed: 20.0,
        }
    }
}

impl Limits {
    /// Clamps v and ω, then scales both so no wheel exceeds its speed limit (keeps the
    /// curvature).
    /// In any scalar (dual numbers: the derivative of the saturated command; lanes of MPPI
    /// samples: each lane its own saturation). Always inlined, so that the MPPI lane kernels
    /// compile it with their instruction set.
    #[inline(always)]
    pub fn apply<S: Real>(
        &self,
        command: Vector2<S>,
        wheel_radius: f64,
        wheel_separation: f64,
    ) -> Vector2<S> {
        let c = Vector2::new(
            command[0].clamp_to(-self.max_speed, self.max_speed),
            command[1].clamp_to(-self.max_yaw_rate, self.max_yaw_rate),
        );
        let fastest =
            (c[0].abs() + c[1].abs() * S::from(wheel_separation / 2.0)) / S::from(wheel_radius);
        let factor = S::from(self.max_wheel_speed) / fastest;
        c.map(|value| fastest.above_or(self.max_wheel_speed, value * factor, value))
    }
}

impl Limits {
    /// Scales v and ω by one factor λ ≤ 1 so that every limit holds. The chain's kinematics
    /// (eq 4) is linear in (v_q, ω_q), so a scaled command moves every body along the same path,
    /// only slower, and every hitch angle's rate keeps its sign: the saturation of the reversing
    /// controllers, whose hitch loops a clamp of ω alone would break.
    pub fn scale<S: Real>(
        &self,
        command: Vector2<S>,
        wheel_radius: f64,
        wheel_separation: f64,
    ) -> Vector2<S> {
        let (v, omega) = (command[0].abs(), command[1].abs());
        let fastest = (v + omega * S::from(wheel_separation / 2.0)) / S::from(wheel_radius);
        let mut factor = S::one();
        for (value, limit) in [
            (v, self.max_speed),
            (omega, self.max_yaw_rate),
            (fastest, self.max_wheel_speed),
        ] {
            if value.re() * factor.re() > limit {
                factor = S::from(limit) / value;
            }
        }
        command * factor
    }
}

/// Inner-loop settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InnerSettings {
    /// Which inner loop.
    pub kind: InnerLoop,
    /// Computed-torque bandwidth, 1/s.
    pub bandwidth: f64,
    /// Whether computed torque cancels τ̄_d too.
    pub compensate_swivel: bool,
    /// PI proportional gain, N·m·s/rad.
    pub kp: f64,
    /// PI integral gain, N·m/rad.
    pub ki: f64,
    /// |τ_i| ≤ this, N·m.
    pub max_torque: f64,
}

impl Default for InnerSettings {
    /// The inner loop of a scenario whose `[control]` sets none (docs/scenario.md): ideal, with
    /// the computed-torque and PI gains it would use if switched, |τ_i| ≤ 30 N·m.
    fn default() -> Self {
        InnerSettings {
            kind: InnerLoop::Ideal,
            bandwidth: 20.0,
            compensate_swivel: true,
            kp: 10.0,
            ki: 100.0,
            max_torque: 30.0,
        }
    }
}

/// A piecewise-constant schedule of 2-vectors: value i holds until `until[i]`, zero after.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// End times, s, increasing.
    pub until: Vec<f64>,
    /// Values.
    pub values: Vec<Vector2<f64>>,
}

impl Schedule {
    /// The value at t (zero past the end).
    pub fn at(&self, t: f64) -> Vector2<f64> {
        let i = self.until.partition_point(|&u| u <= t);
        self.values.get(i).copied().unwrap_or_else(Vector2::zeros)
    }

    /// End of the last piece, s.
    pub fn end(&self) -> f64 {
        self.until.last().copied().unwrap_or(0.0)
    }
}

/// What produces the velocity command.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Open-loop torques.
    Torque(Schedule),
    /// Open-loop velocities.
    Velocity(Schedule),
    /// Kanayama tracking.
    Kanayama {
        /// Gains.
        gains: KanayamaGains,
        /// Tracked body.
        track: Track,
    },
    /// The hitch-angle cascade along the last trailer's path ([`crate::reversing::cascade`]).
    HitchCascade(CascadeGains),
    /// LQR on the chain linearized about the last trailer's reference, its gain designed at
    /// every tick for the reference's (v_r, ω_r) ([`crate::reversing::lqr`]).
    Lqr {
        /// Weights and hitch limit.
        weights: LqrWeights,
        /// Whether the reference is driven backwards (the direction a standing reference is
        /// linearized in).
        reverse: bool,
    },
    /// The velocity command (v_q, ω_q) of a planner that runs between ticks
    /// ([`crate::mppi::Planner`]), held until the planner sets the next; saturated like any
    /// command, the tracking error that of the last trailer's n.
    Planned(Vector2<f64>),
}

impl Command {
    /// Whether the command tracks the last trailer's n (the reversing controllers).
    pub fn tracks_last_trailer(&self) -> bool {
        matches!(
            self,
            Command::HitchCascade(_) | Command::Lqr { .. } | Command::Planned(_)
        )
    }
}

/// A controller: command source, saturation and inner loop, with its internal state (the PI
/// integrators) in the scalar S (dual numbers: their sensitivities; `f64` by default).
#[derive(Debug, Clone, PartialEq)]
pub struct Controller<S = f64> {
    /// Command source.
    pub command: Command,
    /// Saturation.
    pub limits: Limits,
    /// Inner loop.
    pub inner: InnerSettings,
    /// Control period, s.
    pub period: f64,
    /// PI integrator state ∫(φ̇_c − φ̇) dt per wheel, rad.
    pub integral: Vector2<S>,
    /// Wheel radius and separation the controller believes in (may differ from the plant's).
    pub model_wheel_radius: f64,
    /// w_q as the controller knows it.
    pub model_wheel_separation: f64,
    /// The last LQR design and the reference (v_r, ω_r) it is for (designed again when they
    /// change).
    pub(crate) lqr_design: Option<((f64, f64), LqrDesign)>,
}

/// Pose of the tracked body for Kanayama.
#[derive(Debug, Clone, Copy)]
pub struct TrackedPoses<S = f64> {
    /// (x_q, y_q, θ_q).
    pub robot: [S; 3],
    /// (x_n, y_n, θ_n) of the first trailer.
    pub trailer: [S; 3],
    /// θ_n of every trailer, first first (zero past the last).
    pub headings: [S; MAX_TRAILERS],
}

impl Controller {
    /// A controller with its memory at zero: `command` saturated by `limits`, through `inner`
    /// every `period` seconds, with the wheel geometry of `robot` as the controller believes it.
    pub fn new(
        command: Command,
        limits: Limits,
        inner: InnerSettings,
        period: f64,
        robot: &Robot,
    ) -> Self {
        Controller {
            command,
            limits,
            inner,
            period,
            integral: Vector2::zeros(),
            model_wheel_radius: robot.wheel_radius,
            model_wheel_separation: robot.wheel_separation,
            lqr_design: None,
        }
    }

    /// The same controller with its memory in the scalar S (derivatives zero).
    pub fn lift<S: Real>(&self) -> Controller<S> {
        Controller {
            command: self.command.clone(),
            limits: self.limits,
            inner: self.inner,
            period: self.period,
            integral: self.integral.map(S::from),
            model_wheel_radius: self.model_wheel_radius,
            model_wheel_separation: self.model_wheel_separation,
            lqr_design: self.lqr_design,
        }
    }
}

impl<C: Real> Controller<C> {
    /// The command saturated by the limits with the controller's wheel geometry.
    #[inline(always)]
    pub fn saturate<S: Real>(&self, command: Vector2<S>) -> Vector2<S> {
        self.limits.apply(
            command,
            self.model_wheel_radius,
            self.model_wheel_separation,
        )
    }

    /// The velocity command (v_c, ω_c) at time t, saturated, and the tracking error; `None` for
    /// a torque schedule.
    pub fn velocity_command<S: Real>(
        &mut self,
        t: f64,
        reference: Option<&ReferenceSample>,
        poses: &TrackedPoses<S>,
        vehicle: &Vehicle,
    ) -> Option<(Vector2<S>, TrackingError<S>)> {
        let nan = S::from(f64::NAN);
        let nan_error = TrackingError {
            x: nan,
            y: nan,
            theta: nan,
        };
        let raw = match &self.command {
            Command::Torque(_) => return None,
            Command::Velocity(schedule) => (schedule.at(t).map(S::from), nan_error),
            Command::Kanayama { gains, track } => {
                let reference = reference?;
                match track {
                    Track::Robot => {
                        let [x, y, theta] = poses.robot;
                        let error = tracking_error(x, y, theta, reference);
                        (kanayama(gains, &error, reference), error)
                    }
                    Track::Trailer => {
                        let [x, y, theta] = poses.trailer;
                        let error = tracking_error(x, y, theta, reference);
                        let trailer_command = kanayama(gains, &error, reference);
                        let hitch_angle = poses.trailer[2] - poses.robot[2];
                        let trailer = &vehicle.trailers[0];
                        let command = robot_velocity_for_trailer(
                            trailer_command,
                            hitch_angle,
                            vehicle.robot.hitch_offset,
                            trailer.hitch_to_axle,
                        );
                        (command, error)
                    }
                }
            }
            Command::HitchCascade(gains) => {
                let reference = reference?;
                cascade(gains, reference, &self.chain_poses(poses, vehicle))
            }
            Command::Lqr { weights, reverse } => {
                let reference = reference?;
                let key = (reference.speed, reference.yaw_rate);
                if self.lqr_design.map(|(k, _)| k) != Some(key) {
                    self.lqr_design = lqr_design(weights, key, *reverse, vehicle, self.period)
                        .map(|design| (key, design));
                }
                let design = self.lqr_design.as_ref().map(|(_, design)| design);
                lqr(design, reference, &self.chain_poses(poses, vehicle))
            }
            Command::Planned(command) => {
                let reference = reference?;
                let [x, y, theta] = self.chain_poses(poses, vehicle).last;
                (command.map(S::from), tracking_error(x, y, theta, reference))
            }
        };
        // The reversing laws keep their curvature under saturation; a planned command was
        // saturated like any other in the planner's rollouts.
        let command =
            if self.command.tracks_last_trailer() && !matches!(self.command, Command::Planned(_)) {
                self.limits
                    .scale(raw.0, self.model_wheel_radius, self.model_wheel_separation)
            } else {
                self.saturate(raw.0)
            };
        Some((command, raw.1))
    }
}

impl<C: Real> Controller<C> {
    /// The poses of the chain's bodies and its hitch angles.
    fn chain_poses<S: Real>(&self, poses: &TrackedPoses<S>, vehicle: &Vehicle) -> ChainPoses<S> {
        ChainPoses::of(
            &ChainGeometry::of(vehicle),
            vehicle.trailers.len().min(MAX_TRAILERS),
            poses.trailer,
            poses.robot[2],
            &poses.headings,
        )
    }
}

impl<S: Real> Controller<S> {
    /// Wheel torques that track `command` given the model terms at the current state
    /// (`speeds` = current generalized speeds; U = number of speeds, only the first two are
    /// actuated). In any scalar: dual numbers give ∂τ/∂(command, state, PI memory), and the PI
    /// memory carries its own derivatives from tick to tick.
    /// Always inlined, so that the lane kernels compile it with their instruction sets.
    #[inline(always)]
    pub(crate) fn inner_loop<const U: usize>(
        &mut self,
        command: Vector2<S>,
        speeds: &SVector<S, U>,
        terms: &DynamicTerms<U, S>,
    ) -> Vector2<S> {
        let rho = S::from(self.model_wheel_radius);
        let half = S::from(self.model_wheel_separation / 2.0);
        let two = S::from(2.0);
        let torque = match self.inner.kind {
            InnerLoop::Pi => {
                let wheel = |v: S, w: S| Vector2::new((v - half * w) / rho, (v + half * w) / rho);
                let error = wheel(command[0], command[1]) - wheel(speeds[0], speeds[1]);
                let unclamped =
                    error * S::from(self.inner.kp) + self.integral * S::from(self.inner.ki);
                // Anti-windup: integrate only while the torque is inside its limit.
                for i in 0..2 {
                    let (u, e) = (unclamped[i].re(), error[i].re());
                    if u.abs() < self.inner.max_torque || u * e < 0.0 {
                        self.integral[i] += error[i] * S::from(self.period);
                    }
                }
                unclamped
            }
            InnerLoop::Ideal | InnerLoop::ComputedTorque => {
                let (gain, swivel) = match self.inner.kind {
                    InnerLoop::Ideal => (1.0 / self.period, true),
                    _ => (self.inner.bandwidth, self.inner.compensate_swivel),
                };
                let gain = S::from(gain);
                let desired = Vector2::new(
                    gain * (command[0] - speeds[0]),
                    gain * (command[1] - speeds[1]),
                );
                let force = computed_force(terms, &desired, swivel);
                // B̄ τ = force: τ_L + τ_R = ρ F_v, (w/2)(τ_R − τ_L) = ρ F_ω.
                Vector2::new(
                    rho * (force[0] / two - force[1] / (two * half)),
                    rho * (force[0] / two + force[1] / (two * half)),
                )
            }
        };
        // Each component clamped by name, not by nalgebra's `map`, which stays a call (compiled
        // for the baseline) inside MPPI's lane kernels.
        let limit = self.inner.max_torque;
        Vector2::new(
            torque[0].clamp_to(-limit, limit),
            torque[1].clamp_to(-limit, limit),
        )
    }
}

/// Generalized force on (v_q, ω_q) that gives them the accelerations `desired` when the other
/// speeds (free trailer yaw) move as the dynamics dictate: solve [I 0; M_ua M_uu] u̇ =
/// [desired; f_u − b_u], then F_a = (M u̇)_a + b_a − f_a.
#[inline(always)]
fn computed_force<const U: usize, S: Real>(
    terms: &DynamicTerms<U, S>,
    desired: &Vector2<S>,
    swivel: bool,
) -> Vector2<S> {
    let (mass, bias) = if swivel {
        (
            terms.mass + terms.swivel_mass,
            terms.bias + terms.swivel_bias,
        )
    } else {
        (terms.mass, terms.bias)
    };
    let net = bias - terms.friction;
    // Rows and columns of the actuated speeds replaced by identity keep the system SPD:
    // [I 0; 0 M_uu] u̇ = [desired; −net_u − M_ua desired].
    let mut system = mass;
    let mut rhs = -net;
    for row in 2..U {
        rhs[row] -= mass[(row, 0)] * desired[0] + mass[(row, 1)] * desired[1];
    }
    for k in 0..2 {
        for j in 0..U {
            system[(k, j)] = S::zero();
            system[(j, k)] = S::zero();
        }
        system[(k, k)] = S::one();
        rhs[k] = desired[k];
    }
    let acceleration = S::solve_spd(&system, &rhs).unwrap_or_else(SVector::<S, U>::zeros);
    // The two actuated rows of M u̇ + net, summed as nalgebra's product sums them (column by
    // column), without its out-of-line gemv.
    let row = |k: usize| {
        let mut sum = mass[(k, 0)] * acceleration[0];
        for j in 1..U {
            sum = mass[(k, j)] * acceleration[j] + sum;
        }
        sum + net[k]
    };
    Vector2::new(row(0), row(1))
}
