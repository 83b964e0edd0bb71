//! The model against the SymPy derivation (tools/derive/derive.py): M̄, n̄v, τ̄_d, B̄, Ψ̇, ξ̇
//! and the kinetic energy at random states and random parameters, to 1e-12.

use nalgebra::Vector2;
use serde_json::Value;
use ttmr_core::energy::kinetic_energy;
use ttmr_core::{Dynamics, Layout, Model, Swivel, Vehicle};

fn load(name: &str) -> Value {
    let path = format!("{}/../../tools/derive/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).expect("reference JSON")
}

fn flat(value: &Value) -> Vec<f64> {
    match value {
        Value::Array(items) => items.iter().flat_map(flat).collect(),
        Value::Number(n) => vec![n.as_f64().expect("number")],
        other => panic!("not a number: {other}"),
    }
}

fn vehicle(layout: Layout, params: &Value) -> Vehicle {
    let mut v = Vehicle::paper(layout);
    let (r, t) = (&mut v.robot, &mut v.trailers[0]);
    for (key, value) in params.as_object().expect("params") {
        let x = value.as_f64().expect("param");
        let field = match key.as_str() {
            "robot.body_mass" => &mut r.body_mass,
            "robot.com_offset" => &mut r.com_offset,
            "robot.body_inertia" => &mut r.body_inertia,
            "robot.wheel_mass" => &mut r.wheel_mass,
            "robot.wheel_radius" => &mut r.wheel_radius,
            "robot.wheel_separation" => &mut r.wheel_separation,
            "robot.wheel_spin_inertia" => &mut r.wheel_spin_inertia,
            "robot.wheel_yaw_inertia" => &mut r.wheel_yaw_inertia,
            "robot.hitch_offset" => &mut r.hitch_offset,
            "trailer.body_mass" => &mut t.body_mass,
            "trailer.com_offset" => &mut t.com_offset,
            "trailer.body_inertia" => &mut t.body_inertia,
            "trailer.hitch_to_axle" => &mut t.hitch_to_axle,
            "trailer.length" => &mut t.length,
            "trailer.width" => &mut t.width,
            "trailer.fixed_wheel_mass" => &mut t.fixed_wheel_mass,
            "trailer.fixed_wheel_yaw_inertia" => &mut t.fixed_wheel_yaw_inertia,
            "trailer.fixed_wheel_spin_inertia" => &mut t.fixed_wheel_spin_inertia,
            "trailer.fixed_wheel_radius" => &mut t.fixed_wheel_radius,
            "trailer.caster.mass" => &mut t.caster.mass,
            "trailer.caster.trail" => &mut t.caster.trail,
            "trailer.caster.yaw_inertia" => &mut t.caster.yaw_inertia,
            "trailer.caster.spin_inertia" => &mut t.caster.spin_inertia,
            "trailer.caster.wheel_radius" => &mut t.caster.wheel_radius,
            other => panic!("unknown parameter {other}"),
        };
        *field = x;
    }
    v
}

fn relative(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = 1.0 + b.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

fn check(file: &str, dynamics: Dynamics) -> usize {
    let reference = load(file);
    let mut count = 0;
    for (name, cases) in reference["cases"].as_object().expect("cases") {
        let layout = match name.as_str() {
            "fixed-casters" => Layout::FixedCasters,
            "four-casters" => Layout::FourCasters,
            "four-casters-free" => Layout::FourCastersFree,
            other => panic!("layout {other}"),
        };
        let mut worst: f64 = 0.0;
        for case in cases.as_array().expect("list") {
            let model = Model::new(vehicle(layout, &case["params"]), dynamics, Swivel::Modelled)
                .expect("model");
            let state = flat(&case["state"]);
            let terms = model.terms(&state, &Vector2::zeros()).expect("terms");
            // The derivation gives the whole model; ttmr splits off τ̄_d = ΔM v̇ + Δn.
            let (mass, bias, disturbance) = match dynamics {
                Dynamics::Exact => (
                    (&terms.mass_matrix + &terms.swivel_mass_matrix)
                        .as_slice()
                        .to_vec(),
                    (&terms.bias + &terms.swivel_bias).as_slice().to_vec(),
                    vec![0.0; terms.bias.len()],
                ),
                _ => (
                    terms.mass_matrix.as_slice().to_vec(),
                    terms.bias.as_slice().to_vec(),
                    terms.swivel_bias.as_slice().to_vec(),
                ),
            };
            let errors = [
                relative(&mass, &flat(&case["mass_matrix"])), // symmetric: order does not matter
                relative(&bias, &flat(&case["bias"])),
                relative(&disturbance, &flat(&case["swivel_disturbance"])),
                relative(
                    terms.input_matrix.transpose().as_slice(),
                    &flat(&case["input_matrix"]),
                ),
                relative(&terms.psi_dot, &flat(&case["psi_dot"])),
                relative(&terms.xi_dot, &flat(&case["xi_dot"])),
                relative(
                    &[kinetic_energy(&model, &state)],
                    &flat(&case["kinetic_energy"]),
                ),
            ];
            for (what, e) in ["M̄", "n̄v", "τ̄_d", "B̄", "Ψ̇", "ξ̇", "T"].iter().zip(errors)
            {
                assert!(
                    e < 1e-12,
                    "{file} {name} case {count}: {what} differs by {e:e}"
                );
                worst = worst.max(e);
            }
            count += 1;
        }
        println!("{file} {name}: max relative difference {worst:.2e}");
    }
    count
}

#[test]
fn paper_model_matches_the_sympy_derivation() {
    assert!(check("reference_paper.json", Dynamics::Paper) >= 50);
}

#[test]
fn exact_model_matches_the_sympy_derivation() {
    assert!(check("reference_exact.json", Dynamics::Exact) >= 50);
}
