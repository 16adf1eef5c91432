//! A goal's context: the world, the goal, V for that goal with its critical points, and the
//! controller configuration. Built once per goal; the offline loops and the navigator share it.

use crate::control::config::ControllerConfig;
use crate::control::escape::{EscapeParams, EscapePoint, SaddleEscape};
use crate::control::law::{unwrap_goal_heading, ControlParams};
use crate::control::limits::Limits;
use crate::control::sampled::{SampledController, SampledParams};
use crate::model::certificate::{tune, Certificate, Tuned, Uncertified};
use crate::model::critical::CriticalReport;
use crate::model::navigation_function::NavigationFunction;
use crate::model::world::{World, WorldError};
use crate::State;
use nalgebra::{Point2, Vector2};

/// How close to the goal pose counts as there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// Position, m.
    pub xy: f64,
    /// Heading, rad.
    pub yaw: f64,
}

impl Tolerance {
    /// Whether position and heading errors `(p, h)` are both inside.
    pub fn contains(&self, (p, h): (f64, f64)) -> bool {
        p < self.xy && h < self.yaw
    }

    /// Continuous across the boundary, <= 0 inside: for locating the crossing.
    pub fn excess(&self, (p, h): (f64, f64)) -> f64 {
        (p - self.xy).max(h - self.yaw)
    }

    /// Both tolerances times `f`.
    pub fn scaled(&self, f: f64) -> Self {
        Tolerance {
            xy: f * self.xy,
            yaw: f * self.yaw,
        }
    }
}

/// Poses in a row that must be within the tolerances before a goal succeeds, by default.
pub const DEFAULT_GOAL_CHECK_SAMPLES: u32 = 3;

/// Success on `samples` poses in a row within the tolerances, not on the first one: with
/// noisy odometry the first pose inside is biased, because the robot hovers at the tolerance
/// and every message is a new draw; one in 740 is 3 σ off, so a check on single messages at
/// 50 Hz declares a pose 3 σ outside a success within seconds. k in a row are that far off
/// together with probability (1/740)^k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalCheck {
    samples: u32,
    in_a_row: u32,
    /// Stamp of the latest pose counted.
    last: f64,
}

impl GoalCheck {
    /// A check that needs `samples` (at least 1) poses in a row inside.
    pub fn new(samples: u32) -> Self {
        GoalCheck {
            samples: samples.max(1),
            in_a_row: 0,
            last: f64::NEG_INFINITY,
        }
    }

    /// Records whether the pose stamped `stamp` is inside; true once `samples` poses in a row
    /// were. A pose seen again (same stamp, as a timer-driven cycle can) counts once, but
    /// still resets the count if it is outside now.
    pub fn observe(&mut self, stamp: f64, inside: bool) -> bool {
        if !inside {
            self.in_a_row = 0;
        } else if stamp > self.last {
            self.in_a_row += 1;
        }
        self.last = self.last.max(stamp);
        self.in_a_row >= self.samples
    }
}

/// Why no scenario is built for a goal.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GoalError {
    /// The goal is not a free pose of the world, or V cannot be built for it.
    #[error(transparent)]
    World(#[from] WorldError),
    /// No κ and λ_s tried make V_n a navigation function for the goal.
    #[error(transparent)]
    Uncertified(#[from] Box<Uncertified>),
}

/// A world, a goal, V for it, and the controller that drives to it.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct Scenario {
    /// The world, obstacles inflated.
    pub world: World,
    /// V for the goal's position, with κ and λ_s as chosen for it.
    pub nf: NavigationFunction,
    /// The critical points of V_n for the goal, and the warnings about them.
    pub critical: CriticalReport,
    /// The certificate of V_n for the goal (passed).
    pub certificate: Certificate,
    /// The law's gains and saturation (eqs 42-43, 51, 59).
    pub control: ControlParams,
    /// The saddle-escape supervisor's τ and T (Sect. 3.3).
    pub escape: EscapeParams,
    /// How the sampled loop chooses its commands.
    pub sampled: SampledParams,
    /// The base's speed and acceleration limits, which the sampled loop keeps.
    pub limits: Limits,
    /// Goal pose as given; its heading is unwrapped against each run's start.
    pub goal: State,
}

impl Scenario {
    /// Builds V for `goal` with κ and λ_s chosen and certified for it
    /// ([`tune`]); a goal whose world cannot be certified is refused.
    pub fn from_config(
        world: World,
        goal: State,
        config: ControllerConfig,
    ) -> Result<Self, GoalError> {
        world.check_pose("goal", &goal)?;
        let t = tune(&world, &goal)?.certified().map_err(Box::new)?;
        Ok(Self::from_tuned(world, goal, t, config))
    }

    /// The scenario of a goal already certified by [`tune`] (for `goal` in `world`).
    pub fn from_tuned(world: World, goal: State, t: Tuned, config: ControllerConfig) -> Self {
        Scenario {
            world,
            nf: t.nf,
            critical: t.critical,
            certificate: t.certificate,
            control: config.control,
            escape: config.escape,
            sampled: config.sampled,
            limits: config.limits,
            goal,
        }
    }

    /// The paper's controller: [`from_config`](Self::from_config) with the law `control`, the
    /// supervisor `escape`, and the default sampled design.
    pub fn new(
        world: World,
        goal: State,
        control: ControlParams,
        escape: EscapeParams,
    ) -> Result<Self, GoalError> {
        let config = ControllerConfig {
            control,
            escape,
            ..ControllerConfig::default()
        };
        Self::from_config(world, goal, config)
    }

    /// The controller configuration.
    pub fn config(&self) -> ControllerConfig {
        ControllerConfig {
            control: self.control,
            escape: self.escape,
            sampled: self.sampled,
            limits: self.limits,
        }
    }

    /// The same goal, V and critical points with another controller configuration (none of
    /// them depends on it).
    pub fn with_config(&self, config: ControllerConfig) -> Self {
        Scenario {
            control: config.control,
            escape: config.escape,
            sampled: config.sampled,
            limits: config.limits,
            ..self.clone()
        }
    }

    /// Position and heading errors of `z` (m, rad) against the goal, with the goal heading
    /// `goal_heading` as a run unwrapped it.
    pub fn goal_errors(&self, goal_heading: f64, z: &State) -> (f64, f64) {
        (
            (Point2::new(z.x, z.y) - self.nf.goal()).norm(),
            (z.z - goal_heading).abs(),
        )
    }

    /// The goal heading for a run that starts with heading `theta` (unwrapped against it).
    pub fn goal_heading(&self, theta: f64) -> f64 {
        unwrap_goal_heading(self.goal.z, theta)
    }

    /// The supervisor for a run whose goal heading is `goal_heading` (already unwrapped).
    pub fn supervisor(&self, goal_heading: f64) -> SaddleEscape {
        let saddles = EscapePoint::saddles(&self.critical, goal_heading);
        SaddleEscape::new(self.escape, saddles, goal_heading)
    }

    /// The sampled-loop controller for a run whose goal heading is `goal_heading`.
    pub fn sampled_controller(&self, goal_heading: f64) -> SampledController {
        SampledController::new(self.sampled, self.limits, self.supervisor(goal_heading))
    }

    /// The command for one pose at the start of a goal: the continuous law (eq 54), or the
    /// first sample of the sampled controller at `rate` Hz, as the node would publish it;
    /// with Ṽ there.
    pub fn command_at(&self, pose: &State, rate: Option<f64>) -> (Vector2<f64>, f64) {
        let goal_heading = self.goal_heading(pose.z);
        match rate {
            None => {
                let fb = self.supervisor(goal_heading).sample(
                    &self.control,
                    &self.nf,
                    0.0,
                    pose,
                    |_| {},
                );
                (fb.u, fb.v)
            }
            Some(r) => {
                let c = self
                    .sampled_controller(goal_heading)
                    .sample(self, pose, 1.0 / r, |_| {});
                (c.u, c.v)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_goal_check_needs_its_samples_in_a_row_and_counts_a_pose_once() {
        let mut c = GoalCheck::new(3);
        assert!(!c.observe(0.0, true));
        assert!(!c.observe(0.1, true));
        // One pose outside starts the count again.
        assert!(!c.observe(0.2, false));
        assert!(!c.observe(0.3, true));
        assert!(!c.observe(0.4, true));
        // The same pose again does not count twice.
        assert!(!c.observe(0.4, true));
        assert!(c.observe(0.5, true));
        // One sample is today's single-pose check.
        assert!(GoalCheck::new(1).observe(0.0, true));
        assert!(GoalCheck::new(0).observe(0.0, true));
    }
}
