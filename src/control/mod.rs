//! The controller: the law of eqs 42-43 with its saturations, the saddle-escape supervisor of
//! Sect. 3.3, the sampled-data controller a node runs, a goal's context, and the navigator's
//! decisions without ROS.

pub mod action;
pub mod config;
pub mod escape;
mod law;
pub mod limits;
pub mod manoeuvre;
pub mod navigator;
pub mod sampled;
pub mod scenario;

pub use config::ControllerConfig;
pub use law::{feedback, unwrap_goal_heading, wrap_angle, ControlParams, Feedback, Saturation};
pub use limits::Limits;
pub use scenario::{GoalCheck, Scenario, Tolerance, DEFAULT_GOAL_CHECK_SAMPLES};
