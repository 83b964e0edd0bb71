//! The fuzz targets. Each takes one input (bytes) and returns its outcome class (a short string
//! with numbers and quoted values blanked, so that "distinct outcomes" counts kinds, not values).
//! A panic inside is caught by the driver; a property the target checks itself panics too (its
//! location is then in this file).

use std::ops::ControlFlow;

use nalgebra::{SVector, Vector2};
use ttmr_core::stepper::{Input, Stepper};
use ttmr_core::sweep::Sweep;
use ttmr_core::{
    scenario, simulation, Dynamics, Layout, Model, Scenario, Trailer, Vehicle, STATE_CAPACITY,
};

use crate::rng::Rng;

/// Settings shared by every target.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// Control ticks of a simulation run at most (then the progress callback stops it).
    pub ticks: u64,
    /// Simulations whose t_end/dt is not below this are built but not run.
    pub max_run_ticks: f64,
}

/// The CSV every `type = "csv"` reference of the scenario and sweep targets reads.
pub const REF_CSV: &str = "t,x,y,theta,v,omega\n0,0,0,0,0.5,0\n0.5,0.25,0,0,0.5,0.1\n1,0.5,0.01,0.05,0.5,0.1\n2,1,0.1,0.1,0.5,0.1\n";

/// The base scenario every `base = "…"` of the sweep target reads.
pub const BASE_TOML: &str = "[vehicle]\npreset = \"paper-fixed-casters\"\n[control]\ntype = \"kanayama\"\n[reference]\ntype = \"circle\"\nradius = 5.0\n[stop]\nt_end = 0.02\n[[vehicle.trailers]]\n[[vehicle.trailers]]\nhitch_to_axle = 0.6\n";

/// Known findings (docs/fuzzing.md, "Findings"), not yet fixed in the core: whether `input` is
/// one, and which. `ttmr-fuzz --skip-known` and the test suite's smoke run do not run these
/// inputs (the test suite runs in one process under a watchdog); the long runs do. A finding
/// that is fixed leaves this list and its reproducers move to `corpus/TARGET/fixed/`, where the
/// smoke test's `fixed_findings_stay_fixed` replays them.
pub fn known_finding(target: &str, input: &[u8]) -> Option<&'static str> {
    if target != "scenario" {
        return None;
    }
    // H1 (what is left of it): dopri5 on a scenario with a large vehicle or disturbance value
    // (≥ 1e4, now at most 1e9: a dissipation coefficient, a length, a torque bias; stiff or very
    // fast dynamics). The step budget (DP5_STEPS_PER_TICK) bounds one control tick at about
    // 0.3–0.5 s, not a run: a tick just under the budget takes up to that long without an error,
    // so 200 ticks take seconds (a Coulomb rolling resistance of 1e6–1e7: 40–140 ms per tick).
    let scenario = Scenario::from_toml_str(&String::from_utf8_lossy(input)).ok()?;
    if scenario.integrator.method != scenario::Method::Dopri5 {
        return None;
    }
    let vehicle = scenario.vehicle.build().ok()?;
    fn large(value: &toml::Value) -> bool {
        match value {
            toml::Value::Float(v) => v.abs() >= 1e4,
            toml::Value::Array(items) => items.iter().any(large),
            toml::Value::Table(table) => table.values().any(large),
            _ => false,
        }
    }
    let absurd = toml::Value::try_from(&vehicle).is_ok_and(|v| large(&v))
        || toml::Value::try_from(scenario.disturbance.unwrap_or_default()).is_ok_and(|v| large(&v));
    absurd.then_some("H1 dopri5 large vehicle value")
}

/// Blanks digits and quoted text, keeps 100 characters: the class of an error message (stages
/// of one input's outcome are joined with '\t').
pub fn classify(prefix: &str, message: &str) -> String {
    let mut out = String::with_capacity(prefix.len() + 100);
    out.push_str(prefix);
    out.push(':');
    let mut in_quote = false;
    let mut last_digit = false;
    for c in message.chars() {
        if out.len() > prefix.len() + 100 {
            break;
        }
        if c == '"' {
            if !in_quote {
                out.push_str("\"…\"");
            }
            in_quote = !in_quote;
            continue;
        }
        if in_quote {
            continue;
        }
        if c.is_ascii_digit() {
            if !last_digit {
                out.push('#');
            }
            last_digit = true;
            continue;
        }
        last_digit = false;
        // One line per outcome in the worker's protocol; '\t' separates a target's stages.
        out.push(if c.is_control() { ' ' } else { c });
    }
    out
}

fn text_of(input: &[u8]) -> std::borrow::Cow<'_, str> {
    String::from_utf8_lossy(input)
}

/// Runs a built simulation for at most `limits.ticks` control ticks, if its length is capped.
fn run_simulation(sim: &ttmr_core::Simulation, dt: f64, limits: &Limits) -> String {
    let ticks = sim.t_end() / dt;
    // NaN counts as long.
    if ticks.is_nan() || ticks >= limits.max_run_ticks {
        return "run:skipped-long".into();
    }
    let mut count = 0u64;
    let result = sim.run_with_progress(&mut |_| {
        count += 1;
        if count >= limits.ticks {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    match result {
        Ok(record) => {
            // The record's columns all have the same length.
            let n = record.len();
            for name in ["t", "x_q", "y_q", "theta_q"] {
                if let Some(c) = record.column(name) {
                    assert_eq!(c.len(), n, "record column {name} has another length");
                }
            }
            "run:ok".into()
        }
        Err(ttmr_core::Error::Interrupted { .. }) => "run:interrupted".into(),
        Err(e) => classify("run", &e.to_string()),
    }
}

/// A stepper from the scenario, a few steps with velocity and torque inputs.
fn run_stepper(scenario: &Scenario, rng_seed: u64) -> String {
    let mut stepper = match Stepper::from_scenario(scenario) {
        Ok(s) => s,
        Err(e) => return classify("stepper-new", &e.to_string()),
    };
    let mut rng = Rng::new(rng_seed);
    let dt = scenario.integrator.dt;
    let mut outcome = "stepper:ok".to_string();
    for k in 0..5 {
        let value = |rng: &mut Rng| {
            if rng.chance(0.9) {
                rng.range(-1.0, 1.0)
            } else {
                *rng.pick(&[0.0, -0.0, 1e308, -1e308, 1e-320, f64::NAN, f64::INFINITY])
            }
        };
        let a = value(&mut rng);
        let b = value(&mut rng);
        let input = if k % 2 == 0 {
            Input::Velocity([a, b])
        } else {
            Input::Torque([a, b])
        };
        let step_dt = if rng.chance(0.9) { dt } else { value(&mut rng) };
        if let Err(e) = stepper.step(step_dt, input) {
            outcome = classify("stepper-step", &e.to_string());
        }
    }
    let _ = stepper.outlines();
    outcome
}

/// (a) Scenario::from_toml_str, the to_toml_string round trip, scenario::load (resolve +
/// Simulation::new), Stepper::from_scenario, and a capped run.
pub fn scenario_target(input: &[u8], limits: &Limits) -> String {
    let text = text_of(input);
    let parsed = match Scenario::from_toml_str(&text) {
        Ok(s) => s,
        Err(e) => return classify("parse", &e.to_string()),
    };
    // Documented: to_toml_string round-trips through from_toml_str. Compared as text (NaN ≠ NaN).
    if let Ok(written) = parsed.to_toml_string() {
        match Scenario::from_toml_str(&written) {
            Ok(again) => {
                let rewritten = again
                    .to_toml_string()
                    .expect("re-serializing a parsed scenario");
                assert_eq!(written, rewritten, "to_toml_string does not round-trip");
            }
            Err(e) => panic!("to_toml_string output does not parse: {e}\n---\n{written}"),
        }
    }
    let loader = |_: &str| Ok(REF_CSV.to_string());
    let (scenario, sim) = match simulation::load(&text, "fuzz.toml", "fuzz", &loader) {
        Ok(pair) => pair,
        Err(e) => return classify("load", &e.to_string()),
    };
    let stepper = run_stepper(&scenario, input.len() as u64);
    let run = run_simulation(&sim, scenario.integrator.dt, limits);
    format!("{stepper}\t{run}")
}

/// (b) Sweep::from_toml_str with a loader that serves BASE_TOML (and REF_CSV), the run count,
/// the first and last run's parameters and scenarios, and a capped run of the first.
pub fn sweep_target(input: &[u8], limits: &Limits) -> String {
    let text = text_of(input);
    let loader = |path: &str| {
        if path.ends_with(".csv") {
            Ok(REF_CSV.to_string())
        } else if path.contains("missing") {
            Err(std::io::Error::other("no such file"))
        } else {
            Ok(BASE_TOML.to_string())
        }
    };
    let sweep = match Sweep::from_toml_str(&text, "fuzz-study.toml", &loader) {
        Ok(s) => s,
        Err(e) => return classify("sweep", &e.to_string()),
    };
    let runs = sweep.len();
    let _ = (
        sweep.keys(),
        sweep.base_name(),
        sweep.seed(),
        sweep.is_empty(),
    );
    if runs == 0 {
        return "sweep:zero-runs".into();
    }
    let _ = sweep.parameters(0);
    let _ = sweep.parameters(runs - 1);
    let _ = sweep.to_toml_string();
    let last = sweep.scenario(runs - 1);
    let first = match sweep.scenario(0) {
        Ok(s) => s,
        Err(e) => return classify("scenario0", &e.to_string()),
    };
    let outcome = match ttmr_core::Simulation::new(&first) {
        Ok(sim) => run_simulation(&sim, first.integrator.dt, limits),
        Err(e) => classify("sim0", &e.to_string()),
    };
    format!(
        "{}\t{outcome}",
        if last.is_ok() { "last:ok" } else { "last:err" }
    )
}

/// (c) parse_reference_csv, then the same text as the file of a csv reference through
/// scenario::load (resolve → Reference::from_rows → Simulation::new), and a capped run.
pub fn csv_target(input: &[u8], limits: &Limits) -> String {
    let text = text_of(input);
    let parsed = match scenario::parse_reference_csv(&text) {
        Ok(rows) => {
            for row in &rows {
                assert_eq!(
                    row.len(),
                    6,
                    "a parsed row is not [t, x, y, theta, v, omega]"
                );
            }
            format!("csv:ok-{}", rows.len().min(3))
        }
        Err(e) => classify("csv", &e),
    };
    // The scenario around it: which one depends on the input length (deterministic).
    let track = if input.len() % 2 == 0 {
        "robot"
    } else {
        "trailer"
    };
    let dynamics = ["paper", "exact", "kinematic"][input.len() % 3];
    let scenario_text = format!(
        "[vehicle]\npreset = \"paper-fixed-casters\"\n[model]\ndynamics = \"{dynamics}\"\n\
         [control]\ntype = \"kanayama\"\ntrack = \"{track}\"\n[reference]\ntype = \"csv\"\n\
         file = \"ref.csv\"\n[stop]\nt_end = 0.05\n"
    );
    let csv_text = text.to_string();
    let loader = move |_: &str| Ok(csv_text.clone());
    let loaded = match simulation::load(&scenario_text, "fuzz.toml", "fuzz", &loader) {
        Ok((scenario, sim)) => run_simulation(&sim, scenario.integrator.dt, limits),
        Err(e) => classify("load", &e.to_string()),
    };
    format!("{parsed}\t{loaded}")
}

/// (d) One model input: a vehicle (preset, chain of 1–3 trailers), dynamics, a finite state
/// and torques. Stored as TOML text so a reproducer can be read and edited.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelInput {
    pub preset: String,
    pub layouts: Vec<String>,
    pub dynamics: String,
    pub swivel_disturbance: bool,
    /// How it was generated: "moderate" (|positions| ≤ 100, |speeds| ≤ 20, angles ≤ 10) or
    /// "extreme" (nasty finite values). The target classifies by the values themselves.
    pub tier: String,
    pub state: Vec<f64>,
    pub torque: [f64; 2],
    /// Vehicle parameters set on top of the preset, by dotted key of the `Vehicle` as TOML
    /// (`robot.hitch_offset`, `trailers[1].caster.trail`, …).
    pub params: Vec<(String, f64)>,
}

/// Vehicle parameters the model target varies (the first trailer's, or `trailers[i]`).
const MODEL_PARAMS: &[&str] = &[
    "robot.body_mass",
    "robot.com_offset",
    "robot.body_inertia",
    "robot.wheel_mass",
    "robot.wheel_radius",
    "robot.wheel_separation",
    "robot.wheel_spin_inertia",
    "robot.hitch_offset",
    "robot.wheel_friction",
    "trailers[0].body_mass",
    "trailers[0].com_offset",
    "trailers[0].body_inertia",
    "trailers[0].hitch_offset",
    "trailers[0].hitch_to_axle",
    "trailers[0].width",
    "trailers[0].length",
    "trailers[0].fixed_wheel_mass",
    "trailers[0].fixed_wheel_radius",
    "trailers[0].caster.mass",
    "trailers[0].caster.trail",
    "trailers[0].caster.wheel_radius",
    "trailers[0].caster.spin_inertia",
    "trailers[0].caster.yaw_inertia",
    "trailers[0].caster.rolling_resistance",
    "trailers[0].caster.rolling_resistance_coulomb",
    "trailers[0].caster.swivel_friction",
    "trailers[1].hitch_offset",
    "trailers[1].hitch_to_axle",
    "trailers[1].caster.trail",
    "trailers[2].body_mass",
];

/// Factors applied to a preset value (and a few absolute values).
const PARAM_FACTORS: &[f64] = &[0.0, 1e-9, 1e-6, 1e-3, 0.1, 0.5, 2.0, 10.0, 1e3, 1e6, -1.0];

fn layout_of(name: &str) -> Layout {
    match name {
        "four-casters" => Layout::FourCasters,
        "four-casters-free" => Layout::FourCastersFree,
        _ => Layout::FixedCasters,
    }
}

fn layout_name(layout: Layout) -> &'static str {
    match layout {
        Layout::FixedCasters => "fixed-casters",
        Layout::FourCasters => "four-casters",
        Layout::FourCastersFree => "four-casters-free",
    }
}

fn dynamics_of(name: &str) -> Dynamics {
    match name {
        "exact" => Dynamics::Exact,
        "kinematic" => Dynamics::Kinematic,
        _ => Dynamics::Paper,
    }
}

const EXTREME: &[f64] = &[
    0.0,
    -0.0,
    1.0,
    -1.0,
    1e308,
    -1e308,
    f64::MAX,
    f64::MIN_POSITIVE,
    1e-320,
    5e-324,
    1e150,
    -1e150,
    1e15,
    std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
    std::f64::consts::PI,
    1e6,
    -1e6,
];

/// A (key, value) for `input`'s vehicle: the preset's value times a factor, or a nasty value.
fn param(rng: &mut Rng, input: &ModelInput) -> (String, f64) {
    let mut key = rng.pick(MODEL_PARAMS).to_string();
    for i in input.layouts.len()..3 {
        // Only trailers the chain has (mostly).
        if rng.chance(0.95) {
            key = key.replace(&format!("trailers[{i}]"), "trailers[0]");
        }
    }
    let mut probe = input.clone();
    probe.params.clear();
    let base = probe
        .vehicle_and_dynamics()
        .ok()
        .and_then(|(v, _)| match toml::Value::try_from(&v) {
            Ok(toml::Value::Table(t)) => lookup(&t, &key),
            _ => None,
        })
        .unwrap_or(1.0);
    let value = if rng.chance(0.85) {
        base * rng.pick(PARAM_FACTORS) * rng.range(0.9, 1.1)
    } else {
        *rng.pick(EXTREME)
    };
    (key, value)
}

/// The number at a dotted key (`trailers[0].caster.trail`) of a TOML table.
fn lookup(table: &toml::Table, dotted: &str) -> Option<f64> {
    let mut value: Option<&toml::Value> = None;
    let mut current = table;
    for part in dotted.split('.') {
        let (name, index) = match part.split_once('[') {
            Some((name, rest)) => (name, rest.trim_end_matches(']').parse::<usize>().ok()),
            None => (part, None),
        };
        let mut v = current.get(name)?;
        if let Some(i) = index {
            v = v.as_array()?.get(i)?;
        }
        value = Some(v);
        if let Some(t) = v.as_table() {
            current = t;
        }
    }
    value?.as_float()
}

impl ModelInput {
    fn vehicle_and_dynamics(&self) -> ttmr_core::Result<(Vehicle, Dynamics)> {
        let mut vehicle = Vehicle::preset(&self.preset)?;
        vehicle.trailers = self
            .layouts
            .iter()
            .map(|l| Trailer::paper(layout_of(l)))
            .collect();
        if !self.params.is_empty() {
            let mut table = match toml::Value::try_from(&vehicle) {
                Ok(toml::Value::Table(t)) => t,
                _ => return Err(ttmr_core::Error::scenario("vehicle as TOML")),
            };
            for (key, value) in &self.params {
                ttmr_core::sweep::set_dotted(&mut table, key, toml::Value::Float(*value))
                    .map_err(ttmr_core::Error::scenario)?;
            }
            vehicle = toml::Value::Table(table)
                .try_into()
                .map_err(|e| ttmr_core::Error::scenario(format!("{e}")))?;
        }
        Ok((vehicle, dynamics_of(&self.dynamics)))
    }

    pub fn generate(rng: &mut Rng) -> Self {
        let preset = rng.pick(&Vehicle::PRESETS).to_string();
        let base_layout = layout_name(Vehicle::preset(&preset).unwrap().trailers[0].layout);
        let n = 1 + rng.below(3);
        let layouts = (0..n)
            .map(|_| {
                if rng.chance(0.6) {
                    base_layout.to_string()
                } else {
                    rng.pick(&["fixed-casters", "four-casters", "four-casters-free"])
                        .to_string()
                }
            })
            .collect();
        let mut input = ModelInput {
            preset,
            layouts,
            dynamics: rng.pick(&["paper", "exact", "kinematic"]).to_string(),
            swivel_disturbance: rng.chance(0.5),
            tier: if rng.chance(0.75) {
                "moderate"
            } else {
                "extreme"
            }
            .into(),
            state: Vec::new(),
            torque: [0.0; 2],
            params: Vec::new(),
        };
        // A third of the inputs change 1–3 vehicle parameters (Model::new validates them).
        if rng.chance(0.33) {
            for _ in 0..1 + rng.below(3) {
                input.params.push(param(rng, &input));
            }
        }
        let len = match input.vehicle_and_dynamics() {
            Ok((vehicle, _)) => ttmr_core::StateLayout::new(&vehicle).len(),
            Err(_) => 8,
        };
        let layout = input
            .vehicle_and_dynamics()
            .map(|(v, _)| ttmr_core::StateLayout::new(&v))
            .ok();
        let extreme = input.tier == "extreme";
        input.state = (0..len)
            .map(|i| {
                if extreme && rng.chance(0.5) {
                    return *rng.pick(EXTREME);
                }
                let speed = layout.as_ref().is_some_and(|l| i >= l.first_speed);
                let position = i < 2;
                if position {
                    rng.range(-100.0, 100.0)
                } else if speed {
                    rng.range(-20.0, 20.0) * if rng.chance(0.2) { 0.0 } else { 1.0 }
                } else {
                    // Angles: anywhere, sometimes exactly at ±π/2 hitch (jackknife).
                    match rng.below(10) {
                        0 => std::f64::consts::FRAC_PI_2,
                        1 => 0.0,
                        _ => rng.range(-10.0, 10.0),
                    }
                }
            })
            .collect();
        input.torque = [0, 1].map(|_| {
            if extreme && rng.chance(0.5) {
                *rng.pick(EXTREME)
            } else {
                rng.range(-50.0, 50.0)
            }
        });
        input
    }

    /// 1–3 edits of an input: a state or torque component replaced (extreme value, scaled,
    /// negated, π/2), or the dynamics, swivel switch or a layout changed.
    pub fn mutate(&mut self, rng: &mut Rng) {
        for _ in 0..1 + rng.below(3) {
            let n = self.state.len();
            match rng.below(8) {
                0 => self.dynamics = rng.pick(&["paper", "exact", "kinematic"]).to_string(),
                1 => self.swivel_disturbance = !self.swivel_disturbance,
                2 if !self.layouts.is_empty() => {
                    let i = rng.below(self.layouts.len());
                    self.layouts[i] = rng
                        .pick(&["fixed-casters", "four-casters", "four-casters-free"])
                        .to_string();
                }
                3 => {
                    let i = rng.below(2);
                    self.torque[i] = *rng.pick(EXTREME);
                }
                4 if rng.chance(0.5) => {
                    let p = param(rng, self);
                    self.params.push(p);
                }
                _ if n > 0 => {
                    let i = rng.below(n);
                    let v = self.state[i];
                    self.state[i] = match rng.below(5) {
                        0 => *rng.pick(EXTREME),
                        1 => -v,
                        2 => v * 1e3,
                        3 => v * 1e-3,
                        _ => v + rng.range(-1.0, 1.0),
                    };
                    if !self.state[i].is_finite() {
                        self.state[i] = v;
                    }
                    if self.tier == "moderate" && self.state[i].abs() > 100.0 {
                        self.tier = "extreme".into();
                    }
                }
                _ => {}
            }
        }
        // The state must fit the (possibly changed) layout.
        if let Ok((vehicle, _)) = self.vehicle_and_dynamics() {
            let len = ttmr_core::StateLayout::new(&vehicle).len();
            if rng.chance(0.97) {
                self.state.resize(len, 0.0);
            }
        }
    }

    pub fn to_text(&self) -> String {
        let floats = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:?}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let layouts: Vec<String> = self.layouts.iter().map(|l| format!("\"{l}\"")).collect();
        format!(
            "# ttmr-fuzz model input: Model::state_derivative / Model::terms\npreset = \"{}\"\nlayouts = [{}]\ndynamics = \"{}\"\nswivel_disturbance = {}\ntier = \"{}\"\nstate = [{}]\ntorque = [{}]\nparams = [{}]\n",
            self.preset,
            layouts.join(", "),
            self.dynamics,
            self.swivel_disturbance,
            self.tier,
            floats(&self.state),
            floats(&self.torque),
            self.params
                .iter()
                .map(|(k, v)| format!("[\"{k}\", {v:?}]"))
                .collect::<Vec<_>>()
                .join(", ")
        )
    }

    pub fn from_text(text: &str) -> Result<Self, String> {
        let table: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
        let string = |k: &str| {
            table
                .get(k)
                .and_then(|v| v.as_str())
                .map(String::from)
                .ok_or(format!("{k} missing"))
        };
        let floats = |k: &str| -> Result<Vec<f64>, String> {
            table
                .get(k)
                .and_then(|v| v.as_array())
                .ok_or(format!("{k} missing"))?
                .iter()
                .map(|v| {
                    v.as_float()
                        .or_else(|| v.as_integer().map(|i| i as f64))
                        .ok_or(format!("{k}: not a number"))
                })
                .collect()
        };
        let torque = floats("torque")?;
        Ok(ModelInput {
            preset: string("preset")?,
            layouts: table
                .get("layouts")
                .and_then(|v| v.as_array())
                .ok_or("layouts missing")?
                .iter()
                .filter_map(|v| v.as_str().map(String::from))
                .collect(),
            dynamics: string("dynamics")?,
            swivel_disturbance: table
                .get("swivel_disturbance")
                .and_then(|v| v.as_bool())
                .unwrap_or(false),
            tier: string("tier").unwrap_or_else(|_| "moderate".into()),
            state: floats("state")?,
            torque: [
                torque.first().copied().unwrap_or(0.0),
                torque.get(1).copied().unwrap_or(0.0),
            ],
            params: table
                .get("params")
                .and_then(|v| v.as_array())
                .map(|list| {
                    list.iter()
                        .filter_map(|pair| {
                            let pair = pair.as_array()?;
                            let key = pair.first()?.as_str()?.to_string();
                            let value = pair.get(1)?;
                            let value =
                                value.as_float().or(value.as_integer().map(|i| i as f64))?;
                            Some((key, value))
                        })
                        .collect()
                })
                .unwrap_or_default(),
        })
    }
}

/// What the model target saw, beyond "no panic".
#[derive(Default, Debug, Clone)]
pub struct ModelObservation {
    /// A non-finite derivative at a finite state of the moderate tier with a finite,
    /// invertible mass matrix: worth a look (saved as `odd-model-*`), not asserted.
    pub suspicious: bool,
}

fn derivative<const N: usize>(model: &Model, state: &[f64], torque: &Vector2<f64>) -> Vec<f64> {
    let mut full = SVector::<f64, N>::zeros();
    full.as_mut_slice()[..state.len()].copy_from_slice(state);
    let d = model.state_derivative(&full, torque);
    d.as_slice()[..state.len()].to_vec()
}

/// (d) Model::new, Model::state_derivative (at the capacity and at the exact length the
/// simulation uses for one trailer), Model::terms, and what a non-finite derivative comes with.
pub fn model_target(input: &[u8], _limits: &Limits, obs: &mut ModelObservation) -> String {
    let parsed = match ModelInput::from_text(&text_of(input)) {
        Ok(m) => m,
        Err(e) => return classify("input", &e),
    };
    let (vehicle, dynamics) = match parsed.vehicle_and_dynamics() {
        Ok(v) => v,
        Err(e) => return classify("vehicle", &e.to_string()),
    };
    let model = match Model::new(vehicle, dynamics, parsed.swivel_disturbance.into()) {
        Ok(m) => m,
        Err(e) => return classify("model-new", &e.to_string()),
    };
    // Finite states and torques only (a mutated text may hold inf or NaN).
    if !(parsed
        .state
        .iter()
        .chain(&parsed.torque)
        .all(|v| v.is_finite()))
    {
        return "input:non-finite".into();
    }
    let len = model.layout().len();
    if parsed.state.len() != len {
        // The length check of terms() must reject it (and not panic).
        let torque = Vector2::new(parsed.torque[0], parsed.torque[1]);
        return match model.terms(&parsed.state, &torque) {
            Ok(_) => panic!(
                "Model::terms accepted a state of length {} (layout {len})",
                parsed.state.len()
            ),
            Err(e) => classify("terms-len", &e.to_string()),
        };
    }
    let torque = Vector2::new(parsed.torque[0], parsed.torque[1]);
    let full = derivative::<STATE_CAPACITY>(&model, &parsed.state, &torque);
    // The simulation runs one-trailer layouts at their exact size (8, 10, 11).
    let exact = match len {
        8 => Some(derivative::<8>(&model, &parsed.state, &torque)),
        10 => Some(derivative::<10>(&model, &parsed.state, &torque)),
        11 => Some(derivative::<11>(&model, &parsed.state, &torque)),
        _ => None,
    };
    let mut outcome = String::from(parsed.dynamics.as_str());
    if let Some(exact) = &exact {
        let same = exact.iter().zip(&full).all(|(a, b)| {
            a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()) || {
                let scale = a.abs().max(b.abs()).max(1.0);
                (a - b).abs() <= 1e-9 * scale
            }
        });
        if !same {
            outcome.push_str(":sized-differs");
        }
    }
    let finite = full.iter().all(|v| v.is_finite());
    let terms = model.terms(&parsed.state, &torque);
    let mass_fine = match &terms {
        Ok(t) => {
            let m = &t.mass_matrix;
            m.iter().all(|v| v.is_finite()) && {
                let scale = m.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                let det = m.clone().lu().determinant();
                scale > 0.0 && det.is_finite() && det.abs() > 1e-12 * scale.powi(m.nrows() as i32)
            }
        }
        Err(_) => false,
    };
    if let Err(e) = &terms {
        outcome.push_str(&classify(":terms-err", &e.to_string()));
    }
    outcome.push_str(match (finite, mass_fine) {
        (true, _) => ":finite",
        (false, false) => ":nonfinite-mass-singular-or-nonfinite",
        (false, true) => ":nonfinite-mass-fine",
    });
    // Moderate by value, whatever the file says: |every component| ≤ 100, |torques| ≤ 100 N·m.
    // Vehicle parameters count too: each 0 or within 1e-9..1e9 in magnitude.
    let moderate = parsed
        .state
        .iter()
        .chain(&parsed.torque)
        .all(|v| v.abs() <= 100.0)
        && parsed
            .params
            .iter()
            .all(|(_, v)| *v == 0.0 || (1e-9..=1e9).contains(&v.abs()));
    outcome.push_str(if moderate { ":moderate" } else { ":extreme" });
    if !finite && mass_fine && moderate {
        obs.suspicious = true;
    }
    outcome
}
