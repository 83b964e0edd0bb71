//! The model of L vehicles in SIMD lanes ([`Model::lanes`], issue 16): one `Model<Lanes<L>>`
//! whose lane i holds vehicle i's constants.

use std::cell::{Cell, RefCell};

use super::{Model, ParameterName, Swivel};
use crate::error::{Error, Result};
use crate::lanes::Lanes;

impl<const L: usize> Model<Lanes<L>> {
    /// The L models as one model in lanes: lane i of every constant is `models[i]`'s, so lane i
    /// of [`Model::state_derivative`] (eqs 4, 11–13, 19) at a state in lanes is `models[i]`'s
    /// bit for bit. The models must share the layout (trailers and their wheel arrangements),
    /// the dynamics variant and the swivel switch; their parameters are free. `vehicle()` is
    /// lane 0's.
    pub fn lanes(models: &[&Model; L]) -> Result<Self> {
        let Some(first) = models.first() else {
            return Err(Error::invalid("lanes", 0, "at least one lane"));
        };
        let arrangement =
            |m: &Model| -> Vec<_> { m.vehicle.trailers.iter().map(|t| t.layout).collect() };
        for (i, model) in models.iter().enumerate() {
            if model.layout != first.layout
                || arrangement(model) != arrangement(first)
                || model.dynamics != first.dynamics
                || model.swivel_disturbance != first.swivel_disturbance
            {
                return Err(Error::invalid(
                    "lanes",
                    format!("lane {i}"),
                    "the layout, dynamics and swivel switch of lane 0",
                ));
            }
        }
        let swivel = Swivel::from(first.swivel_disturbance);
        // Every lane's constants in the order the builder lifts them (the same order for one
        // layout and variant: the names are checked).
        let mut lifted: Vec<Vec<(ParameterName, f64)>> = Vec::with_capacity(L);
        for model in models {
            let values = RefCell::new(Vec::new());
            Model::build(
                model.vehicle.clone(),
                model.dynamics,
                swivel,
                &|name, value| {
                    values.borrow_mut().push((name, value));
                    value
                },
            )?;
            lifted.push(values.into_inner());
        }
        let names = |lane: &Vec<(ParameterName, f64)>| -> Vec<ParameterName> {
            lane.iter().map(|&(name, _)| name).collect()
        };
        if lifted.iter().any(|lane| names(lane) != names(&lifted[0])) {
            return Err(Error::invalid(
                "lanes",
                "the vehicles",
                "one layout in every lane",
            ));
        }
        let next = Cell::new(0);
        let model = Model::build(first.vehicle.clone(), first.dynamics, swivel, &|_, _| {
            let k = next.get();
            next.set(k + 1);
            Lanes(std::array::from_fn(|i| lifted[i][k].1))
        })?;
        // The builder's one branch on a value (a body's centre of mass only where it has mass)
        // was taken on lane 0: every lane must take it the same way.
        let bodies = std::iter::once(&model.robot_body).chain(&model.trailer_bodies);
        for body in bodies {
            let massive = body.mass.0.map(|m| m > 0.0);
            if massive.iter().any(|&m| m != massive[0]) {
                return Err(Error::invalid(
                    "lanes",
                    "the vehicles",
                    "bodies massive in every lane or in none",
                ));
            }
        }
        Ok(model)
    }
}
