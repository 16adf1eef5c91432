//! The closed loop's integrator: DOPRI5 where the loop is not stiff, RODAS4 where it is, with
//! a stiffness test on each side (the idea of LSODA's switch between a non-stiff and a stiff
//! method, here between two one-step methods that share [`AcceptedStep`]).
//!
//! The loop is stiff in step 3 of the saddle escape next to a saddle (Case 1: t in 6.8-83.7 s),
//! where β̂ of eq 10 is large: DOPRI5's steps are held at its stability limit there (81,150
//! steps for Case 1), while RODAS4 takes steps as long as the slow motion allows. Elsewhere
//! DOPRI5 is cheaper per step (6 evaluations of the law against about 10).

use crate::sim::ode::{AcceptedStep, Dopri5, Integrator, OdeError, Tolerances};
use crate::sim::rodas::Rodas4;
use nalgebra::Vector3;

/// DOPRI5 steps in a row at h·|λ| > [`STIFF_H_LAMBDA`] before RODAS4 takes over
/// (`dopri5.f`'s test counts 15).
const STIFF_STEPS: usize = 15;
/// DOPRI5's h·|λ| of a stiff step: its stability region reaches about 3.3 on the real axis.
const STIFF_H_LAMBDA: f64 = 3.25;
/// RODAS4 steps in a row with h·ρ(∂f/∂y) below [`NONSTIFF_H_RHO`] before DOPRI5 takes over
/// again.
const NONSTIFF_STEPS: usize = 10;
/// RODAS4's h·ρ under which DOPRI5 could have taken the same step.
const NONSTIFF_H_RHO: f64 = 2.0;

/// Which method takes the next step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// DOPRI5, explicit ([`Dopri5`]).
    Dopri5,
    /// RODAS4, linearly implicit ([`Rodas4`]).
    Rodas4,
}

/// DOPRI5 and RODAS4, switched by stiffness (see the module doc).
#[derive(Debug, Clone)]
pub struct Switching {
    dopri: Dopri5,
    rodas: Rodas4,
    method: Method,
    /// Steps in a row that speak for the other method.
    streak: usize,
    /// Switches so far.
    switches: usize,
}

impl Switching {
    /// New integrator at (t0, y0), starting with DOPRI5.
    pub fn new(t0: f64, y0: Vector3<f64>, tol: Tolerances) -> Self {
        Switching {
            dopri: Dopri5::new(t0, y0, tol),
            rodas: Rodas4::new(t0, y0, tol),
            method: Method::Dopri5,
            streak: 0,
            switches: 0,
        }
    }

    /// The method that takes the next step.
    pub fn method(&self) -> Method {
        self.method
    }

    /// Switches between the methods so far.
    pub fn switches(&self) -> usize {
        self.switches
    }

    /// After an accepted step: count the steps that speak for the other method and switch
    /// after enough in a row, at the step's end, with the step size carried over.
    fn test(&mut self, s: &AcceptedStep) {
        let other = match self.method {
            Method::Dopri5 => self.dopri.stiffness() > STIFF_H_LAMBDA,
            Method::Rodas4 => self.rodas.stiffness() < NONSTIFF_H_RHO,
        };
        self.streak = if other { self.streak + 1 } else { 0 };
        let due = match self.method {
            Method::Dopri5 => STIFF_STEPS,
            Method::Rodas4 => NONSTIFF_STEPS,
        };
        if self.streak < due {
            return;
        }
        self.streak = 0;
        self.switches += 1;
        match self.method {
            Method::Dopri5 => {
                self.rodas.restart(s.t1, s.y1);
                self.rodas.set_step_size(self.dopri.step_size());
                self.method = Method::Rodas4;
            }
            Method::Rodas4 => {
                self.dopri.restart(s.t1, s.y1);
                self.dopri.set_step_size(self.rodas.step_size());
                self.method = Method::Dopri5;
            }
        }
    }
}

impl Integrator for Switching {
    fn set_max_step(&mut self, h_max: f64) {
        self.dopri.set_max_step(h_max);
        self.rodas.set_max_step(h_max);
    }

    fn t(&self) -> f64 {
        match self.method {
            Method::Dopri5 => self.dopri.t(),
            Method::Rodas4 => self.rodas.t(),
        }
    }

    fn y(&self) -> Vector3<f64> {
        match self.method {
            Method::Dopri5 => self.dopri.y(),
            Method::Rodas4 => self.rodas.y(),
        }
    }

    fn step<F: FnMut(f64, &Vector3<f64>) -> Vector3<f64>>(
        &mut self,
        f: &mut F,
        t_stop: f64,
    ) -> Result<AcceptedStep, OdeError> {
        let s = match self.method {
            Method::Dopri5 => self.dopri.step(f, t_stop)?,
            Method::Rodas4 => self.rodas.step(f, t_stop)?,
        };
        if s.h() != 0.0 {
            self.test(&s);
        }
        Ok(s)
    }

    fn restart(&mut self, t: f64, y: Vector3<f64>) {
        match self.method {
            Method::Dopri5 => self.dopri.restart(t, y),
            Method::Rodas4 => self.rodas.restart(t, y),
        }
    }

    fn stats(&self) -> (usize, usize, usize) {
        let (a, b) = (self.dopri.stats(), self.rodas.stats());
        (a.0 + b.0, a.1 + b.1, a.2 + b.2)
    }

    fn set_time_dependent(&mut self, yes: bool) {
        self.rodas.set_time_dependent(yes);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y' = λ(t)(y − cos t) − sin t, y = cos t, stiff (λ = −1e5) for t in [1, 3] only: RODAS4
    /// takes over there and DOPRI5 after it, with fewer steps than DOPRI5 alone and the
    /// solution within the tolerances.
    #[test]
    fn rodas4_takes_the_stiff_stretch_and_dopri5_the_rest() {
        let lambda = |t: f64| if (1.0..3.0).contains(&t) { -1e5 } else { -1.0 };
        let mut f = |t: f64, y: &Vector3<f64>| {
            Vector3::new(lambda(t) * (y[0] - t.cos()) - t.sin(), 1.0, 0.0)
        };
        let y0 = Vector3::new(1.0, 0.0, 0.0);
        let mut sw = Switching::new(0.0, y0, Tolerances::default());
        let mut used = Vec::new();
        while sw.t() < 5.0 {
            let m = sw.method();
            let s = sw.step(&mut f, 5.0).unwrap();
            assert!(
                (s.y1[0] - s.t1.cos()).abs() < 1e-6,
                "at {}: {}",
                s.t1,
                s.y1[0]
            );
            if used.last() != Some(&(m, s.t0 >= 1.0 && s.t1 <= 3.0)) {
                used.push((m, s.t0 >= 1.0 && s.t1 <= 3.0));
            }
        }
        assert_eq!(sw.method(), Method::Dopri5, "{used:?}");
        assert!(used.contains(&(Method::Rodas4, true)), "{used:?}");
        assert!(sw.switches() >= 2, "{used:?}");
        let mut alone = Dopri5::new(0.0, y0, Tolerances::default());
        while alone.t() < 5.0 {
            alone.step(&mut f, 5.0).unwrap();
        }
        let (a, b) = (sw.stats().0, alone.stats().0);
        assert!(a * 20 < b, "{a} steps switching, {b} with DOPRI5 alone");
    }
}
