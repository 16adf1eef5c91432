//! `sim_robot`: the simulated robot alone, as the ROS 2 package installs it (`ros2 run navfield
//! sim_robot`, launch_ros); the same as `navfield sim-robot` with the same arguments.

#[cfg(feature = "cli")]
fn main() -> std::process::ExitCode {
    navfield::cli::main_as("sim-robot", "sim_robot")
}

/// Without the `cli` feature (`cargo build --no-default-features`) there is no command line.
#[cfg(not(feature = "cli"))]
fn main() -> std::process::ExitCode {
    eprintln!("sim_robot: built without the `cli` feature; build with the default features");
    std::process::ExitCode::from(1)
}
