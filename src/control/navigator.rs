//! The navigator's logic without ROS: goals, odometry, staleness, success, and the command.

use crate::control::config::ControllerConfig;
use crate::control::escape::Step;
use crate::control::law::wrap_angle;
use crate::control::sampled::SampledController;
use crate::control::scenario::{
    GoalCheck, GoalError, Scenario, Tolerance, DEFAULT_GOAL_CHECK_SAMPLES,
};
use crate::diagnostics::{Diagnosis, Level};
use crate::frames::{self, TfBuffer, TfError};
use crate::model::certificate::Uncertified;
use crate::model::critical::CriticalReport;
use crate::model::unicycle::arc;
use crate::model::world::{World, WorldError};
use crate::params::{enum_param_type, Param, ParamError, Parameters, Rule};
use crate::throttle::Throttle;
use crate::State;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::Arc;

/// The navigator's settings: every parameter of the node.
#[derive(Debug, Clone, PartialEq)]
pub struct NavigatorParams {
    /// The world file (`--world` overrides it).
    pub world_file: String,
    /// The frame of the world file, the goals, the pose and the markers.
    pub global_frame: String,
    /// The robot's frame: odometry's `child_frame_id`.
    pub robot_base_frame: String,
    /// How old (s) a transform from TF may be.
    pub transform_tolerance: f64,
    /// Command rate, Hz (with [`ControlTrigger::Odometry`], at most 1/([`MIN_SPACING_IN_PERIODS`]/`control_rate`)).
    pub control_rate: f64,
    /// What starts a control cycle (`control_trigger`).
    pub trigger: ControlTrigger,
    /// Publish TwistStamped instead of Twist.
    pub stamped_cmd_vel: bool,
    /// Position tolerance of success, m.
    pub xy_goal_tolerance: f64,
    /// Heading tolerance of success, rad.
    pub yaw_goal_tolerance: f64,
    /// Odometry messages in a row within the tolerances before a goal succeeds ([`GoalCheck`]).
    pub goal_check_samples: u32,
    /// Odometry older than this (s) stops the robot.
    pub odom_timeout: f64,
    /// How long (s) odometry may stay stale before an action goal is aborted.
    pub failure_tolerance: f64,
    /// How long (s) Ṽ may go without falling by [`PROGRESS_FRACTION`] before an action goal
    /// is aborted; 0: never.
    pub progress_timeout: f64,
    /// The law, the supervisor and the sampled controller; the file-only ones are not node
    /// parameters.
    pub controller: ControllerConfig,
    /// How often the predicted path is published, Hz.
    pub plan_rate: f64,
    /// How far it looks ahead, s.
    pub plan_horizon: f64,
    /// The cell size of `~/map`, m.
    pub map_resolution: f64,
    /// Configure and activate at start (else wait for a lifecycle manager).
    pub autostart: bool,
    /// A `std_msgs/Bool` topic whose `true` reports a collision (a bumper, the simulated
    /// robot's `~/collision`); empty: none.
    pub collision_topic: String,
}

/// What starts a control cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlTrigger {
    /// Each odometry message, at most one every [`MIN_SPACING_IN_PERIODS`]/`control_rate` s; the command
    /// is held until the next one. A timer at `control_rate` only stops a robot gone stale.
    Odometry,
    /// A timer at `control_rate`, on the latest odometry; each command is held 1/`control_rate` s.
    Timer,
}

enum_param_type!(ControlTrigger);

/// The relative fall of Ṽ that counts as progress for `progress_timeout`.
pub const PROGRESS_FRACTION: f64 = 1e-3;

/// With [`ControlTrigger::Odometry`]: the shortest time between commands, as a fraction of
/// the period 1/`control_rate`, below 1 so that odometry at `control_rate` with jitter is not
/// thinned out.
pub const MIN_SPACING_IN_PERIODS: f64 = 0.75;

impl NavigatorParams {
    /// The tolerances of success.
    pub fn tolerance(&self) -> Tolerance {
        Tolerance {
            xy: self.xy_goal_tolerance,
            yaw: self.yaw_goal_tolerance,
        }
    }
}

impl Default for NavigatorParams {
    fn default() -> Self {
        NavigatorParams {
            world_file: String::new(),
            global_frame: "odom".into(),
            robot_base_frame: "base_link".into(),
            transform_tolerance: 0.1,
            control_rate: 50.0,
            trigger: ControlTrigger::Odometry,
            stamped_cmd_vel: false,
            xy_goal_tolerance: 0.01,
            yaw_goal_tolerance: 0.01,
            goal_check_samples: DEFAULT_GOAL_CHECK_SAMPLES,
            odom_timeout: 0.5,
            failure_tolerance: 5.0,
            progress_timeout: 30.0,
            controller: ControllerConfig::default(),
            plan_rate: 2.0,
            plan_horizon: 30.0,
            map_resolution: 0.05,
            autostart: true,
            collision_topic: String::new(),
        }
    }
}

impl Parameters for NavigatorParams {
    /// The node's parameters in the order they are declared; the controller's between the
    /// tolerances and the plan's.
    fn params() -> Vec<Param<Self>> {
        use Rule::{Any, NonNegative, OneOf, Positive, Within};
        type N = NavigatorParams;
        // A table: one parameter a line.
        #[rustfmt::skip]
        let head = vec![
            Param::new("world_file", Any, true, "world YAML (overridden by --world)", |n: &N| &n.world_file, |n| &mut n.world_file),
            Param::new("global_frame", Any, true, "frame of the world file, goals, the pose and markers; the pose comes from odometry in this frame, else through TF", |n: &N| &n.global_frame, |n| &mut n.global_frame),
            Param::new("robot_base_frame", Any, true, "the robot's frame (odometry's child_frame_id)", |n: &N| &n.robot_base_frame, |n| &mut n.robot_base_frame),
            Param::new("transform_tolerance", NonNegative, false, "how old a transform from TF may be, s", |n: &N| &n.transform_tolerance, |n| &mut n.transform_tolerance),
            Param::new("control_rate", Positive, true, "control loop rate, Hz", |n: &N| &n.control_rate, |n| &mut n.control_rate),
            Param::new("control_trigger", OneOf(&["odometry", "timer"]), true, "odometry (a command per odometry message, at most 1/(0.75/control_rate) Hz; the timer stops a stale robot) | timer (a command per control_rate tick)", |n: &N| &n.trigger, |n| &mut n.trigger),
            Param::new("stamped_cmd_vel", Any, true, "publish geometry_msgs/TwistStamped instead of Twist", |n: &N| &n.stamped_cmd_vel, |n| &mut n.stamped_cmd_vel),
            Param::new("xy_goal_tolerance", Positive, false, "position tolerance of success, m", |n: &N| &n.xy_goal_tolerance, |n| &mut n.xy_goal_tolerance),
            Param::new("yaw_goal_tolerance", Positive, false, "heading tolerance of success, rad", |n: &N| &n.yaw_goal_tolerance, |n| &mut n.yaw_goal_tolerance),
            Param::new("goal_check_samples", Within(1.0, 1000.0), false, "odometry messages in a row within the tolerances before a goal succeeds (one noisy message inside is not enough)", |n: &N| &n.goal_check_samples, |n| &mut n.goal_check_samples),
            Param::new("odom_timeout", Positive, false, "odometry older than this stops the robot, s", |n: &N| &n.odom_timeout, |n| &mut n.odom_timeout),
            Param::new("failure_tolerance", NonNegative, false, "odometry stale this long aborts a navigate_to_pose goal (TIMEOUT), s", |n: &N| &n.failure_tolerance, |n| &mut n.failure_tolerance),
            Param::new("progress_timeout", NonNegative, false, "a navigate_to_pose goal whose potential has not fallen by 0.1 % for this long is aborted, s (0: never)", |n: &N| &n.progress_timeout, |n| &mut n.progress_timeout),
        ];
        #[rustfmt::skip]
        let tail = vec![
            Param::new("plan_rate", Positive, false, "how often ~/plan is published, Hz", |n: &N| &n.plan_rate, |n| &mut n.plan_rate),
            Param::new("plan_horizon", NonNegative, false, "how far ~/plan looks ahead, s", |n: &N| &n.plan_horizon, |n| &mut n.plan_horizon),
            Param::new("map_resolution", Positive, true, "cell size of ~/map (the inflated free space), m", |n: &N| &n.map_resolution, |n| &mut n.map_resolution),
            Param::new("autostart", Any, true, "configure and activate at start (false: wait for a lifecycle manager)", |n: &N| &n.autostart, |n| &mut n.autostart),
            Param::new("collision_topic", Any, true, "std_msgs/Bool topic whose true reports a collision: the robot stops, a navigate_to_pose goal is aborted (empty: none)", |n: &N| &n.collision_topic, |n| &mut n.collision_topic),
        ];
        let controller = ControllerConfig::params()
            .into_iter()
            .filter(|p| !p.file_only)
            .map(|p| p.lift(|n: &N| &n.controller, |n| &mut n.controller));
        head.into_iter().chain(controller).chain(tail).collect()
    }
}

/// What the navigator is doing, as `~/state` shows it.
#[derive(Debug, Clone, PartialEq)]
pub enum NavState {
    /// No goal has been given yet.
    Idle,
    /// Driving to the goal in step 1 (θ_d = 0).
    Navigating,
    /// Steps 2-4 of Sect. 3.3 at a saddle S_i.
    EscapingSaddle,
    /// The sampled controller's watchdog found no descent and runs a stall manoeuvre.
    EscapingStall,
    /// The goal was reached within the tolerances; the robot stops.
    Succeeded,
    /// The goal was canceled; the robot stops.
    Canceled,
    /// A goal was taken; its critical points are being computed. The robot stands still.
    Planning,
    /// Waiting for (good) odometry while a goal is active.
    StaleOdom,
    /// The last goal was refused, for the reason given; the robot stops.
    Refused(GoalRefused),
    /// An action goal was given up, for the reason given; the robot stops.
    Aborted(Failure),
    /// No pose in `global_frame`: TF cannot bring odometry into it. The robot stops.
    NoTransform(TfError),
}

/// Where a goal came from, which decides what a failure does to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalOrigin {
    /// `goal_pose`: the goal waits out stale odometry and is never aborted.
    Topic,
    /// `navigate_to_pose`: the goal is aborted after `failure_tolerance` s of stale odometry
    /// or `progress_timeout` s without progress.
    Action,
}

/// Why an action goal was aborted; `Display` is the `error_msg` and the state's reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Failure {
    /// Odometry stale (the state `stale_odom`) for longer than `failure_tolerance`.
    #[error("odometry stale or missing for {seconds:.1} s (failure_tolerance {tolerance} s)")]
    OdomStale {
        /// How long it has been stale, s.
        seconds: f64,
        /// `failure_tolerance`, s.
        tolerance: f64,
    },
    /// No pose through TF for longer than `failure_tolerance`.
    #[error("no transform for {seconds:.1} s (failure_tolerance {tolerance} s): {error}")]
    Transform {
        /// The latest reason.
        error: TfError,
        /// How long, s.
        seconds: f64,
        /// `failure_tolerance`, s.
        tolerance: f64,
    },
    /// A collision was reported on `collision_topic`.
    #[error("collision reported on {topic}")]
    Collision {
        /// The topic.
        topic: String,
    },
    /// The navigator was deactivated (or shut down) while the goal was driven.
    #[error("the navigator was deactivated")]
    Deactivated,
    /// Ṽ has not fallen by [`PROGRESS_FRACTION`] for longer than `progress_timeout`.
    #[error("no progress: the potential {potential:.3e} has not fallen by 0.1 % in {seconds:.1} s (progress_timeout {timeout} s)")]
    NoProgress {
        /// Ṽ now.
        potential: f64,
        /// Since the last progress, s.
        seconds: f64,
        /// `progress_timeout`, s.
        timeout: f64,
    },
}

/// How a goal that passed [`Navigator::begin_goal`] ended.
#[derive(Debug, Clone, PartialEq)]
pub enum GoalEnd {
    /// Reached within the tolerances.
    Succeeded,
    /// Canceled (`~/cancel`, or the action's cancel).
    Canceled,
    /// Superseded by a newer goal.
    Preempted,
    /// Refused once planned: the world has no certified navigation function for it.
    Refused(GoalRefused),
    /// Given up (action goals only).
    Aborted(Failure),
}

/// A goal's end, for the goal numbered `seq` by [`GoalRequest::seq`].
#[derive(Debug, Clone, PartialEq)]
pub struct Ended {
    /// The goal's number.
    pub seq: u64,
    /// How it ended.
    pub end: GoalEnd,
}

/// Why a goal is not driven; `Display` is the reason `~/state` and the log give.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GoalRefused {
    /// The goal's frame cannot be brought into the global frame.
    #[error("goal frame '{frame}' cannot be brought into global_frame '{global_frame}': {error}")]
    Frame {
        /// The goal's frame.
        frame: String,
        /// The navigator's `global_frame`.
        global_frame: String,
        /// What TF lacks.
        error: Box<TfError>,
    },
    /// A coordinate is NaN or infinite.
    #[error("goal {field} = {value} is not finite")]
    NotFinite {
        /// `x`, `y`, `yaw` or a component of the orientation, `orientation.w` say.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// The orientation quaternion is too short to be normalised (the all-zero quaternion).
    #[error("goal orientation (x {x}, y {y}, z {z}, w {w}) has length {norm:e}: not a rotation")]
    Orientation {
        /// Its components.
        x: f64,
        /// y.
        y: f64,
        /// z.
        z: f64,
        /// w.
        w: f64,
        /// Its length.
        norm: f64,
    },
    /// The world has no usable navigation function for the goal (in an obstacle, outside the
    /// workspace, minima besides the goal for every κ): the field, its value and the rule, as
    /// [`WorldError::Invalid`] gives them.
    #[error("{field} = {value}: {reason}")]
    World {
        /// The field, e.g. `goal`.
        field: String,
        /// Its value.
        value: String,
        /// The rule it breaks.
        reason: String,
    },
    /// No κ and λ_s make V_n a navigation function for the goal: the failed check, where, and
    /// what to change.
    #[error(transparent)]
    Uncertified(Box<Uncertified>),
    /// The planning task ended without a result (it panicked or was aborted).
    #[error("planning failed: {0}")]
    Planning(String),
    /// Canceled (or superseded) while its critical points were being computed.
    #[error("the goal was canceled while it was prepared")]
    Canceled,
    /// The navigator is not active (its lifecycle state is `state`).
    #[error("the navigator is not active (lifecycle state {state}): activate it first")]
    Inactive {
        /// The lifecycle state's label.
        state: &'static str,
    },
}

impl From<WorldError> for GoalRefused {
    fn from(e: WorldError) -> Self {
        match e {
            WorldError::Invalid {
                field,
                value,
                reason,
            } => GoalRefused::World {
                field,
                value,
                reason,
            },
            // Building a goal's scenario reads no file; should a future check do so, its
            // message is kept whole.
            other => GoalRefused::World {
                field: "world".into(),
                value: String::new(),
                reason: other.to_string(),
            },
        }
    }
}

impl From<GoalError> for GoalRefused {
    fn from(e: GoalError) -> Self {
        match e {
            GoalError::World(e) => e.into(),
            GoalError::Uncertified(u) => GoalRefused::Uncertified(u),
        }
    }
}

impl fmt::Display for NavState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NavState::Idle => write!(f, "idle"),
            NavState::Navigating => write!(f, "navigating"),
            NavState::EscapingSaddle => write!(f, "escaping_saddle"),
            NavState::EscapingStall => write!(f, "escaping_stall"),
            NavState::Succeeded => write!(f, "succeeded"),
            NavState::Canceled => write!(f, "canceled"),
            NavState::Planning => write!(f, "planning"),
            NavState::StaleOdom => write!(f, "stale_odom"),
            NavState::Refused(r) => write!(f, "refused: {r}"),
            NavState::Aborted(r) => write!(f, "aborted: {r}"),
            NavState::NoTransform(e) => write!(f, "tf_error: {e}"),
        }
    }
}

/// Quaternions shorter than this are refused as goal orientations.
pub const MIN_QUATERNION_NORM: f64 = 1e-6;

/// The yaw of a goal orientation given as a quaternion `[x, y, z, w]` of any length (the
/// rotation about z in the z-y-x convention): refused if a component is not finite or the
/// quaternion is too short to be normalised.
pub fn goal_yaw(q: [f64; 4]) -> Result<f64, GoalRefused> {
    let names = [
        "orientation.x",
        "orientation.y",
        "orientation.z",
        "orientation.w",
    ];
    for (field, value) in names.into_iter().zip(q) {
        if !value.is_finite() {
            return Err(GoalRefused::NotFinite { field, value });
        }
    }
    let [x, y, z, w] = q;
    let norm = nalgebra::Quaternion::new(w, x, y, z).norm();
    if norm < MIN_QUATERNION_NORM {
        return Err(GoalRefused::Orientation { x, y, z, w, norm });
    }
    Ok(crate::model::unicycle::quaternion_yaw(x, y, z, w))
}

/// A checked goal waiting for its navigation function and critical points.
#[derive(Debug, Clone)]
pub struct GoalRequest {
    world: World,
    goal: State,
    config: ControllerConfig,
    /// The goal's number: its [`Ended`] carries it.
    pub seq: u64,
}

impl GoalRequest {
    /// Builds V and finds its critical points for the goal (tens of milliseconds).
    pub fn into_scenario(self) -> Result<Scenario, GoalRefused> {
        Ok(Scenario::from_config(self.world, self.goal, self.config)?)
    }
}

/// The latest odometry, heading unwrapped.
#[derive(Debug, Clone, Copy)]
struct Odom {
    t: f64,
    z: State,
}

#[derive(Debug, Clone)]
struct ActiveGoal {
    sc: Arc<Scenario>,
    /// Goal heading, unwrapped against the first odometry after the goal.
    heading: Option<f64>,
    ctl: SampledController,
    seq: u64,
    origin: GoalOrigin,
    /// Since when odometry is stale, while it is.
    stale_since: Option<f64>,
    /// The lowest Ṽ so far that counted as progress, and when.
    progress: Option<(f64, f64)>,
    /// Odometry messages in a row within the tolerances.
    check: GoalCheck,
}

/// One control cycle's output.
#[derive(Debug, Clone, PartialEq)]
pub struct Tick {
    /// (v, ω), m/s and rad/s; zero unless a goal is being driven.
    pub u: Vector2<f64>,
    /// What the navigator is doing after the cycle.
    pub state: NavState,
    /// Ṽ at the pose, while a goal is active.
    pub potential: Option<f64>,
}

/// The navigator: one world, at most one goal.
#[derive(Debug, Clone)]
pub struct Navigator {
    world: World,
    params: NavigatorParams,
    goal: Option<ActiveGoal>,
    odom: Option<Odom>,
    /// Mean time between odometry messages (exponential average), s.
    odom_period: Option<f64>,
    /// When the last command was computed.
    last_command: Option<f64>,
    state: NavState,
    /// The state last shown on `~/state`.
    shown: Option<NavState>,
    /// Cycles left in which a stop is repeated.
    stop_repeats: u32,
    /// When the next `~/plan` is due.
    next_plan: f64,
    /// Reports of bad odometry.
    odom_reports: Throttle,
    /// The number of the latest goal that passed [`begin_goal`](Self::begin_goal).
    seq: u64,
    /// The goal being planned: its number and origin.
    planning: Option<(u64, GoalOrigin)>,
    /// Goals that ended and were not yet [taken](Self::take_ended).
    ended: Vec<Ended>,
    /// The frames from `tf` and `tf_static`.
    tf: TfBuffer,
    /// Why the latest odometry gave no pose in the global frame, while that lasts.
    no_pose: Option<TfError>,
    /// The lifecycle state, unless active: goals are refused and no command is computed.
    inactive: Option<&'static str>,
}

/// Control cycles for which a stop is repeated after a goal ends, so that a best-effort
/// subscriber cannot miss it.
pub const STOP_REPEATS: u32 = 5;

/// Bad odometry is reported at most once in this many seconds, not once per message.
pub const ODOM_REPORT_INTERVAL: f64 = 2.0;

/// What one control cycle asks the node to publish.
#[derive(Debug, Clone, PartialEq)]
pub struct Cycle {
    /// The `cmd_vel` to publish, if any: the command while a goal was active, else a
    /// repeated stop.
    pub command: Option<Vector2<f64>>,
    /// Ṽ at the pose, while a goal was active.
    pub potential: Option<f64>,
    /// A `~/plan` is due (the node starts one unless one is still running, then calls
    /// [`Navigator::plan_started`]).
    pub plan_due: bool,
    /// The goal was reached in this cycle.
    pub reached: bool,
    /// Odometry went stale (or is still missing) in this cycle, and `~/state` did not say so yet.
    pub went_stale: bool,
}

/// Odometry that was not taken. `Display` is the log line; each variant's `report` says
/// whether to log it now ([`ODOM_REPORT_INTERVAL`] since the last report).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum OdomRejected {
    /// A field is not finite (the pose goes stale after `odom_timeout`).
    #[error("odometry {field} = {value}: not finite, ignored")]
    NotFinite {
        /// `x`, `y`, `yaw` or a component of the pose, `pose.pose.orientation.w` say.
        field: &'static str,
        /// Its value.
        value: f64,
        /// Report it now.
        report: bool,
    },
    /// The orientation is not a rotation (the all-zero quaternion).
    #[error("odometry pose.pose.orientation has length {norm:e}: not a rotation, ignored")]
    Orientation {
        /// Its length.
        norm: f64,
        /// Report it now.
        report: bool,
    },
    /// The odometry is of another frame than the robot's.
    #[error("odometry child_frame_id '{child}' is not robot_base_frame '{base}': ignored")]
    Frame {
        /// Its `child_frame_id`.
        child: String,
        /// `robot_base_frame`.
        base: String,
        /// Report it now.
        report: bool,
    },
    /// TF cannot bring the odometry's frame into the global frame: the robot stops now.
    #[error("odometry in '{frame}': no pose in global_frame '{global}': {error}; stopping")]
    Transform {
        /// The odometry's `header.frame_id`.
        frame: String,
        /// `global_frame`.
        global: String,
        /// What TF lacks.
        error: Box<TfError>,
        /// Report it now.
        report: bool,
    },
}

impl OdomRejected {
    /// Whether to log it now.
    pub fn report(&self) -> bool {
        match self {
            OdomRejected::NotFinite { report, .. }
            | OdomRejected::Orientation { report, .. }
            | OdomRejected::Frame { report, .. }
            | OdomRejected::Transform { report, .. } => *report,
        }
    }
}

impl Navigator {
    /// A navigator in `world` with the settings `params`, idle.
    pub fn new(world: World, params: NavigatorParams) -> Self {
        Navigator {
            world,
            params,
            goal: None,
            odom: None,
            odom_period: None,
            last_command: None,
            state: NavState::Idle,
            shown: None,
            stop_repeats: 0,
            next_plan: f64::NEG_INFINITY,
            odom_reports: Throttle::new(ODOM_REPORT_INTERVAL),
            seq: 0,
            planning: None,
            ended: Vec::new(),
            tf: TfBuffer::default(),
            no_pose: None,
            inactive: None,
        }
    }

    /// The world goals are planned in.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Plans later goals in `world` (a lifecycle `configure` reads the world file again).
    pub fn set_world(&mut self, world: World) {
        self.world = world;
    }

    /// The settings in force.
    pub fn params(&self) -> &NavigatorParams {
        &self.params
    }

    /// What the navigator is doing now.
    pub fn state(&self) -> &NavState {
        &self.state
    }

    /// The active goal's scenario (V, critical points), if any.
    pub fn scenario(&self) -> Option<&Arc<Scenario>> {
        self.goal.as_ref().map(|g| &g.sc)
    }

    /// Changes gains and limits at run time; refuses invalid values and keeps the old ones.
    pub fn set_params(&mut self, p: NavigatorParams) -> Result<(), ParamError> {
        p.check_all()?;
        if let Some(g) = &mut self.goal {
            if p.controller != g.sc.config() {
                let t = g.ctl.clock;
                let mut sup = g.ctl.supervisor.clone();
                sup.params = p.controller.escape;
                g.ctl = SampledController::new(p.controller.sampled, p.controller.limits, sup);
                g.ctl.clock = t;
                g.sc = Arc::new(g.sc.with_config(p.controller));
            }
        }
        self.params = p;
        Ok(())
    }

    /// A transform from `tf` (stamped, s) or `tf_static` (`stamp` None): `parent` -> `child`,
    /// translation and quaternion `[x, y, z, w]`.
    pub fn on_transform(
        &mut self,
        parent: &str,
        child: &str,
        stamp: Option<f64>,
        translation: [f64; 3],
        rotation: [f64; 4],
    ) -> Result<(), TfError> {
        let t = frames::transform(translation, rotation).ok_or_else(|| TfError::Invalid {
            parent: parent.into(),
            child: child.into(),
            reason: format!("not finite or not a rotation: {translation:?}, {rotation:?}"),
        })?;
        self.tf.set(parent, child, stamp, t)
    }

    /// Odometry at time `now`: the pose of `child` (empty: `robot_base_frame`) in `frame`
    /// (empty: `global_frame`). In `global_frame` it is the pose; in another frame, TF's
    /// latest `global_frame` -> `frame` (at most `transform_tolerance` old) carries it there,
    /// and where TF cannot, the pose is dropped and the robot stops ([`NavState::NoTransform`]).
    /// Returns whether it starts a control cycle, as [`on_odom`](Self::on_odom).
    pub fn on_odometry(
        &mut self,
        now: f64,
        frame: &str,
        child: &str,
        position: [f64; 3],
        orientation: [f64; 4],
    ) -> Result<bool, OdomRejected> {
        let names = [
            "pose.pose.position.x",
            "pose.pose.position.y",
            "pose.pose.position.z",
            "pose.pose.orientation.x",
            "pose.pose.orientation.y",
            "pose.pose.orientation.z",
            "pose.pose.orientation.w",
        ];
        let values = position.iter().chain(&orientation).copied();
        if let Some((field, value)) = names.into_iter().zip(values).find(|(_, v)| !v.is_finite()) {
            let report = self.odom_reports.ready(now).is_some();
            return Err(OdomRejected::NotFinite {
                field,
                value,
                report,
            });
        }
        let base = &self.params.robot_base_frame;
        if !child.is_empty() && child.trim_start_matches('/') != base.trim_start_matches('/') {
            return Err(OdomRejected::Frame {
                child: child.into(),
                base: base.clone(),
                report: self.odom_reports.ready(now).is_some(),
            });
        }
        let Some(pose) = frames::transform(position, orientation) else {
            let [x, y, z, w] = orientation;
            return Err(OdomRejected::Orientation {
                norm: nalgebra::Quaternion::new(w, x, y, z).norm(),
                report: self.odom_reports.ready(now).is_some(),
            });
        };
        let global = self.params.global_frame.as_str();
        let frame = if frame.is_empty() { global } else { frame };
        let pose = if frame.trim_start_matches('/') == global.trim_start_matches('/') {
            pose
        } else {
            match self
                .tf
                .lookup_fresh(global, frame, now, self.params.transform_tolerance)
            {
                Ok(t) => t * pose,
                Err(error) => {
                    self.odom = None;
                    // The first reason stays while it lasts (the state does not change with
                    // the age of a stale transform).
                    self.no_pose.get_or_insert(error.clone());
                    return Err(OdomRejected::Transform {
                        frame: frame.into(),
                        global: global.into(),
                        error: Box::new(error),
                        report: self.odom_reports.ready(now).is_some(),
                    });
                }
            }
        };
        let z = frames::planar(&pose);
        self.on_odom(now, z.x, z.y, z.z)
    }

    /// Takes the pose (x, y, yaw) in `global_frame` at time `now`; returns whether it starts a
    /// control cycle ([`command_due`](Self::command_due)). A pose that is not finite is refused
    /// and counts as stale.
    pub fn on_odom(&mut self, now: f64, x: f64, y: f64, yaw: f64) -> Result<bool, OdomRejected> {
        for (name, v) in [("x", x), ("y", y), ("yaw", yaw)] {
            if !v.is_finite() {
                return Err(OdomRejected::NotFinite {
                    field: name,
                    value: v,
                    report: self.odom_reports.ready(now).is_some(),
                });
            }
        }
        self.no_pose = None;
        let theta = match self.odom {
            Some(o) => o.z.z + wrap_angle(yaw - o.z.z),
            None => yaw,
        };
        if let Some(o) = self.odom {
            let dt = now - o.t;
            if dt > 0.0 && dt <= self.params.odom_timeout {
                self.odom_period = Some(self.odom_period.map_or(dt, |p| 0.9 * p + 0.1 * dt));
            }
        }
        self.odom = Some(Odom {
            t: now,
            z: State::new(x, y, theta),
        });
        Ok(self.command_due(now))
    }

    /// A new goal preempts the old one. Refused goals stop the robot; the reason is returned.
    pub fn on_goal(
        &mut self,
        origin: GoalOrigin,
        frame: &str,
        x: f64,
        y: f64,
        yaw: f64,
    ) -> Result<&CriticalReport, GoalRefused> {
        let (sin, cos) = (0.5 * yaw).sin_cos();
        let request = self.begin_goal(origin, frame, x, y, [0.0, 0.0, sin, cos])?;
        let seq = request.seq;
        let planned = request.into_scenario();
        self.finish_goal(seq, planned)
    }

    /// First half of [`on_goal`](Self::on_goal): drops the old goal (it ends
    /// [`GoalEnd::Preempted`]), checks the new one's frame (empty: the world frame), position
    /// and `orientation` (a quaternion `[x, y, z, w]`, [`goal_yaw`]), and returns the (slow)
    /// planning work to do, maybe on another thread.
    pub fn begin_goal(
        &mut self,
        origin: GoalOrigin,
        frame: &str,
        x: f64,
        y: f64,
        orientation: [f64; 4],
    ) -> Result<GoalRequest, GoalRefused> {
        self.end_goal(GoalEnd::Preempted);
        if let Some(state) = self.inactive {
            let r = GoalRefused::Inactive { state };
            self.state = NavState::Refused(r.clone());
            return Err(r);
        }
        let global = self.params.global_frame.as_str();
        let frame = if frame.is_empty() { global } else { frame };
        let check = || {
            for (field, value) in [("x", x), ("y", y)] {
                if !value.is_finite() {
                    return Err(GoalRefused::NotFinite { field, value });
                }
            }
            let yaw = goal_yaw(orientation)?;
            if frame.trim_start_matches('/') == global.trim_start_matches('/') {
                return Ok(State::new(x, y, yaw));
            }
            // Another frame: TF's latest transform brings the goal into the global frame.
            let (t, _) = self
                .tf
                .lookup(global, frame)
                .map_err(|error| GoalRefused::Frame {
                    frame: frame.into(),
                    global_frame: global.into(),
                    error: Box::new(error),
                })?;
            Ok(frames::planar(
                &(t * frames::from_planar(&State::new(x, y, yaw))),
            ))
        };
        let goal = match check() {
            Ok(goal) => goal,
            Err(r) => {
                self.state = NavState::Refused(r.clone());
                return Err(r);
            }
        };
        self.state = NavState::Planning;
        self.seq += 1;
        self.planning = Some((self.seq, origin));
        Ok(GoalRequest {
            world: self.world.clone(),
            goal,
            config: self.params.controller,
            seq: self.seq,
        })
    }

    /// Ends the goal being driven or planned, if any, with `end`.
    fn end_goal(&mut self, end: GoalEnd) -> bool {
        let seq = match (self.goal.take(), self.planning.take()) {
            (Some(g), _) => g.seq,
            (None, Some((seq, _))) => seq,
            (None, None) => return false,
        };
        self.ended.push(Ended { seq, end });
        true
    }

    /// A collision report (`collision_topic`): the goal, whatever its origin, is given up and
    /// the robot stops. Whether a goal was driven.
    pub fn on_collision(&mut self) -> bool {
        if self.goal.is_none() {
            return false;
        }
        let topic = self.params.collision_topic.clone();
        self.abort(Failure::Collision { topic });
        true
    }

    /// Takes the node's lifecycle state: `None` when active, else its label (`inactive`,
    /// ...). Leaving the active state stops the robot: a driven goal is aborted
    /// ([`Failure::Deactivated`]), a goal being planned is dropped.
    pub fn set_inactive(&mut self, state: Option<&'static str>) {
        if state.is_some() && self.inactive.is_none() {
            if self.goal.is_some() {
                self.abort(Failure::Deactivated);
            } else if self.end_goal(GoalEnd::Aborted(Failure::Deactivated)) {
                self.state = NavState::Aborted(Failure::Deactivated);
            }
        }
        self.inactive = state;
    }

    /// The goals that ended since the last call, oldest first.
    pub fn take_ended(&mut self) -> Vec<Ended> {
        std::mem::take(&mut self.ended)
    }

    /// Second half of [`on_goal`](Self::on_goal): takes the planned goal numbered `seq`, or
    /// refuses it; a plan that arrives after a [`cancel`](Self::cancel) or a newer goal is not
    /// taken.
    pub fn finish_goal(
        &mut self,
        seq: u64,
        planned: Result<Scenario, GoalRefused>,
    ) -> Result<&CriticalReport, GoalRefused> {
        let Some((seq, origin)) = self.planning.filter(|p| p.0 == seq) else {
            // Canceled (or superseded) while it was prepared: not taken.
            return Err(GoalRefused::Canceled);
        };
        self.planning = None;
        let sc = match planned {
            Ok(sc) => Arc::new(sc),
            Err(r) => {
                self.state = NavState::Refused(r.clone());
                self.ended.push(Ended {
                    seq,
                    end: GoalEnd::Refused(r.clone()),
                });
                return Err(r);
            }
        };
        self.goal = Some(ActiveGoal {
            ctl: sc.sampled_controller(0.0),
            sc,
            heading: None,
            seq,
            origin,
            stale_since: None,
            progress: None,
            check: GoalCheck::new(self.params.goal_check_samples),
        });
        self.state = NavState::Navigating;
        self.next_plan = f64::NEG_INFINITY;
        Ok(&self.goal.as_ref().expect("just set").sc.critical)
    }

    /// Drops the goal (or the one being planned) and stops; whether there was one.
    pub fn cancel(&mut self) -> bool {
        let had = self.end_goal(GoalEnd::Canceled);
        if had {
            self.state = NavState::Canceled;
        }
        had
    }

    /// The number of the goal being driven, or planned.
    pub fn goal_seq(&self) -> Option<u64> {
        self.goal
            .as_ref()
            .map(|g| g.seq)
            .or(self.planning.map(|(seq, _)| seq))
    }

    /// Recoveries of the goal being driven so far: saddle escapes and stall manoeuvres.
    pub fn recoveries(&self) -> usize {
        self.goal
            .as_ref()
            .map_or(0, |g| g.ctl.escapes + g.ctl.stalls)
    }

    /// The latest pose from odometry (heading unwrapped), if any.
    pub fn pose(&self) -> Option<State> {
        self.odom.map(|o| o.z)
    }

    /// A control cycle at `now`, started by the timer or by odometry; `None` when the timer
    /// has nothing to do ([`on_timer`](Self::on_timer)).
    pub fn cycle(&mut self, now: f64, started_by: ControlTrigger) -> Option<Cycle> {
        let driving = self.goal.is_some();
        let tick = match started_by {
            ControlTrigger::Timer => self.on_timer(now)?,
            ControlTrigger::Odometry => self.tick(now),
        };
        let mut c = Cycle {
            command: None,
            potential: None,
            plan_due: false,
            reached: driving && tick.state == NavState::Succeeded,
            went_stale: tick.state == NavState::StaleOdom
                && self.shown.as_ref() != Some(&NavState::StaleOdom),
        };
        if driving {
            c.command = Some(tick.u);
            c.potential = tick.potential;
            c.plan_due = now >= self.next_plan;
            self.stop_repeats = STOP_REPEATS;
        } else if self.stop_repeats > 0 {
            c.command = Some(Vector2::zeros());
            self.stop_repeats -= 1;
        }
        Some(c)
    }

    /// A `~/plan` was started at `now`: the next is due 1/`plan_rate` later.
    pub fn plan_started(&mut self, now: f64) {
        self.next_plan = now + 1.0 / self.params.plan_rate;
    }

    /// The state to show on `~/state`, if it changed since the last call.
    pub fn state_to_show(&mut self) -> Option<NavState> {
        if self.shown.as_ref() == Some(&self.state) {
            return None;
        }
        self.shown = Some(self.state.clone());
        self.shown.clone()
    }

    /// With [`ControlTrigger::Odometry`]: whether odometry taken at `now` starts a control cycle.
    pub fn command_due(&self, now: f64) -> bool {
        self.params.trigger == ControlTrigger::Odometry
            && self
                .last_command
                .is_none_or(|t| now - t >= MIN_SPACING_IN_PERIODS / self.params.control_rate)
    }

    /// How long the next command will be held, s: 1/`control_rate` on the timer; with
    /// odometry, until the first odometry message (period P) at least
    /// [`MIN_SPACING_IN_PERIODS`]/`control_rate` later, P ⌈MIN_SPACING_IN_PERIODS/(P control_rate)⌉
    /// (at least P, at most `odom_timeout`).
    pub fn hold_time(&self) -> f64 {
        let period = 1.0 / self.params.control_rate;
        match (self.params.trigger, self.odom_period) {
            (ControlTrigger::Odometry, Some(p)) => {
                let h = p * (MIN_SPACING_IN_PERIODS * period / p).ceil().max(1.0);
                h.min(self.params.odom_timeout)
            }
            _ => period,
        }
    }

    /// The timer's cycle at `now`: a control cycle with [`ControlTrigger::Timer`]; with
    /// [`ControlTrigger::Odometry`] only the stop (or the state) when no odometry-driven command is
    /// due: no goal, or odometry older than `odom_timeout`.
    pub fn on_timer(&mut self, now: f64) -> Option<Tick> {
        let fresh = self
            .odom
            .is_some_and(|o| now - o.t <= self.params.odom_timeout);
        if self.params.trigger == ControlTrigger::Odometry && self.goal.is_some() && fresh {
            return None;
        }
        Some(self.tick(now))
    }

    /// One control cycle at time `now`.
    pub fn tick(&mut self, now: f64) -> Tick {
        let h = self.hold_time();
        let stop = |state: NavState, potential| Tick {
            u: Vector2::zeros(),
            state,
            potential,
        };
        let Some(g) = &mut self.goal else {
            return stop(self.state.clone(), None);
        };
        let odom = match self.odom {
            Some(o) if now - o.t <= self.params.odom_timeout => o,
            _ => {
                let since = *g.stale_since.get_or_insert(now);
                let (seconds, tolerance) = (now - since, self.params.failure_tolerance);
                self.state = match &self.no_pose {
                    Some(e) => NavState::NoTransform(e.clone()),
                    None => NavState::StaleOdom,
                };
                if g.origin == GoalOrigin::Action && seconds > tolerance {
                    self.abort(match self.no_pose.clone() {
                        Some(error) => Failure::Transform {
                            error,
                            seconds,
                            tolerance,
                        },
                        None => Failure::OdomStale { seconds, tolerance },
                    });
                }
                return stop(self.state.clone(), None);
            }
        };
        g.stale_since = None;
        let heading = match g.heading {
            Some(h) => h,
            None => {
                let h = g.sc.goal_heading(odom.z.z);
                g.ctl = g.sc.sampled_controller(h);
                g.heading = Some(h);
                h
            }
        };
        let z = odom.z;
        let tolerance = self.params.tolerance();
        let within = |z: &State| tolerance.contains(g.sc.goal_errors(heading, z));
        // Arrived only if the held command, run until the stop takes effect (at most one hold
        // time), does not carry the robot out of the tolerances again, for
        // `goal_check_samples` messages in a row.
        if g.check
            .observe(odom.t, within(&z) && within(&arc(&z, &g.ctl.held(), h)))
        {
            let v = g.sc.nf.v(&nalgebra::Vector3::new(z.x, z.y, z.z - heading));
            self.end_goal(GoalEnd::Succeeded);
            self.state = NavState::Succeeded;
            return stop(NavState::Succeeded, Some(v));
        }
        self.last_command = Some(now);
        let sc = &g.sc;
        let cmd = g.ctl.sample(sc, &z, h, |_| {});
        let best = g.progress.get_or_insert((cmd.v, now));
        if cmd.v < best.0 * (1.0 - PROGRESS_FRACTION) {
            *best = (cmd.v, now);
        }
        let (seconds, timeout) = (now - best.1, self.params.progress_timeout);
        if g.origin == GoalOrigin::Action && timeout > 0.0 && seconds > timeout {
            self.abort(Failure::NoProgress {
                potential: cmd.v,
                seconds,
                timeout,
            });
            return stop(self.state.clone(), Some(cmd.v));
        }
        self.state = match g.ctl.supervisor.step {
            _ if cmd.manoeuvre => NavState::EscapingStall,
            Step::Descend => NavState::Navigating,
            _ => NavState::EscapingSaddle,
        };
        Tick {
            u: cmd.u,
            state: self.state.clone(),
            potential: Some(cmd.v),
        }
    }

    /// The navigator's health at `now`, given `lateness`, the latest control cycles' worst
    /// lateness (s). ERROR: odometry older than `odom_timeout` (or none) while a goal is
    /// driven, or no pose through TF; WARN: the same while idle, odometry slower than half of
    /// `control_rate` (with the odometry trigger), cycles later than one period, the last goal
    /// refused or aborted.
    pub fn diagnosis(&self, now: f64, lateness: f64) -> Diagnosis {
        let (p, mut d) = (&self.params, Diagnosis::default());
        let driving = self.goal.is_some();
        let stale = if driving { Level::Error } else { Level::Warn };
        d.value("state", &self.state);
        match self.odom {
            Some(o) => {
                let age = now - o.t;
                d.value("odometry age (s)", format!("{age:.3}"));
                if age > p.odom_timeout {
                    let msg = format!(
                        "odometry {age:.1} s old (odom_timeout {} s)",
                        p.odom_timeout
                    );
                    d.check(stale, msg);
                }
            }
            None => {
                d.value("odometry age (s)", "none");
                if self.no_pose.is_none() {
                    d.check(stale, "no odometry");
                }
            }
        }
        if let Some(period) = self.odom_period {
            let hz = 1.0 / period;
            d.value("odometry rate (Hz)", format!("{hz:.1}"));
            if p.trigger == ControlTrigger::Odometry && hz < 0.5 * p.control_rate {
                let msg = format!(
                    "odometry at {hz:.1} Hz, below half of control_rate {} Hz",
                    p.control_rate
                );
                d.check(Level::Warn, msg);
            }
        }
        let period = 1.0 / p.control_rate;
        d.value(
            "control cycle lateness (ms)",
            format!("{:.1}", lateness * 1e3),
        );
        if lateness > period {
            let msg = format!(
                "control cycles up to {:.0} ms late (period {:.0} ms)",
                lateness * 1e3,
                period * 1e3
            );
            d.check(Level::Warn, msg);
        }
        match &self.no_pose {
            Some(e) => {
                d.value("tf", e);
                d.check(Level::Error, format!("no pose in {}: {e}", p.global_frame));
            }
            None => d.value("tf", "ok"),
        }
        match &self.state {
            NavState::Refused(r) => d.check(Level::Warn, format!("last goal refused: {r}")),
            NavState::Aborted(f) => d.check(Level::Warn, format!("last goal aborted: {f}")),
            _ => {}
        }
        if let Some(g) = &self.goal {
            let (z, c) = (g.sc.goal, &g.sc.certificate);
            d.value("goal", format!("({:.3}, {:.3}, {:.3})", z.x, z.y, z.z));
            d.value(
                "certificate",
                format!("κ {}, λ_s {:e}", c.kappa, c.lambda_s),
            );
            d.value("recoveries", self.recoveries());
        }
        d
    }

    /// Gives up the goal being driven: the robot stops.
    fn abort(&mut self, why: Failure) {
        self.state = NavState::Aborted(why.clone());
        self.end_goal(GoalEnd::Aborted(why));
    }

    /// The closed loop predicted from the latest pose at `rate` Hz for `horizon` s.
    pub fn predicted_path(&self, rate: f64, horizon: f64) -> Vec<State> {
        match (&self.goal, self.odom) {
            (Some(g), Some(o)) => {
                let ctl = match g.heading {
                    Some(_) => g.ctl.clone(),
                    None => g.sc.sampled_controller(g.sc.goal_heading(o.z.z)),
                };
                ctl.predict(&g.sc, &o.z, rate, horizon, self.params.tolerance())
            }
            _ => Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::unicycle::arc;
    use nalgebra::Point2;
    use std::f64::consts::PI;

    fn nav() -> Navigator {
        let w = World::from_yaml(include_str!("../../config/worlds/case2.yaml")).unwrap();
        Navigator::new(w, NavigatorParams::default())
    }

    #[test]
    fn bad_goals_are_refused_with_a_reason_and_the_robot_stops() {
        let mut n = nav();
        n.on_odom(0.0, 3.5, 3.5, 0.0).unwrap();
        let e = n
            .on_goal(GoalOrigin::Topic, "map", 0.0, 0.0, 0.0)
            .unwrap_err();
        assert!(
            matches!(&e, GoalRefused::Frame { frame, global_frame, .. } if frame == "map" && global_frame == "odom"),
            "{e}"
        );
        assert_eq!(
            e.to_string(),
            "goal frame 'map' cannot be brought into global_frame 'odom': frame 'map' is unknown (no transform names it)"
        );
        assert_eq!(n.tick(0.0).u, Vector2::zeros());
        assert_eq!(n.state(), &NavState::Refused(e));
        let e = n
            .on_goal(GoalOrigin::Topic, "odom", f64::NAN, 0.0, 0.0)
            .unwrap_err();
        assert!(
            matches!(e, GoalRefused::NotFinite { field: "x", value } if value.is_nan()),
            "{e}"
        );
        // The message users read keeps the field, the value and the rule.
        assert_eq!(e.to_string(), "goal x = NaN is not finite");
        let e = n
            .on_goal(GoalOrigin::Topic, "odom", -1.5, 0.0, 0.0)
            .unwrap_err();
        assert!(
            matches!(&e, GoalRefused::World { field, reason, .. } if field == "goal" && reason.contains("inside obstacle O1")),
            "{e}"
        );
        let e = n
            .on_goal(GoalOrigin::Topic, "odom", 7.0, 0.0, 0.0)
            .unwrap_err();
        assert!(
            matches!(&e, GoalRefused::World { field, reason, .. } if field == "goal" && reason.contains("outside")),
            "{e}"
        );
        assert_eq!(n.tick(0.0).u, Vector2::zeros());
        // The next good goal is taken.
        n.on_goal(GoalOrigin::Topic, "odom", 0.0, 0.0, 0.0).unwrap();
        let t = n.tick(0.0);
        assert_eq!(t.state, NavState::Navigating);
        assert!(t.u.norm() > 0.0);
    }

    #[test]
    fn stale_or_bad_odometry_stops_and_good_odometry_resumes() {
        let mut n = nav();
        n.on_goal(GoalOrigin::Topic, "odom", 0.0, 0.0, 0.0).unwrap();
        assert_eq!(n.tick(0.0).state, NavState::StaleOdom);
        n.on_odom(0.0, 3.5, 3.5, 0.0).unwrap();
        assert!(n.tick(0.4).u.norm() > 0.0);
        let t = n.tick(0.51);
        assert_eq!((t.u, t.state), (Vector2::zeros(), NavState::StaleOdom));
        assert!(n.on_odom(0.6, f64::NAN, 3.5, 0.0).is_err());
        assert_eq!(n.tick(0.6).state, NavState::StaleOdom);
        n.on_odom(0.7, 3.5, 3.5, 0.0).unwrap();
        assert_eq!(n.tick(0.7).state, NavState::Navigating);
    }

    #[test]
    fn drives_to_the_goal_and_succeeds_then_cancel_and_preempt() {
        let mut n = nav();
        let mut z = State::new(3.5, 3.5, 0.0);
        n.on_goal(GoalOrigin::Topic, "odom", 0.0, 0.0, 0.0).unwrap();
        let dt = 0.02;
        let mut t = 0.0;
        // Yaw arrives wrapped; the navigator unwraps it.
        while t < 200.0 {
            n.on_odom(t, z.x, z.y, crate::control::wrap_angle(z.z))
                .unwrap();
            let tick = n.tick(t);
            if tick.state == NavState::Succeeded {
                break;
            }
            z = arc(&z, &tick.u, dt);
            t += dt;
        }
        assert_eq!(n.state(), &NavState::Succeeded, "at t = {t}: {z:?}");
        assert_eq!(n.tick(t).u, Vector2::zeros());
        n.on_goal(GoalOrigin::Topic, "odom", 1.0, 1.0, 0.0).unwrap();
        n.on_goal(GoalOrigin::Topic, "odom", -1.0, 2.0, 0.0)
            .unwrap();
        assert!((n.scenario().unwrap().nf.goal() - Point2::new(-1.0, 2.0)).norm() == 0.0);
        assert!(!n.predicted_path(10.0, 5.0).is_empty());
        n.cancel();
        assert_eq!(n.tick(t).state, NavState::Canceled);
    }

    /// Odometry at `rate` Hz drives the commands; returns (commands, odometry messages, arrived).
    fn odometry_driven(rate: f64) -> (Navigator, usize, usize) {
        let mut n = nav();
        let mut z = State::new(3.5, 3.5, 0.0);
        n.on_goal(GoalOrigin::Topic, "odom", 0.0, 0.0, 0.0).unwrap();
        let (mut u, mut commands, mut messages) = (Vector2::zeros(), 0, 0);
        let dt = 1.0 / rate;
        let mut t = 0.0;
        while t < 200.0 && n.scenario().is_some() {
            n.on_odom(t, z.x, z.y, z.z).unwrap();
            messages += 1;
            // The timer has nothing to do while odometry is fresh.
            assert!(n.on_timer(t + 0.001).is_none());
            if n.command_due(t) {
                u = n.tick(t).u;
                commands += 1;
            }
            z = arc(&z, &u, dt);
            t += dt;
        }
        assert_eq!(n.state(), &NavState::Succeeded, "{rate} Hz, t = {t}: {z:?}");
        (n, commands, messages)
    }

    #[test]
    fn odometry_triggers_the_command_and_sets_its_hold_time() {
        // Slower than control_rate (50 Hz): a command per message, held one odometry period.
        let (n, commands, messages) = odometry_driven(30.0);
        assert_eq!(commands, messages);
        assert!(
            (n.hold_time() - 1.0 / 30.0).abs() < 1e-9,
            "{}",
            n.hold_time()
        );
        // Faster: the first message at least 15 ms (MIN_SPACING_IN_PERIODS / 50 Hz) after the last
        // command, every third at 160 Hz, is held three periods.
        let (n, commands, messages) = odometry_driven(160.0);
        assert!(
            commands.abs_diff(messages / 3) <= 1,
            "{commands} of {messages}"
        );
        assert!(
            (n.hold_time() - 3.0 / 160.0).abs() < 1e-9,
            "{}",
            n.hold_time()
        );
        // Stale odometry: the timer stops the robot.
        let mut n = nav();
        n.on_goal(GoalOrigin::Topic, "odom", 0.0, 0.0, 0.0).unwrap();
        n.on_odom(0.0, 3.5, 3.5, 0.0).unwrap();
        assert!(n.tick(0.0).u.norm() > 0.0);
        let t = n.on_timer(0.51).expect("stale odometry is the timer's job");
        assert_eq!((t.u, t.state), (Vector2::zeros(), NavState::StaleOdom));
        // On the timer, every timer cycle is a control cycle, held 1/control_rate.
        let mut p = n.params().clone();
        p.trigger = ControlTrigger::Timer;
        n.set_params(p).unwrap();
        n.on_odom(0.6, 3.5, 3.5, 0.0).unwrap();
        assert!(!n.command_due(0.6));
        assert!(n.on_timer(0.6).unwrap().u.norm() > 0.0);
        assert_eq!(n.hold_time(), 0.02);
    }

    #[test]
    fn no_success_while_the_held_command_carries_the_robot_out_of_the_tolerances() {
        // A base without acceleration limits, so that the first command can turn fast.
        let mut p = NavigatorParams::default();
        p.controller.limits = crate::control::Limits::NONE;
        let w = World::from_yaml(include_str!("../../config/worlds/case2.yaml")).unwrap();
        let mut n = Navigator::new(w, p);
        n.on_goal(GoalOrigin::Topic, "odom", 0.0, 0.0, 0.0).unwrap();
        n.on_odom(0.0, 0.3, 0.0, 0.0).unwrap();
        let u = n.tick(0.0).u;
        // Premise: the held command turns faster than 0.2 rad/s.
        assert!(u.y.abs() > 0.2, "{u:?}");
        // At the goal, 9 mrad off in the direction of the turn: inside the tolerances, but
        // after 20 ms of that turn more than 10 mrad off.
        let yaw = 0.009 * u.y.signum();
        n.on_odom(0.02, 0.0, 0.0, yaw).unwrap();
        assert_ne!(n.tick(0.02).state, NavState::Succeeded);
        // The same pose with the robot at rest succeeds on the goal_check_samples-th
        // odometry message there.
        let mut m = nav();
        m.on_goal(GoalOrigin::Topic, "odom", 0.0, 0.0, 0.0).unwrap();
        let k = m.params().goal_check_samples;
        assert_eq!(k, 3);
        for i in 0..k {
            let t = 0.02 * f64::from(i);
            m.on_odom(t, 0.0, 0.0, yaw).unwrap();
            let succeeded = m.tick(t).state == NavState::Succeeded;
            assert_eq!(succeeded, i + 1 == k, "message {i}");
        }
    }

    #[test]
    fn one_odometry_message_outside_the_tolerances_starts_the_goal_check_again() {
        let mut m = nav();
        m.on_goal(GoalOrigin::Topic, "odom", 0.0, 0.0, 0.0).unwrap();
        // Inside, inside, 2 cm off (a noisy message), inside, inside: not yet.
        for (i, x) in [0.0, 0.0, 0.02, 0.0, 0.0].into_iter().enumerate() {
            let t = 0.02 * i as f64;
            m.on_odom(t, x, 0.0, 0.0).unwrap();
            assert_ne!(m.tick(t).state, NavState::Succeeded, "message {i}");
        }
        // A timer cycle on the same message does not count it again.
        let mut p = m.params().clone();
        p.trigger = ControlTrigger::Timer;
        m.set_params(p).unwrap();
        assert_ne!(m.tick(0.09).state, NavState::Succeeded);
        m.on_odom(0.1, 0.0, 0.0, 0.0).unwrap();
        assert_eq!(m.tick(0.1).state, NavState::Succeeded);
    }

    #[test]
    fn invalid_parameters_are_refused_and_the_old_ones_kept() {
        let mut n = nav();
        let mut p = n.params().clone();
        p.controller.control.alpha = -1.0;
        let e = n.set_params(p.clone()).unwrap_err();
        assert!(
            matches!(&e, ParamError::Rule { name, .. } if name == "alpha"),
            "{e:?}"
        );
        assert_eq!(n.params().controller.control.alpha, 10.0);
        p.controller.control.alpha = 5.0;
        n.set_params(p).unwrap();
        assert_eq!(n.params().controller.control.alpha, 5.0);
    }

    #[test]
    fn a_cycle_drives_then_repeats_the_stop_and_shows_each_state_once() {
        let mut n = nav();
        assert_eq!(n.state_to_show(), Some(NavState::Idle));
        assert_eq!(n.state_to_show(), None);
        // No goal: nothing to publish.
        n.on_odom(0.0, 3.5, 3.5, 0.0).unwrap();
        let c = n.cycle(0.0, ControlTrigger::Odometry).unwrap();
        assert_eq!((c.command, c.plan_due, c.reached), (None, false, false));
        n.on_goal(GoalOrigin::Topic, "", 0.0, 0.0, 0.0).unwrap();
        assert_eq!(n.state_to_show(), Some(NavState::Navigating));
        let c = n.cycle(0.0, ControlTrigger::Odometry).unwrap();
        assert!(c.command.unwrap().norm() > 0.0 && c.potential.is_some());
        // The plan is due until one is started, then 1/plan_rate later.
        assert!(c.plan_due);
        n.plan_started(0.0);
        assert!(!n.cycle(0.1, ControlTrigger::Odometry).unwrap().plan_due);
        assert!(n.cycle(0.5, ControlTrigger::Odometry).unwrap().plan_due);
        // Canceled: the stop is repeated STOP_REPEATS times, then nothing.
        assert!(n.cancel());
        assert!(!n.cancel());
        for _ in 0..STOP_REPEATS {
            assert_eq!(
                n.cycle(0.5, ControlTrigger::Odometry).unwrap().command,
                Some(Vector2::zeros())
            );
        }
        assert_eq!(
            n.cycle(0.5, ControlTrigger::Odometry).unwrap().command,
            None
        );
        assert_eq!(n.state_to_show(), Some(NavState::Canceled));
    }

    #[test]
    fn going_stale_is_reported_once_and_success_once() {
        let mut n = nav();
        n.on_goal(GoalOrigin::Topic, "odom", 0.0, 0.0, 0.0).unwrap();
        n.on_odom(0.0, 3.5, 3.5, 0.0).unwrap();
        n.cycle(0.0, ControlTrigger::Odometry).unwrap();
        n.state_to_show();
        // The timer finds the odometry stale once; the next stale cycle is not news.
        let c = n.cycle(0.6, ControlTrigger::Timer).unwrap();
        assert!(c.went_stale && c.command == Some(Vector2::zeros()));
        assert_eq!(n.state_to_show(), Some(NavState::StaleOdom));
        assert!(!n.cycle(0.62, ControlTrigger::Timer).unwrap().went_stale);
        // At the goal (the held command settles within a cycle): reached once.
        let reached = (0..10)
            .filter(|k| {
                let t = 1.0 + 0.02 * *k as f64;
                n.on_odom(t, 0.0, 0.0, 0.0).unwrap();
                n.cycle(t, ControlTrigger::Odometry).unwrap().reached
            })
            .count();
        assert_eq!(reached, 1);
        assert_eq!(n.state(), &NavState::Succeeded);
    }

    #[test]
    fn bad_odometry_is_reported_at_most_every_odom_report_interval() {
        let mut n = nav();
        let report =
            |n: &mut Navigator, t: f64| n.on_odom(t, f64::NAN, 0.0, 0.0).unwrap_err().report();
        assert!(report(&mut n, 0.0));
        assert!(!report(&mut n, 1.0));
        assert!(!report(&mut n, ODOM_REPORT_INTERVAL));
        assert!(report(&mut n, ODOM_REPORT_INTERVAL + 0.1));
        // Good odometry is taken and, before any command, starts a cycle.
        assert!(n.on_odom(3.0, 1.0, 1.0, 0.0).unwrap());
    }

    #[test]
    fn a_goal_canceled_while_it_is_prepared_is_not_taken() {
        let mut n = nav();
        let req = n
            .begin_goal(GoalOrigin::Topic, "odom", 0.0, 0.0, [0.0, 0.0, 0.0, 1.0])
            .unwrap();
        assert_eq!(n.state(), &NavState::Planning);
        assert!(n.cancel());
        let seq = req.seq;
        assert_eq!(
            n.finish_goal(seq, req.into_scenario()).unwrap_err(),
            GoalRefused::Canceled
        );
        assert_eq!(n.state(), &NavState::Canceled);
        assert!(n.scenario().is_none());
        let ended = n.take_ended();
        assert_eq!(
            ended,
            [Ended {
                seq,
                end: GoalEnd::Canceled
            }]
        );
    }

    #[test]
    fn goal_orientations_are_checked() {
        let yaw = goal_yaw([0.0, 0.0, (0.3f64).sin(), (0.3f64).cos()]).unwrap();
        assert!((yaw - 0.6).abs() < 1e-12, "{yaw}");
        // Any length will do, as tf2 normalises.
        assert!((goal_yaw([0.0, 0.0, 2.0, 0.0]).unwrap() - PI).abs() < 1e-12);
        let e = goal_yaw([0.0; 4]).unwrap_err();
        assert!(
            matches!(e, GoalRefused::Orientation { norm, .. } if norm == 0.0),
            "{e}"
        );
        assert!(e.to_string().contains("not a rotation"), "{e}");
        let e = goal_yaw([0.0, 0.0, 0.0, f64::NAN]).unwrap_err();
        assert_eq!(e.to_string(), "goal orientation.w = NaN is not finite");
    }

    #[test]
    fn a_plan_for_a_superseded_goal_is_not_taken_and_every_goal_ends_once() {
        let mut n = nav();
        let a = n
            .begin_goal(GoalOrigin::Action, "odom", 0.0, 0.0, [0.0, 0.0, 0.0, 1.0])
            .unwrap();
        let b = n
            .begin_goal(GoalOrigin::Action, "odom", 1.0, 1.0, [0.0, 0.0, 0.0, 1.0])
            .unwrap();
        let (sa, sb) = (a.seq, b.seq);
        assert_ne!(sa, sb);
        assert_eq!(
            n.finish_goal(sa, a.into_scenario()).unwrap_err(),
            GoalRefused::Canceled
        );
        n.finish_goal(sb, b.into_scenario()).unwrap();
        assert_eq!(n.goal_seq(), Some(sb));
        assert_eq!(n.scenario().unwrap().goal.x, 1.0);
        // A goal refused at once never got a number and ends nothing but the one it preempts.
        let e = n
            .on_goal(GoalOrigin::Topic, "odom", f64::NAN, 0.0, 0.0)
            .unwrap_err();
        assert!(matches!(e, GoalRefused::NotFinite { .. }));
        let ended = n.take_ended();
        let want = [
            Ended {
                seq: sa,
                end: GoalEnd::Preempted,
            },
            Ended {
                seq: sb,
                end: GoalEnd::Preempted,
            },
        ];
        assert_eq!(ended, want);
        assert!(n.take_ended().is_empty());
        // One refused when it is planned (in an obstacle) ends Refused.
        let e = n
            .on_goal(GoalOrigin::Action, "odom", -1.5, 0.0, 0.0)
            .unwrap_err();
        assert!(matches!(e, GoalRefused::World { .. }), "{e}");
        let ended = n.take_ended();
        assert_eq!(
            ended,
            [Ended {
                seq: sb + 1,
                end: GoalEnd::Refused(e)
            }]
        );
    }

    #[test]
    fn an_action_goal_is_aborted_after_failure_tolerance_of_stale_odometry_a_topic_goal_waits() {
        for origin in [GoalOrigin::Action, GoalOrigin::Topic] {
            let mut n = nav();
            n.on_odom(0.0, 3.5, 3.5, 0.0).unwrap();
            n.on_goal(origin, "odom", 0.0, 0.0, 0.0).unwrap();
            let seq = n.goal_seq().unwrap();
            assert!(n.tick(0.1).u.norm() > 0.0);
            // Odometry stops at 0.0; stale from 0.5 + a cycle.
            let tol = n.params().failure_tolerance;
            let mut t = 0.6;
            while t < 0.6 + tol - 0.05 {
                assert_eq!(n.tick(t).state, NavState::StaleOdom, "{origin:?} at {t}");
                t += 0.1;
            }
            let t_end = 0.6 + tol + 0.1;
            let s = n.tick(t_end).state;
            match origin {
                GoalOrigin::Action => {
                    let NavState::Aborted(Failure::OdomStale { seconds, tolerance }) = s else {
                        panic!("{s:?}")
                    };
                    // Stale from the first cycle that found it so.
                    assert!((seconds - (t_end - 0.6)).abs() < 1e-9, "{seconds}");
                    assert_eq!(tolerance, tol);
                    let ended = n.take_ended();
                    assert_eq!(ended.len(), 1);
                    assert_eq!(ended[0].seq, seq);
                    assert!(matches!(
                        ended[0].end,
                        GoalEnd::Aborted(Failure::OdomStale { .. })
                    ));
                    // Odometry again does not bring an aborted goal back.
                    n.on_odom(t_end, 3.5, 3.5, 0.0).unwrap();
                    assert_eq!(n.tick(t_end).u, Vector2::zeros());
                    assert!(n.scenario().is_none());
                }
                GoalOrigin::Topic => {
                    assert_eq!(s, NavState::StaleOdom);
                    n.on_odom(t_end, 3.5, 3.5, 0.0).unwrap();
                    assert_eq!(n.tick(t_end).state, NavState::Navigating);
                    assert!(n.take_ended().is_empty());
                }
            }
        }
    }

    #[test]
    fn an_action_goal_without_progress_is_aborted() {
        let mut n = nav();
        let mut p = n.params().clone();
        p.progress_timeout = 2.0;
        n.set_params(p).unwrap();
        n.on_goal(GoalOrigin::Action, "odom", 0.0, 0.0, 0.0)
            .unwrap();
        // The robot does not move: Ṽ stays where it is.
        let mut t = 0.0;
        let state = loop {
            n.on_odom(t, 3.5, 3.5, 0.0).unwrap();
            let tick = n.tick(t);
            if matches!(tick.state, NavState::Aborted(_)) || t > 10.0 {
                break tick.state;
            }
            t += 0.02;
        };
        let NavState::Aborted(Failure::NoProgress {
            seconds, timeout, ..
        }) = state
        else {
            panic!("{state:?} at {t}")
        };
        assert!(seconds > 2.0 && seconds < 2.05, "{seconds}");
        assert_eq!(timeout, 2.0);
        assert!(
            state.to_string().starts_with("aborted: no progress"),
            "{state}"
        );
        assert_eq!(n.tick(t).u, Vector2::zeros());
    }

    /// A navigator in Case 2 whose global frame is `map`, odometry in `odom`.
    fn in_map() -> Navigator {
        let w = World::from_yaml(include_str!("../../config/worlds/case2.yaml")).unwrap();
        let p = NavigatorParams {
            global_frame: "map".into(),
            ..NavigatorParams::default()
        };
        Navigator::new(w, p)
    }

    const Q0: [f64; 4] = [0.0, 0.0, 0.0, 1.0];

    #[test]
    fn odometry_in_another_frame_is_brought_into_the_global_frame_through_tf() {
        let mut n = in_map();
        // map -> odom: the odometry's origin is at (1, 0) in the map, turned a quarter.
        let (s, c) = (
            std::f64::consts::FRAC_PI_4.sin(),
            std::f64::consts::FRAC_PI_4.cos(),
        );
        let odom_to_base =
            |n: &mut Navigator, t: f64| n.on_odometry(t, "odom", "base_link", [2.0, 0.0, 0.0], Q0);
        // No transform yet: refused, the robot has no pose; the reason is TF's.
        let e = odom_to_base(&mut n, 0.0).unwrap_err();
        assert!(
            matches!(
                &e,
                OdomRejected::Transform { error, .. } if matches!(**error, TfError::UnknownFrame { .. })
            ),
            "{e}"
        );
        assert!(n.pose().is_none());
        n.on_transform("map", "odom", Some(1.0), [1.0, 0.0, 0.0], [0.0, 0.0, s, c])
            .unwrap();
        odom_to_base(&mut n, 1.05).unwrap();
        let z = n.pose().unwrap();
        assert!(
            (z - State::new(1.0, 2.0, 2.0 * std::f64::consts::FRAC_PI_4)).norm() < 1e-12,
            "{z:?}"
        );
        // A map -> odom older than transform_tolerance: no pose, and the state says why.
        n.on_goal(GoalOrigin::Action, "map", 0.0, 0.0, 0.0).unwrap();
        let e = odom_to_base(&mut n, 1.5).unwrap_err();
        assert!(e.to_string().contains("0.500 s old"), "{e}");
        let t = n.tick(1.5);
        assert_eq!(t.u, Vector2::zeros());
        assert!(
            t.state
                .to_string()
                .starts_with("tf_error: the transform 'map' -> 'odom' is 0.500 s old"),
            "{}",
            t.state
        );
        // It stays so for failure_tolerance, then the action goal is aborted (TF_ERROR).
        let tol = n.params().failure_tolerance;
        assert!(matches!(
            n.tick(1.5 + tol - 0.1).state,
            NavState::NoTransform(_)
        ));
        let s = n.tick(1.5 + tol + 0.1).state;
        assert!(
            matches!(s, NavState::Aborted(Failure::Transform { .. })),
            "{s:?}"
        );
        let ended = n.take_ended();
        let o = crate::control::action::Outcome::of(&ended[0].end);
        assert_eq!(o.error_code, crate::control::action::error_code::TF_ERROR);
    }

    #[test]
    fn odometry_of_another_robot_frame_is_refused_and_goals_in_other_frames_are_transformed() {
        let mut n = in_map();
        let e = n
            .on_odometry(0.0, "map", "robot2/base_link", [0.0; 3], Q0)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "odometry child_frame_id 'robot2/base_link' is not robot_base_frame 'base_link': ignored"
        );
        let e = n
            .on_odometry(0.0, "map", "", [0.0; 3], [0.0; 4])
            .unwrap_err();
        assert!(
            matches!(e, OdomRejected::Orientation { norm, .. } if norm == 0.0),
            "{e}"
        );
        // Odometry in the global frame itself needs no TF.
        n.on_odometry(0.0, "map", "base_link", [3.5, 3.5, 0.0], Q0)
            .unwrap();
        assert_eq!(n.pose(), Some(State::new(3.5, 3.5, 0.0)));
        // A goal in `odom`, whose origin is at (0.5, 0.5) in the map: driven to (0.5, 0.5).
        n.on_transform("map", "odom", None, [0.5, 0.5, 0.0], Q0)
            .unwrap();
        n.on_goal(GoalOrigin::Topic, "odom", 0.0, 0.0, 0.0).unwrap();
        let g = n.scenario().unwrap().goal;
        assert!((g - State::new(0.5, 0.5, 0.0)).norm() < 1e-12, "{g:?}");
    }

    #[test]
    fn diagnosis_levels_follow_odometry_tf_and_lateness() {
        let mut n = nav();
        let d = n.diagnosis(0.0, 0.0);
        assert_eq!((d.level, d.message.as_str()), (Level::Warn, "no odometry"));
        for k in 0..10 {
            n.on_odom(0.02 * k as f64, 3.5, 3.5, 0.0).unwrap();
        }
        let d = n.diagnosis(0.2, 0.001);
        assert_eq!(d.level, Level::Ok, "{d:?}");
        let rate = d
            .values
            .iter()
            .find(|(k, _)| k == "odometry rate (Hz)")
            .unwrap();
        assert_eq!(rate.1, "50.0");
        // Late cycles warn; stale odometry while driving is an error.
        assert_eq!(n.diagnosis(0.2, 0.05).level, Level::Warn);
        n.on_goal(GoalOrigin::Topic, "odom", 0.0, 0.0, 0.0).unwrap();
        let d = n.diagnosis(2.0, 0.0);
        assert_eq!(d.level, Level::Error);
        assert!(d.message.starts_with("odometry 1.8 s old"), "{}", d.message);
        assert!(
            d.values
                .iter()
                .any(|(k, v)| k == "certificate" && v.starts_with("κ 2")),
            "{d:?}"
        );
        // Slow odometry warns.
        let mut m = nav();
        for k in 0..10 {
            m.on_odom(0.1 * k as f64, 3.5, 3.5, 0.0).unwrap();
        }
        let d = m.diagnosis(0.9, 0.0);
        assert_eq!(d.level, Level::Warn);
        assert!(
            d.message.contains("below half of control_rate"),
            "{}",
            d.message
        );
    }

    #[test]
    fn an_inactive_navigator_refuses_goals_and_deactivating_aborts_the_driven_one() {
        let mut n = nav();
        n.on_odom(0.0, 3.5, 3.5, 0.0).unwrap();
        n.on_goal(GoalOrigin::Action, "odom", 0.0, 0.0, 0.0)
            .unwrap();
        let seq = n.goal_seq().unwrap();
        assert!(n.tick(0.01).u.norm() > 0.0);
        n.set_inactive(Some("inactive"));
        assert_eq!(n.state(), &NavState::Aborted(Failure::Deactivated));
        assert_eq!(
            n.take_ended(),
            [Ended {
                seq,
                end: GoalEnd::Aborted(Failure::Deactivated)
            }]
        );
        assert_eq!(n.tick(0.02).u, Vector2::zeros());
        let e = n
            .on_goal(GoalOrigin::Topic, "odom", 0.0, 0.0, 0.0)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "the navigator is not active (lifecycle state inactive): activate it first"
        );
        n.set_inactive(None);
        n.on_goal(GoalOrigin::Topic, "odom", 0.0, 0.0, 0.0).unwrap();
        assert!(n.tick(0.03).u.norm() > 0.0);
    }

    #[test]
    fn a_reported_collision_aborts_the_goal() {
        let mut n = nav();
        n.on_odom(0.0, 3.5, 3.5, 0.0).unwrap();
        assert!(!n.on_collision(), "no goal, nothing to abort");
        n.on_goal(GoalOrigin::Topic, "odom", 0.0, 0.0, 0.0).unwrap();
        assert!(n.tick(0.01).u.norm() > 0.0);
        assert!(n.on_collision());
        assert!(matches!(
            n.state(),
            NavState::Aborted(Failure::Collision { .. })
        ));
        assert_eq!(n.tick(0.02).u, Vector2::zeros());
        let ended = n.take_ended();
        let o = crate::control::action::Outcome::of(&ended[0].end);
        assert_eq!(o.error_code, crate::control::action::error_code::UNKNOWN);
        assert!(
            o.error_msg.starts_with("collision reported on"),
            "{}",
            o.error_msg
        );
    }

    #[test]
    fn recoveries_count_saddle_escapes() {
        // Case 2's start (4.624, -0.556) is next to a saddle.
        let mut n = nav();
        let mut z = State::new(4.624, -0.556, 2.438);
        n.on_goal(GoalOrigin::Action, "odom", -2.5, 2.5, -2.0)
            .unwrap();
        let (mut t, dt) = (0.0, 0.02);
        while t < 60.0 && n.recoveries() == 0 {
            n.on_odom(t, z.x, z.y, z.z).unwrap();
            z = arc(&z, &n.tick(t).u, dt);
            t += dt;
        }
        assert!(n.recoveries() >= 1, "no escape in {t} s");
    }
}
