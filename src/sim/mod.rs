//! Simulation without ROS: the integrator, closed loops (adaptive or sampled), random-start
//! sweeps, random worlds and their benchmark, and the simulated robot's physics.

pub mod base;
pub mod ode;
pub mod physics;
pub mod robot;
pub mod rodas;
pub mod simulate;
pub mod sweep;
pub mod switching;
pub mod worlds;
