//! Lane runs (issue 16): simulations that share a layout, dynamics variant and swivel switch
//! and step by RK4 go [`lane_width`] at a time through one lane model
//! ([`Model::lanes`](crate::model::Model::lanes)), each in its own lane with its own
//! parameters, state, controller, input and step. Per tick the lane model evaluates every
//! lane's plant at once (the observation), each lane's controller decides its input on its
//! own (control laws are scalar), and the first RK4 stage with τ̄_d and the other three stages
//! run in lanes again.
//! Every lane operation is its lane's f64 operation, so each run's record is what it gives
//! alone, bit for bit (its wall time aside). A lane whose run ends (t_end, a jackknife, an
//! error) takes the next run at once; the others do not wait.
//!
//! Batches (`sweep::run_batch`, `Sweep::run_many`, the wheel's `run_batch`) run in lanes where
//! the CPU has AVX2 ([`lanes_pay`]): there the lane model runs in one 256-bit register, and a
//! lane run measured 1.2–1.5× the same runs one by one for one trailer, 1.13–1.22× for a
//! chain of two (docs/performance.md). Where it has AVX-512, eight lanes run in one 512-bit
//! register. With SSE2's two `f64` a register, the packing and
//! unpacking around the scalar controllers cost what the lanes save (0.9–1.07×), so there
//! batches run one by one.

use std::ops::ControlFlow;

use nalgebra::{SVector, Vector2};

use crate::error::{Error, Result};
use crate::integrate::rk4::rk4;
use crate::lanes::{lane, pack, Lanes};
use crate::model::{Dynamics, Evaluation, Isa, Model};
use crate::scenario::Method;
use crate::state::{with_sizes, SizedCall};
use crate::tick::{first_stage, rk4_advanced, Decision};

use super::state::RunState;
use super::{Record, Simulation};

/// The most vehicles a lane run advances together on this CPU: eight where it has AVX-512 (F,
/// DQ and VL: one 512-bit register of `f64`), else four (one AVX2 register). `run_all` takes
/// eight only for eight runs or more of one trailer; fewer, and chains, run in four.
pub fn lane_width() -> usize {
    if Isa::detect() == Isa::Avx512 {
        8
    } else {
        4
    }
}

/// Whether runs go faster in the lanes of [`run_all`] than one by one on this CPU: it has
/// AVX2 (or AVX-512), which the lane kernels are compiled for at run time
/// (docs/performance.md, "Batches in lanes": 1.2–1.5× for one trailer, whose model is inlined
/// into the kernels, 1.13–1.22× for a chain of two, with AVX2). Batches use lanes only then.
pub fn lanes_pay() -> bool {
    Isa::detect() >= Isa::Avx2
}

/// Runs `simulations` on this thread; result i is what `simulations[i].run_with_progress`
/// gives, bit for bit except the wall time. Those that can share lanes with others (RK4,
/// dynamic, no MPPI planner, the same layout, variant and swivel switch) run [`lane_width`] at
/// a time; the rest one by one. `progress(t)` is called after every tick of every run and with
/// 0 before each run starts; a `Break` stops the run it came from with
/// [`Error::Interrupted`] (a front end's cancel flag stays set, so every run after it stops
/// too).
pub fn run_all(
    simulations: &[&Simulation],
    progress: &mut dyn FnMut(f64) -> ControlFlow<()>,
) -> Vec<Result<Record>> {
    run_all_on(simulations, progress, Isa::detect())
}

/// [`run_all`] with the lane kernels of `isa`, which the CPU must have.
fn run_all_on(
    simulations: &[&Simulation],
    progress: &mut dyn FnMut(f64) -> ControlFlow<()>,
    isa: Isa,
) -> Vec<Result<Record>> {
    let mut results: Vec<Option<Result<Record>>> = simulations.iter().map(|_| None).collect();
    // Groups of runs that share a lane model, by their first run's model.
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (i, simulation) in simulations.iter().enumerate() {
        if !lane_ready(simulation) {
            continue;
        }
        let model = simulation.model();
        match groups
            .iter_mut()
            .find(|g| simulations[g[0]].model().shares_lanes_with(model))
        {
            Some(group) => group.push(i),
            None => groups.push(vec![i]),
        }
    }
    for group in groups.iter().filter(|g| g.len() > 1) {
        let members: Vec<&Simulation> = group.iter().map(|&i| simulations[i]).collect();
        let layout = members[0].model().layout();
        let outcomes = with_sizes(
            layout,
            LaneRun {
                simulations: &members,
                progress: &mut *progress,
                isa,
            },
        );
        for (&i, outcome) in group.iter().zip(outcomes) {
            results[i] = Some(outcome);
        }
    }
    for (i, result) in results.iter_mut().enumerate() {
        if result.is_none() {
            *result = Some(if progress(0.0).is_break() {
                Err(Error::Interrupted { t: 0.0 })
            } else {
                simulations[i].run_with_progress(progress)
            });
        }
    }
    results
        .into_iter()
        .map(|r| r.unwrap_or(Err(Error::Interrupted { t: 0.0 })))
        .collect()
}

/// Whether a simulation can run in a lane: RK4 (every lane takes the same stages), dynamic
/// (a kinematic tick sets the speeds before its first stage) and without a planner.
fn lane_ready(simulation: &Simulation) -> bool {
    let resolved = simulation.resolved();
    resolved.integrator.method == Method::Rk4
        && resolved.plant.dynamics() != Dynamics::Kinematic
        && resolved.planner.is_none()
}

/// The lane run of simulations that share a lane model, at the sizes of their layout.
struct LaneRun<'s, 'p> {
    simulations: &'p [&'s Simulation],
    progress: &'p mut dyn FnMut(f64) -> ControlFlow<()>,
    /// The instruction set of the kernels (this CPU's, or one it has).
    isa: Isa,
}

/// A lane's run, and the tick it is in.
struct Slot<'s, const U: usize, const N: usize> {
    /// The run's index in the group.
    index: usize,
    run: RunState<'s, U, N>,
    /// The tick's decision (its first stage and τ̄_d not yet given), the time it integrates
    /// to and whether it is the run's last (only recorded).
    decision: Option<(Decision<U, N>, f64, bool)>,
}

impl SizedCall for LaneRun<'_, '_> {
    type Output = Vec<Result<Record>>;

    fn call<const U: usize, const N: usize>(self) -> Vec<Result<Record>> {
        // Eight lanes only for one trailer (whose model is inlined into the kernels: a chain's
        // is not, and ran slower in eight lanes than in four) and eight runs or more (fewer run
        // in four, with AVX2, so that no more than three lanes idle).
        let one_trailer = self.simulations[0].model().layout().trailers == 1;
        match self.isa {
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 if one_trailer && self.simulations.len() >= 8 => {
                self.run::<U, N, 8>(Kernels::eight())
            }
            isa => self.run::<U, N, 4>(Kernels::four(isa)),
        }
    }
}

impl LaneRun<'_, '_> {
    /// The lane run, L runs at a time through `kernels`.
    fn run<const U: usize, const N: usize, const L: usize>(
        self,
        kernels: Kernels<U, N, L>,
    ) -> Vec<Result<Record>> {
        let LaneRun {
            simulations,
            progress,
            ..
        } = self;
        let mut results: Vec<Option<Result<Record>>> = simulations.iter().map(|_| None).collect();
        let mut queue = 0..simulations.len();
        let mut slots: [Option<Slot<'_, U, N>>; L] = std::array::from_fn(|_| None);
        // Each lane's model, state, input and step (an idle lane keeps its
        // last: lanes do not mix, so whatever it computes touches no other lane).
        let mut models: [&Model; L] = [simulations[0].model(); L];
        let mut lane_model = None;
        let mut states = [SVector::<f64, N>::zeros(); L];
        let mut inputs = [Vector2::<f64>::zeros(); L];
        let mut steps = [0.0; L];
        loop {
            // Idle lanes take the next runs.
            let mut changed = false;
            for (k, slot) in slots.iter_mut().enumerate() {
                while slot.is_none() {
                    let Some(index) = queue.next() else { break };
                    if progress(0.0).is_break() {
                        results[index] = Some(Err(Error::Interrupted { t: 0.0 }));
                        continue;
                    }
                    match RunState::new(simulations[index].resolved()) {
                        Ok(run) => {
                            states[k] = run.y;
                            models[k] = simulations[index].model();
                            *slot = Some(Slot {
                                index,
                                run,
                                decision: None,
                            });
                            changed = true;
                        }
                        Err(e) => results[index] = Some(Err(e)),
                    }
                }
            }
            if slots.iter().all(Option::is_none) {
                break;
            }
            if changed {
                lane_model = match Model::<Lanes<L>>::lanes(&models) {
                    Ok(model) => Some(model),
                    Err(e) => {
                        // Not reached for runs that `shares_lanes_with` grouped.
                        for slot in slots.iter_mut().filter_map(Option::take) {
                            results[slot.index] = Some(Err(Error::simulation(
                                slot.run.t,
                                format!("no lane model: {e}"),
                            )));
                        }
                        None
                    }
                };
            }
            let Some(lane_model) = lane_model.as_ref() else {
                continue;
            };
            // Stage one: every lane's plant observed at once, then each lane decides its input.
            let packed = pack(&states);
            let observed = kernels.observe(lane_model, &packed);
            let layout = lane_model.layout();
            for (k, slot) in slots.iter_mut().enumerate() {
                let Some(s) = slot.as_mut() else { continue };
                let last = match s.run.begin() {
                    Ok(last) => last,
                    Err(e) => {
                        results[s.index] = Some(Err(e));
                        *slot = None;
                        continue;
                    }
                };
                let decision = s.run.decide_input(&observed.lane(k, layout));
                // The last tick is only recorded: its lane integrates nothing that is read.
                let t_next = if last { s.run.t } else { s.run.next_time() };
                steps[k] = t_next - s.run.t;
                // decision.state is the state observed (dynamic plants: `lane_ready`).
                inputs[k] = decision.input;
                s.decision = Some((decision, t_next, last));
            }
            if slots.iter().all(Option::is_none) {
                continue;
            }
            // The first stages with τ̄_d, and stages two to four, in lanes, each lane with its
            // own step.
            let input = pack(&inputs);
            let step = [
                Lanes(steps.map(|h| 0.5 * h)),
                Lanes(steps),
                Lanes(steps.map(|h| h / 6.0)),
            ];
            let (first_stages, tau_d, next) =
                kernels.stages(lane_model, &observed, &packed, &input, step);
            for (k, slot) in slots.iter_mut().enumerate() {
                let Some(s) = slot.as_mut() else { continue };
                // The decision stays in its slot: moving it out was a `memcpy` call per lane
                // and tick, whose stores the reads of it below waited for.
                let Some((decision, t_next, last)) = s.decision.as_mut() else {
                    continue;
                };
                let (t_next, last) = (*t_next, *last);
                decision.derivative = lane(&first_stages, k);
                decision.tau_d = lane(&tau_d, k);
                let decision = &*decision;
                let run = &mut s.run;
                run.decided(decision, last);
                if last {
                    if let Some(s) = slot.take() {
                        results[s.index] = Some(Ok(s.run.finish()));
                    }
                    continue;
                }
                let jackknife_angle = Some(run.jackknife_angle());
                let outcome = rk4_advanced(
                    run.plant.model,
                    decision,
                    lane(&next, k),
                    run.t,
                    steps[k],
                    jackknife_angle,
                )
                .and_then(|advanced| run.advanced(decision, advanced, t_next, progress));
                match outcome {
                    Ok(false) => states[k] = run.y,
                    Ok(true) => {
                        if let Some(s) = slot.take() {
                            results[s.index] = Some(Ok(s.run.finish()));
                        }
                    }
                    Err(e) => {
                        results[s.index] = Some(Err(e));
                        *slot = None;
                    }
                }
            }
        }
        results
            .into_iter()
            .map(|r| r.unwrap_or(Err(Error::Interrupted { t: 0.0 })))
            .collect()
    }
}

/// The two computations of a lane tick in lanes, compiled for the widest instruction set the
/// CPU has (detected at run time): the model's one-trailer path is inlined into them
/// ([`Model::evaluate_inlined`], [`Model::state_derivative_inlined`]), so its four lanes run
/// in one AVX2 register (its eight in one AVX-512 register) instead of two SSE2 registers
/// (four). Every lane operation is the same IEEE-754 operation either way (no kernel contracts
/// a multiply and an add), so the bits are the same.
struct Kernels<const U: usize, const N: usize, const L: usize> {
    /// [`observe`], compiled for the instruction set the kernels were chosen for.
    observe: ObserveKernel<U, N, L>,
    /// [`stages`], likewise.
    stages: StagesKernel<U, N, L>,
}

/// The signature of [`observe`] and its compilations.
type ObserveKernel<const U: usize, const N: usize, const L: usize> =
    unsafe fn(&Model<Lanes<L>>, &SVector<Lanes<L>, N>) -> Evaluation<U, Lanes<L>>;

/// The signature of [`stages`] and its compilations.
type StagesKernel<const U: usize, const N: usize, const L: usize> = unsafe fn(
    &Model<Lanes<L>>,
    &Evaluation<U, Lanes<L>>,
    &SVector<Lanes<L>, N>,
    &Vector2<Lanes<L>>,
    [Lanes<L>; 3],
) -> Stages<U, N, L>;

/// What [`stages`] gives every lane: the first RK4 stage, τ̄_d with it (eqs 21–23) and the
/// state one step on.
type Stages<const U: usize, const N: usize, const L: usize> = (
    SVector<Lanes<L>, N>,
    SVector<Lanes<L>, U>,
    SVector<Lanes<L>, N>,
);

impl<const U: usize, const N: usize> Kernels<U, N, 4> {
    /// Four lanes: with AVX2 where `isa` (this CPU's) has it, else SSE2.
    fn four(isa: Isa) -> Self {
        #[cfg(target_arch = "x86_64")]
        if isa >= Isa::Avx2 {
            return Kernels {
                observe: observe_avx2::<U, N, 4>,
                stages: stages_avx2::<U, N, 4>,
            };
        }
        let _ = isa;
        Kernels {
            observe: observe::<U, N, 4>,
            stages: stages::<U, N, 4>,
        }
    }
}

#[cfg(target_arch = "x86_64")]
impl<const U: usize, const N: usize> Kernels<U, N, 8> {
    /// Eight lanes with AVX-512: only for a CPU that has it ([`Isa::Avx512`]).
    fn eight() -> Self {
        Kernels {
            observe: observe_avx512::<U, N, 8>,
            stages: stages_avx512::<U, N, 8>,
        }
    }
}

impl<const U: usize, const N: usize, const L: usize> Kernels<U, N, L> {
    /// Every lane's plant at its state (zero input): the observation, from which [`stages`]
    /// gives the first RK4 stage under each lane's input.
    fn observe(
        &self,
        lane_model: &Model<Lanes<L>>,
        state: &SVector<Lanes<L>, N>,
    ) -> Evaluation<U, Lanes<L>> {
        // SAFETY: `four` and `eight` chose kernels of an instruction set this CPU has.
        unsafe { (self.observe)(lane_model, state) }
    }

    /// The first RK4 stage under `input` from the lanes' observation at `state` (with τ̄_d),
    /// then stages two to four, each lane with its own step (`step` = [h/2, h, h/6]): what
    /// `first_stage` and `rk4_step_from` give each lane, bit for bit.
    fn stages(
        &self,
        lane_model: &Model<Lanes<L>>,
        observed: &Evaluation<U, Lanes<L>>,
        state: &SVector<Lanes<L>, N>,
        input: &Vector2<Lanes<L>>,
        step: [Lanes<L>; 3],
    ) -> Stages<U, N, L> {
        // SAFETY: as in `observe`.
        unsafe { (self.stages)(lane_model, observed, state, input, step) }
    }
}

/// `observe` and `stages` compiled for one instruction set: `$observe` and `$stages`, with
/// the target features `$features` (`$name` in their docs).
macro_rules! compiled_kernels {
    ($observe:ident, $stages:ident, $features:literal, $name:literal) => {
        #[doc = concat!("[`observe`] compiled with ", $name, ".")]
        ///
        /// # Safety
        #[doc = concat!("The CPU must have ", $name, ".")]
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        unsafe fn $observe<const U: usize, const N: usize, const L: usize>(
            lane_model: &Model<Lanes<L>>,
            state: &SVector<Lanes<L>, N>,
        ) -> Evaluation<U, Lanes<L>> {
            observe(lane_model, state)
        }

        #[doc = concat!("[`stages`] compiled with ", $name, ".")]
        ///
        /// # Safety
        #[doc = concat!("The CPU must have ", $name, ".")]
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        unsafe fn $stages<const U: usize, const N: usize, const L: usize>(
            lane_model: &Model<Lanes<L>>,
            observed: &Evaluation<U, Lanes<L>>,
            state: &SVector<Lanes<L>, N>,
            input: &Vector2<Lanes<L>>,
            step: [Lanes<L>; 3],
        ) -> Stages<U, N, L> {
            stages(lane_model, observed, state, input, step)
        }
    };
}

compiled_kernels!(observe_avx2, stages_avx2, "avx2", "AVX2");
compiled_kernels!(
    observe_avx512,
    stages_avx512,
    "avx512f,avx512dq,avx512vl",
    "AVX-512 F, DQ and VL"
);

/// [`Kernels::observe`]'s body, always inlined (into the AVX2 and AVX-512 functions too).
#[inline(always)]
fn observe<const U: usize, const N: usize, const L: usize>(
    lane_model: &Model<Lanes<L>>,
    state: &SVector<Lanes<L>, N>,
) -> Evaluation<U, Lanes<L>> {
    lane_model.evaluate_inlined::<U, N, Lanes<L>>(state, &Vector2::zeros())
}

/// [`Kernels::stages`]'s body, always inlined: `first_stage` and `rk4!` expand the model here
/// (a closure would be compiled on its own, without AVX2).
#[inline(always)]
fn stages<const U: usize, const N: usize, const L: usize>(
    lane_model: &Model<Lanes<L>>,
    observed: &Evaluation<U, Lanes<L>>,
    state: &SVector<Lanes<L>, N>,
    input: &Vector2<Lanes<L>>,
    step: [Lanes<L>; 3],
) -> Stages<U, N, L> {
    let (first, tau_d) = first_stage(lane_model, observed, state, input);
    let next = rk4!(
        |_time, at| lane_model.state_derivative_inlined(at, input),
        Some(first),
        [0.0; 3],
        state,
        step
    );
    (first, tau_d, next)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulation::load_with;

    /// The bundled `name` with `overrides` (dotted keys and TOML values, as `--set` gives them).
    fn bundled(name: &str, overrides: &[(&str, &str)]) -> Simulation {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios");
        let text = std::fs::read_to_string(format!("{root}/{name}.toml")).expect("bundled");
        let values: Vec<(String, toml::Value)> = overrides
            .iter()
            .map(|(key, value)| {
                let table: toml::Table = format!("v = {value}").parse().expect("a TOML value");
                (key.to_string(), table["v"].clone())
            })
            .collect();
        let loader = |p: &str| std::fs::read_to_string(format!("{root}/{p}"));
        load_with(&text, name, name, &loader, &values)
            .expect("scenario")
            .1
    }

    #[test]
    fn every_lane_width_gives_each_run_alone_bit_for_bit() {
        // Eleven runs of the sharp turns with parameters, steps and ends varied (so that eight
        // lanes take them where the CPU has AVX-512, then three more as lanes free up), and
        // three reversing runs (another layout: four lanes) that jackknife at different times.
        // Each instruction set this CPU has runs them: SSE2 and AVX2 in four lanes, AVX-512
        // in eight.
        let mut batch = Vec::new();
        for k in 0..11 {
            let mass = format!("{}", 6.0 + 0.4 * k as f64);
            let end = format!("{}", 0.6 + 0.05 * k as f64);
            let dt = if k % 3 == 2 { "0.002" } else { "0.001" };
            batch.push(bundled(
                "paper-sharp-turns",
                &[
                    ("stop.t_end", &end),
                    ("vehicle.trailer.body_mass", &mass),
                    ("integrator.dt", dt),
                ],
            ));
        }
        for angle in ["0.25", "0.2", "0.17"] {
            batch.push(bundled(
                "reverse",
                &[("stop.t_end", "4.0"), ("stop.jackknife_angle", angle)],
            ));
        }
        let alone: Vec<Record> = batch.iter().map(|s| s.run().expect("runs")).collect();
        let refs: Vec<&Simulation> = batch.iter().collect();
        let sharing = |i: usize| refs[i].model().shares_lanes_with(refs[0].model());
        assert!(
            (0..11).all(sharing) && !(11..14).any(sharing),
            "two lane models"
        );
        for isa in Isa::here_from(Isa::Sse2) {
            let results = run_all_on(&refs, &mut |_| ControlFlow::Continue(()), isa);
            for (i, (result, alone)) in results.iter().zip(&alone).enumerate() {
                let got = result.as_ref().expect("runs");
                assert_eq!(got.columns, alone.columns);
                for (k, (a, b)) in got.data.iter().zip(&alone.data).enumerate() {
                    let same = a.len() == b.len()
                        && a.iter().zip(b).all(|(a, b)| a.to_bits() == b.to_bits());
                    assert!(same, "{isa:?}: run {i}, column {}", got.columns[k]);
                }
                let (mut a, mut b) = (got.summary.clone(), alone.summary.clone());
                (a.wall_time_s, b.wall_time_s) = (0.0, 0.0);
                assert_eq!(a, b, "{isa:?}: run {i}'s summary");
            }
        }
        let jackknifed = alone
            .iter()
            .filter(|r| !r.summary.events.is_empty())
            .count();
        assert!(jackknifed >= 2, "{jackknifed} reversing runs jackknife");
    }
}
