#![warn(missing_docs)]
//! navfield: pose-stabilizing potential-field navigation for a unicycle among star-shaped
//! obstacles, after Urakubo, Nonlinear Dynamics 81 (2015).
//!
//! The layers, each naming only those below it:
//! - [`model`]: the world, V and its critical points, the unicycle's kinematics.
//! - [`frames`]: coordinate frames and a TF buffer (tf2's tree) without ROS; [`lifecycle`]:
//!   the managed-node states and transitions.
//! - [`control`]: the law, the saddle escape, the sampled controller, a goal's [`Scenario`],
//!   the navigator's decisions (the `navigate_to_pose` action's too), [`diagnostics`].
//! - [`sim`]: the integrator, closed loops offline, sweeps, the simulated robot.
//! - `ros` (feature `ros`): the two nodes and the tools over DDS; `plot` (feature `plot`);
//!   `cli` (feature `cli`): the command line the binaries run.
//!
//! The paper's concepts are also at the crate root by name: [`world`], [`obstacle`],
//! [`navigation`] (the navigation function V), [`critical`], [`unicycle`], [`escape`],
//! [`sampled`], [`navigator`], [`ode`], [`simulate`], [`sweep`], [`robot`].
//!
//! The entry type is [`Scenario`]: a world and a goal, V for that goal with its critical
//! points, and the controller. From it come the command at a pose and the closed loops:
//!
//! ```
//! use navfield::control::{ControllerConfig, Scenario};
//! use navfield::world::World;
//! use navfield::State;
//! use std::path::Path;
//!
//! // The paper's Case 2: three obstacles, goal (0, 0, 0).
//! let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/worlds/case2.yaml");
//! let world = World::from_file(&file)?;
//! let goal = world.goal.expect("the file has a goal");
//! let sc = Scenario::from_config(world, goal, ControllerConfig::default())?;
//! assert_eq!(sc.critical.saddles().count(), 2);
//!
//! // The command (v, ω) a node at 50 Hz holds first at the paper's start, and Ṽ there.
//! let (u, v_tilde) = sc.command_at(&State::new(3.5, 3.5, 0.0), Some(50.0));
//! assert!(u.norm() > 0.0 && u.norm() <= sc.control.k_l);
//! assert!(v_tilde > 0.0 && v_tilde < 1.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#[cfg(feature = "cli")]
pub mod cli;
pub mod control;
pub mod diagnostics;
pub mod frames;
pub mod lifecycle;
pub mod model;
pub mod params;
#[cfg(feature = "plot")]
pub mod plot;
#[cfg(feature = "ros")]
pub mod ros;
pub mod sim;
pub mod throttle;

pub use control::{escape, navigator, sampled, Scenario};
pub use model::navigation_function as navigation;
pub use model::{certificate, critical, obstacle, unicycle, world};
pub use sim::{ode, robot, simulate, sweep};

/// A unicycle state z = (z1, z2, θ) (eq 31), θ continuous (not wrapped).
pub type State = nalgebra::Vector3<f64>;

/// A pose written `x,y,theta` that is not three finite numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PoseError {
    /// Not three comma-separated fields; holds the text as given.
    #[error("'{0}': expected three numbers x,y,theta")]
    Count(String),
    /// A field that does not read as a finite number.
    #[error("{field} = '{text}': not a finite number")]
    NotFinite {
        /// Which field: `x`, `y` or `theta`.
        field: &'static str,
        /// The field's text, trimmed.
        text: String,
    },
}

/// Reads a pose written `x,y,theta` (m, m, rad), as the command line takes it.
pub fn parse_pose(s: &str) -> Result<State, PoseError> {
    let v: Vec<&str> = s.split(',').map(str::trim).collect();
    if v.len() != 3 {
        return Err(PoseError::Count(s.into()));
    }
    let mut out = [0.0; 3];
    for (k, (field, t)) in ["x", "y", "theta"].into_iter().zip(&v).enumerate() {
        out[k] = t
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| PoseError::NotFinite {
                field,
                text: t.to_string(),
            })?;
    }
    Ok(State::from(out))
}

/// Numbers the mathematics is generic over: f64 and num-dual's dual numbers on f64.
pub trait Scalar: num_dual::DualNum<Primitive = f64> + Copy {}
impl<D: num_dual::DualNum<Primitive = f64> + Copy> Scalar for D {}
