//! The vehicle drawn at one state, in world coordinates (m): what every front end renders (the
//! CLI's SVG path figure, `ttmr.plot`), built once here from [`crate::kinematics::poses`] and the
//! footprints. The core describes; the front ends only draw.

use nalgebra::Vector2;

use crate::error::Result;
use crate::footprint::{robot_outline, trailer_outline, Corners};
use crate::kinematics::poses;
use crate::state::StateLayout;
use crate::vehicle::Vehicle;

/// A straight piece between two points, m.
pub type Segment = [Vector2<f64>; 2];

/// One caster: its kingpin k_i, the wheel's contact c_i = k_i − d_cw e_Ψ (eq 6) and the wheel
/// seen from above (a segment of length 2ρ_cw along Ψ_i through c_i).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CasterSketch {
    /// Kingpin k_i.
    pub kingpin: Vector2<f64>,
    /// Wheel contact c_i.
    pub contact: Vector2<f64>,
    /// The wheel.
    pub wheel: Segment,
}

/// One trailer: outline, drawbar, fixed wheels and casters.
#[derive(Debug, Clone, PartialEq)]
pub struct TrailerSketch {
    /// Body outline ([`trailer_outline`]), counter-clockwise from front-left.
    pub outline: Corners,
    /// Drawbar polyline: the body in front (q or the previous n), the hitch p, this n.
    pub drawbar: [Vector2<f64>; 3],
    /// Fixed wheels [left, right] (none for caster-only trailers), each 2ρ_w long.
    pub fixed_wheels: Vec<Segment>,
    /// Casters in state order.
    pub casters: Vec<CasterSketch>,
}

/// The whole vehicle at one state.
#[derive(Debug, Clone, PartialEq)]
pub struct Sketch {
    /// Robot outline ([`robot_outline`]), counter-clockwise from front-left.
    pub robot: Corners,
    /// Driving wheels [left, right], each 2ρ_h long along θ_q.
    pub driving_wheels: [Segment; 2],
    /// Trailers, first trailer first.
    pub trailers: Vec<TrailerSketch>,
}

/// A wheel of `radius` seen from above: the segment through `centre` along `heading`.
fn wheel(centre: Vector2<f64>, heading: f64, radius: f64) -> Segment {
    let (s, c) = heading.sin_cos();
    let half = Vector2::new(c, s) * radius;
    [centre + half, centre - half]
}

impl Sketch {
    /// The sketch of `vehicle` at `state` (layout order, see [`crate::state`]); a state of the
    /// wrong length is an [`Error::StateLength`](crate::error::Error::StateLength).
    pub fn at(vehicle: &Vehicle, state: &[f64]) -> Result<Sketch> {
        let layout = StateLayout::new(vehicle);
        layout.check_length(state.len())?;
        let pose = poses(vehicle, &layout, state);
        let q = &pose.robot;
        let robot = &vehicle.robot;
        let driving_wheels = pose
            .driving_wheels
            .map(|centre| wheel(centre, q.heading, robot.wheel_radius));
        let mut trailers = Vec::with_capacity(vehicle.trailers.len());
        let mut front = q.position;
        let mut casters = pose.kingpins.iter().zip(&pose.caster_contacts);
        let mut fixed = pose.fixed_wheels.iter();
        for ((trailer, n), hitch) in vehicle
            .trailers
            .iter()
            .zip(&pose.trailers)
            .zip(&pose.hitches)
        {
            let fixed_wheels = if trailer.layout.has_fixed_wheels() {
                fixed
                    .next()
                    .map(|pair| {
                        pair.iter()
                            .map(|&c| wheel(c, n.heading, trailer.fixed_wheel_radius))
                            .collect()
                    })
                    .unwrap_or_default()
            } else {
                Vec::new()
            };
            let casters = casters
                .by_ref()
                .take(trailer.layout.caster_count())
                .map(|(kingpin, contact)| CasterSketch {
                    kingpin: *kingpin,
                    contact: contact.position,
                    wheel: wheel(
                        contact.position,
                        contact.heading,
                        trailer.caster.wheel_radius,
                    ),
                })
                .collect();
            trailers.push(TrailerSketch {
                outline: trailer_outline(trailer, n.position.x, n.position.y, n.heading),
                drawbar: [front, hitch.position, n.position],
                fixed_wheels,
                casters,
            });
            front = n.position;
        }
        Ok(Sketch {
            robot: robot_outline(robot, q.position.x, q.position.y, q.heading),
            driving_wheels,
            trailers,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::Layout;

    #[test]
    fn straight_vehicle_at_rest_lines_up_behind_the_robot() {
        let vehicle = Vehicle::paper(Layout::FourCasters);
        let layout = StateLayout::new(&vehicle);
        let mut state = vec![0.0; layout.len()];
        // n at the origin, everything heading +x: q is r_qp + r_pn ahead of n.
        let ahead = vehicle.robot.hitch_offset + vehicle.trailers[0].hitch_to_axle;
        let sketch = Sketch::at(&vehicle, &state).unwrap();
        let trailer = &sketch.trailers[0];
        assert!((trailer.drawbar[0] - Vector2::new(ahead, 0.0)).norm() < 1e-12);
        assert!((trailer.drawbar[2]).norm() < 1e-12);
        assert_eq!(trailer.casters.len(), 4);
        assert!(trailer.fixed_wheels.is_empty());
        // Ψ = 0: each caster wheel trails its kingpin by d_cw and is 2ρ_cw long along x.
        let caster = trailer.casters[0];
        let trail = vehicle.trailers[0].caster.trail;
        assert!((caster.kingpin - caster.contact - Vector2::new(trail, 0.0)).norm() < 1e-12);
        let length = (caster.wheel[0] - caster.wheel[1]).norm();
        assert!((length - 2.0 * vehicle.trailers[0].caster.wheel_radius).abs() < 1e-12);
        // The left driving wheel sits w_q/2 to the left of q.
        let left = (sketch.driving_wheels[0][0] + sketch.driving_wheels[0][1]) / 2.0;
        let half = vehicle.robot.wheel_separation / 2.0;
        assert!((left - Vector2::new(ahead, half)).norm() < 1e-12);
        state.pop();
        assert!(Sketch::at(&vehicle, &state).is_err());
    }
}
