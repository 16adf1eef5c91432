//! Saddle escape by a time-varying desired heading (Sect. 3.3, eqs 52-57).

use crate::control::{feedback, wrap_angle, ControlParams, Feedback};
use crate::navigation::NavigationFunction;
use crate::State;
use nalgebra::{Point2, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Parameters of the supervisor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EscapeParams {
    pub enabled: bool,
    /// τ: radius of R_i (eq 52).
    pub tau: f64,
    /// T: duration of the turns of eqs 56-57.
    pub turn_time: f64,
    /// Extension for sampled loops: step 3 also waits until z is this far from S_i (0: the paper).
    pub exit_radius: f64,
}

impl Default for EscapeParams {
    /// The paper's τ = 0.01 and T = 3.
    fn default() -> Self {
        EscapeParams {
            enabled: true,
            tau: 0.01,
            turn_time: 3.0,
            exit_radius: 0.0,
        }
    }
}

/// A saddle S_i as the supervisor needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SaddleTarget {
    pub position: Point2<f64>,
    /// V(z_si) = V_n at the saddle.
    pub value: f64,
    /// θ_si - θ_goal wrapped into (-π/2, π/2]: the θ_d of step 3.
    pub theta_d: f64,
    /// Not a critical point: a stall of a sampled loop, escaped the same way (steps 2-4) once.
    pub stall: bool,
}

impl SaddleTarget {
    /// From the saddle's negative-curvature direction `theta_s` (either sign) and the goal heading.
    pub fn new(position: Point2<f64>, value: f64, theta_s: f64, goal_heading: f64) -> Self {
        let mut d = wrap_angle(2.0 * (theta_s - goal_heading)) / 2.0;
        if d <= -PI / 2.0 {
            d += PI;
        }
        SaddleTarget {
            position,
            value,
            theta_d: d,
            stall: false,
        }
    }
}

/// The step of the algorithm in Sect. 3.3; `i` indexes the saddle, `t0` is as in the paper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// Step 1: θ_d = 0.
    Descend,
    /// Step 2: θ_d rises to θ_si (eq 56).
    TurnIn { i: usize, t0: f64 },
    /// Step 3: θ_d = θ_si.
    Escape { i: usize, t0: f64 },
    /// Step 4: θ_d returns to 0 (eq 57).
    TurnOut { i: usize, t0: f64 },
}

/// A change of step, at time `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    pub t: f64,
    pub from: Step,
    pub to: Step,
}

/// The supervisor: its saddles and its current step.
#[derive(Debug, Clone)]
pub struct SaddleEscape {
    pub params: EscapeParams,
    pub saddles: Vec<SaddleTarget>,
    pub step: Step,
}

impl SaddleEscape {
    pub fn new(params: EscapeParams, saddles: Vec<SaddleTarget>) -> Self {
        SaddleEscape {
            params,
            saddles,
            step: Step::Descend,
        }
    }

    /// θ_d and dθ_d/dt at time `t` in the current step (eqs 56-57).
    pub fn theta_d(&self, t: f64) -> (f64, f64) {
        let tt = self.params.turn_time;
        match self.step {
            Step::Descend => (0.0, 0.0),
            Step::Escape { i, .. } => (self.saddles[i].theta_d, 0.0),
            Step::TurnIn { i, t0 } => {
                let th = self.saddles[i].theta_d;
                let a = PI * ((t - t0) / tt).clamp(0.0, 1.0);
                let rate = if t - t0 < tt {
                    th / 2.0 * PI / tt * a.sin()
                } else {
                    0.0
                };
                (th / 2.0 * (1.0 - a.cos()), rate)
            }
            Step::TurnOut { i, t0 } => {
                let th = self.saddles[i].theta_d;
                let a = PI * ((t - t0) / tt).clamp(0.0, 1.0);
                let rate = if t - t0 < tt {
                    -th / 2.0 * PI / tt * a.sin()
                } else {
                    0.0
                };
                (th / 2.0 * (1.0 + a.cos()), rate)
            }
        }
    }

    /// The time at which the current step ends by itself (steps 2 and 4), if any.
    pub fn next_time_event(&self) -> Option<f64> {
        match self.step {
            Step::TurnIn { t0, .. } | Step::TurnOut { t0, .. } => Some(t0 + self.params.turn_time),
            _ => None,
        }
    }

    /// Signed distance to leaving the current step: the step ends where it is <= 0.
    /// Continuous along a run, so an integrator can locate the switch on its dense output.
    pub fn switch_function(
        &self,
        t: f64,
        z: &State,
        nf: &NavigationFunction,
        goal_heading: f64,
    ) -> f64 {
        if !self.params.enabled {
            return f64::INFINITY;
        }
        let r = Point2::new(z.x, z.y);
        let tau = self.params.tau;
        match self.step {
            Step::Descend => {
                let v = nf.v(&Vector3::new(z.x, z.y, z.z - goal_heading));
                // z ∈ R_i and V(z) > V(z_si)
                self.saddles
                    .iter()
                    .map(|s| ((r - s.position).norm() - tau).max(s.value - v))
                    .fold(f64::INFINITY, f64::min)
            }
            Step::TurnIn { t0, .. } | Step::TurnOut { t0, .. } => t0 + self.params.turn_time - t,
            Step::Escape { i, .. } => {
                let s = &self.saddles[i];
                let v = nf.v(&Vector3::new(z.x, z.y, z.z - goal_heading - s.theta_d));
                let away = self.params.exit_radius - (r - s.position).norm();
                // Ṽ(z, θ_si) <= V(z_si) (and z has left the exit disk), or z ∈ R_j (j ≠ i)
                self.saddles
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| *j != i)
                    .map(|(_, sj)| (r - sj.position).norm() - tau)
                    .fold((v - s.value).max(away), f64::min)
            }
        }
    }

    /// Applies steps 1-4 at time `t`: moves on while the current step's exit condition holds.
    pub fn advance(
        &mut self,
        t: f64,
        z: &State,
        nf: &NavigationFunction,
        goal_heading: f64,
        mut on: impl FnMut(Transition),
    ) {
        for _ in 0..4 {
            if self.switch_function(t, z, nf, goal_heading) > 0.0 {
                return;
            }
            let from = self.step;
            self.step = match from {
                Step::Descend => {
                    let v = nf.v(&Vector3::new(z.x, z.y, z.z - goal_heading));
                    let r = Point2::new(z.x, z.y);
                    let i = (0..self.saddles.len())
                        .find(|&i| {
                            let s = &self.saddles[i];
                            (r - s.position).norm() < self.params.tau && v > s.value
                        })
                        .unwrap_or(0);
                    Step::TurnIn { i, t0: t }
                }
                Step::TurnIn { i, .. } => Step::Escape { i, t0: t },
                Step::Escape { i, .. } => Step::TurnOut { i, t0: t },
                Step::TurnOut { .. } => {
                    self.saddles.retain(|s| !s.stall);
                    Step::Descend
                }
            };
            on(Transition {
                t,
                from,
                to: self.step,
            });
        }
    }

    /// Starts steps 2-4 at time `t` for `target` (a stall, not one of the saddles).
    pub fn begin_escape(&mut self, t: f64, target: SaddleTarget, mut on: impl FnMut(Transition)) {
        self.saddles.push(target);
        let from = self.step;
        self.step = Step::TurnIn {
            i: self.saddles.len() - 1,
            t0: t,
        };
        on(Transition {
            t,
            from,
            to: self.step,
        });
    }

    /// Ends step 3 at time `t` (to step 4), as if its exit condition held.
    pub fn end_escape(&mut self, t: f64, mut on: impl FnMut(Transition)) {
        if let Step::Escape { i, .. } = self.step {
            let from = self.step;
            self.step = Step::TurnOut { i, t0: t };
            on(Transition {
                t,
                from,
                to: self.step,
            });
        }
    }

    /// The target of the current step 2-4, if any.
    pub fn target(&self) -> Option<&SaddleTarget> {
        match self.step {
            Step::Descend => None,
            Step::TurnIn { i, .. } | Step::Escape { i, .. } | Step::TurnOut { i, .. } => {
                self.saddles.get(i)
            }
        }
    }

    /// One sample of the loop as a node runs it: steps 1-4 at `t`, then the command of eq 54.
    pub fn sample(
        &mut self,
        control: &ControlParams,
        nf: &NavigationFunction,
        t: f64,
        z: &State,
        goal_heading: f64,
        on: impl FnMut(Transition),
    ) -> Feedback {
        self.advance(t, z, nf, goal_heading, on);
        self.command(control, nf, t, z, goal_heading)
    }

    /// The command of eq 54, u = ũ_L + [0, θ̇_d], at time `t`.
    pub fn command(
        &self,
        control: &ControlParams,
        nf: &NavigationFunction,
        t: f64,
        z: &State,
        goal_heading: f64,
    ) -> Feedback {
        let (th_d, rate) = self.theta_d(t);
        let mut fb = feedback(control, nf, z, goal_heading + th_d);
        fb.u.y += rate;
        fb
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn theta_d_target_is_the_nearest_axis_direction() {
        let s = SaddleTarget::new(Point2::origin(), 0.5, PI / 2.0, 0.0);
        assert!((s.theta_d - PI / 2.0).abs() < 1e-12);
        let s = SaddleTarget::new(Point2::origin(), 0.5, 0.1, 3.0);
        // Directions 0.1 and 0.1 + π; from heading 3.0 the nearer is 0.1 + π.
        assert!((s.theta_d - (0.1 + PI - 3.0)).abs() < 1e-12);
    }

    #[test]
    fn turns_are_smooth_and_reach_their_targets() {
        let mut e = SaddleEscape::new(
            EscapeParams::default(),
            vec![SaddleTarget::new(Point2::origin(), 0.5, PI / 2.0, 0.0)],
        );
        e.step = Step::TurnIn { i: 0, t0: 1.0 };
        assert_eq!(e.theta_d(1.0), (0.0, 0.0));
        let (th, rate) = e.theta_d(2.5);
        assert!((th - PI / 4.0).abs() < 1e-12 && (rate - PI / 4.0 * PI / 3.0).abs() < 1e-12);
        assert!((e.theta_d(4.0).0 - PI / 2.0).abs() < 1e-12);
        e.step = Step::TurnOut { i: 0, t0: 0.0 };
        assert!((e.theta_d(0.0).0 - PI / 2.0).abs() < 1e-12);
        assert!(e.theta_d(3.0).0.abs() < 1e-12);
    }
}
