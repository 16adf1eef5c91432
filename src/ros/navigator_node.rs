//! The navigator node: odometry and goals in, `cmd_vel` and feedback out. All decisions are
//! [`Navigator`](crate::control::navigator::Navigator)'s; this file only translates messages and time.

use super::msg::builtin_interfaces::TimeExt;
use super::msg::geometry_msgs::{Point, Pose, PoseStamped, Twist, TwistStamped};
use super::msg::nav_msgs::{Odometry, Path};
use super::msg::rosgraph_msgs::Clock;
use super::msg::std_msgs::{ColorRGBA, Float64, Header, String as RosString};
use super::msg::std_srvs::{Trigger, TriggerResponse};
use super::msg::visualization_msgs::{Marker, MarkerArray};
use super::msg::RosServiceType;
use super::params::{self, any, non_negative, positive, ParamExt, ParamSpec};
use super::{best_effort, latched, relative_name, reliable, report, LoopStats, RosClock};
use crate::control::escape::EscapeParams;
use crate::control::navigator::{ControlTrigger, NavState, Navigator, NavigatorParams};
use crate::control::sampled::{SampledDesign, SampledParams};
use crate::control::{ControlParams, Saturation};
use crate::model::critical::CriticalKind;
use crate::model::obstacle::Superellipse;
use crate::model::world::World;
use futures::StreamExt;
use log::Level;
use ros2_client::{
    Context, Name, Node, NodeName, NodeOptions, ParameterValue, Publisher, ServiceMapping,
};
use std::f64::consts::PI;
use std::path::PathBuf;
use std::sync::{mpsc, Arc};
use std::time::Duration;

/// The navigator's parameters, with their defaults.
pub fn specs() -> Vec<ParamSpec> {
    use ParameterValue::{Boolean as B, Double as D, String as S};
    let p = |name,
             default,
             read_only,
             check: fn(&ParameterValue) -> Result<(), String>,
             description| ParamSpec {
        name,
        default,
        description,
        read_only,
        check,
    };
    let c = ControlParams::default();
    let e = EscapeParams::default();
    let n = NavigatorParams::default();
    let sd = SampledParams::default();
    vec![
        p(
            "world_file",
            S(String::new()),
            true,
            any,
            "world YAML (overridden by --world)",
        ),
        p(
            "world_frame",
            S("odom".into()),
            true,
            any,
            "frame of odometry, goals and markers",
        ),
        p(
            "control_rate",
            D(50.0),
            true,
            positive,
            "control loop rate, Hz",
        ),
        p(
            "control_trigger",
            S("odometry".into()),
            true,
            trigger_check,
            "odometry (a command per odometry message, at most 1/(0.75/control_rate) Hz; the timer stops a stale robot) | timer (a command per control_rate tick)",
        ),
        p(
            "stamped_cmd_vel",
            B(false),
            true,
            any,
            "publish geometry_msgs/TwistStamped instead of Twist",
        ),
        p(
            "xy_goal_tolerance",
            D(n.xy_goal_tolerance),
            false,
            positive,
            "position tolerance of success, m",
        ),
        p(
            "yaw_goal_tolerance",
            D(n.yaw_goal_tolerance),
            false,
            positive,
            "heading tolerance of success, rad",
        ),
        p(
            "odom_timeout",
            D(n.odom_timeout),
            false,
            positive,
            "odometry older than this stops the robot, s",
        ),
        p("alpha", D(c.alpha), false, positive, "α of eq 42"),
        p("beta", D(c.beta), false, positive, "β of eq 10"),
        p("eps_g", D(c.eps_g), false, positive, "ε_g of eq 43"),
        p(
            "saturation",
            S("bounded".into()),
            false,
            saturation_check,
            "none (eq 42) | bounded (eq 51) | normalized (eq 59)",
        ),
        p(
            "k_l",
            D(c.k_l),
            false,
            positive,
            "k_L of eq 51: speed bound",
        ),
        p("k1", D(c.k1), false, positive, "k1 of eq 59"),
        p("k2", D(c.k2), false, positive, "k2 of eq 59"),
        p(
            "saddle_escape",
            B(e.enabled),
            false,
            any,
            "the saddle escape of Sect. 3.3",
        ),
        p(
            "tau",
            D(e.tau),
            false,
            positive,
            "τ: radius of the saddle neighbourhoods (eq 52), m",
        ),
        p(
            "turn_time",
            D(e.turn_time),
            false,
            positive,
            "T of eqs 56-57, s",
        ),
        p(
            "sampled_design",
            S("retimed".into()),
            false,
            sampled_design_check,
            "retimed (held arcs that follow the continuous path) | paper (eq 54 held)",
        ),
        p(
            "max_command_change",
            D(sd.max_command_change),
            false,
            positive,
            "ρ: largest relative change of the law's command over one held arc",
        ),
        p(
            "plan_rate",
            D(2.0),
            false,
            positive,
            "how often ~/plan is published, Hz",
        ),
        p(
            "plan_horizon",
            D(30.0),
            false,
            non_negative,
            "how far ~/plan looks ahead, s",
        ),
    ]
}

fn saturation_check(v: &ParameterValue) -> Result<(), String> {
    parse_saturation(&v.string()).map(|_| ())
}

fn sampled_design_check(v: &ParameterValue) -> Result<(), String> {
    parse_sampled_design(&v.string()).map(|_| ())
}

fn trigger_check(v: &ParameterValue) -> Result<(), String> {
    parse_trigger(&v.string()).map(|_| ())
}

fn parse_trigger(s: &str) -> Result<ControlTrigger, String> {
    match s {
        "odometry" => Ok(ControlTrigger::Odometry),
        "timer" => Ok(ControlTrigger::Timer),
        other => Err(format!("'{other}' is not one of odometry, timer")),
    }
}

fn parse_sampled_design(s: &str) -> Result<SampledDesign, String> {
    match s {
        "retimed" => Ok(SampledDesign::Retimed),
        "paper" => Ok(SampledDesign::Paper),
        other => Err(format!("'{other}' is not one of retimed, paper")),
    }
}

fn parse_saturation(s: &str) -> Result<Saturation, String> {
    match s {
        "none" => Ok(Saturation::None),
        "bounded" => Ok(Saturation::Bounded),
        "normalized" => Ok(Saturation::Normalized),
        other => Err(format!("'{other}' is not one of none, bounded, normalized")),
    }
}

/// Command-line arguments of `navfield navigator`.
#[derive(Debug, Clone)]
pub struct NavigatorArgs {
    pub params_file: Option<PathBuf>,
    pub world: Option<PathBuf>,
    pub namespace: String,
    pub node_name: String,
    /// Parameter values that override the file's (as `-p name:=value` would), checked alike.
    pub overrides: Vec<(String, ParameterValue)>,
}

/// The current parameter values, by name.
struct Values(Vec<(String, ParameterValue)>);

impl Values {
    fn get(&self, name: &str) -> ParameterValue {
        self.0
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.clone())
            .unwrap_or(ParameterValue::NotSet)
    }

    fn set(&mut self, name: &str, v: ParameterValue) {
        self.0.retain(|(n, _)| n != name);
        self.0.push((name.to_string(), v));
    }

    fn navigator_params(&self) -> Result<NavigatorParams, String> {
        let f = |n: &str| self.get(n).f64();
        Ok(NavigatorParams {
            xy_goal_tolerance: f("xy_goal_tolerance"),
            yaw_goal_tolerance: f("yaw_goal_tolerance"),
            odom_timeout: f("odom_timeout"),
            control: ControlParams {
                alpha: f("alpha"),
                beta: f("beta"),
                eps_g: f("eps_g"),
                saturation: parse_saturation(&self.get("saturation").string())?,
                k_l: f("k_l"),
                k1: f("k1"),
                k2: f("k2"),
            },
            escape: EscapeParams {
                enabled: self.get("saddle_escape").bool(),
                tau: f("tau"),
                turn_time: f("turn_time"),
                ..EscapeParams::default()
            },
            sampled: SampledParams {
                design: parse_sampled_design(&self.get("sampled_design").string())?,
                max_command_change: f("max_command_change"),
                ..SampledParams::default()
            },
            control_rate: f("control_rate"),
            trigger: parse_trigger(&self.get("control_trigger").string())?,
        })
    }
}

/// Control cycles for which a stop is repeated after a goal ends.
const STOP_REPEATS: u32 = 5;

/// A goal being planned off the control loop, with its pose.
type PendingGoal = (
    [f64; 3],
    tokio::task::JoinHandle<Result<crate::sim::simulate::Scenario, String>>,
);

/// Publishers of the navigator.
struct Outputs {
    cmd: Option<Publisher<Twist>>,
    cmd_stamped: Option<Publisher<TwistStamped>>,
    state: Publisher<RosString>,
    potential: Publisher<Float64>,
    markers: Publisher<MarkerArray>,
    plan: Arc<Publisher<Path>>,
}

impl Outputs {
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
    ns: String,
    node_name: NodeName,
    base_name: String,
    fqn: String,
    specs: Vec<ParamSpec>,
    values: Values,
    use_sim_time: bool,
    world_frame: String,
    control_rate: f64,
    nav: Navigator,
}

/// Reads the parameter file, applies `overrides` and loads the world: every check that needs
/// no DDS, so bad input is reported before a participant starts.
pub fn configure(args: &NavigatorArgs) -> Result<NavigatorSetup, String> {
    let ns = super::namespace(&args.namespace)?;
    let node_name = NodeName::new(&ns, &args.node_name)
        .map_err(|e| format!("node name '{}': {e:?}", args.node_name))?;
    let fqn = node_name.fully_qualified_name();
    let specs = specs();
    let mut file = match &args.params_file {
        Some(p) => params::load_file(p, &fqn, &specs)?,
        None => Vec::new(),
    };
    params::apply_overrides(&mut file, &args.overrides, &specs)?;
    let mut values = Values(
        specs
            .iter()
            .map(|s| (s.name.to_string(), params::value_of(&specs, &file, s.name)))
            .collect(),
    );
    let use_sim_time = file.iter().any(|(n, v)| n == "use_sim_time" && v.bool());
    let world_path = match &args.world {
        Some(p) => p.clone(),
        None => {
            let w = values.get("world_file").string();
            if w.is_empty() {
                return Err("no world: give --world FILE or the parameter world_file".into());
            }
            PathBuf::from(w)
        }
    };
    let world =
        World::from_file(&world_path).map_err(|e| format!("{}: {e}", world_path.display()))?;
    values.set(
        "world_file",
        ParameterValue::String(world_path.display().to_string()),
    );
    let world_frame = values.get("world_frame").string();
    let control_rate = values.get("control_rate").f64();
    let nav = Navigator::new(world, values.navigator_params()?);
    Ok(NavigatorSetup {
        ns,
        node_name,
        base_name: args.node_name.clone(),
        fqn,
        specs,
        values,
        use_sim_time,
        world_frame,
        control_rate,
        nav,
    })
}

/// Runs the navigator until Ctrl-C or SIGTERM.
pub async fn run(args: NavigatorArgs) -> Result<(), String> {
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
    pub planning_gate: Option<Arc<std::sync::Mutex<()>>>,
}

/// Runs a configured navigator as a node of `context` until `shutdown` resolves.
pub async fn serve(
    setup: NavigatorSetup,
    context: Context,
    shutdown: impl std::future::Future<Output = ()>,
    hooks: Hooks,
) -> Result<(), String> {
    let Hooks {
        stats,
        planning_gate,
    } = hooks;
    let NavigatorSetup {
        ns,
        node_name,
        base_name,
        fqn,
        specs,
        mut values,
        use_sim_time,
        world_frame,
        control_rate,
        mut nav,
    } = setup;
    let (param_tx, param_rx) = mpsc::channel::<(String, ParameterValue)>();
    let mut options = NodeOptions::new()
        .enable_rosout(true)
        .start_parameter_services(true);
    for (name, v) in &values.0 {
        options = options.declare_parameter(name, v.clone());
    }
    let validator_specs = specs.clone();
    // Declarations pass through the validator too; read-only applies once the node is up.
    let started = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let started_v = started.clone();
    let started_a = started.clone();
    options = options
        .parameter_validator(Box::new(move |name, value| {
            let started = started_v.load(std::sync::atomic::Ordering::SeqCst);
            if name == "use_sim_time" {
                return if started {
                    Err("use_sim_time is read-only here: set it in the parameter file".into())
                } else {
                    Ok(())
                };
            }
            let spec = validator_specs
                .iter()
                .find(|s| s.name == name)
                .ok_or_else(|| format!("unknown parameter '{name}'"))?;
            if spec.read_only && started {
                return Err(format!(
                    "{name} is read-only: restart the node to change it"
                ));
            }
            params::validate(spec, value).map(|_| ())
        }))
        .parameter_set_action(Box::new(move |name, value| {
            if started_a.load(std::sync::atomic::Ordering::SeqCst) {
                let _ = param_tx.send((name.to_string(), value.clone()));
            }
            Ok(())
        }));
    let mut node = context
        .new_node(node_name, options)
        .map_err(|e| format!("cannot create node {fqn}: {e:?}"))?;
    if use_sim_time {
        node.set_parameter("use_sim_time", ParameterValue::Boolean(true))
            .map_err(|e| format!("use_sim_time: {e}"))?;
    }
    started.store(true, std::sync::atomic::Ordering::SeqCst);

    let odom_sub =
        super::subscription::<Odometry>(&mut node, &relative_name(&ns, "odom")?, best_effort(5))?;
    let goal_sub = super::subscription::<PoseStamped>(
        &mut node,
        &relative_name(&ns, "goal_pose")?,
        reliable(5),
    )?;
    let clock_name = Name::new("/", "clock").expect("valid name");
    let clock_sub = if use_sim_time {
        Some(super::subscription::<Clock>(
            &mut node,
            &clock_name,
            best_effort(10),
        )?)
    } else {
        None
    };
    let stamped = values.get("stamped_cmd_vel").bool();
    let cmd_name = relative_name(&ns, "cmd_vel")?;
    let pn = {
        let (ns, base) = (ns.clone(), base_name.clone());
        move |t: &str| super::private_topic(&ns, &base, t)
    };
    let out = Outputs {
        cmd: if stamped {
            None
        } else {
            Some(super::publisher(&mut node, &cmd_name, reliable(10))?)
        },
        cmd_stamped: if stamped {
            Some(super::publisher(&mut node, &cmd_name, reliable(10))?)
        } else {
            None
        },
        state: super::publisher(&mut node, &pn("state"), latched())?,
        potential: super::publisher(&mut node, &pn("potential"), reliable(10))?,
        markers: super::publisher(&mut node, &pn("markers"), latched())?,
        plan: Arc::new(super::publisher(&mut node, &pn("plan"), reliable(1))?),
    };
    let cancel_srv = node
        .create_server::<<Trigger as RosServiceType>::Request, <Trigger as RosServiceType>::Response>(
            ServiceMapping::Enhanced,
            &pn("cancel"),
            &Trigger::type_name(),
            reliable(10),
            reliable(10),
        )
        .map_err(|e| format!("service ~/cancel: {e:?}"))?;
    let spinner = node.spinner().map_err(|e| format!("spinner: {e:?}"))?;
    tokio::spawn(spinner.spin());

    let clock = if use_sim_time {
        RosClock::simulated()
    } else {
        RosClock::wall()
    };
    report(
        &node,
        Level::Info,
        &format!(
            "navigating in world '{}' ({} obstacles), frame '{world_frame}', {control_rate} Hz, {}; domain {}",
            nav.world().name,
            nav.world().inner().len(),
            if use_sim_time { "sim time" } else { "wall time" },
            super::domain_id()?
        ),
    );
    publish_markers(&out, &nav, &clock, &world_frame);
    let mut last_state = String::new();
    publish_state(&out, &node, &nav.state().to_string(), &mut last_state);

    let period = 1.0 / control_rate;
    let mut wall_tick = tokio::time::interval(Duration::from_secs_f64(period));
    wall_tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut next_tick: Option<f64> = None;
    let mut next_plan = f64::NEG_INFINITY;
    // ~/plan simulates the loop tens of seconds ahead (milliseconds to tens of milliseconds of
    // CPU): off the control loop, on a snapshot of the navigator, one at a time.
    let mut plan_job: Option<tokio::task::JoinHandle<()>> = None;
    let mut active = false;
    let mut stop_repeats = 0u32;
    let mut last_odom_warning: Option<std::time::Instant> = None;
    let mut pending: Option<PendingGoal> = None;
    let mut odom_stream = Box::pin(odom_sub.async_stream());
    let mut goal_stream = Box::pin(goal_sub.async_stream());
    let mut clock_stream = clock_sub.as_ref().map(|s| s.async_stream().boxed());
    let mut cancel_stream = Box::pin(cancel_srv.receive_request_stream());
    tokio::pin!(shutdown);

    let mut last_deadline: Option<tokio::time::Instant> = None;
    let trigger = nav.params().trigger;
    loop {
        let mut tick_now = None;
        // The timer's tick; and (odometry trigger, wall time) how long after its reception an
        // odometry message starts its cycle.
        let mut deadline = None;
        let mut odom_lateness = None;
        let mut from_timer = false;
        tokio::select! {
            _ = &mut shutdown => break,
            d = wall_tick.tick(), if !use_sim_time => {
                tick_now = clock.now();
                deadline = Some(d);
                from_timer = true;
            }
            Some(m) = async { match clock_stream.as_mut() { Some(s) => s.next().await, None => None } }, if use_sim_time => {
                if let Ok((c, _)) = m {
                    clock.set_sim(c.clock.as_secs_f64());
                    if let Some(t) = clock.now() {
                        let due = next_tick.get_or_insert(t);
                        if t >= *due {
                            // Keep the grid; skip missed ticks rather than bursting.
                            *due += period * ((t - *due) / period).floor().max(0.0) + period;
                            tick_now = Some(t);
                            from_timer = true;
                        }
                    }
                }
            }
            Some(m) = odom_stream.next() => match m {
                Ok((o, info)) => {
                    let p = &o.pose.pose;
                    if let Some(now) = clock.now() {
                        match nav.on_odom(now, p.position.x, p.position.y, p.orientation.yaw()) {
                            Ok(()) if nav.command_due(now) => {
                                tick_now = Some(now);
                                if !use_sim_time {
                                    // From DDS reception (rustdds' stamp), else from the message's stamp.
                                    let since = info.received_timestamp().map_or(o.header.stamp.as_secs_f64(), |t| t.to_nanos() as f64 * 1e-9);
                                    odom_lateness = Some(Duration::from_secs_f64((now - since).max(0.0)));
                                }
                            }
                            Ok(()) => {}
                            Err(e) => {
                                // One warning every few seconds, not one per message.
                                if last_odom_warning.is_none_or(|t: std::time::Instant| t.elapsed() > Duration::from_secs(2)) {
                                    report(&node, Level::Warn, &e);
                                    last_odom_warning = Some(std::time::Instant::now());
                                }
                            }
                        }
                    }
                }
                Err(e) => log::warn!("odom: {e:?}"),
            },
            Some(m) = goal_stream.next() => match m {
                Ok((g, _)) => {
                    out.command(&clock, &world_frame, 0.0, 0.0);
                    let frame = if g.header.frame_id.is_empty() { world_frame.clone() } else { g.header.frame_id.clone() };
                    let p = &g.pose;
                    let goal = [p.position.x, p.position.y, p.orientation.yaw()];
                    // A newer goal supersedes one still being planned.
                    pending = None;
                    match nav.begin_goal(&frame, &world_frame, goal[0], goal[1], goal[2]) {
                        // The critical points take tens of milliseconds: off the loop.
                        Ok(req) => {
                            let gate = planning_gate.clone();
                            pending = Some((goal, tokio::task::spawn_blocking(move || {
                                let _turn = gate.as_ref().map(|g| g.lock().unwrap_or_else(|p| p.into_inner()));
                                req.plan()
                            })));
                        }
                        Err(reason) => report(&node, Level::Warn, &format!("goal refused: {reason}")),
                    }
                    active = false;
                    publish_markers(&out, &nav, &clock, &world_frame);
                    publish_state(&out, &node, &nav.state().to_string(), &mut last_state);
                }
                Err(e) => log::warn!("goal_pose: {e:?}"),
            },
            planned = async { match pending.as_mut() { Some((_, h)) => h.await, None => std::future::pending().await } }, if pending.is_some() => {
                let (goal, _) = pending.take().expect("guarded by the branch condition");
                let planned = planned.map_err(|e| format!("planning failed: {e}")).and_then(|r| r);
                match nav.finish_goal(planned) {
                    Ok(crit) => {
                        let saddles = crit.saddles().count();
                        let warnings = crit.warnings.clone();
                        report(&node, Level::Info, &format!(
                            "goal ({:.3}, {:.3}, {:.3}): {saddles} saddle(s)", goal[0], goal[1], goal[2]));
                        for w in warnings {
                            report(&node, Level::Warn, &w);
                        }
                        active = true;
                        next_plan = f64::NEG_INFINITY;
                    }
                    Err(reason) => report(&node, Level::Warn, &format!("goal refused: {reason}")),
                }
                publish_markers(&out, &nav, &clock, &world_frame);
                publish_state(&out, &node, &nav.state().to_string(), &mut last_state);
            }
            Some(r) = cancel_stream.next() => match r {
                Ok((id, _)) => {
                    let had = nav.scenario().is_some() || pending.is_some();
                    pending = None;
                    nav.cancel();
                    out.command(&clock, &world_frame, 0.0, 0.0);
                    publish_state(&out, &node, &nav.state().to_string(), &mut last_state);
                    let resp = if had { TriggerResponse::ok("goal canceled") } else { TriggerResponse::ok("no active goal") };
                    if let Err(e) = cancel_srv.async_send_response(id, resp).await {
                        log::warn!("~/cancel response: {e:?}");
                    }
                }
                Err(e) => log::warn!("~/cancel: {e:?}"),
            },
        }
        if let (Some(s), Some(late), true) = (&stats, odom_lateness, active) {
            s.record(late, 0);
        }
        if let (Some(s), Some(d), ControlTrigger::Timer) = (&stats, deadline, trigger) {
            // Deadlines the interval skipped after a stall count as late cycles too.
            let missed = last_deadline.map_or(0, |l| {
                ((d - l).as_secs_f64() / period).round().max(1.0) as u64 - 1
            });
            last_deadline = Some(d);
            if active {
                s.record(
                    tokio::time::Instant::now().saturating_duration_since(d),
                    missed,
                );
            }
        }
        // Parameter changes from `ros2 param set`, already validated.
        let mut changed = false;
        while let Ok((name, v)) = param_rx.try_recv() {
            values.set(&name, v);
            changed = true;
        }
        if changed {
            match values.navigator_params().and_then(|p| nav.set_params(p)) {
                Ok(()) => report(&node, Level::Info, "parameters updated"),
                Err(e) => report(
                    &node,
                    Level::Warn,
                    &format!("parameters refused, old ones kept: {e}"),
                ),
            }
        }
        let Some(now) = tick_now else { continue };
        let tick = if from_timer {
            match nav.watchdog(now) {
                Some(t) => t,
                None => continue,
            }
        } else {
            nav.tick(now)
        };
        if matches!(tick.state, NavState::StaleOdom) && !matches!(last_state.as_str(), "stale_odom")
        {
            report(&node, Level::Warn, "odometry is stale or missing: stopping");
        }
        if active {
            out.command(&clock, &world_frame, tick.u.x, tick.u.y);
            stop_repeats = STOP_REPEATS;
            if let Some(v) = tick.potential {
                let _ = out.potential.publish(Float64 { data: v });
            }
            if now >= next_plan && plan_job.as_ref().is_none_or(|j| j.is_finished()) {
                next_plan = now + 1.0 / values.get("plan_rate").f64();
                let (plan, snapshot, clock, frame) = (
                    out.plan.clone(),
                    nav.clone(),
                    clock.clone(),
                    world_frame.clone(),
                );
                let horizon = values.get("plan_horizon").f64();
                plan_job = Some(tokio::task::spawn_blocking(move || {
                    publish_plan(&plan, &snapshot, &clock, &frame, now, control_rate, horizon)
                }));
            }
        } else if stop_repeats > 0 {
            // A stop is sent for a few cycles, so a best-effort subscriber cannot miss it.
            out.command(&clock, &world_frame, 0.0, 0.0);
            stop_repeats -= 1;
        }
        if tick.state == NavState::Succeeded && active {
            report(&node, Level::Info, "goal reached");
        }
        active = nav.scenario().is_some();
        publish_state(&out, &node, &tick.state.to_string(), &mut last_state);
    }
    out.command(&clock, &world_frame, 0.0, 0.0);
    report(&node, Level::Info, "shutting down: robot stopped");
    // Let the last messages leave before the participant goes.
    tokio::time::sleep(Duration::from_millis(200)).await;
    Ok(())
}

fn publish_state(out: &Outputs, node: &Node, state: &str, last: &mut String) {
    if state != last {
        if state.starts_with("refused") {
            report(node, Level::Warn, &format!("state: {state}"));
        }
        let _ = out.state.publish(RosString {
            data: state.to_string(),
        });
        *last = state.to_string();
    }
}

fn publish_plan(
    plan: &Publisher<Path>,
    nav: &Navigator,
    clock: &RosClock,
    frame: &str,
    _now: f64,
    rate: f64,
    horizon: f64,
) {
    let header = Header::new(clock.stamp(), frame);
    let poses = nav
        .plan(rate, horizon)
        .iter()
        .map(|z| PoseStamped {
            header: header.clone(),
            pose: Pose::planar(z.x, z.y, z.z),
        })
        .collect();
    let _ = plan.publish(Path { header, poses });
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
        let g = sc.goal;
        let mut m = base("goal", 0, Marker::ARROW);
        m.pose = Pose::planar(g.x, g.y, g.z);
        m.scale = super::msg::geometry_msgs::Vector3::new(0.4, 0.06, 0.06);
        m.color = color(1.0, 0.8, 0.0, 1.0);
        markers.push(m);
    }
    let _ = out.markers.publish(MarkerArray { markers });
}
