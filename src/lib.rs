//! navfield: pose-stabilizing potential-field navigation for a unicycle among star-shaped
//! obstacles, after Urakubo, Nonlinear Dynamics 81 (2015).

pub mod control;
pub mod critical;
pub mod escape;
pub mod navigation;
pub mod navigator;
pub mod obstacle;
pub mod ode;
pub mod params;
pub mod plot;
pub mod robot;
pub mod ros;
pub mod sampled;
pub mod simulate;
pub mod sweep;
pub mod unicycle;
pub mod world;

/// A unicycle state z = (z1, z2, θ) (eq 31), θ continuous (not wrapped).
pub type State = nalgebra::Vector3<f64>;

/// Numbers the mathematics is generic over: f64 and num-dual's dual numbers on f64.
pub trait Scalar: num_dual::DualNum<Primitive = f64> + Copy {}
impl<D: num_dual::DualNum<Primitive = f64> + Copy> Scalar for D {}
