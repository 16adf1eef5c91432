//! `sim_robot`: a simulated differential-drive robot as a ROS 2 node.
//!
//! The node wraps [`Physics`] and [`SimRobot`] (the pure logic: speed limits, command timeout,
//! exact arcs, contact with the obstacles of a world file); [`SimRobotNode`] has one method
//! per event and translates messages and time:
//!
//! | direction | name | type | QoS |
//! |---|---|---|---|
//! | in | `cmd_vel` | `geometry_msgs/Twist` (`TwistStamped` with `stamped_cmd_vel`) | best effort, depth 1 (matches any publisher) |
//! | in | `initialpose` | `geometry_msgs/PoseWithCovarianceStamped` | reliable, depth 5 |
//! | out | `odom` | `nav_msgs/Odometry` (pose in `odom_frame`) | reliable, depth 10 |
//! | out | `tf` | `tf2_msgs/TFMessage` (`map_frame` -> `odom_frame`, `odom_frame` -> `base_frame`) | reliable, depth 100 |
//! | out | `~/collision` | `std_msgs/Bool` | reliable, transient local (latched) |
//! | out | `/clock` | `rosgraph_msgs/Clock` (with `publish_clock`) | reliable, depth 10 |
//! | service | `~/reset` | `std_srvs/Empty` | |
//!
//! Only `linear.x` and `angular.z` of a twist are used; the header of a `TwistStamped` is
//! not looked at (a command counts from when it arrives).
//!
//! # Frames (REP-105)
//!
//! `tf` is relative to the namespace (`/robot1/tf` under `--namespace robot1`, as Nav2's
//! multi-robot bringup remaps it); `/clock` is global. The world file, contact and the true
//! pose are in `map_frame`; the node keeps map -> odom (the identity at start and after
//! `~/reset`) and publishes it on `tf` with every odometry message, at its stamp, unless
//! `map_frame` is empty; odometry and `odom_frame` -> `base_frame` are the pose in odom,
//! (map -> odom)⁻¹ ∘ the true pose, with the profile's noise. `frame_prefix` goes before
//! `odom_frame` and `base_frame` in all that is published (not before `map_frame`).
//! `initialpose` in `odom_frame` (prefixed) or with an empty frame teleports the robot there;
//! in `map_frame` it sets the true pose and moves map -> odom so that odometry does not jump;
//! in any other frame it is refused with a warning. `initial_pose` is a pose in `map_frame`.
//! The bookkeeping is [`Physics`]'.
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

use crate::lifecycle::{self, Transition};
use crate::model::world::World;
use crate::params::Parameters;
use crate::params::{ParamError, Value};
use crate::ros::lifecycle::{LifecycleServers, Managed, ManagedNode};
use crate::ros::msg::builtin_interfaces::Time;
use crate::ros::msg::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus};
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
use crate::ros::names::Names;
use crate::ros::params::{self, ParamExt, ParamSpec};
use crate::ros::{
    best_effort, context, latched, namespace, publisher, reliable, report, shutdown_signal,
    subscription, NodeArgs, RosClock, RosError,
};
use crate::sim::base::RobotProfile;
use crate::sim::physics::{nanos, secs, Event, Physics};
use crate::sim::robot::{show_pose, Frames, PlacementFrame, SimRobot, SimRobotConfig};
use crate::throttle::Throttle;
use crate::State;
use futures::StreamExt;
use log::Level;
use nalgebra::Vector2;
use ros2_client::{
    Context, Node, NodeName, NodeOptions, ParameterValue, Publisher, Server, ServiceMapping,
    Subscription,
};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::Duration;
use tokio::task::JoinHandle;
use tokio::time::MissedTickBehavior;

/// How often `/diagnostics` is published (wall time).
pub const DIAGNOSTICS_PERIOD: Duration = Duration::from_secs(1);

/// The node's spinner, running.
type SpinTask = JoinHandle<Result<(), ros2_client::CreateError>>;

/// The parameters of `sim_robot`, from [`SimRobotConfig`]'s definitions.
pub fn specs() -> Vec<ParamSpec> {
    params::specs_of::<SimRobotConfig>()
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
    frames: Frames,
    publish_tf: bool,
    collided: bool,
}

/// A planar transform as a `geometry_msgs/TransformStamped`.
fn transform(stamp: Time, parent: &str, child: &str, z: &State) -> TransformStamped {
    TransformStamped {
        header: Header::new(stamp, parent.to_string()),
        child_frame_id: child.to_string(),
        transform: Transform {
            translation: Vector3::new(z.x, z.y, 0.0),
            rotation: Quaternion::from_yaw(z.z),
        },
    }
}

struct Pubs {
    odom: Publisher<Odometry>,
    tf: Publisher<TFMessage>,
    collision: Publisher<Bool>,
    clock: Option<Publisher<Clock>>,
    diagnostics: Publisher<DiagnosticArray>,
}

impl Pubs {
    /// Odometry, and on `tf` map -> odom and odom -> base (as configured), all at `stamp`.
    fn odom(&self, out: &Output, stamp: Time, pose: &State, u: &Vector2<f64>, map_to_odom: &State) {
        let f = &out.frames;
        let msg = Odometry {
            header: Header::new(stamp, f.odom.clone()),
            child_frame_id: f.base.clone(),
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
        let mut transforms = Vec::with_capacity(2);
        if let Some(map) = &f.map {
            transforms.push(transform(stamp, map, &f.odom, map_to_odom));
        }
        if out.publish_tf {
            transforms.push(transform(stamp, &f.odom, &f.base, pose));
        }
        if !transforms.is_empty() {
            if let Err(e) = self.tf.publish(TFMessage { transforms }) {
                log::warn!("tf: publish failed: {e:?}");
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

/// A sim robot configured from its arguments (parameter file, world, start), not yet on DDS.
pub struct SimRobotSetup {
    names: Names,
    node_name: NodeName,
    fqn: String,
    config: SimRobotConfig,
    applied: Arc<Mutex<SimRobotConfig>>,
    world: Option<World>,
    start: State,
    robot: SimRobot,
    started: Arc<AtomicBool>,
    rx: mpsc::Receiver<(String, ParameterValue)>,
    options: NodeOptions,
    use_sim_time: bool,
}

/// Reads the parameter file, applies `--world` and the overrides, loads the world and checks
/// the start: every check that needs no DDS, so bad input is reported before a participant starts.
pub fn configure(args: &NodeArgs) -> Result<SimRobotSetup, RosError> {
    let ns = namespace(&args.namespace)?;
    let node_name = NodeName::new(&ns, &args.node_name)
        .map_err(RosError::dds(format!("node name '{}'", args.node_name)))?;
    let fqn = node_name.fully_qualified_name();

    let (config, values) = params::node_values::<SimRobotConfig>(args, &fqn)?;
    let use_sim_time = params::use_sim_time(&values);
    if config.odom_rate > config.physics_rate {
        return Err(RosError::setting(
            "parameter odom_rate",
            config.odom_rate,
            format!(
                "is above physics_rate = {}: odometry cannot come faster than the physics",
                config.physics_rate
            ),
        ));
    }
    config.frames()?;
    let world = match config.world_file.as_str() {
        "" => None,
        f => Some(World::from_file(Path::new(f)).map_err(RosError::world(Path::new(f)))?),
    };
    let start = config.initial_pose(world.as_ref());
    let robot = SimRobot::new(config.robot, start, world.as_ref());
    robot.check_placement("initial pose", &start).map_err(|e| {
        match config.initial_pose.is_empty() {
            true => RosError::setting("the world file's start", show_pose(&start), e.to_string()),
            false => RosError::setting("parameter initial_pose", show_pose(&start), e.to_string()),
        }
    })?;

    // Parameter callbacks run in ros2-client's spinner task, also for the declared values at
    // node creation (`started` is false then). A new initial_pose must be a free placement;
    // a frame must stay apart from the others as the node has them (`applied`).
    let started = Arc::new(AtomicBool::new(false));
    let applied = Arc::new(Mutex::new(config.clone()));
    let also = {
        let proto = robot.clone();
        let world_start = world.as_ref().and_then(|w| w.start);
        let applied = applied.clone();
        move |name: &str, v: &ParameterValue| {
            if FRAME_PARAMS.contains(&name) {
                let mut c = applied.lock().unwrap_or_else(|e| e.into_inner()).clone();
                params::apply(&mut c, &[(name.to_string(), v.clone())])?;
                return match c.frames() {
                    Ok(_) => Ok(()),
                    Err(ParamError::Rule { rule, .. }) => Err(ParamError::Rule {
                        name: name.into(),
                        value: params::from_ros(v).unwrap_or(Value::Text(String::new())),
                        rule,
                    }),
                    Err(e) => Err(e),
                };
            }
            if name != "initial_pose" {
                return Ok(());
            }
            let z = match v.f64s()[..] {
                [x, y, yaw] => State::new(x, y, yaw),
                _ => world_start.unwrap_or_else(State::zeros),
            };
            proto
                .check_placement("the robot at", &z)
                .map_err(|e| ParamError::Rule {
                    name: name.into(),
                    value: params::from_ros(v).unwrap_or(Value::Doubles(vec![])),
                    rule: e.to_string(),
                })
        }
    };
    let (mut options, rx) = params::node_options(&config, &started, also);
    if let Some((_, v)) = values.iter().find(|(n, _)| n == "use_sim_time") {
        options = options.declare_parameter("use_sim_time", v.clone());
    }

    Ok(SimRobotSetup {
        names: Names::new(&ns, &args.node_name, args.remaps.clone()),
        node_name,
        fqn,
        config,
        applied,
        world,
        start,
        robot,
        started,
        rx,
        options,
        use_sim_time,
    })
}

/// The parameters that name frames.
const FRAME_PARAMS: [&str; 4] = ["odom_frame", "base_frame", "map_frame", "frame_prefix"];

/// Runs the `sim_robot` node until Ctrl-C / SIGTERM.
pub async fn run(args: NodeArgs) -> Result<(), RosError> {
    let setup = configure(&args)?;
    let ctx = context()?;
    serve(setup, ctx, shutdown_signal()).await
}

/// The simulated robot as a ROS 2 node: one method per event; the physics is [`Physics`]'.
struct SimRobotNode {
    node: Node,
    pubs: Pubs,
    out: Output,
    timebase: Timebase,
    phys: Physics,
    config: SimRobotConfig,
    /// The parameters as applied, for the checks of the next change.
    applied: Arc<Mutex<SimRobotConfig>>,
    world: Option<World>,
    events: Vec<Event>,
    nan_warn: Throttle,
    rx: mpsc::Receiver<(String, ParameterValue)>,
    /// The lifecycle state and `~/transition_event`.
    managed: ManagedNode,
    /// The lifecycle services (their request streams are read by [`serve`]).
    lifecycle: Arc<LifecycleServers>,
}

impl SimRobotNode {
    /// `/diagnostics`: the simulated base's health ([`Physics::diagnosis`]).
    fn publish_diagnostics(&self) {
        let name = format!("{}: simulated base", self.node.fully_qualified_name());
        let hardware = self.world.as_ref().map_or("", |w| w.name.as_str());
        let msg = DiagnosticArray {
            header: Header::new(self.timebase.stamp(self.phys.t), ""),
            status: vec![DiagnosticStatus::of(
                &name,
                hardware,
                &self.phys.diagnosis(),
            )],
        };
        if let Err(e) = self.pubs.diagnostics.publish(msg) {
            log::warn!("/diagnostics not sent: {e}");
        }
    }

    /// ROS time now, in ns since the origin, never before what is integrated.
    fn now(&self) -> i64 {
        match &self.timebase {
            Timebase::Wall { clock, origin } => (wall_ns(clock) - origin).max(self.phys.t),
            Timebase::Sim { .. } => self.phys.t,
        }
    }

    /// Integrates up to `to` and publishes what happened.
    fn advance(&mut self, to: i64) {
        self.phys.advance(to, &mut self.events);
        for e in std::mem::take(&mut self.events) {
            match e {
                Event::Odom {
                    t,
                    pose,
                    velocity,
                    map_to_odom,
                } => self.pubs.odom(
                    &self.out,
                    self.timebase.stamp(t),
                    &pose,
                    &velocity,
                    &map_to_odom,
                ),
                Event::Contact { contact, .. } => {
                    let msg = format!(
                        "contact with obstacle '{}' at {}{}: the robot stopped there; publish initialpose or call ~/reset to move it",
                        contact.obstacle,
                        show_pose(&contact.pose),
                        self.in_map()
                    );
                    report(&self.node, Level::Warn, &msg);
                    if !self.out.collided {
                        self.out.collided = true;
                        self.pubs.collision(true);
                    }
                }
            }
        }
    }

    /// " in 'map'" for a true pose, where there is a map frame.
    fn in_map(&self) -> String {
        match &self.out.frames.map {
            Some(m) => format!(" in '{m}'"),
            None => String::new(),
        }
    }

    /// Brings the physics up to now, then moves the robot (initialpose, ~/reset), clearing a
    /// contact.
    fn teleport(&mut self, place: impl FnOnce(&mut Physics)) {
        self.advance(self.now());
        place(&mut self.phys);
        if self.out.collided {
            self.out.collided = false;
            self.pubs.collision(false);
        }
    }

    /// Whether the lifecycle state is active (else the simulation is paused).
    fn active(&self) -> bool {
        self.managed.state() == lifecycle::State::Active
    }

    /// Runs lifecycle transition `t`: activate runs the simulation from now, deactivate and
    /// shutdown stop the robot and pause it; configure and cleanup change nothing else (the
    /// world is loaded at start). The reason if it failed.
    fn apply_transition(&mut self, t: Transition) -> Result<(), String> {
        if t != Transition::Activate {
            // Up to now, then the robot stops where it is.
            self.advance(self.now());
            self.phys.halt();
        }
        let r = self.managed.run(t, |_| Ok(()));
        if self.active() {
            // Resume from now: the paused time is not simulated.
            if let Timebase::Wall { clock, origin } = &mut self.timebase {
                *origin = wall_ns(clock) - self.phys.t;
            }
        }
        report(
            &self.node,
            Level::Info,
            &format!(
                "lifecycle: {} -> {}",
                t.label(),
                self.managed.state().label()
            ),
        );
        r
    }

    /// The physics tick: parameter changes, then time moves on.
    fn on_tick(&mut self) {
        self.on_parameters();
        if !self.active() {
            return;
        }
        let to = match &self.timebase {
            Timebase::Wall { .. } => self.now(),
            Timebase::Sim { per_tick } => self.phys.t + per_tick,
        };
        self.advance(to);
        self.pubs.clock(self.timebase.stamp(self.phys.t));
    }

    /// Parameter changes (validated already).
    fn on_parameters(&mut self) {
        while let Ok((name, v)) = self.rx.try_recv() {
            if let Err(e) = params::apply(&mut self.config, &[(name.clone(), v.clone())]) {
                report(&self.node, Level::Warn, &e.to_string());
                continue;
            }
            *self.applied.lock().unwrap_or_else(|e| e.into_inner()) = self.config.clone();
            let c = &self.config;
            match name.as_str() {
                n if RobotProfile::params().iter().any(|p| p.name == n) => {
                    self.phys.set_profile(c.robot.profile)
                }
                "cmd_vel_timeout" => {
                    self.phys.robot.params.cmd_vel_timeout = c.robot.cmd_vel_timeout
                }
                n if FRAME_PARAMS.contains(&n) => match c.frames() {
                    Ok(f) => self.out.frames = f,
                    Err(e) => {
                        // Checked when set; kept as published so that tf stays a tree.
                        report(&self.node, Level::Warn, &format!("{e}; the frames stay"));
                        continue;
                    }
                },
                "publish_tf" => self.out.publish_tf = c.publish_tf,
                "initial_pose" => {}
                _ => continue,
            }
            report(
                &self.node,
                Level::Info,
                &format!("parameter {name} = {}", params::show(&v)),
            );
        }
    }

    /// A `cmd_vel`: held from now.
    fn on_cmd_vel(&mut self, tw: &Twist) {
        if !self.active() {
            return;
        }
        self.advance(self.now());
        if let Err(e) = self.phys.command(tw.linear.x, tw.angular.z) {
            if let Some(n) = self.nan_warn.ready(secs(self.now())) {
                let more = if n > 0 {
                    format!(" ({n} more since the last warning)")
                } else {
                    String::new()
                };
                report(
                    &self.node,
                    Level::Warn,
                    &format!("{e}{more}; the command in force stays"),
                );
            }
        }
    }

    /// `initialpose`: in the odometry frame (or none) a teleport, in the map frame the true
    /// pose with map -> odom following; refused in another frame or in an obstacle.
    fn on_initialpose(&mut self, p: &PoseWithCovarianceStamped) {
        let pose = &p.pose.pose;
        let z = State::new(pose.position.x, pose.position.y, pose.orientation.yaw());
        let frames = &self.out.frames;
        let frame = match frames.placement(&p.header.frame_id) {
            Ok(f) => f,
            Err(e) => {
                let msg = format!(
                    "{e}: refused, the robot stays at {}{}",
                    show_pose(&self.phys.robot.pose()),
                    self.in_map()
                );
                report(&self.node, Level::Warn, &msg);
                return;
            }
        };
        let name = match frame {
            PlacementFrame::Odom => frames.odom.clone(),
            PlacementFrame::Map => frames.map.clone().unwrap_or_default(),
        };
        let truth = self.phys.true_pose(frame, &z);
        let at = match (frame, &frames.map) {
            (PlacementFrame::Odom, Some(m)) => format!(", {} in '{m}'", show_pose(&truth)),
            _ => String::new(),
        };
        if let Err(e) = self.phys.robot.check_placement("initialpose", &truth) {
            let msg = format!("{e}{}: refused", self.in_map());
            report(&self.node, Level::Warn, &msg);
            return;
        }
        self.teleport(|phys| phys.place(frame, &z));
        let msg = match frame {
            PlacementFrame::Odom => {
                format!("initialpose in '{name}': teleported to {}{at}", show_pose(&z))
            }
            PlacementFrame::Map => format!(
                "initialpose in '{name}': the robot is at {}, odometry goes on at {}; {name} -> {} is now {}",
                show_pose(&z),
                show_pose(&self.phys.odom_pose()),
                self.out.frames.odom,
                show_pose(&self.phys.map_to_odom())
            ),
        };
        report(&self.node, Level::Info, &msg);
    }

    /// `~/reset`: back at the initial pose, map -> odom the identity.
    fn on_reset(&mut self) {
        let z = self.config.initial_pose(self.world.as_ref());
        self.teleport(|phys| phys.reset(&z));
        report(
            &self.node,
            Level::Info,
            &format!("~/reset: back at the initial pose {}", show_pose(&z)),
        );
    }
}

/// What the simulated robot listens to.
struct Inputs {
    twist: Option<Subscription<Twist>>,
    stamped: Option<Subscription<TwistStamped>>,
    pose: Subscription<PoseWithCovarianceStamped>,
    reset: Server<<Empty as RosServiceType>::Request, <Empty as RosServiceType>::Response>,
}

impl Inputs {
    fn new(node: &mut Node, names: &Names, stamped: bool) -> Result<Self, RosError> {
        let cmd_name = names.resolve("cmd_vel")?;
        let reset_name = names.resolve("~/reset")?;
        Ok(Inputs {
            twist: match stamped {
                false => Some(subscription(node, &cmd_name, best_effort(1))?),
                true => None,
            },
            stamped: match stamped {
                true => Some(subscription(node, &cmd_name, best_effort(1))?),
                false => None,
            },
            pose: subscription(node, &names.resolve("initialpose")?, reliable(5))?,
            reset: node
                .create_server(
                    ServiceMapping::Enhanced,
                    &reset_name,
                    &Empty::type_name(),
                    reliable(10),
                    reliable(10),
                )
                .map_err(RosError::dds(format!("service {reset_name}")))?,
        })
    }
}

impl Pubs {
    fn new(node: &mut Node, names: &Names, publish_clock: bool) -> Result<Self, RosError> {
        Ok(Pubs {
            odom: publisher(node, &names.resolve("odom")?, reliable(10))?,
            tf: publisher(node, &names.resolve("tf")?, reliable(100))?,
            collision: publisher(node, &names.resolve("~/collision")?, latched())?,
            diagnostics: publisher(node, &names.resolve("/diagnostics")?, reliable(10))?,
            clock: match publish_clock {
                true => Some(publisher(node, &names.resolve("/clock")?, reliable(10))?),
                false => None,
            },
        })
    }
}

/// Where ROS time comes from, the wall-clock tick of the physics, and whether odometry
/// samples a stall left behind are skipped.
fn timebase(c: &SimRobotConfig) -> (Timebase, tokio::time::Interval, bool) {
    let (timebase, tick_period, skip_stale_odom) = if c.publish_clock {
        let tick = (1.0 / (c.physics_rate * c.speed_factor)).max(1e-3);
        let per_tick = nanos(tick * c.speed_factor).max(1);
        (Timebase::Sim { per_tick }, tick, false)
    } else {
        let clock = RosClock::wall();
        let origin = wall_ns(&clock);
        (
            Timebase::Wall { clock, origin },
            (1.0 / c.physics_rate).max(1e-3),
            true,
        )
    };
    let mut tick = tokio::time::interval(Duration::from_secs_f64(tick_period));
    // Wall time: each tick integrates the time that really elapsed, so a missed tick loses
    // nothing; Skip keeps the ticks on their grid. Sim time: each tick adds a fixed amount,
    // so after a stall Delay lets sim time resume at its pace instead of bursting ahead.
    tick.set_missed_tick_behavior(match c.publish_clock {
        true => MissedTickBehavior::Delay,
        false => MissedTickBehavior::Skip,
    });
    (timebase, tick, skip_stale_odom)
}

/// Runs a configured sim robot as a node of `ctx` until `shutdown` resolves.
pub async fn serve(
    setup: SimRobotSetup,
    ctx: Context,
    shutdown: impl std::future::Future<Output = ()>,
) -> Result<(), RosError> {
    let (mut n, inputs, mut tick, spin_task) = SimRobotNode::start(setup, &ctx).await?;
    let mut cmd_stream = match (&inputs.twist, &inputs.stamped) {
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
    let mut pose_stream = std::pin::pin!(inputs.pose.async_stream());
    let mut reset_stream = std::pin::pin!(inputs.reset.receive_request_stream());
    let lc = n.lifecycle.clone();
    let mut lifecycle_stream = Box::pin(lc.requests());
    let mut shutdown = std::pin::pin!(shutdown);
    let mut diagnostics_tick = tokio::time::interval(DIAGNOSTICS_PERIOD);
    diagnostics_tick.set_missed_tick_behavior(MissedTickBehavior::Skip);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = tick.tick() => n.on_tick(),
            _ = diagnostics_tick.tick() => n.publish_diagnostics(),
            Some(m) = cmd_stream.next() => match m {
                Ok(tw) => n.on_cmd_vel(&tw),
                Err(e) => log::warn!("cmd_vel: {e}"),
            },
            Some(m) = pose_stream.next() => match m {
                Ok((p, _)) => n.on_initialpose(&p),
                Err(e) => log::warn!("initialpose: {e:?}"),
            },
            Some(r) = reset_stream.next() => match r {
                Ok((id, _)) => {
                    n.on_reset();
                    if let Err(e) = inputs.reset.async_send_response(id, EmptyResponse::default()).await {
                        log::warn!("~/reset: cannot send the response: {e:?}");
                    }
                }
                Err(e) => log::warn!("~/reset: {e:?}"),
            },
            Some(req) = lifecycle_stream.next() => n.on_lifecycle(&lc, req),
        }
    }
    n.stop(spin_task).await;
    Ok(())
}

impl SimRobotNode {
    /// The node on `ctx`, its endpoints open, its spinner running, the robot at its start and
    /// the first odometry out; with its inputs and the physics tick.
    async fn start(
        setup: SimRobotSetup,
        ctx: &Context,
    ) -> Result<(Self, Inputs, tokio::time::Interval, SpinTask), RosError> {
        let SimRobotSetup {
            names,
            node_name,
            fqn,
            config,
            applied,
            world,
            start,
            robot,
            started,
            rx,
            options,
            use_sim_time,
        } = setup;
        let mut node = ctx
            .new_node(node_name, options)
            .map_err(RosError::dds(format!("cannot create node {fqn}")))?;
        started.store(true, Ordering::SeqCst);
        // One ros_discovery_info update for all the endpoints below, not one per endpoint
        // (each carries every node of the participant: quadratic in a fleet).
        node.suppress_node_info_updates(true);
        let inputs = Inputs::new(&mut node, &names, config.stamped_cmd_vel)?;
        let pubs = Pubs::new(&mut node, &names, config.publish_clock)?;
        let managed = ManagedNode::new(&mut node, &names)?;
        let lifecycle = Arc::new(LifecycleServers::new(&mut node, &names)?);
        node.suppress_node_info_updates(false);
        let spinner = node
            .spinner()
            .map_err(RosError::dds("cannot start the node's spinner"))?;
        let spin_task = tokio::spawn(spinner.spin());

        let (timebase, mut tick, skip_stale_odom) = timebase(&config);
        tick.tick().await; // the first tick is immediate
        let out = Output {
            frames: config.frames()?,
            publish_tf: config.publish_tf,
            collided: false,
        };
        let mut phys = Physics::new(
            robot,
            config.physics_rate,
            config.odom_rate,
            skip_stale_odom,
        );
        // The odometry's errors repeat from run to run, and differ between robots.
        phys.seed_odometry(name_seed(&node.fully_qualified_name()));
        let mut n = SimRobotNode {
            node,
            pubs,
            out,
            timebase,
            phys,
            config,
            applied,
            world,
            events: Vec::new(),
            nan_warn: Throttle::new(2.0),
            rx,
            managed,
            lifecycle,
        };
        n.pubs.collision(false);
        n.pubs.clock(n.timebase.stamp(0));
        n.advance(0);
        n.report_start(&start, use_sim_time);
        if n.config.autostart {
            n.autostart()?;
        }
        Ok((n, inputs, tick, spin_task))
    }

    /// Shutdown: the last pose, then the node and its spinner stop.
    async fn stop(mut self, spin_task: SpinTask) {
        self.advance(self.now());
        let msg = format!(
            "shutting down at {}{} after {:.3} s of ROS time",
            show_pose(&self.phys.robot.pose()),
            self.in_map(),
            secs(self.phys.t)
        );
        report(&self.node, Level::Info, &msg);
        // Dropping the node stops its spinner. (`Node::stop_spinner` would too, but then the
        // node's `Drop` logs an error when it signals the finished spinner once more.)
        drop(self);
        let _ = tokio::time::timeout(Duration::from_secs(1), spin_task).await;
    }
}

impl SimRobotNode {
    /// The start-up log lines.
    fn report_start(&self, start: &State, use_sim_time: bool) {
        let c = &self.config;
        let f = &self.out.frames;
        let msg = format!(
            "simulating at {} in {}; frames {}{} -> {}; physics {} Hz, odom {} Hz; cmd_vel as {}; {}",
            show_pose(start),
            match &self.world {
                Some(w) => format!("world '{}' ({})", w.name, c.world_file),
                None => "free space (no world file)".into(),
            },
            f.map.as_ref().map_or(String::new(), |m| format!("{m} -> ")),
            f.odom,
            f.base,
            c.physics_rate,
            c.odom_rate,
            if c.stamped_cmd_vel {
                "TwistStamped"
            } else {
                "Twist"
            },
            if c.publish_clock {
                format!("own simulated time on /clock at {}x", c.speed_factor)
            } else {
                "ROS time = wall clock".into()
            },
        );
        report(&self.node, Level::Info, &msg);
        if !c.publish_clock && c.speed_factor != 1.0 {
            report(
                &self.node,
                Level::Warn,
                "speed_factor applies only with publish_clock; running in wall time",
            );
        }
        if use_sim_time {
            report(
                &self.node,
                Level::Warn,
                "use_sim_time is true, but the sim robot always runs on its own clock (the wall clock, or the /clock it publishes with publish_clock)",
            );
        }
    }
}

/// A seed from a node's full name (FNV-1a): fixed for a name, different between robots.
fn name_seed(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

impl Managed for SimRobotNode {
    fn managed(&self) -> &ManagedNode {
        &self.managed
    }

    fn transition(&mut self, t: Transition) -> Result<(), String> {
        self.apply_transition(t)
    }

    fn refused(&self, msg: &str) {
        report(&self.node, Level::Warn, msg);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
