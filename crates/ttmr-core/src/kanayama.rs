//! Kanayama's tracking controller (Kanayama, Kimura, Miyazaki & Noguchi, ICRA 1990; the paper's
//! ref. \[13\]) for a unicycle-like body, forward or backward.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::reference::{wrap, ReferenceSample};

/// Gains of the Kanayama law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KanayamaGains {
    /// K_x: longitudinal gain, 1/s.
    pub k_x: f64,
    /// K_y: lateral gain, 1/m².
    pub k_y: f64,
    /// K_θ: heading gain, 1/m.
    pub k_theta: f64,
}

impl Default for KanayamaGains {
    fn default() -> Self {
        KanayamaGains {
            k_x: 2.0,
            k_y: 16.0,
            k_theta: 8.0,
        }
    }
}

/// Tracking error in the body frame: e_x (ahead), e_y (left), e_θ = θ_r − θ wrapped to (−π, π].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingError {
    /// e_x, m.
    pub x: f64,
    /// e_y, m.
    pub y: f64,
    /// e_θ, rad.
    pub theta: f64,
}

/// The error of pose (x, y, θ) with respect to the reference, in the body frame.
pub fn tracking_error(x: f64, y: f64, theta: f64, reference: &ReferenceSample) -> TrackingError {
    let (s, c) = crate::trig::sin_cos(theta);
    let (dx, dy) = (reference.x - x, reference.y - y);
    TrackingError {
        x: c * dx + s * dy,
        y: -s * dx + c * dy,
        theta: wrap(reference.theta - theta),
    }
}

/// Kanayama's law: v = v_r cos e_θ + K_x e_x, ω = ω_r + v_r K_y e_y + |v_r| K_θ sin e_θ.
/// (The |v_r| keeps the heading term stabilising when reversing, v_r < 0; for v_r > 0 it is the
/// 1990 law.) Returns [v, ω].
pub fn kanayama(
    gains: &KanayamaGains,
    error: &TrackingError,
    reference: &ReferenceSample,
) -> Vector2<f64> {
    let v_r = reference.speed;
    let (sin_e, cos_e) = crate::trig::sin_cos(error.theta);
    Vector2::new(
        v_r * cos_e + gains.k_x * error.x,
        reference.yaw_rate + v_r * gains.k_y * error.y + v_r.abs() * gains.k_theta * sin_e,
    )
}
