//! Right-hand side per variant and layout, one RK4 step, one control tick with the Kanayama
//! controller (RK4 step + controller + recording, measured as a 1 s run per 1,000 ticks), one DP5
//! integration of paper-sharp-turns, full runs of the bundled scenarios, batch throughput, the
//! bundled fit (examples/fit: 5 parameters, a 60 s log at 100 Hz) on one and two threads.
//! `cargo bench --bench speed`; numbers and their meaning: docs/performance.md.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nalgebra::{SVector, Vector2};
use ttmr::integrate::rk4_step;
use ttmr::{simulation, Dynamics, Layout, Model, Scenario, Simulation, Swivel, Vehicle};

/// A moving state, as a vector of N ≥ the layout's length components.
fn state_for<const N: usize>(model: &Model) -> SVector<f64, N> {
    let l = model.layout();
    let mut y = SVector::<f64, N>::zeros();
    y[2] = 0.3;
    for j in 0..l.casters {
        y[l.first_psi + j] = 0.5 + 0.3 * j as f64;
    }
    y[l.v_q()] = 0.5;
    y[l.omega_q()] = 0.4;
    y
}

fn bench_rhs<const N: usize>(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    model: &Model,
    input: Vector2<f64>,
) {
    let y = state_for::<N>(model);
    group.bench_function(name, |b| {
        b.iter(|| model.state_derivative(black_box(&y), black_box(&input)))
    });
}

fn right_hand_side(c: &mut Criterion) {
    // The state vector has the layout's length (8, 10, 11), as Simulation::run and Stepper
    // integrate it; `capacity-29` is the same evaluation on the 29-slot `State`.
    let mut group = c.benchmark_group("rhs");
    for (layout, dynamics) in [
        (Layout::FixedCasters, Dynamics::Paper),
        (Layout::FourCasters, Dynamics::Paper),
        (Layout::FixedCasters, Dynamics::Exact),
        (Layout::FourCasters, Dynamics::Exact),
        (Layout::FourCastersFree, Dynamics::Exact),
        (Layout::FixedCasters, Dynamics::Kinematic),
    ] {
        let model = Model::new(Vehicle::paper(layout), dynamics, Swivel::Modelled).expect("model");
        let input = if dynamics == Dynamics::Kinematic {
            Vector2::new(0.5, 0.4)
        } else {
            Vector2::new(1.0, 1.2)
        };
        let name = format!("{}/{}", dynamics.name(), layout.name());
        match model.layout().len() {
            8 => bench_rhs::<8>(&mut group, &name, &model, input),
            10 => bench_rhs::<10>(&mut group, &name, &model, input),
            _ => bench_rhs::<11>(&mut group, &name, &model, input),
        }
        if layout == Layout::FixedCasters && dynamics == Dynamics::Paper {
            bench_rhs::<29>(&mut group, &format!("{name}/capacity-29"), &model, input);
        }
    }
    group.finish();
}

fn load(name: &str) -> Simulation {
    let path = format!("{}/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("scenario file");
    let (_, simulation) =
        simulation::load(&text, &path, name, &|p| std::fs::read_to_string(p)).expect("scenario");
    simulation
}

fn steps(c: &mut Criterion) {
    let model = Model::new(
        Vehicle::paper(Layout::FixedCasters),
        Dynamics::Paper,
        Swivel::Modelled,
    )
    .expect("model");
    let y = state_for::<8>(&model);
    let tau = Vector2::new(1.0, 1.2);
    c.bench_function("rk4_step/paper/fixed-casters", |b| {
        b.iter(|| {
            let mut f = |_t: f64, s: &SVector<f64, 8>| model.state_derivative(s, &tau);
            rk4_step(&mut f, 0.0, black_box(&y), 1e-3)
        })
    });
}

fn derivatives(c: &mut Criterion) {
    // A and B together by dual numbers (n + 2 seeds), against one f64 right-hand side above; a
    // step Jacobian (RK4 with the ideal inner loop) against one RK4 step; a parameter Jacobian.
    let mut group = c.benchmark_group("jacobians");
    for (layout, dynamics) in [
        (Layout::FixedCasters, Dynamics::Paper),
        (Layout::FourCasters, Dynamics::Paper),
        (Layout::FourCasters, Dynamics::Exact),
        (Layout::FourCastersFree, Dynamics::Exact),
    ] {
        let model = Model::new(Vehicle::paper(layout), dynamics, Swivel::Modelled).expect("model");
        let n = model.layout().len();
        let y = state_for::<29>(&model);
        let state = y.as_slice()[..n].to_vec();
        let tau = Vector2::new(1.0, 1.2);
        let (mut f, mut a, mut b) = (vec![0.0; n], vec![0.0; n * n], vec![0.0; 2 * n]);
        group.bench_function(format!("{}/{}", dynamics.name(), layout.name()), |bench| {
            bench.iter(|| {
                model
                    .jacobians_into(black_box(&state), &tau, &mut f, &mut a, &mut b)
                    .expect("jacobians")
            })
        });
    }
    let model = Model::new(
        Vehicle::paper(Layout::FourCasters),
        Dynamics::Paper,
        Swivel::Modelled,
    )
    .expect("model");
    let y = state_for::<29>(&model);
    let state = y.as_slice()[..model.layout().len()].to_vec();
    let keys = [
        "vehicle.trailer.body_mass",
        "vehicle.trailer.body_inertia",
        "vehicle.trailer.caster.trail",
        "vehicle.trailer.caster.mass",
    ];
    group.bench_function("parameters-4/paper/four-casters", |bench| {
        bench.iter(|| {
            model
                .parameter_jacobian(black_box(&state), &Vector2::new(1.0, 1.2), &keys)
                .expect("parameter jacobian")
        })
    });
    group.finish();
    let mut stepper = ttmr::stepper::Stepper::new(
        Vehicle::paper(Layout::FixedCasters),
        Dynamics::Paper,
        ttmr::stepper::StepperSettings::default(),
    )
    .expect("stepper");
    let y = state_for::<29>(stepper.model());
    let n = stepper.model().layout().len();
    stepper.set_state(&y.as_slice()[..n]).expect("state");
    let mut group = c.benchmark_group("step_jacobians");
    for (name, input) in [
        ("torque", ttmr::stepper::Input::Torque([1.0, 1.2])),
        (
            "velocity-ideal",
            ttmr::stepper::Input::Velocity([0.51, 0.41]),
        ),
    ] {
        group.bench_function(format!("{name}/paper/fixed-casters"), |bench| {
            bench.iter(|| {
                stepper
                    .step_jacobians(1e-3, black_box(input))
                    .expect("step")
            })
        });
    }
    let mut plain = stepper.clone();
    group.bench_function("step-f64/paper/fixed-casters", |bench| {
        bench.iter(|| {
            plain.set_state(&y.as_slice()[..n]).expect("state");
            plain
                .step(1e-3, black_box(ttmr::stepper::Input::Torque([1.0, 1.2])))
                .expect("step")
        })
    });
    group.finish();
}

fn scenario_text(name: &str) -> String {
    let path = format!("{}/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(path).expect("scenario file")
}

fn simulation_from(text: &str) -> Simulation {
    Simulation::new(&Scenario::from_toml_str(text).expect("scenario")).expect("simulation")
}

fn ticks(c: &mut Criterion) {
    // One control tick = observation + Kanayama + ideal inner loop + one RK4 step (+ stats and a
    // recorded row every 20 ticks): a 1 s run of paper-sharp-turns is 1,000 ticks.
    let text = scenario_text("paper-sharp-turns").replace("t_end = 60.0", "t_end = 1.0");
    let simulation = simulation_from(&text);
    let mut group = c.benchmark_group("tick");
    group.throughput(Throughput::Elements(1000));
    group.bench_function("kanayama-ideal-rk4/paper/four-casters", |b| {
        b.iter(|| simulation.run().expect("run"))
    });
    group.finish();
    let dopri = scenario_text("paper-sharp-turns").replace(
        "method = \"rk4\"",
        "method = \"dopri5\"\nrtol = 1e-6\natol = 1e-8",
    );
    let simulation = simulation_from(&dopri);
    let mut group = c.benchmark_group("dopri5");
    group.sample_size(10);
    group.bench_function("paper-sharp-turns-60s", |b| {
        b.iter(|| simulation.run().expect("run"))
    });
    group.finish();
}

fn batch(c: &mut Criterion) {
    let text = scenario_text("paper-sharp-turns").replace("t_end = 60.0", "t_end = 5.0");
    let simulations: Vec<Simulation> = (0..16).map(|_| simulation_from(&text)).collect();
    let mut group = c.benchmark_group("run_batch");
    group.sample_size(10);
    group.throughput(Throughput::Elements(simulations.len() as u64));
    for threads in [1, 2] {
        group.bench_function(format!("16x5s/threads={threads}"), |b| {
            b.iter(|| ttmr::sweep::run_batch(&simulations, Some(threads)).expect("pool"))
        });
    }
    group.finish();
}

fn build(c: &mut Criterion) {
    // A run's set-up from a parsed scenario (`run_batch`, sweeps and fits build one per run):
    // resolving, validating the vehicle, the model, the initial state and the controller.
    let scenario = Scenario::from_toml_str(&scenario_text("paper-sharp-turns")).expect("scenario");
    c.bench_function("simulation_new/paper-sharp-turns", |b| {
        b.iter(|| Simulation::new(black_box(&scenario)).expect("simulation"))
    });
}

fn runs(c: &mut Criterion) {
    // Every bundled scenario (scenarios/*.toml), as `ttmr run` would simulate it.
    let dir = format!("{}/scenarios", env!("CARGO_MANIFEST_DIR"));
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .expect("scenarios directory")
        .filter_map(|entry| {
            let path = entry.expect("directory entry").path();
            (path.extension()? == "toml").then(|| path.file_stem()?.to_str().map(String::from))?
        })
        .collect();
    names.sort();
    let mut group = c.benchmark_group("run");
    group.sample_size(10);
    for name in &names {
        let simulation = load(name);
        group.bench_function(name.as_str(), |b| b.iter(|| simulation.run().expect("run")));
    }
    group.finish();
}

fn fit(c: &mut Criterion) {
    let dir = format!("{}/examples/fit", env!("CARGO_MANIFEST_DIR"));
    let loader = |path: &str| std::fs::read_to_string(format!("{dir}/{path}"));
    let text = loader("fit.toml").expect("fit file");
    let fit = ttmr::fit::Fit::from_toml_str(&text, "fit.toml", &loader).expect("fit");
    let mut group = c.benchmark_group("fit");
    group.sample_size(10);
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        group.bench_function(format!("example-60s-5-parameters/threads={threads}"), |b| {
            b.iter(|| {
                let report = pool
                    .install(|| fit.run(&mut |_| std::ops::ControlFlow::Continue(())))
                    .expect("fit");
                assert!(report.converged && report.iterations <= 20);
                report
            })
        });
    }
    group.finish();
}

criterion_group!(
    benches,
    right_hand_side,
    derivatives,
    steps,
    ticks,
    build,
    runs,
    batch,
    fit
);
criterion_main!(benches);
