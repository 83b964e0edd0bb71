//! Vehicle description: robot, trailers and casters as plain serde structs whose field names are
//! the TOML keys of `docs/scenario.md`; the paper's presets (Sec. V) and [`Vehicle::validate`].
//!
//! Every parameter is in SI units (kg, m, kg·m², N·s/m, N·m·s) and radians.

use std::fmt::{self, Display};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::scalar::Real;
use crate::validate;

/// The most trailers a chain may have (fixed-size state storage in the hot path).
pub const MAX_TRAILERS: usize = 4;

/// Declares a parameter struct together with its partial form (every field optional) used by
/// scenario files to override a preset; both deny unknown keys.
macro_rules! parameters {
    (
        $(#[$meta:meta])*
        pub struct $name:ident / $partial:ident {
            $( $(#[$fmeta:meta])* $field:ident : $ty:ty ),* $(,)?
        }
        $( nested { $( $(#[$nmeta:meta])* $nfield:ident : $nty:ident / $npartial:ident ),* $(,)? } )?
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty, )*
            $( $( $(#[$nmeta])* pub $nfield: $nty, )* )?
        }

        #[doc = concat!("Partial [`", stringify!($name), "`]: the keys a scenario sets on top of a preset.")]
        #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $partial {
            $(
                #[doc = concat!("Override of `", stringify!($field), "`.")]
                #[serde(default, skip_serializing_if = "Option::is_none")]
                pub $field: Option<$ty>,
            )*
            $( $(
                #[doc = concat!("Overrides of `", stringify!($nfield), "`.")]
                #[serde(default, skip_serializing_if = "Option::is_none")]
                pub $nfield: Option<$npartial>,
            )* )?
        }

        impl $partial {
            /// Writes every key that is set onto `target`.
            pub fn apply_to(&self, target: &mut $name) {
                $( if let Some(value) = &self.$field { target.$field = value.clone(); } )*
                $( $( if let Some(value) = &self.$nfield { value.apply_to(&mut target.$nfield); } )* )?
            }
        }
    };
}

parameters! {
    /// The differential-drive robot (tractor), Sec. II.
    pub struct Robot / RobotOverrides {
        /// m_B: mass of the robot body, kg.
        body_mass: f64,
        /// r_qcm: distance from q (driving-axle midpoint) forward to the body's centre of mass, m.
        com_offset: f64,
        /// I_q^z: yaw inertia of the robot body about its centre of mass, kg·m².
        body_inertia: f64,
        /// m_h: mass of one driving wheel, kg.
        wheel_mass: f64,
        /// ρ_h: driving-wheel radius, m.
        wheel_radius: f64,
        /// w_q: distance between the driving wheels, m.
        wheel_separation: f64,
        /// I_h^y: spin inertia of one driving wheel about its axle, kg·m².
        wheel_spin_inertia: f64,
        /// I_h^z: yaw inertia of one driving wheel about its vertical diameter, kg·m².
        wheel_yaw_inertia: f64,
        /// r_qp: distance from q back to the hitch p (off-axle when > 0), m.
        hitch_offset: f64,
        /// Viscous friction of each driving wheel about its axle, N·m·s (0: none).
        wheel_friction: f64,
        /// Outline length of the robot (footprint), m; centred on the body's centre of mass.
        length: f64,
        /// Outline width of the robot (footprint), m.
        width: f64,
    }
}

parameters! {
    /// One caster of a trailer (Fig. 2): a wheel trailing its kingpin by d_cw.
    pub struct Caster / CasterOverrides {
        /// m_cw: mass of the caster wheel, kg.
        mass: f64,
        /// d_cw: trail (swivel lead) from the kingpin axis to the wheel centre, m.
        trail: f64,
        /// h_cw: height of the kingpin above the ground, m (no planar effect).
        height: f64,
        /// ρ_cw: caster wheel radius, m.
        wheel_radius: f64,
        /// I_cw^y: spin inertia of the caster wheel about its axle, kg·m².
        spin_inertia: f64,
        /// I_cw^z: yaw inertia of the caster wheel about its vertical axis, kg·m².
        yaw_inertia: f64,
        /// c_rr: viscous rolling resistance along the wheel heading, N·s/m.
        rolling_resistance: f64,
        /// Coulomb rolling resistance along the wheel heading, N (smoothed over 1 mm/s).
        rolling_resistance_coulomb: f64,
        /// c_kp: viscous kingpin friction on the swivel rate relative to the trailer, N·m·s.
        swivel_friction: f64,
    }
}

/// Wheel arrangement of a trailer (Fig. 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Layout {
    /// Fig. 1a: two fixed wheels on an axle through n and two casters at x = l.
    FixedCasters,
    /// Fig. 1b under the paper's assumption: four casters, no lateral slip imposed at n (eq 4).
    FourCasters,
    /// Fig. 1b, physically consistent: four casters and no constraint at n; the trailer yaw rate
    /// ω_n is an extra generalized speed.
    FourCastersFree,
}

impl Layout {
    /// Whether the trailer point n cannot slip sideways (eq 4 holds).
    pub fn constrains_lateral_slip_at_n(self) -> bool {
        !matches!(self, Layout::FourCastersFree)
    }

    /// Whether the trailer has two fixed wheels on an axle through n.
    pub fn has_fixed_wheels(self) -> bool {
        matches!(self, Layout::FixedCasters)
    }

    /// Number of casters.
    pub fn caster_count(self) -> usize {
        match self {
            Layout::FixedCasters => 2,
            Layout::FourCasters | Layout::FourCastersFree => 4,
        }
    }

    /// The TOML spelling.
    pub fn name(self) -> &'static str {
        match self {
            Layout::FixedCasters => "fixed-casters",
            Layout::FourCasters => "four-casters",
            Layout::FourCastersFree => "four-casters-free",
        }
    }
}

parameters! {
    /// One off-axle trailer (Sec. II, Fig. 1).
    pub struct Trailer / TrailerOverrides {
        /// Wheel arrangement (Fig. 1a or 1b).
        layout: Layout,
        /// m_n: mass of the trailer body (platform and payload), kg.
        body_mass: f64,
        /// r_ncm: distance from n forward to the trailer's centre of mass, m.
        com_offset: f64,
        /// I_n^z: yaw inertia of the trailer body about its centre of mass, kg·m².
        body_inertia: f64,
        /// Distance from the previous trailer's point n back to this trailer's hitch, m
        /// (trailers 2.. of a chain; the first trailer hangs on the robot's `hitch_offset`).
        hitch_offset: f64,
        /// r_pn: distance from the hitch p back to the trailer point n, m.
        hitch_to_axle: f64,
        /// l: trailer length (caster x-position, eqs 8–13), m.
        length: f64,
        /// w_n: trailer width (wheel and caster track), m.
        width: f64,
        /// m_w: mass of one fixed wheel, kg.
        fixed_wheel_mass: f64,
        /// I_w^z: yaw inertia of one fixed wheel, kg·m².
        fixed_wheel_yaw_inertia: f64,
        /// ρ_w: fixed-wheel radius, m.
        fixed_wheel_radius: f64,
        /// I_w^y: spin inertia of one fixed wheel (exact variant only), kg·m².
        fixed_wheel_spin_inertia: f64,
        /// Outline length of the trailer body (footprint), m.
        body_length: f64,
        /// Outline width of the trailer body (footprint), m.
        body_width: f64,
    }
    nested {
        /// The casters (all alike).
        caster: Caster / CasterOverrides,
    }
}

/// The whole vehicle: one robot towing a chain of one or more trailers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vehicle {
    /// The tractor.
    pub robot: Robot,
    /// The trailers, first (hitched to the robot) to last.
    pub trailers: Vec<Trailer>,
}

impl Default for Robot {
    /// The paper's robot (Sec. V) with the assumed values of docs/model.md.
    fn default() -> Self {
        Robot {
            body_mass: 50.0,
            com_offset: 0.125,
            body_inertia: 50.0 * (0.6 * 0.6 + 0.5 * 0.5) / 12.0,
            wheel_mass: 2.0,
            wheel_radius: 0.1,
            wheel_separation: 0.45,
            wheel_spin_inertia: 0.01,
            wheel_yaw_inertia: 0.005,
            hitch_offset: 0.5,
            wheel_friction: 0.0,
            length: 0.6,
            width: 0.5,
        }
    }
}

impl Default for Caster {
    /// A 125 mm industrial caster with the paper's wheel mass m_cw = 2.5 kg.
    fn default() -> Self {
        let mass = 2.5;
        let wheel_radius = 0.0625;
        Caster {
            mass,
            trail: 0.04,
            height: 0.13,
            wheel_radius,
            spin_inertia: mass * wheel_radius * wheel_radius / 2.0,
            yaw_inertia: mass * wheel_radius * wheel_radius / 4.0,
            rolling_resistance: 0.0,
            rolling_resistance_coulomb: 0.0,
            swivel_friction: 0.0,
        }
    }
}

/// Kingpin positions (a_i, b_i) from n of a trailer of layout `layout`, length l and width w_n
/// (Fig. 1: casters at x = l, or at ±l/2 for four casters; y = ±w_n/2, left first), in any scalar.
pub fn kingpin_positions<P: Real>(
    layout: Layout,
    length: P,
    width: P,
) -> impl Iterator<Item = (P, P)> {
    let two = P::from(2.0);
    let half_width = width / two;
    let (front, rear) = match layout {
        Layout::FixedCasters => (length, None),
        Layout::FourCasters | Layout::FourCastersFree => (length / two, Some(-length / two)),
    };
    let fronts = [(front, half_width), (front, -half_width)];
    let rears = rear.map(|x| [(x, half_width), (x, -half_width)]);
    fronts.into_iter().chain(rears.into_iter().flatten())
}

impl Trailer {
    /// The paper's trailer in layout `layout` (Sec. V; Fig. 1a has its COM l/2 ahead of n,
    /// Fig. 1b at n).
    pub fn paper(layout: Layout) -> Self {
        let length = 0.985;
        let width = 0.8;
        let body_mass = 150.0;
        Trailer {
            layout,
            body_mass,
            com_offset: if layout.has_fixed_wheels() {
                length / 2.0
            } else {
                0.0
            },
            body_inertia: body_mass * (length * length + width * width) / 12.0,
            hitch_offset: 0.5,
            hitch_to_axle: 0.75,
            length,
            width,
            fixed_wheel_mass: 2.0,
            fixed_wheel_yaw_inertia: 0.005,
            fixed_wheel_radius: 0.1,
            fixed_wheel_spin_inertia: 0.01,
            body_length: length,
            body_width: width,
            caster: Caster::default(),
        }
    }

    /// Kingpin positions (a_i, b_i) in the trailer frame from n, caster 1 first (MODEL-NOTES
    /// numbering: (−1)^(i+1) w_n/2, so odd casters are on the left).
    pub fn caster_positions(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        kingpin_positions(self.layout, self.length, self.width)
    }

    /// Longitudinal centre of the outline in the trailer frame: midway between the foremost and
    /// rearmost wheel contacts (n and l for Fig. 1a, n for Fig. 1b).
    pub fn outline_center(&self) -> f64 {
        match self.layout {
            Layout::FixedCasters => self.length / 2.0,
            Layout::FourCasters | Layout::FourCastersFree => 0.0,
        }
    }
}

impl Vehicle {
    /// Names accepted by [`Vehicle::preset`].
    pub const PRESETS: [&'static str; 3] = [
        "paper-fixed-casters",
        "paper-four-casters",
        "paper-four-casters-free",
    ];

    /// The paper's vehicle (Sec. V) with one trailer of the given layout.
    pub fn paper(layout: Layout) -> Self {
        Vehicle {
            robot: Robot::default(),
            trailers: vec![Trailer::paper(layout)],
        }
    }

    /// A preset by name: `paper-fixed-casters` (Fig. 1a), `paper-four-casters` (Fig. 1b, eq 4),
    /// `paper-four-casters-free` (Fig. 1b, trailer yaw free). `fixed-casters` etc. also work.
    pub fn preset(name: &str) -> Result<Self> {
        let layout = match name.strip_prefix("paper-").unwrap_or(name) {
            "fixed-casters" => Layout::FixedCasters,
            "four-casters" => Layout::FourCasters,
            "four-casters-free" => Layout::FourCastersFree,
            _ => {
                return Err(Error::invalid(
                    "vehicle.preset",
                    format!("{name:?}"),
                    format!("must be one of {}", Self::PRESETS.join(", ")),
                ))
            }
        };
        Ok(Self::paper(layout))
    }

    /// Total number of casters over all trailers.
    pub fn caster_count(&self) -> usize {
        self.trailers.iter().map(|t| t.layout.caster_count()).sum()
    }

    /// Checks every parameter against what is physically possible; the error names the dotted
    /// key, the value and the rule.
    pub fn validate(&self) -> Result<()> {
        if self.trailers.is_empty() {
            return Err(Error::invalid(
                "vehicle.trailers",
                "[]",
                "at least one trailer is needed",
            ));
        }
        if self.trailers.len() > MAX_TRAILERS {
            return Err(Error::invalid(
                "vehicle.trailers",
                format!("{} trailers", self.trailers.len()),
                format!("at most {MAX_TRAILERS} trailers are supported"),
            ));
        }
        let r = &self.robot;
        let robot: &dyn Display = &"vehicle.robot";
        positive(robot, "body_mass", r.body_mass, "kg")?;
        finite(robot, "com_offset", r.com_offset)?;
        non_negative(robot, "body_inertia", r.body_inertia, "kg·m²")?;
        non_negative(robot, "wheel_mass", r.wheel_mass, "kg")?;
        positive(robot, "wheel_radius", r.wheel_radius, "m")?;
        positive(robot, "wheel_separation", r.wheel_separation, "m")?;
        non_negative(robot, "wheel_spin_inertia", r.wheel_spin_inertia, "kg·m²")?;
        non_negative(robot, "wheel_yaw_inertia", r.wheel_yaw_inertia, "kg·m²")?;
        if !(r.hitch_offset.is_finite() && r.hitch_offset > 0.0) {
            return Err(Error::invalid(
                format!("{robot}.hitch_offset"),
                r.hitch_offset,
                "must be > 0 m: the hitch p must lie behind the driving axle (off-axle hitch)",
            ));
        }
        non_negative(robot, "wheel_friction", r.wheel_friction, "N·m·s")?;
        positive(robot, "length", r.length, "m")?;
        positive(robot, "width", r.width, "m")?;

        let single = self.trailers.len() == 1;
        for (index, t) in self.trailers.iter().enumerate() {
            let prefix = TrailerKeys { index, single };
            let p: &dyn Display = &prefix;
            positive(p, "body_mass", t.body_mass, "kg")?;
            finite(p, "com_offset", t.com_offset)?;
            non_negative(p, "body_inertia", t.body_inertia, "kg·m²")?;
            if index > 0 {
                positive(
                    p,
                    "hitch_offset",
                    t.hitch_offset,
                    "m (behind the previous trailer's n)",
                )?;
            }
            if !(t.hitch_to_axle.is_finite() && t.hitch_to_axle > 0.0) {
                return Err(Error::invalid(
                    format!("{p}.hitch_to_axle"),
                    t.hitch_to_axle,
                    "must be > 0 m: the hitch p must lie ahead of the trailer point n (r_pn > 0)",
                ));
            }
            positive(p, "length", t.length, "m")?;
            positive(p, "width", t.width, "m")?;
            non_negative(p, "fixed_wheel_mass", t.fixed_wheel_mass, "kg")?;
            non_negative(
                p,
                "fixed_wheel_yaw_inertia",
                t.fixed_wheel_yaw_inertia,
                "kg·m²",
            )?;
            positive(p, "fixed_wheel_radius", t.fixed_wheel_radius, "m")?;
            non_negative(
                p,
                "fixed_wheel_spin_inertia",
                t.fixed_wheel_spin_inertia,
                "kg·m²",
            )?;
            positive(p, "body_length", t.body_length, "m")?;
            positive(p, "body_width", t.body_width, "m")?;
            let c = &t.caster;
            let cp: &dyn Display = &Dotted(p, "caster");
            non_negative(cp, "mass", c.mass, "kg")?;
            validate::check(
                Dotted(cp, "trail"),
                c.trail,
                "must be ≥ 1e-6 m (the wheel must trail its kingpin; Ψ̇ divides by d_cw)",
                |v| v >= 1e-6,
            )?;
            non_negative(cp, "height", c.height, "m")?;
            positive(cp, "wheel_radius", c.wheel_radius, "m")?;
            non_negative(cp, "spin_inertia", c.spin_inertia, "kg·m²")?;
            non_negative(cp, "yaw_inertia", c.yaw_inertia, "kg·m²")?;
            non_negative(cp, "rolling_resistance", c.rolling_resistance, "N·s/m")?;
            non_negative(
                cp,
                "rolling_resistance_coulomb",
                c.rolling_resistance_coulomb,
                "N",
            )?;
            non_negative(cp, "swivel_friction", c.swivel_friction, "N·m·s")?;
        }
        Ok(())
    }
}

/// Where a trailer's keys are written: `vehicle.trailer` (the one trailer) or
/// `vehicle.trailers[i]` (a chain); formatted only where a key is named. The one rule of a
/// trailer's scenario keys (validation errors, parameter keys).
pub(crate) struct TrailerKeys {
    /// The trailer's place in the chain (0: the first, behind the robot).
    pub index: usize,
    /// Whether it is the vehicle's only trailer.
    pub single: bool,
}

impl Display for TrailerKeys {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.single {
            f.write_str("vehicle.trailer")
        } else {
            write!(f, "vehicle.trailers[{}]", self.index)
        }
    }
}

/// The dotted key `parent.key`, formatted only when an error names it (validating a vehicle
/// allocates nothing).
struct Dotted<'a>(&'a dyn Display, &'a str);

impl Display for Dotted<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}", self.0, self.1)
    }
}

fn finite(prefix: &dyn Display, key: &str, value: f64) -> Result<()> {
    validate::finite(Dotted(prefix, key), value).map(drop)
}

fn positive(prefix: &dyn Display, key: &str, value: f64, unit: &str) -> Result<()> {
    validate::positive(Dotted(prefix, key), value, unit).map(drop)
}

fn non_negative(prefix: &dyn Display, key: &str, value: f64, unit: &str) -> Result<()> {
    validate::non_negative(Dotted(prefix, key), value, unit).map(drop)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_defaults_match_model_notes() {
        let v = Vehicle::paper(Layout::FixedCasters);
        assert!((v.robot.body_inertia - 2.541_666_7).abs() < 1e-6);
        assert!((v.trailers[0].body_inertia - 20.127_812_5).abs() < 1e-9);
        assert!((v.trailers[0].caster.spin_inertia - 0.004_882_812_5).abs() < 1e-15);
        assert!((v.trailers[0].caster.yaw_inertia - 0.002_441_406_25).abs() < 1e-15);
        assert_eq!(v.trailers[0].com_offset, 0.4925);
        assert_eq!(
            Vehicle::paper(Layout::FourCasters).trailers[0].com_offset,
            0.0
        );
        v.validate().unwrap();
    }

    #[test]
    fn caster_numbering_follows_the_notes() {
        let t = Trailer::paper(Layout::FourCasters);
        let p: Vec<_> = t.caster_positions().collect();
        assert_eq!(
            p,
            vec![
                (0.4925, 0.4),
                (0.4925, -0.4),
                (-0.4925, 0.4),
                (-0.4925, -0.4)
            ]
        );
        let t = Trailer::paper(Layout::FixedCasters);
        let p: Vec<_> = t.caster_positions().collect();
        assert_eq!(p, vec![(0.985, 0.4), (0.985, -0.4)]);
    }

    #[test]
    fn validate_names_field_value_and_rule() {
        let mut v = Vehicle::paper(Layout::FixedCasters);
        v.trailers[0].hitch_to_axle = 0.0;
        let e = v.validate().unwrap_err().to_string();
        assert!(
            e.contains("vehicle.trailer.hitch_to_axle = 0") && e.contains("> 0"),
            "{e}"
        );
        let mut v = Vehicle::paper(Layout::FixedCasters);
        v.robot.body_mass = -3.0;
        assert!(v
            .validate()
            .unwrap_err()
            .to_string()
            .contains("vehicle.robot.body_mass = -3"));
        let mut v = Vehicle::paper(Layout::FourCasters);
        v.trailers[0].caster.yaw_inertia = -1e-3;
        assert!(v
            .validate()
            .unwrap_err()
            .to_string()
            .contains("caster.yaw_inertia"));
        let mut v = Vehicle::paper(Layout::FourCasters);
        v.trailers[0].caster.trail = 0.0;
        assert!(v
            .validate()
            .unwrap_err()
            .to_string()
            .contains("caster.trail = 0"));
        let mut v = Vehicle::paper(Layout::FourCasters);
        v.robot.wheel_radius = f64::NAN;
        assert!(v.validate().is_err());
        let mut v = Vehicle::paper(Layout::FourCasters);
        v.robot.hitch_offset = -0.1;
        assert!(v.validate().unwrap_err().to_string().contains("off-axle"));
    }

    #[test]
    fn overrides_apply_only_what_is_set() {
        let mut t = Trailer::paper(Layout::FixedCasters);
        let o = TrailerOverrides {
            body_mass: Some(80.0),
            caster: Some(CasterOverrides {
                trail: Some(0.06),
                ..Default::default()
            }),
            ..Default::default()
        };
        o.apply_to(&mut t);
        assert_eq!(t.body_mass, 80.0);
        assert_eq!(t.caster.trail, 0.06);
        assert_eq!(t.caster.mass, 2.5);
        assert_eq!(t.length, 0.985);
    }
}
