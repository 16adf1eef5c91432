//! The model: the world and its obstacles, the navigation function V, its critical points, and
//! the unicycle's kinematics. Plain mathematics on nalgebra types; nothing here moves a robot.

pub mod certificate;
pub mod critical;
pub mod navigation_function;
pub mod obstacle;
pub mod unicycle;
pub mod world;
