//! `navfield fleet`: many robot pairs (navigator + simulated robot) in one process, in one
//! world, each with its own start and goal.
//!
//! Localhost discovery reaches only about 12 participants per domain, and one process per
//! computer is how a multi-robot deployment runs, so all navigators share one DDS participant
//! (one [`Context`](ros2_client::Context)), all simulated robots a second one and the
//! supervisor a third: three participants whatever the number of robots. (Not one: rustdds
//! 0.15.1 with localhost-only discovery delivered nothing between a writer and a reader of the
//! same participant, until `patches/rustdds/0003`; `examples/same_participant.rs` shows it.) Robot `i` lives in the namespace `/robot_i`: `/robot_i/navigator` and `/robot_i/sim_robot`,
//! the same nodes `navfield navigator` and `navfield sim-robot` run, talking over DDS
//! (`/robot_i/odom`, `/robot_i/cmd_vel`). A supervisor node `/fleet` publishes each goal on
//! `/robot_i/goal_pose` and follows `/robot_i/navigator/state` and
//! `/robot_i/sim_robot/collision`. The simulated robots do not see each other: each one only
//! knows the world's obstacles.
//!
//! Starts and goals come from `--seed`: uniform in the free space, at least [`CLEARANCE`] m
//! (beyond the world's inflation) from every obstacle, goals [`MIN_TRIP`]..[`MAX_TRIP`] m from
//! their start, starts and goals at least `--spacing` ([`DEFAULT_SPACING`]) apart, and a pair
//! is kept only if the sampled closed loop at the control rate
//! reaches the goal offline within `--trip-limit` s without collision.
//!
//! Timing: wall time (no `/clock`, which is global per domain). A control cycle is *late*
//! when it starts more than `--late-fraction` of the period (default 20 %, 4 ms at 50 Hz)
//! after its deadline; only cycles while a goal is active count. The deadline of a cycle
//! started by odometry (`--control-trigger odometry`, the default) is the odometry's reception
//! by the navigators' DDS participant (rustdds' receive stamp); on the timer it is the tick, and
//! a tick the interval skipped after a stall is late too.

use super::msg::geometry_msgs::{Pose, PoseStamped};
use super::msg::std_msgs::{Bool, Header, String as RosString};
use super::{latched, relative_name, reliable, LoopSnapshot, LoopStats, RosClock, RosError};
use super::{navigator_node, sim_robot_node, NodeArgs};
use crate::model::world::World;
use crate::sim::simulate::{simulate, Mode, Scenario, SimOptions};
use crate::sim::sweep::random_pose;
use crate::State;
use futures::StreamExt;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use ros2_client::ParameterValue;
use serde::Serialize;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Free space kept around every start and goal beyond the world's inflation, m.
pub const CLEARANCE: f64 = 0.3;
/// Shortest and longest straight-line distance from a start to its goal, m.
pub const MIN_TRIP: f64 = 1.5;
/// Longest straight-line distance from a start to its goal, m.
pub const MAX_TRIP: f64 = 4.0;
/// Default least distance between two starts and between two goals, m (`--spacing`): about
/// the footprint of a small base. The simulated robots do not see each other, so it only keeps
/// the missions apart; at 0.5 m the room held no more than about 47 missions whose goal can be
/// certified (the areas where goals certify fill up first).
pub const DEFAULT_SPACING: f64 = 0.3;
/// Upper bound of `--robots`.
pub const MAX_ROBOTS: usize = 500;
/// File descriptors a robot pair holds, measured (`ls /proc/PID/fd` during `navfield fleet
/// --robots 10` and `30`: 2,653 and 7,653): rustdds 0.15 opens a socket pair (2 descriptors)
/// for the status channel of every writer and two for every reader (status, and its wake-up),
/// and a navigator and a simulated robot have about 60 endpoints between them.
pub const FDS_PER_PAIR: u64 = 250;
/// File descriptors of the fleet process besides its robot pairs (the same measurement).
pub const FDS_BASE: u64 = 160;

/// The soft limit on open files of this process (`ulimit -n`), from `/proc/self/limits`.
pub fn open_files_limit() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = s.lines().find(|l| l.starts_with("Max open files"))?;
    line.split_whitespace().nth(3)?.parse().ok()
}

/// Refuses a fleet that would run out of file descriptors: a node that cannot open its
/// endpoints stays unconfigured, and the run would end after `--timeout` with no answer.
fn check_open_files(robots: usize, limit: Option<u64>) -> Result<(), RosError> {
    let need = FDS_BASE + FDS_PER_PAIR * robots as u64;
    match limit {
        Some(limit) if need > limit => Err(RosError::setting(
            "--robots",
            robots,
            format!(
                "needs about {need} open files ({FDS_PER_PAIR} per robot pair: rustdds opens a \
                 socket pair for each endpoint's status channel and each reader's wake-up), \
                 more than this process may open ({limit}, `ulimit -n`): raise `ulimit -n` \
                 (as far as `ulimit -Hn`) or run at most {} robots",
                limit.saturating_sub(FDS_BASE) / FDS_PER_PAIR
            ),
        )),
        _ => Ok(()),
    }
}

/// Arguments of `navfield fleet` (its command line, too).
#[derive(Debug, Clone)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct FleetArgs {
    /// Number of robots.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 5))]
    pub robots: usize,
    /// World file of every robot.
    #[cfg_attr(feature = "cli", arg(long, default_value = "config/worlds/room.yaml"))]
    pub world: PathBuf,
    /// Seed of the starts and goals.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1))]
    pub seed: u64,
    /// Wall-clock limit for all robots to arrive, s.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 300.0))]
    pub timeout: f64,
    /// Control rate of every navigator, Hz.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 50.0))]
    pub control_rate: f64,
    /// What starts a navigator's control cycle: odometry | timer.
    #[cfg_attr(feature = "cli", arg(long, default_value = "odometry"))]
    pub control_trigger: String,
    /// A control cycle starting more than this fraction of the period after its deadline is late.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 0.2))]
    pub late_fraction: f64,
    /// Keep only start/goal pairs the offline sampled loop drives home within this many s.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 60.0))]
    pub trip_limit: f64,
    /// Least distance between two starts and between two goals, m.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = DEFAULT_SPACING))]
    pub spacing: f64,
    /// plan_horizon of every navigator, s (default: the parameter file's, else 30).
    #[cfg_attr(feature = "cli", arg(long))]
    pub plan_horizon: Option<f64>,
    /// Parameter file for every navigator (`/**` or `navigator:` sections).
    #[cfg_attr(feature = "cli", arg(long))]
    pub navigator_params: Option<PathBuf>,
    /// Parameter file for every simulated robot (its initial_pose is set per robot).
    #[cfg_attr(feature = "cli", arg(long))]
    pub sim_robot_params: Option<PathBuf>,
}

/// One robot's mission and outcome.
#[derive(Debug, Clone, Serialize)]
pub struct RobotReport {
    /// The robot's namespace, `/robot_i`.
    pub namespace: String,
    /// Start pose (x, y, θ), m and rad.
    pub start: [f64; 3],
    /// Goal pose (x, y, θ), m and rad.
    pub goal: [f64; 3],
    /// Offline sampled loop at the control rate: time to goal, s.
    pub offline_time_s: f64,
    /// Whether the navigator reported `succeeded`.
    pub arrived: bool,
    /// Wall time from publishing the goal to receiving `succeeded`, s.
    pub arrival_s: Option<f64>,
    /// The navigator's last `~/state`.
    pub final_state: String,
    /// Every `~/state` it showed, in order.
    pub states: Vec<String>,
    /// Whether the simulated robot reported contact.
    pub collided: bool,
    /// Control cycles while the goal was active.
    pub cycles: u64,
    /// Of those, the late ones (see the module docs).
    pub late_cycles: u64,
    /// Timer deadlines skipped entirely.
    pub missed_cycles: u64,
    /// The latest cycle start behind its deadline, ms.
    pub max_lateness_ms: f64,
}

/// What `navfield fleet` prints.
#[derive(Debug, Clone, Serialize)]
pub struct FleetReport {
    /// Robots in the fleet.
    pub robots: usize,
    /// Robots whose navigator reported `succeeded`.
    pub arrived: usize,
    /// Robots that touched an obstacle.
    pub collisions: usize,
    /// The world's name.
    pub world: String,
    /// Seed of the starts and goals.
    pub seed: u64,
    /// Control rate of every navigator, Hz.
    pub control_rate_hz: f64,
    /// What started each control cycle: `odometry` or `timer`.
    pub control_trigger: String,
    /// Lateness beyond which a cycle is late, ms.
    pub late_after_ms: f64,
    /// Control cycles of all robots while their goals were active.
    pub cycles: u64,
    /// Of those, the late ones.
    pub late_cycles: u64,
    /// Late cycles as % of all cycles.
    pub late_percent: f64,
    /// Timer deadlines skipped entirely, all robots.
    pub missed_cycles: u64,
    /// Median cycle start behind its deadline, ms.
    pub lateness_median_ms: f64,
    /// 99th percentile of the same, ms.
    pub lateness_p99_ms: f64,
    /// The latest, ms.
    pub lateness_max_ms: f64,
    /// Wall time from the first goal to the end (all arrived, or the timeout), s.
    pub wall_s: f64,
    /// Process CPU time (user + system) over `wall_s`, s, and as % of one core.
    pub cpu_s: Option<f64>,
    /// `cpu_s` as % of one core over `wall_s`.
    pub cpu_percent_of_one_core: Option<f64>,
    /// Process CPU time from start to the end of the run, including set-up, s.
    pub cpu_total_s: Option<f64>,
    /// Peak resident set size of the process (VmHWM), MB, and the resident size at the end.
    pub peak_rss_mb: Option<f64>,
    /// Resident set size at the end, MB.
    pub rss_mb: Option<f64>,
    /// Goals sent again because a navigator had not taken the first one after 3 s (arrival
    /// times count from the first).
    pub goal_resends: usize,
    /// Wall time to choose the missions (offline closed loops), s.
    pub missions_s: f64,
    /// Wall time from then to every navigator serving with its goal subscription matched, s.
    pub startup_s: f64,
    /// /proc/loadavg (1, 5, 15 min) when the goals went out and at the end: the machine's
    /// load, other processes included.
    pub loadavg_start: Option<[f64; 3]>,
    /// /proc/loadavg at the end.
    pub loadavg_end: Option<[f64; 3]>,
    /// Median wall time from goal to `succeeded` of the robots that arrived, s.
    pub arrival_median_s: Option<f64>,
    /// The longest of those, s.
    pub arrival_max_s: Option<f64>,
    /// Each robot's mission and outcome.
    pub per_robot: Vec<RobotReport>,
}

/// A start/goal pair and the offline time to goal.
#[derive(Debug, Clone, Copy)]
struct Mission {
    start: State,
    goal: State,
    offline_time: f64,
}

fn random_free_pose(world: &World, rng: &mut ChaCha8Rng) -> Option<State> {
    random_pose(world, rng, |p| world.disk_is_free(p, CLEARANCE))
}

/// Whether a mission from `s` to `g` would start or end closer than `spacing` to one of `kept`.
fn crowds(kept: &[Mission], s: &State, g: &State, spacing: f64) -> bool {
    let near = |p: &State, q: &State| (p.x - q.x).hypot(p.y - q.y) < spacing;
    kept.iter().any(|m| near(&m.start, s) || near(&m.goal, g))
}

/// `n` missions from `seed`: candidates are drawn in order and checked offline in batches,
/// the first `n` that pass are kept (so the result depends only on the arguments).
fn missions(world: &World, a: &FleetArgs) -> Result<Vec<Mission>, RosError> {
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
    let cfg = crate::control::config::ControllerConfig::default();
    let opts = SimOptions {
        mode: Mode::Sampled {
            rate: a.control_rate,
        },
        t_max: a.trip_limit,
        xy_tolerance: 0.01,
        yaw_tolerance: 0.01,
        ..SimOptions::default()
    };
    let mut out: Vec<Mission> = Vec::new();
    let mut drawn = 0usize;
    while out.len() < a.robots {
        if drawn > 50 * a.robots + 200 {
            return Err(RosError::setting(
                "--robots",
                a.robots,
                format!(
                    "found only {} start/goal pairs in '{}' that are {CLEARANCE} m clear of obstacles, \
                     --spacing = {} m apart and reach their goal within --trip-limit = {} s \
                     (a smaller --spacing or a longer --trip-limit finds more)",
                    out.len(),
                    world.name,
                    a.spacing,
                    a.trip_limit
                ),
            ));
        }
        // A batch of candidates, drawn in order.
        let mut batch = Vec::new();
        let want = (a.robots - out.len()) * 2 + 4;
        while batch.len() < want {
            drawn += 1;
            let (Some(s), Some(g)) = (
                random_free_pose(world, &mut rng),
                random_free_pose(world, &mut rng),
            ) else {
                return Err(RosError::setting(
                    "--world",
                    a.world.display(),
                    format!(
                        "world '{}': no free pose {CLEARANCE} m clear of the obstacles",
                        world.name
                    ),
                ));
            };
            let d = ((s.x - g.x).powi(2) + (s.y - g.y).powi(2)).sqrt();
            // Too close to a mission already kept: it would be dropped after its check anyway.
            if (MIN_TRIP..=MAX_TRIP).contains(&d) && !crowds(&out, &s, &g, a.spacing) {
                batch.push((s, g));
            }
        }
        let checked: Vec<Option<f64>> = batch
            .par_iter()
            .map(|(s, g)| {
                let sc = Scenario::from_config(world.clone(), *g, cfg).ok()?;
                let (r, _) = simulate(&sc, s, &opts);
                (r.reached && !r.collided).then_some(r.time_to_goal_s?)
            })
            .collect();
        for ((s, g), t) in batch.into_iter().zip(checked) {
            let Some(t) = t else { continue };
            // Candidates of one batch may crowd each other.
            if out.len() < a.robots && !crowds(&out, &s, &g, a.spacing) {
                out.push(Mission {
                    start: s,
                    goal: g,
                    offline_time: t,
                });
            }
        }
    }
    Ok(out)
}

fn check_args(a: &FleetArgs) -> Result<(), RosError> {
    if a.robots == 0 || a.robots > MAX_ROBOTS {
        return Err(RosError::setting(
            "--robots",
            a.robots,
            format!("must be 1..={MAX_ROBOTS}"),
        ));
    }
    for (name, v) in [
        ("--timeout", a.timeout),
        ("--control-rate", a.control_rate),
        ("--late-fraction", a.late_fraction),
        ("--trip-limit", a.trip_limit),
        ("--spacing", a.spacing),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(RosError::setting(name, v, "must be finite and > 0"));
        }
    }
    if let Some(h) = a.plan_horizon {
        if !(h.is_finite() && h >= 0.0) {
            return Err(RosError::setting(
                "--plan-horizon",
                h,
                "must be finite and >= 0",
            ));
        }
    }
    Ok(())
}

/// CPU time (user + system) of this process, s, from `/proc/self/stat`.
pub fn process_cpu_s() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The fields after the command name, which is in parentheses and may hold spaces.
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    // USER_HZ is 100 on Linux.
    Some((utime + stime) / 100.0)
}

/// The 1, 5 and 15 minute load averages of the machine.
pub fn loadavg() -> Option<[f64; 3]> {
    let s = std::fs::read_to_string("/proc/loadavg").ok()?;
    let v: Vec<f64> = s
        .split_whitespace()
        .take(3)
        .filter_map(|x| x.parse().ok())
        .collect();
    (v.len() == 3).then(|| [v[0], v[1], v[2]])
}

/// A field of `/proc/<pid>/status` in kB (VmRSS, VmHWM), as MB.
pub fn status_mb(pid: &str, field: &str) -> Option<f64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = s.lines().find(|l| l.starts_with(field))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

#[derive(Debug, Default, Clone)]
struct Seen {
    states: Vec<String>,
    succeeded_at: Option<Instant>,
    collided: bool,
}

impl Seen {
    fn finished(&self) -> bool {
        self.succeeded_at.is_some()
            || self.collided
            || self.states.last().is_some_and(|s| s.starts_with("refused"))
    }
}

/// Runs the fleet until every robot has arrived (or failed) or the timeout.
pub async fn run(a: FleetArgs) -> Result<FleetReport, RosError> {
    check_args(&a)?;
    check_open_files(a.robots, open_files_limit())?;
    let world = World::from_file(&a.world).map_err(RosError::world(&a.world))?;
    let t_setup = Instant::now();
    let missions = missions(&world, &a)?;
    let missions_s = t_setup.elapsed().as_secs_f64();
    let late_after = Duration::from_secs_f64(a.late_fraction / a.control_rate);
    let robots = Robots::spawn(&a, &missions, late_after)?;
    let sup = Supervisor::new(a.robots)?;
    let deadline = Instant::now() + Duration::from_secs_f64(a.timeout);
    if let Err(e) = sup.wait_ready(deadline).await {
        // What stopped the nodes that never answered (their errors are logged).
        robots.stop().await;
        sup.stop();
        return Err(e);
    }
    let startup_s = t_setup.elapsed().as_secs_f64() - missions_s;

    let (load0, cpu0) = (loadavg(), process_cpu_s());
    let t0 = Instant::now();
    let (sent, resends) = sup
        .drive(&missions, t0 + Duration::from_secs_f64(a.timeout))
        .await?;
    let wall_s = t0.elapsed().as_secs_f64();
    let (cpu1, load1, rss_mb) = (process_cpu_s(), loadavg(), status_mb("self", "VmRSS:"));
    let snaps: Vec<LoopSnapshot> = robots.stats.iter().map(|s| s.snapshot()).collect();
    let seen = sup.seen.lock().unwrap_or_else(|p| p.into_inner()).clone();
    robots.stop().await;
    sup.stop();
    let peak_rss_mb = status_mb("self", "VmHWM:");

    let mut all = LoopSnapshot::default();
    let per_robot: Vec<RobotReport> = missions
        .iter()
        .zip(&seen)
        .zip(&snaps)
        .enumerate()
        .map(|(i, ((m, s), snap))| {
            all.merge(snap);
            robot_report(i, m, s, snap, sent[i])
        })
        .collect();
    let mut arrivals: Vec<f64> = per_robot
        .iter()
        .filter(|r| r.arrived)
        .filter_map(|r| r.arrival_s)
        .collect();
    arrivals.sort_by(f64::total_cmp);
    let cpu_s = cpu0.zip(cpu1).map(|(a, b)| b - a);
    Ok(FleetReport {
        robots: a.robots,
        arrived: arrivals.len(),
        collisions: per_robot.iter().filter(|r| r.collided).count(),
        world: world.name.clone(),
        seed: a.seed,
        control_rate_hz: a.control_rate,
        control_trigger: a.control_trigger.clone(),
        late_after_ms: late_after.as_secs_f64() * 1e3,
        cycles: all.cycles,
        late_cycles: all.late,
        late_percent: if all.cycles > 0 {
            100.0 * all.late as f64 / all.cycles as f64
        } else {
            0.0
        },
        missed_cycles: all.missed,
        lateness_median_ms: all.quantile(0.5).as_secs_f64() * 1e3,
        lateness_p99_ms: all.quantile(0.99).as_secs_f64() * 1e3,
        lateness_max_ms: all.max_lateness.as_secs_f64() * 1e3,
        wall_s,
        cpu_s,
        cpu_percent_of_one_core: cpu_s.map(|c| 100.0 * c / wall_s),
        cpu_total_s: cpu1,
        peak_rss_mb,
        rss_mb,
        goal_resends: resends,
        missions_s,
        startup_s,
        loadavg_start: load0,
        loadavg_end: load1,
        arrival_median_s: arrivals.get(arrivals.len() / 2).copied(),
        arrival_max_s: arrivals.last().copied(),
        per_robot,
    })
}

/// One robot's report from what the supervisor saw and its navigator's loop counters.
fn robot_report(
    i: usize,
    m: &Mission,
    s: &Seen,
    snap: &LoopSnapshot,
    sent: Instant,
) -> RobotReport {
    let arrival = s
        .succeeded_at
        .map(|t| t.saturating_duration_since(sent).as_secs_f64());
    RobotReport {
        namespace: format!("/robot_{i}"),
        start: [m.start.x, m.start.y, m.start.z],
        goal: [m.goal.x, m.goal.y, m.goal.z],
        offline_time_s: m.offline_time,
        arrived: arrival.is_some() && !s.collided,
        arrival_s: arrival,
        final_state: s.states.last().cloned().unwrap_or_default(),
        states: s.states.clone(),
        collided: s.collided,
        cycles: snap.cycles,
        late_cycles: snap.late,
        missed_cycles: snap.missed,
        max_lateness_ms: snap.max_lateness.as_secs_f64() * 1e3,
    }
}

/// Every robot pair's two nodes, running as tasks.
struct Robots {
    tasks: Vec<tokio::task::JoinHandle<Result<(), RosError>>>,
    /// Each navigator's control-loop counters.
    stats: Vec<Arc<LoopStats>>,
    stop: tokio::sync::watch::Sender<bool>,
}

impl Robots {
    /// Configures and starts a navigator and a simulated robot per mission.
    ///
    /// Two participants: one for every navigator, one for every simulated robot (the
    /// supervisor has a third). rustdds 0.15.1 with localhost-only discovery did not deliver
    /// samples between a writer and a reader of the same participant
    /// (`examples/same_participant.rs` shows it; fixed by `patches/rustdds/0003`), so each
    /// pair's navigator and robot were put on different participants.
    fn spawn(a: &FleetArgs, missions: &[Mission], late_after: Duration) -> Result<Self, RosError> {
        let nav_context = super::context()?;
        let sim_context = super::context()?;
        let (stop, stop_rx) = tokio::sync::watch::channel(false);
        let stopped = |mut rx: tokio::sync::watch::Receiver<bool>| async move {
            let _ = rx.wait_for(|v| *v).await;
        };
        let mut robots = Robots {
            tasks: Vec::new(),
            stats: Vec::new(),
            stop,
        };
        // Goals are planned one at a time: on 2 cores, 50 concurrent critical-point searches
        // would starve every control loop for seconds.
        let planning_gate = Arc::new(std::sync::Mutex::new(()));
        for (i, m) in missions.iter().enumerate() {
            let ns = format!("robot_{i}");
            let (nav, sim) = configure_pair(a, &ns, m)?;
            let s = Arc::new(LoopStats::new(late_after));
            robots.stats.push(s.clone());
            let hooks = navigator_node::Hooks {
                stats: Some(s),
                planning_gate: Some(planning_gate.clone()),
            };
            let (ctx, rx, label) = (nav_context.clone(), stop_rx.clone(), ns.clone());
            robots.tasks.push(tokio::spawn(async move {
                navigator_node::serve(nav, ctx, stopped(rx), hooks)
                    .await
                    .map_err(|e| RosError::Node {
                        node: format!("{label}/navigator"),
                        source: Box::new(e),
                    })
            }));
            let (ctx, rx, label) = (sim_context.clone(), stop_rx.clone(), ns);
            robots.tasks.push(tokio::spawn(async move {
                sim_robot_node::serve(sim, ctx, stopped(rx))
                    .await
                    .map_err(|e| RosError::Node {
                        node: format!("{label}/sim_robot"),
                        source: Box::new(e),
                    })
            }));
        }
        Ok(robots)
    }

    /// Stops every node and waits (up to 10 s each) for it to end.
    async fn stop(self) {
        let _ = self.stop.send(true);
        for t in self.tasks {
            match tokio::time::timeout(Duration::from_secs(10), t).await {
                Ok(Ok(Err(e))) => log::warn!("{e}"),
                Ok(Err(e)) => log::warn!("a robot task failed: {e}"),
                _ => {}
            }
        }
    }
}

/// The navigator and simulated robot of namespace `ns` for mission `m`, configured.
fn configure_pair(
    a: &FleetArgs,
    ns: &str,
    m: &Mission,
) -> Result<
    (
        navigator_node::NavigatorSetup,
        sim_robot_node::SimRobotSetup,
    ),
    RosError,
> {
    let mut nav_overrides = vec![
        (
            "control_rate".to_string(),
            ParameterValue::Double(a.control_rate),
        ),
        (
            "control_trigger".to_string(),
            ParameterValue::String(a.control_trigger.clone()),
        ),
    ];
    if let Some(h) = a.plan_horizon {
        nav_overrides.push(("plan_horizon".into(), ParameterValue::Double(h)));
    }
    let nav = navigator_node::configure(&NodeArgs {
        params_files: a.navigator_params.iter().cloned().collect(),
        robot: None,
        world: Some(a.world.clone()),
        namespace: ns.into(),
        node_name: "navigator".into(),
        overrides: nav_overrides,
        remaps: Vec::new(),
    })?;
    let sim = sim_robot_node::configure(&NodeArgs {
        params_files: a.sim_robot_params.iter().cloned().collect(),
        robot: None,
        world: Some(a.world.clone()),
        namespace: ns.into(),
        node_name: "sim_robot".into(),
        overrides: vec![(
            "initial_pose".into(),
            ParameterValue::DoubleArray(vec![m.start.x, m.start.y, m.start.z]),
        )],
        remaps: Vec::new(),
    })?;
    Ok((nav, sim))
}

/// The supervisor node `/fleet`: goals out, states and collisions in.
struct Supervisor {
    node: ros2_client::Node,
    goal_pubs: Vec<ros2_client::Publisher<PoseStamped>>,
    readers: Vec<tokio::task::JoinHandle<()>>,
    seen: Arc<Mutex<Vec<Seen>>>,
}

impl Supervisor {
    /// The node on a participant of its own, with a goal publisher and state and collision
    /// readers for each of `robots` robots.
    fn new(robots: usize) -> Result<Self, RosError> {
        let sup_context = super::context()?;
        let mut node = super::tool_node(&sup_context, "/", "fleet")?;
        // The spinner runs before the endpoints exist: a match inside this participant happens
        // when the second endpoint is created, and the node learns of it only through the spinner.
        let spinner = node.spinner().map_err(RosError::dds("spinner"))?;
        tokio::spawn(spinner.spin());
        let seen: Arc<Mutex<Vec<Seen>>> = Arc::new(Mutex::new(vec![Seen::default(); robots]));
        let mut sup = Supervisor {
            goal_pubs: Vec::new(),
            readers: Vec::new(),
            seen,
            node,
        };
        for i in 0..robots {
            sup.add_robot(i)?;
        }
        Ok(sup)
    }

    fn add_robot(&mut self, i: usize) -> Result<(), RosError> {
        let ns = format!("/robot_{i}");
        let node = &mut self.node;
        self.goal_pubs.push(super::publisher::<PoseStamped>(
            node,
            &relative_name(&ns, "goal_pose")?,
            reliable(5),
        )?);
        let state_sub = super::subscription::<RosString>(
            node,
            &super::private_topic(&ns, "navigator", "state"),
            latched(),
        )?;
        let coll_sub = super::subscription::<Bool>(
            node,
            &super::private_topic(&ns, "sim_robot", "collision"),
            latched(),
        )?;
        let seen_s = self.seen.clone();
        self.readers.push(tokio::spawn(async move {
            let mut s = std::pin::pin!(state_sub.async_stream());
            while let Some(m) = s.next().await {
                if let Ok((m, _)) = m {
                    let mut g = seen_s.lock().unwrap_or_else(|p| p.into_inner());
                    let r = &mut g[i];
                    if m.data == "succeeded" && r.succeeded_at.is_none() {
                        r.succeeded_at = Some(Instant::now());
                    }
                    r.states.push(m.data);
                }
            }
        }));
        let seen_c = self.seen.clone();
        self.readers.push(tokio::spawn(async move {
            let mut s = std::pin::pin!(coll_sub.async_stream());
            while let Some(m) = s.next().await {
                if let Ok((m, _)) = m {
                    if m.data {
                        seen_c.lock().unwrap_or_else(|p| p.into_inner())[i].collided = true;
                    }
                }
            }
        }));
        Ok(())
    }

    fn seen(&self) -> std::sync::MutexGuard<'_, Vec<Seen>> {
        self.seen.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Waits until every navigator's goal subscription is matched, as far as the node can
    /// tell, and every navigator has shown its (latched) state.
    ///
    /// ros2-client learns of matches from participant status events, which rustdds drops
    /// when thousands of endpoints are discovered at once (its channel holds 2048), so the
    /// first wait is at most 10 s, and a goal that a navigator does not take is sent again
    /// ([`drive`](Self::drive)).
    async fn wait_ready(&self, deadline: Instant) -> Result<(), RosError> {
        let matched_by = Instant::now() + Duration::from_secs(10);
        while self
            .goal_pubs
            .iter()
            .any(|p| p.get_subscription_count(&self.node) == 0)
            && Instant::now() < matched_by
        {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        while self.seen().iter().any(|s| s.states.is_empty()) {
            if Instant::now() > deadline {
                let silent: Vec<String> = self
                    .seen()
                    .iter()
                    .enumerate()
                    .filter(|(_, s)| s.states.is_empty())
                    .map(|(i, _)| format!("/robot_{i}"))
                    .collect();
                let shown = silent
                    .iter()
                    .take(10)
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", ");
                return Err(RosError::NoAnswer(format!(
                    "{} of {} navigators' latched ~/state never reached the supervisor ({shown}{}): \
                     their endpoints were not discovered in time",
                    silent.len(),
                    self.seen().len(),
                    if silent.len() > 10 { ", ..." } else { "" }
                )));
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        Ok(())
    }

    /// Sends every goal and waits until all robots are done, `end_by`, or Ctrl-C / SIGTERM;
    /// returns when each goal was first sent and how many were sent again.
    async fn drive(
        &self,
        missions: &[Mission],
        end_by: Instant,
    ) -> Result<(Vec<Instant>, usize), RosError> {
        let clock = RosClock::wall();
        let goal_msg = |m: &Mission| PoseStamped {
            header: Header::new(clock.stamp(), "odom"),
            pose: Pose::planar(m.goal.x, m.goal.y, m.goal.z),
        };
        let mut sent = Vec::new();
        for (p, m) in self.goal_pubs.iter().zip(missions) {
            sent.push(Instant::now());
            p.publish(goal_msg(m)).map_err(RosError::dds("goal_pose"))?;
        }
        let mut last_sent = sent.clone();
        let mut resends = 0usize;
        let interrupted = super::shutdown_signal();
        tokio::pin!(interrupted);
        loop {
            if self.seen().iter().all(Seen::finished) || Instant::now() > end_by {
                break;
            }
            // A navigator still idle 3 s after its goal did not get it: send it again.
            let idle: Vec<usize> = self
                .seen()
                .iter()
                .enumerate()
                .filter(|(i, s)| {
                    s.states.iter().all(|x| x == "idle")
                        && last_sent[*i].elapsed() > Duration::from_secs(3)
                })
                .map(|(i, _)| i)
                .collect();
            for i in idle {
                log::warn!("/robot_{i}: goal not taken after 3 s, sending it again");
                resends += 1;
                last_sent[i] = Instant::now();
                self.goal_pubs[i]
                    .publish(goal_msg(&missions[i]))
                    .map_err(RosError::dds("goal_pose"))?;
            }
            tokio::select! {
                _ = &mut interrupted => break,
                _ = tokio::time::sleep(Duration::from_millis(20)) => {}
            }
        }
        Ok((sent, resends))
    }

    fn stop(self) {
        for r in self.readers {
            r.abort();
        }
    }
}

/// The report for people.
pub fn human(r: &FleetReport) -> String {
    let mut s = String::new();
    let opt = |v: Option<f64>, unit: &str| match v {
        Some(v) => format!("{v:.2} {unit}"),
        None => "n/a".into(),
    };
    s.push_str(&format!(
        "{:<10} {:>22} {:>22} {:>9} {:>9} {:>8} {:>6} {:>8}  state\n",
        "robot", "start", "goal", "offline", "arrival", "cycles", "late", "max ms"
    ));
    for p in &r.per_robot {
        let pose = |z: &[f64; 3]| format!("({:.2}, {:.2}, {:.2})", z[0], z[1], z[2]);
        s.push_str(&format!(
            "{:<10} {:>22} {:>22} {:>8.1}s {:>9} {:>8} {:>6} {:>8.2}  {}{}\n",
            p.namespace,
            pose(&p.start),
            pose(&p.goal),
            p.offline_time_s,
            p.arrival_s
                .map(|t| format!("{t:.1}s"))
                .unwrap_or_else(|| "-".into()),
            p.cycles,
            p.late_cycles,
            p.max_lateness_ms,
            p.final_state,
            if p.collided { " (collided)" } else { "" },
        ));
    }
    s.push_str(&format!(
        "\nfleet: {}/{} arrived, {} collisions, world '{}', seed {}, {} Hz ({} trigger), wall {:.1} s (before: missions {:.1} s, nodes up {:.1} s)\n",
        r.arrived, r.robots, r.collisions, r.world, r.seed, r.control_rate_hz, r.control_trigger, r.wall_s, r.missions_s, r.startup_s
    ));
    s.push_str(&format!(
        "control cycles: {} total, {} late ({:.3} %; late = started > {:.1} ms after its deadline or its odometry's reception, or skipped), {} skipped\n",
        r.cycles, r.late_cycles, r.late_percent, r.late_after_ms, r.missed_cycles
    ));
    s.push_str(&format!(
        "cycle start lateness: median {:.1} ms, p99 {:.1} ms, max {:.2} ms\n",
        r.lateness_median_ms, r.lateness_p99_ms, r.lateness_max_ms
    ));
    s.push_str(&format!(
        "arrival: median {}, max {}\n",
        opt(r.arrival_median_s, "s"),
        opt(r.arrival_max_s, "s")
    ));
    s.push_str(&format!(
        "CPU (user+sys, whole process) during the run: {} = {} of one core; total {}\n",
        opt(r.cpu_s, "s"),
        opt(r.cpu_percent_of_one_core, "%"),
        opt(r.cpu_total_s, "s")
    ));
    s.push_str(&format!(
        "memory: peak RSS {}, RSS at the end {}\n",
        opt(r.peak_rss_mb, "MB"),
        opt(r.rss_mb, "MB")
    ));
    if let (Some(a), Some(b)) = (r.loadavg_start, r.loadavg_end) {
        s.push_str(&format!(
            "machine load average (1 min): {:.2} at the start, {:.2} at the end, on {} cores\n",
            a[0],
            b[0],
            std::thread::available_parallelism().map_or(0, |n| n.get())
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fleet_that_would_run_out_of_file_descriptors_is_refused_up_front() {
        // This machine's 20,000 open files hold 79 pairs.
        assert!(check_open_files(79, Some(20_000)).is_ok());
        let e = check_open_files(80, Some(20_000)).unwrap_err().to_string();
        assert!(e.contains("--robots") && e.contains("80"), "{e}");
        assert!(
            e.contains("20000") && e.contains("at most 79 robots"),
            "{e}"
        );
        // No limit known: no refusal.
        assert!(check_open_files(500, None).is_ok());
        assert!(open_files_limit().is_some_and(|l| l > 0));
    }
}
