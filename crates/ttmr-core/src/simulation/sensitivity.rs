//! Trajectory sensitivities of a scenario run (docs/derivatives.md): ∂x(t)/∂p at the record's
//! samples, by dual numbers through the run's own ticks.

use std::sync::Arc;

use super::Simulation;
use crate::error::{Error, Result};
use crate::scenario::Method;
use crate::stepper::{Rolled, Sensitivities, Source, Stepper, StepperSettings};

impl Simulation {
    /// ∂x(t)/∂p of this run at its record's sample times (t = 0, every `output.rate_hz`
    /// sample and the end) for each of `keys`: vehicle parameters of the plant by their scenario
    /// keys (the controller's constants held) or `initial.NAME` for initial-state components
    /// (see [`Stepper::sensitivities`]). The run must integrate by RK4 (`integrator.method =
    /// "rk4"`), without a `[disturbance]`; it runs to `stop.t_end` (a jackknife does not stop
    /// it). The states agree with [`Simulation::run`]'s to rounding (a run's step is t_next − t).
    pub fn sensitivities(&self, keys: &[&str]) -> Result<Sensitivities> {
        let resolved = &self.resolved;
        if resolved.integrator.method != Method::Rk4 {
            return Err(Error::invalid(
                "integrator.method",
                "\"dopri5\"",
                "sensitivities are carried through fixed RK4 steps: set integrator.method = \"rk4\"",
            ));
        }
        let noise = &resolved.torque_noise;
        if noise.sigma != 0.0
            || noise.bias != nalgebra::Vector2::zeros()
            || resolved.plant.vehicle() != resolved.controller_model.vehicle()
        {
            return Err(Error::scenario(
                "sensitivities need a run without a [disturbance] (torque noise, payload or \
                 wheel-radius error): remove it",
            ));
        }
        let (dt, t_end) = (resolved.integrator.dt, resolved.stop.t_end);
        let settings = StepperSettings {
            dt,
            inner: resolved.controller.inner,
            limits: resolved.controller.limits,
        };
        let stepper = Stepper::from_model(Arc::new(resolved.plant.clone()), settings)?;
        let steps = (t_end / dt).ceil() as usize;
        let every = resolved.record_every as usize;
        let times = (0..=steps)
            .filter(|&k| k % every == 0 || k == steps)
            .map(|k| k as f64 * dt)
            .collect();
        let rolled = Rolled::Ticks {
            source: Source::Own(resolved.reference.as_ref()),
            steps,
            every,
            dt,
        };
        stepper.sensitivities_with(
            &resolved.initial,
            resolved.controller.clone(),
            rolled,
            times,
            keys,
        )
    }
}
