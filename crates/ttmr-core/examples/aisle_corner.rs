//! A planner's question: which of two candidate velocity profiles takes the robot and its
//! trailer through a 90° aisle corner without the trailer's swept area leaving the aisle?
//!
//! The aisle is 2.0 m wide: along +x, then, after a left corner, along +y. Both candidates drive
//! at 0.6 m/s on the inner side of the first aisle (0.4 m off its centre line, the short way
//! round) and end on the centre line of the second. One takes a wide arc (radius 1.8 m, starting
//! early), the other goes deep and turns late and tight (radius 0.7 m). Each is rolled out with the paper's dynamics (casters included) through
//! the ideal inner loop, and the swept regions are checked against the aisle: the robot alone
//! clears the inner corner on both, but the trailer off-tracks inward.
//!
//! Run with `cargo run --release -p ttmr-core --example aisle_corner`.

use std::f64::consts::FRAC_PI_2;

use nalgebra::Vector2;
use ttmr_core::footprint::{Body, SweptRegion};
use ttmr_core::stepper::{Input, Segment, Stepper, StepperSettings, Trajectory};
use ttmr_core::{Dynamics, Layout, Vehicle};

/// Aisle width, m.
const WIDTH: f64 = 2.0;
/// x of the second aisle's centre line, m (the first aisle's centre line is y = 0).
const CORNER_X: f64 = 4.0;
/// Distance of the first lane from the first aisle's centre line, towards the inner corner, m.
const LANE_OFFSET: f64 = 0.4;
/// Cruise speed, m/s.
const SPEED: f64 = 0.6;
/// Samples between the hulls of the sweep (1 ms each: 12 mm of travel).
const STRIDE: usize = 20;

/// The L-shaped aisle as one simple polygon, counter-clockwise.
fn aisle() -> Vec<Vector2<f64>> {
    let h = WIDTH / 2.0;
    [
        (-4.0, -h),
        (CORNER_X + h, -h),
        (CORNER_X + h, 8.0),
        (CORNER_X - h, 8.0),
        (CORNER_X - h, h),
        (-4.0, h),
    ]
    .iter()
    .map(|&(x, y)| Vector2::new(x, y))
    .collect()
}

/// The aisle's inner corner.
fn inner_corner() -> Vector2<f64> {
    Vector2::new(CORNER_X - WIDTH / 2.0, WIDTH / 2.0)
}

/// A candidate: straight along the first lane (q starts at x = 0), a left quarter circle of
/// `radius` onto the second aisle's centre line, then 4 s up it; returns the segments and their
/// end.
fn candidate(radius: f64) -> (Vec<Segment>, f64) {
    let straight = (CORNER_X - radius) / SPEED;
    let turn = FRAC_PI_2 * radius / SPEED;
    let end = straight + turn + 4.0;
    let segments = vec![
        Segment {
            until: straight,
            input: Input::Velocity([SPEED, 0.0]),
        },
        Segment {
            until: straight + turn,
            input: Input::Velocity([SPEED, SPEED / radius]),
        },
        Segment {
            until: end,
            input: Input::Velocity([SPEED, 0.0]),
        },
    ];
    (segments, end)
}

/// How deep `point` lies inside the sweep: the largest distance from it to the boundary of a
/// hull that contains it (0 when no hull does).
fn depth_inside(sweep: &SweptRegion, point: Vector2<f64>) -> f64 {
    let to_segment = |a: Vector2<f64>, b: Vector2<f64>| {
        let t = ((point - a).dot(&(b - a)) / (b - a).norm_squared()).clamp(0.0, 1.0);
        (point - (a + (b - a) * t)).norm()
    };
    sweep
        .hulls()
        .iter()
        .filter(|h| h.contains(point))
        .map(|h| {
            let v = h.vertices();
            (0..v.len())
                .map(|i| to_segment(v[i], v[(i + 1) % v.len()]))
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max)
}

/// What a planner wants to know about one candidate.
struct Verdict {
    name: &'static str,
    trailer_fits: bool,
    trailer_corner_clearance_m: f64,
    trailer_outside_m2: f64,
    corner_depth_m: f64,
    robot_fits: bool,
    robot_corner_clearance_m: f64,
    max_hitch_angle_rad: f64,
    bulge_m: f64,
}

fn main() -> Result<(), ttmr_core::Error> {
    let stepper = Stepper::new(
        Vehicle::paper(Layout::FixedCasters),
        Dynamics::Paper,
        StepperSettings::default(),
    )?;
    let vehicle = stepper.model().vehicle().clone();
    let start = stepper.state_from_pose([0.0, LANE_OFFSET, 0.0], &[0.0], [SPEED, 0.0])?;
    let aisle = aisle();
    let corner = inner_corner();

    // One trajectory and one sweep buffer, reused for every candidate.
    let mut trajectory = Trajectory::new();
    let mut trailer = SweptRegion::new();
    let mut robot = SweptRegion::new();
    let mut verdicts = Vec::new();
    for (name, radius) in [
        ("wide arc, R = 1.8 m", 1.8),
        ("late and tight, R = 0.7 m", 0.7),
    ] {
        let (commands, horizon) = candidate(radius);
        stepper.rollout(&start, &commands, horizon, &mut trajectory)?;
        trailer.compute(&vehicle, &trajectory, Body::Trailer(0), STRIDE)?;
        robot.compute(&vehicle, &trajectory, Body::Robot, STRIDE)?;
        let max_hitch_angle_rad = trajectory
            .states()
            .map(|s| (s[2] - s[3]).abs())
            .fold(0.0, f64::max);
        verdicts.push(Verdict {
            name,
            trailer_fits: trailer.fits_inside(&aisle),
            trailer_corner_clearance_m: trailer.distance_to(corner),
            trailer_outside_m2: trailer.area_outside(&aisle),
            corner_depth_m: depth_inside(&trailer, corner),
            robot_fits: robot.fits_inside(&aisle),
            robot_corner_clearance_m: robot.distance_to(corner),
            max_hitch_angle_rad,
            bulge_m: trailer.bulge().max(robot.bulge()),
        });
    }

    println!(
        "90° left corner, aisle {WIDTH} m wide, first lane {LANE_OFFSET} m inside the centre line, {SPEED} m/s"
    );
    for v in &verdicts {
        println!("\n{}:", v.name);
        println!(
            "  robot   : {} the aisle, {:.3} m clear of the inner corner",
            if v.robot_fits { "inside" } else { "leaves" },
            v.robot_corner_clearance_m
        );
        if v.trailer_fits {
            println!(
                "  trailer : inside the aisle, {:.3} m clear of the inner corner",
                v.trailer_corner_clearance_m
            );
        } else {
            println!(
                "  trailer : leaves the aisle: {:.4} m² swept outside, the inner corner {:.3} m \
                 deep inside its sweep",
                v.trailer_outside_m2, v.corner_depth_m
            );
        }
        println!(
            "  max |hitch angle| {:.2} rad; the hulls may miss at most {:.1e} m of an arc (bulge)",
            v.max_hitch_angle_rad, v.bulge_m
        );
    }
    let keeps: Vec<&str> = verdicts
        .iter()
        .filter(|v| v.trailer_fits)
        .map(|v| v.name)
        .collect();
    println!();
    match keeps.as_slice() {
        [] => println!("neither candidate keeps the trailer inside the aisle"),
        [one] => println!("choose \"{one}\": the only candidate that keeps the trailer's swept area inside the aisle"),
        _ => println!("both candidates keep the trailer inside the aisle"),
    }
    Ok(())
}
