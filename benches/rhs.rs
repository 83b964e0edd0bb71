//! Right-hand side per variant and layout, one RK4 step with the Kanayama controller, one DP5
//! integration of paper-sharp-turns, full runs of the bundled scenarios.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector2;
use ttmr::integrate::rk4_step;
use ttmr::{scenario, Dynamics, Layout, Model, Simulation, State, Vehicle};

fn state_for(model: &Model) -> State {
    let l = model.layout();
    let mut y = State::zeros();
    y[2] = 0.3;
    for j in 0..l.casters {
        y[l.first_psi + j] = 0.5 + 0.3 * j as f64;
    }
    y[l.v_q()] = 0.5;
    y[l.omega_q()] = 0.4;
    y
}

fn right_hand_side(c: &mut Criterion) {
    let mut group = c.benchmark_group("rhs");
    for (layout, dynamics) in [
        (Layout::FixedCasters, Dynamics::Paper),
        (Layout::FourCasters, Dynamics::Paper),
        (Layout::FixedCasters, Dynamics::Exact),
        (Layout::FourCasters, Dynamics::Exact),
        (Layout::FourCastersFree, Dynamics::Exact),
        (Layout::FixedCasters, Dynamics::Kinematic),
    ] {
        let model = Model::new(Vehicle::paper(layout), dynamics, true).expect("model");
        let y = state_for(&model);
        let input = if dynamics == Dynamics::Kinematic {
            Vector2::new(0.5, 0.4)
        } else {
            Vector2::new(1.0, 1.2)
        };
        group.bench_function(format!("{}/{}", dynamics.name(), layout.name()), |b| {
            b.iter(|| model.state_derivative(black_box(&y), black_box(&input)))
        });
    }
    group.finish();
}

fn load(name: &str) -> Simulation {
    let path = format!("{}/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("scenario file");
    let (_, simulation) =
        scenario::load(&text, &path, name, &|p| std::fs::read_to_string(p)).expect("scenario");
    simulation
}

fn steps(c: &mut Criterion) {
    let model =
        Model::new(Vehicle::paper(Layout::FixedCasters), Dynamics::Paper, true).expect("model");
    let y = state_for(&model);
    let tau = Vector2::new(1.0, 1.2);
    c.bench_function("rk4_step/paper/fixed-casters", |b| {
        b.iter(|| {
            let mut f = |_t: f64, s: &State| model.state_derivative(s, &tau);
            rk4_step(&mut f, 0.0, black_box(&y), 1e-3)
        })
    });
}

fn runs(c: &mut Criterion) {
    let mut group = c.benchmark_group("run");
    group.sample_size(10);
    for name in [
        "paper-sharp-turns",
        "paper-circle",
        "figure-eight",
        "lane-change",
        "reverse",
        "open-loop-torque",
    ] {
        let simulation = load(name);
        group.bench_function(name, |b| b.iter(|| simulation.run().expect("run")));
    }
    group.finish();
}

criterion_group!(benches, right_hand_side, steps, runs);
criterion_main!(benches);
