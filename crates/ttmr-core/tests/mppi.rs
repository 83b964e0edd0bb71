//! The MPPI planner (`[control] type = "mppi"`, ttmr_core::mppi): it parks the bundled dock
//! scenario without touching a rack, its collision cost is what keeps a vehicle off an obstacle
//! on its path, a cycle is bit-identical whatever the thread count, zero noise leaves the
//! reference's feed-forward, and every bad setting is an error naming its key.

use nalgebra::Vector2;
use ttmr_core::footprint::{robot_outline, trailer_outline};
use ttmr_core::mppi::{MppiSettings, Planner};
use ttmr_core::simulation::{self, Record};
use ttmr_core::{Scenario, Simulation};

/// Whether two convex polygons overlap (separating-axis test; touching is not overlapping).
fn convex_overlap(a: &[Vector2<f64>], b: &[Vector2<f64>]) -> bool {
    for polygon in [a, b] {
        for i in 0..polygon.len() {
            let edge = polygon[(i + 1) % polygon.len()] - polygon[i];
            let axis = Vector2::new(-edge.y, edge.x);
            let project = |p: &[Vector2<f64>]| {
                p.iter()
                    .map(|v| v.dot(&axis))
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                        (lo.min(x), hi.max(x))
                    })
            };
            let ((a_lo, a_hi), (b_lo, b_hi)) = (project(a), project(b));
            if a_hi <= b_lo || b_hi <= a_lo {
                return false;
            }
        }
    }
    true
}

/// The recorded rows at which the robot's or the (single) trailer's outline overlaps `obstacle`.
fn overlapping_rows(record: &Record, simulation: &Simulation, obstacle: &[Vector2<f64>]) -> usize {
    let vehicle = simulation.model().vehicle();
    let column = |name: &str| record.column(name).unwrap();
    let (x_q, y_q, theta_q) = (column("x_q"), column("y_q"), column("theta_q"));
    let (x_n, y_n, theta_n) = (column("x_n"), column("y_n"), column("theta_n"));
    (0..x_q.len())
        .filter(|&k| {
            let robot = robot_outline(&vehicle.robot, x_q[k], y_q[k], theta_q[k]);
            let trailer = trailer_outline(&vehicle.trailers[0], x_n[k], y_n[k], theta_n[k]);
            convex_overlap(&robot, obstacle) || convex_overlap(&trailer, obstacle)
        })
        .count()
}

fn load(text: &str) -> Simulation {
    simulation::load(text, "test.toml", "test", &|p| std::fs::read_to_string(p))
        .map(|(_, s)| s)
        .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn mppi_backs_the_trailer_into_the_dock_without_touching_a_rack() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/mppi-reverse-parking.toml"
    );
    let text = std::fs::read_to_string(path).unwrap();
    let simulation = load(&text);
    let record = simulation.run().unwrap();
    let s = &record.summary;
    let (position, heading) = (
        s.final_position_error.unwrap(),
        s.final_heading_error.unwrap(),
    );
    println!(
        "final error {:.4} m, {:.4} rad; max |hitch| {:.3} rad; wall {:.2} s",
        position, heading, s.max_abs_hitch_angle, s.wall_time_s
    );
    assert!(s.events.is_empty(), "{:?}", s.events);
    assert_eq!(s.t_reached, s.t_end);
    assert!(position < 0.05, "{position}");
    assert!(heading.abs() < 0.05, "{heading}");
    let obstacles = &simulation.resolved().planner.as_ref().unwrap().obstacles;
    assert_eq!(obstacles.len(), 2);
    for rack in obstacles {
        assert_eq!(overlapping_rows(&record, &simulation, rack), 0, "{rack:?}");
    }
    // The parked trailer stands between the racks (the check above is not vacuous).
    let (x_n, y_n) = (record.column("x_n").unwrap(), record.column("y_n").unwrap());
    let last = x_n.len() - 1;
    assert!((x_n[last] - 4.0).abs() < 0.05 && (y_n[last] + 4.0).abs() < 0.05);
}

/// The block beside the line: 0.4 m square, its near side 0.25 m from the path, inside the
/// 0.8 m wide trailer's swept band.
const BLOCK: [[f64; 2]; 4] = [[3.0, 0.25], [3.4, 0.25], [3.4, 0.65], [3.0, 0.65]];

/// A straight 0.4 m/s line along +x, with the block in the planner's map if `mapped`.
fn block_on_the_path(mapped: bool) -> String {
    let obstacles = if mapped {
        format!("obstacles = [{BLOCK:?}]")
    } else {
        String::new()
    };
    format!(
        r#"
[vehicle]
preset = "paper-fixed-casters"
[model]
dynamics = "exact"
[integrator]
dt = 0.002
[control]
type = "mppi"
inner = "ideal"
samples = 128
horizon = 2.0
step = 0.1
collision_cost = 1000.0
{obstacles}
[reference]
type = "line"
start = [0.0, 0.0]
speed = 0.4
accel = 0.4
[stop]
t_end = 10.0
"#
    )
}

#[test]
fn the_collision_cost_steers_the_vehicle_round_a_block_it_would_otherwise_cross() {
    let block = BLOCK.map(|[x, y]| Vector2::new(x, y));
    let mut hits = Vec::new();
    for mapped in [false, true] {
        let simulation = load(&block_on_the_path(mapped));
        let record = simulation.run().unwrap();
        let x_n = record.column("x_n").unwrap();
        // The trailer's n past the block's far side either way.
        assert!(x_n[x_n.len() - 1] > 3.6, "{}", x_n[x_n.len() - 1]);
        hits.push(overlapping_rows(&record, &simulation, &block));
    }
    println!(
        "rows overlapping the block: not in the map {}, in the map {}",
        hits[0], hits[1]
    );
    assert!(hits[0] > 50, "{hits:?}");
    assert_eq!(hits[1], 0, "{hits:?}");
}

/// A planner for the paper's fixed-caster vehicle on a straight 0.4 m/s line.
fn line_planner(settings: MppiSettings) -> (Planner, Vec<f64>) {
    let text = block_on_the_path(true);
    let scenario = Scenario::from_toml_str(&text).unwrap();
    let simulation = Simulation::new(&scenario).unwrap();
    let resolved = simulation.resolved();
    let planner = Planner::new(
        resolved.controller_model.clone(),
        &resolved.controller,
        resolved.reference.clone().unwrap(),
        settings,
    )
    .unwrap();
    (planner, simulation.initial_state().to_vec())
}

#[test]
fn without_noise_the_plan_is_the_references_feed_forward() {
    let settings = MppiSettings {
        noise: [0.0, 0.0],
        ..MppiSettings::default()
    };
    let (mut planner, state) = line_planner(settings);
    // At 3 s the line's reference cruises at 0.4 m/s, straight.
    let command = planner.plan(3.0, &state).unwrap();
    assert_eq!(command, Vector2::new(0.4, 0.0));
    // Every sample is the nominal sequence: one cost, repeated.
    let costs = planner.costs();
    assert!(costs.iter().all(|c| c.to_bits() == costs[0].to_bits()));
    assert!(
        costs[0] > 0.0,
        "the vehicle starts off the shifted reference"
    );
}

#[cfg(feature = "parallel")]
#[test]
fn a_planning_cycle_is_bit_identical_for_any_thread_count() {
    let plan = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let (mut planner, state) = line_planner(MppiSettings::default());
            let commands: Vec<_> = (0..3)
                .map(|k| planner.plan(k as f64 * 0.05, &state).unwrap())
                .collect();
            (
                commands,
                planner.nominal().to_vec(),
                planner.costs().to_vec(),
            )
        })
    };
    let one = plan(1);
    assert_eq!(one, plan(2));
    assert_eq!(one, plan(3));
    // The noise moved the plan: the samples differ.
    assert!(one.2.iter().any(|c| *c != one.2[0]));
}

#[test]
fn every_bad_mppi_setting_is_an_error_naming_its_key() {
    let base = block_on_the_path(true);
    let obstacles = &*format!("obstacles = [{BLOCK:?}]");
    let cases = [
        ("samples = 128", "samples = 0", "control.samples"),
        ("step = 0.1", "step = 0.003", "control.step"),
        ("step = 0.1", "step = -0.1", "control.step"),
        ("horizon = 2.0", "horizon = 1e9", "control.horizon"),
        (
            "collision_cost = 1000.0",
            "collision_cost = 1000.0\nnoise_correlation = 1.0",
            "control.noise_correlation",
        ),
        (
            "collision_cost = 1000.0",
            "collision_cost = 1000.0\nnoise = [0.1, -0.1]",
            "control.noise[1]",
        ),
        (
            "collision_cost = 1000.0",
            "collision_cost = 1000.0\ntemperature = 0.0",
            "control.temperature",
        ),
        (
            obstacles,
            "obstacles = [[[3.0, -0.2], [3.4, -0.2]]]",
            "control.obstacles[0]",
        ),
        (
            obstacles,
            "obstacles = [[[3.0, -0.2], [3.4], [3.4, 0.2]]]",
            "point 1",
        ),
        (
            "type = \"mppi\"",
            "type = \"lqr\"",
            "does not apply to type \"lqr\"",
        ),
    ];
    for (from, to, words) in cases {
        assert!(base.contains(from), "{from}");
        let text = base.replace(from, to);
        let error = simulation::load(&text, "bad.toml", "bad", &|p| std::fs::read_to_string(p))
            .err()
            .unwrap_or_else(|| panic!("{to} was accepted"))
            .to_string();
        assert!(error.contains(words), "{to}: {error}");
    }
    // MPPI tracks the last trailer's reference: without one it is refused.
    let start = base.find("[reference]").unwrap();
    let end = base.find("[stop]").unwrap();
    let text = format!("{}{}", &base[..start], &base[end..]);
    let error = simulation::load(&text, "bad.toml", "bad", &|p| std::fs::read_to_string(p))
        .err()
        .unwrap()
        .to_string();
    assert!(
        error.contains("mppi") && error.contains("[reference]"),
        "{error}"
    );
}
