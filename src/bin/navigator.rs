//! `navigator`: the navigator node alone, as the ROS 2 package installs it (`ros2 run navfield
//! navigator`, launch_ros); the same as `navfield navigator` with the same arguments.

#[cfg(feature = "cli")]
fn main() -> std::process::ExitCode {
    navfield::cli::main_as("navigator", "navigator")
}

/// Without the `cli` feature (`cargo build --no-default-features`) there is no command line.
#[cfg(not(feature = "cli"))]
fn main() -> std::process::ExitCode {
    eprintln!("navigator: built without the `cli` feature; build with the default features");
    std::process::ExitCode::from(1)
}
