//! Cost of one planner rollout — 10 s at 1 kHz (10 000 RK4 steps), a velocity command through
//! the ideal inner loop, paper model, fixed-casters trailer — against `Simulation::run` of the
//! equivalent scenario (a 10 s velocity schedule, recording at 50 Hz), and of its swept footprint.

use std::hint::black_box;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use ttmr_core::footprint::{Body, SweptRegion};
use ttmr_core::stepper::{Input, Segment, Stepper, Trajectory};
use ttmr_core::{Scenario, Simulation};

const SCENARIO: &str = r#"
name = "bench-rollout"
[vehicle]
preset = "paper-fixed-casters"
[model]
dynamics = "paper"
[integrator]
method = "rk4"
dt = 0.001
[control]
type = "velocity-schedule"
inner = "ideal"
segments = [
    { until = 2.0, v = [0.8, 0.0] },
    { until = 6.0, v = [0.8, 0.4] },
    { until = 10.0, v = [0.6, -0.3] },
]
"#;

fn rollout(c: &mut Criterion) {
    let scenario: Scenario = toml::from_str(SCENARIO).expect("bench scenario parses");
    let simulation = Simulation::new(&scenario).expect("bench scenario is valid");
    let stepper = Stepper::from_scenario(&scenario).expect("stepper from the scenario");
    let commands: Vec<Segment> = scenario
        .control
        .segments()
        .iter()
        .filter_map(|s| {
            s.v.map(|v| Segment {
                until: s.until,
                input: Input::Velocity(v),
            })
        })
        .collect();
    let start = stepper.state().to_vec();
    let mut trajectory = Trajectory::new();

    let mut group = c.benchmark_group("rollout-10s-1kHz");
    group.sample_size(20);
    group.measurement_time(Duration::from_secs(4));
    group.warm_up_time(Duration::from_secs(1));
    group.bench_function("stepper-rollout", |b| {
        b.iter(|| {
            stepper
                .rollout(
                    black_box(&start),
                    black_box(&commands),
                    10.0,
                    &mut trajectory,
                )
                .expect("rollout")
        })
    });
    group.bench_function("simulation-run", |b| {
        b.iter(|| simulation.run().expect("run"))
    });
    group.finish();

    stepper
        .rollout(&start, &commands, 10.0, &mut trajectory)
        .expect("rollout");
    let vehicle = stepper.model().vehicle().clone();
    let mut sweep = SweptRegion::new();
    let mut group = c.benchmark_group("sweep-10s");
    group.sample_size(20);
    group.measurement_time(Duration::from_secs(3));
    group.warm_up_time(Duration::from_secs(1));
    // Hulls every 50 ms (4 cm at 0.8 m/s): 200 hulls.
    group.bench_function("trailer-hulls-stride-50", |b| {
        b.iter(|| {
            sweep
                .compute(&vehicle, &trajectory, Body::Trailer(0), 50)
                .expect("sweep")
        })
    });
    sweep
        .compute(&vehicle, &trajectory, Body::Trailer(0), 50)
        .expect("sweep");
    group.bench_function("trailer-area-stride-50", |b| {
        b.iter(|| black_box(&sweep).area())
    });
    group.finish();
}

/// Issue 16's MPPI-sized batch through `Stepper::rollouts`: 1,024 candidates × 100 RK4 steps of
/// 20 ms under their own torques, every state kept, into a reused buffer: one thread, or rayon's
/// global pool with `--features parallel`. Torques go through the lanes of `LaneModel` (eight
/// at a time with AVX-512, four with AVX2, else two on fixed casters). Each `…-one-at-a-time` row
/// is the scalar path on the same inputs, for the lanes' ratio in the same run: one candidate
/// per call, which is less than a group of lanes.
fn rollouts(c: &mut Criterion) {
    let mut group = c.benchmark_group("rollouts-1024x100-20ms");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(5));
    group.warm_up_time(Duration::from_secs(1));
    for (name, layout, dynamics) in [
        ("paper-fixed-casters", "paper-fixed-casters", "paper"),
        ("exact-fixed-casters", "paper-fixed-casters", "exact"),
        ("exact-four-casters", "paper-four-casters", "exact"),
    ] {
        let text = format!(
            "[vehicle]\npreset = \"{layout}\"\n[model]\ndynamics = \"{dynamics}\"\n\
             swivel_disturbance = true\n[integrator]\nmethod = \"rk4\"\ndt = 0.02\n\
             [control]\ntype = \"torque-schedule\"\n\
             segments = [{{ until = 2.0, tau = [2.0, 2.2] }}]\n"
        );
        let scenario: Scenario = toml::from_str(&text).expect("bench scenario parses");
        let stepper = Stepper::from_scenario(&scenario).expect("stepper from the scenario");
        let (candidates, steps) = (1024, 100);
        let inputs: Vec<Input> = (0..candidates * steps)
            .map(|i| {
                let scale = 1.0 + 0.1 * ((i / steps) as f64 * 0.37).sin();
                Input::Torque([2.0 * scale, 2.2 * scale])
            })
            .collect();
        let start = stepper.state().to_vec();
        let never = AtomicBool::new(false);
        let mut states = Vec::new();
        group.bench_function(name, |b| {
            b.iter(|| {
                stepper
                    .rollouts(black_box(&start), &inputs, steps, &never, &mut states)
                    .expect("rollouts")
            })
        });
        // The scalar path: one candidate per call is shorter than a group of lanes.
        group.bench_function(format!("{name}-one-at-a-time"), |b| {
            let mut alone = Vec::new();
            b.iter(|| {
                let mut failed = 0;
                for candidate in inputs.chunks(steps) {
                    failed += stepper
                        .rollouts(black_box(&start), candidate, steps, &never, &mut alone)
                        .expect("rollouts")
                        .len();
                }
                failed
            })
        });
    }
    group.finish();
}

criterion_group!(benches, rollout, rollouts);
criterion_main!(benches);
