//! Torque rollouts in SIMD lanes (issue 16): [`Stepper::rollouts`](super::Stepper::rollouts)
//! sends a group of torque candidates through one lane model at a time, each lane its
//! candidate's scalar rollout bit for bit, as wide as the CPU's registers: eight lanes in one
//! AVX-512 register where the CPU has AVX-512 (F, DQ and VL), four in one AVX2 register where
//! it has AVX2 (detected at run time, so one build and one wheel run everywhere), else two in
//! the SSE2 register every x86-64 CPU has.
//!
//! The AVX2 and AVX-512 kernels are the same generic code as the two-lane one, compiled again
//! inside `#[target_feature]` functions: the RK4 step (`integrate::rk4::rk4!`, the
//! body of `rk4_step`) and [`Model::state_derivative`]'s one-trailer path are expanded and
//! inlined into them, so the model runs there with their instructions. Lane operations stay
//! IEEE-754 operations of their lane (the compiler never contracts a multiply and an add into
//! a fused one, which AVX-512 has), so every kernel gives the scalar bits.

use nalgebra::SVector;

use crate::integrate::rk4::rk4;
use crate::lanes::{lane, Lanes};
use crate::model::{LaneModel, Model};

use super::Input;

impl LaneModel {
    /// [`width`](LaneModel::width) candidates of torques from `y` (`inputs`: `steps` per
    /// candidate, candidate-major), `steps` RK4 steps of `dt` each, into `rows` ((steps + 1)
    /// states of the layout's length per candidate, as
    /// [`Stepper::rollouts`](super::Stepper::rollouts) writes them). A candidate whose state
    /// turns non-finite keeps NaN rows from there and is reported failed (`true`).
    pub(super) fn roll<const N: usize>(
        &self,
        y: &SVector<f64, N>,
        inputs: &[Input],
        steps: usize,
        dt: f64,
        rows: &mut [f64],
    ) -> Vec<bool> {
        match self {
            LaneModel::Pairs(model) => lane_rollouts(model, y, inputs, steps, dt, rows).to_vec(),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Quads` is only built when `Isa::detect()` said the CPU has AVX2 (or, in the
            // tests, after checking it).
            LaneModel::Quads(model) => unsafe {
                lane_rollouts_avx2(model, y, inputs, steps, dt, rows).to_vec()
            },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Octets` is only built when the CPU has AVX-512 F, DQ and VL (`Isa`), or,
            // in the tests, after checking it.
            LaneModel::Octets(model) => unsafe {
                lane_rollouts_avx512(model, y, inputs, steps, dt, rows).to_vec()
            },
        }
    }
}

/// [`lane_rollouts`] of eight lanes compiled with AVX-512: the model is inlined into it, so
/// all of it runs on 512-bit registers.
///
/// # Safety
/// The CPU must have AVX-512 F, DQ and VL.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl")]
unsafe fn lane_rollouts_avx512<const N: usize>(
    lane_model: &Model<Lanes<8>>,
    y: &SVector<f64, N>,
    inputs: &[Input],
    steps: usize,
    dt: f64,
    rows: &mut [f64],
) -> [bool; 8] {
    lane_rollouts(lane_model, y, inputs, steps, dt, rows)
}

/// [`lane_rollouts`] of four lanes compiled with AVX2: the model is inlined into it
/// ([`Model::state_derivative_inlined`]), so all of it runs on 256-bit registers.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn lane_rollouts_avx2<const N: usize>(
    lane_model: &Model<Lanes<4>>,
    y: &SVector<f64, N>,
    inputs: &[Input],
    steps: usize,
    dt: f64,
    rows: &mut [f64],
) -> [bool; 4] {
    lane_rollouts(lane_model, y, inputs, steps, dt, rows)
}

/// L candidates of torques from `y` through `lane_model` (L copies of the stepper's model):
/// lane c is candidate c's `tick_state` rollout bit for bit (the same first stage and RK4
/// stages, each lane operation its `f64` one); see `LaneModel::roll`. Always inlined, so
/// that [`lane_rollouts_avx2`] and [`lane_rollouts_avx512`] compile all of it with their
/// instruction sets.
#[inline(always)]
fn lane_rollouts<const N: usize, const L: usize>(
    lane_model: &Model<Lanes<L>>,
    y: &SVector<f64, N>,
    inputs: &[Input],
    steps: usize,
    dt: f64,
    rows: &mut [f64],
) -> [bool; L] {
    let dim = lane_model.layout().len();
    let per_candidate = (steps + 1) * dim;
    for c in 0..L {
        rows[c * per_candidate..c * per_candidate + dim].copy_from_slice(&y.as_slice()[..dim]);
    }
    let torque = |c: usize, k: usize, wheel: usize| match inputs[c * steps + k] {
        Input::Torque(tau) => tau[wheel],
        Input::Velocity(_) => f64::NAN, // not given: the caller checks the group is torques
    };
    let mut state = y.map(Lanes::splat);
    let mut failed = [false; L];
    for k in 0..steps {
        let input = nalgebra::Vector2::new(
            Lanes(std::array::from_fn(|c| torque(c, k, 0))),
            Lanes(std::array::from_fn(|c| torque(c, k, 1))),
        );
        // `rk4!`, not `rk4_step`: the model is expanded here, inside the kernel.
        state = rk4!(
            |_time, at| lane_model.state_derivative_inlined(at, &input),
            k as f64 * dt,
            &state,
            dt
        );
        for (c, failed) in failed.iter_mut().enumerate() {
            if *failed {
                continue;
            }
            let next = lane(&state, c);
            let at = c * per_candidate + (k + 1) * dim;
            if next.as_slice()[..dim].iter().all(|v| v.is_finite()) {
                rows[at..at + dim].copy_from_slice(&next.as_slice()[..dim]);
            } else {
                // NaN from the failed step on.
                rows[at..(c + 1) * per_candidate].fill(f64::NAN);
                *failed = true;
            }
        }
    }
    failed
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Dynamics, Isa};
    use crate::state::State;
    use crate::stepper::{Stepper, StepperSettings};
    use crate::vehicle::{Layout, Vehicle};

    /// Rows and failures of `lanes.roll` over `candidates` (a multiple of its width).
    fn roll_all(
        lanes: &LaneModel,
        y: &State,
        inputs: &[Input],
        steps: usize,
        dim: usize,
    ) -> (Vec<u64>, Vec<bool>) {
        let per_candidate = (steps + 1) * dim;
        let width = lanes.width();
        let candidates = inputs.len() / steps;
        let mut rows = vec![0.0; candidates * per_candidate];
        let mut failed = Vec::new();
        for (group, rows) in inputs
            .chunks(width * steps)
            .zip(rows.chunks_mut(width * per_candidate))
        {
            failed.extend(lanes.roll(y, group, steps, 0.02, rows));
        }
        (rows.iter().map(|v| v.to_bits()).collect(), failed)
    }

    #[test]
    fn both_kernels_give_the_same_bits_on_every_one_trailer_layout() {
        // The public rollouts use one kernel per CPU (tests/embedding.rs checks it against
        // stepping); this checks the two-lane SSE2 kernel against the four-lane AVX2 one and
        // the eight-lane AVX-512 one, so that a machine with AVX-512 tests all three. 16
        // candidates (two groups of eight); candidate 5 blows up beside healthy lanes.
        for layout in [Layout::FixedCasters, Layout::FourCasters] {
            for dynamics in [Dynamics::Paper, Dynamics::Exact] {
                let stepper =
                    Stepper::new(Vehicle::paper(layout), dynamics, StepperSettings::default())
                        .expect("paper vehicle");
                let model = stepper.model();
                let dim = model.layout().len();
                let start = stepper
                    .state_from_pose([0.5, 1.0, -0.4], &[0.3], [0.4, 0.0])
                    .expect("pose");
                let mut y = State::zeros();
                y.as_mut_slice()[..dim].copy_from_slice(&start);
                let (candidates, steps) = (16, 40);
                let inputs: Vec<Input> = (0..candidates * steps)
                    .map(|i| {
                        let (c, k) = (i / steps, i % steps);
                        if c == 5 && k >= 15 {
                            Input::Torque([1e300, -1e300])
                        } else {
                            let (c, k) = (c as f64, k as f64);
                            Input::Torque([
                                2.0 * (0.1 * c + 0.05 * k).sin(),
                                1.5 * (0.7 * c - 0.1 * k).cos(),
                            ])
                        }
                    })
                    .collect();
                let pairs = LaneModel::Pairs(Box::new(
                    Model::<Lanes<2>>::lanes(&[model; 2]).expect("lane model"),
                ));
                let (pair_rows, pair_failed) = roll_all(&pairs, &y, &inputs, steps, dim);
                let expected_failed: Vec<bool> = (0..candidates).map(|c| c == 5).collect();
                assert_eq!(pair_failed, expected_failed, "{layout:?} {dynamics:?}");
                #[cfg(target_arch = "x86_64")]
                for isa in Isa::here_from(Isa::Avx2) {
                    let lanes = LaneModel::with_isa(model, isa).expect("one trailer: lanes");
                    let width = lanes.width();
                    assert_eq!(width, if isa == Isa::Avx512 { 8 } else { 4 });
                    let (rows, failed) = roll_all(&lanes, &y, &inputs, steps, dim);
                    assert_eq!(failed, expected_failed, "{layout:?} {dynamics:?}");
                    let first_difference = pair_rows.iter().zip(&rows).position(|(a, b)| a != b);
                    assert_eq!(
                        first_difference, None,
                        "{layout:?} {dynamics:?}: row value, {width} lanes"
                    );
                }
            }
        }
    }

    #[test]
    fn lanes_are_chosen_by_layout_and_instruction_set() {
        let model = |layout| {
            Stepper::new(
                Vehicle::paper(layout),
                Dynamics::Exact,
                StepperSettings::default(),
            )
            .expect("paper vehicle")
            .model()
            .clone()
        };
        let (fixed, four) = (model(Layout::FixedCasters), model(Layout::FourCasters));
        let width = |m: &Model, isa| LaneModel::with_isa(m, isa).map(|l| l.width());
        assert_eq!(width(&fixed, Isa::Sse2), Some(2));
        assert_eq!(
            width(&four, Isa::Sse2),
            None,
            "SSE2 pairs lose on four casters"
        );
        #[cfg(target_arch = "x86_64")]
        {
            assert_eq!(width(&fixed, Isa::Avx2), Some(4));
            assert_eq!(width(&four, Isa::Avx2), Some(4));
            assert_eq!(width(&fixed, Isa::Avx512), Some(8));
            assert_eq!(width(&four, Isa::Avx512), Some(8));
        }
    }
}
