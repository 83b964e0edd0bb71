//! The model of L vehicles in SIMD lanes ([`Model::lanes`], issue 16): one `Model<Lanes<L>>`
//! whose lane i holds vehicle i's constants.

use std::cell::{Cell, RefCell};

use nalgebra::{SMatrix, SVector};

use super::{DynamicTerms, Dynamics, Evaluation, Model, ParameterName, Swivel, MAX_CASTERS};
use crate::error::{Error, Result};
use crate::lanes::{lane, Lanes};
use crate::state::StateLayout;
use crate::vehicle::MAX_TRAILERS;

impl Model {
    /// Whether this model and `other` can share a lane model ([`Model::lanes`]): the same
    /// layout (trailers and their wheel arrangements), dynamics variant and swivel switch, and
    /// mass in the same bodies (the builder's one branch on a value). Their parameters are free.
    pub fn shares_lanes_with(&self, other: &Model) -> bool {
        let arrangement =
            |m: &Model| -> Vec<_> { m.vehicle.trailers.iter().map(|t| t.layout).collect() };
        let massive = |m: &Model| -> Vec<bool> {
            std::iter::once(&m.robot_body)
                .chain(&m.trailer_bodies)
                .map(|body| body.mass > 0.0)
                .collect()
        };
        self.layout == other.layout
            && arrangement(self) == arrangement(other)
            && self.dynamics == other.dynamics
            && self.swivel_disturbance == other.swivel_disturbance
            && massive(self) == massive(other)
    }
}

impl<const U: usize, const L: usize> Evaluation<U, Lanes<L>> {
    /// Lane `i` of every quantity: the evaluation of lane i's vehicle at lane i's state, bit
    /// for bit (the yaw rates and swivel rates of the `layout`'s trailers and casters; the
    /// unused entries zero, as the model leaves them).
    pub(crate) fn lane(&self, i: usize, layout: &StateLayout) -> Evaluation<U> {
        let matrix = |m: &SMatrix<Lanes<L>, U, U>| SMatrix::from_fn(|r, c| m[(r, c)].0[i]);
        let vector = |v: &SVector<Lanes<L>, U>| lane(v, i);
        let terms = &self.terms;
        let mut yaw_rates = [0.0; MAX_TRAILERS];
        for (out, v) in yaw_rates
            .iter_mut()
            .zip(&self.yaw_rates)
            .take(layout.trailers)
        {
            *out = v.0[i];
        }
        let mut psi_dot = [0.0; MAX_CASTERS];
        for (out, v) in psi_dot.iter_mut().zip(&self.psi_dot).take(layout.casters) {
            *out = v.0[i];
        }
        Evaluation {
            speeds: vector(&self.speeds),
            robot_position: lane(&self.robot_position, i),
            trailer_velocity: lane(&self.trailer_velocity, i),
            yaw_rates,
            psi_dot,
            terms: DynamicTerms {
                mass: matrix(&terms.mass),
                bias: vector(&terms.bias),
                swivel_mass: matrix(&terms.swivel_mass),
                swivel_bias: vector(&terms.swivel_bias),
                friction: vector(&terms.friction),
            },
        }
    }
}

impl<const L: usize> Model<Lanes<L>> {
    /// The L models as one model in lanes: lane i of every constant is `models[i]`'s, so lane i
    /// of [`Model::state_derivative`] (eqs 4, 11–13, 19) at a state in lanes is `models[i]`'s
    /// bit for bit. The models must share the layout (trailers and their wheel arrangements),
    /// the dynamics variant and the swivel switch; their parameters are free. `vehicle()` is
    /// lane 0's.
    pub fn lanes(models: &[&Model; L]) -> Result<Self> {
        let Some(first) = models.first() else {
            return Err(Error::invalid("lanes", 0, "at least one lane"));
        };
        for (i, model) in models.iter().enumerate() {
            if !model.shares_lanes_with(first) {
                return Err(Error::invalid(
                    "lanes",
                    format!("lane {i}"),
                    "the layout, dynamics, swivel switch and massive bodies of lane 0",
                ));
            }
        }
        let swivel = Swivel::from(first.swivel_disturbance);
        // Every lane's constants in the order the builder lifts them (the same order for one
        // layout and variant: the names are checked).
        let mut lifted: Vec<Vec<(ParameterName, f64)>> = Vec::with_capacity(L);
        for model in models {
            let values = RefCell::new(Vec::new());
            Model::build(
                model.vehicle.clone(),
                model.dynamics,
                swivel,
                &|name, value| {
                    values.borrow_mut().push((name, value));
                    value
                },
            )?;
            lifted.push(values.into_inner());
        }
        let names = |lane: &Vec<(ParameterName, f64)>| -> Vec<ParameterName> {
            lane.iter().map(|&(name, _)| name).collect()
        };
        if lifted.iter().any(|lane| names(lane) != names(&lifted[0])) {
            return Err(Error::invalid(
                "lanes",
                "the vehicles",
                "one layout in every lane",
            ));
        }
        let next = Cell::new(0);
        // The builder's one branch on a value (a body's centre of mass only where it has mass)
        // is taken on lane 0: every lane takes it the same way (`shares_lanes_with`).
        Model::build(first.vehicle.clone(), first.dynamics, swivel, &|_, _| {
            let k = next.get();
            next.set(k + 1);
            Lanes(std::array::from_fn(|i| lifted[i][k].1))
        })
    }
}

/// The lane model of a batch of one model's rollouts, as wide as this CPU's registers (boxed:
/// a lane model of four is 7.5 kB): what torque rollouts ([`crate::stepper::Stepper::rollouts`])
/// and MPPI samples ([`crate::mppi`]) run their candidates through.
#[derive(Debug, Clone)]
pub(crate) enum LaneModel {
    /// Two lanes: the SSE2 register of the x86-64 baseline (and the width of other targets).
    Pairs(Box<Model<Lanes<2>>>),
    /// Four lanes: one AVX2 register, on x86-64 CPUs that have AVX2; a kernel that runs it must
    /// be compiled with AVX2 (`#[target_feature(enable = "avx2")]`).
    #[cfg(target_arch = "x86_64")]
    Quads(Box<Model<Lanes<4>>>),
    /// Eight lanes: one AVX-512 register, on x86-64 CPUs that have AVX-512 (F, DQ, VL); a
    /// kernel that runs it must be compiled with them
    /// (`#[target_feature(enable = "avx512f,avx512dq,avx512vl")]`).
    #[cfg(target_arch = "x86_64")]
    Octets(Box<Model<Lanes<8>>>),
}

impl LaneModel {
    /// The lanes for rollouts of `model` on this CPU, or `None` where lanes do not pay.
    pub(crate) fn for_model(model: &Model) -> Option<Self> {
        Self::with_isa(model, Isa::detect())
    }

    /// The lanes for `model` with the instruction set `isa`. Measured (docs/performance.md,
    /// "Batch rollouts in lanes"): a dynamic model of one trailer pays on fixed casters with
    /// any; on four casters only with AVX2's four lanes or AVX-512's eight (SSE2's two made
    /// the exact model's rollouts 0.80× as fast).
    pub(crate) fn with_isa(model: &Model, isa: Isa) -> Option<Self> {
        let layout = model.layout();
        let one_trailer = model.dynamics() != Dynamics::Kinematic && layout.trailers == 1;
        let fixed = one_trailer && model.vehicle().trailers[0].layout.has_fixed_wheels();
        #[cfg(target_arch = "x86_64")]
        if one_trailer {
            match isa {
                Isa::Avx512 => {
                    return Model::<Lanes<8>>::lanes(&[model; 8])
                        .ok()
                        .map(|m| Self::Octets(Box::new(m)))
                }
                Isa::Avx2 => {
                    return Model::<Lanes<4>>::lanes(&[model; 4])
                        .ok()
                        .map(|m| Self::Quads(Box::new(m)))
                }
                Isa::Sse2 => {}
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = isa;
        fixed
            .then(|| {
                Model::<Lanes<2>>::lanes(&[model; 2])
                    .ok()
                    .map(|m| Self::Pairs(Box::new(m)))
            })
            .flatten()
    }

    /// Candidates per group: the number of lanes.
    pub(crate) fn width(&self) -> usize {
        match self {
            LaneModel::Pairs(_) => 2,
            #[cfg(target_arch = "x86_64")]
            LaneModel::Quads(_) => 4,
            #[cfg(target_arch = "x86_64")]
            LaneModel::Octets(_) => 8,
        }
    }
}

/// The widest SIMD instruction set that lane kernels are compiled for (at run time, in
/// `#[target_feature]` functions) and this CPU has. Every lane operation is the same IEEE-754
/// operation on each (no kernel contracts a multiply and an add), so they give the same bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Isa {
    /// The x86-64 baseline's SSE2 (and any other target): two `f64` a register.
    Sse2,
    /// AVX2: four `f64` a register.
    Avx2,
    /// AVX-512 F (the 512-bit `f64` arithmetic), DQ and VL (conversions and masked selects at
    /// every width): eight `f64` a register.
    Avx512,
}

impl Isa {
    /// This CPU's (x86-64, detected once by the standard library).
    pub(crate) fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512dq")
                && std::arch::is_x86_feature_detected!("avx512vl")
            {
                return Isa::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Isa::Avx2;
            }
        }
        Isa::Sse2
    }
}

#[cfg(test)]
impl Isa {
    /// The instruction sets from `lowest` up that this CPU has, for the tests that run every
    /// kernel it can; each one it lacks is named on stderr.
    pub(crate) fn here_from(lowest: Isa) -> Vec<Isa> {
        [Isa::Sse2, Isa::Avx2, Isa::Avx512]
            .into_iter()
            .filter(|&isa| isa >= lowest)
            .filter(|&isa| {
                let here = Isa::detect() >= isa;
                if !here {
                    eprintln!("no {isa:?} on this CPU: its kernels are not run");
                }
                here
            })
            .collect()
    }
}
