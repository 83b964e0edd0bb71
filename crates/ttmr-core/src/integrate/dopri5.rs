//! Dormand–Prince 5(4) with Hairer's step-size control, FSAL, dense output and events.
//!
//! This follows Hairer & Wanner's Fortran code DOPRI5 (routines `dopcor`, `hinit`, `contd5`;
//! Hairer, Nørsett & Wanner, Solving ODEs I, sec. II.4–II.6): same tableau, same scaled RMS
//! error norm, same PI ("Lund-stabilised") controller with its constants, same initial step
//! guess and the same 5-coefficient dense output. Over one [`Dopri5::integrate`] call the step
//! sequence is the one DOPRI5 takes. Deviations, all for the stepping API:
//!
//! * a step that would cross `t_limit` is shortened to land on it exactly, and unless its
//!   error asks for a smaller step, the next step resumes at the size the controller had
//!   chosen before the shortening (DOPRI5 only ever shortens its final step);
//! * a non-finite stage or new state rejects the step (shrinking `h` like a very large error
//!   would); the integration fails only once `h` underflows;
//! * forward integration only (`t_limit > t`); no stiffness detection.

use nalgebra::SVector;

use super::{locate_event, Stats, StepInfo};
use crate::error::{Error, Result};

// Dormand–Prince 5(4) tableau (Hairer's CDOPRI).
const C2: f64 = 0.2;
const C3: f64 = 0.3;
const C4: f64 = 0.8;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 0.2;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Difference of the 5th- and 4th-order weights: the local error estimate.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Dense output of Shampine (1986), as in Hairer's code.
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

// Controller constants of DOPRI5 (its defaults for WORK(3), WORK(4), WORK(5)).
/// Lund stabilisation exponent of the PI controller.
const BETA: f64 = 0.04;
/// Exponent of the current error in the PI controller.
const EXPO1: f64 = 0.2 - BETA * 0.75;
/// Smallest ratio hnew/h (fac1 = 0.2): `FACC1 = 1 / fac1`.
const FACC1: f64 = 1.0 / 0.2;
/// Largest ratio hnew/h (fac2 = 10): `FACC2 = 1 / fac2`.
const FACC2: f64 = 1.0 / 10.0;
/// Initial and minimal "previous error" of the PI controller.
const FACOLD_MIN: f64 = 1e-4;
/// Absolute tolerance of [`Dopri5::find_event`] on the event time, s.
const EVENT_TOL: f64 = 1e-12;

/// Settings of [`Dopri5`]; `Default` gives moderate tolerances and Hairer's defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dopri5Settings<const N: usize> {
    /// Relative tolerance (>= 0).
    pub rtol: f64,
    /// Absolute tolerance (> 0, in the units of the state).
    pub atol: f64,
    /// Largest step size, s (`f64::INFINITY` for none).
    pub h_max: f64,
    /// Smallest step size the controller may propose before failing with "step size
    /// underflow", s (steps shortened to land on `t_limit` are exempt).
    pub h_min: f64,
    /// First step size, s; 0 selects it automatically (Hairer's `hinit`, one extra `f` call).
    pub h_init: f64,
    /// Safety factor of the controller (Hairer's 0.9).
    pub safety: f64,
    /// Most step attempts (accepted + rejected) per integration before failing.
    pub max_steps: u64,
    /// Active dimension: error norms use components `0..dim` only (`1..=N`).
    pub dim: usize,
}

impl<const N: usize> Default for Dopri5Settings<N> {
    fn default() -> Self {
        Self {
            rtol: 1e-6,
            atol: 1e-9,
            h_max: f64::INFINITY,
            h_min: 1e-12,
            h_init: 0.0,
            safety: 0.9,
            max_steps: 100_000_000,
            dim: N,
        }
    }
}

impl<const N: usize> Dopri5Settings<N> {
    /// Checks every field; the error names the offending one as `dopri5.<field>`.
    pub fn validate(&self) -> Result<()> {
        let check = |ok: bool, field: &str, value: f64, rule: &str| {
            if ok {
                Ok(())
            } else {
                Err(Error::invalid(format!("dopri5.{field}"), value, rule))
            }
        };
        check(
            self.rtol.is_finite() && self.rtol >= 0.0,
            "rtol",
            self.rtol,
            "must be >= 0 and finite",
        )?;
        check(
            self.atol.is_finite() && self.atol > 0.0,
            "atol",
            self.atol,
            "must be > 0 and finite",
        )?;
        check(self.h_max > 0.0, "h_max", self.h_max, "must be > 0 s")?;
        check(
            self.h_min.is_finite() && self.h_min >= 0.0,
            "h_min",
            self.h_min,
            "must be >= 0 s and finite",
        )?;
        check(
            self.h_init.is_finite() && self.h_init >= 0.0,
            "h_init",
            self.h_init,
            "must be >= 0 s (0 = automatic)",
        )?;
        check(
            self.safety > 0.0 && self.safety <= 1.0,
            "safety",
            self.safety,
            "must be in (0, 1]",
        )?;
        if self.max_steps == 0 {
            return Err(Error::invalid(
                "dopri5.max_steps",
                self.max_steps,
                "must be >= 1",
            ));
        }
        if self.dim == 0 || self.dim > N {
            return Err(Error::invalid(
                "dopri5.dim",
                self.dim,
                format!("must be in 1..={N}"),
            ));
        }
        Ok(())
    }
}

/// Result of one attempted step, before accept/reject.
struct Trial<const N: usize> {
    /// 5th-order solution at `t + h`.
    y1: SVector<f64, N>,
    /// `f(t + h, y1)`: the FSAL stage.
    k7: SVector<f64, N>,
    /// Fifth dense-output coefficient (needs all stages, so it is formed here).
    rcont5: SVector<f64, N>,
    /// Scaled RMS error; `+inf` when a stage or `y1` is not finite.
    err: f64,
}

/// Dormand–Prince 5(4) stepper with adaptive step size, dense output and event location.
///
/// Use: [`Dopri5::new`], then [`Dopri5::reset`] at the initial point, then repeated
/// [`Dopri5::step`] (each makes one accepted step not beyond its `t_limit`), reading
/// [`Dopri5::t`], [`Dopri5::y`], [`Dopri5::dense`] and [`Dopri5::find_event`] in between; or the
/// one-shot [`Dopri5::integrate`].
#[derive(Debug, Clone)]
pub struct Dopri5<const N: usize> {
    settings: Dopri5Settings<N>,
    /// Step-size cap in force (`settings.h_max`, tightened by `integrate` to the span as in
    /// DOPRI5, where HMAX defaults to XEND - X).
    h_max: f64,
    t: f64,
    t_old: f64,
    y: SVector<f64, N>,
    /// `f(t, y)`, reused as the first stage of the next step (FSAL).
    k1: SVector<f64, N>,
    /// Step size the next attempt will use (> 0).
    h: f64,
    /// Step size of the last accepted step (the dense output's scale).
    h_last: f64,
    /// Previous accepted error of the PI controller.
    facold: f64,
    /// Hairer's `rcont1..5` of the last accepted step.
    rcont: [SVector<f64, N>; 5],
    stats: Stats,
    /// Attempts since reset, for `max_steps`.
    attempts: u64,
    /// Whether a successful `reset` has set up the current integration.
    ready: bool,
    /// Whether `h` holds a proposal carried over by [`Dopri5::restart`].
    carried: bool,
}

/// True when components `0..dim` of `v` are all finite.
fn finite<const N: usize>(v: &SVector<f64, N>, dim: usize) -> bool {
    v.iter().take(dim).all(|x| x.is_finite())
}

impl<const N: usize> Dopri5<N> {
    /// Creates a stepper; fails with [`Error::InvalidParameter`] on invalid settings.
    pub fn new(settings: Dopri5Settings<N>) -> Result<Self> {
        settings.validate()?;
        let zero = SVector::<f64, N>::zeros();
        Ok(Self {
            settings,
            h_max: settings.h_max,
            t: 0.0,
            t_old: 0.0,
            y: zero,
            k1: zero,
            h: 0.0,
            h_last: 0.0,
            facold: FACOLD_MIN,
            rcont: [zero; 5],
            stats: Stats::default(),
            attempts: 0,
            ready: false,
            carried: false,
        })
    }

    /// Starts a new integration at `(t0, y0)`: evaluates `f` there, chooses the first step
    /// size and clears the statistics.
    pub fn reset<F>(&mut self, f: &mut F, t0: f64, y0: &SVector<f64, N>) -> Result<()>
    where
        F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
    {
        self.start(f, t0, y0, self.settings.h_max)
    }

    /// Restarts at a discontinuity of `f` (e.g. a new control input at a control tick) from
    /// `(t0, y0)` with its derivative `dydt0 = f(t0, y0)` already known, and the step size the
    /// controller last proposed (capped by `h_max`) instead of a new automatic choice: no
    /// evaluation of `f` here. The controller's error history is reset as by
    /// [`Dopri5::reset`]; before any step has been taken this is [`Dopri5::reset`] with the
    /// given derivative.
    pub fn restart<F>(
        &mut self,
        f: &mut F,
        t0: f64,
        y0: &SVector<f64, N>,
        dydt0: &SVector<f64, N>,
    ) -> Result<()>
    where
        F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
    {
        let (proposal, h) = (self.carried, self.h);
        self.carried = false;
        self.check_start(t0, y0)?;
        self.begin(t0, y0, *dydt0, self.settings.h_max)?;
        self.stats.fevals = 0;
        self.h = if proposal && h.is_finite() && h > 0.0 {
            h.min(self.h_max)
        } else if self.settings.h_init > 0.0 {
            self.settings.h_init.min(self.h_max)
        } else {
            self.initial_step(f)
        };
        self.carried = true;
        self.ready = true;
        Ok(())
    }

    /// `reset` with an explicit step-size cap.
    fn start<F>(&mut self, f: &mut F, t0: f64, y0: &SVector<f64, N>, h_max: f64) -> Result<()>
    where
        F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
    {
        self.carried = false;
        self.check_start(t0, y0)?;
        let k1 = f(t0, y0);
        self.begin(t0, y0, k1, h_max)?;
        self.h = if self.settings.h_init > 0.0 {
            self.settings.h_init.min(h_max)
        } else {
            self.initial_step(f)
        };
        self.ready = true;
        Ok(())
    }

    /// Fails unless the start time and state are finite (and marks the integrator not ready).
    fn check_start(&mut self, t0: f64, y0: &SVector<f64, N>) -> Result<()> {
        self.ready = false;
        if !t0.is_finite() {
            return Err(Error::simulation(t0, "non-finite start time"));
        }
        if !finite(y0, self.settings.dim) {
            return Err(Error::simulation(t0, "non-finite state (initial state)"));
        }
        Ok(())
    }

    /// Sets up an integration from `(t0, y0)` with derivative `k1` (counted as one
    /// evaluation); the step size is the caller's to set.
    fn begin(
        &mut self,
        t0: f64,
        y0: &SVector<f64, N>,
        k1: SVector<f64, N>,
        h_max: f64,
    ) -> Result<()> {
        let dim = self.settings.dim;
        self.stats = Stats::default();
        self.attempts = 0;
        self.stats.fevals += 1;
        if !finite(&k1, dim) {
            return Err(Error::simulation(
                t0,
                "non-finite state (derivative at the initial point)",
            ));
        }
        self.h_max = h_max;
        self.t = t0;
        self.t_old = t0;
        self.y = *y0;
        self.k1 = k1;
        self.h_last = 0.0;
        self.facold = FACOLD_MIN;
        let zero = SVector::<f64, N>::zeros();
        self.rcont = [*y0, zero, zero, zero, zero];
        Ok(())
    }

    /// Hairer's `hinit`: an Euler step of size `0.01 ||y|| / ||f||` probes the second
    /// derivative, and `h` is chosen so that `h^5 max(||f||, ||y''||) = 0.01`.
    fn initial_step<F>(&mut self, f: &mut F) -> f64
    where
        F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
    {
        let (rtol, atol, dim) = (self.settings.rtol, self.settings.atol, self.settings.dim);
        let (t, y, f0) = (self.t, self.y, self.k1);
        // Sums, not means, exactly as in hinit.
        let (mut dnf, mut dny) = (0.0, 0.0);
        for i in 0..dim {
            let sk = atol + rtol * y[i].abs();
            dnf += (f0[i] / sk).powi(2);
            dny += (y[i] / sk).powi(2);
        }
        let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
            1e-6
        } else {
            (dny / dnf).sqrt() * 0.01
        };
        h = h.min(self.h_max);
        let f1 = f(t + h, &(y + f0 * h));
        self.stats.fevals += 1;
        let mut der2 = 0.0;
        for i in 0..dim {
            let sk = atol + rtol * y[i].abs();
            der2 += ((f1[i] - f0[i]) / sk).powi(2);
        }
        let der2 = der2.sqrt() / h;
        // f64::max ignores a NaN der2 (probe left the domain of f): fall back on ||f||.
        let der12 = der2.abs().max(dnf.sqrt());
        let h1 = if der12 <= 1e-15 {
            (h * 1e-3).max(1e-6)
        } else {
            (0.01 / der12).powf(0.2)
        };
        (100.0 * h).min(h1).min(self.h_max)
    }

    /// Computes the stages of a step of size `h` from the current point; `t_new` is the
    /// end time to use (exactly `t_limit` for a shortened last step).
    fn attempt<F>(&mut self, f: &mut F, h: f64, t_new: f64) -> Trial<N>
    where
        F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
    {
        let (t, y, k1) = (self.t, &self.y, &self.k1);
        let k2 = f(t + C2 * h, &(y + k1 * (A21 * h)));
        let k3 = f(t + C3 * h, &(y + (k1 * A31 + k2 * A32) * h));
        let k4 = f(t + C4 * h, &(y + (k1 * A41 + k2 * A42 + k3 * A43) * h));
        let k5 = f(
            t + C5 * h,
            &(y + (k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54) * h),
        );
        let k6 = f(
            t_new,
            &(y + (k1 * A61 + k2 * A62 + k3 * A63 + k4 * A64 + k5 * A65) * h),
        );
        let y1 = y + (k1 * A71 + k3 * A73 + k4 * A74 + k5 * A75 + k6 * A76) * h;
        let k7 = f(t_new, &y1);
        self.stats.fevals += 6;
        let rcont5 = (k1 * D1 + k3 * D3 + k4 * D4 + k5 * D5 + k6 * D6 + k7 * D7) * h;
        let est = (k1 * E1 + k3 * E3 + k4 * E4 + k5 * E5 + k6 * E6 + k7 * E7) * h;

        let (rtol, atol, dim) = (self.settings.rtol, self.settings.atol, self.settings.dim);
        let mut sum = 0.0;
        for i in 0..dim {
            let sk = atol + rtol * y[i].abs().max(y1[i].abs());
            sum += (est[i] / sk).powi(2);
        }
        let mut err = (sum / dim as f64).sqrt();
        // k2 enters neither y1 nor the estimate, so it is checked on its own.
        let all_finite = [&k2, &k3, &k4, &k5, &k6, &k7, &y1]
            .iter()
            .all(|v| finite(v, dim));
        if !all_finite || !err.is_finite() {
            err = f64::INFINITY;
        }
        Trial {
            y1,
            k7,
            rcont5,
            err,
        }
    }

    /// Makes `trial` (of step size `h`, ending at `t_new`) the current step.
    fn accept(&mut self, trial: &Trial<N>, h: f64, t_new: f64) {
        let ydiff = trial.y1 - self.y;
        let bspl = self.k1 * h - ydiff;
        self.rcont = [
            self.y,
            ydiff,
            bspl,
            ydiff - trial.k7 * h - bspl,
            trial.rcont5,
        ];
        self.t_old = self.t;
        self.t = t_new;
        self.y = trial.y1;
        self.k1 = trial.k7;
        self.h_last = h;
        self.stats.accepted += 1;
    }

    fn check_ready(&self) -> Result<()> {
        if self.ready {
            Ok(())
        } else {
            Err(Error::simulation(
                self.t,
                "integrator not started (call reset first)",
            ))
        }
    }

    fn check_attempts(&self) -> Result<()> {
        if self.attempts >= self.settings.max_steps {
            Err(Error::simulation(
                self.t,
                format!("too many steps (max_steps = {})", self.settings.max_steps),
            ))
        } else {
            Ok(())
        }
    }

    /// Makes one accepted step that does not pass `t_limit` (landing on it exactly when the
    /// step would reach or nearly reach it), rejecting and retrying as the controller asks.
    ///
    /// Fails on step-size underflow (also when `f` or the state stays non-finite as `h`
    /// shrinks), on `max_steps`, before [`Dopri5::reset`], or if `t_limit <= t`.
    pub fn step<F>(&mut self, f: &mut F, t_limit: f64) -> Result<StepInfo>
    where
        F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
    {
        self.check_ready()?;
        if t_limit.is_nan() || t_limit <= self.t {
            return Err(Error::simulation(
                self.t,
                format!("t_limit = {t_limit} is not after the current time"),
            ));
        }
        let safety = self.settings.safety;
        let mut rejected: u32 = 0;
        let mut nonfinite = false;
        loop {
            self.check_attempts()?;
            let h_prop = self.h;
            // Hairer's test (0.1|h| <= |t| uround) catches h vanishing against t; h_min a
            // controller that has given up.
            if h_prop.is_nan()
                || h_prop < self.settings.h_min
                || 0.1 * h_prop <= self.t.abs() * f64::EPSILON
            {
                let reason = if nonfinite {
                    format!(
                        "non-finite state (f or y not finite at every step size down to \
                         h = {h_prop:e} s)"
                    )
                } else {
                    format!("step size underflow (h = {h_prop:e} s)")
                };
                return Err(Error::simulation(self.t, reason));
            }
            // Stretch by up to 1 % rather than leave a sliver of a step (DOPRI5's 1.01).
            let last = self.t + 1.01 * h_prop >= t_limit;
            let (h, t_new) = if last {
                (t_limit - self.t, t_limit)
            } else {
                (h_prop, self.t + h_prop)
            };
            self.attempts += 1;
            let trial = self.attempt(f, h, t_new);
            let err = trial.err;
            let fac11 = err.powf(EXPO1);
            // Lund stabilisation: the previous error damps the step-size response.
            let fac = FACC2.max(FACC1.min(fac11 / self.facold.powf(BETA) / safety));
            let mut h_new = h / fac;
            if err <= 1.0 {
                self.facold = err.max(FACOLD_MIN);
                self.accept(&trial, h, t_new);
                if last && h < h_prop && h_new >= h {
                    // The step was cut short to land on t_limit and its error asks for no
                    // reduction: resume with the size the controller had chosen. A short
                    // step's error (often at rounding level) says little about longer ones,
                    // and the growth cap (10x the short step) would otherwise shrink h, down
                    // to a false "underflow" after a very short step.
                    h_new = h_new.max(h_prop);
                }
                h_new = h_new.min(self.h_max);
                if rejected > 0 {
                    // No increase right after a rejection (against the step the controller
                    // proposed, which is `h` unless it was cut short).
                    h_new = h_new.min(h_prop.max(h));
                }
                self.h = h_new;
                self.carried = true;
                return Ok(StepInfo {
                    t_old: self.t_old,
                    t: self.t,
                    h,
                    err,
                    rejected,
                });
            }
            nonfinite = err == f64::INFINITY;
            h_new = h / FACC1.min(fac11 / safety);
            self.stats.rejected += 1;
            rejected += 1;
            self.h = h_new;
            self.carried = true;
        }
    }

    /// Makes one step of exactly `h` (> 0) with the same tableau, without error control:
    /// always accepted (for convergence studies and fixed-rate loops). Dense output and
    /// FSAL work as for [`Dopri5::step`]; the next controlled step size is left unchanged.
    ///
    /// Fails if the new state or a stage is non-finite, or `h` is not a positive finite number.
    pub fn step_fixed<F>(&mut self, f: &mut F, h: f64) -> Result<StepInfo>
    where
        F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
    {
        self.check_ready()?;
        if !(h.is_finite() && h > 0.0) {
            return Err(Error::simulation(
                self.t,
                format!("fixed step h = {h} must be > 0 s"),
            ));
        }
        self.check_attempts()?;
        self.attempts += 1;
        let t_new = self.t + h;
        let trial = self.attempt(f, h, t_new);
        let dim = self.settings.dim;
        if !(finite(&trial.y1, dim) && finite(&trial.k7, dim) && trial.err.is_finite()) {
            return Err(Error::simulation(
                self.t,
                format!("non-finite state (fixed step h = {h:e} s)"),
            ));
        }
        self.accept(&trial, h, t_new);
        Ok(StepInfo {
            t_old: self.t_old,
            t: self.t,
            h,
            err: trial.err,
            rejected: 0,
        })
    }

    /// Integrates from `(t0, y0)` to exactly `t_end` (>= t0) and returns `y(t_end)` and the
    /// statistics; the stepper is left at `t_end` (dense output on the last step).
    ///
    /// As in DOPRI5, the step size is capped at `t_end - t0` as well as at `h_max`.
    pub fn integrate<F>(
        &mut self,
        f: &mut F,
        t0: f64,
        y0: &SVector<f64, N>,
        t_end: f64,
    ) -> Result<(SVector<f64, N>, Stats)>
    where
        F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
    {
        if t_end.is_nan() || t_end < t0 {
            return Err(Error::simulation(
                t0,
                format!("t_end = {t_end} is before t0 = {t0}"),
            ));
        }
        let span = t_end - t0;
        let h_max = if span > 0.0 {
            self.settings.h_max.min(span)
        } else {
            self.settings.h_max
        };
        self.start(f, t0, y0, h_max)?;
        while self.t < t_end {
            self.step(f, t_end)?;
        }
        Ok((self.y, self.stats))
    }

    /// Dense output: the solution at `t` from Hairer's `contd5` interpolant (order 4) of the
    /// last accepted step `[t_old, t]`; exact at both ends; extrapolates (poorly) outside.
    pub fn dense(&self, t: f64) -> SVector<f64, N> {
        // Both ends are returned as stored so that they match y bit for bit (the polynomial
        // reproduces them only up to rounding).
        if t == self.t {
            return self.y;
        }
        if t == self.t_old || self.h_last == 0.0 {
            return self.rcont[0];
        }
        let s = (t - self.t_old) / self.h_last;
        let s1 = 1.0 - s;
        let [r1, r2, r3, r4, r5] = &self.rcont;
        r1 + (r2 + (r3 + (r4 + r5 * s1) * s) * s1) * s
    }

    /// Locates a sign change of the event function `g(t, y)` inside the last accepted step.
    ///
    /// Evaluates `g` at `t_old` and `t`; if it changes sign (or is exactly zero at `t` but
    /// not at `t_old`), returns the crossing time to about 1e-12 s, found by
    /// [`locate_event`] on the dense output. A double crossing within one step is not seen;
    /// a zero exactly at `t_old` belongs to the previous step and is not reported again.
    pub fn find_event<G>(&self, mut g: G) -> Option<f64>
    where
        G: FnMut(f64, &SVector<f64, N>) -> f64,
    {
        if !self.ready || self.stats.accepted == 0 || self.t == self.t_old {
            return None;
        }
        let g_a = g(self.t_old, &self.rcont[0]);
        let g_b = g(self.t, &self.y);
        if g_a == 0.0 || !g_a.is_finite() || !g_b.is_finite() {
            return None;
        }
        if g_b != 0.0 && (g_a > 0.0) == (g_b > 0.0) {
            return None;
        }
        Some(locate_event(
            |s| g(s, &self.dense(s)),
            self.t_old,
            self.t,
            g_a,
            g_b,
            EVENT_TOL,
        ))
    }

    /// Current time (end of the last accepted step), s.
    pub fn t(&self) -> f64 {
        self.t
    }

    /// Start of the last accepted step, s (equals `t()` before the first step).
    pub fn t_old(&self) -> f64 {
        self.t_old
    }

    /// Current state `y(t)`.
    pub fn y(&self) -> &SVector<f64, N> {
        &self.y
    }

    /// `f(t, y)` at the current point (already computed: the FSAL stage).
    pub fn dydt(&self) -> &SVector<f64, N> {
        &self.k1
    }

    /// Step size the next [`Dopri5::step`] will try first, s.
    pub fn h_next(&self) -> f64 {
        self.h
    }

    /// Counters since the last [`Dopri5::reset`].
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// The settings this stepper was built with.
    pub fn settings(&self) -> &Dopri5Settings<N> {
        &self.settings
    }
}
