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
//!
//! A dynamic model of one trailer rolls its samples out in groups through SIMD lanes
//! ([`crate::lanes`]): eight AVX-512 lanes where the CPU has AVX-512 F, DQ and VL, four AVX2
//! lanes where it has AVX2 (fixed or four casters), two SSE2 lanes on fixed casters otherwise.
//! The model's evaluations, the computed-torque inner loop, the RK4 stages, the commands, their
//! saturation and their control costs run in lanes, and so do the sine and cosine of the noise
//! draw (`crate::trig`'s); each sample's uniforms, their logarithm and its state cost stay
//! scalar. Each lane is its sample's scalar rollout bit for bit, so a cycle's result does
//! not depend on the CPU.

use nalgebra::{SVector, Vector2};
use num_traits::Zero;

use crate::control::{Command, Controller, InnerLoop, Schedule};
use crate::error::{Error, Result};
use crate::footprint::{
    overlaps, robot_outline, robot_reach, trailer_outline, trailer_reach, ConvexPolygon,
};
use crate::geometry::Bounds;
use crate::integrate::rk4::rk4;
use crate::lanes::{lane, pack, Lanes};
use crate::model::{LaneModel, Model};
use crate::random::{mix, Stream, GOLDEN_GAMMA};
use crate::reference::{Reference, ReferenceSample};
use crate::scalar::Real;
use crate::state::{with_sizes, SizedCall, State, THETA_Q};
use crate::tick::{decide_observed, tick, Drive, Plant};
use crate::vehicle::MAX_TRAILERS;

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
                        format_args!("control.obstacles[{i}][{j}].{axis}"),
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
    /// The model in lanes the samples are rolled out through, where lanes pay on this CPU.
    lanes: Option<LaneModel>,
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
            lanes: LaneModel::for_model(&model),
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
            inverse_variance: planner
                .settings
                .noise
                .map(|s| if s > 0.0 { 1.0 / (s * s) } else { 0.0 }),
            fresh: {
                let rho = planner.settings.correlation;
                (1.0 - rho * rho).sqrt()
            },
        };
        // Groups of samples in lanes (each lane its sample's scalar rollout bit for bit), or
        // one sample at a time.
        let lanes = planner.lanes.as_ref();
        let width = lanes.map_or(1, LaneModel::width);
        let work = |(g, (costs, noise)): (usize, (&mut [f64], &mut [Vector2<f64>]))| match lanes {
            Some(lanes) => scope.group::<U, N>(lanes, g * width, &y, noise, costs),
            None => costs[0] = scope.sample::<U, N>(g, &y, noise),
        };
        #[cfg(feature = "parallel")]
        {
            use rayon::prelude::*;
            planner
                .costs
                .par_chunks_mut(width)
                .zip(planner.noise.par_chunks_mut(width * steps))
                .enumerate()
                .for_each(work);
        }
        #[cfg(not(feature = "parallel"))]
        planner
            .costs
            .chunks_mut(width)
            .zip(planner.noise.chunks_mut(width * steps))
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

/// The world positions of the robot's q and of every trailer's n ([`Model::body_positions`]).
type BodyPositions = (Vector2<f64>, [Vector2<f64>; MAX_TRAILERS]);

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
    /// 1/σ² of each command component (0 where σ = 0), for the control cost.
    inverse_variance: [f64; 2],
    /// √(1 − ρ²): the weight of a step's fresh noise.
    fresh: f64,
}

/// A sample's noise stream and controller.
struct Sample {
    /// The noise stream of (seed, cycle, sample).
    stream: Stream,
    /// The controller the sample rolls out through (its own PI memory).
    controller: Controller,
}

/// What a sample carries from one planning step to the next, in `f64` or in lanes of samples
/// (each lane its sample's `f64` values bit for bit).
struct Steering<S> {
    /// The correlated standard-normal noise of the last planning step.
    colored: [S; 2],
    /// The command of the last planning step (at the first: the command applied last).
    previous: Vector2<S>,
    /// S so far.
    cost: S,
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
        let step = self.settings.step;
        let plant = Plant {
            model: self.model,
            controller_model: None,
        };
        let mut sample = self.start(k);
        let mut steering = self.steering::<f64>();
        let mut state = *y;
        for (j, e) in noise.iter_mut().enumerate() {
            let (command, applied) = self.steer(j, self.draw(&mut sample, k), &mut steering);
            *e = applied;
            let t = self.t + j as f64 * step;
            let Ok((_, next)) = tick::<U, N, f64, f64>(
                plant,
                &mut sample.controller,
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
            let positions = self.model.body_positions(&state);
            self.reached(&mut steering.cost, j, &state, &positions);
        }
        steering.cost
    }

    /// Samples `first`, `first + 1`, … (one per entry of `costs`, at most the lanes' width)
    /// through `lanes`: their costs into `costs` and their noise into `noise` (`steps` per
    /// sample, sample-major), each equal to [`Rollouts::sample`]'s bit for bit.
    fn group<const U: usize, const N: usize>(
        &self,
        lanes: &LaneModel,
        first: usize,
        y: &SVector<f64, N>,
        noise: &mut [Vector2<f64>],
        costs: &mut [f64],
    ) {
        match lanes {
            LaneModel::Pairs(model) => self.lane_group::<U, N, 2>(model, first, y, noise, costs),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Quads` is only built when the CPU has AVX2 (`LaneModel::for_model`).
            LaneModel::Quads(model) => unsafe {
                self.lane_group_avx2::<U, N>(model, first, y, noise, costs)
            },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Octets` is only built when the CPU has AVX-512 F, DQ and VL
            // (`LaneModel::for_model`).
            LaneModel::Octets(model) => unsafe {
                self.lane_group_avx512::<U, N>(model, first, y, noise, costs)
            },
        }
    }

    /// [`Rollouts::lane_group`] of eight lanes compiled with AVX-512: the model's evaluation
    /// and right-hand side are inlined into it, so they run on 512-bit registers.
    ///
    /// # Safety
    /// The CPU must have AVX-512 F, DQ and VL.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl")]
    unsafe fn lane_group_avx512<const U: usize, const N: usize>(
        &self,
        lane_model: &Model<Lanes<8>>,
        first: usize,
        y: &SVector<f64, N>,
        noise: &mut [Vector2<f64>],
        costs: &mut [f64],
    ) {
        self.lane_group::<U, N, 8>(lane_model, first, y, noise, costs)
    }

    /// [`Rollouts::lane_group`] of four lanes compiled with AVX2: the model's evaluation and
    /// right-hand side are inlined into it, so they run on 256-bit registers.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn lane_group_avx2<const U: usize, const N: usize>(
        &self,
        lane_model: &Model<Lanes<4>>,
        first: usize,
        y: &SVector<f64, N>,
        noise: &mut [Vector2<f64>],
        costs: &mut [f64],
    ) {
        self.lane_group::<U, N, 4>(lane_model, first, y, noise, costs)
    }

    /// Up to L samples through `lane_model` (L copies of the planner's model), see
    /// [`Rollouts::group`]. Each planning step does what [`tick`] does, in lanes where it can: the
    /// plant of every lane observed at once ([`Model::evaluate`] in lanes); each sample's noise
    /// drawn in its own scalar (libm's logarithm), its sine and cosine in lanes; the commands,
    /// their saturation and costs in lanes ([`Rollouts::steer`]); the inner loop in lanes (per lane
    /// the scalar operations: its solve is lane by lane), or for PI, whose anti-windup branches,
    /// [`decide_observed`] per sample; the RK4 stages two to four in lanes; then each sample's
    /// state cost. A lane whose sample failed, or that has no sample (the last group), is held at
    /// its last state, and its results are not read. (One difference from the scalar tick, where
    /// the mass matrix is not positive definite, which only a non-finite state of a valid vehicle
    /// gives: there the scalar computed-torque loop solves for zero acceleration and the lanes for
    /// NaN; the step's state is non-finite either way, and the sample fails.) Always inlined, so
    /// that [`Rollouts::lane_group_avx2`] and [`Rollouts::lane_group_avx512`] compile the lane code
    /// with their instruction sets.
    #[inline(always)]
    fn lane_group<const U: usize, const N: usize, const L: usize>(
        &self,
        lane_model: &Model<Lanes<L>>,
        first: usize,
        y: &SVector<f64, N>,
        noise: &mut [Vector2<f64>],
        costs: &mut [f64],
    ) {
        let step = self.settings.step;
        let steps = self.nominal.len();
        let count = costs.len();
        let layout = self.model.layout();
        let dim = layout.len();
        let plant = Plant {
            model: self.model,
            controller_model: None,
        };
        let mut samples: [Option<Sample>; L] =
            std::array::from_fn(|c| (c < count).then(|| self.start(first + c)));
        let mut steering = self.steering::<Lanes<L>>();
        let mut states = [*y; L];
        let mut first_stages = [SVector::<f64, N>::zeros(); L];
        let mut inputs = [Vector2::<f64>::zeros(); L];
        // Computed torque (and ideal) keep no memory: the inner loop runs in lanes. PI's
        // anti-windup branches on each wheel's torque: it stays in each sample's scalar.
        let inner_in_lanes = self.controller.inner.kind != InnerLoop::Pi;
        let mut lane_controller = self.controller.lift::<Lanes<L>>();
        let mut packed = y.map(Lanes::splat);
        let half = 0.5 * step;
        let constants = [half, step, step / 6.0].map(Lanes::splat);
        for j in 0..steps {
            let t = self.t + j as f64 * step;
            let observed =
                lane_model.evaluate_inlined::<U, N, Lanes<L>>(&packed, &Vector2::zeros());
            let mut draws = [Lanes::<L>::zero(); 2];
            for (c, sample) in samples.iter_mut().enumerate() {
                if let Some(sample) = sample {
                    [draws[0].0[c], draws[1].0[c]] = self.draw(sample, first + c);
                }
            }
            let (commands, applied) = self.steer(j, draws, &mut steering);
            for (c, sample) in samples.iter_mut().enumerate() {
                if sample.is_some() {
                    noise[c * steps + j] = lane(&applied, c);
                }
            }
            let (input, first_stage) = if inner_in_lanes {
                // `decide_observed` for a dynamic plant without disturbance: the command
                // saturated, the torques of the inner loop the input, and the observation the
                // first stage.
                let velocities = self.controller.saturate(commands);
                let torque =
                    lane_controller.inner_loop::<U>(velocities, &observed.speeds, &observed.terms);
                (torque, lane_model.derivative_of(&observed, &torque))
            } else {
                for (c, sample) in samples.iter_mut().enumerate() {
                    let Some(sample) = sample else { continue };
                    let decision = decide_observed::<U, N, f64, f64>(
                        plant,
                        &mut sample.controller,
                        Drive::Input {
                            torque: false,
                            values: lane(&commands, c),
                        },
                        None,
                        t,
                        &states[c],
                        &observed.lane(c, layout),
                    );
                    first_stages[c] = decision.derivative;
                    inputs[c] = decision.input;
                }
                (pack(&inputs), pack(&first_stages))
            };
            // `rk4!`, as `rk4_step_from` takes the tick's step: the model expanded here.
            let next = rk4!(
                |_time, at| lane_model.state_derivative_inlined(at, &input),
                Some(first_stage),
                [t, t + half, t + step],
                &packed,
                constants
            );
            // Every lane's body positions at once (each its scalar walk's bits), and the state
            // costs but the collision test in lanes: that one each sample alone.
            let (robots, trailers) = lane_model.body_positions(&next);
            let (tracking, mut penalty, hitches) =
                self.tracking_and_hitch(j, &next, trailers[layout.trailers - 1]);
            for (c, slot) in samples.iter_mut().enumerate() {
                if slot.is_none() {
                    continue;
                }
                let state = lane(&next, c);
                if state.as_slice()[..dim].iter().all(|v| v.is_finite()) {
                    let positions = || (lane(&robots, c), trailers.each_ref().map(|p| lane(p, c)));
                    let hitches = std::array::from_fn(|i| hitches[i].0[c]);
                    if self.collides(&state, &hitches, positions) {
                        penalty.0[c] += self.settings.collision;
                    }
                    states[c] = state;
                } else {
                    // The tick's error: the sample failed, its cost ∞.
                    costs[c] = f64::INFINITY;
                    *slot = None;
                }
            }
            // The lanes that failed or hold no sample add to costs that are not read.
            self.add_state_cost(&mut steering.cost, j, tracking, penalty);
            packed = pack(&states);
        }
        for ((cost, sample), lane_cost) in costs.iter_mut().zip(samples).zip(steering.cost.0) {
            if sample.is_some() {
                *cost = lane_cost;
            }
        }
    }

    /// Sample `k`'s stream and controller before its first planning step.
    fn start(&self, k: usize) -> Sample {
        let stream = Stream::new(mix(self
            .settings
            .seed
            .wrapping_add(mix(self.cycle.wrapping_mul(GOLDEN_GAMMA)))
            .wrapping_add(k as u64)));
        Sample {
            stream,
            controller: self.controller.clone(),
        }
    }

    /// A sample's (or every lane's) steering before its first planning step: no noise yet,
    /// the command applied last, no cost.
    fn steering<S: Real>(&self) -> Steering<S> {
        Steering {
            colored: [S::zero(); 2],
            previous: self.applied.map(S::from),
            cost: S::zero(),
        }
    }

    /// Sample `k`'s next pair of standard normals in polar form [r, θ]
    /// ([`Stream::polar_normal`]; zeros for sample 0, which draws none: the nominal sequence
    /// itself).
    #[inline(always)]
    fn draw(&self, sample: &mut Sample, k: usize) -> [f64; 2] {
        if k == 0 {
            [0.0, 0.0]
        } else {
            sample.stream.polar_normal()
        }
    }

    /// Planning step `j` of a sample, or of lanes of samples, from its pair of standard
    /// normals in polar form `draw` ([`Rollouts::draw`]; the pair (r cos θ, r sin θ) with
    /// [`Real::sin_cos`], in lanes for lanes): the noise colored (at the stationary variance
    /// on the first step: zero stays zero for sample 0), the command saturated, the smoothing
    /// and control costs added. Returns the command and its noise as applied (after
    /// saturation, command − nominal).
    #[inline(always)]
    fn steer<S: Real>(
        &self,
        j: usize,
        [radius, angle]: [S; 2],
        steering: &mut Steering<S>,
    ) -> (Vector2<S>, Vector2<S>) {
        let (sin, cos) = angle.sin_cos();
        let draw = [radius * cos, radius * sin];
        let settings = self.settings;
        let sigma = settings.noise.map(S::from);
        let nominal = self.nominal[j].map(S::from);
        let (keep, new) = if j == 0 {
            (0.0, 1.0)
        } else {
            (settings.correlation, self.fresh)
        };
        let (keep, new) = (S::from(keep), S::from(new));
        let colored = &mut steering.colored;
        *colored = [
            keep * colored[0] + new * draw[0],
            keep * colored[1] + new * draw[1],
        ];
        let wanted = nominal + Vector2::new(colored[0] * sigma[0], colored[1] * sigma[1]);
        let command = self.controller.saturate(wanted);
        let applied = command - nominal;
        let change = command - steering.previous;
        let [r_v, r_w] = settings.smoothing.map(S::from);
        steering.cost += r_v * change[0] * change[0] + r_w * change[1] * change[1];
        steering.previous = command;
        let [inverse_v, inverse_w] = self.inverse_variance.map(S::from);
        steering.cost += S::from(settings.temperature)
            * (nominal[0] * inverse_v * applied[0] + nominal[1] * inverse_w * applied[1]);
        (command, applied)
    }

    /// Adds to `cost` the cost of `state`, reached at the end of planning step `j`, its bodies
    /// at `positions` ([`Model::body_positions`]).
    fn reached<const N: usize>(
        &self,
        cost: &mut f64,
        j: usize,
        state: &SVector<f64, N>,
        positions: &BodyPositions,
    ) {
        let last = self.model.layout().trailers - 1;
        let (tracking, hitch, hitches) = self.tracking_and_hitch(j, state, positions.1[last]);
        let penalty = if self.collides(state, &hitches, || *positions) {
            hitch + self.settings.collision
        } else {
            hitch
        };
        self.add_state_cost(cost, j, tracking, penalty);
    }

    /// The tracking cost of `state` against the reference sample of planning step `j`, the
    /// last trailer's n at `n`, its hitch penalty, and its hitch angles (trailer by trailer):
    /// for one sample in `f64`, for a group in lanes (each lane its sample's `f64` bits).
    #[inline(always)]
    fn tracking_and_hitch<S: Real, const N: usize>(
        &self,
        j: usize,
        state: &SVector<S, N>,
        n: Vector2<S>,
    ) -> (S, S, [S; MAX_TRAILERS]) {
        let settings = self.settings;
        let layout = self.model.layout();
        let r = &self.targets[j];
        let theta_n = state[layout.theta_trailer(layout.trailers - 1)];
        let (dx, dy) = (n.x - S::from(r.x), n.y - S::from(r.y));
        let heading = (theta_n - S::from(r.theta)).wrap_angle();
        let tracking = S::from(settings.position) * (dx * dx + dy * dy)
            + S::from(settings.heading) * heading * heading;
        let mut penalty = S::zero();
        let mut hitches = [S::zero(); MAX_TRAILERS];
        let mut previous = state[THETA_Q];
        for (i, out) in hitches.iter_mut().enumerate().take(layout.trailers) {
            let theta = state[layout.theta_trailer(i)];
            let hitch = (theta - previous).wrap_angle();
            penalty += S::from(settings.hitch) * hitch * hitch;
            *out = hitch;
            previous = theta;
        }
        (tracking, penalty, hitches)
    }

    /// Adds to `cost` (one sample's, or lanes of them) the state cost of planning step `j`: its
    /// `tracking` and `penalty`, times the step, and at the last step the terminal tracking.
    #[inline(always)]
    fn add_state_cost<S: Real>(&self, cost: &mut S, j: usize, tracking: S, penalty: S) {
        let settings = self.settings;
        *cost += S::from(settings.step) * (tracking + penalty);
        if j + 1 == self.targets.len() {
            *cost += S::from(settings.terminal) * tracking;
        }
    }

    /// Whether `state` collides: some hitch angle of `hitches` beyond the limit, or else an
    /// outline on an obstacle, its bodies at `positions()` (called only for that test).
    fn collides<const N: usize>(
        &self,
        state: &SVector<f64, N>,
        hitches: &[f64; MAX_TRAILERS],
        positions: impl FnOnce() -> BodyPositions,
    ) -> bool {
        let settings = self.settings;
        let layout = self.model.layout();
        let vehicle = self.model.vehicle();
        let beyond = hitches[..layout.trailers]
            .iter()
            .any(|h| h.abs() > settings.max_hitch_angle);
        beyond
            || (!self.obstacles.is_empty() && {
                let (robot, trailers) = positions();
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
            })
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Isa;
    use crate::{Scenario, Simulation};

    /// A planner of `samples` samples at `step` for the bundled scenario `name` (with
    /// `fixed`: the paper's fixed-caster vehicle and dynamics instead of its own), its
    /// controller changed by `adjust`, and the scenario's initial state.
    fn planner(
        name: &str,
        fixed: bool,
        samples: usize,
        step: f64,
        adjust: impl Fn(&mut Controller),
    ) -> (Planner, Vec<f64>) {
        let path = format!("{}/../../scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        let mut text = std::fs::read_to_string(path).expect("bundled scenario");
        if fixed {
            text = text
                .replace("\"paper-four-casters\"", "\"paper-fixed-casters\"")
                .replace("dynamics = \"exact\"", "dynamics = \"paper\"");
        }
        let scenario = Scenario::from_toml_str(&text).expect("parses");
        let simulation = Simulation::new(&scenario).expect("resolves");
        let resolved = simulation.resolved();
        let mut settings = resolved.planner.clone().expect("an mppi scenario");
        (settings.samples, settings.step, settings.horizon) = (samples, step, 1.0);
        let mut controller = resolved.controller.clone();
        adjust(&mut controller);
        let planner = Planner::new(
            resolved.controller_model.clone(),
            &controller,
            resolved.reference.clone().expect("a reference"),
            settings,
        )
        .expect("planner");
        (planner, simulation.initial_state().to_vec())
    }

    /// Three cycles of `planner` rolled out through `lanes` (`None`: sample by sample): the
    /// bits of the commands, the costs of every cycle, the nominal sequence and the noise.
    fn cycles(planner: &Planner, lanes: Option<LaneModel>, state: &[f64]) -> Vec<u64> {
        let mut planner = planner.clone();
        planner.lanes = lanes;
        let mut bits = Vec::new();
        for cycle in 0..3 {
            let command = planner
                .plan(1.0 + 0.05 * cycle as f64, state)
                .expect("plans");
            bits.extend(command.iter().map(|v| v.to_bits()));
            bits.extend(planner.costs.iter().map(|v| v.to_bits()));
        }
        let vectors = planner.nominal.iter().chain(&planner.noise);
        bits.extend(vectors.flat_map(|u| [u.x.to_bits(), u.y.to_bits()]));
        bits
    }

    #[test]
    fn samples_in_lanes_are_the_scalar_samples_bit_for_bit() {
        // 11 samples: groups of two, four and eight each meet a full group and a short last
        // one. The dock and the sharp turns (exact model, four casters, computed torque), the
        // sharp turns on the paper's fixed-caster vehicle, and PI (the controller's memory is
        // per lane).
        // Last, a computed-torque loop too fast for the planning step (150 1/s, no torque
        // limit): RK4 is unstable there, and samples 1–10 blow up beside sample 0 (the nominal
        // sequence, no noise), which survives the horizon.
        let pi = |c: &mut Controller| c.inner.kind = InnerLoop::Pi;
        let keep = |_: &mut Controller| {};
        let unstable = |c: &mut Controller| {
            (c.inner.bandwidth, c.inner.max_torque) = (150.0, 1e300);
        };
        type Adjust<'a> = &'a dyn Fn(&mut Controller);
        let cases: [(&str, bool, Adjust); 5] = [
            ("mppi-reverse-parking", false, &keep),
            ("mppi-reverse-parking", false, &pi),
            ("mppi-sharp-turns", false, &keep),
            ("mppi-sharp-turns", true, &pi),
            ("mppi-sharp-turns", true, &unstable),
        ];
        for (case, (name, fixed, adjust)) in cases.into_iter().enumerate() {
            let (planner, state) = planner(name, fixed, 11, 0.02, adjust);
            let name = format!("{name} (fixed: {fixed})");
            let mut once = planner.clone();
            once.lanes = None;
            once.plan(1.0, &state).expect("plans");
            let failed: Vec<bool> = once.costs.iter().map(|c| !c.is_finite()).collect();
            let expected: Vec<bool> = (0..11).map(|k| case == 4 && k > 0).collect();
            assert_eq!(failed, expected, "{name}: the failed samples");
            let model = &planner.model;
            let scalar = cycles(&planner, None, &state);
            let pairs = Model::<Lanes<2>>::lanes(&[model; 2]).expect("lane model");
            let paired = cycles(&planner, Some(LaneModel::Pairs(Box::new(pairs))), &state);
            assert_eq!(
                scalar.iter().zip(&paired).position(|(a, b)| a != b),
                None,
                "{name}: two lanes"
            );
            for isa in Isa::here_from(Isa::Avx2) {
                let lanes = LaneModel::with_isa(model, isa).expect("one trailer: lanes");
                let width = lanes.width();
                assert_eq!(width, if isa == Isa::Avx512 { 8 } else { 4 });
                let wide = cycles(&planner, Some(lanes), &state);
                assert_eq!(
                    scalar.iter().zip(&wide).position(|(a, b)| a != b),
                    None,
                    "{name}: {width} lanes"
                );
            }
        }
    }
}
