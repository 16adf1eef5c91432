//! The `navfield` command line.

use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::Point2;
use navfield::control::ControllerConfig;
use navfield::critical::{critical_points, CriticalPoint};
use navfield::model::navigation_function::NavigationFunction;
use navfield::ode::Tolerances;
use navfield::sampled::SampledDesign;
use navfield::simulate::{simulate, Mode, Sample, Scenario, SimOptions};
use navfield::sweep::{random_starts, sweep, SweepSummary};
use navfield::world::World;
use navfield::{plot, State};
use serde_json::json;
use std::path::{Path, PathBuf};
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
    Sweep {
        #[command(flatten)]
        common: CommonArgs,
        /// Number of random start poses.
        #[arg(long, default_value_t = 200)]
        starts: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Sweep at each of these rates (Hz, comma-separated) with both sampled designs and once
        /// in continuous time; prints one JSON line per sweep.
        #[arg(long, value_delimiter = ',')]
        rates: Vec<f64>,
        /// With --rates: plot arrivals and median time to goal against the rate (PNG).
        #[arg(long)]
        plot: Option<PathBuf>,
    },
    /// The ROS 2 navigator node: odometry and goal_pose in, cmd_vel out.
    Navigator {
        #[command(flatten)]
        node: NodeArgs,
    },
    /// The ROS 2 simulated robot: cmd_vel in, odom and /tf out.
    SimRobot {
        #[command(flatten)]
        node: NodeArgs,
    },
    /// Publish one goal pose on goal_pose and return once a subscriber has taken it.
    Goal {
        #[arg(allow_hyphen_values = true)]
        x: f64,
        #[arg(allow_hyphen_values = true)]
        y: f64,
        #[arg(allow_hyphen_values = true)]
        theta: f64,
        #[arg(long, default_value = "odom")]
        frame: String,
        #[arg(long, default_value = "")]
        namespace: String,
        /// Seconds to wait for a subscriber.
        #[arg(long, default_value_t = 10.0)]
        timeout: f64,
    },
    /// Follow a navigation over DDS until success, collision, refusal or timeout; JSON summary
    /// last. Exit status 0 only if the navigator succeeded without collision.
    Watch {
        #[arg(long, default_value = "")]
        namespace: String,
        #[arg(long, default_value = "navigator")]
        navigator: String,
        #[arg(long, default_value = "sim_robot")]
        sim_robot: String,
        /// Goal x,y,theta, for the distance shown.
        #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
        goal: Option<State>,
        /// Wall-clock limit, s.
        #[arg(long, default_value_t = 300.0)]
        timeout: f64,
        /// Seconds between progress lines on stderr (0: none).
        #[arg(long, default_value_t = 1.0)]
        progress: f64,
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
        args: navfield::ros::fleet::FleetArgs,
        /// Print the report as JSON (one line) instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Odometry -> cmd_vel latency of a running navigator through DDS: sends a goal, then
    /// odometry alternately at two poses, and times each pose until its command arrives.
    Latency {
        #[arg(long, default_value = "")]
        namespace: String,
        #[arg(long, default_value = "navigator")]
        navigator: String,
        /// The navigator's world (for the default pose and goal).
        #[arg(long, default_value = "config/worlds/case2.yaml")]
        world: PathBuf,
        /// Pose A x,y,theta (default: the world file's start); B is A turned by --turn.
        #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
        pose: Option<State>,
        #[arg(long, default_value_t = 0.05)]
        turn: f64,
        /// Goal x,y,theta (default: the world file's goal).
        #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
        goal: Option<State>,
        #[arg(long, default_value = "odom")]
        frame: String,
        #[arg(long, default_value_t = 1000)]
        samples: usize,
        /// Mean pause between samples, ms (at least 0.6 of it: above the navigator's
        /// shortest time between commands, 15 ms at 50 Hz).
        #[arg(long, default_value_t = 30.0)]
        period_ms: f64,
        /// Seconds to wait for the navigator.
        #[arg(long, default_value_t = 30.0)]
        timeout: f64,
    },
    /// The command (u1, u2) for one pose at the start of a goal, as JSON.
    Control {
        #[command(flatten)]
        common: CommonArgs,
        /// Pose x,y,theta.
        #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
        pose: State,
    },
}

#[derive(Args)]
struct CommonArgs {
    #[arg(long)]
    world: PathBuf,
    /// Goal pose x,y,theta (default: the world file's goal).
    #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
    goal: Option<State>,
    /// Controller parameter file (YAML; see config/controller.yaml).
    #[arg(long)]
    params: Option<PathBuf>,
    /// Turn the saddle escape of Sect. 3.3 off.
    #[arg(long)]
    no_saddle_escape: bool,
    /// Radius τ of the saddle neighbourhoods R_i (eq 52).
    #[arg(long)]
    tau: Option<f64>,
    /// Close the loop at this rate (Hz), holding the command; default continuous (adaptive).
    #[arg(long)]
    rate: Option<f64>,
    /// Sampled design with --rate: `retimed` (default) or `paper` (eq 54 held as it is).
    #[arg(long)]
    sampled_design: Option<String>,
    /// Simulated time limit, s.
    #[arg(long, default_value_t = 400.0)]
    t_max: f64,
    /// Position tolerance of "reached", m.
    #[arg(long, default_value_t = 0.01)]
    xy_tolerance: f64,
    /// Heading tolerance of "reached", rad.
    #[arg(long, default_value_t = 0.01)]
    yaw_tolerance: f64,
}

#[derive(Args)]
struct NodeArgs {
    /// ROS 2 parameter file (`node_name: ros__parameters:`; `/**` matches any node).
    #[arg(long)]
    params_file: Option<PathBuf>,
    /// World file (overrides the parameter world_file).
    #[arg(long)]
    world: Option<PathBuf>,
    /// Namespace of the node and its topics, e.g. robot1.
    #[arg(long, default_value = "")]
    namespace: String,
    /// Node name (default: navigator / sim_robot).
    #[arg(long)]
    node_name: Option<String>,
    /// ROS 2 arguments, last: -p NAME:=VALUE, --params-file FILE, -r __ns:=NS, -r __node:=NAME.
    #[arg(long = "ros-args", num_args = 0.., allow_hyphen_values = true, value_name = "ARG")]
    ros_args: Option<Vec<String>>,
}

/// What a node is started with: the plain options and `--ros-args` together.
struct NodeStart {
    params_file: Option<PathBuf>,
    world: Option<PathBuf>,
    namespace: String,
    node_name: String,
    overrides: Vec<(String, ros2_client::ParameterValue)>,
}

impl NodeArgs {
    fn start(
        self,
        default_name: &str,
        specs: &[navfield::ros::params::ParamSpec],
    ) -> Result<NodeStart, String> {
        let r = navfield::ros::params::RosArgs::parse(self.ros_args.as_deref().unwrap_or(&[]))?;
        let both = |what: &str| format!("{what} given twice: as an option and in --ros-args");
        let params_file = match (self.params_file, r.params_file.clone()) {
            (Some(_), Some(_)) => return Err(both("--params-file")),
            (a, b) => a.or(b),
        };
        let namespace = match (self.namespace.is_empty(), r.namespace.clone()) {
            (false, Some(_)) => return Err(both("the namespace (--namespace, __ns)")),
            (_, Some(ns)) => ns,
            (_, None) => self.namespace,
        };
        let node_name = match (self.node_name, r.node_name.clone()) {
            (Some(_), Some(_)) => return Err(both("the node name (--node-name, __node)")),
            (a, b) => a.or(b).unwrap_or_else(|| default_name.into()),
        };
        Ok(NodeStart {
            params_file,
            world: self.world,
            namespace,
            node_name,
            overrides: r.overrides(specs)?,
        })
    }
}

#[derive(Args)]
struct SimulateArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// Start pose x,y,theta (default: the world file's start).
    #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
    start: Option<State>,
    /// Write the trajectory as CSV.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Plot the run: the path on the world (FILE) and time histories (FILE with `_time`).
    #[arg(long)]
    plot: Option<PathBuf>,
}

fn parse_pose(s: &str) -> Result<State, String> {
    let v: Vec<&str> = s.split(',').map(str::trim).collect();
    if v.len() != 3 {
        return Err(format!("'{s}': expected three numbers x,y,theta"));
    }
    let mut out = [0.0; 3];
    for (k, (name, t)) in ["x", "y", "theta"].iter().zip(&v).enumerate() {
        out[k] = t
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| format!("{name} = '{t}': not a finite number"))?;
    }
    Ok(State::from(out))
}

/// A failure of the command: exit code 2 for bad input, 1 otherwise.
struct Failure(u8, String);

fn bad(msg: impl std::fmt::Display) -> Failure {
    Failure(2, msg.to_string())
}

fn load_world(path: &Path) -> Result<World, Failure> {
    World::from_file(path).map_err(|e| bad(format!("{}: {e}", path.display())))
}

fn goal_of(world: &World, goal: Option<State>) -> Result<State, Failure> {
    goal.or(world.goal)
        .ok_or_else(|| bad("no goal: give --goal X,Y,THETA or a `goal` in the world file"))
}

fn scenario(c: &CommonArgs) -> Result<Scenario, Failure> {
    let world = load_world(&c.world)?;
    let goal = goal_of(&world, c.goal)?;
    let mut cfg = match &c.params {
        Some(p) => ControllerConfig::from_file(p).map_err(bad)?,
        None => ControllerConfig::default(),
    };
    if c.no_saddle_escape {
        cfg.escape.enabled = false;
    }
    if let Some(t) = c.tau {
        cfg.escape.tau = t;
    }
    if let Some(d) = &c.sampled_design {
        cfg.sampled.design = serde_yaml::from_str(d).map_err(|_| {
            bad(format!(
                "--sampled-design = '{d}': expected `retimed` or `paper`"
            ))
        })?;
    }
    cfg.validate().map_err(bad)?;
    for (name, v) in [
        ("--t-max", c.t_max),
        ("--xy-tolerance", c.xy_tolerance),
        ("--yaw-tolerance", c.yaw_tolerance),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(format!("{name} = {v}: must be finite and > 0")));
        }
    }
    if let Some(r) = c.rate {
        if !(r.is_finite() && r > 0.0) {
            return Err(bad(format!("--rate = {r}: must be finite and > 0")));
        }
    }
    Scenario::from_config(world, goal, cfg).map_err(|e| bad(format!("{}: {e}", c.world.display())))
}

fn options(c: &CommonArgs, record: bool) -> SimOptions {
    SimOptions {
        mode: match c.rate {
            Some(rate) => Mode::Sampled { rate },
            None => Mode::Adaptive(Tolerances::default()),
        },
        t_max: c.t_max,
        xy_tolerance: c.xy_tolerance,
        yaw_tolerance: c.yaw_tolerance,
        record_dt: record.then_some(0.01),
    }
}

fn print_json(v: &impl serde::Serialize) {
    println!(
        "{}",
        serde_json::to_string(v).expect("plain data serializes")
    );
}

fn warn_critical(sc: &Scenario) {
    for w in &sc.critical.warnings {
        eprintln!("warning: {w}");
    }
}

fn run(cli: Cli) -> Result<(), Failure> {
    match cli.cmd {
        Cmd::World { world, goal, plot } => {
            let w = load_world(&world)?;
            let g = goal_of(&w, goal)?;
            let nf = NavigationFunction::new(&w, Point2::new(g.x, g.y))
                .map_err(|e| bad(format!("{}: {e}", world.display())))?;
            let report = critical_points(&w, &nf, g.z);
            if let Some(p) = plot {
                plot::world_plot(&p, &w, &nf, &report.points, &[], w.start.as_ref(), &g)
                    .map_err(|e| Failure(1, e.to_string()))?;
            }
            print_json(&json!({
                "world": w.name,
                "goal": [g.x, g.y, g.z],
                "critical_points": report.points,
                "warnings": report.warnings,
            }));
        }
        Cmd::Simulate(a) => {
            let sc = scenario(&a.common)?;
            warn_critical(&sc);
            let start = a.start.or(sc.world.start).ok_or_else(|| {
                bad("no start: give --start X,Y,THETA or a `start` in the world file")
            })?;
            sc.world
                .check_pose("start", &start)
                .map_err(|e| bad(e.to_string()))?;
            let record = a.csv.is_some() || a.plot.is_some();
            let (summary, samples) = simulate(&sc, &start, &options(&a.common, record));
            if let Some(p) = &a.csv {
                write_csv(p, &samples).map_err(|e| Failure(1, format!("{}: {e}", p.display())))?;
            }
            if let Some(p) = &a.plot {
                plot_run(p, &sc, &samples, &start)?;
            }
            print_json(&summary);
        }
        Cmd::Sweep {
            common,
            starts,
            seed,
            rates,
            plot,
        } => {
            let sc = scenario(&common)?;
            warn_critical(&sc);
            let poses = random_starts(&sc, starts, seed);
            let run = |sc: &Scenario, opts: &SimOptions| {
                let bar = ProgressBar::new(poses.len() as u64);
                bar.set_style(
                    ProgressStyle::with_template("{bar:40} {pos}/{len} runs {elapsed}")
                        .expect("valid template"),
                );
                let (summary, _) = sweep(sc, &poses, opts, || bar.inc(1));
                bar.finish_and_clear();
                summary
            };
            if rates.is_empty() {
                if plot.is_some() {
                    return Err(bad("--plot needs --rates"));
                }
                print_json(&run(&sc, &options(&common, false)));
                return Ok(());
            }
            if let Some(r) = rates.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
                return Err(bad(format!("--rates: {r} is not a rate > 0")));
            }
            let pct = |s: &SweepSummary| 100.0 * s.reached as f64 / s.runs.max(1) as f64;
            let median = |s: &SweepSummary| s.median_time_to_goal_s.unwrap_or(f64::NAN);
            let mut opts = options(&common, false);
            opts.mode = Mode::Adaptive(Tolerances::default());
            let cont = run(&sc, &opts);
            print_json(&json!({"mode": "continuous", "summary": cont}));
            let mut series = Vec::new();
            for design in [SampledDesign::Paper, SampledDesign::Retimed] {
                let mut cfg = sc.config();
                cfg.sampled.design = design;
                let sc = sc.with_config(cfg);
                let mut pts = Vec::new();
                for &rate in &rates {
                    opts.mode = Mode::Sampled { rate };
                    let s = run(&sc, &opts);
                    print_json(
                        &json!({"mode": "sampled", "design": design, "rate": rate, "summary": s}),
                    );
                    pts.push((rate, pct(&s), median(&s)));
                }
                let name = match design {
                    SampledDesign::Paper => "eq 54 held (paper)",
                    SampledDesign::Retimed => "retimed (navfield)",
                };
                series.push((name.to_string(), pts));
            }
            if let Some(p) = plot {
                let title = format!(
                    "{}: {} random starts, seed {seed}",
                    sc.world.name,
                    poses.len()
                );
                plot::rate_plot(&p, &title, &series, (pct(&cont), median(&cont)))
                    .map_err(|e| Failure(1, e.to_string()))?;
            }
        }
        Cmd::Navigator { node } => {
            let n = node
                .start("navigator", &navfield::ros::navigator_node::specs())
                .map_err(bad)?;
            let args = navfield::ros::navigator_node::NavigatorArgs {
                params_file: n.params_file,
                world: n.world,
                namespace: n.namespace,
                node_name: n.node_name,
                overrides: n.overrides,
            };
            ros_runtime()?
                .block_on(navfield::ros::navigator_node::run(args))
                .map_err(bad)?;
        }
        Cmd::SimRobot { node } => {
            let n = node
                .start("sim_robot", &navfield::ros::sim_robot_node::specs())
                .map_err(bad)?;
            let args = navfield::ros::sim_robot_node::SimRobotArgs {
                params_file: n.params_file,
                world: n.world,
                namespace: n.namespace,
                node_name: n.node_name,
                overrides: n.overrides,
            };
            ros_runtime()?
                .block_on(navfield::ros::sim_robot_node::run(args))
                .map_err(bad)?;
        }
        Cmd::Goal {
            x,
            y,
            theta,
            frame,
            namespace,
            timeout,
        } => {
            let args = navfield::ros::goal::GoalArgs {
                x,
                y,
                theta,
                frame,
                namespace,
                timeout,
            };
            ros_runtime()?
                .block_on(navfield::ros::goal::run(args))
                .map_err(|e| Failure(1, e))?;
        }
        Cmd::Watch {
            namespace,
            navigator,
            sim_robot,
            goal,
            timeout,
            progress,
            world,
            plot,
        } => {
            let args = navfield::ros::watch::WatchArgs {
                namespace,
                navigator,
                sim_robot,
                goal: goal.map(|g| [g.x, g.y, g.z]),
                timeout,
                progress,
            };
            let r = ros_runtime()?
                .block_on(navfield::ros::watch::run(args))
                .map_err(|e| Failure(1, e))?;
            if let (Some(w), Some(p)) = (world, plot) {
                let w = load_world(&w)?;
                let g = goal
                    .or(w.goal)
                    .ok_or_else(|| bad("--plot needs --goal or a goal in the world file"))?;
                let nf = NavigationFunction::new(&w, Point2::new(g.x, g.y))
                    .map_err(|e| bad(e.to_string()))?;
                let crit = critical_points(&w, &nf, g.z);
                let start = r.path.first().map(|s| State::new(s.x, s.y, s.theta));
                plot::world_plot(&p, &w, &nf, &crit.points, &[&r.path], start.as_ref(), &g)
                    .map_err(|e| Failure(1, e.to_string()))?;
            }
            print_json(&r);
            if !r.succeeded || r.collided {
                return Err(Failure(
                    1,
                    format!("navigation did not succeed: {}", r.final_state),
                ));
            }
        }
        Cmd::Fleet { args, json } => {
            let r = ros_runtime()?
                .block_on(navfield::ros::fleet::run(args))
                .map_err(bad)?;
            if json {
                print_json(&r);
            } else {
                print!("{}", navfield::ros::fleet::human(&r));
            }
            if r.arrived < r.robots {
                return Err(Failure(
                    1,
                    format!(
                        "{} of {} robots did not arrive",
                        r.robots - r.arrived,
                        r.robots
                    ),
                ));
            }
        }
        Cmd::Latency {
            namespace,
            navigator,
            world,
            pose,
            turn,
            goal,
            frame,
            samples,
            period_ms,
            timeout,
        } => {
            let w = load_world(&world)?;
            let pose = pose.or(w.start).ok_or_else(|| {
                bad("no pose: give --pose X,Y,THETA or a `start` in the world file")
            })?;
            w.check_pose("--pose", &pose)
                .map_err(|e| bad(e.to_string()))?;
            let goal = goal_of(&w, goal)?;
            let args = navfield::ros::latency::LatencyArgs {
                namespace,
                navigator,
                samples,
                pose,
                turn,
                goal,
                frame,
                period_ms,
                timeout,
            };
            let r = ros_runtime()?
                .block_on(navfield::ros::latency::run(args))
                .map_err(|e| Failure(1, e))?;
            print_json(&r);
        }
        Cmd::Control { common, pose } => {
            let sc = scenario(&common)?;
            sc.world
                .check_pose("pose", &pose)
                .map_err(|e| bad(e.to_string()))?;
            let (u, v) = sc.command_at(&pose, common.rate);
            print_json(&json!({ "u1": u.x, "u2": u.y, "v": v }));
        }
    }
    Ok(())
}

fn ros_runtime() -> Result<tokio::runtime::Runtime, Failure> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| Failure(1, format!("cannot start the async runtime: {e}")))
}

fn plot_run(p: &Path, sc: &Scenario, samples: &[Sample], start: &State) -> Result<(), Failure> {
    let fail = |e: plot::PlotError| Failure(1, e.to_string());
    let pts: &[CriticalPoint] = &sc.critical.points;
    plot::world_plot(p, &sc.world, &sc.nf, pts, &[samples], Some(start), &sc.goal).map_err(fail)?;
    let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("run");
    let time_path = p.with_file_name(format!("{stem}_time.png"));
    plot::time_plot(&time_path, samples).map_err(fail)
}

fn write_csv(path: &Path, samples: &[Sample]) -> std::io::Result<()> {
    use std::io::Write;
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(f, "t,x,y,theta,u1,u2,v_tilde,theta_d,step")?;
    for s in samples {
        writeln!(
            f,
            "{},{},{},{},{},{},{},{},{}",
            s.t, s.x, s.y, s.theta, s.u1, s.u2, s.v_tilde, s.theta_d, s.step
        )?;
    }
    f.flush()
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let ros = matches!(
        cli.cmd,
        Cmd::Navigator { .. }
            | Cmd::SimRobot { .. }
            | Cmd::Goal { .. }
            | Cmd::Watch { .. }
            | Cmd::Fleet { .. }
            | Cmd::Latency { .. }
    );
    let filter = if ros {
        navfield::ros::DEFAULT_LOG_FILTER
    } else {
        "warn"
    };
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or(filter)).init();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure(code, msg)) => {
            eprintln!("navfield: error: {msg}");
            ExitCode::from(code)
        }
    }
}
