//! Adaptive Rosenbrock method RODAS4 (order 4(3), six stages, L-stable and stiffly accurate)
//! for the stiff phases of the closed loop, with the Jacobian by finite differences.
//!
//! Coefficients of Hairer & Wanner, Solving ODEs II (1996), Sect. IV.7 (`rodas.f`, the set
//! `METH = 1`), in the transformed form
//! W·K_i = f(t + α_i h, y + Σ a_ij K_j) + Σ (c_ij/h) K_j + h γ_i ∂f/∂t
//! with W = I/(h γ) − ∂f/∂y, y_new = y + Σ m_j K_j and the error estimate K_6.
//! The dense output is the cubic Hermite interpolant of the step's ends (f at the new point is
//! the next step's first stage, so it costs nothing).

use crate::sim::ode::{error_norm, hinit, AcceptedStep, Integrator, OdeError, Tolerances};
use nalgebra::{Matrix3, Vector3};

type V3 = Vector3<f64>;

/// γ, the diagonal of the method.
const GAMMA: f64 = 0.25;
/// Stage times α_i (stage 1 at 0).
const ALPHA: [f64; 6] = [0.0, 0.386, 0.21, 0.63, 1.0, 1.0];
/// Σ_j γ_ij per stage: the weight of ∂f/∂t.
const GAMMA_SUM: [f64; 6] = [0.25, -0.1043, 0.1035, -0.0362, 0.0, 0.0];
/// a_ij (row i = stage i + 1, strictly lower triangular).
const A: [[f64; 5]; 6] = [
    [0.0; 5],
    [1.544, 0.0, 0.0, 0.0, 0.0],
    [0.9466785280815826, 0.2557011698983284, 0.0, 0.0, 0.0],
    [
        3.314825187068521,
        2.896124015972201,
        0.9986419139977817,
        0.0,
        0.0,
    ],
    [
        1.221224509226641,
        6.019134481288629,
        12.53708332932087,
        -0.687886036105895,
        0.0,
    ],
    [
        1.221224509226641,
        6.019134481288629,
        12.53708332932087,
        -0.687886036105895,
        1.0,
    ],
];
/// c_ij (same layout).
const C: [[f64; 5]; 6] = [
    [0.0; 5],
    [-5.6688, 0.0, 0.0, 0.0, 0.0],
    [-2.430093356833875, -0.2063599157091915, 0.0, 0.0, 0.0],
    [
        -0.1073529058151375,
        -9.594562251023355,
        -20.47028614809616,
        0.0,
        0.0,
    ],
    [
        7.496443313967647,
        -10.24680431464352,
        -33.99990352819905,
        11.7089089320616,
        0.0,
    ],
    [
        8.083246795921522,
        -7.981132988064893,
        -31.52159432874371,
        16.31930543123136,
        -6.058818238834054,
    ],
];

const SAFE: f64 = 0.9;
/// Largest step reduction (h_new >= h/5) and increase (h_new <= 6 h), as `rodas.f`.
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 6.0;

/// Adaptive RODAS4 integrator for 3-dimensional states (see the module doc).
#[derive(Debug, Clone)]
pub struct Rodas4 {
    t: f64,
    y: V3,
    /// Step-size magnitude for the next step; 0 means "choose with hinit".
    h: f64,
    /// f(t, y), the next step's first stage.
    f0: Option<V3>,
    tol: Tolerances,
    h_max: f64,
    /// Whether f depends on t (∂f/∂t is then taken by a difference).
    time_dependent: bool,
    /// ∂f/∂y at the start of the last accepted step.
    jac: Matrix3<f64>,
    /// |h| of the last accepted step.
    h_last: f64,
    n_accept: usize,
    n_reject: usize,
    n_eval: usize,
}

impl Rodas4 {
    /// New integrator at (t0, y0); the first step size is chosen by Hairer's `hinit`.
    pub fn new(t0: f64, y0: Vector3<f64>, tol: Tolerances) -> Self {
        Self {
            t: t0,
            y: y0,
            h: 0.0,
            f0: None,
            tol,
            h_max: f64::INFINITY,
            time_dependent: true,
            jac: Matrix3::zeros(),
            h_last: 0.0,
            n_accept: 0,
            n_reject: 0,
            n_eval: 0,
        }
    }

    /// h·ρ(∂f/∂y) of the last accepted step (ρ the spectral radius): where it is small, an
    /// explicit method could take the same step.
    pub fn stiffness(&self) -> f64 {
        let rho = self
            .jac
            .complex_eigenvalues()
            .iter()
            .fold(0.0f64, |m, l| m.max(l.norm()));
        self.h_last * rho
    }

    /// The next step-size magnitude to try.
    pub(crate) fn set_step_size(&mut self, h: f64) {
        self.h = h;
    }

    /// The next step-size magnitude to try (0 before the first step).
    pub(crate) fn step_size(&self) -> f64 {
        self.h
    }

    fn eval<F: FnMut(f64, &V3) -> V3>(&mut self, f: &mut F, t: f64, y: &V3) -> V3 {
        self.n_eval += 1;
        f(t, y)
    }

    /// ∂f/∂y by forward differences (Hairer's increment √(u·max(1e-5, |y_j|))), and ∂f/∂t
    /// likewise where f depends on t.
    fn jacobian<F: FnMut(f64, &V3) -> V3>(
        &mut self,
        f: &mut F,
        t: f64,
        y: &V3,
        f0: &V3,
    ) -> (Matrix3<f64>, V3) {
        let u = f64::EPSILON;
        let mut j = Matrix3::zeros();
        for c in 0..3 {
            let d = (u * y[c].abs().max(1e-5)).sqrt();
            let mut yd = *y;
            yd[c] += d;
            let fd = self.eval(f, t, &yd);
            j.set_column(c, &((fd - f0) / d));
        }
        let ft = if self.time_dependent {
            let d = (u * t.abs().max(1e-5)).sqrt();
            (self.eval(f, t + d, y) - f0) / d
        } else {
            V3::zeros()
        };
        (j, ft)
    }

    /// The six stages of a step of signed length `hs`: (y_new, error estimate), or None where
    /// W is singular or a stage is not finite.
    #[allow(clippy::too_many_arguments)]
    fn trial<F: FnMut(f64, &V3) -> V3>(
        &mut self,
        f: &mut F,
        t: f64,
        y: &V3,
        f0: &V3,
        jac: &Matrix3<f64>,
        ft: &V3,
        hs: f64,
    ) -> Option<(V3, V3)> {
        let w = (Matrix3::identity() / (hs * GAMMA) - jac).lu();
        let mut k = [V3::zeros(); 6];
        for i in 0..6 {
            let fi = if i == 0 {
                *f0
            } else {
                let yi = y + (0..i).fold(V3::zeros(), |s, j| s + k[j] * A[i][j]);
                self.eval(f, t + ALPHA[i] * hs, &yi)
            };
            let mut rhs = fi + ft * (hs * GAMMA_SUM[i]);
            for j in 0..i {
                rhs += k[j] * (C[i][j] / hs);
            }
            k[i] = w.solve(&rhs)?;
            if !k[i].iter().all(|x| x.is_finite()) {
                return None;
            }
        }
        // Stiffly accurate: y_new is the last stage's argument plus K_6, the error estimate.
        let y6 = y + (0..5).fold(V3::zeros(), |s, j| s + k[j] * A[5][j]);
        Some((y6 + k[5], k[5]))
    }
}

impl Integrator for Rodas4 {
    fn set_max_step(&mut self, h_max: f64) {
        self.h_max = if h_max > 0.0 { h_max } else { f64::INFINITY };
    }

    fn t(&self) -> f64 {
        self.t
    }

    fn y(&self) -> Vector3<f64> {
        self.y
    }

    fn step<F: FnMut(f64, &Vector3<f64>) -> Vector3<f64>>(
        &mut self,
        f: &mut F,
        t_stop: f64,
    ) -> Result<AcceptedStep, OdeError> {
        assert!(!t_stop.is_nan(), "Rodas4::step: t_stop is NaN");
        let (t, y) = (self.t, self.y);
        if t_stop == t {
            return Ok(AcceptedStep::constant(t, y));
        }
        let dir = if t_stop > t { 1.0 } else { -1.0 };
        let f0 = match self.f0 {
            Some(v) => v,
            None => {
                let v = self.eval(f, t, &y);
                if !v.iter().all(|x| x.is_finite()) {
                    return Err(OdeError::NonFinite { t });
                }
                self.f0 = Some(v);
                v
            }
        };
        if self.h.is_nan() || self.h <= 0.0 {
            let (tol, span) = (self.tol, (t_stop - t).abs().min(self.h_max));
            self.h = hinit(
                |tt, yy| self.eval(f, tt, yy),
                &tol,
                t,
                &y,
                &f0,
                dir,
                span,
                4,
            );
        }
        let (jac, ft) = self.jacobian(f, t, &y, &f0);
        let hmin = 1e-14 * t.abs().max(1.0);
        let mut h = self.h.min(self.h_max);
        let mut rejected = false;
        loop {
            if h.is_nan() || h < hmin {
                self.h = h;
                return Err(OdeError::StepSizeUnderflow { t, h: dir * h });
            }
            let last = dir * (t + dir * 1.01 * h - t_stop) >= 0.0;
            let t1 = if last { t_stop } else { t + dir * h };
            let hs = t1 - t;
            let err = self
                .trial(f, t, &y, &f0, &jac, &ft, hs)
                .map(|(y1, e)| (y1, error_norm(&self.tol, &y, &y1, &e)))
                .filter(|(_, e)| e.is_finite());
            let Some((y1, err)) = err else {
                self.n_reject += 1;
                rejected = true;
                h = hs.abs() * FAC_MIN;
                continue;
            };
            let fac = (err.powf(0.25) / SAFE).clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN);
            let mut hnew = hs.abs() / fac;
            if err <= 1.0 {
                let f1 = self.eval(f, t1, &y1);
                if !f1.iter().all(|x| x.is_finite()) {
                    self.n_reject += 1;
                    rejected = true;
                    h = hs.abs() * FAC_MIN;
                    continue;
                }
                if last {
                    hnew = hnew.max(h);
                }
                if rejected {
                    hnew = hnew.min(h);
                }
                self.h = hnew.min(self.h_max);
                self.t = t1;
                self.y = y1;
                self.f0 = Some(f1);
                self.jac = jac;
                self.h_last = hs.abs();
                self.n_accept += 1;
                return Ok(AcceptedStep::hermite(t, t1, y, y1, &f0, &f1));
            }
            self.n_reject += 1;
            rejected = true;
            h = hnew;
        }
    }

    fn restart(&mut self, t: f64, y: Vector3<f64>) {
        self.t = t;
        self.y = y;
        self.f0 = None;
    }

    fn stats(&self) -> (usize, usize, usize) {
        (self.n_accept, self.n_reject, self.n_eval)
    }

    /// Where f does not depend on t, the difference for ∂f/∂t is not taken.
    fn set_time_dependent(&mut self, yes: bool) {
        self.time_dependent = yes;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn harmonic(_t: f64, y: &V3) -> V3 {
        V3::new(y[1], -y[0], 1.0)
    }

    fn fixed_step<F: FnMut(f64, &V3) -> V3>(mut f: F, y0: V3, t_end: f64, h: f64) -> V3 {
        let loose = Tolerances {
            rtol: 1e10,
            atol: 1e10,
        };
        let mut ode = Rodas4::new(0.0, y0, loose);
        ode.set_max_step(h);
        ode.h = h;
        while ode.t() < t_end {
            ode.step(&mut f, t_end).unwrap();
        }
        assert_eq!(ode.stats().1, 0);
        ode.y()
    }

    /// Polynomials in t up to degree 3 are integrated exactly (to the rounding of the
    /// difference for ∂f/∂t): the weights, stage times α_i and γ_i fit together.
    #[test]
    fn polynomials_in_t_are_integrated_exactly() {
        for (f, exact, h) in [
            (
                Box::new(|_t: f64| 1.0) as Box<dyn Fn(f64) -> f64>,
                1.0,
                0.25,
            ),
            (Box::new(|t: f64| t), 0.5, 0.25),
            (Box::new(|t: f64| t * t * t), 0.25, 0.5),
        ] {
            let y = fixed_step(|t, _y| V3::new(f(t), 0.0, 0.0), V3::zeros(), 1.0, h);
            assert!((y[0] - exact).abs() < 1e-7, "{} against {exact}", y[0]);
        }
    }

    #[test]
    fn fourth_order_on_the_harmonic_oscillator() {
        let y0 = V3::new(0.0, 1.0, 0.0);
        let exact = V3::new(2.0f64.sin(), 2.0f64.cos(), 2.0);
        let e1 = (fixed_step(harmonic, y0, 2.0, 0.1) - exact).norm();
        let e2 = (fixed_step(harmonic, y0, 2.0, 0.05) - exact).norm();
        let order = (e1 / e2).log2();
        assert!(
            order > 3.7 && order < 4.6,
            "observed order {order} ({e1:e}, {e2:e})"
        );
    }

    #[test]
    fn stiff_decay_takes_large_steps() {
        // y' = -1e6 (y - cos t) - sin t: y = cos t after a layer of 1e-6 s. DOPRI5 would need
        // 3e5 steps per second (h·|λ| <= 3.3); this one's steps are set by the accuracy of
        // cos t at rtol 1e-8 (about 0.01 s for a 4th-order method).
        let mut f = |t: f64, y: &V3| V3::new(-1e6 * (y[0] - t.cos()) - t.sin(), -1e6 * y[1], 0.0);
        let mut ode = Rodas4::new(0.0, V3::new(2.0, 1.0, 0.0), Tolerances::default());
        while ode.t() < 2.0 {
            ode.step(&mut f, 2.0).unwrap();
        }
        let (acc, rej, _) = ode.stats();
        assert!(acc + rej < 400, "{acc} accepted, {rej} rejected");
        assert!(
            (ode.y()[0] - 2.0f64.cos()).abs() < 1e-7,
            "y = {}",
            ode.y()[0]
        );
        assert!(ode.y()[1].abs() < 1e-9);
    }

    #[test]
    fn tolerances_are_met_and_the_dense_output_interpolates() {
        let mut ode = Rodas4::new(0.0, V3::new(0.0, 1.0, 0.0), Tolerances::default());
        ode.set_time_dependent(false);
        let mut worst_dense: f64 = 0.0;
        while ode.t() < 10.0 {
            let s = ode.step(&mut harmonic, 10.0).unwrap();
            let tm = 0.5 * (s.t0 + s.t1);
            let d = s.dense(tm) - V3::new(tm.sin(), tm.cos(), tm);
            worst_dense = worst_dense.max(d.norm());
        }
        let e = (ode.y() - V3::new(10f64.sin(), 10f64.cos(), 10.0)).norm();
        assert!(e < 1e-6, "global error {e:e}");
        assert!(worst_dense < 1e-6, "dense error {worst_dense:e}");
    }

    #[test]
    fn nan_rhs_is_an_error() {
        let mut ode = Rodas4::new(0.0, V3::new(1.0, 0.0, 0.0), Tolerances::default());
        let mut f = |_t: f64, _y: &V3| V3::new(f64::NAN, 0.0, 0.0);
        assert_eq!(ode.step(&mut f, 1.0), Err(OdeError::NonFinite { t: 0.0 }));
    }
}
