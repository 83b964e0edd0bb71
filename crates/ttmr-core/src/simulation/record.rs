//! The recorded trajectory of a run: named columns of equal length (the CLI's trajectory.csv),
//! and the one function that names them.

use nalgebra::{SVector, Vector2};
use serde::{Deserialize, Serialize};

use crate::energy::kinetic_energy;
use crate::model::Model;
use crate::reference::ReferenceSample;
use crate::state::{StateLayout, THETA_Q};
use crate::tick::Decision;

use super::metrics::Summary;

/// The name of trailer `i`'s column `base` (i = 0 is the first trailer): `x_n`, `x_n2`, `x_n3`,
/// … — the one suffix rule of every per-trailer name (state, record, metrics).
pub fn trailer_column(base: &str, i: usize) -> String {
    if i == 0 {
        base.to_string()
    } else {
        format!("{base}{}", i + 1)
    }
}

/// The columns of a run's record for a vehicle of `layout`, in CSV order: `t`, the robot's
/// pose, each trailer's n, heading and hitch angle, the casters' Ψ_i, the generalized speeds,
/// torques, τ̄_d, the reference and tracking error, and the kinetic energy.
pub fn columns(layout: &StateLayout) -> Vec<String> {
    let mut c: Vec<String> = ["t", "x_q", "y_q", "theta_q"].map(String::from).to_vec();
    for i in 0..layout.trailers {
        for base in ["x_n", "y_n", "theta_n", "hitch_angle"] {
            c.push(trailer_column(base, i));
        }
    }
    for j in 1..=layout.casters {
        c.push(format!("psi_{j}"));
    }
    c.extend(["v_q", "omega_q"].map(String::from));
    for i in 0..layout.trailers {
        if layout.free_yaw[i] {
            c.push(trailer_column("omega_n", i));
        }
    }
    c.extend(
        [
            "tau_1",
            "tau_2",
            "tau_d_1",
            "tau_d_2",
            "x_ref",
            "y_ref",
            "theta_ref",
            "e_x",
            "e_y",
            "e_theta",
            "kinetic_energy",
        ]
        .map(String::from),
    );
    c
}

/// The state of a row, where q is, and the reference there.
pub(crate) struct Observed<'a, const N: usize> {
    pub state: &'a SVector<f64, N>,
    pub robot_position: Vector2<f64>,
    pub reference: Option<ReferenceSample>,
}

/// The recorded trajectory: named columns of equal length (the CLI's trajectory.csv).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Record {
    /// Column names, in CSV order ([`columns`]).
    pub columns: Vec<String>,
    /// One vector per column.
    pub data: Vec<Vec<f64>>,
    /// Metrics.
    pub summary: Summary,
}

impl Record {
    /// An empty record with the columns of `layout`, room for `samples` rows.
    pub(crate) fn for_layout(layout: &StateLayout, samples: usize) -> Self {
        let columns = columns(layout);
        let data = columns
            .iter()
            .map(|_| Vec::with_capacity(samples))
            .collect();
        Record {
            columns,
            data,
            summary: Summary::default(),
        }
    }

    /// A column by name. Hitch angles of later trailers also answer to their former names
    /// `hitch_angle_2`, … (now `hitch_angle2`, …).
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        let position = |name: &str| self.columns.iter().position(|c| c == name);
        let index = position(name).or_else(|| {
            let number = name.strip_prefix("hitch_angle_")?;
            position(&format!("hitch_angle{number}"))
        })?;
        Some(self.data[index].as_slice())
    }

    /// Number of recorded samples.
    pub fn len(&self) -> usize {
        self.data.first().map(|c| c.len()).unwrap_or(0)
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Appends the row of a tick's decision at time `t` (the state, torques, τ̄_d, reference and
    /// error the controller saw).
    pub(crate) fn push<const U: usize, const N: usize>(
        &mut self,
        model: &Model,
        t: f64,
        decision: &Decision<U, N>,
    ) {
        let observed = Observed {
            state: &decision.state,
            robot_position: decision.robot_position,
            reference: decision.reference,
        };
        self.push_state(model, t, &observed, decision);
    }

    /// Appends a row with the `observed` state at `t` and the input, τ̄_d and error of
    /// `decision` (an event's row: the state where it happened, the input held since the tick).
    pub(crate) fn push_state<const U: usize, const N: usize>(
        &mut self,
        model: &Model,
        t: f64,
        observed: &Observed<'_, N>,
        decision: &Decision<U, N>,
    ) {
        let y = observed.state;
        let layout = model.layout();
        let state = &y.as_slice()[..layout.len()];
        let positions = model.trailer_positions::<U, N>(y);
        let mut column = 0;
        let data = &mut self.data;
        let mut push = |value: f64| {
            data[column].push(value);
            column += 1;
        };
        push(t);
        push(observed.robot_position.x);
        push(observed.robot_position.y);
        push(y[THETA_Q]);
        let mut previous_heading = y[THETA_Q];
        for (i, position) in positions.iter().enumerate().take(layout.trailers) {
            let heading = y[layout.theta_trailer(i)];
            push(position.x);
            push(position.y);
            push(heading);
            push(heading - previous_heading);
            previous_heading = heading;
        }
        for j in 0..layout.casters {
            push(y[layout.first_psi + j]);
        }
        for k in 0..layout.speeds {
            push(y[layout.first_speed + k]);
        }
        push(decision.torque[0]);
        push(decision.torque[1]);
        push(decision.tau_d[0]);
        push(decision.tau_d[1]);
        match &observed.reference {
            Some(r) => {
                push(r.x);
                push(r.y);
                push(r.theta);
            }
            None => {
                push(f64::NAN);
                push(f64::NAN);
                push(f64::NAN);
            }
        }
        push(decision.error.x);
        push(decision.error.y);
        push(decision.error.theta);
        push(kinetic_energy(model, state));
    }
}
