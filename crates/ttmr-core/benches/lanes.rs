//! SIMD lanes against the scalar path (issue 16): one RK4 step of L vehicles of one layout with
//! their own parameters, as L scalar steps and as one step of `Model<Lanes<L>>` (bit-identical
//! results, crates/ttmr-core/tests/lanes.rs). Throughput is in vehicle-steps; the ratio of the
//! two rows is what lanes gain per core. Then whole runs: 16 runs one by one through the scalar
//! tick against `simulation::run_all` (`lane_width()` at a time, bit-identical records,
//! crates/ttmr-core/tests/lane_runs.rs), 4 s each of the harness scenario, `paper-sharp-turns`
//! and `chain-reverse` (two trailers). `cargo bench -p ttmr-core --bench lanes`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkGroup, Criterion, Throughput};
use nalgebra::{SVector, Vector2};
use ttmr_core::integrate::rk4_step;
use ttmr_core::lanes::{pack, Lanes};
use ttmr_core::simulation::{load, run_all};
use ttmr_core::{Dynamics, Layout, Model, Simulation, Swivel, Vehicle};

/// L models of `layout`, masses and the caster trail moved lane by lane by a few per cent.
fn models<const L: usize>(layout: Layout, dynamics: Dynamics) -> [Model; L] {
    std::array::from_fn(|i| {
        let mut vehicle = Vehicle::paper(layout);
        let scale = 1.0 + 0.03 * i as f64;
        vehicle.robot.body_mass *= scale;
        vehicle.trailers[0].body_mass *= scale;
        vehicle.trailers[0].caster.trail *= scale;
        Model::new(vehicle, dynamics, Swivel::Modelled).expect("model")
    })
}

/// A moving state of `model` with the layout's length N.
fn state<const N: usize>(model: &Model, phase: f64) -> SVector<f64, N> {
    let l = model.layout();
    let mut y = SVector::<f64, N>::zeros();
    y[2] = 0.3 + phase;
    for j in 0..l.casters {
        y[l.first_psi + j] = 0.5 + 0.3 * j as f64 + phase;
    }
    y[l.v_q()] = 0.5;
    y[l.omega_q()] = 0.4;
    y
}

fn bench<const L: usize, const N: usize>(
    group: &mut BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    layout: Layout,
    dynamics: Dynamics,
) {
    let models = models::<L>(layout, dynamics);
    let states: [SVector<f64, N>; L] = std::array::from_fn(|i| state(&models[i], 0.01 * i as f64));
    let torques: [Vector2<f64>; L] =
        std::array::from_fn(|i| Vector2::new(1.0 + 0.01 * i as f64, 1.2));
    let h = 0.001;
    group.throughput(Throughput::Elements(L as u64));
    group.bench_function(format!("{name}/scalar-x{L}"), |b| {
        b.iter(|| {
            let mut out = [SVector::<f64, N>::zeros(); L];
            for i in 0..L {
                out[i] = rk4_step(
                    &mut |_, y| models[i].state_derivative(y, &torques[i]),
                    0.0,
                    black_box(&states[i]),
                    h,
                );
            }
            out
        })
    });
    let refs: [&Model; L] = std::array::from_fn(|i| &models[i]);
    let lanes = Model::<Lanes<L>>::lanes(&refs).expect("one layout");
    let packed = pack(&states);
    let torque = Vector2::new(Lanes(torques.map(|t| t[0])), Lanes(torques.map(|t| t[1])));
    group.bench_function(format!("{name}/lanes-{L}"), |b| {
        b.iter(|| {
            rk4_step(
                &mut |_, y| lanes.state_derivative(y, &torque),
                0.0,
                black_box(&packed),
                h,
            )
        })
    });
}

fn rk4(c: &mut Criterion) {
    let mut group = c.benchmark_group("lanes-rk4");
    bench::<2, 8>(
        &mut group,
        "paper/fixed-casters",
        Layout::FixedCasters,
        Dynamics::Paper,
    );
    bench::<4, 8>(
        &mut group,
        "paper/fixed-casters",
        Layout::FixedCasters,
        Dynamics::Paper,
    );
    bench::<8, 8>(
        &mut group,
        "paper/fixed-casters",
        Layout::FixedCasters,
        Dynamics::Paper,
    );
    bench::<4, 10>(
        &mut group,
        "exact/four-casters",
        Layout::FourCasters,
        Dynamics::Exact,
    );
    bench::<8, 10>(
        &mut group,
        "exact/four-casters",
        Layout::FourCasters,
        Dynamics::Exact,
    );
    group.finish();
}

/// The comparison harness's scenario (tools/compare/run.py): the paper model with fixed
/// casters from rest under constant torques `tau`, RK4 at 1 ms for 4 s, recorded at 100 Hz.
fn harness(tau: f64) -> String {
    format!(
        "name = \"harness\"\n[vehicle]\npreset = \"paper-fixed-casters\"\n[model]\n\
         dynamics = \"paper\"\nswivel_disturbance = true\n[integrator]\nmethod = \"rk4\"\n\
         dt = 0.001\n[control]\ntype = \"torque-schedule\"\n\
         segments = [{{ until = 4.0, tau = [{tau}, 0.6] }}]\n[stop]\nt_end = 4.0\n\
         [output]\nrate_hz = 100.0\n"
    )
}

fn runs(c: &mut Criterion) {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios");
    let loader = |p: &str| std::fs::read_to_string(format!("{dir}/{p}"));
    let sharp = loader("paper-sharp-turns.toml")
        .expect("bundled scenario")
        .replace("t_end = 60.0", "t_end = 4.0");
    let chain = loader("chain-reverse.toml")
        .expect("bundled scenario")
        .replace("t_end = 130.0", "t_end = 4.0");
    let batches: [(&str, Vec<String>); 3] = [
        (
            "harness-open-loop",
            (0..16).map(|i| harness(0.5 + 0.01 * i as f64)).collect(),
        ),
        ("paper-sharp-turns-4s", vec![sharp; 16]),
        ("chain-reverse-4s", vec![chain; 16]),
    ];
    let mut group = c.benchmark_group("lanes-run");
    group.sample_size(10);
    group.throughput(Throughput::Elements(16 * 4000));
    for (name, texts) in &batches {
        let simulations: Vec<Simulation> = texts
            .iter()
            .map(|t| load(t, name, name, &loader).expect("scenario").1)
            .collect();
        let refs: Vec<&Simulation> = simulations.iter().collect();
        group.bench_function(format!("{name}/16-one-by-one"), |b| {
            b.iter(|| {
                for s in &simulations {
                    s.run().expect("run");
                }
            })
        });
        group.bench_function(format!("{name}/16-run_all"), |b| {
            b.iter(|| run_all(&refs, &mut |_| std::ops::ControlFlow::Continue(())))
        });
    }
    group.finish();
}

criterion_group!(benches, rk4, runs);
criterion_main!(benches);
