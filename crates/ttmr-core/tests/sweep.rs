//! Sweeps: reproducible parameters, key checking before any run, failures recorded as rows.

use ttmr_core::sweep::{Sweep, METRICS};

const BASE: &str = r#"
[vehicle]
preset = "paper-fixed-casters"
[control]
type = "kanayama"
[reference]
type = "circle"
radius = 5.0
speed = 0.5
[stop]
t_end = 1.0
"#;

fn sweep(vary: &str) -> Result<Sweep, ttmr_core::Error> {
    let text = format!("base = \"base.toml\"\nsamples = 3\nseed = 7\n{vary}");
    Sweep::from_toml_str(&text, "study.toml", &|path| {
        assert_eq!(path, "base.toml");
        Ok(BASE.to_string())
    })
}

#[test]
fn grid_times_samples_and_reproducible_draws() {
    let s = sweep(
        "[[vary]]\nkey = \"vehicle.trailer.caster.trail\"\nuniform = [0.02, 0.06]\n[[vary]]\nkey = \"vehicle.robot.hitch_offset\"\nlinspace = [0.3, 0.9, 4]\n",
    )
    .expect("sweep");
    assert_eq!(s.len(), 12);
    assert_eq!(
        s.keys(),
        ["vehicle.trailer.caster.trail", "vehicle.robot.hitch_offset"]
    );
    // Grid point 1 (runs 3..6) has hitch offset 0.5; every run's draw is in range and repeatable.
    assert_eq!(s.parameters(4)[1].as_float(), Some(0.5));
    for i in 0..12 {
        let trail = s.parameters(i)[0].as_float().expect("float");
        assert!((0.02..=0.06).contains(&trail));
        assert_eq!(s.parameters(i), s.parameters(i));
    }
    assert_ne!(s.parameters(0)[0], s.parameters(1)[0]);
    let again = sweep(
        "[[vary]]\nkey = \"vehicle.trailer.caster.trail\"\nuniform = [0.02, 0.06]\n[[vary]]\nkey = \"vehicle.robot.hitch_offset\"\nlinspace = [0.3, 0.9, 4]\n",
    )
    .expect("sweep");
    // Identical tables (wall time is not a metric).
    let table = |sweep: &Sweep| {
        (0..12)
            .map(|i| {
                let r = sweep.run(i);
                (r.parameters.clone(), r.metrics(), r.error)
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(table(&s), table(&again));
}

#[test]
fn an_unknown_key_is_an_error_before_any_run() {
    let e = sweep("[[vary]]\nkey = \"vehicle.robot.hitch_ofset\"\nvalues = [0.4]\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("vary[0].key") && e.contains("hitch_ofset") && e.contains("study.toml"),
        "{e}"
    );
}

#[test]
fn a_failing_run_is_a_row_with_its_error() {
    let s = sweep("[[vary]]\nkey = \"vehicle.robot.body_mass\"\nvalues = [50.0, -5.0]\n")
        .expect("sweep");
    let ok = s.run(0);
    assert!(ok.error.is_none() && ok.summary.is_some());
    let bad = s.run(3);
    assert!(bad.summary.is_none());
    let message = bad.error.expect("error");
    assert!(
        message.contains("vehicle.robot.body_mass = -5"),
        "{message}"
    );
}

#[test]
fn a_run_jackknifed_when_its_summary_has_a_jackknife_event() {
    // samples = 3: runs 0-2 fold at once (0.01 rad), runs 3-5 do not; runs 6-11 have a negative
    // mass and fail.
    let s = sweep(
        "[[vary]]\nkey = \"vehicle.robot.body_mass\"\nvalues = [50.0, -5.0]\n\
         [[vary]]\nkey = \"stop.jackknife_angle\"\nvalues = [0.01, 1.5]\n",
    )
    .expect("sweep");
    let jackknife_t = METRICS
        .iter()
        .position(|m| *m == "jackknife_t")
        .expect("column");
    let folded = s.run(0);
    assert!(folded.jackknifed(), "{folded:?}");
    let t = folded.metrics()[jackknife_t].expect("jackknife_t");
    assert!(t > 0.0 && t < 1.0, "jackknife at {t}");
    let upright = s.run(3);
    assert!(
        upright.error.is_none() && !upright.jackknifed(),
        "{upright:?}"
    );
    assert_eq!(upright.metrics()[jackknife_t], None);
    // A jackknife ends a run: a failed run never reached one.
    let failed = s.run(6);
    assert!(failed.error.is_some() && !failed.jackknifed(), "{failed:?}");
}

#[test]
fn a_self_contained_sweep_reads_back_identically() {
    let s = sweep("[[vary]]\nkey = \"vehicle.trailer.caster.trail\"\nnormal = [0.04, 0.005]\n[[vary]]\nkey = \"model.dynamics\"\nvalues = [\"paper\", \"exact\"]\n").expect("sweep");
    let text = s.to_toml_string().expect("toml");
    let back = Sweep::from_toml_str(&text, "shipped", &|p| {
        Err(std::io::Error::other(format!("no file {p}")))
    })
    .expect("reads back");
    assert_eq!(
        (back.len(), back.keys(), back.base_name()),
        (s.len(), s.keys(), s.base_name())
    );
    for i in 0..s.len() {
        assert_eq!(back.parameters(i), s.parameters(i));
        assert_eq!(
            back.scenario(i).expect("scenario"),
            s.scenario(i).expect("scenario")
        );
    }
}

#[cfg(feature = "parallel")]
mod cancelling {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Mutex;
    use std::time::{Duration, Instant};

    use ttmr_core::sweep::{run_batch, run_batch_until, RunRow};
    use ttmr_core::{Error, Scenario, Simulation};

    use super::{sweep, BASE};

    const TRAIL: &str =
        "[[vary]]\nkey = \"vehicle.trailer.caster.trail\"\nuniform = [0.02, 0.06]\n";

    /// The rows of runs 0..n as (run, parameters, metrics, error), sorted by run.
    type Table = Vec<(usize, Vec<toml::Value>, Vec<Option<f64>>, Option<String>)>;

    fn table(rows: Mutex<Vec<RunRow>>) -> Table {
        let mut rows: Table = rows
            .into_inner()
            .expect("rows")
            .into_iter()
            .map(|r| (r.run, r.parameters.clone(), r.metrics().to_vec(), r.error))
            .collect();
        rows.sort_by_key(|r| r.0);
        rows
    }

    fn long_simulation() -> Simulation {
        let text = BASE.replace("t_end = 1.0", "t_end = 1.0e5\n[output]\nrate_hz = 1.0");
        Simulation::new(&Scenario::from_toml_str(&text).expect("scenario")).expect("simulation")
    }

    #[test]
    fn an_unset_flag_changes_no_row() {
        let s = sweep(TRAIL).expect("sweep");
        let runs: Vec<usize> = (0..s.len()).collect();
        let (plain, until) = (Mutex::new(Vec::new()), Mutex::new(Vec::new()));
        s.run_many(&runs, Some(2), &|row| plain.lock().expect("rows").push(row))
            .expect("runs");
        s.run_many_until(&runs, Some(2), &AtomicBool::new(false), &|row| {
            until.lock().expect("rows").push(row)
        })
        .expect("runs");
        let (plain, until) = (table(plain), table(until));
        assert_eq!(plain.len(), 3);
        assert_eq!(plain, until);
        // The same as each run alone.
        for (run, parameters, metrics, error) in &plain {
            let alone = s.run(*run);
            assert_eq!(
                (&alone.parameters, &alone.metrics().to_vec(), &alone.error),
                (parameters, metrics, error)
            );
        }
    }

    #[test]
    fn a_sweep_in_lanes_gives_each_run_s_row_alone_with_failing_runs_among_them() {
        // 8 masses × 5 samples = 40 runs: tasks of lanes on one and two threads (where the CPU
        // has AVX2), every fourth mass invalid, so that runs that cannot be built sit between
        // runs that share a task's lanes. Every row and every trajectory is the run's alone.
        let masses = "[50.0, 60.0, 70.0, -5.0, 55.0, 65.0, 75.0, -1.0]";
        let text = format!(
            "base = \"base.toml\"\nsamples = 5\nseed = 7\n{TRAIL}\
             [[vary]]\nkey = \"vehicle.robot.body_mass\"\nvalues = {masses}\n"
        );
        let s =
            ttmr_core::sweep::Sweep::from_toml_str(&text, "study.toml", &|_| Ok(BASE.to_string()))
                .expect("sweep");
        assert_eq!(s.len(), 40);
        let runs: Vec<usize> = (0..s.len()).collect();
        for threads in [1, 2] {
            let rows = Mutex::new(Vec::new());
            s.run_many_recorded(&runs, Some(threads), &|row, record| {
                rows.lock().expect("rows").push((row, record))
            })
            .expect("runs");
            let mut rows = rows.into_inner().expect("rows");
            rows.sort_by_key(|(row, _)| row.run);
            assert_eq!(rows.len(), 40, "every run has a row");
            let failed = rows.iter().filter(|(row, _)| row.error.is_some()).count();
            assert_eq!(failed, 10, "the two invalid masses");
            for (row, record) in &rows {
                let alone = s.run(row.run);
                assert_eq!(
                    (&alone.parameters, alone.metrics().to_vec(), &alone.error),
                    (&row.parameters, row.metrics().to_vec(), &row.error),
                    "{threads} threads, run {}",
                    row.run
                );
                let alone = s
                    .scenario(row.run)
                    .and_then(|scenario| Simulation::new(&scenario))
                    .and_then(|simulation| simulation.run());
                match (record, alone) {
                    (Some(record), Ok(alone)) => {
                        assert_eq!(record.columns, alone.columns);
                        let bits = |r: &ttmr_core::Record| -> Vec<Vec<u64>> {
                            r.data
                                .iter()
                                .map(|c| c.iter().map(|v| v.to_bits()).collect())
                                .collect()
                        };
                        assert!(bits(record) == bits(&alone), "run {}: trajectory", row.run);
                    }
                    (None, Err(_)) => {}
                    (record, alone) => panic!(
                        "run {}: recorded {} in the sweep, alone {:?}",
                        row.run,
                        record.is_some(),
                        alone.map(|_| ())
                    ),
                }
            }
        }
    }

    #[test]
    fn a_set_flag_starts_no_run() {
        let s = sweep(TRAIL).expect("sweep");
        let rows = Mutex::new(Vec::new());
        let outcome = s.run_many_until(&[0, 1, 2], Some(2), &AtomicBool::new(true), &|row| {
            rows.lock().expect("rows").push(row)
        });
        assert_eq!(outcome, Err(Error::Interrupted { t: 0.0 }));
        assert!(rows.lock().expect("rows").is_empty());
        let simulations = [long_simulation()];
        let outcome = run_batch_until(&simulations, Some(1), &AtomicBool::new(true));
        assert_eq!(outcome.err(), Some(Error::Interrupted { t: 0.0 }));
    }

    /// Runs `work(cancel)` and sets `cancel` after 0.2 s; returns what it returned and how long
    /// after the flag was set it returned.
    fn cancelled_after_200_ms<T: Send>(
        work: impl FnOnce(&AtomicBool) -> T + Send,
    ) -> (T, Duration) {
        let cancel = AtomicBool::new(false);
        std::thread::scope(|scope| {
            let worker = scope.spawn(|| {
                let out = work(&cancel);
                (out, Instant::now())
            });
            std::thread::sleep(Duration::from_millis(200));
            let set = Instant::now();
            cancel.store(true, Ordering::Relaxed);
            let (out, done) = worker.join().expect("worker");
            (out, done.saturating_duration_since(set))
        })
    }

    #[test]
    fn a_flag_set_during_long_runs_stops_them_at_once() {
        let text = format!("base = \"base.toml\"\nsamples = 4\n{TRAIL}");
        let s = ttmr_core::sweep::Sweep::from_toml_str(&text, "study.toml", &|_| {
            Ok(BASE.replace("t_end = 1.0", "t_end = 1.0e5\n[output]\nrate_hz = 1.0"))
        })
        .expect("sweep");
        let rows = Mutex::new(Vec::new());
        let (outcome, after) = cancelled_after_200_ms(|cancel| {
            s.run_many_until(&[0, 1, 2, 3], Some(2), cancel, &|row| {
                rows.lock().expect("rows").push(row)
            })
        });
        match outcome {
            Err(Error::Interrupted { t }) => assert!(t > 0.0 && t < 1.0e5, "t = {t}"),
            other => panic!("expected Interrupted, got {other:?}"),
        }
        assert!(rows.lock().expect("rows").is_empty());
        assert!(after < Duration::from_millis(100), "{after:?}");

        let simulations = [long_simulation(), long_simulation(), long_simulation()];
        let (outcome, after) =
            cancelled_after_200_ms(|cancel| run_batch_until(&simulations, Some(2), cancel));
        assert!(
            matches!(outcome, Err(Error::Interrupted { t }) if t > 0.0),
            "{:?}",
            outcome.err()
        );
        assert!(after < Duration::from_millis(100), "{after:?}");
    }

    #[test]
    fn an_unset_flag_changes_no_batch_result() {
        let simulations: Vec<Simulation> = [BASE, &BASE.replace("radius = 5.0", "radius = 3.0")]
            .iter()
            .map(|text| {
                Simulation::new(&Scenario::from_toml_str(text).expect("scenario"))
                    .expect("simulation")
            })
            .collect();
        let plain = run_batch(&simulations, Some(2)).expect("pool");
        let until = run_batch_until(&simulations, Some(2), &AtomicBool::new(false)).expect("pool");
        assert_eq!(plain.len(), 2);
        for (a, b) in plain.iter().zip(&until) {
            let (a, b) = (a.as_ref().expect("run"), b.as_ref().expect("run"));
            assert_eq!((&a.columns, &a.data), (&b.columns, &b.data));
            assert_eq!(a.summary.ticks, b.summary.ticks);
        }
    }
}
