//! Shared helpers of the physics tests (included with `mod common;`).
#![allow(dead_code)]

use nalgebra::Vector2;
use ttmr_core::integrate::{Dopri5, Dopri5Settings};
use ttmr_core::{Dynamics, Layout, Model, State, Trailer, Vehicle, STATE_CAPACITY};

/// A deterministic pseudo-random stream in [0, 1) (SplitMix64).
pub struct Rng(pub u64);

impl Rng {
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
}

pub fn model(layout: Layout, dynamics: Dynamics, swivel: bool) -> Model {
    Model::new(Vehicle::paper(layout), dynamics, swivel.into()).expect("paper vehicle is valid")
}

/// A chain of `n` trailers of the given layouts behind the paper robot.
pub fn chain(layouts: &[Layout]) -> Vehicle {
    let mut v = Vehicle::paper(layouts[0]);
    v.trailers = layouts.iter().map(|&l| Trailer::paper(l)).collect();
    v
}

/// A random state: headings, caster angles, speeds (free trailer yaw rates too).
pub fn random_state(model: &Model, rng: &mut Rng) -> State {
    let l = model.layout();
    let mut y = State::zeros();
    y[0] = rng.range(-5.0, 5.0);
    y[1] = rng.range(-5.0, 5.0);
    y[3] = rng.range(-3.1, 3.1);
    let mut heading = y[3];
    for i in 0..l.trailers {
        heading += rng.range(-1.2, 1.2);
        y[l.theta_trailer(i)] = heading;
    }
    for j in 0..l.casters {
        y[l.first_psi + j] = rng.range(-3.1, 3.1);
    }
    y[l.v_q()] = rng.range(-1.5, 1.5);
    y[l.omega_q()] = rng.range(-2.0, 2.0);
    for k in 2..l.speeds {
        y[l.first_speed + k] = rng.range(-1.0, 1.0);
    }
    y
}

/// Integrates with DP5 at the given tolerance and zero input, calling `each(t, &y)` after every
/// accepted step.
pub fn integrate(
    model: &Model,
    y0: &State,
    t_end: f64,
    tol: f64,
    mut each: impl FnMut(f64, &State),
) -> State {
    let mut stepper = Dopri5::<STATE_CAPACITY>::new(Dopri5Settings {
        rtol: tol,
        atol: tol,
        h_max: 0.05,
        dim: model.layout().len(),
        ..Default::default()
    })
    .expect("settings");
    let input = Vector2::zeros();
    let mut f = |_t: f64, y: &State| model.state_derivative(y, &input);
    stepper.reset(&mut f, 0.0, y0).expect("start");
    while stepper.t() < t_end {
        stepper.step(&mut f, t_end).expect("step");
        each(stepper.t(), stepper.y());
    }
    *stepper.y()
}

/// Integrates with constant `input` from t = 0 to `t_end` with DP5 at rtol = atol = 1e-12 and
/// returns the end state (steady-state tests).
pub fn settle(model: &Model, y0: &State, input: &Vector2<f64>, t_end: f64) -> State {
    let mut stepper = Dopri5::<STATE_CAPACITY>::new(Dopri5Settings {
        rtol: 1e-12,
        atol: 1e-12,
        dim: model.layout().len(),
        ..Default::default()
    })
    .expect("settings");
    let mut f = |_t: f64, y: &State| model.state_derivative(y, input);
    stepper
        .integrate(&mut f, 0.0, y0, t_end)
        .expect("integrate")
        .0
}

pub fn active(model: &Model, y: &State) -> Vec<f64> {
    y.as_slice()[..model.layout().len()].to_vec()
}
