//! Sweeps: reproducible parameters, key checking before any run, failures recorded as rows.

use ttmr_core::sweep::Sweep;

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
