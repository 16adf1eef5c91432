//! ROS 2 plumbing over ros2-client: the nodes translate messages and time, nothing more.

pub mod action;
pub mod fleet;
pub mod goal;
pub mod latency;
pub mod lifecycle;

pub mod msg;
pub mod names;
pub mod navigator_node;
pub mod params;
pub mod sim_robot_node;
pub mod watch;

use crate::model::world::WorldError;
use crate::params::ParamError;
use msg::builtin_interfaces::{Time, TimeExt};
use ros2_client::log::LogLevel;
use ros2_client::rosout::RosoutRaw;
use ros2_client::{Context, Name, Node, NodeName, Publisher, QosProfile, Subscription};
use rustdds::DomainParticipantBuilder;
use std::net::Ipv4Addr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// What stops a node or a tool from starting or finishing; `Display` names the setting, its
/// value and the rule, or what could not be done and why.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RosError {
    /// An environment variable, option or `--ros-args` word with a value it cannot have.
    #[error("{name} = {value}: {rule}")]
    Setting {
        /// The setting (`ROS_DOMAIN_ID`, `--samples`, `parameter use_sim_time`).
        name: String,
        /// Its value as given.
        value: String,
        /// What it must be.
        rule: String,
    },
    /// A word of the `--ros-args` section that is not taken.
    #[error("--ros-args {word}: {reason}")]
    Argument {
        /// The word (and its argument).
        word: String,
        /// Why.
        reason: String,
    },
    /// A parameter (file, `-p`, `ros2 param set`) that its definition refuses.
    #[error(transparent)]
    Parameter(#[from] ParamError),
    /// A parameter file that is not one (not YAML, no `ros__parameters`, ...).
    #[error("{0}")]
    ParamsFile(String),
    /// Something read from a file went wrong; `source` says what.
    #[error("{}: {source}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What was wrong with it.
        #[source]
        source: Box<RosError>,
    },
    /// The world file cannot be used.
    #[error("{}", world_message(path, source))]
    World {
        /// The world file.
        path: PathBuf,
        /// Why.
        #[source]
        source: WorldError,
    },
    /// A file that cannot be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// ros2-client or DDS could not create or do something.
    #[error("{what}: {source}")]
    Dds {
        /// What was being done (`publisher /cmd_vel`, `spinner`).
        what: String,
        /// ros2-client's or rustdds' error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// One node of several (a fleet) failed.
    #[error("{node}: {source}")]
    Node {
        /// The node, e.g. `/robot_3/navigator`.
        node: String,
        /// Why it failed.
        #[source]
        source: Box<RosError>,
    },
    /// A peer did not answer, or did not do what a tool waits for, in time.
    #[error("{0}")]
    NoAnswer(String),
}

impl RosError {
    /// [`RosError::Setting`] from its parts.
    pub fn setting(name: impl Into<String>, value: impl ToString, rule: impl Into<String>) -> Self {
        RosError::Setting {
            name: name.into(),
            value: value.to_string(),
            rule: rule.into(),
        }
    }

    /// A closure for `map_err` that wraps a ros2-client or rustdds error with what was done.
    pub fn dds<E: std::error::Error + Send + Sync + 'static>(
        what: impl Into<String>,
    ) -> impl FnOnce(E) -> RosError {
        let what = what.into();
        move |e| RosError::Dds {
            what,
            source: Box::new(e),
        }
    }

    /// A closure for `map_err` that names the world file in its error.
    pub fn world(path: &Path) -> impl FnOnce(WorldError) -> RosError + '_ {
        move |source| RosError::World {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// "world file F: ..." (a read error names the file itself).
fn world_message(path: &Path, e: &WorldError) -> String {
    match e {
        WorldError::Io { .. } => e.to_string(),
        e => format!("world file {}: {e}", path.display()),
    }
}

/// `ROS_AUTOMATIC_DISCOVERY_RANGE`, as this node applies it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiscoveryRange {
    /// Loopback only: discovery by unicast to 127.0.0.1.
    Localhost,
    /// All interfaces (also the default when the variable is unset, as in ROS 2 Jazzy and later).
    Subnet,
}

/// Reads `ROS_DOMAIN_ID` (default 0).
pub fn domain_id() -> Result<u16, RosError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => s
            .trim()
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .ok_or_else(|| {
                RosError::setting(
                    "ROS_DOMAIN_ID",
                    format!("'{s}'"),
                    "expected an integer 0..=232",
                )
            }),
        Err(_) => Ok(0),
    }
}

/// Reads `ROS_AUTOMATIC_DISCOVERY_RANGE`.
pub fn discovery_range() -> Result<DiscoveryRange, RosError> {
    match std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE")
        .unwrap_or_default()
        .trim()
    {
        "" | "SYSTEM_DEFAULT" | "SUBNET" => Ok(DiscoveryRange::Subnet),
        "LOCALHOST" => Ok(DiscoveryRange::Localhost),
        "OFF" => {
            log::warn!("ROS_AUTOMATIC_DISCOVERY_RANGE=OFF: rustdds cannot limit discovery to one process; using LOCALHOST");
            Ok(DiscoveryRange::Localhost)
        }
        other => Err(RosError::setting(
            "ROS_AUTOMATIC_DISCOVERY_RANGE",
            format!("'{other}'"),
            "expected LOCALHOST, SUBNET, OFF or SYSTEM_DEFAULT",
        )),
    }
}

/// A DDS context on `ROS_DOMAIN_ID`, discovering as `ROS_AUTOMATIC_DISCOVERY_RANGE` says.
pub fn context() -> Result<Context, RosError> {
    let domain = domain_id()?;
    let mut b = DomainParticipantBuilder::new(domain);
    if discovery_range()? == DiscoveryRange::Localhost {
        b = b.with_only_networks([Ipv4Addr::LOCALHOST]);
    }
    let dp = b.build().map_err(RosError::dds(format!(
        "cannot start DDS on domain {domain}"
    )))?;
    Context::from_domain_participant(dp).map_err(RosError::dds("cannot start ROS context"))
}

/// A node for a command-line tool (probe, watcher, goal sender, fleet supervisor): no
/// How a node (`navfield navigator`, `navfield sim-robot`) is started.
#[derive(Debug, Clone, Default)]
pub struct NodeArgs {
    /// ROS 2 parameter files (`/**:` / `<node>:` then `ros__parameters:`), in order: a later
    /// file's values win.
    pub params_files: Vec<std::path::PathBuf>,
    /// A robot profile (`config/robots/*.yaml`): the values of the node's parameters it has
    /// (the navigator's limits; all of the sim robot's base), below the parameter file's.
    pub robot: Option<std::path::PathBuf>,
    /// A world file; overrides the parameter `world_file`.
    pub world: Option<std::path::PathBuf>,
    /// The node's namespace (`""` = `/`).
    pub namespace: String,
    /// The node's name.
    pub node_name: String,
    /// Parameter values that override the file's and `--world` (as `-p name:=value` would),
    /// checked alike.
    pub overrides: Vec<(String, ros2_client::ParameterValue)>,
    /// Remapping rules (`-r from:=to`).
    pub remaps: Vec<names::Remap>,
}

/// `/rosout`, no parameter services.
pub fn tool_node(context: &Context, ns: &str, name: &str) -> Result<Node, RosError> {
    let node_name = NodeName::new(ns, name).map_err(RosError::dds(format!("node {ns} {name}")))?;
    let fqn = node_name.fully_qualified_name();
    context
        .new_node(
            node_name,
            ros2_client::NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .map_err(RosError::dds(format!("cannot create node {fqn}")))
}

/// Validates a namespace option: `""`, `"robot1"` or `"/robot1"` become `"/"` or `"/robot1"`.
pub fn namespace(ns: &str) -> Result<String, RosError> {
    let ns = ns.trim().trim_end_matches('/');
    let ns = if ns.starts_with('/') {
        ns.to_string()
    } else {
        format!("/{ns}")
    };
    if ns != "/" {
        NodeName::new(&ns, "x").map_err(RosError::dds(format!("namespace '{ns}'")))?;
    }
    Ok(if ns.is_empty() { "/".into() } else { ns })
}

/// `~/topic` for a node: `/<ns>/<node>/topic`.
pub fn private_name(node: &Node, topic: &str) -> Name {
    private_topic(node.namespace(), RosoutRaw::base_name(node), topic)
}

/// `~/topic` of the node `node` in namespace `ns`: `/<ns>/<node>/topic`.
pub fn private_topic(ns: &str, node: &str, topic: &str) -> Name {
    let ns = ns.trim_end_matches('/');
    Name::new(&format!("{ns}/{node}"), topic).expect("node names are valid name parts")
}

/// A topic name relative to the namespace `ns` (from [`namespace`]), made absolute: ros2-client
/// would map a relative name in the root namespace to `rt//name`, which no other node uses.
pub fn relative_name(ns: &str, base: &str) -> Result<Name, RosError> {
    let ns = if ns.is_empty() { "/" } else { ns };
    Name::new(ns, base).map_err(RosError::dds(format!("topic name '{ns}/{base}'")))
}

/// Reliable, volatile, keep-last `depth`: what RViz and `ros2 topic pub` use.
pub fn reliable(depth: usize) -> QosProfile {
    QosProfile::publisher_default().history(ros2_client::qos::History::KeepLast { depth })
}

/// Best effort, keep-last `depth`: matches any publisher (sensor data).
pub fn best_effort(depth: usize) -> QosProfile {
    QosProfile::subscription_default().history(ros2_client::qos::History::KeepLast { depth })
}

/// Reliable, transient-local, keep-last 1: late joiners get the last sample (markers).
pub fn latched() -> QosProfile {
    reliable(1).durability(ros2_client::qos::Durability::TransientLocal)
}

/// Logs a reply or sample that could not be sent (`what` names it); the node goes on.
pub fn sent<E: std::fmt::Display>(what: &str, r: Result<(), E>) {
    if let Err(e) = r {
        log::warn!("{what}: not sent: {e}");
    }
}

/// A publisher on `name` of type `M`.
pub fn publisher<M: msg::RosMessageType>(
    node: &mut Node,
    name: &Name,
    qos: QosProfile,
) -> Result<Publisher<M>, RosError> {
    let topic = node
        .create_topic(name, M::type_name(), &qos)
        .map_err(RosError::dds(format!("topic {name}")))?;
    node.create_publisher::<M>(&topic, Some(qos))
        .map_err(RosError::dds(format!("publisher {name}")))
}

/// A subscription on `name` of type `M`.
pub fn subscription<M: msg::RosMessageType + 'static>(
    node: &mut Node,
    name: &Name,
    qos: QosProfile,
) -> Result<Subscription<M>, RosError> {
    let topic = node
        .create_topic(name, M::type_name(), &qos)
        .map_err(RosError::dds(format!("topic {name}")))?;
    node.create_subscription::<M>(&topic, Some(qos))
        .map_err(RosError::dds(format!("subscription {name}")))
}

/// ROS time: the wall clock, or `/clock` (rosgraph_msgs/Clock) when `use_sim_time` is set.
#[derive(Debug, Clone)]
pub struct RosClock {
    sim: Option<Arc<Mutex<Option<f64>>>>,
}

impl RosClock {
    /// ROS time = the wall clock (system time since the epoch).
    pub fn wall() -> Self {
        RosClock { sim: None }
    }

    /// A clock fed by [`RosClock::set_sim`].
    pub fn simulated() -> Self {
        RosClock {
            sim: Some(Arc::new(Mutex::new(None))),
        }
    }

    /// Whether time comes from `/clock`.
    pub fn is_simulated(&self) -> bool {
        self.sim.is_some()
    }

    /// Takes a `/clock` sample; time never runs backwards (a restarted clock is ignored until it catches up).
    pub fn set_sim(&self, t: f64) {
        if let Some(s) = &self.sim {
            let mut g = s.lock().unwrap_or_else(|p| p.into_inner());
            if g.is_none_or(|old| t >= old) {
                *g = Some(t);
            }
        }
    }

    /// Seconds of ROS time; `None` on sim time before the first `/clock`.
    pub fn now(&self) -> Option<f64> {
        match &self.sim {
            None => Some(
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map(|d| d.as_secs_f64())
                    .unwrap_or(0.0),
            ),
            Some(s) => *s.lock().unwrap_or_else(|p| p.into_inner()),
        }
    }

    /// `now` as a message stamp (zero before sim time starts).
    pub fn stamp(&self) -> Time {
        Time::from_secs_f64(self.now().unwrap_or(0.0))
    }
}

/// Width of a bin of [`LoopStats`]' lateness histogram.
pub const LATENESS_BIN: Duration = Duration::from_micros(100);
/// Bins of the histogram; the last one holds everything from 49.9 ms on.
pub const LATENESS_BINS: usize = 500;

/// How late the cycles of a periodic loop started against their deadlines: a cycle whose
/// start is more than `late_after` behind its deadline is late, and so is every deadline the
/// loop skipped entirely after a stall.
#[derive(Debug)]
pub struct LoopStats {
    late_after: Duration,
    cycles: AtomicU64,
    late: AtomicU64,
    missed: AtomicU64,
    max_ns: AtomicU64,
    sum_ns: AtomicU64,
    hist: Vec<AtomicU64>,
}

/// A copy of [`LoopStats`]' counters.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoopSnapshot {
    /// Deadlines that passed: cycles run plus deadlines skipped.
    pub cycles: u64,
    /// Cycles started more than `late_after` behind their deadline, plus skipped deadlines.
    pub late: u64,
    /// Deadlines skipped entirely (no cycle ran for them).
    pub missed: u64,
    /// The latest start behind a deadline.
    pub max_lateness: Duration,
    /// The sum of all cycles' lateness (for the mean).
    pub sum_lateness: Duration,
    /// Cycles run, by lateness in bins of [`LATENESS_BIN`].
    pub hist: Vec<u64>,
}

impl LoopStats {
    /// Counters that call a cycle late when it starts more than `late_after` behind its deadline.
    pub fn new(late_after: Duration) -> Self {
        LoopStats {
            late_after,
            cycles: AtomicU64::new(0),
            late: AtomicU64::new(0),
            missed: AtomicU64::new(0),
            max_ns: AtomicU64::new(0),
            sum_ns: AtomicU64::new(0),
            hist: (0..LATENESS_BINS).map(|_| AtomicU64::new(0)).collect(),
        }
    }

    /// A cycle that started `lateness` after its deadline, after `missed` skipped deadlines.
    pub fn record(&self, lateness: Duration, missed: u64) {
        let ns = lateness.as_nanos().min(u64::MAX as u128) as u64;
        let late = u64::from(lateness > self.late_after) + missed;
        self.cycles.fetch_add(1 + missed, Ordering::Relaxed);
        self.late.fetch_add(late, Ordering::Relaxed);
        self.missed.fetch_add(missed, Ordering::Relaxed);
        self.max_ns.fetch_max(ns, Ordering::Relaxed);
        self.sum_ns.fetch_add(ns, Ordering::Relaxed);
        let bin = (ns / LATENESS_BIN.as_nanos() as u64).min(LATENESS_BINS as u64 - 1);
        self.hist[bin as usize].fetch_add(1, Ordering::Relaxed);
    }

    /// The counters now.
    pub fn snapshot(&self) -> LoopSnapshot {
        let ld = |a: &AtomicU64| a.load(Ordering::Relaxed);
        LoopSnapshot {
            cycles: ld(&self.cycles),
            late: ld(&self.late),
            missed: ld(&self.missed),
            max_lateness: Duration::from_nanos(ld(&self.max_ns)),
            sum_lateness: Duration::from_nanos(ld(&self.sum_ns)),
            hist: self.hist.iter().map(ld).collect(),
        }
    }
}

impl LoopSnapshot {
    /// Adds another loop's counters.
    pub fn merge(&mut self, o: &LoopSnapshot) {
        self.cycles += o.cycles;
        self.late += o.late;
        self.missed += o.missed;
        self.max_lateness = self.max_lateness.max(o.max_lateness);
        self.sum_lateness += o.sum_lateness;
        if self.hist.len() < o.hist.len() {
            self.hist.resize(o.hist.len(), 0);
        }
        for (a, b) in self.hist.iter_mut().zip(&o.hist) {
            *a += b;
        }
    }

    /// The lateness below which a fraction `q` of the cycles run started (to a bin's width).
    pub fn quantile(&self, q: f64) -> Duration {
        let n: u64 = self.hist.iter().sum();
        if n == 0 {
            return Duration::ZERO;
        }
        let want = (q * n as f64).ceil().max(1.0) as u64;
        let mut acc = 0;
        for (k, c) in self.hist.iter().enumerate() {
            acc += c;
            if acc >= want {
                return LATENESS_BIN * (k as u32 + 1);
            }
        }
        LATENESS_BIN * self.hist.len() as u32
    }
}

/// Logs through `log` and to `/rosout`.
pub fn report(node: &Node, level: log::Level, msg: &str) {
    log::log!(level, "{}: {msg}", node.fully_qualified_name());
    let l = match level {
        log::Level::Error => LogLevel::Error,
        log::Level::Warn => LogLevel::Warn,
        log::Level::Info => LogLevel::Info,
        _ => LogLevel::Debug,
    };
    node.rosout_raw(
        ros2_client::builtin_interfaces::Time::now(),
        l,
        node.base_name(),
        msg,
        file!(),
        "",
        line!(),
    );
}

/// The default log filter: our own messages at info. Hidden: rustdds's localhost-mode noise,
/// its complaint about ros2-client's own `/clock` reader (typed builtin_interfaces/Time, beside
/// ours typed rosgraph_msgs/Clock), and teardown messages at exit.
pub const DEFAULT_LOG_FILTER: &str = "info,rustdds=error,rustdds::network::udp_listener=off,\
rustdds::discovery::discovery_db=off,rustdds::dds::pubsub=off,ros2_client=warn,\
ros2_client::distributions=error,ros2_client::node=off";

/// Resolves on Ctrl-C or SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = tokio::signal::ctrl_c();
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = ctrl_c => {},
                    _ = term.recv() => {},
                }
            }
            Err(_) => {
                let _ = ctrl_c.await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = ctrl_c.await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn namespaces_are_normalised_and_checked() {
        assert_eq!(namespace("").unwrap(), "/");
        assert_eq!(namespace("robot1").unwrap(), "/robot1");
        assert_eq!(namespace("/robot1/").unwrap(), "/robot1");
        assert!(namespace("robot 1").is_err());
    }

    #[test]
    fn sim_clock_waits_for_clock_and_never_runs_back() {
        let c = RosClock::simulated();
        assert_eq!(c.now(), None);
        c.set_sim(2.0);
        c.set_sim(1.0);
        assert_eq!(c.now(), Some(2.0));
    }
}
