//! Saddle escape by a time-varying desired heading (Sect. 3.3, eqs 52-57).

use crate::control::law::{feedback, wrap_angle, ControlParams, Feedback};
use crate::model::critical::CriticalReport;
use crate::model::navigation_function::NavigationFunction;
use crate::State;
use nalgebra::{Point2, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Parameters of the supervisor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EscapeParams {
    /// Whether steps 2-4 follow from their conditions; off, step 1 (θ_d = 0) is never left by
    /// itself.
    pub enabled: bool,
    /// τ: radius of R_i (eq 52), m.
    pub tau: f64,
    /// T: duration of the turns of eqs 56-57, s.
    pub turn_time: f64,
}

impl Default for EscapeParams {
    /// The paper's τ = 0.01 and T = 3.
    fn default() -> Self {
        EscapeParams {
            enabled: true,
            tau: 0.01,
            turn_time: 3.0,
        }
    }
}

/// A saddle S_i the supervisor escapes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EscapePoint {
    /// The point's position (z_si1, z_si2), m.
    pub position: Point2<f64>,
    /// What step 1 and step 3 compare V and Ṽ with: V(z_si) = V_n there.
    pub value: f64,
    /// The θ_d of step 3, rad, relative to the goal heading: θ_si - θ_goal wrapped into
    /// (-π/2, π/2] by [`EscapePoint::new`].
    pub theta_d: f64,
}

impl EscapePoint {
    /// From the negative-curvature direction `theta_s` (rad, the axis either way) and the goal
    /// heading (rad): θ_d is the direction of that axis nearest the goal heading.
    pub fn new(position: Point2<f64>, value: f64, theta_s: f64, goal_heading: f64) -> Self {
        let mut d = wrap_angle(2.0 * (theta_s - goal_heading)) / 2.0;
        if d <= -PI / 2.0 {
            d += PI;
        }
        EscapePoint {
            position,
            value,
            theta_d: d,
        }
    }

    /// The saddles of a critical-point report, for a run whose goal heading is `goal_heading`.
    pub fn saddles(report: &CriticalReport, goal_heading: f64) -> Vec<EscapePoint> {
        report
            .saddles()
            .map(|p| EscapePoint::new(p.position(), p.v, p.theta_s.unwrap_or(0.0), goal_heading))
            .collect()
    }
}

/// The step of the algorithm in Sect. 3.3; `t0` is as in the paper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// Step 1: θ_d = 0.
    Descend,
    /// Step 2: θ_d rises to θ_si (eq 56).
    TurnIn {
        /// The saddle S_i, by its index in [`SaddleEscape::saddles`].
        saddle: usize,
        /// t_0 of eq 56: when the step began, s on the supervisor's clock.
        t0: f64,
    },
    /// Step 3: θ_d = θ_si.
    Escape {
        /// The saddle S_i, by its index in [`SaddleEscape::saddles`].
        saddle: usize,
        /// When the step began, s on the supervisor's clock.
        t0: f64,
    },
    /// Step 4: θ_d returns to 0 (eq 57).
    TurnOut {
        /// The saddle S_i, by its index in [`SaddleEscape::saddles`].
        saddle: usize,
        /// t_0 of eq 57: when the step began, s on the supervisor's clock.
        t0: f64,
    },
}

impl Step {
    /// The step's number in Sect. 3.3, 1-4.
    pub fn number(&self) -> u8 {
        match self {
            Step::Descend => 1,
            Step::TurnIn { .. } => 2,
            Step::Escape { .. } => 3,
            Step::TurnOut { .. } => 4,
        }
    }

    /// The saddle of steps 2-4.
    pub fn saddle(&self) -> Option<usize> {
        match *self {
            Step::Descend => None,
            Step::TurnIn { saddle, .. }
            | Step::Escape { saddle, .. }
            | Step::TurnOut { saddle, .. } => Some(saddle),
        }
    }
}

/// A change of step, at time `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// When, s on the supervisor's clock.
    pub t: f64,
    /// The step left.
    pub from: Step,
    /// The step entered.
    pub to: Step,
}

/// The supervisor: its saddles and its current step.
#[derive(Debug, Clone)]
pub struct SaddleEscape {
    /// τ, T, and whether the escape runs.
    pub params: EscapeParams,
    /// The saddles S_i of V for this run's goal, each with its θ_d.
    pub saddles: Vec<EscapePoint>,
    /// The current step.
    pub step: Step,
    /// Extension for sampled loops: step 3 also waits until z is this far from its saddle
    /// (0: the paper's step 3).
    pub exit_radius: f64,
    /// The run's goal heading θ_g (unwrapped against its start): θ_d is relative to it.
    pub goal_heading: f64,
}

impl SaddleEscape {
    /// The supervisor of a run with goal heading `goal_heading`, in step 1.
    pub fn new(params: EscapeParams, saddles: Vec<EscapePoint>, goal_heading: f64) -> Self {
        SaddleEscape {
            params,
            saddles,
            step: Step::Descend,
            exit_radius: 0.0,
            goal_heading,
        }
    }

    /// θ_d and dθ_d/dt at time `t` in the current step (eqs 56-57).
    pub fn theta_d(&self, t: f64) -> (f64, f64) {
        let tt = self.params.turn_time;
        match self.step {
            Step::Descend => (0.0, 0.0),
            Step::Escape { saddle, .. } => (self.saddles[saddle].theta_d, 0.0),
            Step::TurnIn { saddle, t0 } => {
                let th = self.saddles[saddle].theta_d;
                let a = PI * ((t - t0) / tt).clamp(0.0, 1.0);
                let rate = if t - t0 < tt {
                    th / 2.0 * PI / tt * a.sin()
                } else {
                    0.0
                };
                (th / 2.0 * (1.0 - a.cos()), rate)
            }
            Step::TurnOut { saddle, t0 } => {
                let th = self.saddles[saddle].theta_d;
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

    /// How far `r` (with V(z) = `v`) is from step 1's exit into saddle `s`'s step 2 (eq 52):
    /// z ∈ R_i and V(z) >= V(z_si) where it is <= 0.
    fn entry_margin(&self, s: &EscapePoint, r: &Point2<f64>, v: f64) -> f64 {
        ((r - s.position).norm() - self.params.tau).max(s.value - v)
    }

    /// Signed distance to leaving the current step: the step ends where it is <= 0.
    /// Continuous along a run, so an integrator can locate the switch on its dense output.
    pub fn switch_function(&self, t: f64, z: &State, nf: &NavigationFunction) -> f64 {
        let goal_heading = self.goal_heading;
        if !self.params.enabled {
            return f64::INFINITY;
        }
        let r = Point2::new(z.x, z.y);
        let tau = self.params.tau;
        match self.step {
            Step::Descend => {
                let v = nf.v(&Vector3::new(z.x, z.y, z.z - goal_heading));
                self.saddles
                    .iter()
                    .map(|s| self.entry_margin(s, &r, v))
                    .fold(f64::INFINITY, f64::min)
            }
            Step::TurnIn { t0, .. } | Step::TurnOut { t0, .. } => t0 + self.params.turn_time - t,
            Step::Escape { saddle, .. } => {
                let s = self.saddles[saddle];
                let v = nf.v(&Vector3::new(z.x, z.y, z.z - goal_heading - s.theta_d));
                let away = self.exit_radius - (r - s.position).norm();
                // Ṽ(z, θ_si) <= V(z_si) (and z has left the exit disk), or z ∈ R_j (j ≠ i)
                self.saddles
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| saddle != *j)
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
        mut on: impl FnMut(Transition),
    ) {
        for _ in 0..4 {
            if self.switch_function(t, z, nf) > 0.0 {
                return;
            }
            let from = self.step;
            self.step = match from {
                Step::Descend => {
                    // The saddle whose entry condition ended step 1 (the least margin).
                    let v = nf.v(&Vector3::new(z.x, z.y, z.z - self.goal_heading));
                    let r = Point2::new(z.x, z.y);
                    let i = self
                        .saddles
                        .iter()
                        .map(|s| self.entry_margin(s, &r, v))
                        .enumerate()
                        .min_by(|a, b| a.1.total_cmp(&b.1))
                        .map_or(0, |(i, _)| i);
                    Step::TurnIn { saddle: i, t0: t }
                }
                Step::TurnIn { saddle, .. } => Step::Escape { saddle, t0: t },
                Step::Escape { saddle, .. } => Step::TurnOut { saddle, t0: t },
                Step::TurnOut { .. } => Step::Descend,
            };
            on(Transition {
                t,
                from,
                to: self.step,
            });
        }
    }

    /// One sample of the loop as a node runs it: steps 1-4 at `t`, then the command of eq 54.
    pub fn sample(
        &mut self,
        control: &ControlParams,
        nf: &NavigationFunction,
        t: f64,
        z: &State,
        on: impl FnMut(Transition),
    ) -> Feedback {
        self.advance(t, z, nf, on);
        self.command(control, nf, t, z)
    }

    /// The command of eq 54, u = ũ_L + [0, θ̇_d], at time `t`.
    pub fn command(
        &self,
        control: &ControlParams,
        nf: &NavigationFunction,
        t: f64,
        z: &State,
    ) -> Feedback {
        let (th_d, rate) = self.theta_d(t);
        let mut fb = feedback(control, nf, z, self.goal_heading + th_d);
        fb.u.y += rate;
        fb
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn theta_d_target_is_the_nearest_axis_direction() {
        let s = EscapePoint::new(Point2::origin(), 0.5, PI / 2.0, 0.0);
        assert!((s.theta_d - PI / 2.0).abs() < 1e-12);
        let s = EscapePoint::new(Point2::origin(), 0.5, 0.1, 3.0);
        // Directions 0.1 and 0.1 + π; from heading 3.0 the nearer is 0.1 + π.
        assert!((s.theta_d - (0.1 + PI - 3.0)).abs() < 1e-12);
    }

    #[test]
    fn step_2_turns_to_the_saddle_whose_entry_ended_step_1_also_on_its_boundary() {
        let w =
            crate::model::world::World::from_yaml(include_str!("../../config/worlds/case2.yaml"))
                .unwrap();
        let nf = NavigationFunction::new(&w, Point2::origin()).unwrap();
        // τ and the offset below are exact in binary, so the distance is exactly τ.
        let params = EscapeParams {
            tau: 0.25,
            ..EscapeParams::default()
        };
        // A pose exactly τ from the second point, whose value is below V there, and far from
        // the first: the entry condition of eq 52 holds (with equality) for the second only.
        let z = State::new(2.0, 1.0, 0.0);
        let v = nf.v(&Vector3::new(z.x, z.y, z.z));
        let far = EscapePoint::new(Point2::new(-3.0, -3.0), v - 1e-3, 0.3, 0.0);
        let near = EscapePoint::new(Point2::new(2.0 + params.tau, 1.0), v - 1e-3, 1.2, 0.0);
        let mut e = SaddleEscape::new(params, vec![far, near], 0.0);
        assert!(e.switch_function(0.0, &z, &nf) <= 0.0);
        e.advance(0.0, &z, &nf, |_| ());
        assert_eq!(e.step, Step::TurnIn { saddle: 1, t0: 0.0 });
    }

    #[test]
    fn turns_are_smooth_and_reach_their_targets() {
        let mut e = SaddleEscape::new(
            EscapeParams::default(),
            vec![EscapePoint::new(Point2::origin(), 0.5, PI / 2.0, 0.0)],
            0.0,
        );
        e.step = Step::TurnIn { saddle: 0, t0: 1.0 };
        assert_eq!(e.theta_d(1.0), (0.0, 0.0));
        let (th, rate) = e.theta_d(2.5);
        assert!((th - PI / 4.0).abs() < 1e-12 && (rate - PI / 4.0 * PI / 3.0).abs() < 1e-12);
        assert!((e.theta_d(4.0).0 - PI / 2.0).abs() < 1e-12);
        e.step = Step::TurnOut { saddle: 0, t0: 0.0 };
        assert!((e.theta_d(0.0).0 - PI / 2.0).abs() < 1e-12);
        assert!(e.theta_d(3.0).0.abs() < 1e-12);
    }
}
