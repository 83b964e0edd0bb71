//! `[control]`: one variant per `type`, each with exactly the keys that apply to it.
//!
//! Written as one flat TOML table; the parser reads it into the flat [`ControlTable`] (so unknown
//! keys and wrong types keep their line and column), then sorts the keys into the variant of
//! `type` (default `kanayama`) and rejects a key that does not apply to it — or to the chosen
//! `inner` loop — naming the key, so the error is located at it.

use serde::{Deserialize, Deserializer, Serialize};

use crate::control::{InnerLoop, Track};

use super::{does_not_apply, serde_name};

/// Controller type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ControlKind {
    /// Kanayama tracking of the reference, then an inner loop to torques.
    #[default]
    Kanayama,
    /// Open loop: piecewise-constant wheel torques.
    TorqueSchedule,
    /// Piecewise-constant (v_q, ω_q) through the inner loop.
    VelocitySchedule,
    /// The hitch-angle cascade along the last trailer's path (forwards or backing up).
    HitchCascade,
    /// LQR on the chain linearized about the last trailer's reference.
    Lqr,
    /// MPPI: sampled rollouts of the model along the last trailer's reference, with obstacles.
    Mppi,
}

/// One piece of a schedule: holds until `until` (s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleSegment {
    /// End of the piece, s.
    pub until: f64,
    /// Torques [τ_left, τ_right], N·m (torque-schedule).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "super::exact::option_pair"
    )]
    pub tau: Option<[f64; 2]>,
    /// Velocity [v_q, ω_q] in m/s and rad/s (velocity-schedule).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "super::exact::option_pair"
    )]
    pub v: Option<[f64; 2]>,
}

/// Command saturation and inner loop of a velocity command (kanayama, velocity-schedule).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct LoopSpec {
    /// Saturation of the commanded |v_q|, m/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_speed: Option<f64>,
    /// Saturation of the commanded |ω_q|, rad/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_yaw_rate: Option<f64>,
    /// Saturation of the commanded wheel speeds |φ̇|, rad/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_wheel_speed: Option<f64>,
    /// `ideal`, `pi` or `computed-torque`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inner: Option<InnerLoop>,
    /// Computed-torque bandwidth, 1/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bandwidth: Option<f64>,
    /// Whether computed torque also cancels τ̄_d.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub compensate_swivel: Option<bool>,
    /// PI proportional gain on wheel speed, N·m·s/rad.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kp: Option<f64>,
    /// PI integral gain on wheel speed, N·m/rad.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ki: Option<f64>,
    /// Motor torque limit |τ_i|, N·m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_torque: Option<f64>,
}

/// `[control]`.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum ControlSpec {
    /// Kanayama tracking of `[reference]`.
    Kanayama {
        /// K_x, 1/s.
        #[serde(skip_serializing_if = "Option::is_none")]
        k_x: Option<f64>,
        /// K_y, 1/m².
        #[serde(skip_serializing_if = "Option::is_none")]
        k_y: Option<f64>,
        /// K_θ, 1/m.
        #[serde(skip_serializing_if = "Option::is_none")]
        k_theta: Option<f64>,
        /// `robot` or `trailer`.
        #[serde(skip_serializing_if = "Option::is_none")]
        track: Option<Track>,
        /// Saturation and inner loop.
        #[serde(flatten)]
        control_loop: LoopSpec,
    },
    /// Open-loop wheel torques.
    TorqueSchedule {
        /// Motor torque limit |τ_i|, N·m (default: none).
        #[serde(skip_serializing_if = "Option::is_none")]
        max_torque: Option<f64>,
        /// The pieces, `tau = [τ_left, τ_right]` each.
        segments: Vec<ScheduleSegment>,
    },
    /// Open-loop (v_q, ω_q) through the inner loop.
    VelocitySchedule {
        /// Saturation and inner loop.
        #[serde(flatten)]
        control_loop: LoopSpec,
        /// The pieces, `v = [v_q, ω_q]` each.
        segments: Vec<ScheduleSegment>,
    },
    /// The hitch-angle cascade on the last trailer's path.
    HitchCascade {
        /// K_x of the outer loop, 1/s.
        #[serde(skip_serializing_if = "Option::is_none")]
        k_x: Option<f64>,
        /// K_y, 1/m².
        #[serde(skip_serializing_if = "Option::is_none")]
        k_y: Option<f64>,
        /// K_θ, 1/m.
        #[serde(skip_serializing_if = "Option::is_none")]
        k_theta: Option<f64>,
        /// k_Δ: rate of the last link's hitch-angle loop, 1/s.
        #[serde(skip_serializing_if = "Option::is_none")]
        hitch_gain: Option<f64>,
        /// Limit on the desired hitch angles, rad.
        #[serde(skip_serializing_if = "Option::is_none")]
        max_hitch_angle: Option<f64>,
        /// Saturation and inner loop.
        #[serde(flatten)]
        control_loop: LoopSpec,
    },
    /// LQR on the linearized chain.
    Lqr {
        /// Weight on the last trailer's position error, 1/m².
        #[serde(skip_serializing_if = "Option::is_none")]
        q_position: Option<f64>,
        /// Weight on its heading error, 1/rad².
        #[serde(skip_serializing_if = "Option::is_none")]
        q_heading: Option<f64>,
        /// Weight on each hitch angle's deviation, 1/rad².
        #[serde(skip_serializing_if = "Option::is_none")]
        q_hitch: Option<f64>,
        /// Weight on the speed command's deviation, s²/m².
        #[serde(skip_serializing_if = "Option::is_none")]
        r_speed: Option<f64>,
        /// Weight on the yaw-rate command's deviation, s²/rad².
        #[serde(skip_serializing_if = "Option::is_none")]
        r_yaw_rate: Option<f64>,
        /// Limit on the steady hitch angles, rad.
        #[serde(skip_serializing_if = "Option::is_none")]
        max_hitch_angle: Option<f64>,
        /// Saturation and inner loop.
        #[serde(flatten)]
        control_loop: LoopSpec,
    },
    /// MPPI along the last trailer's reference (docs/mppi.md).
    Mppi {
        /// Sampled command sequences per planning step.
        #[serde(skip_serializing_if = "Option::is_none")]
        samples: Option<u64>,
        /// Rollout horizon, s.
        #[serde(skip_serializing_if = "Option::is_none")]
        horizon: Option<f64>,
        /// Planning step, s (a whole multiple of integrator.dt).
        #[serde(skip_serializing_if = "Option::is_none")]
        step: Option<f64>,
        /// λ of the sample weights.
        #[serde(skip_serializing_if = "Option::is_none")]
        temperature: Option<f64>,
        /// [σ_v, σ_ω] of the command noise, m/s and rad/s.
        #[serde(skip_serializing_if = "Option::is_none")]
        noise: Option<[f64; 2]>,
        /// Correlation of the noise from one planning step to the next, in [0, 1).
        #[serde(skip_serializing_if = "Option::is_none")]
        noise_correlation: Option<f64>,
        /// Seed of the noise.
        #[serde(skip_serializing_if = "Option::is_none")]
        seed: Option<u64>,
        /// Weight on the last trailer's squared position error, 1/(m²·s).
        #[serde(skip_serializing_if = "Option::is_none")]
        q_position: Option<f64>,
        /// Weight on its squared heading error, 1/(rad²·s).
        #[serde(skip_serializing_if = "Option::is_none")]
        q_heading: Option<f64>,
        /// Weight on the squared hitch angles, 1/(rad²·s).
        #[serde(skip_serializing_if = "Option::is_none")]
        q_hitch: Option<f64>,
        /// Cost per second of a collision or of a hitch angle beyond max_hitch_angle.
        #[serde(skip_serializing_if = "Option::is_none")]
        collision_cost: Option<f64>,
        /// Weight of the tracking cost at the horizon's end, s.
        #[serde(skip_serializing_if = "Option::is_none")]
        terminal_weight: Option<f64>,
        /// [r_v, r_ω]: weights on the squared command change per planning step.
        #[serde(skip_serializing_if = "Option::is_none")]
        smoothing: Option<[f64; 2]>,
        /// Hitch angle beyond which a rollout pays the collision cost, rad.
        #[serde(skip_serializing_if = "Option::is_none")]
        max_hitch_angle: Option<f64>,
        /// Obstacles: polygons of [x, y] vertices, m.
        #[serde(skip_serializing_if = "Option::is_none")]
        obstacles: Option<Vec<Vec<[f64; 2]>>>,
        /// Saturation and inner loop.
        #[serde(flatten)]
        control_loop: LoopSpec,
    },
}

impl Default for ControlSpec {
    /// Kanayama with every default.
    fn default() -> Self {
        ControlSpec::Kanayama {
            k_x: None,
            k_y: None,
            k_theta: None,
            track: None,
            control_loop: LoopSpec::default(),
        }
    }
}

impl ControlSpec {
    /// The `type`.
    pub fn kind(&self) -> ControlKind {
        match self {
            ControlSpec::Kanayama { .. } => ControlKind::Kanayama,
            ControlSpec::TorqueSchedule { .. } => ControlKind::TorqueSchedule,
            ControlSpec::VelocitySchedule { .. } => ControlKind::VelocitySchedule,
            ControlSpec::HitchCascade { .. } => ControlKind::HitchCascade,
            ControlSpec::Lqr { .. } => ControlKind::Lqr,
            ControlSpec::Mppi { .. } => ControlKind::Mppi,
        }
    }

    /// The saturation and inner loop (None for a torque schedule).
    pub fn control_loop(&self) -> Option<&LoopSpec> {
        match self {
            ControlSpec::Kanayama { control_loop, .. }
            | ControlSpec::VelocitySchedule { control_loop, .. }
            | ControlSpec::HitchCascade { control_loop, .. }
            | ControlSpec::Lqr { control_loop, .. }
            | ControlSpec::Mppi { control_loop, .. } => Some(control_loop),
            ControlSpec::TorqueSchedule { .. } => None,
        }
    }

    /// The schedule's pieces (empty for Kanayama).
    pub fn segments(&self) -> &[ScheduleSegment] {
        match self {
            ControlSpec::TorqueSchedule { segments, .. }
            | ControlSpec::VelocitySchedule { segments, .. } => segments,
            _ => &[],
        }
    }
}

/// `[control]` as written: every key of every type.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ControlTable {
    #[serde(rename = "type", default)]
    kind: ControlKind,
    k_x: Option<f64>,
    k_y: Option<f64>,
    k_theta: Option<f64>,
    track: Option<Track>,
    max_speed: Option<f64>,
    max_yaw_rate: Option<f64>,
    max_wheel_speed: Option<f64>,
    inner: Option<InnerLoop>,
    bandwidth: Option<f64>,
    compensate_swivel: Option<bool>,
    kp: Option<f64>,
    ki: Option<f64>,
    max_torque: Option<f64>,
    segments: Option<Vec<ScheduleSegment>>,
    hitch_gain: Option<f64>,
    max_hitch_angle: Option<f64>,
    q_position: Option<f64>,
    q_heading: Option<f64>,
    q_hitch: Option<f64>,
    r_speed: Option<f64>,
    r_yaw_rate: Option<f64>,
    samples: Option<u64>,
    horizon: Option<f64>,
    step: Option<f64>,
    temperature: Option<f64>,
    #[serde(default, deserialize_with = "super::exact::option_pair")]
    noise: Option<[f64; 2]>,
    noise_correlation: Option<f64>,
    seed: Option<u64>,
    collision_cost: Option<f64>,
    terminal_weight: Option<f64>,
    #[serde(default, deserialize_with = "super::exact::option_pair")]
    smoothing: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "super::exact::option_polygons")]
    obstacles: Option<Vec<Vec<[f64; 2]>>>,
}

impl ControlTable {
    /// The keys that are set, in table order.
    fn set(&self) -> Vec<&'static str> {
        let numbers = [
            ("k_x", self.k_x),
            ("k_y", self.k_y),
            ("k_theta", self.k_theta),
            ("max_speed", self.max_speed),
            ("max_yaw_rate", self.max_yaw_rate),
            ("max_wheel_speed", self.max_wheel_speed),
            ("bandwidth", self.bandwidth),
            ("kp", self.kp),
            ("ki", self.ki),
            ("max_torque", self.max_torque),
            ("hitch_gain", self.hitch_gain),
            ("max_hitch_angle", self.max_hitch_angle),
            ("q_position", self.q_position),
            ("q_heading", self.q_heading),
            ("q_hitch", self.q_hitch),
            ("r_speed", self.r_speed),
            ("r_yaw_rate", self.r_yaw_rate),
            ("horizon", self.horizon),
            ("step", self.step),
            ("temperature", self.temperature),
            ("noise_correlation", self.noise_correlation),
            ("collision_cost", self.collision_cost),
            ("terminal_weight", self.terminal_weight),
        ];
        let mut set: Vec<&'static str> = numbers
            .iter()
            .filter(|(_, v)| v.is_some())
            .map(|(k, _)| *k)
            .collect();
        for (key, present) in [
            ("track", self.track.is_some()),
            ("inner", self.inner.is_some()),
            ("compensate_swivel", self.compensate_swivel.is_some()),
            ("segments", self.segments.is_some()),
            ("samples", self.samples.is_some()),
            ("noise", self.noise.is_some()),
            ("smoothing", self.smoothing.is_some()),
            ("seed", self.seed.is_some()),
            ("obstacles", self.obstacles.is_some()),
        ] {
            if present {
                set.push(key);
            }
        }
        set
    }

    fn into_spec(self) -> Result<ControlSpec, String> {
        const LOOP: [&str; 9] = [
            "max_speed",
            "max_yaw_rate",
            "max_wheel_speed",
            "inner",
            "bandwidth",
            "compensate_swivel",
            "kp",
            "ki",
            "max_torque",
        ];
        let kind = serde_name(&self.kind);
        let allowed: Vec<&str> = match self.kind {
            ControlKind::Kanayama => [&["k_x", "k_y", "k_theta", "track"][..], &LOOP].concat(),
            ControlKind::VelocitySchedule => [&["segments"][..], &LOOP].concat(),
            ControlKind::TorqueSchedule => vec!["segments", "max_torque"],
            ControlKind::HitchCascade => [
                &["k_x", "k_y", "k_theta", "hitch_gain", "max_hitch_angle"][..],
                &LOOP,
            ]
            .concat(),
            ControlKind::Lqr => [
                &[
                    "q_position",
                    "q_heading",
                    "q_hitch",
                    "r_speed",
                    "r_yaw_rate",
                    "max_hitch_angle",
                ][..],
                &LOOP,
            ]
            .concat(),
            ControlKind::Mppi => [
                &[
                    "samples",
                    "horizon",
                    "step",
                    "temperature",
                    "noise",
                    "noise_correlation",
                    "seed",
                    "q_position",
                    "q_heading",
                    "q_hitch",
                    "collision_cost",
                    "terminal_weight",
                    "smoothing",
                    "max_hitch_angle",
                    "obstacles",
                ][..],
                &LOOP,
            ]
            .concat(),
        };
        let set = self.set();
        if let Some(key) = set.iter().find(|k| !allowed.contains(k)) {
            return Err(does_not_apply("control", key, &kind, &allowed));
        }
        let inner = self.inner.unwrap_or_default();
        for (key, applies) in [
            ("bandwidth", inner == InnerLoop::ComputedTorque),
            ("compensate_swivel", inner == InnerLoop::ComputedTorque),
            ("kp", inner == InnerLoop::Pi),
            ("ki", inner == InnerLoop::Pi),
        ] {
            if set.contains(&key) && !applies {
                return Err(format!(
                    "control.{key} does not apply to inner = {:?}",
                    serde_name(&inner)
                ));
            }
        }
        let control_loop = LoopSpec {
            max_speed: self.max_speed,
            max_yaw_rate: self.max_yaw_rate,
            max_wheel_speed: self.max_wheel_speed,
            inner: self.inner,
            bandwidth: self.bandwidth,
            compensate_swivel: self.compensate_swivel,
            kp: self.kp,
            ki: self.ki,
            max_torque: self.max_torque,
        };
        let segments = self.segments.unwrap_or_default();
        Ok(match self.kind {
            ControlKind::Kanayama => ControlSpec::Kanayama {
                k_x: self.k_x,
                k_y: self.k_y,
                k_theta: self.k_theta,
                track: self.track,
                control_loop,
            },
            ControlKind::TorqueSchedule => ControlSpec::TorqueSchedule {
                max_torque: self.max_torque,
                segments,
            },
            ControlKind::VelocitySchedule => ControlSpec::VelocitySchedule {
                control_loop,
                segments,
            },
            ControlKind::HitchCascade => ControlSpec::HitchCascade {
                k_x: self.k_x,
                k_y: self.k_y,
                k_theta: self.k_theta,
                hitch_gain: self.hitch_gain,
                max_hitch_angle: self.max_hitch_angle,
                control_loop,
            },
            ControlKind::Lqr => ControlSpec::Lqr {
                q_position: self.q_position,
                q_heading: self.q_heading,
                q_hitch: self.q_hitch,
                r_speed: self.r_speed,
                r_yaw_rate: self.r_yaw_rate,
                max_hitch_angle: self.max_hitch_angle,
                control_loop,
            },
            ControlKind::Mppi => ControlSpec::Mppi {
                samples: self.samples,
                horizon: self.horizon,
                step: self.step,
                temperature: self.temperature,
                noise: self.noise,
                noise_correlation: self.noise_correlation,
                seed: self.seed,
                q_position: self.q_position,
                q_heading: self.q_heading,
                q_hitch: self.q_hitch,
                collision_cost: self.collision_cost,
                terminal_weight: self.terminal_weight,
                smoothing: self.smoothing,
                max_hitch_angle: self.max_hitch_angle,
                obstacles: self.obstacles,
                control_loop,
            },
        })
    }
}

impl<'de> Deserialize<'de> for ControlSpec {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        ControlTable::deserialize(deserializer)?
            .into_spec()
            .map_err(serde::de::Error::custom)
    }
}
