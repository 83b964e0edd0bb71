//! Lane runs (issue 16): `run_all` puts runs that share a layout through the lane model, and
//! every run's record equals what it gives alone, bit for bit (its wall time aside), in any
//! order, with runs that end early (jackknife, shorter t_end), different steps, inner loops and
//! noise, and runs that cannot share lanes mixed in.

use ttmr_core::simulation::{lane_width, load_with, run_all};
use ttmr_core::{Error, Record, Simulation};

/// A bundled scenario with `overrides` (dotted keys, as `--set` gives them).
fn bundled(name: &str, overrides: &[(&str, &str)]) -> Simulation {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let path = format!("{root}/scenarios/{name}.toml");
    let text = std::fs::read_to_string(&path).expect("bundled scenario");
    let values: Vec<(String, toml::Value)> = overrides
        .iter()
        .map(|(key, value)| {
            let value: toml::Value = format!("v = {value}")
                .parse::<toml::Table>()
                .expect("a TOML value")["v"]
                .clone();
            (key.to_string(), value)
        })
        .collect();
    let loader = |p: &str| std::fs::read_to_string(format!("{root}/scenarios/{p}"));
    load_with(&text, &path, name, &loader, &values)
        .expect("scenario")
        .1
}

/// Twelve runs: paper-model tracking with its parameters, step, end and inner loop varied,
/// torque noise, reversing with jackknives at different times, exact-model LQR parking, two
/// chains of two trailers (LQR, their reference's speed and end varied) that share lanes, and
/// a run no lane takes (DP5).
fn mixed_batch() -> Vec<Simulation> {
    vec![
        bundled("paper-sharp-turns", &[("stop.t_end", "1.5")]),
        bundled(
            "paper-sharp-turns",
            &[
                ("stop.t_end", "1.2005"),
                ("vehicle.trailer.body_mass", "7.5"),
                ("vehicle.trailer.caster.trail", "0.06"),
            ],
        ),
        bundled(
            "paper-sharp-turns",
            &[("stop.t_end", "1.5"), ("integrator.dt", "0.002")],
        ),
        bundled(
            "paper-sharp-turns",
            &[
                ("stop.t_end", "1.0"),
                ("control.inner", "\"pi\""),
                ("disturbance.torque_noise", "0.2"),
                ("disturbance.torque_bias", "[0.1, -0.1]"),
            ],
        ),
        bundled(
            "reverse",
            &[("stop.t_end", "4.0"), ("stop.jackknife_angle", "0.2")],
        ),
        bundled(
            "reverse",
            &[
                ("stop.t_end", "4.0"),
                ("stop.jackknife_angle", "0.17"),
                ("vehicle.robot.hitch_offset", "0.12"),
            ],
        ),
        bundled("paper-circle", &[("stop.t_end", "1.7")]),
        bundled("reverse-parking", &[("stop.t_end", "1.5")]),
        bundled(
            "reverse-parking",
            &[
                ("stop.t_end", "1.2"),
                ("vehicle.trailer.body_inertia", "0.9"),
            ],
        ),
        bundled("lane-change", &[("stop.t_end", "1.0")]),
        bundled("chain-reverse", &[("stop.t_end", "1.0")]),
        bundled(
            "chain-reverse",
            &[("stop.t_end", "0.8"), ("reference.speed", "0.25")],
        ),
    ]
}

/// `got` is `alone` bit for bit: every column's every sample, and the summary but its wall
/// time.
fn assert_same(got: &Record, alone: &Record, what: &str) {
    assert_eq!(got.columns, alone.columns, "{what}: columns");
    for (k, (a, b)) in got.data.iter().zip(&alone.data).enumerate() {
        assert_eq!(a.len(), b.len(), "{what}: column {} length", got.columns[k]);
        if let Some(j) = (0..a.len()).find(|&j| a[j].to_bits() != b[j].to_bits()) {
            panic!(
                "{what}: column {} sample {j}: {} in lanes, {} alone",
                got.columns[k], a[j], b[j]
            );
        }
    }
    let (mut a, mut b) = (got.summary.clone(), alone.summary.clone());
    a.wall_time_s = 0.0;
    b.wall_time_s = 0.0;
    assert_eq!(a, b, "{what}: summary");
}

#[test]
fn a_batch_in_lanes_equals_each_run_alone() {
    let batch = mixed_batch();
    let alone: Vec<Record> = batch.iter().map(|s| s.run().expect("runs")).collect();
    // The batch exercises what lanes must handle: two jackknives at different times, ends
    // that differ, and a run per lane group of each kind.
    let jackknifed: Vec<f64> = alone
        .iter()
        .filter(|r| !r.summary.events.is_empty())
        .map(|r| r.summary.t_reached)
        .collect();
    assert_eq!(jackknifed.len(), 2, "two reversing runs jackknife");
    assert_ne!(jackknifed[0], jackknifed[1]);
    let simulations: Vec<&Simulation> = batch.iter().collect();
    let results = run_all(&simulations, &mut |_| std::ops::ControlFlow::Continue(()));
    for (i, (result, alone)) in results.iter().zip(&alone).enumerate() {
        assert_same(result.as_ref().expect("runs"), alone, &format!("run {i}"));
    }
}

#[test]
fn every_order_of_the_batch_runs_alike() {
    // The runs in reverse and rotated order: each lane holds other
    // runs at other times, the records stay the same.
    let batch = mixed_batch();
    let alone: Vec<Record> = batch.iter().map(|s| s.run().expect("runs")).collect();
    let n = batch.len();
    for order in [
        (0..n).rev().collect::<Vec<_>>(),
        (0..n).map(|i| (i + 5) % n).collect(),
    ] {
        let simulations: Vec<&Simulation> = order.iter().map(|&i| &batch[i]).collect();
        let results = run_all(&simulations, &mut |_| std::ops::ControlFlow::Continue(()));
        for (&i, result) in order.iter().zip(&results) {
            assert_same(
                result.as_ref().expect("runs"),
                &alone[i],
                &format!("run {i}"),
            );
        }
    }
}

#[test]
fn a_break_stops_every_lane_at_once() {
    // The progress callback breaks from its 500th call on (a cancel flag that stays set):
    // the runs in lanes stop at their tick, those not started stop at 0, nothing more runs.
    let batch = mixed_batch();
    let simulations: Vec<&Simulation> = batch.iter().collect();
    let mut calls = 0_u64;
    let results = run_all(&simulations, &mut |_| {
        calls += 1;
        if calls >= 500 {
            std::ops::ControlFlow::Break(())
        } else {
            std::ops::ControlFlow::Continue(())
        }
    });
    let stopped: Vec<f64> = results
        .iter()
        .map(|r| match r {
            Err(Error::Interrupted { t }) => *t,
            other => panic!(
                "not interrupted: {:?}",
                other.as_ref().map(|r| r.summary.t_reached)
            ),
        })
        .collect();
    // Those in lanes when it broke had run ~500 / lane_width() ticks of 1 ms.
    assert!(
        stopped.iter().filter(|&&t| t > 0.05).count() >= 2,
        "{stopped:?}"
    );
    // After the break each run is asked once more at most.
    assert!(
        calls < 500 + batch.len() as u64 + lane_width() as u64,
        "{calls} calls"
    );
}

#[cfg(feature = "parallel")]
#[test]
fn a_parallel_batch_equals_each_run_alone_on_one_and_two_threads() {
    // `run_batch` puts tasks of consecutive runs through lanes where the CPU has AVX2
    // (`lanes_pay`): three copies of the mixed batch (36 runs: tasks of 16 on one thread, 9 on
    // two), so that runs of different lengths and layouts share a task and end out of order.
    use ttmr_core::simulation::lanes_pay;
    use ttmr_core::sweep::run_batch;
    let batch: Vec<Simulation> = (0..3).flat_map(|_| mixed_batch()).collect();
    let alone: Vec<Record> = batch.iter().map(|s| s.run().expect("runs")).collect();
    for threads in [1, 2] {
        let results = run_batch(&batch, Some(threads)).expect("no run stopped");
        assert_eq!(results.len(), batch.len());
        for (i, (result, alone)) in results.iter().zip(&alone).enumerate() {
            let what = format!("{threads} threads, run {i}");
            assert_same(result.as_ref().expect("runs"), alone, &what);
        }
    }
    eprintln!("lanes pay on this CPU: {}", lanes_pay());
}
