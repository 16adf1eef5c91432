//! The simulated robot's logic without ROS: a unicycle with speed limits, a command timeout,
//! teleports, contact with obstacles, and the frames it publishes.

use crate::model::obstacle::{Side, Superellipse};
use crate::model::unicycle::arc;
use crate::model::world::World;
use crate::params::{Param, ParamError, Parameters, Rule, RuleBroken, Value};
use crate::sim::base::{Base, RobotProfile};
use crate::State;
use nalgebra::{Point2, Vector2};

/// A command or a placement the simulated robot does not take; `Display` is the log line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RobotError {
    /// A `cmd_vel` with a NaN or infinite component.
    #[error("cmd_vel ({v}, {w}) is not finite, ignored")]
    CommandNotFinite {
        /// v, m/s.
        v: f64,
        /// ω, rad/s.
        w: f64,
    },
    /// A pose to put the robot at with a NaN or infinite component.
    #[error("{what} {} is not finite", show_pose(pose))]
    PoseNotFinite {
        /// Which pose (`initialpose`, `initial_pose`).
        what: String,
        /// The pose.
        pose: State,
    },
    /// A pose where the footprint touches an obstacle.
    #[error("{what} {} touches obstacle '{obstacle}'", show_pose(pose))]
    PoseInObstacle {
        /// Which pose.
        what: String,
        /// The pose.
        pose: State,
        /// The obstacle's name.
        obstacle: String,
    },
    /// A placement in a frame that is neither the odometry's nor the map's.
    #[error("initialpose header.frame_id '{frame}' is neither '{odom}' (or empty){}", match map {
        Some(m) => format!(" nor '{m}'"),
        None => " (map_frame is empty: there is no map frame)".into(),
    })]
    FrameUnknown {
        /// The frame given.
        frame: String,
        /// The odometry frame (with `frame_prefix`).
        odom: String,
        /// The map frame, if there is one.
        map: Option<String>,
    },
}

/// The simulated robot's base and its command timeout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotParams {
    /// The base: speed and acceleration limits, lag, latency, odometry noise and drops.
    pub profile: RobotProfile,
    /// A command older than this (s) is replaced by zero.
    pub cmd_vel_timeout: f64,
}

impl Default for RobotParams {
    fn default() -> Self {
        RobotParams {
            profile: RobotProfile::default(),
            cmd_vel_timeout: 1.0,
        }
    }
}

/// The simulated robot node's settings: every parameter of `sim_robot`.
#[derive(Debug, Clone, PartialEq)]
pub struct SimRobotConfig {
    /// World file: its obstacles stop the robot on contact, its `start` is the default pose.
    pub world_file: String,
    /// Physics substeps per second of ROS time, Hz.
    pub physics_rate: f64,
    /// Odometry messages per second of ROS time, Hz.
    pub odom_rate: f64,
    /// Speed limits and the command timeout.
    pub robot: RobotParams,
    /// Subscribe cmd_vel as TwistStamped.
    pub stamped_cmd_vel: bool,
    /// `[]` or `[x, y, yaw]`.
    pub initial_pose: Vec<f64>,
    /// `header.frame_id` of odometry, and the parent frame of the TF.
    pub odom_frame: String,
    /// `child_frame_id` of odometry, and the child frame of the TF.
    pub base_frame: String,
    /// Publish `odom_frame` -> `base_frame` on `tf` with each odometry message.
    pub publish_tf: bool,
    /// The world's frame, parent of `odom_frame` on `tf`; empty: none.
    pub map_frame: String,
    /// Put before `odom_frame` and `base_frame` in everything published.
    pub frame_prefix: String,
    /// Own a simulated time and publish `/clock`.
    pub publish_clock: bool,
    /// Simulated seconds per wall-clock second, with `publish_clock`.
    pub speed_factor: f64,
    /// Configure and activate at start (else wait for a lifecycle manager).
    pub autostart: bool,
}

impl Default for SimRobotConfig {
    fn default() -> Self {
        SimRobotConfig {
            world_file: String::new(),
            physics_rate: 200.0,
            odom_rate: 50.0,
            robot: RobotParams::default(),
            stamped_cmd_vel: false,
            initial_pose: Vec::new(),
            odom_frame: "odom".into(),
            base_frame: "base_link".into(),
            publish_tf: true,
            map_frame: "map".into(),
            frame_prefix: String::new(),
            publish_clock: false,
            speed_factor: 1.0,
            autostart: true,
        }
    }
}

/// A frame id: not empty, no whitespace, no leading `/` (tf2 refuses those).
fn frame_id(v: &Value) -> Result<(), RuleBroken> {
    match v {
        Value::Text(s) if s.is_empty() => Err("must not be empty".into()),
        Value::Text(s) if s.starts_with('/') => {
            Err("must not start with '/' (tf2 frame ids have no leading slash)".into())
        }
        Value::Text(s) if s.chars().any(char::is_whitespace) => {
            Err("must not contain whitespace".into())
        }
        _ => Ok(()),
    }
}

/// Empty, or a frame id.
fn frame_id_or_empty(v: &Value) -> Result<(), RuleBroken> {
    match v {
        Value::Text(s) if s.is_empty() => Ok(()),
        _ => frame_id(v).map_err(|e| RuleBroken(format!("{e} (empty: no map frame)"))),
    }
}

/// Empty, or the start of a frame id: no whitespace, no leading `/`.
fn frame_prefix(v: &Value) -> Result<(), RuleBroken> {
    match v {
        Value::Text(s) if s.is_empty() => Ok(()),
        _ => frame_id(v),
    }
}

/// `[]` or `[x, y, yaw]`, all finite.
fn pose_or_empty(v: &Value) -> Result<(), RuleBroken> {
    match v {
        Value::Doubles(a) if a.is_empty() => Ok(()),
        Value::Doubles(a) if a.len() == 3 && a.iter().all(|x| x.is_finite()) => Ok(()),
        _ => Err("must be [] or [x, y, yaw] with 3 finite values (m, m, rad)".into()),
    }
}

impl Parameters for SimRobotConfig {
    fn params() -> Vec<Param<Self>> {
        use Rule::{Any, Check, Positive};
        type S = SimRobotConfig;
        let robot = |p: Param<RobotParams>| p.lift(|s: &S| &s.robot, |s| &mut s.robot);
        let profile = |p: Param<RobotProfile>| {
            robot(p.lift(|r: &RobotParams| &r.profile, |r| &mut r.profile))
        };
        // A table: one parameter a line.
        #[rustfmt::skip]
        let params = vec![
            Param::new("world_file", Any, true, "World YAML file (see config/worlds/); its obstacles stop the robot on contact and its `start` is the default initial pose. Empty: no obstacles. The --world option overrides it.", |s: &S| &s.world_file, |s| &mut s.world_file),
            Param::new("physics_rate", Positive, true, "Physics substeps per second of ROS time (Hz); also the tick rate in wall time.", |s: &S| &s.physics_rate, |s| &mut s.physics_rate),
            Param::new("odom_rate", Positive, true, "Odometry (and TF) messages per second of ROS time (Hz); at most physics_rate.", |s: &S| &s.odom_rate, |s| &mut s.odom_rate),
            robot(Param::new("cmd_vel_timeout", Positive, false, "The robot stops when no cmd_vel has arrived for this long (s of ROS time).", |r: &RobotParams| &r.cmd_vel_timeout, |r| &mut r.cmd_vel_timeout)),
            Param::new("stamped_cmd_vel", Any, true, "Subscribe cmd_vel as geometry_msgs/TwistStamped (Nav2 from Kilted) instead of geometry_msgs/Twist.", |s: &S| &s.stamped_cmd_vel, |s| &mut s.stamped_cmd_vel),
            Param::new("initial_pose", Check(pose_or_empty), false, "Start pose [x, y, yaw] (m, m, rad) in map_frame (where odom_frame starts too), also where ~/reset returns to; [] = the world file's start, else [0, 0, 0]. Changing it moves the robot only at the next reset.", |s: &S| &s.initial_pose, |s| &mut s.initial_pose),
            Param::new("odom_frame", Check(frame_id), false, "header.frame_id of odom and the parent frame of the TF (after frame_prefix).", |s: &S| &s.odom_frame, |s| &mut s.odom_frame),
            Param::new("base_frame", Check(frame_id), false, "child_frame_id of odom and the child frame of the TF (after frame_prefix).", |s: &S| &s.base_frame, |s| &mut s.base_frame),
            Param::new("publish_tf", Any, false, "Publish odom_frame -> base_frame on tf (relative to the namespace) with each odometry message.", |s: &S| &s.publish_tf, |s| &mut s.publish_tf),
            Param::new("map_frame", Check(frame_id_or_empty), false, "The world's frame (the world file, the true pose, contact): map_frame -> odom_frame is published on tf with each odometry message, identity at start and at ~/reset; an initialpose in map_frame moves it. Empty: no map frame, the world is in odom_frame.", |s: &S| &s.map_frame, |s| &mut s.map_frame),
            Param::new("frame_prefix", Check(frame_prefix), false, "Put verbatim before odom_frame and base_frame in odom and tf, and expected on initialpose (e.g. robot1/); not before map_frame.", |s: &S| &s.frame_prefix, |s| &mut s.frame_prefix),
            Param::new("publish_clock", Any, true, "Own a simulated time starting at 0 and publish it on /clock (rosgraph_msgs/Clock); other nodes then need use_sim_time. The sim robot itself ignores use_sim_time.", |s: &S| &s.publish_clock, |s| &mut s.publish_clock),
            Param::new("speed_factor", Positive, true, "With publish_clock: simulated seconds per wall-clock second (> 0).", |s: &S| &s.speed_factor, |s| &mut s.speed_factor),
            Param::new("autostart", Any, true, "Configure and activate at start (false: wait for a lifecycle manager; while not active the simulation is paused).", |s: &S| &s.autostart, |s| &mut s.autostart),
        ];
        // The base's profile (config/robots/*.yaml), one parameter per key.
        let mut params = params;
        params.extend(RobotProfile::params().into_iter().map(profile));
        params
    }
}

impl SimRobotConfig {
    /// The pose `initial_pose` stands for: itself, else the world's start, else the origin.
    pub fn initial_pose(&self, world: Option<&World>) -> State {
        match self.initial_pose[..] {
            [x, y, yaw] => State::new(x, y, yaw),
            _ => world.and_then(|w| w.start).unwrap_or_else(State::zeros),
        }
    }
}

/// The frame ids of what the simulated robot publishes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frames {
    /// `map_frame`, unless empty.
    pub map: Option<String>,
    /// `frame_prefix` + `odom_frame`.
    pub odom: String,
    /// `frame_prefix` + `base_frame`.
    pub base: String,
}

/// The frame a placement (`initialpose`) is given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlacementFrame {
    /// The odometry frame: the robot is teleported, the odometry jumps with it.
    Odom,
    /// The map frame: the true pose is set, map -> odom follows so that odometry goes on.
    Map,
}

impl Frames {
    /// The frame of a placement with this `header.frame_id`: empty or the odometry frame,
    /// else the map frame; any other is refused.
    pub fn placement(&self, frame_id: &str) -> Result<PlacementFrame, RobotError> {
        if frame_id.is_empty() || frame_id == self.odom {
            Ok(PlacementFrame::Odom)
        } else if self.map.as_deref() == Some(frame_id) {
            Ok(PlacementFrame::Map)
        } else {
            Err(RobotError::FrameUnknown {
                frame: frame_id.into(),
                odom: self.odom.clone(),
                map: self.map.clone(),
            })
        }
    }
}

impl SimRobotConfig {
    /// The frames published (`frame_prefix` applied), checked to be distinct: the error names
    /// `base_frame` when odom and base are one frame, else `map_frame`, with its value.
    pub fn frames(&self) -> Result<Frames, ParamError> {
        let f = Frames {
            map: Some(self.map_frame.clone()).filter(|m| !m.is_empty()),
            odom: format!("{}{}", self.frame_prefix, self.odom_frame),
            base: format!("{}{}", self.frame_prefix, self.base_frame),
        };
        let (name, value) = if f.odom == f.base {
            ("base_frame", &self.base_frame)
        } else if f.map.as_ref().is_some_and(|m| *m == f.odom || *m == f.base) {
            ("map_frame", &self.map_frame)
        } else {
            return Ok(f);
        };
        Err(ParamError::Rule {
            name: name.into(),
            value: Value::Text(value.clone()),
            rule: format!(
                "gives the frames odom '{}', base '{}'{} (frame_prefix applied): they must differ",
                f.odom,
                f.base,
                f.map
                    .as_ref()
                    .map_or(String::new(), |m| format!(", map '{m}'"))
            ),
        })
    }
}

/// A pose for a log line: `(x 1.000 m, y 2.000 m, yaw 0.500 rad)`.
pub fn show_pose(z: &State) -> String {
    format!("(x {:.3} m, y {:.3} m, yaw {:.3} rad)", z.x, z.y, z.z)
}

/// Where the robot touched an obstacle.
#[derive(Debug, Clone, PartialEq)]
pub struct Contact {
    /// The obstacle's name.
    pub obstacle: String,
    /// The last pose before the footprint touched it (m, m, rad).
    pub pose: State,
}

/// Obstacles grown by the robot's own radius (not the planning margin): touching means contact.
#[derive(Debug, Clone)]
struct Footprint {
    name: String,
    shape: Superellipse,
    side: Side,
}

/// The simulated robot.
#[derive(Debug, Clone)]
pub struct SimRobot {
    /// The base's profile and the command timeout.
    pub params: RobotParams,
    z: State,
    /// The last command and when it arrived (for its timeout).
    cmd: Option<(f64, Vector2<f64>)>,
    /// Whether the base has stopped the last command for its timeout.
    timed_out: bool,
    /// The drive: latency, clamping, acceleration limits, lag.
    base: Base,
    contact: Option<Contact>,
    footprints: Vec<Footprint>,
}

impl SimRobot {
    /// A robot at `pose`; with a world, contact with its obstacles stops it.
    pub fn new(params: RobotParams, pose: State, world: Option<&World>) -> Self {
        let footprints = world
            .map(|w| {
                w.footprints
                    .iter()
                    .zip(&w.obstacles)
                    .map(|(fp, o)| {
                        let d = if o.side == Side::Inner {
                            w.robot_radius
                        } else {
                            -w.robot_radius
                        };
                        Footprint {
                            name: o.name.clone(),
                            shape: fp.inflated(d).unwrap_or_else(|| fp.clone()),
                            side: o.side,
                        }
                    })
                    .collect()
            })
            .unwrap_or_default();
        SimRobot {
            params,
            z: pose,
            cmd: None,
            timed_out: false,
            base: Base::new(params.profile),
            contact: None,
            footprints,
        }
    }

    /// The pose (m, m, rad; heading continuous).
    pub fn pose(&self) -> State {
        self.z
    }

    /// Whether the base stopped the last command for its timeout (until the next command).
    pub fn timed_out(&self) -> bool {
        self.timed_out
    }

    /// The contact that stopped the robot, until the next teleport.
    pub fn contact(&self) -> Option<&Contact> {
        self.contact.as_ref()
    }

    /// Takes a command at time `now`; the base acts on it after its latency, clamped to its
    /// speed limits. Non-finite commands are refused.
    pub fn command(&mut self, now: f64, v: f64, w: f64) -> Result<(), RobotError> {
        if !(v.is_finite() && w.is_finite()) {
            return Err(RobotError::CommandNotFinite { v, w });
        }
        let u = Vector2::new(v, w);
        self.cmd = Some((now, u));
        self.timed_out = false;
        self.base.command(now, u);
        Ok(())
    }

    /// A new profile (limits, lag, latency): the command in force is clamped again.
    pub fn set_profile(&mut self, profile: RobotProfile) {
        self.params.profile = profile;
        self.base.set_profile(profile);
    }

    fn expired(&self, now: f64) -> bool {
        self.cmd
            .is_none_or(|(t, _)| now - t > self.params.cmd_vel_timeout)
    }

    /// The velocity of the base at `now`: the clamped command in force if the wheels follow
    /// at once (zero after a timeout or a contact), else the wheels' own velocity.
    pub fn velocity(&self, now: f64) -> Vector2<f64> {
        if self.contact.is_some() {
            Vector2::zeros()
        } else if self.base.follows_at_once() {
            if self.expired(now) {
                Vector2::zeros()
            } else {
                self.base.target_at(now)
            }
        } else {
            self.base.velocity()
        }
    }

    /// Moves for `dt` s from `now - dt/2` (`now` is the substep's midpoint) at the base's
    /// velocity, on its exact arc (in sub-arcs of at most 5 mm); returns a new contact if one
    /// happened.
    pub fn step(&mut self, now: f64, dt: f64) -> Option<Contact> {
        if self.contact.is_some() {
            return None;
        }
        if !self.timed_out && self.expired(now) {
            self.timed_out = true;
            let at = self
                .cmd
                .map_or(now, |(t, _)| t + self.params.cmd_vel_timeout);
            self.base.stop(at);
        }
        let u = self.base.step(now - 0.5 * dt, dt);
        if u == Vector2::zeros() {
            return None;
        }
        // Sub-steps so that a thin obstacle is not jumped over.
        let n = ((u.x.abs() * dt) / 0.005).ceil().max(1.0) as usize;
        for _ in 0..n {
            let next = arc(&self.z, &u, dt / n as f64);
            if let Some(name) = self.touching(&next) {
                let c = Contact {
                    obstacle: name.to_string(),
                    pose: self.z,
                };
                self.contact = Some(c.clone());
                self.base.halt();
                return Some(c);
            }
            self.z = next;
        }
        None
    }

    /// The obstacle the robot's footprint touches at `z`, if any.
    pub fn touching(&self, z: &State) -> Option<&str> {
        let p = Point2::new(z.x, z.y);
        self.footprints
            .iter()
            .find(|f| {
                let l = f.shape.level(p.x, p.y);
                match f.side {
                    Side::Inner => l <= 1.0,
                    Side::Boundary => l >= 1.0,
                }
            })
            .map(|f| f.name.as_str())
    }

    /// Checks a pose the robot is to be put at (`what` names it in the error).
    pub fn check_placement(&self, what: &str, z: &State) -> Result<(), RobotError> {
        let (what, pose) = (what.to_string(), *z);
        if !(z.x.is_finite() && z.y.is_finite() && z.z.is_finite()) {
            return Err(RobotError::PoseNotFinite { what, pose });
        }
        match self.touching(z) {
            Some(o) => Err(RobotError::PoseInObstacle {
                what,
                pose,
                obstacle: o.to_string(),
            }),
            None => Ok(()),
        }
    }

    /// Stops at once where it is: no command in force, the wheels still (a contact stays).
    pub fn halt(&mut self) {
        self.cmd = None;
        self.timed_out = false;
        self.base.halt();
    }

    /// Teleports (initialpose, reset): clears the command and any contact.
    pub fn teleport(&mut self, pose: State) {
        self.z = pose;
        self.halt();
        self.contact = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world() -> World {
        World::from_yaml(include_str!("../../config/worlds/case1.yaml")).unwrap()
    }

    #[test]
    fn a_held_command_moves_on_the_arc_and_times_out() {
        let mut r = SimRobot::new(RobotParams::default(), State::new(0.0, 0.0, 0.0), None);
        r.command(0.0, 0.5, 0.2).unwrap();
        for k in 0..100 {
            r.step(k as f64 * 0.005, 0.005);
        }
        let want = arc(&State::zeros(), &Vector2::new(0.5, 0.2), 0.5);
        assert!((r.pose() - want).norm() < 1e-12);
        assert_eq!(r.velocity(1.6), Vector2::zeros());
        assert!(r.command(0.0, f64::NAN, 0.0).is_err());
    }

    #[test]
    fn speeds_are_clamped() {
        let mut r = SimRobot::new(RobotParams::default(), State::zeros(), None);
        r.command(0.0, 10.0, -10.0).unwrap();
        assert_eq!(r.velocity(0.0), Vector2::new(2.0, -4.0));
    }

    #[test]
    fn driving_into_an_obstacle_stops_at_contact() {
        let w = world();
        // Facing the pillar O1 (x in [-2.5, -0.5]) from x = 0.
        let mut r = SimRobot::new(
            RobotParams::default(),
            State::new(0.0, 0.0, std::f64::consts::PI),
            Some(&w),
        );
        r.command(0.0, 1.0, 0.0).unwrap();
        let mut hit = None;
        for k in 0..200 {
            if let Some(c) = r.step(k as f64 * 0.005, 0.005) {
                hit = Some(c);
                break;
            }
        }
        let c = hit.expect("contact");
        assert_eq!(c.obstacle, "O1");
        assert!(c.pose.x > -0.5 && c.pose.x < -0.49, "{c:?}");
        assert_eq!(r.velocity(0.5), Vector2::zeros());
        r.teleport(State::new(1.0, 1.0, 0.0));
        assert!(r.contact().is_none());
    }

    #[test]
    fn initialpose_frames_are_odom_empty_or_map_with_the_prefix() {
        let c = SimRobotConfig::default();
        let f = c.frames().unwrap();
        assert_eq!(
            f,
            Frames {
                map: Some("map".into()),
                odom: "odom".into(),
                base: "base_link".into()
            }
        );
        assert_eq!(f.placement(""), Ok(PlacementFrame::Odom));
        assert_eq!(f.placement("odom"), Ok(PlacementFrame::Odom));
        assert_eq!(f.placement("map"), Ok(PlacementFrame::Map));
        let e = f.placement("elsewhere").unwrap_err();
        assert_eq!(
            e.to_string(),
            "initialpose header.frame_id 'elsewhere' is neither 'odom' (or empty) nor 'map'"
        );

        let c = SimRobotConfig {
            frame_prefix: "robot1/".into(),
            ..SimRobotConfig::default()
        };
        let f = c.frames().unwrap();
        assert_eq!(
            (f.odom.as_str(), f.base.as_str()),
            ("robot1/odom", "robot1/base_link")
        );
        assert_eq!(
            f.map.as_deref(),
            Some("map"),
            "the map is shared: no prefix"
        );
        assert_eq!(f.placement("robot1/odom"), Ok(PlacementFrame::Odom));
        assert_eq!(f.placement("map"), Ok(PlacementFrame::Map));
        assert!(f.placement("odom").is_err());

        let c = SimRobotConfig {
            map_frame: String::new(),
            ..SimRobotConfig::default()
        };
        let f = c.frames().unwrap();
        assert_eq!(f.map, None);
        let e = f.placement("map").unwrap_err();
        assert!(e.to_string().contains("no map frame"), "{e}");
    }

    #[test]
    fn frames_must_differ_and_their_rules_name_the_value() {
        let c = SimRobotConfig {
            map_frame: "odom".into(),
            ..SimRobotConfig::default()
        };
        let e = c.frames().unwrap_err();
        assert!(
            matches!(&e, ParamError::Rule { name, value: Value::Text(v), .. } if name == "map_frame" && v == "odom"),
            "{e:?}"
        );
        assert!(e.to_string().contains("must differ"), "{e}");
        let c = SimRobotConfig {
            base_frame: "odom".into(),
            ..SimRobotConfig::default()
        };
        let e = c.frames().unwrap_err();
        assert_eq!(e.name(), "base_frame", "{e}");
        // A prefix keeps the robot's frames apart from a map of the same name.
        let c = SimRobotConfig {
            map_frame: "odom".into(),
            frame_prefix: "r1_".into(),
            ..SimRobotConfig::default()
        };
        assert!(c.frames().is_ok());

        let rule = |name: &str, v: &str| {
            let p = SimRobotConfig::params();
            let p = p.iter().find(|p| p.name == name).unwrap();
            p.check(&Value::Text(v.into())).map(|_| ())
        };
        assert!(rule("map_frame", "").is_ok());
        assert!(rule("map_frame", "/map").is_err());
        assert!(rule("frame_prefix", "").is_ok());
        assert!(rule("frame_prefix", "robot1/").is_ok());
        assert!(rule("frame_prefix", "/robot1/").is_err());
        assert!(rule("frame_prefix", "robot 1/").is_err());
    }
}
