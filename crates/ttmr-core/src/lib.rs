//! ttmr-core: the physics of a differential-drive robot towing off-axle trailers on fixed and
//! caster wheels (Amezcua-Semprun, Del Rosario & Chen), derived, corrected and extended.
//!
//! Embedded in a planner: build a [`stepper::Stepper`], roll out a candidate command sequence
//! into a [`stepper::Trajectory`] you keep, and check the floor it sweeps
//! ([`footprint::SweptRegion`]) against the aisle:
//!
//! ```
//! use nalgebra::Vector2;
//! use ttmr_core::footprint::{Body, SweptRegion};
//! use ttmr_core::stepper::{Input, Segment, Stepper, StepperSettings, Trajectory};
//! use ttmr_core::{Dynamics, Layout, Vehicle};
//!
//! // The paper's robot and fixed-casters trailer, paper dynamics, ideal inner loop, 1 ms steps.
//! let vehicle = Vehicle::paper(Layout::FixedCasters);
//! let stepper = Stepper::new(vehicle, Dynamics::Paper, StepperSettings::default())?;
//! // q at the origin heading +x, trailer straight behind, at rest.
//! let start = stepper.state_from_pose([0.0, 0.0, 0.0], &[0.0], [0.0, 0.0])?;
//! // A candidate: 2 s straight at 0.8 m/s, then 2 s curving left (v, ω).
//! let commands = [
//!     Segment { until: 2.0, input: Input::Velocity([0.8, 0.0]) },
//!     Segment { until: 4.0, input: Input::Velocity([0.8, 0.3]) },
//! ];
//! let mut trajectory = Trajectory::new(); // reused: later rollouts do not allocate
//! stepper.rollout(&start, &commands, 4.0, &mut trajectory)?;
//! assert_eq!(trajectory.len(), 4001); // t = 0, 1 ms, …, 4 s
//! // The trailer's swept region, one hull per 20 ms, inside a 3 m wide aisle?
//! let sweep = SweptRegion::of(stepper.model().vehicle(), &trajectory, Body::Trailer(0), 20)?;
//! let aisle = [[-2.0, -1.5], [6.0, -1.5], [6.0, 3.0], [-2.0, 3.0]].map(|[x, y]| Vector2::new(x, y));
//! assert!(sweep.fits_inside(&aisle));
//! println!("the trailer sweeps {:.2} m²", sweep.area());
//! # Ok::<(), ttmr_core::Error>(())
//! ```
//!
//! [`stepper::Stepper::step`] advances one step in your own loop; docs/embedding.md covers
//! threading, determinism, the cost of a rollout and the footprint's accuracy. The scenario-driven
//! path is [`Scenario`] → [`Simulation::run`] → [`Record`].
// Layers, bottom up (docs/architecture.md): numerics, the vehicle and its state, kinematics,
// the model, control, integration, trajectories and footprints, the control tick, the stepper,
// scenarios, resolution, runs, sweeps. A module imports only from modules below it.
pub mod error;
pub mod geometry;
pub mod input;
pub mod lanes;
pub mod location;
pub mod random;
pub mod scalar;
pub mod trig;
pub mod validate;

pub mod state;
pub mod vehicle;

pub(crate) mod chain;
pub mod kinematics;

pub mod energy;
pub mod model;
pub mod placement;

pub mod kanayama;
pub mod reference;
pub mod reversing;

pub mod control;

pub mod integrate;

pub mod footprint;
pub mod sketch;
pub mod trajectory;

pub mod tick;

pub mod stepper;

pub mod mppi;

pub(crate) mod messages;
pub mod scenario;

pub mod resolve;

pub mod simulation;

pub mod sweep;
// Parameter identification from logged runs.
pub mod fit;

pub use error::{Error, Result};
pub use model::{Dynamics, Jacobians, Model, Swivel, Terms};
pub use scenario::Scenario;
pub use simulation::{Event, EventKind, Record, Simulation, Summary};
pub use state::{State, StateLayout, STATE_CAPACITY};
pub use vehicle::{Caster, Layout, Robot, Trailer, Vehicle};
