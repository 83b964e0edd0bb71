//! Kanayama's tracking controller (Kanayama, Kimura, Miyazaki & Noguchi, ICRA 1990; the paper's
//! ref. \[13\]) for a unicycle-like body, forward or backward.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::reference::ReferenceSample;
use crate::scalar::Real;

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
/// In any scalar (dual numbers: its derivatives; `f64` by default).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingError<S = f64> {
    /// e_x, m.
    pub x: S,
    /// e_y, m.
    pub y: S,
    /// e_θ, rad.
    pub theta: S,
}

impl<S: Real> TrackingError<S> {
    /// The values (real parts).
    pub fn value(&self) -> TrackingError {
        TrackingError {
            x: self.x.re(),
            y: self.y.re(),
            theta: self.theta.re(),
        }
    }
}

/// The error of pose (x, y, θ) with respect to the reference, in the body frame.
pub fn tracking_error<S: Real>(
    x: S,
    y: S,
    theta: S,
    reference: &ReferenceSample,
) -> TrackingError<S> {
    let (s, c) = theta.sin_cos();
    let (dx, dy) = (S::from(reference.x) - x, S::from(reference.y) - y);
    let heading_error = S::from(reference.theta) - theta;
    TrackingError {
        x: c * dx + s * dy,
        y: -s * dx + c * dy,
        theta: heading_error.wrap_angle(),
    }
}

/// Kanayama's law: v = v_r cos e_θ + K_x e_x, ω = ω_r + v_r K_y e_y + |v_r| K_θ sin e_θ.
/// (The |v_r| keeps the heading term stabilising when reversing, v_r < 0; for v_r > 0 it is the
/// 1990 law.) Returns [v, ω].
pub fn kanayama<S: Real>(
    gains: &KanayamaGains,
    error: &TrackingError<S>,
    reference: &ReferenceSample,
) -> Vector2<S> {
    let v_r = reference.speed;
    let (sin_e, cos_e) = error.theta.sin_cos();
    Vector2::new(
        S::from(v_r) * cos_e + S::from(gains.k_x) * error.x,
        S::from(reference.yaw_rate)
            + S::from(v_r * gains.k_y) * error.y
            + S::from(v_r.abs() * gains.k_theta) * sin_e,
    )
}
