//! ttmr-core: the physics of a differential-drive robot towing off-axle trailers on fixed and
//! caster wheels (Amezcua-Semprun, Del Rosario & Chen), derived, corrected and extended.
pub mod control;
pub mod energy;
pub mod error;
pub mod footprint;
pub mod integrate;
pub mod kanayama;
pub mod kinematics;
pub mod model;
pub mod reference;
pub mod scenario;
pub mod simulation;
pub mod state;
pub mod stepper;
pub mod sweep;
pub mod trig;
pub mod vehicle;

pub(crate) mod chain;

pub use error::{Error, Result};
pub use model::{Dynamics, Model, Terms};
pub use scenario::Scenario;
pub use simulation::{Event, Record, Simulation, Summary};
pub use state::{State, StateLayout, STATE_CAPACITY};
pub use vehicle::{Caster, Layout, Robot, Trailer, Vehicle};
