//! `ttmr`: simulator of a differential-drive robot towing off-axle trailers on fixed and caster
//! wheels. This facade re-exports [`ttmr_core`]; see its documentation.
pub use ttmr_core::*;
