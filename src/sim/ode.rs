//! Adaptive Dormand–Prince 5(4) integrator (DOPRI5) with dense output and event location,
//! and what it shares with the stiff integrator ([`crate::sim::rodas`]): [`Integrator`],
//! [`AcceptedStep`], [`Tolerances`], the error norm and the initial step.
//!
//! Coefficients, error norm, step-size control, initial step (`hinit`) and dense output
//! (`contd5`) follow Hairer's `dopri5.f` (Hairer, Nørsett & Wanner, Solving ODEs I).

use nalgebra::Vector3;

type V3 = Vector3<f64>;

const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;

const A21: f64 = 1.0 / 5.0;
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

// 5th-order weights (= row 7 of A, FSAL).
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;

// Error weights e = b - bhat.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

// Dense output (contd5).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

const SAFE: f64 = 0.9;
/// 1/fac1: largest step reduction factor (h_new >= 0.2 h).
const FACC1: f64 = 1.0 / 0.2;
/// 1/fac2: largest step increase factor (h_new <= 10 h).
const FACC2: f64 = 1.0 / 10.0;
/// Lund stabilisation (PI control) exponent, Hairer's default.
const BETA: f64 = 0.04;
const EXPO1: f64 = 0.2 - BETA * 0.75;

/// Scalar relative and absolute tolerance applied to every component.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance: the error allowed per unit of |y|.
    pub rtol: f64,
    /// Absolute tolerance: the error allowed where y is near 0, in y's units.
    pub atol: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Self {
            rtol: 1e-8,
            atol: 1e-10,
        }
    }
}

/// One accepted step from (t0, y0) to (t1, y1) with its 4th-order dense output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AcceptedStep {
    /// Start time.
    pub t0: f64,
    /// End time (before `t0` when integrating backwards).
    pub t1: f64,
    /// State at `t0`.
    pub y0: Vector3<f64>,
    /// State at `t1` (the 5th-order solution).
    pub y1: Vector3<f64>,
    /// rcont2..rcont5 of `contd5` (rcont1 = y0).
    rcont: [V3; 4],
}

impl AcceptedStep {
    pub(crate) fn constant(t: f64, y: V3) -> Self {
        Self {
            t0: t,
            t1: t,
            y0: y,
            y1: y,
            rcont: [V3::zeros(); 4],
        }
    }

    /// Dense-output state at `t` (meant for t in [t0, t1]; exact y0/y1 at the ends).
    pub fn dense(&self, t: f64) -> Vector3<f64> {
        if t == self.t1 {
            return self.y1;
        }
        let h = self.h();
        if t == self.t0 || h == 0.0 {
            return self.y0;
        }
        let s = (t - self.t0) / h;
        let s1 = 1.0 - s;
        let [r2, r3, r4, r5] = &self.rcont;
        self.y0 + (r2 + (r3 + (r4 + r5 * s1) * s) * s1) * s
    }

    /// Signed step length t1 - t0.
    pub fn h(&self) -> f64 {
        self.t1 - self.t0
    }

    /// The step with the cubic Hermite interpolant of its ends as dense output (`contd5`'s
    /// form without its quartic term): f0 = f(t0, y0), f1 = f(t1, y1).
    pub(crate) fn hermite(t0: f64, t1: f64, y0: V3, y1: V3, f0: &V3, f1: &V3) -> Self {
        let h = t1 - t0;
        let r2 = y1 - y0;
        let r3 = f0 * h - r2;
        let r4 = r2 - f1 * h - r3;
        Self {
            t0,
            t1,
            y0,
            y1,
            rcont: [r2, r3, r4, V3::zeros()],
        }
    }
}

/// An adaptive one-step integrator of y' = f(t, y) in R³ with dense output.
pub trait Integrator {
    /// Limit the step-size magnitude (non-positive or NaN means unlimited).
    fn set_max_step(&mut self, h_max: f64);

    /// Current time.
    fn t(&self) -> f64;

    /// Current state.
    fn y(&self) -> Vector3<f64>;

    /// Take one accepted step, never past `t_stop` (lands exactly on it when it would pass).
    ///
    /// Returns the accepted step with its dense output; `f(t, y)` is the right-hand side,
    /// and its last evaluation is at the accepted step's end. Integrates backwards when
    /// `t_stop < t`; `t_stop == t` gives a zero-length step. Err if the step size underflows
    /// (h < 1e-14 * max(1, |t|)) or f returns a non-finite value (at the current point, or in
    /// trial stages that persist down to underflow).
    fn step<F: FnMut(f64, &Vector3<f64>) -> Vector3<f64>>(
        &mut self,
        f: &mut F,
        t_stop: f64,
    ) -> Result<AcceptedStep, OdeError>;

    /// Restart at (t, y) after a discontinuity: keeps tolerances and step size, forgets f.
    fn restart(&mut self, t: f64, y: Vector3<f64>);

    /// (accepted steps, rejected steps, right-hand-side evaluations).
    fn stats(&self) -> (usize, usize, usize);

    /// Whether f depends on t explicitly from now on (a method that needs ∂f/∂t skips it
    /// when it does not); default: it does.
    fn set_time_dependent(&mut self, _yes: bool) {}
}

/// Integration failure.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum OdeError {
    /// The controller asked for a step below 1e-14 * max(1, |t|).
    #[error("ODE step size underflow at t = {t} (h = {h:e})")]
    StepSizeUnderflow {
        /// Where the integrator stood.
        t: f64,
        /// The step asked for, signed by the direction of integration.
        h: f64,
    },
    /// The right-hand side returned NaN or infinity.
    #[error("ODE right-hand side is not finite at t = {t}")]
    NonFinite {
        /// Where it did: the current point or a trial stage.
        t: f64,
    },
}

/// Stage derivatives and results of one trial step.
struct Trial {
    y1: V3,
    /// The argument of stage 6, for the stiffness estimate.
    y6: V3,
    k3: V3,
    k4: V3,
    k5: V3,
    k6: V3,
    k7: V3,
    err: V3,
}

/// Adaptive DOPRI5 integrator for 3-dimensional states.
#[derive(Debug, Clone)]
pub struct Dopri5 {
    t: f64,
    y: V3,
    /// Step-size magnitude for the next step; 0 means "choose with hinit".
    h: f64,
    /// f(t, y), reused by the next step (FSAL).
    k1: Option<V3>,
    tol: Tolerances,
    h_max: f64,
    facold: f64,
    /// h·|λ| of the last accepted step (see [`Dopri5::stiffness`]).
    h_lambda: f64,
    n_accept: usize,
    n_reject: usize,
    n_eval: usize,
}

impl Dopri5 {
    /// New integrator at (t0, y0); the first step size is chosen by Hairer's `hinit`.
    pub fn new(t0: f64, y0: Vector3<f64>, tol: Tolerances) -> Self {
        Self {
            t: t0,
            y: y0,
            h: 0.0,
            k1: None,
            tol,
            h_max: f64::INFINITY,
            facold: 1e-4,
            h_lambda: 0.0,
            n_accept: 0,
            n_reject: 0,
            n_eval: 0,
        }
    }

    fn eval<F: FnMut(f64, &V3) -> V3>(&mut self, f: &mut F, t: f64, y: &V3) -> V3 {
        self.n_eval += 1;
        f(t, y)
    }

    /// Stages 2..7 of a step of signed length `hs`; Err(time) of the first non-finite value.
    fn trial<F: FnMut(f64, &V3) -> V3>(
        &mut self,
        f: &mut F,
        t: f64,
        y: &V3,
        k1: &V3,
        hs: f64,
        t1: f64,
    ) -> Result<Trial, f64> {
        let mut stage = |s: &mut Self, ts: f64, ys: V3| -> Result<V3, f64> {
            let k = s.eval(f, ts, &ys);
            if is_finite(&k) && is_finite(&ys) {
                Ok(k)
            } else {
                Err(ts)
            }
        };
        let k2 = stage(self, t + C2 * hs, y + k1 * (A21 * hs))?;
        let k3 = stage(self, t + C3 * hs, y + (k1 * A31 + k2 * A32) * hs)?;
        let k4 = stage(self, t + C4 * hs, y + (k1 * A41 + k2 * A42 + k3 * A43) * hs)?;
        let k5 = stage(
            self,
            t + C5 * hs,
            y + (k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54) * hs,
        )?;
        let y6 = y + (k1 * A61 + k2 * A62 + k3 * A63 + k4 * A64 + k5 * A65) * hs;
        let k6 = stage(self, t1, y6)?;
        let y1 = y + (k1 * B1 + k3 * B3 + k4 * B4 + k5 * B5 + k6 * B6) * hs;
        let k7 = stage(self, t1, y1)?;
        let err = (k1 * E1 + k3 * E3 + k4 * E4 + k5 * E5 + k6 * E6 + k7 * E7) * hs;
        Ok(Trial {
            y1,
            y6,
            k3,
            k4,
            k5,
            k6,
            k7,
            err,
        })
    }
}

impl Dopri5 {
    /// h·|λ| of the last accepted step, λ the dominant eigenvalue of ∂f/∂y as the last two
    /// stages see it (Hairer's stiffness test): above 3.25 the step is at the edge of the
    /// method's stability region, which is where a stiff method takes over.
    pub fn stiffness(&self) -> f64 {
        self.h_lambda
    }

    /// The next step-size magnitude to try.
    pub(crate) fn set_step_size(&mut self, h: f64) {
        self.h = h;
    }

    /// The next step-size magnitude to try (0 before the first step).
    pub(crate) fn step_size(&self) -> f64 {
        self.h
    }
}

impl Integrator for Dopri5 {
    /// Limit the step-size magnitude (non-positive or NaN means unlimited).
    fn set_max_step(&mut self, h_max: f64) {
        self.h_max = if h_max > 0.0 { h_max } else { f64::INFINITY };
    }

    /// Current time.
    fn t(&self) -> f64 {
        self.t
    }

    /// Current state.
    fn y(&self) -> Vector3<f64> {
        self.y
    }

    /// Longer than most functions here, on purpose: the trial-step loop is the method itself
    /// (seven stages of the Dormand–Prince tableau, the error norm, the step-size controller),
    /// and split up it would no longer read against Hairer's `dopri5.f`.
    fn step<F: FnMut(f64, &Vector3<f64>) -> Vector3<f64>>(
        &mut self,
        f: &mut F,
        t_stop: f64,
    ) -> Result<AcceptedStep, OdeError> {
        assert!(!t_stop.is_nan(), "Dopri5::step: t_stop is NaN");
        let t = self.t;
        let y = self.y;
        if t_stop == t {
            return Ok(AcceptedStep::constant(t, y));
        }
        let dir = if t_stop > t { 1.0 } else { -1.0 };
        let k1 = match self.k1 {
            Some(k) => k,
            None => {
                let k = self.eval(f, t, &y);
                if !is_finite(&k) {
                    return Err(OdeError::NonFinite { t });
                }
                self.k1 = Some(k);
                k
            }
        };
        if self.h.is_nan() || self.h <= 0.0 {
            let (tol, span) = (self.tol, (t_stop - t).abs().min(self.h_max));
            self.h = hinit(
                |tt, yy| self.eval(f, tt, yy),
                &tol,
                t,
                &y,
                &k1,
                dir,
                span,
                5,
            );
        }
        let hmin = 1e-14 * t.abs().max(1.0);
        let mut h = self.h.min(self.h_max);
        let mut rejected = false;
        let mut nonfinite_at: Option<f64> = None;
        loop {
            if h.is_nan() || h < hmin {
                self.h = h;
                return Err(match nonfinite_at {
                    Some(tn) => OdeError::NonFinite { t: tn },
                    None => OdeError::StepSizeUnderflow { t, h: dir * h },
                });
            }
            let last = dir * (t + dir * 1.01 * h - t_stop) >= 0.0;
            let t1 = if last { t_stop } else { t + dir * h };
            let hs = t1 - t;
            let trial = match self.trial(f, t, &y, &k1, hs, t1) {
                Ok(tr) => tr,
                Err(tn) => {
                    nonfinite_at = Some(tn);
                    self.n_reject += 1;
                    rejected = true;
                    h = hs.abs() / FACC1;
                    continue;
                }
            };
            let err = error_norm(&self.tol, &y, &trial.y1, &trial.err);
            if !err.is_finite() {
                self.n_reject += 1;
                rejected = true;
                h = hs.abs() / FACC1;
                continue;
            }
            let fac11 = err.powf(EXPO1);
            if err <= 1.0 {
                let fac = (fac11 / self.facold.powf(BETA) / SAFE).clamp(FACC2, FACC1);
                let mut hnew = hs.abs() / fac;
                self.facold = err.max(1e-4);
                if last {
                    hnew = hnew.max(h);
                }
                if rejected {
                    hnew = hnew.min(h);
                }
                self.h = hnew.min(self.h_max);
                self.t = t1;
                self.y = trial.y1;
                self.k1 = Some(trial.k7);
                self.n_accept += 1;
                // h·|λ| estimated from the last two stages (both at t1), `dopri5.f`'s HLAMB.
                let den = (trial.y1 - trial.y6).norm();
                self.h_lambda = if den > 0.0 {
                    hs.abs() * (trial.k7 - trial.k6).norm() / den
                } else {
                    0.0
                };
                let r2 = trial.y1 - y;
                let r3 = k1 * hs - r2;
                let r4 = r2 - trial.k7 * hs - r3;
                let r5 = (k1 * D1
                    + trial.k3 * D3
                    + trial.k4 * D4
                    + trial.k5 * D5
                    + trial.k6 * D6
                    + trial.k7 * D7)
                    * hs;
                return Ok(AcceptedStep {
                    t0: t,
                    t1,
                    y0: y,
                    y1: trial.y1,
                    rcont: [r2, r3, r4, r5],
                });
            }
            self.n_reject += 1;
            rejected = true;
            h = hs.abs() / (fac11 / SAFE).min(FACC1);
        }
    }

    /// Restart at (t, y) after a discontinuity: keeps tolerances and step size, drops FSAL.
    fn restart(&mut self, t: f64, y: Vector3<f64>) {
        self.t = t;
        self.y = y;
        self.k1 = None;
        self.facold = 1e-4;
    }

    /// (accepted steps, rejected steps, right-hand-side evaluations).
    fn stats(&self) -> (usize, usize, usize) {
        (self.n_accept, self.n_reject, self.n_eval)
    }
}

/// Hairer's RMS error norm with sk = atol + rtol * max(|y0|, |y1|).
pub(crate) fn error_norm(tol: &Tolerances, y0: &V3, y1: &V3, err: &V3) -> f64 {
    let mut sum = 0.0;
    for i in 0..3 {
        let sk = tol.atol + tol.rtol * y0[i].abs().max(y1[i].abs());
        let e = err[i] / sk;
        sum += e * e;
    }
    (sum / 3.0).sqrt()
}

/// Hairer's `hinit` initial step-size magnitude for a method of order `order` (one
/// evaluation of f through `eval`), at most `hmax`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn hinit<E: FnMut(f64, &V3) -> V3>(
    mut eval: E,
    tol: &Tolerances,
    t: f64,
    y: &V3,
    f0: &V3,
    dir: f64,
    hmax: f64,
    order: i32,
) -> f64 {
    let sk = y.map(|yi| tol.atol + tol.rtol * yi.abs());
    let dnf = f0.component_div(&sk).norm_squared();
    let dny = y.component_div(&sk).norm_squared();
    let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
        1e-6
    } else {
        (dny / dnf).sqrt() * 0.01
    };
    h = h.min(hmax);
    let y1 = y + f0 * (dir * h);
    let f1 = eval(t + dir * h, &y1);
    let der2 = (f1 - f0).component_div(&sk).norm() / h;
    let der12 = der2.abs().max(dnf.sqrt());
    let h1 = if der12 <= 1e-15 {
        (h * 1e-3).max(1e-6)
    } else {
        (0.01 / der12).powf(1.0 / order as f64)
    };
    let hn = (100.0 * h).min(h1).min(hmax);
    if hn.is_finite() && hn > 0.0 {
        hn
    } else if h.is_finite() && h > 0.0 {
        h
    } else {
        1e-6 * t.abs().max(1.0)
    }
}

fn is_finite(v: &V3) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Locate the first root of g(t, y(t)) in (t0, t1] on `step.dense`, given g0 > 0 >= g1, to |dt| <= t_tol.
///
/// A coarse 8-interval scan picks the earliest sign change, then the Illinois (modified
/// regula falsi) method refines it. The returned time is on the side where g <= 0.
pub fn locate_crossing<G: FnMut(f64, &Vector3<f64>) -> f64>(
    step: &AcceptedStep,
    g: &mut G,
    g0: f64,
    g1: f64,
    t_tol: f64,
) -> f64 {
    const SCAN: usize = 8;
    let (mut a, mut fa) = (step.t0, g0);
    let (mut b, mut fb) = (step.t1, g1);
    if step.h() == 0.0 {
        return b;
    }
    for k in 1..SCAN {
        let tk = step.t0 + step.h() * (k as f64 / SCAN as f64);
        let gk = g(tk, &step.dense(tk));
        if gk <= 0.0 {
            (b, fb) = (tk, gk);
            break;
        }
        if gk.is_finite() {
            (a, fa) = (tk, gk);
        }
    }
    let tol = t_tol.max(4.0 * f64::EPSILON * a.abs().max(b.abs()));
    // side: +1 if the last update moved `a`, -1 if it moved `b`.
    let mut side = 0i8;
    for _ in 0..200 {
        let d = b - a;
        if d.abs() <= tol {
            break;
        }
        let margin = 0.5 * tol / d.abs();
        let r = if fa.is_finite() && fb.is_finite() && fa > fb {
            fa / (fa - fb)
        } else {
            0.5
        };
        let r = r.clamp(margin, 1.0 - margin);
        let c = a + d * r;
        let fc = g(c, &step.dense(c));
        if fc <= 0.0 {
            (b, fb) = (c, fc);
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            (a, fa) = (c, fc);
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    fn harmonic(_t: f64, y: &V3) -> V3 {
        V3::new(y[1], -y[0], 1.0)
    }

    fn harmonic_exact(t: f64) -> V3 {
        V3::new(t.sin(), t.cos(), t)
    }

    fn rigid(_t: f64, y: &V3) -> V3 {
        V3::new(-y[1] * y[2], y[0] * y[2], -0.51 * y[0] * y[1])
    }

    /// Integrate with a fixed step `h` (huge rtol so every step is accepted at h).
    fn fixed_step<F: FnMut(f64, &V3) -> V3>(mut f: F, y0: V3, t_end: f64, h: f64) -> V3 {
        let mut ode = Dopri5::new(
            0.0,
            y0,
            Tolerances {
                rtol: 1e10,
                atol: 1e10,
            },
        );
        ode.set_max_step(h);
        ode.h = h;
        while ode.t() < t_end {
            let s = ode.step(&mut f, t_end).unwrap();
            let n = (s.h() / h - 1.0).abs();
            assert!(n < 0.02, "step {} differs from fixed h {h}", s.h());
        }
        assert_eq!(ode.stats().1, 0);
        ode.y()
    }

    #[test]
    fn tableau_order_conditions() {
        let c = [0.0, C2, C3, C4, C5, 1.0, 1.0];
        let a: [[f64; 6]; 7] = [
            [0.0; 6],
            [A21, 0.0, 0.0, 0.0, 0.0, 0.0],
            [A31, A32, 0.0, 0.0, 0.0, 0.0],
            [A41, A42, A43, 0.0, 0.0, 0.0],
            [A51, A52, A53, A54, 0.0, 0.0],
            [A61, A62, A63, A64, A65, 0.0],
            [B1, 0.0, B3, B4, B5, B6],
        ];
        for i in 0..7 {
            let s: f64 = a[i].iter().sum();
            assert!((s - c[i]).abs() < 1e-14, "row {i}");
        }
        let b = [B1, 0.0, B3, B4, B5, B6, 0.0];
        let e = [E1, 0.0, E3, E4, E5, E6, E7];
        let bhat: Vec<f64> = (0..7).map(|i| b[i] - e[i]).collect();
        let bhat_ref = [
            5179.0 / 57600.0,
            0.0,
            7571.0 / 16695.0,
            393.0 / 640.0,
            -92097.0 / 339200.0,
            187.0 / 2100.0,
            1.0 / 40.0,
        ];
        for i in 0..7 {
            assert!((bhat[i] - bhat_ref[i]).abs() < 1e-15);
        }
        // Bushy-tree conditions sum b c^(k-1) = 1/k: order 5 for b, 4 for bhat.
        for k in 1..=5 {
            let sb: f64 = (0..7).map(|i| b[i] * c[i].powi(k - 1)).sum();
            assert!((sb - 1.0 / k as f64).abs() < 1e-14, "b, k={k}");
            if k <= 4 {
                let sh: f64 = (0..7).map(|i| bhat[i] * c[i].powi(k - 1)).sum();
                assert!((sh - 1.0 / k as f64).abs() < 1e-14, "bhat, k={k}");
            }
        }
        let sh5: f64 = (0..7).map(|i| bhat[i] * c[i].powi(4)).sum();
        assert!((sh5 - 0.2).abs() > 1e-6, "bhat should not be 5th order");
        // sum b_i a_ij c_j = 1/6 and sum b_i c_i a_ij c_j = 1/8.
        let ac: Vec<f64> = (0..7)
            .map(|i| (0..6).map(|j| a[i][j] * c[j]).sum())
            .collect();
        let s6: f64 = (0..7).map(|i| b[i] * ac[i]).sum();
        let s8: f64 = (0..7).map(|i| b[i] * c[i] * ac[i]).sum();
        assert!((s6 - 1.0 / 6.0).abs() < 1e-14);
        assert!((s8 - 1.0 / 8.0).abs() < 1e-14);
    }

    #[test]
    fn harmonic_oscillator_global_and_dense() {
        let tol = Tolerances {
            rtol: 1e-10,
            atol: 1e-12,
        };
        let mut ode = Dopri5::new(0.0, harmonic_exact(0.0), tol);
        let mut f = harmonic;
        let mut steps = Vec::new();
        while ode.t() < 20.0 {
            steps.push(ode.step(&mut f, 20.0).unwrap());
        }
        assert_eq!(ode.t(), 20.0);
        let gerr = (ode.y() - harmonic_exact(20.0)).norm();
        assert!(gerr < 1e-8, "global error {gerr:e}");
        assert!(steps.len() > 10);
        let mut max_dense: f64 = 0.0;
        let picks = [1, steps.len() / 3, steps.len() / 2, steps.len() - 2];
        for &i in &picks {
            let s = &steps[i];
            for j in 1..=50 {
                let t = s.t0 + s.h() * (j as f64 / 51.0);
                max_dense = max_dense.max((s.dense(t) - harmonic_exact(t)).norm());
            }
        }
        assert!(max_dense < 1e-7, "dense error {max_dense:e}");
        let (acc, _rej, nfe) = ode.stats();
        assert_eq!(acc, steps.len());
        assert!(nfe >= 6 * acc + 2);
    }

    #[test]
    fn convergence_order_fixed_step() {
        let y0 = V3::new(0.0, 1.0, 1.0);
        let t_end = 4.0;
        let reference = fixed_step(rigid, y0, t_end, 1.0 / 1024.0);
        let errs: Vec<f64> = [0.2, 0.1, 0.05]
            .iter()
            .map(|&h| (fixed_step(rigid, y0, t_end, h) - reference).norm())
            .collect();
        for w in errs.windows(2) {
            let ratio = w[0] / w[1];
            assert!(
                (25.0..40.0).contains(&ratio),
                "ratio {ratio}, errs {errs:?}"
            );
        }
    }

    /// Max dense-output error over one step of length h from the exact state.
    fn dense_error(h: f64) -> f64 {
        let mut ode = Dopri5::new(
            0.3,
            harmonic_exact(0.3),
            Tolerances {
                rtol: 1e10,
                atol: 1e10,
            },
        );
        ode.h = h;
        let s = ode.step(&mut harmonic, 10.0).unwrap();
        assert!((s.h() - h).abs() < 1e-15);
        (1..20)
            .map(|j| {
                let t = s.t0 + h * (j as f64 / 20.0);
                (s.dense(t) - harmonic_exact(t)).norm()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn dense_output_order() {
        let e: Vec<f64> = [0.4, 0.2, 0.1].iter().map(|&h| dense_error(h)).collect();
        for w in e.windows(2) {
            let ratio = w[0] / w[1];
            assert!(ratio >= 12.0, "ratio {ratio}, errs {e:?}");
        }
    }

    #[test]
    fn dense_output_hermite_ends() {
        let mut ode = Dopri5::new(0.0, V3::new(0.1, 1.0, 0.5), Tolerances::default());
        let s = ode.step(&mut rigid, 1.0).unwrap();
        let h = s.h();
        assert_eq!(s.dense(s.t0), s.y0);
        assert_eq!(s.dense(s.t1), s.y1);
        let d = 1e-6 * h;
        let der0 = (s.dense(s.t0 + d) - s.dense(s.t0)) / d;
        let der1 = (s.dense(s.t1) - s.dense(s.t1 - d)) / d;
        assert!((der0 - rigid(s.t0, &s.y0)).norm() < 1e-5);
        assert!((der1 - rigid(s.t1, &s.y1)).norm() < 1e-5);
        let mid = s.dense(s.t0 + 0.5 * h);
        assert!((mid - s.y0).norm() > 0.0 && (mid - s.y1).norm() > 0.0);
    }

    #[test]
    fn event_location_and_exact_stop() {
        let tol = Tolerances {
            rtol: 1e-12,
            atol: 1e-14,
        };
        let mut ode = Dopri5::new(0.0, V3::new(1.0, 0.0, 0.0), tol);
        let mut f = |_t: f64, y: &V3| V3::new(-y[1], y[0], 1.0);
        let mut g = |_t: f64, y: &V3| y[0];
        let mut found = None;
        while ode.t() < 3.0 {
            let s = ode.step(&mut f, 3.0).unwrap();
            let (g0, g1) = (s.y0[0], s.y1[0]);
            if g0 > 0.0 && g1 <= 0.0 {
                found = Some(locate_crossing(&s, &mut g, g0, g1, 1e-13));
                break;
            }
        }
        let tc = found.expect("no crossing");
        assert!(
            (tc - std::f64::consts::FRAC_PI_2).abs() < 1e-10,
            "tc - pi/2 = {:e}",
            tc - std::f64::consts::FRAC_PI_2
        );

        let t_stop = 0.1 + 0.2;
        let mut ode = Dopri5::new(0.0, V3::new(1.0, 0.0, 0.0), Tolerances::default());
        loop {
            let s = ode.step(&mut f, t_stop).unwrap();
            assert!(s.t1 <= t_stop);
            if s.t1 == t_stop {
                break;
            }
        }
        assert_eq!(ode.t().to_bits(), t_stop.to_bits());
        let s = ode.step(&mut f, t_stop).unwrap();
        assert_eq!((s.t0, s.t1), (t_stop, t_stop));
        // A stop very close ahead is hit exactly without an underflow error.
        let near = t_stop + 1e-15;
        let s = ode.step(&mut f, near).unwrap();
        assert_eq!(s.t1.to_bits(), near.to_bits());
    }

    #[test]
    fn illinois_many_crossings_finds_first() {
        let mut ode = Dopri5::new(0.0, V3::new(0.0, 0.0, 0.0), Tolerances::default());
        ode.h = 1.0;
        let mut f = |_t: f64, _y: &V3| V3::new(1.0, 0.0, 0.0);
        let s = ode.step(&mut f, 1.0).unwrap();
        assert_eq!(s.t1, 1.0);
        // y1 = t; g = 0.45 - t changes sign at 0.45 (and stays negative).
        let mut g = |_t: f64, y: &V3| (0.45 - y[0]).powi(3);
        let tc = locate_crossing(&s, &mut g, 0.45f64.powi(3), (-0.55f64).powi(3), 1e-12);
        assert!((tc - 0.45).abs() <= 1e-12, "tc = {tc}");
        assert!(g(tc, &s.dense(tc)) <= 0.0);
        // Sign changes at 0.2, 0.5 and 0.8 inside one step: the first one is returned.
        let mut g3 = |_t: f64, y: &V3| -(y[0] - 0.2) * (y[0] - 0.5) * (y[0] - 0.8);
        let (a, b) = (g3(0.0, &s.y0), g3(1.0, &s.y1));
        assert!(a > 0.0 && b <= 0.0);
        let tc = locate_crossing(&s, &mut g3, a, b, 1e-12);
        assert!((tc - 0.2).abs() <= 1e-12, "tc = {tc}");
    }

    #[test]
    fn backward_integration() {
        let mut ode = Dopri5::new(0.0, harmonic_exact(0.0), Tolerances::default());
        while ode.t() > -5.0 {
            let s = ode.step(&mut harmonic, -5.0).unwrap();
            assert!(s.h() < 0.0 && s.t1 >= -5.0);
            let tm = s.t0 + 0.5 * s.h();
            assert!((s.dense(tm) - harmonic_exact(tm)).norm() < 1e-6);
        }
        assert_eq!(ode.t(), -5.0);
        assert!((ode.y() - harmonic_exact(-5.0)).norm() < 1e-6);
    }

    #[test]
    fn stiff_decay_counts_rejections() {
        let y0 = V3::new(1.0, -2.0, 0.5);
        let mut f = |_t: f64, y: &V3| -50.0 * y;
        let mut ode = Dopri5::new(0.0, y0, Tolerances::default());
        while ode.t() < 10.0 {
            ode.step(&mut f, 10.0).unwrap();
        }
        let (acc, rej, nfe) = ode.stats();
        assert!(rej > 0, "no rejected steps ({acc} accepted)");
        assert_eq!(nfe, 6 * (acc + rej) + 2);
        assert!(ode.y().norm() < 1e-9);
        // Step size settles at the explicit stability limit |h lambda| ~ 3.3.
        assert!(ode.h * 50.0 > 2.5 && ode.h * 50.0 < 3.4, "h = {}", ode.h);
        // A far too large initial step is rejected repeatedly, then accepted.
        let mut ode = Dopri5::new(0.0, y0, Tolerances::default());
        ode.h = 1.0;
        let s = ode.step(&mut f, 0.2).unwrap();
        let (acc, rej, nfe) = ode.stats();
        assert_eq!(acc, 1);
        assert!(rej >= 3, "rejected {rej}");
        assert_eq!(nfe, 1 + 6 * (acc + rej));
        assert!(s.h() < 0.01);
        while ode.t() < 0.2 {
            ode.step(&mut f, 0.2).unwrap();
        }
        let exact = y0 * (-10.0f64).exp();
        assert!((ode.y() - exact).norm() < 1e-8);
    }

    #[test]
    fn nan_rhs_is_an_error() {
        let mut ode = Dopri5::new(0.0, V3::new(1.0, 0.0, 0.0), Tolerances::default());
        let mut f = |_t: f64, _y: &V3| V3::new(f64::NAN, 0.0, 0.0);
        assert_eq!(ode.step(&mut f, 1.0), Err(OdeError::NonFinite { t: 0.0 }));
        assert_eq!(ode.t(), 0.0);
        // NaN appearing later in trial stages is reported too.
        let mut ode = Dopri5::new(0.0, V3::new(1.0, 0.0, 0.0), Tolerances::default());
        let mut g = |t: f64, _y: &V3| {
            if t > 0.5 {
                V3::new(f64::NAN, 0.0, 0.0)
            } else {
                V3::new(1.0, 0.0, 0.0)
            }
        };
        let r = loop {
            match ode.step(&mut g, 1.0) {
                Ok(_) => continue,
                Err(e) => break e,
            }
        };
        match r {
            OdeError::NonFinite { t } => assert!(t > 0.5 && t < 0.5 + 1e-9, "t = {t}"),
            e => panic!("unexpected {e}"),
        }
        assert!(ode.t() <= 0.5);
        assert!(!format!("{r}").is_empty());
    }

    #[test]
    fn blow_up_underflows() {
        let mut ode = Dopri5::new(0.0, V3::new(1.0, 0.0, 0.0), Tolerances::default());
        let mut f = |_t: f64, y: &V3| V3::new(y[0] * y[0], 0.0, 0.0);
        let r = loop {
            match ode.step(&mut f, 2.0) {
                Ok(_) => continue,
                Err(e) => break e,
            }
        };
        match r {
            OdeError::StepSizeUnderflow { t, h } => {
                assert!(
                    (t - 1.0).abs() < 1e-3 && h.abs() < 1e-13,
                    "t = {t}, h = {h}"
                )
            }
            OdeError::NonFinite { t } => assert!((t - 1.0).abs() < 1e-3, "t = {t}"),
        }
    }

    #[test]
    fn restart_drops_fsal() {
        let mut ode = Dopri5::new(0.0, harmonic_exact(0.0), Tolerances::default());
        ode.step(&mut harmonic, 10.0).unwrap();
        let (_, _, n1) = ode.stats();
        ode.step(&mut harmonic, 10.0).unwrap();
        let (a2, r2, n2) = ode.stats();
        assert_eq!(r2, 0);
        assert_eq!(n2 - n1, 6);
        let h_before = ode.h;
        let t = ode.t();
        ode.restart(t, harmonic_exact(t) * 2.0);
        assert_eq!(ode.h, h_before);
        let s = ode.step(&mut harmonic, 10.0).unwrap();
        let (a3, r3, n3) = ode.stats();
        assert_eq!(s.y0, harmonic_exact(t) * 2.0);
        assert_eq!(n3 - n2, 7 + 6 * (r3 - r2));
        assert_eq!(a3, a2 + 1);
    }
}
