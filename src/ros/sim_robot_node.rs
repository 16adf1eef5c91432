//! `sim_robot`: a simulated differential-drive robot as a ROS 2 node.
//!
//! The node wraps [`SimRobot`] (the pure logic: speed limits, command timeout, exact arcs,
//! contact with the obstacles of a world file) and translates messages and time:
//!
//! | direction | name | type | QoS |
//! |---|---|---|---|
//! | in | `cmd_vel` | `geometry_msgs/Twist` (`TwistStamped` with `stamped_cmd_vel`) | best effort, depth 1 (matches any publisher) |
//! | in | `initialpose` | `geometry_msgs/PoseWithCovarianceStamped` | reliable, depth 5 |
//! | out | `odom` | `nav_msgs/Odometry` | reliable, depth 10 |
//! | out | `/tf` | `tf2_msgs/TFMessage` (`odom_frame` -> `base_frame`) | reliable, depth 100 |
//! | out | `~/collision` | `std_msgs/Bool` | reliable, transient local (latched) |
//! | out | `/clock` | `rosgraph_msgs/Clock` (with `publish_clock`) | reliable, depth 10 |
//! | service | `~/reset` | `std_srvs/Empty` | |
//!
//! Only `linear.x` and `angular.z` of a twist are used; the header of a `TwistStamped` is
//! not looked at (a command counts from when it arrives). `initialpose` is taken as a pose
//! in `odom_frame` (its `header.frame_id` is not transformed), and so is `initial_pose`.
//!
//! # Time
//!
//! The sim robot always runs on its own clock; the built-in parameter `use_sim_time` is
//! accepted but changes nothing here.
//!
//! - Without `publish_clock`, ROS time is the wall clock. A tick every
//!   max(1 ms, 1/`physics_rate`) integrates the time that actually elapsed since the last
//!   one, in substeps of at most 1/`physics_rate`, so a late tick loses nothing.
//! - With `publish_clock`, the node owns simulated time, starting at 0: each wall tick of
//!   max(1 ms, 1/(`physics_rate` * `speed_factor`)) advances it by tick * `speed_factor`
//!   and publishes `/clock`. A stalled process pauses simulated time rather than jumping it
//!   forward. Command timeouts then count in simulated time.
//!
//! Substeps are also split where odometry is due (every 1/`odom_rate` of ROS time, on a
//! grid from the start) and where a held command times out, and each one holds the command
//! in force at its midpoint, so the pose follows the closed-form arcs of the commands
//! exactly, and odometry stamps fall on the grid. In wall time odometry is published when
//! the next physics tick reaches its stamp (at most one tick late); after a stall only the
//! latest due sample is sent.

use crate::model::world::{World, WorldError};
use crate::ros::msg::builtin_interfaces::Time;
use crate::ros::msg::geometry_msgs::{
    Pose, PoseWithCovariance, PoseWithCovarianceStamped, Quaternion, Transform, TransformStamped,
    Twist, TwistStamped, TwistWithCovariance, Vector3,
};
use crate::ros::msg::nav_msgs::Odometry;
use crate::ros::msg::rosgraph_msgs::Clock;
use crate::ros::msg::std_msgs::{Bool, Header};
use crate::ros::msg::std_srvs::{Empty, EmptyResponse};
use crate::ros::msg::tf2_msgs::TFMessage;
use crate::ros::msg::RosServiceType;
use crate::ros::params::{self, ParamExt, ParamSpec};
use crate::ros::{
    best_effort, context, latched, namespace, private_topic, publisher, relative_name, reliable,
    report, shutdown_signal, subscription, RosClock,
};
use crate::sim::robot::{Contact, RobotParams, SimRobot};
use crate::State;
use futures::StreamExt;
use log::Level;
use nalgebra::Vector2;
use ros2_client::{
    Context, Node, NodeName, NodeOptions, ParameterValue, Publisher, ServiceMapping,
};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};
use tokio::time::MissedTickBehavior;

/// A frame id: not empty, no whitespace, no leading `/` (tf2 refuses those).
fn frame_id(v: &ParameterValue) -> Result<(), String> {
    match v {
        ParameterValue::String(s) if s.is_empty() => Err("must not be empty".into()),
        ParameterValue::String(s) if s.starts_with('/') => {
            Err("must not start with '/' (tf2 frame ids have no leading slash)".into())
        }
        ParameterValue::String(s) if s.chars().any(char::is_whitespace) => {
            Err("must not contain whitespace".into())
        }
        _ => Ok(()),
    }
}

/// `[]` or `[x, y, yaw]`, all finite.
fn pose_or_empty(v: &ParameterValue) -> Result<(), String> {
    match v {
        ParameterValue::DoubleArray(a) if a.is_empty() => Ok(()),
        ParameterValue::DoubleArray(a) if a.len() == 3 && a.iter().all(|x| x.is_finite()) => Ok(()),
        _ => Err("must be [] or [x, y, yaw] with 3 finite values (m, m, rad)".into()),
    }
}

/// The parameters of `sim_robot`.
pub fn specs() -> Vec<ParamSpec> {
    use ParameterValue as P;
    vec![
        ParamSpec {
            name: "world_file",
            default: P::String(String::new()),
            description: "World YAML file (see config/worlds/); its obstacles stop the robot on contact and its `start` is the default initial pose. Empty: no obstacles. The --world option overrides it.",
            read_only: true,
            check: params::any,
        },
        ParamSpec {
            name: "physics_rate",
            default: P::Double(200.0),
            description: "Physics substeps per second of ROS time (Hz); also the tick rate in wall time.",
            read_only: true,
            check: params::positive,
        },
        ParamSpec {
            name: "odom_rate",
            default: P::Double(50.0),
            description: "Odometry (and TF) messages per second of ROS time (Hz); at most physics_rate.",
            read_only: true,
            check: params::positive,
        },
        ParamSpec {
            name: "max_linear_speed",
            default: P::Double(2.0),
            description: "|linear.x| limit of cmd_vel (m/s); faster commands are clamped.",
            read_only: false,
            check: params::positive,
        },
        ParamSpec {
            name: "max_angular_speed",
            default: P::Double(4.0),
            description: "|angular.z| limit of cmd_vel (rad/s); faster commands are clamped.",
            read_only: false,
            check: params::positive,
        },
        ParamSpec {
            name: "cmd_vel_timeout",
            default: P::Double(1.0),
            description: "The robot stops when no cmd_vel has arrived for this long (s of ROS time).",
            read_only: false,
            check: params::positive,
        },
        ParamSpec {
            name: "stamped_cmd_vel",
            default: P::Boolean(false),
            description: "Subscribe cmd_vel as geometry_msgs/TwistStamped (Nav2 from Kilted) instead of geometry_msgs/Twist.",
            read_only: true,
            check: params::any,
        },
        ParamSpec {
            name: "initial_pose",
            default: P::DoubleArray(vec![]),
            description: "Start pose [x, y, yaw] (m, m, rad) in odom_frame, also where ~/reset returns to; [] = the world file's start, else [0, 0, 0]. Changing it moves the robot only at the next reset.",
            read_only: false,
            check: pose_or_empty,
        },
        ParamSpec {
            name: "odom_frame",
            default: P::String("odom".into()),
            description: "header.frame_id of odom and the parent frame of the TF.",
            read_only: false,
            check: frame_id,
        },
        ParamSpec {
            name: "base_frame",
            default: P::String("base_link".into()),
            description: "child_frame_id of odom and the child frame of the TF.",
            read_only: false,
            check: frame_id,
        },
        ParamSpec {
            name: "publish_tf",
            default: P::Boolean(true),
            description: "Publish odom_frame -> base_frame on /tf with each odometry message.",
            read_only: false,
            check: params::any,
        },
        ParamSpec {
            name: "publish_clock",
            default: P::Boolean(false),
            description: "Own a simulated time starting at 0 and publish it on /clock (rosgraph_msgs/Clock); other nodes then need use_sim_time. The sim robot itself ignores use_sim_time.",
            read_only: true,
            check: params::any,
        },
        ParamSpec {
            name: "speed_factor",
            default: P::Double(1.0),
            description: "With publish_clock: simulated seconds per wall-clock second (> 0).",
            read_only: true,
            check: params::positive,
        },
    ]
}

/// How `sim_robot` is started.
#[derive(Debug, Clone)]
pub struct SimRobotArgs {
    /// A ROS 2 parameter file (`/**:` / `<node>:` then `ros__parameters:`).
    pub params_file: Option<PathBuf>,
    /// A world file; overrides the parameter `world_file`.
    pub world: Option<PathBuf>,
    /// The node's namespace (`""` = `/`).
    pub namespace: String,
    /// The node's name.
    pub node_name: String,
    /// Parameter values that override the file's and `--world` (as `-p name:=value` would).
    pub overrides: Vec<(String, ParameterValue)>,
}

impl Default for SimRobotArgs {
    fn default() -> Self {
        SimRobotArgs {
            params_file: None,
            world: None,
            namespace: String::new(),
            node_name: "sim_robot".into(),
            overrides: Vec::new(),
        }
    }
}

const NS: i64 = 1_000_000_000;

fn secs(ns: i64) -> f64 {
    ns as f64 * 1e-9
}

fn nanos(s: f64) -> i64 {
    (s * 1e9).round() as i64
}

/// A parameter value for a log line (arrays as `[1, 2, 0.5]`).
fn show_value(v: &ParameterValue) -> String {
    match v {
        ParameterValue::DoubleArray(a) => {
            format!(
                "[{}]",
                a.iter()
                    .map(|x| x.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
        other => params::show(other),
    }
}

fn show_pose(z: &State) -> String {
    format!("(x {:.3} m, y {:.3} m, yaw {:.3} rad)", z.x, z.y, z.z)
}

/// What the physics asks the node to publish.
#[derive(Debug, Clone, PartialEq)]
enum Event {
    /// Odometry due at `t` (ns since the origin).
    Odom {
        t: i64,
        pose: State,
        velocity: Vector2<f64>,
    },
    /// The robot touched an obstacle in the substep starting at `t`.
    Contact { t: i64, contact: Contact },
}

/// The robot on a time axis of integer nanoseconds since the node's origin.
#[derive(Debug, Clone)]
struct Physics {
    robot: SimRobot,
    /// Integrated up to here (ns since the origin).
    t: i64,
    /// Longest substep (ns).
    h: i64,
    odom_rate: f64,
    /// Index of the next odometry sample on the grid k / odom_rate.
    odom_k: i64,
    /// Send only the latest of several odometry samples that fall into one advance.
    skip_stale_odom: bool,
    /// Arrival time (ns) and raw value of the command in force, for its timeout and re-clamping.
    cmd: Option<(i64, f64, f64)>,
}

impl Physics {
    fn new(robot: SimRobot, physics_rate: f64, odom_rate: f64, skip_stale_odom: bool) -> Self {
        Physics {
            robot,
            t: 0,
            h: nanos(1.0 / physics_rate).max(1),
            odom_rate,
            odom_k: 0,
            skip_stale_odom,
            cmd: None,
        }
    }

    fn odom_time(&self, k: i64) -> i64 {
        (k as f64 * NS as f64 / self.odom_rate).round() as i64
    }

    /// Integrates up to `to` (ns since the origin; earlier values do nothing).
    fn advance(&mut self, to: i64, out: &mut Vec<Event>) {
        if self.skip_stale_odom && to > self.t {
            // The last grid index at or before `to`.
            let mut last = (secs(to) * self.odom_rate).floor() as i64;
            while self.odom_time(last) > to {
                last -= 1;
            }
            while self.odom_time(last + 1) <= to {
                last += 1;
            }
            self.odom_k = self.odom_k.max(last);
        }
        loop {
            if self.odom_time(self.odom_k) == self.t {
                out.push(Event::Odom {
                    t: self.t,
                    pose: self.robot.pose(),
                    velocity: self.robot.velocity(secs(self.t)),
                });
                self.odom_k += 1;
            }
            if self.t >= to {
                break;
            }
            let mut end = (self.t + self.h).min(to).min(self.odom_time(self.odom_k));
            if let Some((at, _, _)) = self.cmd {
                let expiry = at + nanos(self.robot.params.cmd_vel_timeout);
                if expiry > self.t {
                    end = end.min(expiry);
                }
            }
            let dt = end - self.t;
            // The command in force at the substep's midpoint holds for all of it: with the
            // substeps split at arrivals and timeouts, that is the exact piecewise arc.
            let mid = secs(self.t) + 0.5 * secs(dt);
            if let Some(contact) = self.robot.step(mid, secs(dt)) {
                out.push(Event::Contact { t: self.t, contact });
            }
            self.t = end;
        }
    }

    /// Takes a command now (at `self.t`; advance first).
    fn command(&mut self, v: f64, w: f64) -> Result<(), String> {
        self.robot.command(secs(self.t), v, w)?;
        self.cmd = Some((self.t, v, w));
        Ok(())
    }

    /// New speed limits; the command in force is clamped again.
    fn set_limits(&mut self, max_linear: f64, max_angular: f64) {
        self.robot.params.max_linear_speed = max_linear;
        self.robot.params.max_angular_speed = max_angular;
        if let Some((at, v, w)) = self.cmd {
            let _ = self.robot.command(secs(at), v, w);
        }
    }

    fn teleport(&mut self, pose: State) {
        self.robot.teleport(pose);
        self.cmd = None;
    }
}

/// The obstacle the robot would touch at `pose`, by SimRobot's own footprint test (which
/// is private): a probe moves it 1e-12 m.
fn touching_at(proto: &SimRobot, pose: State) -> Option<String> {
    let mut probe = proto.clone();
    probe.params = RobotParams::default();
    probe.teleport(pose);
    probe.command(0.0, 1e-9, 0.0).ok()?;
    probe.step(0.0, 1e-3).map(|c| c.obstacle)
}

/// Checks a pose the robot is to be put at.
fn check_placement(proto: &SimRobot, what: &str, z: &State) -> Result<(), String> {
    if !(z.x.is_finite() && z.y.is_finite() && z.z.is_finite()) {
        return Err(format!("{what} {} is not finite", show_pose(z)));
    }
    match touching_at(proto, *z) {
        Some(o) => Err(format!("{what} {} touches obstacle '{o}'", show_pose(z))),
        None => Ok(()),
    }
}

/// Limits repeated warnings to one per `every`, counting the ones left out.
struct Throttle {
    every: Duration,
    last: Option<Instant>,
    suppressed: u64,
}

impl Throttle {
    fn new(every: Duration) -> Self {
        Throttle {
            every,
            last: None,
            suppressed: 0,
        }
    }

    /// `Some(number suppressed since the last one)` when a warning may go out.
    fn ready(&mut self) -> Option<u64> {
        let now = Instant::now();
        if self
            .last
            .is_none_or(|l| now.duration_since(l) >= self.every)
        {
            self.last = Some(now);
            Some(std::mem::take(&mut self.suppressed))
        } else {
            self.suppressed += 1;
            None
        }
    }
}

/// Where ROS time comes from.
enum Timebase {
    /// ROS time = wall clock; `origin` is the wall time (ns since the epoch) of t = 0.
    Wall { clock: RosClock, origin: i64 },
    /// Simulated time from 0, advancing `per_tick` ns each wall tick.
    Sim { per_tick: i64 },
}

impl Timebase {
    fn stamp(&self, t: i64) -> Time {
        match self {
            Timebase::Wall { origin, .. } => Time::from_nanos(origin + t),
            Timebase::Sim { .. } => Time::from_nanos(t),
        }
    }
}

fn wall_ns(clock: &RosClock) -> i64 {
    clock.stamp().to_nanos()
}

/// Frames and switches that may change at run time.
struct Output {
    odom_frame: String,
    base_frame: String,
    publish_tf: bool,
    collided: bool,
}

struct Pubs {
    odom: Publisher<Odometry>,
    tf: Publisher<TFMessage>,
    collision: Publisher<Bool>,
    clock: Option<Publisher<Clock>>,
}

impl Pubs {
    fn odom(&self, out: &Output, stamp: Time, pose: &State, u: &Vector2<f64>) {
        let msg = Odometry {
            header: Header::new(stamp, out.odom_frame.clone()),
            child_frame_id: out.base_frame.clone(),
            pose: PoseWithCovariance {
                pose: Pose::planar(pose.x, pose.y, pose.z),
                covariance: [0.0; 36],
            },
            twist: TwistWithCovariance {
                twist: Twist::planar(u.x, u.y),
                covariance: [0.0; 36],
            },
        };
        if let Err(e) = self.odom.publish(msg) {
            log::warn!("odom: publish failed: {e:?}");
        }
        if out.publish_tf {
            let tf = TFMessage {
                transforms: vec![TransformStamped {
                    header: Header::new(stamp, out.odom_frame.clone()),
                    child_frame_id: out.base_frame.clone(),
                    transform: Transform {
                        translation: Vector3::new(pose.x, pose.y, 0.0),
                        rotation: Quaternion::from_yaw(pose.z),
                    },
                }],
            };
            if let Err(e) = self.tf.publish(tf) {
                log::warn!("/tf: publish failed: {e:?}");
            }
        }
    }

    fn collision(&self, data: bool) {
        if let Err(e) = self.collision.publish(Bool { data }) {
            log::warn!("collision: publish failed: {e:?}");
        }
    }

    fn clock(&self, stamp: Time) {
        if let Some(c) = &self.clock {
            if let Err(e) = c.publish(Clock { clock: stamp }) {
                log::warn!("/clock: publish failed: {e:?}");
            }
        }
    }
}

/// Publishes what the physics produced.
fn publish_events(
    node: &Node,
    pubs: &Pubs,
    out: &mut Output,
    tb: &Timebase,
    events: &mut Vec<Event>,
) {
    for e in events.drain(..) {
        match e {
            Event::Odom { t, pose, velocity } => pubs.odom(out, tb.stamp(t), &pose, &velocity),
            Event::Contact { contact, .. } => {
                report(
                    node,
                    Level::Warn,
                    &format!(
                        "contact with obstacle '{}' at {}: the robot stopped there; publish initialpose or call ~/reset to move it",
                        contact.obstacle,
                        show_pose(&contact.pose)
                    ),
                );
                if !out.collided {
                    out.collided = true;
                    pubs.collision(true);
                }
            }
        }
    }
}

/// The pose `initial_pose` stands for.
fn initial_pose_of(v: &ParameterValue, world: Option<&World>) -> State {
    let a = v.f64s();
    if a.len() == 3 {
        State::new(a[0], a[1], a[2])
    } else {
        world.and_then(|w| w.start).unwrap_or_else(State::zeros)
    }
}

fn world_error(path: &str, e: WorldError) -> String {
    match e {
        WorldError::Io { .. } => e.to_string(),
        e => format!("world file {path}: {e}"),
    }
}

/// A sim robot configured from its arguments (parameter file, world, start), not yet on DDS.
pub struct SimRobotSetup {
    specs: Vec<ParamSpec>,
    ns: String,
    node_name: NodeName,
    base_name: String,
    fqn: String,
    values: Vec<(String, ParameterValue)>,
    physics_rate: f64,
    odom_rate: f64,
    publish_clock: bool,
    speed_factor: f64,
    stamped: bool,
    world_file: String,
    world: Option<World>,
    start: State,
    robot: SimRobot,
    started: Arc<AtomicBool>,
    rx: mpsc::Receiver<(String, ParameterValue)>,
    options: NodeOptions,
    use_sim_time: Option<ParameterValue>,
}

/// Reads the parameter file, applies `--world` and the overrides, loads the world and checks
/// the start: every check that needs no DDS, so bad input is reported before a participant starts.
pub fn configure(args: &SimRobotArgs) -> Result<SimRobotSetup, String> {
    let specs = specs();
    let ns = namespace(&args.namespace)?;
    let node_name = NodeName::new(&ns, &args.node_name)
        .map_err(|e| format!("node name '{}': {e:?}", args.node_name))?;
    let fqn = node_name.fully_qualified_name();

    // Parameter values: defaults, then the file, then --world.
    let mut values = match &args.params_file {
        Some(p) => params::load_file(p, &fqn, &specs)?,
        None => Vec::new(),
    };
    if let Some(w) = &args.world {
        values.retain(|(n, _)| n != "world_file");
        values.push((
            "world_file".into(),
            ParameterValue::String(w.display().to_string()),
        ));
    }
    params::apply_overrides(&mut values, &args.overrides, &specs)?;
    let value = |name: &str| params::value_of(&specs, &values, name);

    let physics_rate = value("physics_rate").f64();
    let odom_rate = value("odom_rate").f64();
    if odom_rate > physics_rate {
        return Err(format!(
            "parameter odom_rate = {odom_rate} is above physics_rate = {physics_rate}: odometry cannot come faster than the physics"
        ));
    }
    let publish_clock = value("publish_clock").bool();
    let speed_factor = value("speed_factor").f64();
    let stamped = value("stamped_cmd_vel").bool();

    let world_file = value("world_file").string();
    let world = if world_file.is_empty() {
        None
    } else {
        Some(
            World::from_file(std::path::Path::new(&world_file))
                .map_err(|e| world_error(&world_file, e))?,
        )
    };

    let robot_params = RobotParams {
        max_linear_speed: value("max_linear_speed").f64(),
        max_angular_speed: value("max_angular_speed").f64(),
        cmd_vel_timeout: value("cmd_vel_timeout").f64(),
    };
    let start = initial_pose_of(&value("initial_pose"), world.as_ref());
    let robot = SimRobot::new(robot_params, start, world.as_ref());
    check_placement(&robot, "initial pose", &start).map_err(|e| {
        if value("initial_pose").f64s().is_empty() {
            format!("the world file's start: {e}")
        } else {
            format!("parameter initial_pose: {e}")
        }
    })?;

    // Parameter callbacks: run in ros2-client's spinner task, also for the declared values
    // at node creation (`started` is false then).
    let started = Arc::new(AtomicBool::new(false));
    let (tx, rx) = mpsc::channel::<(String, ParameterValue)>();
    let validator = {
        let specs = specs.clone();
        let started = started.clone();
        let proto = robot.clone();
        let world_start = world.as_ref().and_then(|w| w.start);
        move |name: &str, v: &ParameterValue| -> Result<(), String> {
            let Some(spec) = specs.iter().find(|s| s.name == name) else {
                return Ok(());
            };
            if spec.read_only && started.load(Ordering::SeqCst) {
                return Err(format!(
                    "parameter {name} is read-only: restart the node to change it"
                ));
            }
            let v = params::validate(spec, v)?;
            if name == "initial_pose" {
                let a = v.f64s();
                let z = if a.len() == 3 {
                    State::new(a[0], a[1], a[2])
                } else {
                    world_start.unwrap_or_else(State::zeros)
                };
                check_placement(&proto, "initial_pose", &z)?;
            }
            Ok(())
        }
    };
    let set_action = {
        let started = started.clone();
        move |name: &str, v: &ParameterValue| -> Result<(), String> {
            if started.load(Ordering::SeqCst) {
                // The loop may be gone at shutdown; nothing to do then.
                let _ = tx.send((name.to_string(), v.clone()));
            }
            Ok(())
        }
    };
    let mut options = NodeOptions::new()
        .enable_rosout(true)
        .start_parameter_services(true)
        .parameter_validator(Box::new(validator))
        .parameter_set_action(Box::new(set_action));
    for s in &specs {
        options = options.declare_parameter(s.name, value(s.name));
    }
    let use_sim_time = values
        .iter()
        .find(|(n, _)| n == "use_sim_time")
        .map(|(_, v)| v.clone());
    if let Some(v) = &use_sim_time {
        options = options.declare_parameter("use_sim_time", v.clone());
    }

    Ok(SimRobotSetup {
        specs,
        ns,
        node_name,
        base_name: args.node_name.clone(),
        fqn,
        values,
        physics_rate,
        odom_rate,
        publish_clock,
        speed_factor,
        stamped,
        world_file,
        world,
        start,
        robot,
        started,
        rx,
        options,
        use_sim_time,
    })
}

/// Runs the `sim_robot` node until Ctrl-C / SIGTERM.
pub async fn run(args: SimRobotArgs) -> Result<(), String> {
    let setup = configure(&args)?;
    let ctx = context()?;
    serve(setup, ctx, shutdown_signal()).await
}

/// Runs a configured sim robot as a node of `ctx` until `shutdown` resolves.
pub async fn serve(
    setup: SimRobotSetup,
    ctx: Context,
    shutdown: impl std::future::Future<Output = ()>,
) -> Result<(), String> {
    let SimRobotSetup {
        specs,
        ns,
        node_name,
        base_name,
        fqn,
        values,
        physics_rate,
        odom_rate,
        publish_clock,
        speed_factor,
        stamped,
        world_file,
        world,
        start,
        robot,
        started,
        rx,
        options,
        use_sim_time,
    } = setup;
    let value = |name: &str| params::value_of(&specs, &values, name);
    let mut node = ctx
        .new_node(node_name, options)
        .map_err(|e| format!("cannot create node {fqn}: {e}"))?;
    started.store(true, Ordering::SeqCst);

    // Topics and the service.
    let twist_sub = if stamped {
        None
    } else {
        Some(subscription::<Twist>(
            &mut node,
            &relative_name(&ns, "cmd_vel")?,
            best_effort(1),
        )?)
    };
    let stamped_sub = if stamped {
        Some(subscription::<TwistStamped>(
            &mut node,
            &relative_name(&ns, "cmd_vel")?,
            best_effort(1),
        )?)
    } else {
        None
    };
    let pose_sub = subscription::<PoseWithCovarianceStamped>(
        &mut node,
        &relative_name(&ns, "initialpose")?,
        reliable(5),
    )?;
    let pubs = Pubs {
        odom: publisher::<Odometry>(&mut node, &relative_name(&ns, "odom")?, reliable(10))?,
        tf: publisher::<TFMessage>(&mut node, &relative_name("/", "tf")?, reliable(100))?,
        collision: publisher::<Bool>(
            &mut node,
            &private_topic(&ns, &base_name, "collision"),
            latched(),
        )?,
        clock: if publish_clock {
            Some(publisher::<Clock>(
                &mut node,
                &relative_name("/", "clock")?,
                reliable(10),
            )?)
        } else {
            None
        },
    };
    let reset_name = private_topic(&ns, &base_name, "reset");
    let reset_server = node
        .create_server::<<Empty as RosServiceType>::Request, <Empty as RosServiceType>::Response>(
            ServiceMapping::Enhanced,
            &reset_name,
            &Empty::type_name(),
            reliable(10),
            reliable(10),
        )
        .map_err(|e| format!("service {reset_name}: {e:?}"))?;

    let spinner = node
        .spinner()
        .map_err(|e| format!("cannot start the node's spinner: {e:?}"))?;
    let spin_task = tokio::spawn(spinner.spin());

    let mut cmd_stream = match (&twist_sub, &stamped_sub) {
        (Some(s), _) => s
            .async_stream()
            .map(|r| r.map(|(m, _)| m).map_err(|e| format!("{e:?}")))
            .boxed(),
        (_, Some(s)) => s
            .async_stream()
            .map(|r| r.map(|(m, _)| m.twist).map_err(|e| format!("{e:?}")))
            .boxed(),
        (None, None) => unreachable!("one cmd_vel subscription exists"),
    };
    let mut pose_stream = std::pin::pin!(pose_sub.async_stream());
    let mut reset_stream = std::pin::pin!(reset_server.receive_request_stream());

    // Time.
    let (timebase, tick_period, skip_stale_odom) = if publish_clock {
        let tick = (1.0 / (physics_rate * speed_factor)).max(1e-3);
        (
            Timebase::Sim {
                per_tick: nanos(tick * speed_factor).max(1),
            },
            tick,
            false,
        )
    } else {
        let clock = RosClock::wall();
        let origin = wall_ns(&clock);
        (
            Timebase::Wall { clock, origin },
            (1.0 / physics_rate).max(1e-3),
            true,
        )
    };
    let mut tick = tokio::time::interval(Duration::from_secs_f64(tick_period));
    // Wall time: each tick integrates the time that really elapsed, so a missed tick loses
    // nothing; Skip keeps the ticks on their grid. Sim time: each tick adds a fixed amount,
    // so after a stall Delay lets sim time resume at its pace instead of bursting ahead.
    tick.set_missed_tick_behavior(if publish_clock {
        MissedTickBehavior::Delay
    } else {
        MissedTickBehavior::Skip
    });
    tick.tick().await; // the first tick is immediate

    let mut phys = Physics::new(robot, physics_rate, odom_rate, skip_stale_odom);
    let mut out = Output {
        odom_frame: value("odom_frame").string(),
        base_frame: value("base_frame").string(),
        publish_tf: value("publish_tf").bool(),
        collided: false,
    };
    let mut initial_pose = value("initial_pose");
    let mut events = Vec::new();
    let mut nan_warn = Throttle::new(Duration::from_secs(2));

    pubs.collision(false);
    pubs.clock(timebase.stamp(0));
    phys.advance(0, &mut events);
    publish_events(&node, &pubs, &mut out, &timebase, &mut events);

    report(
        &node,
        Level::Info,
        &format!(
            "simulating at {} in {}; physics {physics_rate} Hz, odom {odom_rate} Hz; cmd_vel as {}; {}",
            show_pose(&start),
            match &world {
                Some(w) => format!("world '{}' ({world_file})", w.name),
                None => "free space (no world file)".into(),
            },
            if stamped { "TwistStamped" } else { "Twist" },
            if publish_clock {
                format!("own simulated time on /clock at {speed_factor}x")
            } else {
                "ROS time = wall clock".into()
            },
        ),
    );
    if !publish_clock && speed_factor != 1.0 {
        report(
            &node,
            Level::Warn,
            "speed_factor applies only with publish_clock; running in wall time",
        );
    }
    if use_sim_time.as_ref().is_some_and(|v| v.bool()) {
        report(
            &node,
            Level::Warn,
            "use_sim_time is true, but the sim robot always runs on its own clock (the wall clock, or the /clock it publishes with publish_clock)",
        );
    }

    // ROS time now, in ns since the origin, never before what is integrated.
    let now = |phys: &Physics, tb: &Timebase| match tb {
        Timebase::Wall { clock, origin } => (wall_ns(clock) - origin).max(phys.t),
        Timebase::Sim { .. } => phys.t,
    };

    // Brings the physics up to now and publishes what happened, then moves the robot to `z`
    // (initialpose, ~/reset), clearing a contact.
    let teleport = |phys: &mut Physics, out: &mut Output, events: &mut Vec<Event>, z: State| {
        let t = now(phys, &timebase);
        phys.advance(t, events);
        publish_events(&node, &pubs, out, &timebase, events);
        phys.teleport(z);
        if out.collided {
            out.collided = false;
            pubs.collision(false);
        }
    };

    let mut shutdown = std::pin::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,

            _ = tick.tick() => {
                // Parameter changes (validated already).
                while let Ok((name, v)) = rx.try_recv() {
                    match name.as_str() {
                        "max_linear_speed" => {
                            let w = phys.robot.params.max_angular_speed;
                            phys.set_limits(v.f64(), w);
                        }
                        "max_angular_speed" => {
                            let l = phys.robot.params.max_linear_speed;
                            phys.set_limits(l, v.f64());
                        }
                        "cmd_vel_timeout" => phys.robot.params.cmd_vel_timeout = v.f64(),
                        "odom_frame" => out.odom_frame = v.string(),
                        "base_frame" => out.base_frame = v.string(),
                        "publish_tf" => out.publish_tf = v.bool(),
                        "initial_pose" => initial_pose = v.clone(),
                        _ => continue,
                    }
                    report(&node, Level::Info, &format!("parameter {name} = {}", show_value(&v)));
                }
                let to = match &timebase {
                    Timebase::Wall { .. } => now(&phys, &timebase),
                    Timebase::Sim { per_tick } => phys.t + per_tick,
                };
                phys.advance(to, &mut events);
                pubs.clock(timebase.stamp(phys.t));
                publish_events(&node, &pubs, &mut out, &timebase, &mut events);
            }

            Some(m) = cmd_stream.next() => match m {
                Ok(tw) => {
                    let t = now(&phys, &timebase);
                    phys.advance(t, &mut events);
                    publish_events(&node, &pubs, &mut out, &timebase, &mut events);
                    if let Err(e) = phys.command(tw.linear.x, tw.angular.z) {
                        if let Some(n) = nan_warn.ready() {
                            let more = if n > 0 { format!(" ({n} more since the last warning)") } else { String::new() };
                            report(&node, Level::Warn, &format!("{e}{more}; the command in force stays"));
                        }
                    }
                }
                Err(e) => log::warn!("cmd_vel: {e}"),
            },

            Some(m) = pose_stream.next() => match m {
                Ok((p, _)) => {
                    let pose = &p.pose.pose;
                    let z = State::new(pose.position.x, pose.position.y, pose.orientation.yaw());
                    let frame = &p.header.frame_id;
                    let frame_note = if !frame.is_empty() && *frame != out.odom_frame {
                        format!(" (given in '{frame}', taken as '{}')", out.odom_frame)
                    } else {
                        String::new()
                    };
                    match check_placement(&phys.robot, "initialpose", &z) {
                        Ok(()) => {
                            teleport(&mut phys, &mut out, &mut events, z);
                            report(&node, Level::Info, &format!("initialpose: teleported to {}{frame_note}", show_pose(&z)));
                        }
                        Err(e) => report(&node, Level::Warn, &format!("{e}{frame_note}: refused")),
                    }
                }
                Err(e) => log::warn!("initialpose: {e:?}"),
            },

            Some(r) = reset_stream.next() => match r {
                Ok((id, _)) => {
                    let z = initial_pose_of(&initial_pose, world.as_ref());
                    teleport(&mut phys, &mut out, &mut events, z);
                    report(&node, Level::Info, &format!("~/reset: back at the initial pose {}", show_pose(&z)));
                    if let Err(e) = reset_server.async_send_response(id, EmptyResponse::default()).await {
                        log::warn!("~/reset: cannot send the response: {e:?}");
                    }
                }
                Err(e) => log::warn!("~/reset: {e:?}"),
            },
        }
    }

    let t = now(&phys, &timebase);
    phys.advance(t, &mut events);
    publish_events(&node, &pubs, &mut out, &timebase, &mut events);
    report(
        &node,
        Level::Info,
        &format!(
            "shutting down at {} after {:.3} s of ROS time",
            show_pose(&phys.robot.pose()),
            secs(phys.t)
        ),
    );
    // Dropping the node stops its spinner. (`Node::stop_spinner` would too, but then the
    // node's `Drop` logs an error when it signals the finished spinner once more.)
    drop(node);
    let _ = tokio::time::timeout(Duration::from_secs(1), spin_task).await;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::unicycle::arc;

    fn phys(physics_rate: f64, odom_rate: f64, skip: bool) -> Physics {
        Physics::new(
            SimRobot::new(RobotParams::default(), State::zeros(), None),
            physics_rate,
            odom_rate,
            skip,
        )
    }

    #[test]
    fn specs_defaults_pass_their_own_checks() {
        for s in specs() {
            assert!(params::validate(&s, &s.default).is_ok(), "{}", s.name);
            assert!(!s.description.is_empty(), "{}", s.name);
        }
        let s = specs();
        let ip = s.iter().find(|s| s.name == "initial_pose").unwrap();
        assert!(params::validate(ip, &ParameterValue::IntegerArray(vec![1, 2, 3])).is_ok());
        assert!(params::validate(ip, &ParameterValue::DoubleArray(vec![1.0, 2.0])).is_err());
        assert!(
            params::validate(ip, &ParameterValue::DoubleArray(vec![1.0, f64::NAN, 0.0])).is_err()
        );
        let f = s.iter().find(|s| s.name == "odom_frame").unwrap();
        assert!(params::validate(f, &ParameterValue::String("/odom".into())).is_err());
        assert!(params::validate(f, &ParameterValue::String("".into())).is_err());
    }

    #[test]
    fn config_file_holds_every_parameter_at_its_default() {
        let text = include_str!("../../config/sim_robot.yaml");
        let v = params::parse_file(text, "/sim_robot", &specs()).unwrap();
        for s in specs() {
            let (_, got) = v
                .iter()
                .find(|(n, _)| n == s.name)
                .unwrap_or_else(|| panic!("{} missing", s.name));
            assert_eq!(*got, s.default, "{}", s.name);
        }
    }

    #[test]
    fn a_command_follows_the_closed_form_arc_with_odometry_on_the_grid() {
        let mut p = phys(200.0, 50.0, false);
        let mut ev = Vec::new();
        p.advance(nanos(0.0123), &mut ev);
        p.command(0.5, 0.4).unwrap();
        // Late, irregular ticks.
        for t in [0.05, 0.0501, 0.2, 0.5337] {
            p.advance(nanos(t), &mut ev);
        }
        let want = arc(&State::zeros(), &Vector2::new(0.5, 0.4), 0.5337 - 0.0123);
        assert!(
            (p.robot.pose() - want).norm() < 1e-12,
            "{:?} vs {want:?}",
            p.robot.pose()
        );
        let stamps: Vec<i64> = ev
            .iter()
            .map(|e| match e {
                Event::Odom { t, .. } => *t,
                _ => panic!(),
            })
            .collect();
        assert_eq!(stamps, (0..=26).map(|k| k * 20_000_000).collect::<Vec<_>>());
        // Each sample has the pose on the arc at its stamp.
        for e in &ev {
            if let Event::Odom { t, pose, velocity } = e {
                let s = (secs(*t) - 0.0123).max(0.0);
                let u = if secs(*t) >= 0.0123 {
                    Vector2::new(0.5, 0.4)
                } else {
                    Vector2::zeros()
                };
                assert!((pose - arc(&State::zeros(), &u, s)).norm() < 1e-12);
                if *t > nanos(0.0123) {
                    assert_eq!(*velocity, u);
                }
            }
        }
    }

    #[test]
    fn the_timeout_ends_the_arc_exactly() {
        let mut p = phys(200.0, 50.0, false);
        p.robot.params.cmd_vel_timeout = 0.3333;
        let mut ev = Vec::new();
        p.command(1.0, -0.7).unwrap();
        p.advance(nanos(2.0), &mut ev);
        let want = arc(&State::zeros(), &Vector2::new(1.0, -0.7), 0.3333);
        assert!((p.robot.pose() - want).norm() < 1e-12);
    }

    #[test]
    fn stale_odometry_is_skipped_in_wall_time() {
        let mut p = phys(200.0, 50.0, true);
        let mut ev = Vec::new();
        p.advance(0, &mut ev);
        p.advance(nanos(1.0), &mut ev);
        let stamps: Vec<i64> = ev
            .iter()
            .filter_map(|e| {
                if let Event::Odom { t, .. } = e {
                    Some(*t)
                } else {
                    None
                }
            })
            .collect();
        assert_eq!(stamps, vec![0, NS]);
    }

    #[test]
    fn lowered_limits_clamp_the_command_in_force() {
        let mut p = phys(200.0, 50.0, false);
        p.command(1.5, 3.0).unwrap();
        p.set_limits(1.0, 1.0);
        assert_eq!(p.robot.velocity(0.0), Vector2::new(1.0, 1.0));
        p.set_limits(2.0, 4.0);
        assert_eq!(p.robot.velocity(0.0), Vector2::new(1.5, 3.0));
    }

    #[test]
    fn placements_in_obstacles_are_refused() {
        let w = World::from_yaml(include_str!("../../config/worlds/case1.yaml")).unwrap();
        let r = SimRobot::new(RobotParams::default(), w.start.unwrap(), Some(&w));
        assert!(check_placement(&r, "x", &w.start.unwrap()).is_ok());
        let e = check_placement(&r, "initialpose", &State::new(-1.5, 0.0, 0.0)).unwrap_err();
        assert!(e.contains("O1"), "{e}");
        assert!(check_placement(&r, "x", &State::new(9.0, 0.0, 0.0)).is_err());
    }

    #[test]
    fn driving_into_the_pillar_reports_contact_once() {
        let w = World::from_yaml(include_str!("../../config/worlds/case1.yaml")).unwrap();
        let mut p = Physics::new(
            SimRobot::new(RobotParams::default(), w.start.unwrap(), Some(&w)),
            200.0,
            50.0,
            false,
        );
        let mut ev = Vec::new();
        p.robot.params.cmd_vel_timeout = 10.0;
        p.command(1.0, 0.0).unwrap();
        p.advance(nanos(3.0), &mut ev);
        let contacts: Vec<&Contact> = ev
            .iter()
            .filter_map(|e| {
                if let Event::Contact { contact, .. } = e {
                    Some(contact)
                } else {
                    None
                }
            })
            .collect();
        assert_eq!(contacts.len(), 1);
        assert_eq!(contacts[0].obstacle, "O1");
        assert!(
            (p.robot.pose().x + 2.5).abs() < 0.01,
            "{:?}",
            p.robot.pose()
        );
    }
}
