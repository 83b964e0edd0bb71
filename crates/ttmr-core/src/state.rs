//! State layout: `[x_n, y_n, θ_n, θ_q, (θ_n2..θ_nN), Ψ_1..Ψ_k, v_q, ω_q, (ω_n of free trailers)]`
//! (MODEL-NOTES "State vector"; for one trailer the bracketed parts are absent except ω_n of a
//! `four-casters-free` trailer, which comes last).

use nalgebra::SVector;

use crate::error::{Error, Result};
use crate::vehicle::{Vehicle, MAX_TRAILERS};

/// Capacity of the fixed-size state vector: enough for [`MAX_TRAILERS`] four-caster trailers with
/// free yaw. The active length is [`StateLayout::len`]; the tail is zero.
pub const STATE_CAPACITY: usize = 4 + (MAX_TRAILERS - 1) + 4 * MAX_TRAILERS + 2 + MAX_TRAILERS;

/// The fixed-size state vector used by the integrators.
pub type State = SVector<f64, STATE_CAPACITY>;

/// Where each quantity sits in the state vector of a given vehicle.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StateLayout {
    /// Number of trailers N.
    pub trailers: usize,
    /// Casters of each trailer.
    pub casters_per_trailer: [usize; MAX_TRAILERS],
    /// Whether each trailer's yaw rate is a generalized speed (`four-casters-free`).
    pub free_yaw: [bool; MAX_TRAILERS],
    /// Index of the first caster angle Ψ_1.
    pub first_psi: usize,
    /// Total number of casters k.
    pub casters: usize,
    /// Index of v_q; ω_q follows, then the free trailers' ω_n.
    pub first_speed: usize,
    /// Number of generalized speeds (2 + number of free trailers).
    pub speeds: usize,
}

/// Index of x_n (first trailer's point n).
pub const X_N: usize = 0;
/// Index of y_n.
pub const Y_N: usize = 1;
/// Index of θ_n (first trailer's heading).
pub const THETA_N: usize = 2;
/// Index of θ_q (robot heading).
pub const THETA_Q: usize = 3;

impl StateLayout {
    /// The layout for a (validated) vehicle.
    pub fn new(vehicle: &Vehicle) -> Self {
        let trailers = vehicle.trailers.len().min(MAX_TRAILERS);
        let mut casters_per_trailer = [0; MAX_TRAILERS];
        let mut free_yaw = [false; MAX_TRAILERS];
        for (i, t) in vehicle.trailers.iter().take(trailers).enumerate() {
            casters_per_trailer[i] = t.layout.caster_count();
            free_yaw[i] = !t.layout.constrains_lateral_slip_at_n();
        }
        let casters = casters_per_trailer.iter().sum();
        let first_psi = 4 + trailers - 1;
        let first_speed = first_psi + casters;
        let speeds = 2 + free_yaw.iter().filter(|f| **f).count();
        StateLayout {
            trailers,
            casters_per_trailer,
            free_yaw,
            first_psi,
            casters,
            first_speed,
            speeds,
        }
    }

    /// Number of active state components.
    pub fn len(&self) -> usize {
        self.first_speed + self.speeds
    }

    /// Always false: a state has at least the pose and two speeds.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Index of trailer `i`'s heading θ_n,i (i = 0 is the first trailer).
    pub fn theta_trailer(&self, i: usize) -> usize {
        if i == 0 {
            THETA_N
        } else {
            4 + i - 1
        }
    }

    /// Index of v_q.
    pub fn v_q(&self) -> usize {
        self.first_speed
    }

    /// Index of ω_q.
    pub fn omega_q(&self) -> usize {
        self.first_speed + 1
    }

    /// Column of trailer `i`'s yaw rate among the generalized speeds, if it is free.
    pub fn free_yaw_column(&self, i: usize) -> Option<usize> {
        if !self.free_yaw[i] {
            return None;
        }
        Some(2 + self.free_yaw[..i].iter().filter(|f| **f).count())
    }

    /// Component names in order, e.g. `x_n, y_n, theta_n, theta_q, psi_1, psi_2, v_q, omega_q`.
    pub fn names(&self) -> Vec<String> {
        let mut names: Vec<String> = ["x_n", "y_n", "theta_n", "theta_q"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        for i in 1..self.trailers {
            names.push(format!("theta_n{}", i + 1));
        }
        for j in 0..self.casters {
            names.push(format!("psi_{}", j + 1));
        }
        names.push("v_q".into());
        names.push("omega_q".into());
        for i in 0..self.trailers {
            if self.free_yaw[i] {
                names.push(if self.trailers == 1 {
                    "omega_n".into()
                } else {
                    format!("omega_n{}", i + 1)
                });
            }
        }
        names
    }

    /// `Ok` if a state of `len` components fits this layout, else [`Error::StateLength`] naming
    /// the expected layout.
    pub fn check_length(&self, len: usize) -> Result<()> {
        if len == self.len() {
            Ok(())
        } else {
            Err(Error::StateLength {
                expected: self.len(),
                got: len,
                layout: self.describe(),
            })
        }
    }

    /// The layout as text for error messages: `[x_n, y_n, ...]`.
    pub fn describe(&self) -> String {
        format!("[{}]", self.names().join(", "))
    }
}

/// A computation generic over the number of generalized speeds `U` and the state vector's size
/// `N`, run by [`with_sizes`] at the sizes of a layout.
pub(crate) trait SizedCall {
    /// What the computation returns.
    type Output;
    /// Runs it with `U` speeds in a state vector of `N ≥ layout.len()` slots.
    fn call<const U: usize, const N: usize>(self) -> Self::Output;
}

/// Runs `call` at the sizes of `layout`: the one-trailer layouts' exact state lengths (8, 10 and
/// 11 components: the vector arithmetic of the integrators is a third of the capacity's), every
/// other layout at [`STATE_CAPACITY`]. The one place where a layout picks its sizes.
pub(crate) fn with_sizes<C: SizedCall>(layout: &StateLayout, call: C) -> C::Output {
    match (layout.speeds, layout.len()) {
        (2, 8) => call.call::<2, 8>(),
        (2, 10) => call.call::<2, 10>(),
        (3, 11) => call.call::<3, 11>(),
        (2, _) => call.call::<2, STATE_CAPACITY>(),
        (3, _) => call.call::<3, STATE_CAPACITY>(),
        (4, _) => call.call::<4, STATE_CAPACITY>(),
        (5, _) => call.call::<5, STATE_CAPACITY>(),
        _ => call.call::<6, STATE_CAPACITY>(),
    }
}
