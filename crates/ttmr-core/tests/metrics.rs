//! The summary's metrics checked against their definitions computed the slow way: path errors
//! by brute force over the reference polyline, on every reference type and every trailer of a
//! chain; the torque saturation fraction from the recorded torques.

use ttmr_core::reference::Reference;
use ttmr_core::simulation::{trailer_column, Record};
use ttmr_core::{Scenario, Simulation};

/// Distance² from p to the segment ab.
fn segment_distance_sq(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let length_sq = dx * dx + dy * dy;
    let w = if length_sq > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / length_sq).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (ex, ey) = (p.0 - a.0 - w * dx, p.1 - a.1 - w * dy);
    ex * ex + ey * ey
}

/// The path error of columns (x, y) by definition: for each recorded sample at time t, the
/// distance to the nearest segment of the reference polyline (sampled every 0.05 s) within
/// t ± 10 s, every segment tried; returns (RMS, max).
fn brute_force(reference: &Reference, record: &Record, x: &str, y: &str) -> (f64, f64) {
    let (xs, ys, ts) = (
        record.column(x).unwrap(),
        record.column(y).unwrap(),
        record.column("t").unwrap(),
    );
    let t_reached = *ts.last().unwrap();
    let count = ((t_reached + 20.0) / 0.05).ceil() as usize + 2;
    let samples: Vec<(f64, (f64, f64))> = (0..count)
        .map(|i| {
            let t = i as f64 * 0.05 - 10.0;
            let s = reference.sample(t);
            (t, (s.x, s.y))
        })
        .collect();
    let mut sum_sq = 0.0;
    let mut max: f64 = 0.0;
    for k in 0..xs.len() {
        let p = (xs[k], ys[k]);
        let mut best = f64::INFINITY;
        for pair in samples.windows(2) {
            let ((ta, a), (tb, b)) = (pair[0], pair[1]);
            // A segment counts if any part of it lies within the window.
            if tb >= ts[k] - 10.0 && ta <= ts[k] + 10.0 {
                best = best.min(segment_distance_sq(p, a, b));
            }
        }
        sum_sq += best;
        max = max.max(best);
    }
    ((sum_sq / xs.len() as f64).sqrt(), max.sqrt())
}

fn run(text: &str, csv: &str) -> (Simulation, Record) {
    let mut scenario = Scenario::from_toml_str(text).unwrap();
    scenario.resolve(&|_| Ok(csv.to_string())).unwrap();
    let simulation = Simulation::new(&scenario).unwrap();
    let record = simulation.run().unwrap();
    (simulation, record)
}

fn close(what: &str, got: f64, want: f64) {
    assert!(
        (got - want).abs() <= 1e-9 * want.max(1e-3),
        "{what}: summary {got} m, by brute force {want} m"
    );
}

/// A CSV path that starts at t = 0 (held before: the path has a 10 s run of repeated points
/// there) and one that starts 5 s before.
fn csv_path(first: i32) -> String {
    let mut text = String::from("t,x,y,theta,v,omega\n");
    for i in first..=3000 {
        let t = f64::from(i) * 0.01;
        let (x, y) = (0.5 * t, 0.3 * (0.2 * t).sin());
        let theta = (0.06 * (0.2 * t).cos()).atan2(0.5);
        text += &format!("{t},{x},{y},{theta},0.5,0\n");
    }
    text
}

#[test]
fn path_errors_equal_the_brute_force_distance_on_every_reference_type() {
    let references = [
        "type = \"circle\"\nradius = 4.0\nspeed = 0.6\naccel = 0.3",
        "type = \"figure-eight\"\nradius = 3.0\nspeed = 0.5",
        "type = \"waypoints\"\npoints = [[0.0, 0.0], [5.0, 0.0], [5.0, 4.0], [0.0, 4.0]]\ncorner_radius = 0.8\nspeed = 0.5",
        "type = \"lane-change\"\nlead = 2.0\nlength = 5.0\noffset = 1.5\nspeed = 0.5",
        "type = \"line\"\nheading = 0.4\nspeed = 0.7\naccel = 0.5",
        "type = \"reverse-line\"\nspeed = 0.3",
        "type = \"csv\"\nfile = \"from-zero.csv\"",
        "type = \"csv\"\nfile = \"from-minus-five.csv\"",
    ];
    for reference in references {
        let csv = csv_path(if reference.contains("minus") { -500 } else { 0 });
        for track in ["robot", "trailer"] {
            let text = format!(
                "[vehicle]\npreset = \"paper-four-casters\"\n[control]\ntrack = \"{track}\"\n\
                 [reference]\n{reference}\n[stop]\nt_end = 12.0\n"
            );
            let (simulation, record) = run(&text, &csv);
            let path = simulation.reference().unwrap();
            let summary = &record.summary;
            let case = format!("{reference:?}, track {track}");
            let (rms, max) = brute_force(path, &record, "x_q", "y_q");
            close(
                &format!("{case}: robot max"),
                summary.robot_path_error_max.unwrap(),
                max,
            );
            close(
                &format!("{case}: robot RMS"),
                summary.robot_path_error_rms.unwrap(),
                rms,
            );
            let (rms, max) = brute_force(path, &record, "x_n", "y_n");
            close(
                &format!("{case}: trailer max"),
                summary.trailer_path_error_max.unwrap(),
                max,
            );
            close(
                &format!("{case}: trailer RMS"),
                summary.trailer_path_error_rms.unwrap(),
                rms,
            );
        }
    }
}

#[test]
fn a_csv_path_held_before_its_first_sample_does_not_trap_the_search() {
    // The defect: the search started on the run of repeated points before t = 0 and never left
    // it, so the trailer's error grew with the distance travelled (3.7 m here, against 1.25 m:
    // the trailer starting r_qp + r_pn behind the path's first point).
    let text = "[reference]\ntype = \"csv\"\nfile = \"p.csv\"\n[stop]\nt_end = 20.0\n";
    let (simulation, record) = run(text, &csv_path(0));
    let (_, max) = brute_force(simulation.reference().unwrap(), &record, "x_n", "y_n");
    let summary = record.summary.trailer_path_error_max.unwrap();
    assert!(summary < 1.3, "trailer path error max {summary} m");
    close("trailer max", summary, max);
}

#[test]
fn every_trailer_of_a_chain_has_its_path_error() {
    let text = "[[vehicle.trailers]]\nlayout = \"fixed-casters\"\n\
                [[vehicle.trailers]]\nlayout = \"fixed-casters\"\nhitch_offset = 0.3\n\
                [[vehicle.trailers]]\nlayout = \"four-casters\"\nhitch_offset = 0.3\n\
                [reference]\ntype = \"circle\"\nradius = 6.0\nspeed = 0.5\n[stop]\nt_end = 15.0\n";
    let (simulation, record) = run(text, "");
    let summary = &record.summary;
    let rms = summary.path_error_rms_per_trailer.as_ref().unwrap();
    let max = summary.path_error_max_per_trailer.as_ref().unwrap();
    assert_eq!((rms.len(), max.len()), (3, 3));
    for i in 0..3 {
        let (x, y) = (trailer_column("x_n", i), trailer_column("y_n", i));
        let (want_rms, want_max) = brute_force(simulation.reference().unwrap(), &record, &x, &y);
        close(&format!("trailer {} RMS", i + 1), rms[i], want_rms);
        close(&format!("trailer {} max", i + 1), max[i], want_max);
    }
    // Each trailer cuts the circle further inside (off-tracking grows down the chain).
    assert!(max[0] < max[1] && max[1] < max[2], "{max:?}");
    assert_eq!(summary.trailer_path_error_max, Some(max[0]));
}

#[test]
fn torque_saturation_fraction_counts_the_ticks_at_the_limit() {
    // The paper's sharp turns drive both wheels into the 30 N·m limit; record every tick so the
    // recorded torques are the ticks the summary counts.
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/paper-sharp-turns.toml"
    ))
    .unwrap()
    .replace("t_end = 60.0", "t_end = 25.0")
    .replace("rate_hz = 50.0", "rate_hz = 1000.0");
    let (simulation, record) = run(&text, "");
    let limit = simulation.inner_settings().max_torque;
    let fraction = record.summary.torque_saturated_fraction.unwrap();
    for (k, wheel) in ["tau_1", "tau_2"].iter().enumerate() {
        let torques = record.column(wheel).unwrap();
        let at_limit = torques.iter().filter(|t| t.abs() >= limit).count();
        let want = at_limit as f64 / torques.len() as f64;
        assert!(
            want > 0.001,
            "{wheel}: the scenario should saturate ({want})"
        );
        assert_eq!(fraction[k], want, "{wheel}");
    }
    // Open loop without a limit never saturates.
    let open = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/open-loop-torque.toml"
    ))
    .unwrap();
    let (_, record) = run(&open, "");
    assert_eq!(record.summary.torque_saturated_fraction, Some([0.0, 0.0]));
}
