//! A trajectory: states at fixed times, stored flat, owned and reused by the caller (rollouts
//! write into it, footprints read it).

use crate::error::{Error, Result};
use crate::state::State;

/// States at fixed times, stored flat in the layout of [`crate::state`]; the caller owns it and
/// reuses it across rollouts ([`Trajectory::clear`] keeps the buffers).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    dim: usize,
    times: Vec<f64>,
    states: Vec<f64>,
}

impl Trajectory {
    /// An empty trajectory (no allocation until the first sample).
    pub fn new() -> Self {
        Self::default()
    }

    /// An empty trajectory with room for `samples` states of `dim` components.
    pub fn with_capacity(samples: usize, dim: usize) -> Self {
        Trajectory {
            dim,
            times: Vec::with_capacity(samples),
            states: Vec::with_capacity(samples * dim),
        }
    }

    /// Removes every sample, keeping the allocated buffers.
    pub fn clear(&mut self) {
        self.times.clear();
        self.states.clear();
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Whether there is no sample.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Components per state (the layout length; 0 before the first sample).
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Sample times, s.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// Time of sample `k`, s. Panics if `k >= len()`.
    pub fn time(&self, k: usize) -> f64 {
        self.times[k]
    }

    /// State of sample `k` (layout order). Panics if `k >= len()`.
    pub fn state(&self, k: usize) -> &[f64] {
        &self.states[k * self.dim..(k + 1) * self.dim]
    }

    /// Every state in time order.
    pub fn states(&self) -> impl ExactSizeIterator<Item = &[f64]> + '_ {
        // chunks_exact(0) panics; an empty trajectory has no chunks anyway.
        self.states.chunks_exact(self.dim.max(1))
    }

    /// The last state, if any.
    pub fn last_state(&self) -> Option<&[f64]> {
        (!self.is_empty()).then(|| self.state(self.len() - 1))
    }

    /// Appends a sample; every state must have the length of the first
    /// ([`Error::StateLength`] otherwise).
    pub fn push(&mut self, t: f64, state: &[f64]) -> Result<()> {
        if self.is_empty() {
            self.dim = state.len();
        } else if state.len() != self.dim {
            return Err(Error::StateLength {
                expected: self.dim,
                got: state.len(),
                layout: format!("the {} components of the trajectory's states", self.dim),
            });
        }
        self.times.push(t);
        self.states.extend_from_slice(state);
        Ok(())
    }

    pub(crate) fn start(&mut self, dim: usize, samples: usize) {
        self.clear();
        self.dim = dim;
        self.times.reserve(samples);
        self.states.reserve(samples * dim);
    }

    pub(crate) fn push_full(&mut self, t: f64, state: &State) {
        self.push_slice(t, &state.as_slice()[..self.dim]);
    }

    /// Appends a sample of the trajectory's length (unchecked: for rollouts that own the
    /// length).
    pub(crate) fn push_slice(&mut self, t: f64, state: &[f64]) {
        self.times.push(t);
        self.states.extend_from_slice(state);
    }
}
