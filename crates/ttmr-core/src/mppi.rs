//! MPPI: sampling-based model-predictive control over the exact model (model-predictive path
//! integral control, Williams et al. 2017), with the vehicle's footprint as a collision cost
//! against a polygon map.
//!
//! Every planning step (`step` seconds) a [`Planner`] perturbs its nominal sequence of velocity
//! commands (v_q, ω_q) over the horizon with Gaussian noise ε ~ N(0, diag(σ_v², σ_ω²)),
//! correlated from step to step (ρ, [`MppiSettings::correlation`]), one sequence per sample,
//! and rolls each out from the current state through the same control tick
//! a run uses ([`crate::tick`]: saturation, the inner loop, one RK4 step of the model per
//! planning step). A sample's cost is
//!
//! S = Σ_j [step·c(x_j) + r_v Δv_j² + r_ω Δω_j²] + w_T·c_track(x_H) + λ Σ_j u_jᵀ Σ⁻¹ ε_j,
//!
//! c(x) = q_p |p_n − p_r(t_j)|² + q_θ (θ_n − θ_r)² + q_Δ Σ Δθ_i² + C·[a body's outline overlaps an
//! obstacle, or |Δθ_i| > the hitch limit],
//!
//! with p_n, θ_n the last trailer's n and heading, p_r, θ_r the reference at the step's time and
//! Δv_j, Δω_j the change of the sampled command from the previous step (the first from the
//! command applied last).
//! The nominal sequence moves to the weighted mean u_j += Σ_k w_k ε_kj / Σ_k w_k with
//! w_k = exp(−(S_k − min S)/λ); its first command is returned, and the sequence is shifted one
//! step for the next call. Sample 0 is the nominal sequence itself.
//!
//! The noise of sample k in cycle c is a counter-based stream of (seed, c, k), and the weighted
//! mean is summed in sample order: a cycle is bit-identical on every machine and for any number
//! of threads. With the `parallel` feature the samples are rolled out on the current rayon pool.

use nalgebra::{SVector, Vector2};

use crate::control::{Command, Controller, Schedule};
use crate::error::{Error, Result};
use crate::footprint::{
    overlaps, robot_outline, robot_reach, trailer_outline, trailer_reach, ConvexPolygon,
};
use crate::geometry::Bounds;
use crate::model::Model;
use crate::random::{mix, Stream, GOLDEN_GAMMA};
use crate::reference::{wrap, Reference, ReferenceSample};
use crate::state::{with_sizes, SizedCall, State, THETA_Q};
use crate::tick::{tick, Drive, Plant};

/// Sampling, horizon and cost weights of a [`Planner`] (`[control] type = "mppi"`,
/// docs/mppi.md).
#[derive(Debug, Clone, PartialEq)]
pub struct MppiSettings {
    /// K: sampled command sequences per planning step.
    pub samples: usize,
    /// Horizon of each rollout, s (⌈horizon/step⌉ planning steps).
    pub horizon: f64,
    /// Planning step, s: the period at which the planner runs and the step of its rollouts.
    pub step: f64,
    /// λ: temperature of the sample weights exp(−S/λ).
    pub temperature: f64,
    /// Standard deviations [σ_v, σ_ω] of the command noise, m/s and rad/s.
    pub noise: [f64; 2],
    /// ρ: correlation of the noise from one planning step to the next, in [0, 1): ε_j =
    /// ρ ε_{j−1} + √(1 − ρ²) σ ξ_j (ξ standard normal), smooth sequences whose variance stays σ².
    pub correlation: f64,
    /// Seed of the noise streams.
    pub seed: u64,
    /// q_p: weight on the last trailer's squared position error, 1/(m²·s).
    pub position: f64,
    /// q_θ: weight on its squared heading error, 1/(rad²·s).
    pub heading: f64,
    /// q_Δ: weight on the squared hitch angles, 1/(rad²·s).
    pub hitch: f64,
    /// C: cost per second of a footprint overlapping an obstacle or a hitch beyond the limit.
    pub collision: f64,
    /// w_T: weight of the tracking cost at the end of the horizon, s.
    pub terminal: f64,
    /// [r_v, r_ω]: weights on the squared change of (v_q, ω_q) from one planning step to the
    /// next (the first from the command applied last), s²/m² and s²/rad².
    pub smoothing: [f64; 2],
    /// |Δθ_i| beyond which a rollout pays the collision cost, rad.
    pub max_hitch_angle: f64,
    /// Obstacles of the map: simple polygons (any orientation), vertices (x, y) in m.
    pub obstacles: Vec<Vec<Vector2<f64>>>,
}

impl Default for MppiSettings {
    /// 256 samples over 2 s at 50 ms, λ = 0.05, σ = (0.1 m/s, 0.3 rad/s), ρ = 0.9, q_p = 100,
    /// q_θ = 10,
    /// q_Δ = 1, C = 1000, w_T = 1 s, r = (10 s²/m², 1 s²/rad²), hitch limit 1 rad, no
    /// obstacles.
    fn default() -> Self {
        MppiSettings {
            samples: 256,
            horizon: 2.0,
            step: 0.05,
            temperature: 0.05,
            noise: [0.1, 0.3],
            correlation: 0.9,
            seed: 0,
            position: 100.0,
            heading: 10.0,
            hitch: 1.0,
            collision: 1000.0,
            terminal: 1.0,
            smoothing: [10.0, 1.0],
            max_hitch_angle: 1.0,
            obstacles: Vec::new(),
        }
    }
}

/// Most samples of a planner.
pub const MAX_SAMPLES: usize = 1 << 16;
/// Most planning steps in a horizon.
pub const MAX_HORIZON_STEPS: usize = 10_000;

impl MppiSettings {
    /// Checks every setting; the error names the field (as `control.<key>`), the value and the
    /// rule.
    pub fn validate(&self) -> Result<()> {
        use crate::validate::check;
        if self.samples == 0 || self.samples > MAX_SAMPLES {
            return Err(Error::invalid(
                "control.samples",
                self.samples,
                format!("must be in [1, {MAX_SAMPLES}]"),
            ));
        }
        let step = check("control.step", self.step, "must be > 0 s", |v| v > 0.0)?;
        let horizon = check("control.horizon", self.horizon, "must be > 0 s", |v| {
            v > 0.0
        })?;
        if (horizon / step).ceil() > MAX_HORIZON_STEPS as f64 {
            return Err(Error::invalid(
                "control.horizon",
                horizon,
                format!(
                    "is more than {MAX_HORIZON_STEPS} planning steps of control.step = {step} s"
                ),
            ));
        }
        check(
            "control.temperature",
            self.temperature,
            "must be > 0",
            |v| v > 0.0,
        )?;
        check(
            "control.noise_correlation",
            self.correlation,
            "must be in [0, 1)",
            |v| (0.0..1.0).contains(&v),
        )?;
        for (field, value) in [
            ("control.noise[0]", self.noise[0]),
            ("control.noise[1]", self.noise[1]),
        ] {
            check(field, value, "must be ≥ 0", |v| v >= 0.0)?;
        }
        for (field, value) in [
            ("control.q_position", self.position),
            ("control.q_heading", self.heading),
            ("control.q_hitch", self.hitch),
            ("control.collision_cost", self.collision),
            ("control.terminal_weight", self.terminal),
            ("control.smoothing[0]", self.smoothing[0]),
            ("control.smoothing[1]", self.smoothing[1]),
        ] {
            check(field, value, "must be ≥ 0", |v| v >= 0.0)?;
        }
        check(
            "control.max_hitch_angle",
            self.max_hitch_angle,
            "must be in (0, π] rad",
            |v| v > 0.0 && v <= std::f64::consts::PI,
        )?;
        for (i, polygon) in self.obstacles.iter().enumerate() {
            if polygon.len() < 3 {
                return Err(Error::invalid(
                    format!("control.obstacles[{i}]"),
                    format!("{} vertices", polygon.len()),
                    "a polygon needs at least 3 vertices [x, y]",
                ));
            }
            for (j, p) in polygon.iter().enumerate() {
                for (axis, v) in [("x", p.x), ("y", p.y)] {
                    check(
                        &format!("control.obstacles[{i}][{j}].{axis}"),
                        v,
                        "must be finite, m",
                        |_| true,
                    )?;
                }
            }
        }
        Ok(())
    }

    /// Planning steps per rollout, ⌈horizon/step⌉.
    pub fn horizon_steps(&self) -> usize {
        ((self.horizon / self.step) - 1e-9).ceil().max(1.0) as usize
    }
}

/// An obstacle with its bounding box.
#[derive(Debug, Clone)]
struct Obstacle {
    polygon: Vec<Vector2<f64>>,
    bounds: Bounds,
}

/// An MPPI planner for one vehicle model along one reference (see the module docs).
#[derive(Debug, Clone)]
pub struct Planner {
    model: Model,
    controller: Controller,
    reference: Reference,
    settings: MppiSettings,
    obstacles: Vec<Obstacle>,
    /// How far the robot's outline reaches from q, then each trailer's from its n, m.
    reaches: Vec<f64>,
    steps: usize,
    /// Nominal commands (v_q, ω_q) of the planning steps, the first applied next.
    nominal: Vec<Vector2<f64>>,
    /// The command applied last (at the first cycle: the robot's speeds).
    applied: Option<Vector2<f64>>,
    /// The samples' noise, sample-major (K × H).
    noise: Vec<Vector2<f64>>,
    /// The samples' costs S_k of the last cycle.
    costs: Vec<f64>,
    /// Σ_k w_k ε_k per planning step (scratch of a cycle).
    update: Vec<Vector2<f64>>,
    /// The reference at the end of every planning step of the cycle (shared by the samples).
    targets: Vec<ReferenceSample>,
    /// Cycles planned.
    cycle: u64,
}

impl Planner {
    /// A planner that rolls out `model` (the model the controller believes in) through the
    /// saturation and inner loop of `controller` (its command source is not used) along
    /// `reference`, the path of the last trailer's n.
    pub fn new(
        model: Model,
        controller: &Controller,
        reference: Reference,
        settings: MppiSettings,
    ) -> Result<Self> {
        settings.validate()?;
        let steps = settings.horizon_steps();
        let controller = Controller::new(
            Command::Velocity(Schedule {
                until: Vec::new(),
                values: Vec::new(),
            }),
            controller.limits,
            controller.inner,
            settings.step,
            &model.vehicle().robot,
        );
        let obstacles = settings
            .obstacles
            .iter()
            .map(|polygon| Obstacle {
                bounds: Bounds::of(polygon),
                polygon: polygon.clone(),
            })
            .collect();
        let vehicle = model.vehicle();
        let reaches = std::iter::once(robot_reach(&vehicle.robot))
            .chain(vehicle.trailers.iter().map(trailer_reach))
            .collect();
        Ok(Planner {
            nominal: vec![Vector2::zeros(); steps],
            noise: vec![Vector2::zeros(); steps * settings.samples],
            costs: vec![0.0; settings.samples],
            update: vec![Vector2::zeros(); steps],
            targets: Vec::with_capacity(steps),
            model,
            controller,
            reference,
            settings,
            obstacles,
            reaches,
            steps,
            applied: None,
            cycle: 0,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &MppiSettings {
        &self.settings
    }

    /// The nominal command sequence (v_q, ω_q) per planning step, the next one to apply first.
    pub fn nominal(&self) -> &[Vector2<f64>] {
        &self.nominal
    }

    /// The samples' costs S of the last cycle (sample 0: the nominal sequence before the
    /// update).
    pub fn costs(&self) -> &[f64] {
        &self.costs
    }

    /// One MPPI cycle at time `t` from `state` (layout order): samples, rolls out, updates the
    /// nominal sequence and returns its first command (v_q, ω_q), to hold for one planning
    /// step; the sequence is then shifted by one step. A state of the wrong length is an
    /// [`Error::StateLength`]; a cycle in which every sample failed keeps the nominal sequence.
    pub fn plan(&mut self, t: f64, state: &[f64]) -> Result<Vector2<f64>> {
        self.model.check_state_length(state.len())?;
        if self.applied.is_none() {
            // Start from the reference's own speeds: the feed-forward of a straight chain.
            for (j, u) in self.nominal.iter_mut().enumerate() {
                let r = self.reference.sample(t + j as f64 * self.settings.step);
                *u = self.controller.saturate(Vector2::new(r.speed, r.yaw_rate));
            }
            let layout = self.model.layout();
            self.applied = Some(Vector2::new(state[layout.v_q()], state[layout.omega_q()]));
        }
        let mut full = State::zeros();
        full.as_mut_slice()[..state.len()].copy_from_slice(state);
        let layout = self.model.layout().clone();
        with_sizes(
            &layout,
            Cycle {
                planner: self,
                t,
                state: &full,
            },
        );
        self.cycle += 1;
        let first = self.nominal[0];
        self.applied = Some(first);
        self.nominal.rotate_left(1);
        let last = self.steps - 1;
        self.nominal[last] = self.nominal[last.saturating_sub(1)];
        Ok(first)
    }
}

/// One cycle at the layout's sizes.
struct Cycle<'a> {
    planner: &'a mut Planner,
    t: f64,
    state: &'a State,
}

impl SizedCall for Cycle<'_> {
    type Output = ();

    fn call<const U: usize, const N: usize>(self) {
        let Cycle { planner, t, state } = self;
        let y = SVector::<f64, N>::from_fn(|i, _| state[i]);
        let steps = planner.steps;
        let step = planner.settings.step;
        planner.targets.clear();
        planner
            .targets
            .extend((1..=steps).map(|j| planner.reference.sample(t + j as f64 * step)));
        let scope = Rollouts {
            model: &planner.model,
            controller: &planner.controller,
            targets: &planner.targets,
            settings: &planner.settings,
            obstacles: &planner.obstacles,
            reaches: &planner.reaches,
            nominal: &planner.nominal,
            applied: planner.applied.unwrap_or_else(Vector2::zeros),
            cycle: planner.cycle,
            t,
        };
        let work = |(k, (cost, noise)): (usize, (&mut f64, &mut [Vector2<f64>]))| {
            *cost = scope.sample::<U, N>(k, &y, noise);
        };
        #[cfg(feature = "parallel")]
        {
            use rayon::prelude::*;
            planner
                .costs
                .par_iter_mut()
                .zip(planner.noise.par_chunks_mut(steps))
                .enumerate()
                .for_each(work);
        }
        #[cfg(not(feature = "parallel"))]
        planner
            .costs
            .iter_mut()
            .zip(planner.noise.chunks_mut(steps))
            .enumerate()
            .for_each(work);
        // Weights relative to the best sample, summed in sample order.
        let best = planner.costs.iter().copied().fold(f64::INFINITY, f64::min);
        if !best.is_finite() {
            return;
        }
        let lambda = planner.settings.temperature;
        let mut total = 0.0;
        let update = &mut planner.update;
        update.fill(Vector2::zeros());
        for (cost, noise) in planner.costs.iter().zip(planner.noise.chunks(steps)) {
            let w = (-(cost - best) / lambda).exp();
            if w > 0.0 {
                total += w;
                for (u, e) in update.iter_mut().zip(noise) {
                    *u += e * w;
                }
            }
        }
        for (u, d) in planner.nominal.iter_mut().zip(update.iter()) {
            *u = planner.controller.saturate(*u + d / total);
        }
    }
}

/// What every sample of a cycle reads.
struct Rollouts<'a> {
    model: &'a Model,
    controller: &'a Controller,
    targets: &'a [ReferenceSample],
    settings: &'a MppiSettings,
    obstacles: &'a [Obstacle],
    reaches: &'a [f64],
    nominal: &'a [Vector2<f64>],
    applied: Vector2<f64>,
    cycle: u64,
    t: f64,
}

impl Rollouts<'_> {
    /// Sample `k`: draws its noise into `noise` (as applied: after saturation), rolls it out
    /// from `y` and returns its cost S (∞ if the rollout failed).
    fn sample<const U: usize, const N: usize>(
        &self,
        k: usize,
        y: &SVector<f64, N>,
        noise: &mut [Vector2<f64>],
    ) -> f64 {
        let settings = self.settings;
        let step = settings.step;
        let sigma = settings.noise;
        let mut stream = Stream::new(mix(settings
            .seed
            .wrapping_add(mix(self.cycle.wrapping_mul(GOLDEN_GAMMA)))
            .wrapping_add(k as u64)));
        let mut controller = self.controller.clone();
        let plant = Plant {
            model: self.model,
            controller_model: None,
        };
        let inverse_variance = sigma.map(|s| if s > 0.0 { 1.0 / (s * s) } else { 0.0 });
        let mut state = *y;
        let mut cost = 0.0;
        let mut previous = self.applied;
        let [r_v, r_w] = settings.smoothing;
        let rho = settings.correlation;
        let fresh = (1.0 - rho * rho).sqrt();
        let mut colored = [0.0, 0.0];
        let steps = noise.len();
        for (j, (e, nominal)) in noise.iter_mut().zip(self.nominal).enumerate() {
            if k != 0 {
                let [a, b] = stream.normal_pair(1.0);
                // The first step's noise is drawn at the stationary variance.
                let (keep, new) = if j == 0 { (0.0, 1.0) } else { (rho, fresh) };
                colored = [keep * colored[0] + new * a, keep * colored[1] + new * b];
            }
            let wanted = nominal + Vector2::new(colored[0] * sigma[0], colored[1] * sigma[1]);
            let command = controller.saturate(wanted);
            *e = command - nominal;
            let change = command - previous;
            cost += r_v * change[0] * change[0] + r_w * change[1] * change[1];
            previous = command;
            cost += settings.temperature
                * (nominal[0] * inverse_variance[0] * e[0]
                    + nominal[1] * inverse_variance[1] * e[1]);
            let t = self.t + j as f64 * step;
            let Ok((_, next)) = tick::<U, N, f64, f64>(
                plant,
                &mut controller,
                Drive::Input {
                    torque: false,
                    values: command,
                },
                t,
                step,
                &state,
            ) else {
                return f64::INFINITY;
            };
            state = next;
            let (tracking, penalty) = self.state_cost::<U, N>(&self.targets[j], &state);
            cost += step * (tracking + penalty);
            if j + 1 == steps {
                cost += settings.terminal * tracking;
            }
        }
        cost
    }

    /// The tracking cost against the reference sample `r` and the penalties (hitch, collision)
    /// of `state`.
    fn state_cost<const U: usize, const N: usize>(
        &self,
        r: &ReferenceSample,
        state: &SVector<f64, N>,
    ) -> (f64, f64) {
        let settings = self.settings;
        let model = self.model;
        let layout = model.layout();
        let vehicle = model.vehicle();
        let last = layout.trailers - 1;
        let (robot, trailers) = model.body_positions::<U, N>(state);
        let n = trailers[last];
        let theta_n = state[layout.theta_trailer(last)];
        let (dx, dy) = (n.x - r.x, n.y - r.y);
        let heading = wrap(theta_n - r.theta);
        let tracking =
            settings.position * (dx * dx + dy * dy) + settings.heading * heading * heading;
        let mut penalty = 0.0;
        let mut previous = state[THETA_Q];
        let mut beyond = false;
        for i in 0..layout.trailers {
            let theta = state[layout.theta_trailer(i)];
            let hitch = wrap(theta - previous);
            penalty += settings.hitch * hitch * hitch;
            beyond |= hitch.abs() > settings.max_hitch_angle;
            previous = theta;
        }
        let collides = beyond
            || (!self.obstacles.is_empty() && {
                let mut hit = self.near(robot, self.reaches[0])
                    && self.hits(&robot_outline(
                        &vehicle.robot,
                        robot.x,
                        robot.y,
                        state[THETA_Q],
                    ));
                for (i, trailer) in vehicle.trailers.iter().enumerate().take(layout.trailers) {
                    if hit {
                        break;
                    }
                    let p = trailers[i];
                    hit = self.near(p, self.reaches[i + 1])
                        && self.hits(&trailer_outline(
                            trailer,
                            p.x,
                            p.y,
                            state[layout.theta_trailer(i)],
                        ));
                }
                hit
            });
        if collides {
            penalty += settings.collision;
        }
        (tracking, penalty)
    }

    /// Whether some obstacle's bounding box meets the box of the disc of `reach` about `point`:
    /// if none does, no outline within `reach` of `point` meets an obstacle's box, and [`hits`]
    /// would say false (the test that spares the outline's sin/cos and hull, same result).
    ///
    /// [`hits`]: Rollouts::hits
    fn near(&self, point: Vector2<f64>, reach: f64) -> bool {
        let around = Bounds::around(point, reach);
        self.obstacles.iter().any(|o| o.bounds.overlaps(&around))
    }

    /// Whether the outline `corners` overlaps any obstacle.
    fn hits(&self, corners: &[Vector2<f64>; 4]) -> bool {
        let bounds = Bounds::of(corners);
        self.obstacles.iter().any(|o| {
            o.bounds.overlaps(&bounds)
                && ConvexPolygon::hull(corners).is_some_and(|h| overlaps(&h, &o.polygon, &o.bounds))
        })
    }
}
