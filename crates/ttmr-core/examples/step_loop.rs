//! The smallest "step in my own loop" embedding: a planner's control loop at 100 Hz that reads
//! the state, decides a velocity command, and advances the model by one step per tick.
//!
//! Run with `cargo run --release -p ttmr-core --example step_loop`.

use ttmr_core::stepper::{Input, Stepper, StepperSettings};
use ttmr_core::{Dynamics, Layout, Vehicle};

fn main() -> Result<(), ttmr_core::Error> {
    let mut stepper = Stepper::new(
        Vehicle::paper(Layout::FourCasters),
        Dynamics::Paper,
        StepperSettings::default(),
    )?;
    // Robot at the origin heading +x, trailer straight behind, at rest.
    let start = stepper.state_from_pose([0.0, 0.0, 0.0], &[0.0], [0.0, 0.0])?;
    stepper.set_state(&start)?;

    let dt = 0.01;
    for tick in 0..500 {
        let t = tick as f64 * dt;
        // Your logic here: ramp up to 0.8 m/s, and weave for a while.
        let v = (0.4 * t).min(0.8);
        let omega = if t > 1.0 { 0.5 * (0.8 * t).sin() } else { 0.0 };
        let torque = stepper.step(dt, Input::Velocity([v, omega]))?;

        if tick % 100 == 99 {
            let state = stepper.state(); // [x_n, y_n, θ_n, θ_q, Ψ_1..Ψ_4, v_q, ω_q]
            let corners = stepper.outlines().trailers()[0];
            println!(
                "t = {:.2} s: n = ({:+.3}, {:+.3}) m, hitch {:+.3} rad, v_q {:.3} m/s, \
                 torques [{:+.2}, {:+.2}] N·m, trailer front-left corner ({:+.3}, {:+.3})",
                stepper.time(),
                state[0],
                state[1],
                state[2] - state[3],
                state[8],
                torque[0],
                torque[1],
                corners[0].x,
                corners[0].y,
            );
        }
    }
    Ok(())
}
