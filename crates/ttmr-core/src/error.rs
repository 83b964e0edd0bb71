//! The one error type of ttmr-core. Front ends map it once (CLI: exit status and message;
//! Python: `ScenarioError` / `SimulationError`).

use thiserror::Error;

use crate::location::locate_key;

/// Everything that can go wrong in ttmr-core.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// A physical parameter has an impossible value (field is the dotted TOML key).
    #[error("{}{field} = {value}: {rule}", location.as_ref().map(|l| format!("{l}: ")).unwrap_or_default())]
    InvalidParameter {
        /// `file:line:column` of the key in the scenario text, when known.
        location: Option<String>,
        /// Dotted TOML key, e.g. `vehicle.trailer.hitch_to_axle`.
        field: String,
        /// The offending value as written.
        value: String,
        /// What was expected, e.g. "must be > 0 m".
        rule: String,
    },
    /// A scenario could not be read: malformed TOML, unknown key, wrong type, bad combination.
    #[error("{}{message}", location.as_ref().map(|l| format!("{l}: ")).unwrap_or_default())]
    Scenario {
        /// `line:column` (1-based) in the scenario text, when known.
        location: Option<String>,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A state vector of the wrong length was given for a model.
    #[error("state has {got} components, expected {expected}: {layout}")]
    StateLength {
        /// Number of components the model needs.
        expected: usize,
        /// Number of components given.
        got: usize,
        /// The expected layout, e.g. `[x_n, y_n, theta_n, theta_q, psi_1, psi_2, v_q, omega_q]`.
        layout: String,
    },
    /// The run was stopped from outside (Ctrl-C, a cancelled batch) before it ended.
    #[error("interrupted at t = {t:.6} s")]
    Interrupted {
        /// Simulated time reached when the run stopped, s.
        t: f64,
    },
    /// The integration failed: non-finite state, step-size underflow, singular mass matrix.
    #[error("simulation failed at t = {t:.6} s: {reason}")]
    Simulation {
        /// Simulated time at which the failure happened, s.
        t: f64,
        /// Why, e.g. "step size underflow (h = 1e-14 s)".
        reason: String,
    },
}

impl Error {
    /// Shorthand for [`Error::InvalidParameter`]; the value is quoted as a short, escaped
    /// excerpt ([`crate::input::excerpt`]).
    pub fn invalid(
        field: impl Into<String>,
        value: impl ToString,
        rule: impl Into<String>,
    ) -> Self {
        Error::InvalidParameter {
            location: None,
            field: field.into(),
            value: crate::input::excerpt(&value.to_string()),
            rule: rule.into(),
        }
    }

    /// Shorthand for [`Error::Simulation`].
    pub fn simulation(t: f64, reason: impl Into<String>) -> Self {
        Error::Simulation {
            t,
            reason: reason.into(),
        }
    }

    /// Shorthand for [`Error::Scenario`] without a location.
    pub fn scenario(message: impl Into<String>) -> Self {
        Error::Scenario {
            location: None,
            message: message.into(),
        }
    }
}

impl Error {
    /// Adds `source:line:column` to an error about a key of the scenario text `text` (read from
    /// `source`), where the key can be found in the text.
    pub fn locate(self, text: &str, source: &str) -> Self {
        match self {
            Error::InvalidParameter {
                location: None,
                field,
                value,
                rule,
            } => {
                let location = locate_key(text, &field).map(|l| format!("{source}:{l}"));
                Error::InvalidParameter {
                    location: location.or_else(|| Some(source.to_string())),
                    field,
                    value,
                    rule,
                }
            }
            Error::Scenario { location, message } => Error::Scenario {
                location: Some(match location {
                    Some(l) => format!("{source}:{l}"),
                    None => source.to_string(),
                }),
                message,
            },
            other => other,
        }
    }

    /// Whether the error is about the input (scenario, parameters, state length) rather than a
    /// failure during the simulation.
    pub fn is_input_error(&self) -> bool {
        !matches!(self, Error::Simulation { .. } | Error::Interrupted { .. })
    }
}

/// Result alias of ttmr-core.
pub type Result<T, E = Error> = std::result::Result<T, E>;
