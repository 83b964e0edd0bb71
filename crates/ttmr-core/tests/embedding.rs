//! The embedding API: stepping and rollouts (bit-identical, allocation-free, thread-safe) and the
//! footprint (corners at hand-computed poses, swept areas and off-tracking in closed form).

use std::f64::consts::{FRAC_PI_2, FRAC_PI_6, PI};
use std::sync::Arc;

use nalgebra::Vector2;
use ttmr_core::footprint::{outlines, Body, ConvexPolygon, Outlines, SweptRegion};
use ttmr_core::kinematics::{steady_circle_hitch_angle, steady_circle_radius_of_n};
use ttmr_core::scenario::InnerLoop;
use ttmr_core::stepper::{Input, Segment, Stepper, StepperSettings, Trajectory};
use ttmr_core::{Dynamics, Error, Layout, Model, Scenario, Simulation, Vehicle};

#[path = "support/counting_allocator.rs"]
mod counting_allocator;
use counting_allocator::allocations_in;

// ---------------------------------------------------------------------------------------
// Helpers.

fn stepper(layout: Layout, dynamics: Dynamics, inner: InnerLoop) -> Stepper {
    let mut settings = StepperSettings::default();
    settings.inner.kind = inner;
    Stepper::new(Vehicle::paper(layout), dynamics, settings).expect("paper vehicle")
}

/// Speed up, curve left, curve right, slow down.
fn velocity_commands() -> Vec<Segment> {
    vec![
        Segment {
            until: 0.25,
            input: Input::Velocity([0.6, 0.0]),
        },
        Segment {
            until: 0.6,
            input: Input::Velocity([0.8, 0.7]),
        },
        Segment {
            until: 0.9,
            input: Input::Velocity([0.8, -0.9]),
        },
        Segment {
            until: 1.0,
            input: Input::Velocity([0.2, 0.0]),
        },
    ]
}

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

fn assert_close(a: Vector2<f64>, b: Vector2<f64>, what: &str) {
    assert!((a - b).norm() < 1e-12, "{what}: {a:?} != {b:?}");
}

/// The corners a `length` × `width` rectangle centred `ahead` of `origin` along `heading` should
/// have: front-left, rear-left, rear-right, front-right.
fn hand_corners(
    origin: Vector2<f64>,
    heading: f64,
    ahead: f64,
    length: f64,
    width: f64,
) -> [Vector2<f64>; 4] {
    let e = Vector2::new(heading.cos(), heading.sin());
    let e_perp = Vector2::new(-heading.sin(), heading.cos());
    let c = origin + e * ahead;
    let (l, w) = (length / 2.0, width / 2.0);
    [
        c + e * l + e_perp * w,
        c - e * l + e_perp * w,
        c - e * l - e_perp * w,
        c + e * l - e_perp * w,
    ]
}

// ---------------------------------------------------------------------------------------
// Stepping and rollouts.

#[test]
fn rollout_equals_stepping_the_same_commands_one_by_one() {
    let torque_commands = vec![
        Segment {
            until: 0.4,
            input: Input::Torque([2.0, 2.0]),
        },
        Segment {
            until: 1.0,
            input: Input::Torque([1.0, 3.0]),
        },
    ];
    let cases = [
        (
            Layout::FixedCasters,
            Dynamics::Paper,
            InnerLoop::Ideal,
            velocity_commands(),
        ),
        (
            Layout::FourCasters,
            Dynamics::Paper,
            InnerLoop::Pi,
            velocity_commands(),
        ),
        (
            Layout::FourCastersFree,
            Dynamics::Exact,
            InnerLoop::ComputedTorque,
            velocity_commands(),
        ),
        (
            Layout::FixedCasters,
            Dynamics::Exact,
            InnerLoop::Ideal,
            torque_commands,
        ),
        (
            Layout::FixedCasters,
            Dynamics::Kinematic,
            InnerLoop::Ideal,
            velocity_commands(),
        ),
    ];
    for (layout, dynamics, inner, commands) in cases {
        let stepper = stepper(layout, dynamics, inner);
        let dt = stepper.settings().dt;
        let initial = stepper
            .state_from_pose([1.0, -2.0, 0.3], &[0.2], [0.0, 0.0])
            .unwrap();
        let horizon = 1.2; // past the last segment: zero input of its kind
        let mut trajectory = Trajectory::new();
        stepper
            .rollout(&initial, &commands, horizon, &mut trajectory)
            .unwrap();
        assert_eq!(trajectory.len(), 1201);
        assert_eq!(trajectory.time(1200), 1200.0 * dt);

        let mut by_hand = stepper.clone();
        by_hand.set_state(&initial).unwrap();
        assert_eq!(bits(by_hand.state()), bits(trajectory.state(0)));
        for k in 0..1200 {
            let t = k as f64 * dt;
            let input = commands
                .iter()
                .find(|s| t < s.until)
                .map_or(commands[commands.len() - 1].input.zero_like(), |s| s.input);
            by_hand.step(dt, input).unwrap();
            assert_eq!(
                bits(by_hand.state()),
                bits(trajectory.state(k + 1)),
                "{layout:?} {dynamics:?} {inner:?}: step {k}"
            );
        }
        // A second call gives the same bits.
        let mut again = Trajectory::new();
        stepper
            .rollout(&initial, &commands, horizon, &mut again)
            .unwrap();
        assert_eq!(trajectory, again);
    }
}

#[test]
fn rollout_reproduces_the_simulation_of_the_same_scenario() {
    let text = r#"
        [control]
        type = "velocity-schedule"
        segments = [{ until = 1.0, v = [0.5, 0.0] }, { until = 3.0, v = [0.7, 0.5] }, { until = 4.0, v = [0.4, -0.6] }]
        [initial]
        hitch_angle = 0.1
    "#;
    let scenario: Scenario = toml::from_str(text).unwrap();
    let record = Simulation::new(&scenario).unwrap().run().unwrap();
    let stepper = Stepper::from_scenario(&scenario).unwrap();
    let commands: Vec<Segment> = scenario
        .control
        .segments()
        .iter()
        .map(|s| Segment {
            until: s.until,
            input: Input::Velocity(s.v.unwrap()),
        })
        .collect();
    let mut trajectory = Trajectory::new();
    stepper
        .rollout(stepper.state(), &commands, 4.0, &mut trajectory)
        .unwrap();
    let names = stepper.model().layout().names();
    let dt = stepper.settings().dt;
    let t = record.column("t").unwrap();
    let mut worst: f64 = 0.0;
    for name in [
        "x_n", "y_n", "theta_n", "theta_q", "psi_1", "psi_2", "v_q", "omega_q",
    ] {
        let column = record.column(name).unwrap();
        let index = names.iter().position(|n| n == name).unwrap();
        for (row, &time) in t.iter().enumerate() {
            let k = (time / dt).round() as usize;
            worst = worst.max((trajectory.state(k)[index] - column[row]).abs());
        }
    }
    assert!(
        worst < 1e-9,
        "largest difference from the simulation: {worst:e}"
    );
}

#[test]
fn wrong_state_lengths_are_refused() {
    let mut stepper = stepper(Layout::FixedCasters, Dynamics::Paper, InnerLoop::Ideal);
    let expected = stepper.model().layout().len();
    let short = vec![0.0; expected - 1];
    match stepper.set_state(&short) {
        Err(Error::StateLength {
            expected: e,
            got,
            layout,
        }) => {
            assert_eq!((e, got), (expected, expected - 1));
            assert!(layout.contains("psi_1"), "{layout}");
        }
        other => panic!("expected a state-length error, got {other:?}"),
    }
    let mut trajectory = Trajectory::new();
    let commands = velocity_commands();
    assert!(matches!(
        stepper.rollout(&short, &commands, 1.0, &mut trajectory),
        Err(Error::StateLength { .. })
    ));
    assert!(matches!(
        outlines(stepper.model().vehicle(), &short),
        Err(Error::StateLength { .. })
    ));
    let backwards = [
        Segment {
            until: 1.0,
            input: Input::Velocity([0.5, 0.0]),
        },
        Segment {
            until: 0.5,
            input: Input::Velocity([0.5, 0.0]),
        },
    ];
    let e = stepper
        .rollout(stepper.state(), &backwards, 1.0, &mut trajectory)
        .unwrap_err();
    assert!(e.to_string().contains("commands[1].until"), "{e}");
}

#[test]
fn rollouts_do_not_allocate_after_the_first() {
    let stepper = stepper(Layout::FixedCasters, Dynamics::Paper, InnerLoop::Ideal);
    let initial = stepper
        .state_from_pose([0.0, 0.0, 0.0], &[0.1], [0.0, 0.0])
        .unwrap();
    let commands = velocity_commands();
    let mut trajectory = Trajectory::new();
    let first = allocations_in(|| {
        stepper
            .rollout(&initial, &commands, 1.2, &mut trajectory)
            .unwrap();
    });
    assert!(first > 0, "the first rollout sizes the buffers");
    for horizon in [1.2, 0.8, 1.2] {
        let n = allocations_in(|| {
            stepper
                .rollout(&initial, &commands, horizon, &mut trajectory)
                .unwrap();
        });
        assert_eq!(n, 0, "rollout of {horizon} s allocated {n} times");
    }
    let mut own = stepper.clone();
    let n = allocations_in(|| {
        for _ in 0..100 {
            own.step(1e-3, Input::Velocity([0.5, 0.2])).unwrap();
        }
    });
    assert_eq!(n, 0, "step allocated {n} times");
    // The counter works.
    assert!(allocations_in(|| drop(std::hint::black_box(vec![1u8; 16]))) > 0);
}

#[test]
fn concurrent_rollouts_equal_sequential_ones() {
    let shared = stepper(Layout::FourCasters, Dynamics::Paper, InnerLoop::Ideal);
    let jobs: Vec<(Vec<f64>, Vec<Segment>)> = (0..4)
        .map(|i| {
            let initial = shared
                .state_from_pose(
                    [0.0, i as f64, 0.1 * i as f64],
                    &[0.05 * i as f64],
                    [0.0, 0.0],
                )
                .unwrap();
            let mut commands = velocity_commands();
            commands[1].input = Input::Velocity([0.8, 0.3 + 0.2 * i as f64]);
            (initial, commands)
        })
        .collect();
    let sequential: Vec<Trajectory> = jobs
        .iter()
        .map(|(initial, commands)| {
            let mut t = Trajectory::new();
            shared.rollout(initial, commands, 1.0, &mut t).unwrap();
            t
        })
        .collect();
    // Two threads share one stepper (rollout takes &self); each does every job, in its own order.
    let results: Vec<Vec<Trajectory>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..2)
            .map(|thread| {
                let (shared, jobs) = (&shared, &jobs);
                scope.spawn(move || {
                    let mut out = vec![Trajectory::new(); jobs.len()];
                    for round in 0..jobs.len() {
                        let j = if thread == 0 {
                            round
                        } else {
                            jobs.len() - 1 - round
                        };
                        shared
                            .rollout(&jobs[j].0, &jobs[j].1, 1.0, &mut out[j])
                            .unwrap();
                    }
                    out
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for per_thread in &results {
        for (a, b) in per_thread.iter().zip(&sequential) {
            assert_eq!(bits(a.times()), bits(b.times()));
            for (x, y) in a.states().zip(b.states()) {
                assert_eq!(bits(x), bits(y));
            }
        }
    }
    // One stepper per thread over one shared model gives the same bits too.
    let model = Arc::clone(shared.model());
    let copy = Stepper::from_model(model, shared.settings()).unwrap();
    let mut t = Trajectory::new();
    copy.rollout(&jobs[2].0, &jobs[2].1, 1.0, &mut t).unwrap();
    assert_eq!(t, sequential[2]);
}

#[test]
fn everything_is_send_and_sync() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<Stepper>();
    send_sync::<StepperSettings>();
    send_sync::<Input>();
    send_sync::<Segment>();
    send_sync::<Trajectory>();
    send_sync::<SweptRegion>();
    send_sync::<ConvexPolygon>();
    send_sync::<Outlines>();
    send_sync::<Model>();
}

// ---------------------------------------------------------------------------------------
// Footprint at a state.

#[test]
fn outline_corners_are_where_the_geometry_puts_them() {
    for layout in [Layout::FixedCasters, Layout::FourCasters] {
        let vehicle = Vehicle::paper(layout);
        let (robot, trailer) = (&vehicle.robot, &vehicle.trailers[0]);
        for hitch_angle in [0.0, FRAC_PI_6, -FRAC_PI_6] {
            let q = Vector2::new(1.5, -0.7);
            let theta_q = 0.4;
            let theta_n = theta_q + hitch_angle;
            let e_q = Vector2::new(theta_q.cos(), theta_q.sin());
            let e_n = Vector2::new(theta_n.cos(), theta_n.sin());
            let p = q - e_q * robot.hitch_offset;
            let n = p - e_n * trailer.hitch_to_axle;
            let casters = layout.caster_count();
            let mut state = vec![n.x, n.y, theta_n, theta_q];
            state.extend(std::iter::repeat_n(0.0, casters + 2));
            let o = outlines(&vehicle, &state).unwrap();
            let expected_robot =
                hand_corners(q, theta_q, robot.com_offset, robot.length, robot.width);
            let ahead = match layout {
                Layout::FixedCasters => trailer.length / 2.0,
                _ => 0.0,
            };
            assert_eq!(ahead, trailer.outline_center());
            let expected_trailer =
                hand_corners(n, theta_n, ahead, trailer.body_length, trailer.body_width);
            for k in 0..4 {
                assert_close(o.robot[k], expected_robot[k], "robot corner");
                assert_close(o.trailers()[0][k], expected_trailer[k], "trailer corner");
            }
            // Spot checks of the hand formulae: the robot's front-left corner of the straight
            // pose, and the trailer's rear corners sitting at n ± (W/2) e⊥ for Fig. 1a.
            if hitch_angle == 0.0 && layout == Layout::FixedCasters {
                let front_left =
                    q + e_q * (0.125 + 0.3) + Vector2::new(-theta_q.sin(), theta_q.cos()) * 0.25;
                assert_close(o.robot[0], front_left, "front-left");
                let rear_left = n + Vector2::new(-theta_n.sin(), theta_n.cos()) * 0.4;
                assert_close(o.trailers()[0][1], rear_left, "rear-left");
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Swept footprint.

#[test]
fn straight_sweep_is_the_analytic_rectangle() {
    let stepper = stepper(Layout::FixedCasters, Dynamics::Kinematic, InnerLoop::Ideal);
    let vehicle = stepper.model().vehicle().clone();
    let initial = stepper
        .state_from_pose([0.3, 0.2, 0.0], &[], [0.5, 0.0])
        .unwrap();
    let commands = [Segment {
        until: 2.0,
        input: Input::Velocity([0.5, 0.0]),
    }];
    let mut trajectory = Trajectory::new();
    stepper
        .rollout(&initial, &commands, 2.0, &mut trajectory)
        .unwrap();
    let last = trajectory.last_state().unwrap();
    let travelled = last[0] - initial[0];
    assert!((travelled - 1.0).abs() < 1e-12);
    let (robot, trailer) = (&vehicle.robot, &vehicle.trailers[0]);
    let trailer_area = trailer.body_width * (trailer.body_length + travelled);
    let robot_area = robot.width * (robot.length + travelled);
    for stride in [10, 37] {
        let sweep = SweptRegion::of(&vehicle, &trajectory, Body::Trailer(0), stride).unwrap();
        assert!(
            (sweep.area() - trailer_area).abs() < 1e-9,
            "stride {stride}: {} vs {trailer_area}",
            sweep.area()
        );
        assert_eq!(sweep.bulge(), 0.0);
    }
    let sweep = SweptRegion::of(&vehicle, &trajectory, Body::Robot, 10).unwrap();
    assert!((sweep.area() - robot_area).abs() < 1e-9);
    // The trailer's front is `gap` behind the robot's rear, so over the last `travelled − gap`
    // the trailer sweeps the robot's band again: the union counts it once.
    let gap = robot.hitch_offset + trailer.hitch_to_axle + robot.com_offset
        - robot.length / 2.0
        - trailer.outline_center()
        - trailer.body_length / 2.0;
    assert!((gap - 0.09).abs() < 1e-12);
    let all = SweptRegion::of(&vehicle, &trajectory, Body::All, 10).unwrap();
    let union = robot_area + trailer_area - robot.width * (travelled - gap);
    assert!(
        (all.area() - union).abs() < 1e-9,
        "{} vs {union}",
        all.area()
    );

    // Against a corridor: the sweep spans y ∈ [−0.2, 0.6], x ∈ [n_0, n_0 + 1.985].
    let x0 = initial[0];
    let rectangle = |x_lo: f64, x_hi: f64, y_lo: f64, y_hi: f64| {
        vec![
            Vector2::new(x_lo, y_lo),
            Vector2::new(x_hi, y_lo),
            Vector2::new(x_hi, y_hi),
            Vector2::new(x_lo, y_hi),
        ]
    };
    let trailer_sweep = SweptRegion::of(&vehicle, &trajectory, Body::Trailer(0), 10).unwrap();
    let wide = rectangle(x0 - 1.0, x0 + 3.0, -0.3, 0.7);
    assert!(trailer_sweep.fits_inside(&wide));
    assert!(trailer_sweep.area_outside(&wide).abs() < 1e-12);
    // A corridor whose upper wall is at y = 0.5 leaves a strip 0.1 m wide outside.
    let narrow = rectangle(x0 - 1.0, x0 + 3.0, -0.3, 0.5);
    assert!(!trailer_sweep.fits_inside(&narrow));
    let strip = 0.1 * (trailer.body_length + travelled);
    assert!((trailer_sweep.area_outside(&narrow) - strip).abs() < 1e-9);
    // Clockwise corridors work the same.
    let mut clockwise = narrow.clone();
    clockwise.reverse();
    assert!((trailer_sweep.area_outside(&clockwise) - strip).abs() < 1e-9);
    // An obstacle on the path, one beside it, a point inside and one 0.3 m to the side.
    assert!(trailer_sweep.intersects(&rectangle(x0 + 1.0, x0 + 1.2, 0.0, 0.1)));
    assert!(!trailer_sweep.intersects(&rectangle(x0 + 1.0, x0 + 1.2, 0.7, 0.9)));
    assert!(trailer_sweep.contains(Vector2::new(x0 + 1.0, 0.2)));
    assert!((trailer_sweep.distance_to(Vector2::new(x0 + 1.0, 0.9)) - 0.3).abs() < 1e-12);
}

/// Distance from the centre to the convex hull of a body edge and its copy rotated by Δ about
/// the centre, for an edge at distance d whose points run from s_rear to s_front (≤ 0 ≤) along
/// the direction of motion from the foot of the perpendicular: max over directions u of
/// min(h(u), h(u rotated back by Δ)) with the support h(α) = d cos α + min(s_rear sin α,
/// s_front sin α). On [0, Δ] the first decreases and the second increases: bisect.
fn hull_distance(d: f64, s_rear: f64, s_front: f64, turn: f64) -> f64 {
    let h = |a: f64| d * a.cos() + (s_rear * a.sin()).min(s_front * a.sin());
    let (mut lo, mut hi) = (0.0, turn);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if h(mid) > h(mid - turn) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    h(lo).min(h(lo - turn))
}

#[test]
fn trailer_off_tracks_inward_on_a_circle_as_the_closed_form_predicts() {
    let radius = 2.0;
    let speed = 0.5;
    for layout in [Layout::FixedCasters, Layout::FourCasters] {
        let stepper = stepper(layout, Dynamics::Kinematic, InnerLoop::Ideal);
        let vehicle = stepper.model().vehicle().clone();
        let (robot, trailer) = (&vehicle.robot, &vehicle.trailers[0]);
        let (r_qp, r_pn) = (robot.hitch_offset, trailer.hitch_to_axle);
        // q on the circle about the origin, heading along it (left turn), hitch in steady state.
        let hitch = steady_circle_hitch_angle(radius, r_qp, r_pn);
        let initial = stepper
            .state_from_pose([radius, 0.0, FRAC_PI_2], &[hitch], [speed, speed / radius])
            .unwrap();
        let commands = [Segment {
            until: 20.0,
            input: Input::Velocity([speed, speed / radius]),
        }];
        let horizon = PI * radius / speed; // half a lap
        let mut trajectory = Trajectory::new();
        stepper
            .rollout(&initial, &commands, horizon, &mut trajectory)
            .unwrap();

        let radius_n = steady_circle_radius_of_n(radius, r_qp, r_pn);
        for state in trajectory.states() {
            let n = Vector2::new(state[0], state[1]);
            assert!(
                (n.norm() - radius_n).abs() < 1e-9,
                "n left its circle: {}",
                n.norm()
            );
            assert!((state[2] - state[3] - hitch).abs() < 1e-9);
        }
        // Nearest outline point to the centre, in the trailer frame (centre at (0, R_n)).
        let center = trailer.outline_center();
        let half = trailer.body_length / 2.0;
        let (rear, front) = (center - half, center + half);
        let x_star = 0.0f64.clamp(rear, front);
        let inner_edge = radius_n - trailer.body_width / 2.0;
        let closed_form = (x_star * x_star + inner_edge * inner_edge).sqrt();
        // The robot's inner edge stays further out: the trailer off-tracks inward.
        assert!(closed_form < radius - robot.width / 2.0);

        for stride in [1, 10] {
            let sweep = SweptRegion::of(&vehicle, &trajectory, Body::Trailer(0), stride).unwrap();
            let measured = sweep.distance_to(Vector2::zeros());
            assert!(
                measured <= closed_form,
                "{layout:?}: {measured} > {closed_form}"
            );
            // Each hull bridges two outlines Δθ apart and so reaches a little further in than
            // the outline ever does; that reach follows from the same geometry.
            let turn = speed / radius * stride as f64 * stepper.settings().dt;
            let hull = hull_distance(inner_edge, rear, front, turn);
            assert!(
                (measured - hull).abs() < 1e-9,
                "{layout:?}, stride {stride}: measured {measured}, hull {hull}, closed form \
                 {closed_form}"
            );
            assert!(closed_form - hull < 0.3 * trailer.body_length * turn);
            // The bulge bound on the outer side is tiny at these steps.
            assert!(
                sweep.bulge() > 0.0 && sweep.bulge() < 1e-5,
                "{}",
                sweep.bulge()
            );
        }
    }
}

#[test]
fn swept_area_of_a_steady_turn_is_the_annulus_sector_plus_the_body() {
    // Rotating rigidly by Φ about a centre outside it, a body whose every circle about the
    // centre meets it in one arc sweeps area(body) + Φ/2 (r_max² − r_min²). The fixed-casters
    // trailer in a steady left turn is such a body: its nearest point is the inner rear corner.
    let (radius, speed, stride) = (2.0, 0.5, 10);
    let stepper = stepper(Layout::FixedCasters, Dynamics::Kinematic, InnerLoop::Ideal);
    let vehicle = stepper.model().vehicle().clone();
    let (robot, trailer) = (&vehicle.robot, &vehicle.trailers[0]);
    let hitch = steady_circle_hitch_angle(radius, robot.hitch_offset, trailer.hitch_to_axle);
    let initial = stepper
        .state_from_pose([radius, 0.0, FRAC_PI_2], &[hitch], [speed, speed / radius])
        .unwrap();
    let commands = [Segment {
        until: 20.0,
        input: Input::Velocity([speed, speed / radius]),
    }];
    let mut trajectory = Trajectory::new();
    stepper
        .rollout(
            &initial,
            &commands,
            FRAC_PI_2 * radius / speed,
            &mut trajectory,
        )
        .unwrap();
    // The rollout ends on the first multiple of dt at or past the horizon.
    let sweep_angle = speed / radius * trajectory.time(trajectory.len() - 1);
    let radius_n = steady_circle_radius_of_n(radius, robot.hitch_offset, trailer.hitch_to_axle);
    let (length, width) = (trailer.body_length, trailer.body_width);
    let r_min = radius_n - width / 2.0;
    let r_max = (length * length + (radius_n + width / 2.0).powi(2)).sqrt();
    let expected = length * width + sweep_angle / 2.0 * (r_max * r_max - r_min * r_min);
    let sweep = SweptRegion::of(&vehicle, &trajectory, Body::Trailer(0), stride).unwrap();
    // Hulls Δθ apart fill the notches between outlines on the inside (≤ r_min Δθ²/2 deep) and
    // miss circular segments (sagitta r_max Δθ²/8, area r_max² Δθ³/12 each) on the outside.
    let turn = speed / radius * stride as f64 * stepper.settings().dt;
    let allowance = (r_min * r_min / 2.0 + r_max * r_max / 12.0) * sweep_angle * turn * turn;
    let area = sweep.area();
    println!("swept {area} m², closed form {expected} m², allowance {allowance:e}");
    assert!(
        (area - expected).abs() < allowance,
        "swept {area} m², closed form {expected} m², allowance {allowance:e}"
    );
}

#[test]
fn convex_hull_and_polygon_queries() {
    let points = [
        Vector2::new(0.0, 0.0),
        Vector2::new(2.0, 0.0),
        Vector2::new(1.0, 0.5), // inside
        Vector2::new(2.0, 1.0),
        Vector2::new(1.0, 1.0), // on an edge: dropped
        Vector2::new(0.0, 1.0),
    ];
    let hull = ConvexPolygon::hull(&points).unwrap();
    assert_eq!(hull.vertices().len(), 4);
    assert!((hull.area() - 2.0).abs() < 1e-15);
    assert!(hull.contains(Vector2::new(1.0, 1.0)));
    assert!(!hull.contains(Vector2::new(1.0, 1.1)));
    assert!((hull.distance_to(Vector2::new(3.0, 2.0)) - 2f64.sqrt()).abs() < 1e-15);
    assert!(ConvexPolygon::hull(&[]).is_none());
    assert!(ConvexPolygon::hull(&[Vector2::new(f64::NAN, 0.0)]).is_none());
    assert!(ConvexPolygon::hull(&[Vector2::zeros(); 9]).is_none());
    // Two overlapping squares: union 1 + 1 − 0.25.
    let square = |x: f64, y: f64| {
        ConvexPolygon::hull(&[
            Vector2::new(x, y),
            Vector2::new(x + 1.0, y),
            Vector2::new(x + 1.0, y + 1.0),
            Vector2::new(x, y + 1.0),
        ])
        .unwrap()
    };
    let area = ttmr_core::footprint::union_area(&[square(0.0, 0.0), square(0.5, 0.5)], None);
    assert!((area - 1.75).abs() < 1e-15, "{area}");
    // A rotated square over an axis-aligned one: crossings split the slabs.
    let diamond = ConvexPolygon::hull(&[
        Vector2::new(0.5, -0.2),
        Vector2::new(1.2, 0.5),
        Vector2::new(0.5, 1.2),
        Vector2::new(-0.2, 0.5),
    ])
    .unwrap();
    // Square ∪ diamond = square + four corner triangles of the diamond beyond it (legs 0.2·√2·…).
    let tip = 0.2; // each tip pokes 0.2 beyond a side, a right isosceles triangle of height 0.2
    let expected = 1.0 + 4.0 * tip * tip;
    let area = ttmr_core::footprint::union_area(&[square(0.0, 0.0), diamond], None);
    assert!((area - expected).abs() < 1e-14, "{area} vs {expected}");
}

// ---------------------------------------------------------------------------------------
// Closed-loop rollouts.

#[test]
fn tracking_rollout_equals_the_ticks_of_a_scenario_run() {
    // The same tick in both: a Stepper tracking the scenario's reference reproduces the run's
    // record (RK4, no [disturbance]) on each inner loop, up to rounding: a run's RK4 step is
    // t_next − t, which differs from dt in the last bit at some ticks.
    for inner in ["ideal", "pi", "computed-torque"] {
        let text = format!(
            "[vehicle]\npreset = \"paper-four-casters\"\n[control]\ntype = \"kanayama\"\n\
             track = \"robot\"\ninner = \"{inner}\"\n[reference]\ntype = \"circle\"\n\
             radius = 4.0\nspeed = 0.5\naccel = 0.25\n[initial]\nhitch_angle = 0.1\n\
             [stop]\nt_end = 3.0\n[output]\nrate_hz = 1000.0\n"
        );
        let scenario: Scenario = toml::from_str(&text).unwrap();
        let simulation = Simulation::new(&scenario).unwrap();
        let record = simulation.run().unwrap();
        let stepper = Stepper::from_scenario(&scenario).unwrap();
        let reference = simulation.reference().unwrap();
        let mut trajectory = Trajectory::new();
        stepper
            .track(
                stepper.state(),
                reference,
                ttmr_core::kanayama::KanayamaGains::default(),
                ttmr_core::control::Track::Robot,
                3.0,
                &mut trajectory,
            )
            .unwrap();
        assert!(
            record.summary.events.is_empty(),
            "{inner}: {:?}",
            record.summary.events
        );
        assert_eq!(trajectory.len(), record.len(), "{inner}");
        let names = stepper.model().layout().names();
        let mut worst: f64 = 0.0;
        for (j, name) in names.iter().enumerate() {
            let column = record.column(name).unwrap();
            for (k, state) in trajectory.states().enumerate() {
                worst = worst.max((state[j] - column[k]).abs() / column[k].abs().max(1.0));
            }
        }
        assert!(worst < 1e-9, "{inner}: largest difference {worst:e}");
        // And the controller really tracked: the robot ends on the circle.
        let end = trajectory.last_state().unwrap();
        assert!(
            end[names.iter().position(|n| n == "v_q").unwrap()] > 0.4,
            "{inner}"
        );
    }
}

/// Batch rollouts (issue 16): every candidate equals stepping its inputs one by one, bit for bit,
/// on any number of threads; a candidate that blows up is reported and NaN past its failure
/// while the others go on; a set cancel flag interrupts; bad inputs are refused with their index.
/// `stepper.rollouts` of `inputs` (`steps` per candidate) from `initial`, checked bit for bit
/// against stepping each candidate by hand, on the default pool and on 1 and 3 threads; the
/// candidate `blown` (whose torques jump at step 20) must fail, NaN from its failure on, and
/// only it. Returns the states.
fn rollouts_equal_stepping(
    stepper: &Stepper,
    initial: &[f64],
    inputs: &[Input],
    steps: usize,
    blown: usize,
) -> Vec<f64> {
    use std::sync::atomic::AtomicBool;
    let never = AtomicBool::new(false);
    let dt = stepper.settings().dt;
    let candidates = inputs.len() / steps;
    let mut states = Vec::new();
    let failed = stepper
        .rollouts(initial, inputs, steps, &never, &mut states)
        .unwrap();
    assert_eq!(failed, vec![blown]);
    let n = initial.len();
    assert_eq!(states.len(), candidates * (steps + 1) * n);
    for c in 0..candidates {
        let rows = &states[c * (steps + 1) * n..(c + 1) * (steps + 1) * n];
        let mut by_hand = stepper.clone();
        by_hand.set_state(initial).unwrap();
        assert_eq!(
            bits(&rows[..n]),
            bits(initial),
            "candidate {c}: initial state"
        );
        let mut failed_at = None;
        for k in 0..steps {
            if by_hand.step(dt, inputs[c * steps + k]).is_err() {
                failed_at = Some(k);
                break;
            }
            assert_eq!(
                bits(by_hand.state()),
                bits(&rows[(k + 1) * n..(k + 2) * n]),
                "candidate {c}: step {k}"
            );
        }
        if c == blown {
            let k = failed_at.expect("the blown candidate fails when stepped too");
            assert!(k >= 20, "it fails after its torques jump, at step {k}");
            assert!(rows[(k + 1) * n..].iter().all(|v| v.is_nan()));
        } else {
            assert_eq!(failed_at, None, "candidate {c}");
        }
    }
    // The same bits on other thread counts.
    #[cfg(feature = "parallel")]
    for threads in [1, 3] {
        let mut again = Vec::new();
        let pool = ttmr_core::sweep::thread_pool(Some(threads)).unwrap();
        let failed = pool
            .install(|| stepper.rollouts(initial, inputs, steps, &never, &mut again))
            .unwrap();
        assert_eq!(failed, vec![blown]);
        assert_eq!(bits(&again), bits(&states), "{threads} threads");
    }
    // A reused buffer, longer or shorter than needed and holding stale values, ends the same.
    for stale_len in [states.len() + 17, states.len() / 3] {
        let mut reused = vec![7.5; stale_len];
        let failed = stepper
            .rollouts(initial, inputs, steps, &never, &mut reused)
            .unwrap();
        assert_eq!(failed, vec![blown]);
        assert_eq!(
            bits(&reused),
            bits(&states),
            "a reused buffer of {stale_len}"
        );
    }
    states
}

#[test]
fn lane_rollouts_of_torques_equal_stepping_each_candidate() {
    // One trailer under torques: candidates go through the model in lanes, two (SSE2, fixed
    // casters) or four (AVX2) at a time; a group with one velocity input, and the candidates
    // left over, stay scalar. The blown candidate 3 shares its lanes with candidate 2 (and 0,
    // 1 in groups of four), which must not notice. 11 candidates: groups of two and of four
    // each meet a full torque group, a mixed group and a short one.
    for (layout, dynamics) in [
        (Layout::FixedCasters, Dynamics::Paper),
        (Layout::FixedCasters, Dynamics::Exact),
        (Layout::FourCasters, Dynamics::Paper),
        (Layout::FourCasters, Dynamics::Exact),
    ] {
        let stepper = stepper(layout, dynamics, InnerLoop::ComputedTorque);
        let initial = stepper
            .state_from_pose([0.5, 1.0, -0.4], &[0.3], [0.4, 0.0])
            .unwrap();
        let (candidates, steps) = (11, 60);
        let inputs: Vec<Input> = (0..candidates * steps)
            .map(|i| {
                let (c, k) = (i / steps, (i % steps) as f64);
                if c == 3 && k >= 20.0 {
                    Input::Torque([1e300, -1e300])
                } else if c == 5 && k == 7.0 {
                    Input::Velocity([0.3, 0.1])
                } else {
                    let c = c as f64;
                    Input::Torque([
                        2.0 * (0.1 * c + 0.05 * k).sin(),
                        1.5 * (0.7 * c - 0.1 * k).cos(),
                    ])
                }
            })
            .collect();
        rollouts_equal_stepping(&stepper, &initial, &inputs, steps, 3);
    }
}

#[test]
fn batch_rollouts_equal_stepping_each_candidate() {
    use std::sync::atomic::AtomicBool;
    let stepper = stepper(
        Layout::FourCasters,
        Dynamics::Exact,
        InnerLoop::ComputedTorque,
    );
    let initial = stepper
        .state_from_pose([0.5, 1.0, -0.4], &[0.3], [0.4, 0.0])
        .unwrap();
    let (candidates, steps) = (7, 60);
    let blown = 4;
    let inputs: Vec<Input> = (0..candidates * steps)
        .map(|i| {
            let (c, k) = ((i / steps) as f64, (i % steps) as f64);
            if i / steps == blown && i % steps >= 20 {
                Input::Torque([1e300, -1e300])
            } else if i / steps == 2 {
                Input::Torque([1.0 + 0.1 * (0.3 * k).sin(), 1.5])
            } else {
                Input::Velocity([
                    0.5 * (0.1 * c + 0.05 * k).sin(),
                    0.8 * (0.7 * c - 0.1 * k).cos(),
                ])
            }
        })
        .collect();
    let never = AtomicBool::new(false);
    let mut states = rollouts_equal_stepping(&stepper, &initial, &inputs, steps, blown);
    // A set cancel flag stops the call, and the buffer holds no states after it.
    let cancelled = AtomicBool::new(true);
    assert!(matches!(
        stepper.rollouts(&initial, &inputs, steps, &cancelled, &mut states),
        Err(Error::Interrupted { .. })
    ));
    assert!(states.is_empty(), "{} values after an error", states.len());
    // Bad inputs, by index.
    let refused = |inputs: &[Input], steps: usize| {
        stepper
            .rollouts(&initial, inputs, steps, &never, &mut Vec::new())
            .unwrap_err()
            .to_string()
    };
    assert!(refused(&inputs, 0).contains("inputs"));
    assert!(refused(&inputs[..steps + 1], steps).contains("of 60 steps"));
    assert!(refused(&[], 1).contains("inputs"));
    let mut bad = inputs.clone();
    bad[65] = Input::Velocity([f64::NAN, 0.0]);
    let message = refused(&bad, steps);
    assert!(
        message.contains("inputs[65]") && message.contains("finite (candidate 1, step 5)"),
        "{message}"
    );
    let kinematic = self::stepper(Layout::FixedCasters, Dynamics::Kinematic, InnerLoop::Ideal);
    let start = kinematic
        .state_from_pose([0.0, 0.0, 0.0], &[0.0], [0.0, 0.0])
        .unwrap();
    let message = kinematic
        .rollouts(
            &start,
            &[Input::Torque([1.0, 1.0])],
            1,
            &never,
            &mut Vec::new(),
        )
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("inputs[0]") && message.contains("velocity"),
        "{message}"
    );
    assert!(
        kinematic
            .rollouts(
                &initial,
                &[Input::Velocity([0.1, 0.0])],
                1,
                &never,
                &mut Vec::new()
            )
            .is_err(),
        "a state of another layout's length"
    );
}
