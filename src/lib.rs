//! navfield: pose-stabilizing potential-field navigation for a unicycle among star-shaped
//! obstacles, after Urakubo, Nonlinear Dynamics 81 (2015).
//!
//! The layers, each naming only those below it:
//! - [`model`]: the world, V and its critical points, the unicycle's kinematics.
//! - [`control`]: the law, the saddle escape, the sampled controller, a goal's [`Scenario`],
//!   the navigator's decisions.
//! - [`sim`]: the integrator, closed loops offline, sweeps, the simulated robot.
//! - `ros` (feature `ros`): the two nodes and the tools over DDS; `plot` (feature `plot`).
//!
//! The paper's concepts are also at the crate root by name: [`world`], [`obstacle`],
//! [`navigation`] (the navigation function V), [`critical`], [`unicycle`], [`escape`],
//! [`sampled`], [`navigator`], [`ode`], [`simulate`], [`sweep`], [`robot`].

pub mod control;
pub mod model;
pub mod params;
#[cfg(feature = "plot")]
pub mod plot;
#[cfg(feature = "ros")]
pub mod ros;
pub mod sim;

pub use control::{escape, navigator, sampled, Scenario};
pub use model::navigation_function as navigation;
pub use model::{critical, obstacle, unicycle, world};
pub use sim::{ode, robot, simulate, sweep};

/// A unicycle state z = (z1, z2, θ) (eq 31), θ continuous (not wrapped).
pub type State = nalgebra::Vector3<f64>;

/// Numbers the mathematics is generic over: f64 and num-dual's dual numbers on f64.
pub trait Scalar: num_dual::DualNum<Primitive = f64> + Copy {}
impl<D: num_dual::DualNum<Primitive = f64> + Copy> Scalar for D {}
