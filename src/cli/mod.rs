//! The `navfield` command line (feature `cli`): one subcommand per tool; offline ones in
//! `offline`, the ROS 2 nodes' shared options in `node`. [`main`] is the `navfield` binary;
//! [`main_as`] is each node's own executable (`navigator`, `sim_robot`, as a ROS 2 package
//! installs them), which runs the same subcommand with the same arguments.

mod node;
mod offline;

use crate::ros::fleet::FleetArgs;
use crate::ros::goal::GoalArgs;
use crate::ros::latency::LatencyArgs;
use crate::ros::watch::WatchArgs;
use crate::ros::{navigator_node, sim_robot_node};
use crate::{parse_pose, State};
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use node::NodeArgs;
use offline::{BenchWorldsArgs, ControlArgs, SimulateArgs, SweepArgs};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "navfield",
    version,
    about = "Potential-field pose stabilization for a unicycle among obstacles (Urakubo 2015)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Check a world for a goal: critical points of V_n, their kinds, and warnings, as JSON.
    World {
        #[arg(long)]
        world: PathBuf,
        /// Goal pose x,y,theta (default: the world file's goal).
        #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
        goal: Option<State>,
        /// Draw the world, contours of V_n and the critical points.
        #[arg(long)]
        plot: Option<PathBuf>,
    },
    /// Run one closed loop and print a JSON summary as the last line.
    Simulate(SimulateArgs),
    /// Run many closed loops from random starts, in parallel.
    Sweep(SweepArgs),
    /// The ROS 2 navigator node: odometry and goal_pose in, cmd_vel out.
    Navigator {
        #[command(flatten)]
        node: NodeArgs,
    },
    /// The ROS 2 simulated robot: cmd_vel in, odom and tf out.
    SimRobot {
        #[command(flatten)]
        node: NodeArgs,
    },
    /// Publish one goal pose on goal_pose and return once a subscriber has taken it.
    Goal(GoalArgs),
    /// Follow a navigation over DDS until success, collision, refusal or timeout; JSON summary
    /// last. Exit status 0 only if the navigator succeeded without collision.
    Watch {
        #[command(flatten)]
        args: WatchArgs,
        /// Plot the driven path on this world (with --plot).
        #[arg(long)]
        world: Option<PathBuf>,
        #[arg(long)]
        plot: Option<PathBuf>,
    },
    /// Many robot pairs (navigator + simulated robot, /robot_0 .. /robot_{N-1}) in one
    /// process on one DDS participant, each with its own start and goal from --seed; waits
    /// until all arrive or --timeout, then prints arrivals, late control cycles, CPU and memory.
    Fleet {
        #[command(flatten)]
        args: FleetArgs,
        /// Print the report as JSON (one line) instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Odometry -> cmd_vel latency of a running navigator through DDS: sends a goal, then
    /// odometry alternately at two poses, and times each pose until its command arrives;
    /// `--measure goal`: goal -> first cmd_vel, two goals alternately (certification included).
    Latency(LatencyArgs),
    /// The command (u1, u2) for one pose at the start of a goal, as JSON.
    Control(ControlArgs),
    /// Random star worlds: certify each for its goal, sweep every certified one continuous and
    /// at each rate, and print a JSON summary.
    BenchWorlds(BenchWorldsArgs),
}

impl Cmd {
    /// Whether the command talks DDS (and logs as the nodes do).
    fn is_ros(&self) -> bool {
        !matches!(
            self,
            Cmd::World { .. }
                | Cmd::Simulate(_)
                | Cmd::Sweep(_)
                | Cmd::Control(_)
                | Cmd::BenchWorlds(_)
        )
    }
}

/// A failure of the command: exit code 2 for bad input, 3 for a world the certificate refuses
/// for the goal, 1 otherwise.
pub(crate) struct Failure(u8, String);

/// The world cannot be certified for the goal: exit code 3.
pub(crate) fn uncertified(msg: impl std::fmt::Display) -> Failure {
    Failure(3, msg.to_string())
}

/// Bad input: exit code 2.
pub(crate) fn bad(msg: impl std::fmt::Display) -> Failure {
    Failure(2, msg.to_string())
}

/// Any other failure: exit code 1.
pub(crate) fn failed(msg: impl std::fmt::Display) -> Failure {
    Failure(1, msg.to_string())
}

/// Prints one JSON line.
pub(crate) fn print_json(v: &impl serde::Serialize) {
    println!(
        "{}",
        serde_json::to_string(v).expect("plain data serializes")
    );
}

fn run(cli: Cli, ros: &[String]) -> Result<(), Failure> {
    if !ros.is_empty() && !matches!(cli.cmd, Cmd::Navigator { .. } | Cmd::SimRobot { .. }) {
        return Err(bad("--ros-args is for the nodes (navigator, sim-robot)"));
    }
    match cli.cmd {
        Cmd::World { world, goal, plot } => offline::world(&world, goal, plot.as_deref()),
        Cmd::Simulate(a) => offline::simulate_one(&a),
        Cmd::Sweep(a) => offline::sweep_many(&a),
        Cmd::Control(a) => offline::control(&a),
        Cmd::BenchWorlds(a) => offline::bench_worlds(&a),
        Cmd::Navigator { node } => {
            let args = node
                .start("navigator", &navigator_node::specs(), ros)
                .map_err(bad)?;
            ros_runtime()?
                .block_on(navigator_node::run(args))
                .map_err(bad)
        }
        Cmd::SimRobot { node } => {
            let args = node
                .start("sim_robot", &sim_robot_node::specs(), ros)
                .map_err(bad)?;
            ros_runtime()?
                .block_on(sim_robot_node::run(args))
                .map_err(bad)
        }
        Cmd::Goal(a) => ros_runtime()?
            .block_on(crate::ros::goal::run(a))
            .map_err(failed),
        Cmd::Watch { args, world, plot } => {
            let goal = args.goal;
            let r = ros_runtime()?
                .block_on(crate::ros::watch::run(args))
                .map_err(failed)?;
            if let (Some(w), Some(p)) = (world, plot) {
                offline::plot_path(&w, goal, &r.path, &p)?;
            }
            print_json(&r);
            match r.succeeded && !r.collided {
                true => Ok(()),
                false => Err(Failure(
                    1,
                    format!("navigation did not succeed: {}", r.final_state),
                )),
            }
        }
        Cmd::Fleet { args, json } => {
            let r = ros_runtime()?
                .block_on(crate::ros::fleet::run(args))
                .map_err(bad)?;
            match json {
                true => print_json(&r),
                false => print!("{}", crate::ros::fleet::human(&r)),
            }
            match r.arrived < r.robots {
                true => Err(Failure(
                    1,
                    format!(
                        "{} of {} robots did not arrive",
                        r.robots - r.arrived,
                        r.robots
                    ),
                )),
                false => Ok(()),
            }
        }
        Cmd::Latency(a) => {
            let poses = a.poses().map_err(bad)?;
            let r = ros_runtime()?
                .block_on(crate::ros::latency::run(a, poses))
                .map_err(failed)?;
            print_json(&r);
            Ok(())
        }
    }
}

/// A log line as ROS 2's console writes it: `[WARN] [1734412345.123456789] [target]: message`.
fn ros_console_line(
    buf: &mut env_logger::fmt::Formatter,
    r: &log::Record<'_>,
) -> std::io::Result<()> {
    use std::io::Write;
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    writeln!(
        buf,
        "[{}] [{}.{:09}] [{}]: {}",
        r.level(),
        t.as_secs(),
        t.subsec_nanos(),
        r.target(),
        r.args()
    )
}

fn ros_runtime() -> Result<tokio::runtime::Runtime, Failure> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| Failure(1, format!("cannot start the async runtime: {e}")))
}

/// The `navfield` binary: `navfield <command> [options] [--ros-args ...]`.
pub fn main() -> ExitCode {
    match args("navfield") {
        Ok(argv) => run_command_line(argv, None),
        Err(code) => code,
    }
}

/// A node's own executable, `exe` (`navigator`, `sim_robot`): runs exactly what `navfield
/// <subcommand>` runs with the same arguments (the subcommand is put after the program name,
/// then the command line is read as `navfield`'s), so that `ros2 run navfield navigator
/// --ros-args ...` and launch_ros's command lines work; only the usage line names `exe`.
pub fn main_as(subcommand: &str, exe: &str) -> ExitCode {
    match args(exe) {
        Ok(mut argv) => {
            argv.insert(argv.len().min(1), subcommand.to_string());
            run_command_line(argv, Some((subcommand, exe)))
        }
        Err(code) => code,
    }
}

/// The command line; an argument that is not UTF-8 is refused by position.
fn args(prog: &str) -> Result<Vec<String>, ExitCode> {
    std::env::args_os()
        .enumerate()
        .map(|(i, a)| {
            a.into_string().map_err(|a| {
                eprintln!("{prog}: error: argument {i} ({a:?}) is not valid UTF-8");
                ExitCode::from(2)
            })
        })
        .collect()
}

/// Parses `argv` (program name first) and runs the command; `node`: the subcommand and the
/// executable that runs it alone, for the usage line.
fn run_command_line(argv: Vec<String>, node: Option<(&str, &str)>) -> ExitCode {
    // rcl's `--ros-args ... [--]` sections, anywhere on the line, are the nodes' (clap never
    // sees them).
    let (own, ros) = crate::ros::params::split_ros_args(&argv);
    let mut command = Cli::command();
    if let Some((sub, exe)) = node {
        command = command.mut_subcommand(sub, |c| c.override_usage(format!("{exe} [OPTIONS]")));
    }
    let cli = match command
        .try_get_matches_from(own)
        .and_then(|m| Cli::from_arg_matches(&m))
    {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let filter = match cli.cmd.is_ros() {
        true => crate::ros::DEFAULT_LOG_FILTER,
        false => "warn",
    };
    // `--log-level` on the command line wins over RUST_LOG (an unreadable one is reported
    // when the node parses its arguments).
    let levels = crate::ros::params::RosArgs::parse(&ros).ok();
    let mut logger = match levels.and_then(|r| r.log_filter(filter)) {
        Some(f) => {
            let mut b = env_logger::Builder::new();
            b.parse_filters(&f);
            b
        }
        None => env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(filter)),
    };
    logger.format(ros_console_line).init();
    match run(cli, &ros) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure(code, msg)) => {
            eprintln!("{}: error: {msg}", node.map_or("navfield", |(_, exe)| exe));
            ExitCode::from(code)
        }
    }
}
