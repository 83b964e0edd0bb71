//! One MPPI cycle of issue 16's size on one core: 1,024 sampled sequences × 2 s at 20 ms steps
//! (102,400 RK4 steps of the exact model, four-caster trailer, computed-torque inner loop) with
//! the dock scenario's two racks as the map. Built without the `parallel` feature the samples
//! run on one thread; the target is ≥ 50 cycles per second (≤ 20 ms a cycle).

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use ttmr_core::mppi::Planner;
use ttmr_core::{Scenario, Simulation};

fn cycle(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/mppi-reverse-parking.toml"
    );
    let text = std::fs::read_to_string(path).expect("bundled scenario");
    let simulation =
        Simulation::new(&Scenario::from_toml_str(&text).expect("parses")).expect("resolves");
    let resolved = simulation.resolved();
    let mut settings = resolved.planner.clone().expect("an mppi scenario");
    settings.samples = 1024;
    settings.horizon = 2.0;
    settings.step = 0.02;
    let planner = Planner::new(
        resolved.controller_model.clone(),
        &resolved.controller,
        resolved.reference.clone().expect("a reference"),
        settings,
    )
    .expect("planner");
    let state = simulation.initial_state().to_vec();
    let mut group = c.benchmark_group("mppi");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(10));
    group.bench_function("cycle-1024x100-exact-four-casters", |b| {
        b.iter_batched(
            || planner.clone(),
            |mut planner| black_box(planner.plan(1.0, &state).expect("plans")),
            criterion::BatchSize::LargeInput,
        )
    });
    group.finish();
}

criterion_group!(benches, cycle);
criterion_main!(benches);
