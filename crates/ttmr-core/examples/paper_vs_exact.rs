//! Paper versus exact: the peak generalized caster force τ̄_d of each variant on the paper's
//! circle, its sharp-turn path, a pivot turn and reversing from rest (docs/model.md, "Paper
//! versus exact"). Prints a Markdown table; with a folder argument it also writes the τ̄_d time
//! series of every case as CSV there (for the plot in docs/).
//!
//! `cargo run --release -p ttmr-core --example paper_vs_exact [OUT_DIR]`

use ttmr_core::{Scenario, Simulation};

const CIRCLE: &str = r#"
[reference]
type = "circle"
radius = 23.5
speed = 0.5
accel = 0.25
[control]
type = "kanayama"
[stop]
t_end = 40.0
"#;

const SHARP_TURNS: &str = r#"
[reference]
type = "waypoints"
points = [[0.0, 0.0], [6.0, 0.0], [9.0, 4.0], [5.0, 7.0], [5.0, 12.0], [-2.0, 10.0], [-4.0, 4.0], [1.0, 3.0]]
corner_radius = 0.6
speed = 0.5
accel = 0.25
[control]
type = "kanayama"
[stop]
t_end = 60.0
"#;

// The robot turns on the spot at 1 rad/s from rest: every caster swings round, and the trailer
// folds towards a jackknife (the run stops at |Δθ| = 2.5 rad).
const PIVOT: &str = r#"
[control]
type = "velocity-schedule"
segments = [{ until = 10.0, v = [0.0, 1.0] }]
[stop]
t_end = 6.0
jackknife_angle = 2.5
"#;

// Reversing from rest with the casters trailing forward (slightly off straight, as real casters
// are): each caster flips by about π.
const REVERSE: &str = r#"
[control]
type = "velocity-schedule"
segments = [{ until = 10.0, v = [-0.3, 0.0] }]
[initial]
psi = [0.05, -0.05, 0.1, -0.1]
[stop]
t_end = 6.0
"#;

fn run(body: &str, dynamics: &str) -> Result<ttmr_core::Record, ttmr_core::Error> {
    let text = format!(
        "[vehicle]\npreset = \"paper-four-casters\"\n[model]\ndynamics = \"{dynamics}\"\n[integrator]\nmethod = \"rk4\"\ndt = 0.001\n[output]\nrate_hz = 100.0\n{body}"
    );
    let scenario = Scenario::from_toml_str(&text)?;
    Simulation::new(&scenario)?.run()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args().nth(1);
    println!("| case | paper: peak force τ̄_d,1 (N) | exact: peak force τ̄_d,1 (N) | paper: peak moment τ̄_d,2 (N·m) | exact: peak moment τ̄_d,2 (N·m) |");
    println!("|---|---|---|---|---|");
    for (name, body) in [
        ("circle R = 23.5 m", CIRCLE),
        ("sharp turns", SHARP_TURNS),
        ("pivot turn", PIVOT),
        ("reversing from rest", REVERSE),
    ] {
        let paper = run(body, "paper")?;
        let exact = run(body, "exact")?;
        let (p, e) = (paper.summary.max_abs_tau_d, exact.summary.max_abs_tau_d);
        println!(
            "| {name} | {:.3} | {:.3} | {:.3} | {:.3} |",
            p[0], e[0], p[1], e[1]
        );
        if let Some(dir) = &out {
            std::fs::create_dir_all(dir)?;
            let file = format!(
                "{dir}/{}.csv",
                name.split_whitespace().next().unwrap_or("case")
            );
            let mut text =
                String::from("t,paper_tau_d_1,paper_tau_d_2,exact_tau_d_1,exact_tau_d_2\n");
            let columns = |r: &ttmr_core::Record, c: &str| {
                r.column(c).map(|x| x.to_vec()).unwrap_or_default()
            };
            let (t, p1, p2, e1, e2) = (
                columns(&paper, "t"),
                columns(&paper, "tau_d_1"),
                columns(&paper, "tau_d_2"),
                columns(&exact, "tau_d_1"),
                columns(&exact, "tau_d_2"),
            );
            for i in 0..t.len().min(e1.len()) {
                text.push_str(&format!(
                    "{},{},{},{},{}\n",
                    t[i], p1[i], p2[i], e1[i], e2[i]
                ));
            }
            std::fs::write(file, text)?;
        }
    }
    Ok(())
}
