//! SIMD lanes (issue 16): L vehicles of one layout with their own parameters, evaluated and
//! integrated together, equal the scalar model of each vehicle bit for bit.

mod common;

use common::Rng;
use nalgebra::{SVector, Vector2};
use ttmr_core::integrate::rk4_step;
use ttmr_core::lanes::{lane, pack, Lanes};
use ttmr_core::{Dynamics, Layout, Model, Swivel, Trailer, Vehicle};

/// Vehicle `i` of a batch: the paper's with masses, inertias and geometry moved by up to ±30 %,
/// friction on.
fn vehicle(layouts: &[Layout], rng: &mut Rng) -> Vehicle {
    let mut v = Vehicle::paper(layouts[0]);
    v.trailers = layouts.iter().map(|&l| Trailer::paper(l)).collect();
    let mut jitter = |x: &mut f64| *x *= rng.range(0.7, 1.3);
    jitter(&mut v.robot.body_mass);
    jitter(&mut v.robot.body_inertia);
    jitter(&mut v.robot.hitch_offset);
    v.robot.wheel_friction = 0.2;
    for t in &mut v.trailers {
        jitter(&mut t.body_mass);
        jitter(&mut t.body_inertia);
        jitter(&mut t.hitch_to_axle);
        jitter(&mut t.caster.trail);
        jitter(&mut t.caster.mass);
        t.caster.rolling_resistance = 1.5;
        t.caster.rolling_resistance_coulomb = 0.3;
        t.caster.swivel_friction = 0.02;
    }
    v
}

/// A state with every angle and speed nonzero (hitch angles within ±0.8 rad).
fn state<const N: usize>(model: &Model, rng: &mut Rng) -> SVector<f64, N> {
    let layout = model.layout();
    assert_eq!(layout.len(), N);
    SVector::from_fn(|k, _| {
        if k < 2 {
            rng.range(-3.0, 3.0)
        } else if k < layout.first_speed {
            rng.range(-0.8, 0.8)
        } else {
            rng.range(-1.0, 1.0)
        }
    })
}

/// Four vehicles of `layouts` in lanes against each alone: the derivative at random states,
/// then 300 RK4 steps of 5 ms under each vehicle's own torques, bit for bit.
fn lanes_equal_scalars<const N: usize>(layouts: &[Layout], dynamics: Dynamics, seed: u64) {
    const L: usize = 4;
    let mut rng = Rng(seed);
    let models: Vec<Model> = (0..L)
        .map(|_| Model::new(vehicle(layouts, &mut rng), dynamics, Swivel::Modelled).unwrap())
        .collect();
    let refs: [&Model; L] = std::array::from_fn(|i| &models[i]);
    let lanes = Model::<Lanes<L>>::lanes(&refs).expect("one layout");
    for _ in 0..20 {
        let states: [SVector<f64, N>; L] = std::array::from_fn(|i| state(&models[i], &mut rng));
        let torques: [Vector2<f64>; L] =
            std::array::from_fn(|_| Vector2::new(rng.range(-3.0, 3.0), rng.range(-3.0, 3.0)));
        let torque = Vector2::new(Lanes(torques.map(|t| t[0])), Lanes(torques.map(|t| t[1])));
        let derivative = lanes.state_derivative(&pack(&states), &torque);
        for i in 0..L {
            let scalar = models[i].state_derivative(&states[i], &torques[i]);
            let got = lane(&derivative, i);
            assert!(scalar.iter().all(|v| v.is_finite()));
            for k in 0..N {
                assert_eq!(
                    got[k].to_bits(),
                    scalar[k].to_bits(),
                    "lane {i}, component {k}"
                );
            }
        }
    }
    // Integration: rk4_step over lanes and over each vehicle.
    let starts: [SVector<f64, N>; L] = std::array::from_fn(|i| {
        let mut y = state(&models[i], &mut rng);
        for k in models[i].layout().first_speed..N {
            y[k] *= 0.3;
        }
        y
    });
    let torques: [Vector2<f64>; L] =
        std::array::from_fn(|i| Vector2::new(1.0 + 0.1 * i as f64, 1.3 - 0.2 * i as f64));
    let torque = Vector2::new(Lanes(torques.map(|t| t[0])), Lanes(torques.map(|t| t[1])));
    let mut together = pack(&starts);
    let mut alone = starts;
    for step in 0..300 {
        let t = step as f64 * 0.005;
        together = rk4_step(
            &mut |_, y| lanes.state_derivative(y, &torque),
            t,
            &together,
            0.005,
        );
        for i in 0..L {
            alone[i] = rk4_step(
                &mut |_, y| models[i].state_derivative(y, &torques[i]),
                t,
                &alone[i],
                0.005,
            );
        }
    }
    for i in 0..L {
        assert!(alone[i].iter().all(|v| v.is_finite()));
        assert_ne!(alone[i], starts[i]);
        let got = lane(&together, i);
        for k in 0..N {
            assert_eq!(
                got[k].to_bits(),
                alone[i][k].to_bits(),
                "lane {i}, component {k}"
            );
        }
    }
}

#[test]
fn paper_fixed_casters_in_lanes_equal_each_vehicle_bit_for_bit() {
    lanes_equal_scalars::<8>(&[Layout::FixedCasters], Dynamics::Paper, 1);
}

#[test]
fn exact_four_casters_in_lanes_equal_each_vehicle_bit_for_bit() {
    lanes_equal_scalars::<10>(&[Layout::FourCasters], Dynamics::Exact, 2);
}

#[test]
fn exact_free_yaw_in_lanes_equal_each_vehicle_bit_for_bit() {
    // Three speeds: the lane-by-lane Cholesky solve instead of the 2 × 2 one.
    lanes_equal_scalars::<11>(&[Layout::FourCastersFree], Dynamics::Exact, 3);
}

#[test]
fn a_chain_in_lanes_equals_each_vehicle_bit_for_bit() {
    // The general chain walk (no one-trailer hot path): 2 trailers, 4 + 1 + 4 + 2 = 11 states.
    lanes_equal_scalars::<11>(
        &[Layout::FixedCasters, Layout::FixedCasters],
        Dynamics::Exact,
        4,
    );
}

#[test]
fn lanes_of_different_layouts_or_variants_are_refused() {
    let a = Model::new(
        Vehicle::paper(Layout::FixedCasters),
        Dynamics::Exact,
        Swivel::Modelled,
    )
    .unwrap();
    let b = Model::new(
        Vehicle::paper(Layout::FourCasters),
        Dynamics::Exact,
        Swivel::Modelled,
    )
    .unwrap();
    let c = Model::new(
        Vehicle::paper(Layout::FixedCasters),
        Dynamics::Paper,
        Swivel::Modelled,
    )
    .unwrap();
    let d = Model::new(
        Vehicle::paper(Layout::FixedCasters),
        Dynamics::Exact,
        Swivel::Ignored,
    )
    .unwrap();
    for other in [&b, &c, &d] {
        let e = Model::<Lanes<2>>::lanes(&[&a, other])
            .unwrap_err()
            .to_string();
        assert!(e.contains("lanes") && e.contains("lane 1"), "{e}");
    }
    assert!(Model::<Lanes<2>>::lanes(&[&a, &a]).is_ok());
}
