//! The navigator node: odometry and goals in, `cmd_vel` and feedback out. All decisions are
//! [`Navigator`]'s; [`NavigatorNode`] has one method per event and only translates messages
//! and time.

use super::action::{cancel_target, ActionEndpoints, ActionGoals, RmwRequestId};
use super::lifecycle::{LifecycleServers, Managed, ManagedNode};
use super::msg::action_msgs::CancelGoalRequest;
use super::msg::builtin_interfaces::{Duration as RosDuration, Time, TimeExt};
use super::msg::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus};
use super::msg::geometry_msgs::{Point, Pose, PoseStamped, Twist, TwistStamped};
use super::msg::nav2_msgs::{
    NavigateToPose, NavigateToPoseFeedback, NavigateToPoseGoal, NavigateToPoseResult,
};
use super::msg::nav_msgs::{MapMetaData, OccupancyGrid, Odometry, Path};
use super::msg::rosgraph_msgs::Clock;
use super::msg::std_msgs::{Bool, ColorRGBA, Float64, Header, String as RosString};
use super::msg::std_srvs::{Trigger, TriggerResponse};
use super::msg::tf2_msgs::TFMessage;
use super::msg::visualization_msgs::{Marker, MarkerArray};
use super::msg::RosServiceType;
use super::names::Names;
use super::params::{self, ParamSpec};
use super::{best_effort, latched, reliable, report, LoopStats, NodeArgs, RosClock, RosError};
use crate::control::action::{Outcome, Prediction};
use crate::control::navigator::{
    ControlTrigger, GoalOrigin, GoalRefused, GoalRequest, NavState, Navigator, NavigatorParams,
    OdomRejected, ODOM_REPORT_INTERVAL,
};
use crate::control::Scenario;
use crate::lifecycle::{self, Transition};
use crate::model::critical::CriticalKind;
use crate::model::obstacle::Superellipse;
use crate::model::world::World;
use crate::throttle::Throttle;
use crate::State;
use futures::StreamExt;
use log::Level;
use ros2_client::{
    Context, MessageInfo, Node, NodeName, ParameterValue, Publisher, Server, ServiceMapping,
    Subscription,
};
use std::f64::consts::PI;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::Duration;
use tokio::task::JoinHandle;

/// The navigator's ROS 2 parameters, from [`NavigatorParams`]'s definitions.
pub fn specs() -> Vec<ParamSpec> {
    params::specs_of::<NavigatorParams>()
}

/// A goal being planned off the control loop, with its number.
type PendingGoal = (u64, JoinHandle<Result<Scenario, GoalRefused>>);

/// The `navigate_to_pose` action's endpoints.
type NavigateToPoseServer = ActionEndpoints<NavigateToPose>;

/// How often `~/markers` is published again.
pub const MARKERS_PERIOD: Duration = Duration::from_secs(1);

/// How often `navigate_to_pose` feedback is published while a goal executes, Hz.
pub const FEEDBACK_RATE: f64 = 5.0;

/// Publishers of the navigator.
struct Outputs {
    cmd: Option<Publisher<Twist>>,
    cmd_stamped: Option<Publisher<TwistStamped>>,
    state: Publisher<RosString>,
    potential: Publisher<Float64>,
    markers: Publisher<MarkerArray>,
    plan: Arc<Publisher<Path>>,
    map: Publisher<OccupancyGrid>,
    diagnostics: Publisher<DiagnosticArray>,
}

impl Outputs {
    fn new(node: &mut Node, names: &Names, stamped: bool) -> Result<Self, RosError> {
        let cmd_name = names.resolve("cmd_vel")?;
        let pn = |t: &str| names.resolve(&format!("~/{t}"));
        Ok(Outputs {
            cmd: match stamped {
                false => Some(super::publisher(node, &cmd_name, reliable(10))?),
                true => None,
            },
            cmd_stamped: match stamped {
                true => Some(super::publisher(node, &cmd_name, reliable(10))?),
                false => None,
            },
            state: super::publisher(node, &pn("state")?, latched())?,
            potential: super::publisher(node, &pn("potential")?, reliable(10))?,
            markers: super::publisher(node, &pn("markers")?, latched())?,
            plan: Arc::new(super::publisher(node, &pn("plan")?, reliable(1))?),
            map: super::publisher(node, &pn("map")?, latched())?,
            diagnostics: super::publisher(node, &names.resolve("/diagnostics")?, reliable(10))?,
        })
    }

    fn command(&self, clock: &RosClock, frame: &str, v: f64, w: f64) {
        let twist = Twist::planar(v, w);
        let r = match (&self.cmd, &self.cmd_stamped) {
            (Some(p), _) => p.publish(twist).map_err(|e| format!("{e:?}")),
            (_, Some(p)) => p
                .publish(TwistStamped {
                    header: Header::new(clock.stamp(), frame),
                    twist,
                })
                .map_err(|e| format!("{e:?}")),
            _ => Ok(()),
        };
        if let Err(e) = r {
            log::warn!("cmd_vel not sent: {e}");
        }
    }
}

/// A navigator configured from its arguments (parameter file, world), not yet on DDS.
pub struct NavigatorSetup {
    names: Names,
    node_name: NodeName,
    fqn: String,
    use_sim_time: bool,
    nav: Navigator,
}

/// Reads the parameter file, applies `overrides` and loads the world: every check that needs
/// no DDS, so bad input is reported before a participant starts.
pub fn configure(args: &NodeArgs) -> Result<NavigatorSetup, RosError> {
    let ns = super::namespace(&args.namespace)?;
    let node_name = NodeName::new(&ns, &args.node_name)
        .map_err(RosError::dds(format!("node name '{}'", args.node_name)))?;
    let fqn = node_name.fully_qualified_name();
    let (p, values) = params::node_values::<NavigatorParams>(args, &fqn)?;
    let use_sim_time = params::use_sim_time(&values);
    if p.world_file.is_empty() {
        return Err(RosError::setting(
            "parameter world_file",
            "''",
            "no world: give --world FILE or the parameter world_file",
        ));
    }
    let path = PathBuf::from(&p.world_file);
    let world = World::from_file(&path).map_err(RosError::world(&path))?;
    let nav = Navigator::new(world, p);
    Ok(NavigatorSetup {
        names: Names::new(&ns, &args.node_name, args.remaps.clone()),
        node_name,
        fqn,
        use_sim_time,
        nav,
    })
}

/// Runs the navigator until Ctrl-C or SIGTERM.
pub async fn run(args: NodeArgs) -> Result<(), RosError> {
    let setup = configure(&args)?;
    let context = super::context()?;
    serve(setup, context, super::shutdown_signal(), Hooks::default()).await
}

/// What a process running many navigators may hand each one.
#[derive(Debug, Clone, Default)]
pub struct Hooks {
    /// Times the start of every control cycle while a goal is active against its deadline.
    pub stats: Option<Arc<LoopStats>>,
    /// Held while a goal's critical points are computed (a CPU-bound half second or so in a
    /// four-obstacle world), so that navigators sharing it plan one at a time and leave the
    /// other cores to the control loops.
    pub planning_gate: Option<Arc<Mutex<()>>>,
}

/// The navigator as a ROS 2 node: one method per event. Every decision is [`Navigator`]'s.
struct NavigatorNode {
    node: Node,
    out: Outputs,
    clock: RosClock,
    nav: Navigator,
    hooks: Hooks,
    /// The goal being planned, if any.
    pending: Option<PendingGoal>,
    /// The `~/plan` being computed, off the control loop on a snapshot of the navigator.
    plan_job: Option<JoinHandle<()>>,
    /// Simulated time: the next tick of the control_rate grid.
    next_tick: Option<f64>,
    /// The timer's last deadline (for the cycles it skipped).
    last_deadline: Option<tokio::time::Instant>,
    param_rx: mpsc::Receiver<(String, ParameterValue)>,
    /// `navigate_to_pose` (its servers' request streams are read by [`serve`]).
    action: Arc<NavigateToPoseServer>,
    /// The action's goal handles.
    goals: ActionGoals,
    /// When the next feedback is due.
    next_feedback: f64,
    /// The latest `~/plan`'s length and duration, for the feedback, and its goal's number.
    prediction: Arc<Mutex<Option<(u64, Prediction)>>>,
    /// Reports of refused transforms.
    tf_reports: Throttle,
    /// The worst control-cycle lateness since the last `/diagnostics`, s.
    lateness: f64,
    /// The lifecycle state and `~/transition_event`.
    managed: ManagedNode,
    /// The lifecycle services (their request streams are read by [`serve`]).
    lifecycle: Arc<LifecycleServers>,
}

impl NavigatorNode {
    fn frame(&self) -> &str {
        &self.nav.params().global_frame
    }

    /// A zero command (TwistStamped in `robot_base_frame`).
    fn stop(&self) {
        let base = &self.nav.params().robot_base_frame;
        self.out.command(&self.clock, base, 0.0, 0.0);
    }

    fn period(&self) -> f64 {
        1.0 / self.nav.params().control_rate
    }

    /// Shows the navigator's state on `~/state` if it changed.
    fn show_state(&mut self) {
        if let Some(state) = self.nav.state_to_show() {
            let text = state.to_string();
            if text.starts_with("refused") {
                report(&self.node, Level::Warn, &format!("state: {text}"));
            }
            let _ = self.out.state.publish(RosString { data: text });
        }
    }

    /// Odometry: taken, and with the odometry trigger maybe a control cycle.
    fn on_odom(&mut self, o: &Odometry, info: &MessageInfo) {
        let (p, q) = (&o.pose.pose.position, &o.pose.pose.orientation);
        let Some(now) = self.clock.now() else { return };
        match self.nav.on_odometry(
            now,
            &o.header.frame_id,
            &o.child_frame_id,
            [p.x, p.y, p.z],
            [q.x, q.y, q.z, q.w],
        ) {
            Ok(true) => {
                if !self.clock.is_simulated() {
                    // From DDS reception (rustdds' stamp), else from the message's stamp.
                    let since = info
                        .received_timestamp()
                        .map_or(o.header.stamp.as_secs_f64(), |t| t.to_nanos() as f64 * 1e-9);
                    let late = (now - since).max(0.0);
                    self.lateness = self.lateness.max(late);
                    if let (Some(s), Some(_)) = (&self.hooks.stats, self.nav.scenario()) {
                        s.record(Duration::from_secs_f64(late), 0);
                    }
                }
                self.control(now, ControlTrigger::Odometry);
            }
            Ok(false) => {}
            Err(e) => {
                if e.report() {
                    report(&self.node, Level::Warn, &e.to_string());
                }
                if matches!(e, OdomRejected::Transform { .. }) {
                    // No pose: the cycle stops the robot now.
                    self.control(now, ControlTrigger::Odometry);
                }
            }
        }
    }

    /// `collision_topic`: `true` stops the robot and gives up the goal.
    fn on_collision(&mut self, collided: bool) {
        if collided && self.nav.on_collision() {
            self.pending = None;
            self.stop();
            let topic = &self.nav.params().collision_topic;
            let msg = format!("collision reported on {topic}: goal aborted, robot stopped");
            report(&self.node, Level::Warn, &msg);
            self.show_state();
        }
    }

    /// `tf` or `tf_static`: the frames the pose and goals are brought through.
    fn on_tf(&mut self, m: &TFMessage, is_static: bool) {
        for t in &m.transforms {
            let (v, q) = (&t.transform.translation, &t.transform.rotation);
            let stamp = (!is_static).then(|| t.header.stamp.as_secs_f64());
            let r = self.nav.on_transform(
                &t.header.frame_id,
                &t.child_frame_id,
                stamp,
                [v.x, v.y, v.z],
                [q.x, q.y, q.z, q.w],
            );
            if let (Err(e), Some(now)) = (r, self.clock.now()) {
                if self.tf_reports.ready(now).is_some() {
                    report(&self.node, Level::Warn, &e.to_string());
                }
            }
        }
    }

    /// A wall-clock tick of the control_rate timer, due at `deadline`.
    fn on_timer(&mut self, deadline: tokio::time::Instant) {
        if self.nav.params().trigger == ControlTrigger::Timer {
            let late = tokio::time::Instant::now().saturating_duration_since(deadline);
            self.lateness = self.lateness.max(late.as_secs_f64());
        }
        if let (Some(s), ControlTrigger::Timer) = (&self.hooks.stats, self.nav.params().trigger) {
            // Deadlines the interval skipped after a stall count as late cycles too.
            let period = self.period();
            let missed = self.last_deadline.map_or(0, |l| {
                ((deadline - l).as_secs_f64() / period).round().max(1.0) as u64 - 1
            });
            self.last_deadline = Some(deadline);
            if self.nav.scenario().is_some() {
                s.record(
                    tokio::time::Instant::now().saturating_duration_since(deadline),
                    missed,
                );
            }
        }
        if let Some(now) = self.clock.now() {
            self.control(now, ControlTrigger::Timer);
        }
    }

    /// `/clock`: simulated time advances; a timer tick when it crosses the control_rate grid.
    fn on_clock(&mut self, c: &Clock) {
        self.clock.set_sim(c.clock.as_secs_f64());
        let Some(t) = self.clock.now() else { return };
        let period = self.period();
        let due = self.next_tick.get_or_insert(t);
        if t >= *due {
            // Keep the grid; skip missed ticks rather than bursting.
            *due += period * ((t - *due) / period).floor().max(0.0) + period;
            self.control(t, ControlTrigger::Timer);
        }
    }

    /// A goal on `goal_pose`: the robot stops, and the goal is checked and planned off the loop.
    fn on_goal(&mut self, g: &PoseStamped) {
        if let Err(reason) = self.start_goal(GoalOrigin::Topic, g) {
            report(&self.node, Level::Warn, &format!("goal refused: {reason}"));
        }
    }

    /// A `navigate_to_pose` goal: checked and planned like a `goal_pose` one; the SendGoal
    /// request `q` is answered once it is planned (accepted) or refused (rejected).
    fn on_action_goal(
        &mut self,
        q: RmwRequestId,
        id: ros2_client::action::GoalId,
        goal: NavigateToPoseGoal,
    ) {
        if !goal.behavior_tree.is_empty() {
            let msg = format!(
                "navigate_to_pose: behavior_tree '{}' ignored (navfield runs no behaviour trees)",
                goal.behavior_tree
            );
            report(&self.node, Level::Info, &msg);
        }
        if self.goals.knows(id) {
            let msg = format!("navigate_to_pose goal {id:?} refused: its id is taken");
            report(&self.node, Level::Warn, &msg);
            self.action.answer_goal(q, false, self.clock.stamp());
            return;
        }
        match self.start_goal(GoalOrigin::Action, &goal.pose) {
            Ok(seq) => self.goals.propose(id, seq, q),
            Err(reason) => {
                let msg = format!("navigate_to_pose goal {id:?} refused: {reason}");
                report(&self.node, Level::Warn, &msg);
                self.action.answer_goal(q, false, self.clock.stamp());
            }
        }
    }

    /// Stops the robot and checks goal `g`, whose planning starts off the loop (a newer goal
    /// supersedes one still being planned); the goal's number.
    fn start_goal(&mut self, origin: GoalOrigin, g: &PoseStamped) -> Result<u64, GoalRefused> {
        self.stop();
        self.pending = None;
        let (p, q) = (&g.pose.position, &g.pose.orientation);
        let r = self
            .nav
            .begin_goal(origin, &g.header.frame_id, p.x, p.y, [q.x, q.y, q.z, q.w])
            .map(|req| {
                let seq = req.seq;
                // The critical points take tens of milliseconds: off the loop.
                self.pending = Some((seq, self.plan_off_loop(req)));
                seq
            });
        self.publish_markers();
        self.show_state();
        r
    }

    fn plan_off_loop(&self, req: GoalRequest) -> JoinHandle<Result<Scenario, GoalRefused>> {
        let gate = self.hooks.planning_gate.clone();
        tokio::task::spawn_blocking(move || {
            let _turn = gate
                .as_ref()
                .map(|g| g.lock().unwrap_or_else(|p| p.into_inner()));
            req.into_scenario()
        })
    }

    /// The pending goal's plan is done (or failed).
    fn on_planned(
        &mut self,
        planned: Result<Result<Scenario, GoalRefused>, tokio::task::JoinError>,
    ) {
        let Some((seq, _)) = self.pending.take() else {
            return;
        };
        let planned = planned
            .map_err(|e| GoalRefused::Planning(e.to_string()))
            .and_then(|r| r);
        let goal = planned.as_ref().map_or(State::zeros(), |sc| sc.goal);
        match self.nav.finish_goal(seq, planned) {
            Ok(crit) => {
                let (saddles, warnings) = (crit.saddles().count(), crit.warnings.clone());
                let certified = self.nav.scenario().map_or(String::new(), |sc| {
                    let c = &sc.certificate;
                    format!(
                        "certified with κ {}, λ_s {:e} in {:.0} ms, ",
                        c.kappa, c.lambda_s, c.ms
                    )
                });
                let msg = format!(
                    "goal ({:.3}, {:.3}, {:.3}): {certified}{saddles} saddle(s)",
                    goal.x, goal.y, goal.z
                );
                report(&self.node, Level::Info, &msg);
                // The goal is certified: what is left are the checks that decide nothing
                // (the map's folds, a raised κ or λ_s), for information.
                for w in warnings {
                    report(&self.node, Level::Info, &format!("note: {w}"));
                }
            }
            Err(reason) => report(&self.node, Level::Warn, &format!("goal refused: {reason}")),
        }
        self.publish_markers();
        self.show_state();
    }

    /// `~/cancel`: the robot stops and the goal is dropped.
    fn on_cancel(&mut self) -> TriggerResponse {
        self.pending = None;
        let had = self.nav.cancel();
        self.stop();
        self.show_state();
        TriggerResponse::ok(if had {
            "goal canceled"
        } else {
            "no active goal"
        })
    }

    /// A `navigate_to_pose` cancel request: the goals it names stop being driven.
    fn on_action_cancel(&mut self, q: RmwRequestId, req: CancelGoalRequest) {
        let (asked, stamp) = cancel_target(&req.goal_info);
        let canceling = self.goals.cancel(asked, stamp);
        self.action.answer_cancel(q, asked, &canceling, &self.goals);
        let driven = self.nav.goal_seq().and_then(|s| self.goals.executing(s));
        if driven.is_some_and(|id| canceling.iter().any(|c| c.0 == id)) {
            self.pending = None;
            self.nav.cancel();
            self.stop();
            self.show_state();
        }
        self.action.publish_statuses(&self.goals);
    }

    /// A `navigate_to_pose` result request: answered now if the goal has ended.
    fn on_result_request(&mut self, q: RmwRequestId, id: ros2_client::action::GoalId) {
        if let Some((q, outcome)) = self.goals.result_requested(id, q) {
            self.action.answer_result(q, &outcome, result(&outcome));
        }
    }

    /// Answers the action for goals that were planned (accepted) or ended (rejected if they
    /// never got that far, else their result).
    fn settle_goals(&mut self) {
        let now = self.clock.now().unwrap_or(0.0);
        let mut changed = false;
        if let Some(seq) = self.nav.scenario().and(self.nav.goal_seq()) {
            if let Some((_, q)) = self.goals.accept(seq, now) {
                self.action.answer_goal(q, true, Time::from_secs_f64(now));
                self.next_feedback = now;
                changed = true;
            }
        }
        for e in self.nav.take_ended() {
            if let Some((_, q)) = self.goals.reject(e.seq) {
                self.action.answer_goal(q, false, Time::from_secs_f64(now));
                continue;
            }
            if let Some((id, waiting, outcome)) = self.goals.end(e.seq, Outcome::of(&e.end)) {
                let msg = format!(
                    "navigate_to_pose goal {id:?}: {:?} (code {}) {}",
                    outcome.status, outcome.error_code, outcome.error_msg
                );
                report(&self.node, Level::Info, &msg);
                for q in waiting {
                    self.action.answer_result(q, &outcome, result(&outcome));
                }
                changed = true;
            }
        }
        if changed {
            self.action.publish_statuses(&self.goals);
        }
    }

    /// Feedback for the executing action goal, when due.
    fn feedback(&mut self, now: f64) {
        let Some(id) = self.nav.goal_seq().and_then(|s| self.goals.executing(s)) else {
            return;
        };
        let (Some(z), Some(sc), true) = (
            self.nav.pose(),
            self.nav.scenario(),
            now >= self.next_feedback,
        ) else {
            return;
        };
        self.next_feedback = now + 1.0 / FEEDBACK_RATE;
        let straight = Prediction {
            distance: (sc.goal.xy() - z.xy()).norm(),
            time: 0.0,
        };
        let latest = *self.prediction.lock().unwrap_or_else(|p| p.into_inner());
        let left = latest
            .filter(|(seq, _)| Some(*seq) == self.nav.goal_seq())
            .map_or(straight, |(_, p)| p);
        let started = self.goals.accepted(id).unwrap_or(now);
        let feedback = NavigateToPoseFeedback {
            current_pose: PoseStamped {
                header: Header::new(self.clock.stamp(), self.frame()),
                pose: Pose::planar(z.x, z.y, z.z),
            },
            navigation_time: RosDuration::from_secs_f64(now - started),
            estimated_time_remaining: RosDuration::from_secs_f64(left.time),
            number_of_recoveries: i16::try_from(self.nav.recoveries()).unwrap_or(i16::MAX),
            distance_remaining: left.distance as f32,
        };
        self.action.publish_feedback(id, feedback);
    }

    /// Runs lifecycle transition `t`: configure reads the world file again, activate lets
    /// goals in, deactivate and shutdown stop the robot (a driven goal is aborted), cleanup
    /// goes back to unconfigured. The reason if it failed.
    fn apply_transition(&mut self, t: Transition) -> Result<(), String> {
        let world_file = self.nav.params().world_file.clone();
        let mut world = None;
        let r = self.managed.run(t, |t| match t {
            Transition::Configure => {
                let path = PathBuf::from(&world_file);
                let w = World::from_file(&path).map_err(|e| format!("{}: {e}", path.display()))?;
                world = Some(w);
                Ok(())
            }
            _ => Ok(()),
        });
        if let Some(w) = world {
            self.nav.set_world(w);
            self.publish_markers();
            publish_map(
                &self.out.map,
                self.nav.world(),
                self.nav.params(),
                &self.clock,
            );
        }
        let state = self.managed.state();
        if state != lifecycle::State::Active {
            self.pending = None;
            self.stop();
        }
        self.nav
            .set_inactive((state != lifecycle::State::Active).then(|| state.label()));
        let msg = match &r {
            Ok(()) => format!("lifecycle: {} -> {}", t.label(), state.label()),
            Err(e) => format!("lifecycle: {} failed ({e}); {}", t.label(), state.label()),
        };
        let level = if r.is_ok() { Level::Info } else { Level::Warn };
        report(&self.node, level, &msg);
        self.show_state();
        r
    }

    /// Parameter changes from `ros2 param set`, already validated.
    fn on_parameters(&mut self) {
        let changes: Vec<_> = self.param_rx.try_iter().collect();
        if changes.is_empty() {
            return;
        }
        let mut p = self.nav.params().clone();
        let r = params::apply(&mut p, &changes).and_then(|()| self.nav.set_params(p));
        match r {
            Ok(()) => report(&self.node, Level::Info, "parameters updated"),
            Err(e) => report(
                &self.node,
                Level::Warn,
                &format!("parameters refused, old ones kept: {e}"),
            ),
        }
    }

    /// A control cycle at `now` (from the timer or from odometry) and what it publishes.
    fn control(&mut self, now: f64, started_by: ControlTrigger) {
        self.on_parameters();
        let Some(c) = self.nav.cycle(now, started_by) else {
            return;
        };
        if c.went_stale {
            report(
                &self.node,
                Level::Warn,
                "odometry is stale or missing: stopping",
            );
        }
        if let Some(u) = c.command {
            self.out
                .command(&self.clock, &self.nav.params().robot_base_frame, u.x, u.y);
        }
        if let Some(v) = c.potential {
            let _ = self.out.potential.publish(Float64 { data: v });
        }
        if c.plan_due && self.plan_job.as_ref().is_none_or(|j| j.is_finished()) {
            self.nav.plan_started(now);
            let (plan, snapshot, clock) =
                (self.out.plan.clone(), self.nav.clone(), self.clock.clone());
            let prediction = self.prediction.clone();
            self.plan_job = Some(tokio::task::spawn_blocking(move || {
                let p = publish_plan(&plan, &snapshot, &clock);
                if let Some(seq) = snapshot.goal_seq() {
                    *prediction.lock().unwrap_or_else(|p| p.into_inner()) = Some((seq, p));
                }
            }));
        }
        self.feedback(now);
        if c.reached {
            report(&self.node, Level::Info, "goal reached");
        }
        self.show_state();
    }

    /// `/diagnostics`: the navigator's health ([`Navigator::diagnosis`]).
    fn publish_diagnostics(&mut self) {
        let Some(now) = self.clock.now() else { return };
        let d = self.nav.diagnosis(now, std::mem::take(&mut self.lateness));
        let name = format!("{}: navigation", self.node.fully_qualified_name());
        let status = DiagnosticStatus::of(&name, &self.nav.world().name, &d);
        let msg = DiagnosticArray {
            header: Header::new(self.clock.stamp(), ""),
            status: vec![status],
        };
        if let Err(e) = self.out.diagnostics.publish(msg) {
            log::warn!("/diagnostics not sent: {e}");
        }
    }

    fn publish_markers(&self) {
        publish_markers(&self.out, &self.nav, &self.clock, self.frame());
    }
}

/// What the navigator listens to.
struct Inputs {
    odom: Subscription<Odometry>,
    goal: Subscription<PoseStamped>,
    /// `/clock`, with `use_sim_time`.
    clock: Option<Subscription<Clock>>,
    /// `collision_topic`, if set.
    collision: Option<Subscription<Bool>>,
    /// `tf` and `tf_static` (relative to the namespace).
    tf: Subscription<TFMessage>,
    tf_static: Subscription<TFMessage>,
    cancel: Server<<Trigger as RosServiceType>::Request, <Trigger as RosServiceType>::Response>,
}

impl Inputs {
    fn new(
        node: &mut Node,
        names: &Names,
        use_sim_time: bool,
        collision_topic: &str,
    ) -> Result<Self, RosError> {
        let clock_name = names.resolve("/clock")?;
        Ok(Inputs {
            odom: super::subscription(node, &names.resolve("odom")?, best_effort(5))?,
            goal: super::subscription(node, &names.resolve("goal_pose")?, reliable(5))?,
            collision: match collision_topic {
                "" => None,
                t => Some(super::subscription(node, &names.resolve(t)?, latched())?),
            },
            tf: super::subscription(node, &names.resolve("tf")?, best_effort(100))?,
            tf_static: super::subscription(
                node,
                &names.resolve("tf_static")?,
                reliable(100).durability(ros2_client::qos::Durability::TransientLocal),
            )?,
            clock: match use_sim_time {
                true => Some(super::subscription(node, &clock_name, best_effort(10))?),
                false => None,
            },
            cancel: node
                .create_server(
                    ServiceMapping::Enhanced,
                    &names.resolve("~/cancel")?,
                    &Trigger::type_name(),
                    reliable(10),
                    reliable(10),
                )
                .map_err(RosError::dds("service ~/cancel"))?,
        })
    }
}

impl NavigatorNode {
    /// The node on `context`, its parameters declared, its endpoints open and its spinner
    /// running; markers and state published once.
    fn start(
        setup: NavigatorSetup,
        context: &Context,
        hooks: Hooks,
    ) -> Result<(Self, Inputs), RosError> {
        let NavigatorSetup {
            names,
            node_name,
            fqn,
            use_sim_time,
            nav,
        } = setup;
        let started = Arc::new(AtomicBool::new(false));
        let (options, param_rx) = params::node_options(nav.params(), &started, |_, _| Ok(()));
        let mut node = context
            .new_node(node_name, options)
            .map_err(RosError::dds(format!("cannot create node {fqn}")))?;
        if use_sim_time {
            node.set_parameter("use_sim_time", ParameterValue::Boolean(true))
                .map_err(|e| RosError::setting("parameter use_sim_time", true, e))?;
        }
        started.store(true, Ordering::SeqCst);
        let collision_topic = nav.params().collision_topic.clone();
        // One ros_discovery_info update for all the endpoints below, not one per endpoint
        // (each carries every node of the participant: quadratic in a fleet).
        node.suppress_node_info_updates(true);
        let inputs = Inputs::new(&mut node, &names, use_sim_time, &collision_topic)?;
        let out = Outputs::new(&mut node, &names, nav.params().stamped_cmd_vel)?;
        let action_name = names.resolve("navigate_to_pose")?;
        let action = Arc::new(NavigateToPoseServer::new(&mut node, &action_name)?);
        let managed = ManagedNode::new(&mut node, &names)?;
        let lifecycle = Arc::new(LifecycleServers::new(&mut node, &names)?);
        node.suppress_node_info_updates(false);
        let spinner = node.spinner().map_err(RosError::dds("spinner"))?;
        tokio::spawn(spinner.spin());
        let p = nav.params();
        let info = format!(
            "navigating in world '{}' ({} obstacles), frame '{}', {} Hz, {}; domain {}",
            nav.world().name,
            nav.world().inner().len(),
            p.global_frame,
            p.control_rate,
            if use_sim_time {
                "sim time"
            } else {
                "wall time"
            },
            super::domain_id()?
        );
        report(&node, Level::Info, &info);
        let clock = match use_sim_time {
            true => RosClock::simulated(),
            false => RosClock::wall(),
        };
        let mut n = NavigatorNode {
            node,
            out,
            clock,
            nav,
            hooks,
            pending: None,
            plan_job: None,
            next_tick: None,
            last_deadline: None,
            param_rx,
            action,
            goals: ActionGoals::default(),
            next_feedback: 0.0,
            prediction: Arc::new(Mutex::new(None)),
            tf_reports: Throttle::new(ODOM_REPORT_INTERVAL),
            lateness: 0.0,
            managed,
            lifecycle,
        };
        n.nav.set_inactive(Some(n.managed.state().label()));
        if n.nav.params().autostart {
            n.autostart()?;
        }
        n.action.publish_statuses(&n.goals);
        n.publish_markers();
        n.show_state();
        publish_map(&n.out.map, n.nav.world(), n.nav.params(), &n.clock);
        Ok((n, inputs))
    }
}

/// Runs a configured navigator as a node of `context` until `shutdown` resolves.
pub async fn serve(
    setup: NavigatorSetup,
    context: Context,
    shutdown: impl std::future::Future<Output = ()>,
    hooks: Hooks,
) -> Result<(), RosError> {
    let use_sim_time = setup.use_sim_time;
    let (mut n, inputs) = NavigatorNode::start(setup, &context, hooks)?;
    let mut wall_tick = tokio::time::interval(Duration::from_secs_f64(n.period()));
    // Markers again every second, for late subscribers with RViz's default volatile QoS.
    let mut markers_tick = tokio::time::interval(MARKERS_PERIOD);
    markers_tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    wall_tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut odom_stream = Box::pin(inputs.odom.async_stream());
    let mut goal_stream = Box::pin(inputs.goal.async_stream());
    let mut tf_stream = Box::pin(inputs.tf.async_stream());
    let mut collision_stream = inputs.collision.as_ref().map(|s| s.async_stream().boxed());
    let mut tf_static_stream = Box::pin(inputs.tf_static.async_stream());
    let mut clock_stream = inputs.clock.as_ref().map(|s| s.async_stream().boxed());
    let mut cancel_stream = Box::pin(inputs.cancel.receive_request_stream());
    let action = n.action.clone();
    let mut action_goal_stream = Box::pin(action.send_goal.receive_request_stream());
    let mut action_cancel_stream = Box::pin(action.cancel.receive_request_stream());
    let mut result_stream = Box::pin(action.get_result.receive_request_stream());
    let lc = n.lifecycle.clone();
    let mut lifecycle_stream = Box::pin(lc.requests());
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = markers_tick.tick() => {
                n.publish_markers();
                n.publish_diagnostics();
            }
            d = wall_tick.tick(), if !use_sim_time => n.on_timer(d),
            Some(m) = async { match clock_stream.as_mut() { Some(s) => s.next().await, None => None } }, if use_sim_time => {
                if let Ok((c, _)) = m {
                    n.on_clock(&c);
                }
            }
            Some(m) = odom_stream.next() => match m {
                Ok((o, info)) => n.on_odom(&o, &info),
                Err(e) => log::warn!("odom: {e:?}"),
            },
            Some(m) = async { match collision_stream.as_mut() { Some(s) => s.next().await, None => None } } => match m {
                Ok((b, _)) => n.on_collision(b.data),
                Err(e) => log::warn!("collision: {e:?}"),
            },
            Some(m) = tf_stream.next() => match m {
                Ok((t, _)) => n.on_tf(&t, false),
                Err(e) => log::warn!("tf: {e:?}"),
            },
            Some(m) = tf_static_stream.next() => match m {
                Ok((t, _)) => n.on_tf(&t, true),
                Err(e) => log::warn!("tf_static: {e:?}"),
            },
            Some(m) = goal_stream.next() => match m {
                Ok((g, _)) => n.on_goal(&g),
                Err(e) => log::warn!("goal_pose: {e:?}"),
            },
            planned = async { match n.pending.as_mut() { Some((_, h)) => h.await, None => std::future::pending().await } }, if n.pending.is_some() => {
                n.on_planned(planned);
            }
            Some(r) = cancel_stream.next() => match r {
                Ok((id, _)) => {
                    let resp = n.on_cancel();
                    if let Err(e) = inputs.cancel.async_send_response(id, resp).await {
                        log::warn!("~/cancel response: {e:?}");
                    }
                }
                Err(e) => log::warn!("~/cancel: {e:?}"),
            },
            Some(r) = action_goal_stream.next() => match r {
                Ok((q, req)) => n.on_action_goal(q, req.goal_id, req.goal),
                Err(e) => log::warn!("navigate_to_pose goal: {e:?}"),
            },
            Some(r) = action_cancel_stream.next() => match r {
                Ok((q, req)) => n.on_action_cancel(q, req),
                Err(e) => log::warn!("navigate_to_pose cancel: {e:?}"),
            },
            Some(r) = result_stream.next() => match r {
                Ok((q, req)) => n.on_result_request(q, req.goal_id),
                Err(e) => log::warn!("navigate_to_pose result: {e:?}"),
            },
            Some(req) = lifecycle_stream.next() => n.on_lifecycle(&lc, req),
        }
        n.on_parameters();
        n.settle_goals();
    }
    n.stop();
    report(&n.node, Level::Info, "shutting down: robot stopped");
    // Let the last messages leave before the participant goes.
    tokio::time::sleep(Duration::from_millis(200)).await;
    Ok(())
}

/// `~/map`: the world's inflated free space (0 free, 100 occupied) in `global_frame`.
fn publish_map(
    map: &Publisher<OccupancyGrid>,
    world: &World,
    p: &NavigatorParams,
    clock: &RosClock,
) {
    let g = world.free_grid(p.map_resolution);
    let stamp = clock.stamp();
    let grid = OccupancyGrid {
        header: Header::new(stamp, &p.global_frame),
        info: MapMetaData {
            map_load_time: stamp,
            resolution: g.resolution as f32,
            width: g.width as u32,
            height: g.height as u32,
            origin: Pose::planar(g.origin.x, g.origin.y, 0.0),
        },
        data: g.free.iter().map(|&f| if f { 0 } else { 100 }).collect(),
    };
    if let Err(e) = map.publish(grid) {
        log::warn!("~/map not sent: {e}");
    }
}

/// The result message of an action goal's outcome.
fn result(o: &Outcome) -> NavigateToPoseResult {
    NavigateToPoseResult {
        error_code: o.error_code,
        error_msg: o.error_msg.clone(),
    }
}

/// `~/plan`: the closed loop predicted from the latest pose; its length and duration.
fn publish_plan(plan: &Publisher<Path>, nav: &Navigator, clock: &RosClock) -> Prediction {
    let p = nav.params();
    let header = Header::new(clock.stamp(), &p.global_frame);
    let path = nav.predicted_path(p.control_rate, p.plan_horizon);
    let prediction = Prediction::of_path(&path, p.control_rate);
    let poses = path
        .iter()
        .map(|z| PoseStamped {
            header: header.clone(),
            pose: Pose::planar(z.x, z.y, z.z),
        })
        .collect();
    let _ = plan.publish(Path { header, poses });
    prediction
}

fn outline(shape: &Superellipse) -> Vec<Point> {
    (0..=96)
        .map(|k| {
            let p = shape.boundary_point(2.0 * PI * k as f64 / 96.0);
            Point::new(p.x, p.y, 0.0)
        })
        .collect()
}

fn publish_markers(out: &Outputs, nav: &Navigator, clock: &RosClock, frame: &str) {
    let header = Header::new(clock.stamp(), frame);
    let color = |r, g, b, a| ColorRGBA { r, g, b, a };
    let base = |ns: &str, id: i32, kind: i32| Marker {
        header: header.clone(),
        ns: ns.into(),
        id,
        r#type: kind,
        action: Marker::ADD,
        pose: Pose::planar(0.0, 0.0, 0.0),
        ..Default::default()
    };
    let mut markers = vec![Marker {
        action: Marker::DELETEALL,
        ..base("", 0, 0)
    }];
    let world = nav.world();
    for (i, (fp, o)) in world.footprints.iter().zip(&world.obstacles).enumerate() {
        let mut m = base("obstacles", i as i32, Marker::LINE_STRIP);
        m.scale.x = 0.03;
        m.color = color(0.2, 0.2, 0.2, 1.0);
        m.points = outline(fp);
        m.text = o.name.clone();
        markers.push(m);
        if world.inflation > 0.0 {
            let mut m = base("inflated", i as i32, Marker::LINE_STRIP);
            m.scale.x = 0.015;
            m.color = color(0.9, 0.5, 0.1, 0.8);
            m.points = outline(&o.shape);
            markers.push(m);
        }
    }
    if let Some(sc) = nav.scenario() {
        for (i, p) in sc
            .critical
            .points
            .iter()
            .filter(|p| p.kind != CriticalKind::Goal)
            .enumerate()
        {
            let mut m = base("critical_points", i as i32, Marker::SPHERE);
            m.pose = Pose::planar(p.x, p.y, p.theta_s.unwrap_or(0.0));
            m.scale = super::msg::geometry_msgs::Vector3::new(0.12, 0.12, 0.12);
            m.color = match p.kind {
                CriticalKind::Saddle => color(0.9, 0.1, 0.1, 1.0),
                CriticalKind::LocalMinimum => color(0.6, 0.0, 0.8, 1.0),
                _ => color(0.4, 0.4, 0.4, 1.0),
            };
            markers.push(m);
        }
        markers.push(certificate_text(
            base("certificate", 0, Marker::TEXT_VIEW_FACING),
            world,
            sc.certificate.summary(),
        ));
        let g = sc.goal;
        let mut m = base("goal", 0, Marker::ARROW);
        m.pose = Pose::planar(g.x, g.y, g.z);
        m.scale = super::msg::geometry_msgs::Vector3::new(0.4, 0.06, 0.06);
        m.color = color(1.0, 0.8, 0.0, 1.0);
        markers.push(m);
    }
    if let NavState::Refused(GoalRefused::Uncertified(u)) = nav.state() {
        let text = format!("{}\n{}", u.certificate.summary(), nav.state());
        let m = base("certificate", 0, Marker::TEXT_VIEW_FACING);
        markers.push(certificate_text(m, world, text));
    }
    let _ = out.markers.publish(MarkerArray { markers });
}

/// The certificate as text above the world's top left corner.
fn certificate_text(mut m: Marker, world: &World, text: String) -> Marker {
    let (lo, hi) = world.bounds();
    m.pose = Pose::planar(lo.x, hi.y + 0.8, 0.0);
    m.scale.z = 0.25;
    m.color = ColorRGBA {
        r: 1.0,
        g: 1.0,
        b: 1.0,
        a: 1.0,
    };
    m.text = text;
    m
}

impl Managed for NavigatorNode {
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
