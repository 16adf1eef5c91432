//! The ROS 2 nodes end to end: the built `navfield` binary as processes (`sim-robot`,
//! `navigator`, `goal`, `watch`), talking DDS on loopback only.
//!
//! Every test gets a `ROS_DOMAIN_ID` of its own in 100..=139 (the fleet smoke test: 140..=149; leased through lock files in the
//! temp directory, so concurrent test runs do not share a domain either) and runs every process
//! with `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`. A guard stops every process it started
//! (SIGINT, then SIGKILL after a grace period) when the test ends, also when it fails; on a
//! failure the logs of all processes are printed.
//!
//! The two nodes run on the sim robot's own simulated time (`publish_clock`, at [`SPEED`]x
//! real time); the fleet test runs `navfield fleet`, all robots in one process. Topics the
//! CLI does not show (`odom`, `~/state`, `~/collision`) are read by a small
//! in-process probe node built on the library and ros2-client.

use futures::StreamExt;
use navfield::ros::msg::builtin_interfaces::TimeExt;
use navfield::ros::msg::nav_msgs::Odometry;
use navfield::ros::msg::std_msgs::{Bool, String as RosString};
use navfield::ros::msg::RosMessageType;
use navfield::ros::{best_effort, latched, private_topic, relative_name, subscription, tool_node};
use ros2_client::{Context, Name, Node, QosProfile};
use serde_json::Value;
use std::f64::consts::PI;
use std::fs;
use std::io::Write;
use std::net::Ipv4Addr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_navfield");
/// Simulated seconds per wall-clock second in the sim-time tests.
const SPEED: f64 = 4.0;
/// The navigator's default goal tolerances.
const XY_TOL: f64 = 0.01;
const YAW_TOL: f64 = 0.01;
/// Where the robot comes to rest, against the tolerances: the navigator judges success on the
/// odometry it has and then stops the robot, and its last command acts until the stop reaches
/// the simulated robot (DDS both ways, times SPEED in simulated time). Seen: 0.0101 rad at rest
/// after a success within 0.01 rad (preemption, Case 1, a loaded CI run).
const REST_MARGIN: f64 = 1.5;
/// How long discovery and start-up may take on a loaded 2-core machine.
const STARTUP: Duration = Duration::from_secs(40);

fn world(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("config/worlds")
        .join(name)
}

/// Angle difference wrapped to (-π, π].
fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(2.0 * PI);
    if d > PI {
        d - 2.0 * PI
    } else {
        d
    }
}

/// Polls `f` every 10 ms until it gives a value; panics after `timeout`.
fn wait_for<T>(what: &str, timeout: Duration, mut f: impl FnMut() -> Option<T>) -> T {
    let t0 = Instant::now();
    loop {
        if let Some(v) = f() {
            return v;
        }
        if t0.elapsed() > timeout {
            panic!(
                "timed out after {:.1} s waiting for {what}",
                timeout.as_secs_f64()
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

// ---------------------------------------------------------------------------------------------
// Domain ids

/// A `ROS_DOMAIN_ID` in 100..=139 held by this test until dropped. A lock file per id in the
/// temp directory, holding the pid of the test process, keeps parallel tests (and parallel
/// test runs) apart; a file left by a process that is gone is taken over.
struct DomainLease {
    id: u16,
    file: PathBuf,
}

impl DomainLease {
    fn claim() -> DomainLease {
        Self::claim_in(100, 40)
    }

    /// A lease in `first..first + count`.
    fn claim_in(first: u16, count: u16) -> DomainLease {
        let dir = std::env::temp_dir().join("navfield-ros-domains");
        fs::create_dir_all(&dir).expect("temp dir for domain leases");
        let me = std::process::id();
        // Start at a pid-dependent id so that two runs rarely even race for the same file.
        let offset = (me % count as u32) as u16;
        for attempt in 0..3 {
            for k in 0..count {
                let id = first + (offset + k) % count;
                let file = dir.join(format!("domain-{id}.lock"));
                match fs::OpenOptions::new()
                    .write(true)
                    .create_new(true)
                    .open(&file)
                {
                    Ok(mut f) => {
                        let _ = write!(f, "{me}");
                        return DomainLease { id, file };
                    }
                    Err(_) => {
                        let holder = fs::read_to_string(&file)
                            .ok()
                            .and_then(|s| s.trim().parse::<u32>().ok());
                        let alive =
                            holder.is_some_and(|p| Path::new(&format!("/proc/{p}")).exists());
                        // An empty file may be a claim being written right now: leave it.
                        if holder.is_some() && !alive {
                            let _ = fs::remove_file(&file);
                        }
                    }
                }
            }
            std::thread::sleep(Duration::from_millis(200 * (attempt + 1)));
        }
        panic!(
            "no free ROS_DOMAIN_ID in {first}..={} (see {})",
            first + count - 1,
            dir.display()
        );
    }
}

impl Drop for DomainLease {
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.file);
    }
}

// ---------------------------------------------------------------------------------------------
// Processes

struct Proc {
    label: String,
    child: Child,
    out: PathBuf,
    err: PathBuf,
    status: Option<ExitStatus>,
}

impl Proc {
    fn running(&mut self) -> bool {
        if self.status.is_none() {
            if let Ok(Some(s)) = self.child.try_wait() {
                self.status = Some(s);
            }
        }
        self.status.is_none()
    }

    /// Sends `sig` (a name such as INT or KILL) if the process has not been reaped (so its
    /// pid cannot have been reused).
    fn signal(&mut self, sig: &str) {
        if self.running() {
            let _ = Command::new("kill")
                .arg(format!("-{sig}"))
                .arg(self.child.id().to_string())
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status();
        }
    }

    /// SIGINT, then SIGKILL if it is still running after `grace`.
    fn stop(&mut self, grace: Duration) {
        self.signal("INT");
        let t0 = Instant::now();
        while self.running() && t0.elapsed() < grace {
            std::thread::sleep(Duration::from_millis(20));
        }
        if self.running() {
            let _ = self.child.kill();
            if let Ok(s) = self.child.wait() {
                self.status = Some(s);
            }
        }
    }

    fn stdout(&self) -> String {
        fs::read_to_string(&self.out).unwrap_or_default()
    }

    fn stderr(&self) -> String {
        fs::read_to_string(&self.err).unwrap_or_default()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.stop(Duration::from_secs(3));
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Pid(usize);

/// The processes of one test, on one domain, with their logs in a directory of their own.
struct Ros {
    name: &'static str,
    dir: PathBuf,
    procs: Vec<Proc>,
    lease: DomainLease,
}

impl Ros {
    fn new(name: &'static str) -> Ros {
        Self::with_lease(name, DomainLease::claim())
    }

    fn with_lease(name: &'static str, lease: DomainLease) -> Ros {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos())
            .unwrap_or(0);
        let dir = std::env::temp_dir().join(format!(
            "navfield-ros-{name}-{}-{}-{nanos}",
            std::process::id(),
            lease.id
        ));
        fs::create_dir_all(&dir).expect("temp dir for the test");
        eprintln!(
            "[{name}] ROS_DOMAIN_ID={} logs in {}",
            lease.id,
            dir.display()
        );
        Ros {
            name,
            dir,
            procs: Vec::new(),
            lease,
        }
    }

    fn domain(&self) -> u16 {
        self.lease.id
    }

    fn write(&self, file: &str, text: &str) -> PathBuf {
        let p = self.dir.join(file);
        fs::write(&p, text).expect("write a temp file");
        p
    }

    fn spawn(&mut self, label: &str, args: &[String]) -> Pid {
        let n = self.procs.len();
        let out = self.dir.join(format!("{n:02}-{label}.out"));
        let err = self.dir.join(format!("{n:02}-{label}.err"));
        let child = Command::new(BIN)
            .args(args)
            .env("ROS_DOMAIN_ID", self.domain().to_string())
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
            .env_remove("RUST_LOG")
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdin(Stdio::null())
            .stdout(fs::File::create(&out).expect("log file"))
            .stderr(fs::File::create(&err).expect("log file"))
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {BIN} {args:?}: {e}"));
        self.procs.push(Proc {
            label: label.to_string(),
            child,
            out,
            err,
            status: None,
        });
        Pid(n)
    }

    fn proc(&mut self, p: Pid) -> &mut Proc {
        &mut self.procs[p.0]
    }

    /// `navfield sim-robot`; `sim_time` makes it own the clock at [`SPEED`]x.
    fn sim_robot(
        &mut self,
        ns: &str,
        world_file: &str,
        initial_pose: [f64; 3],
        sim_time: bool,
    ) -> Pid {
        let mut yaml = String::from("/**:\n  ros__parameters:\n");
        yaml += &format!(
            "    initial_pose: [{:?}, {:?}, {:?}]\n",
            initial_pose[0], initial_pose[1], initial_pose[2]
        );
        if sim_time {
            yaml += &format!("    publish_clock: true\n    speed_factor: {SPEED:?}\n");
        }
        let label = format!("sim_robot{}", ns_suffix(ns));
        let params = self.write(&format!("{label}.yaml"), &yaml);
        let mut args = vec![
            "sim-robot".to_string(),
            "--world".into(),
            world(world_file).display().to_string(),
            "--params-file".into(),
            params.display().to_string(),
        ];
        push_ns(&mut args, ns);
        self.spawn(&label, &args)
    }

    /// `navfield navigator`, on `/clock` time if `sim_time`.
    fn navigator(&mut self, ns: &str, world_file: &str, sim_time: bool) -> Pid {
        let yaml = format!("/**:\n  ros__parameters:\n    use_sim_time: {sim_time}\n");
        let label = format!("navigator{}", ns_suffix(ns));
        let params = self.write(&format!("{label}.yaml"), &yaml);
        let mut args = vec![
            "navigator".to_string(),
            "--world".into(),
            world(world_file).display().to_string(),
            "--params-file".into(),
            params.display().to_string(),
        ];
        push_ns(&mut args, ns);
        self.spawn(&label, &args)
    }

    /// `navfield goal`: waits until it has delivered the goal, asserts that it did.
    fn goal(&mut self, ns: &str, g: [f64; 3], frame: Option<&str>) {
        let mut args = vec!["goal".to_string(), "--timeout".into(), "30".into()];
        push_ns(&mut args, ns);
        if let Some(f) = frame {
            args.push("--frame".into());
            args.push(f.into());
        }
        args.push("--".into());
        args.extend(g.iter().map(|v| format!("{v:?}")));
        let label = format!("goal{}", ns_suffix(ns));
        let p = self.spawn(&label, &args);
        let status = self.wait_exit(p, Duration::from_secs(60));
        let pr = self.proc(p);
        assert!(
            status.success(),
            "navfield goal {g:?} failed ({status}): {}{}",
            pr.stdout(),
            pr.stderr()
        );
    }

    /// `navfield watch` in the background; returns once it has seen the navigator's state and
    /// the robot's odometry, so that it records the run from its start.
    fn watch(&mut self, ns: &str, g: [f64; 3], timeout_s: f64) -> Pid {
        let mut args = vec![
            "watch".to_string(),
            format!("--goal={:?},{:?},{:?}", g[0], g[1], g[2]),
            "--timeout".into(),
            format!("{timeout_s:?}"),
            "--progress".into(),
            "0.25".into(),
        ];
        push_ns(&mut args, ns);
        let label = format!("watch{}", ns_suffix(ns));
        let p = self.spawn(&label, &args);
        let what = format!("{label} to see the navigator's state and odometry");
        wait_for(&what, STARTUP, || {
            let pr = self.proc(p);
            let err = pr.stderr();
            let ready = err.lines().any(|l| l.starts_with("state: "))
                && err.lines().any(|l| l.starts_with("t="));
            if !pr.running() {
                panic!("{label} exited early ({:?}): {err}", pr.status);
            }
            ready.then_some(())
        });
        p
    }

    /// Waits for `watch` to end; its exit status and the JSON summary (its last stdout line).
    fn watch_result(&mut self, p: Pid, timeout: Duration) -> (ExitStatus, Value) {
        let status = self.wait_exit(p, timeout);
        let pr = self.proc(p);
        let out = pr.stdout();
        let last = out
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .unwrap_or_else(|| {
                panic!(
                    "{} printed nothing ({status}); stderr:\n{}",
                    pr.label,
                    pr.stderr()
                )
            });
        let v: Value = serde_json::from_str(last)
            .unwrap_or_else(|e| panic!("{}: '{last}' is not JSON: {e}", pr.label));
        (status, v)
    }

    fn wait_exit(&mut self, p: Pid, timeout: Duration) -> ExitStatus {
        let label = self.proc(p).label.clone();
        wait_for(&format!("{label} to exit"), timeout, || {
            let pr = self.proc(p);
            if pr.running() {
                None
            } else {
                pr.status
            }
        })
    }

    fn probe(&self, ns: &str) -> Probe {
        Probe::new(self.domain(), ns)
    }
}

impl Drop for Ros {
    fn drop(&mut self) {
        for p in &mut self.procs {
            p.signal("INT");
        }
        let t0 = Instant::now();
        while self.procs.iter_mut().any(|p| p.running()) && t0.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(20));
        }
        for p in &mut self.procs {
            p.stop(Duration::ZERO);
        }
        if std::thread::panicking() {
            eprintln!("[{}] logs (kept in {}):", self.name, self.dir.display());
            for p in &self.procs {
                eprintln!(
                    "----- {} ({:?}) stdout -----\n{}",
                    p.label,
                    p.status,
                    tail(&p.stdout(), 20)
                );
                eprintln!("----- {} stderr -----\n{}", p.label, tail(&p.stderr(), 40));
            }
        } else {
            let _ = fs::remove_dir_all(&self.dir);
        }
    }
}

fn tail(s: &str, n: usize) -> String {
    let lines: Vec<&str> = s.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

fn ns_suffix(ns: &str) -> String {
    if ns.is_empty() {
        String::new()
    } else {
        format!("_{}", ns.trim_matches('/'))
    }
}

fn push_ns(args: &mut Vec<String>, ns: &str) {
    if !ns.is_empty() {
        args.push("--namespace".into());
        args.push(ns.into());
    }
}

// ---------------------------------------------------------------------------------------------
// The probe: an in-process ROS node that records odom, the navigator's ~/state and the sim
// robot's ~/collision.

#[derive(Clone, Copy, Debug)]
struct OdomSample {
    stamp: f64,
    x: f64,
    y: f64,
    yaw: f64,
    v: f64,
    w: f64,
}

impl OdomSample {
    fn of(o: Odometry) -> OdomSample {
        let p = &o.pose.pose;
        OdomSample {
            stamp: o.header.stamp.as_secs_f64(),
            x: p.position.x,
            y: p.position.y,
            yaw: p.orientation.yaw(),
            v: o.twist.twist.linear.x,
            w: o.twist.twist.angular.z,
        }
    }

    fn moving(&self) -> bool {
        self.v != 0.0 || self.w != 0.0
    }

    fn distance_to(&self, x: f64, y: f64) -> f64 {
        (self.x - x).hypot(self.y - y)
    }
}

type Log<T> = Arc<Mutex<Vec<(Instant, T)>>>;

fn push<T>(log: &Log<T>, v: T) {
    log.lock()
        .unwrap_or_else(|p| p.into_inner())
        .push((Instant::now(), v));
}

fn snapshot<T: Clone>(log: &Log<T>) -> Vec<(Instant, T)> {
    log.lock().unwrap_or_else(|p| p.into_inner()).clone()
}

/// Subscribes `node` to `topic` and records every message, as `f` makes it, with its arrival
/// time; the messages are read on `rt`.
fn record<M, T>(
    node: &mut Node,
    rt: &tokio::runtime::Runtime,
    topic: &Name,
    qos: QosProfile,
    f: impl Fn(M) -> T + Send + 'static,
) -> Log<T>
where
    M: RosMessageType + Send + Sync + 'static,
    T: Send + 'static,
{
    let sub = subscription::<M>(node, topic, qos)
        .unwrap_or_else(|e| panic!("probe subscription {topic}: {e}"));
    let log: Log<T> = Default::default();
    let out = log.clone();
    rt.spawn(async move {
        let mut s = Box::pin(sub.async_stream());
        while let Some(m) = s.next().await {
            if let Ok((m, _)) = m {
                push(&out, f(m));
            }
        }
    });
    log
}

struct Probe {
    state: Log<String>,
    collision: Log<bool>,
    odom: Log<OdomSample>,
    rt: Option<tokio::runtime::Runtime>,
    node: Option<Node>,
    _context: Context,
}

impl Probe {
    fn new(domain: u16, ns: &str) -> Probe {
        let dp = rustdds::DomainParticipantBuilder::new(domain)
            .with_only_networks([Ipv4Addr::LOCALHOST])
            .build()
            .expect("DDS participant for the probe");
        let context = Context::from_domain_participant(dp).expect("ROS context for the probe");
        let ns = navfield::ros::namespace(ns).expect("valid namespace");
        let mut node = tool_node(
            &context,
            &ns,
            &format!("probe_{}_{domain}", std::process::id()),
        )
        .expect("probe node");
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()
            .expect("tokio runtime for the probe");
        let state = record(
            &mut node,
            &rt,
            &private_topic(&ns, "navigator", "state"),
            latched(),
            |m: RosString| m.data,
        );
        let odom = record(
            &mut node,
            &rt,
            &relative_name(&ns, "odom").unwrap(),
            best_effort(200),
            OdomSample::of,
        );
        let collision = record(
            &mut node,
            &rt,
            &private_topic(&ns, "sim_robot", "collision"),
            latched(),
            |m: Bool| m.data,
        );
        let spinner = node.spinner().expect("probe spinner");
        rt.spawn(spinner.spin());
        Probe {
            state,
            collision,
            odom,
            rt: Some(rt),
            node: Some(node),
            _context: context,
        }
    }

    /// Waits until the navigator's latched state and the robot's odometry arrive.
    fn wait_ready(&self) {
        wait_for(
            "the probe to see the navigator's state and odometry",
            STARTUP,
            || {
                (!snapshot(&self.state).is_empty() && !snapshot(&self.odom).is_empty())
                    .then_some(())
            },
        );
    }

    fn states(&self) -> Vec<String> {
        snapshot(&self.state).into_iter().map(|(_, s)| s).collect()
    }

    /// The first state received at or after `since` for which `pred` holds.
    fn wait_state(
        &self,
        what: &str,
        since: Instant,
        timeout: Duration,
        pred: impl Fn(&str) -> bool,
    ) -> (Instant, String) {
        wait_for(
            &format!("state {what} (states so far: {:?})", self.states()),
            timeout,
            || {
                snapshot(&self.state)
                    .into_iter()
                    .find(|(t, s)| *t >= since && pred(s))
            },
        )
    }

    fn last_odom(&self) -> Option<(Instant, OdomSample)> {
        snapshot(&self.odom).last().copied()
    }

    /// The first odometry received at or after `since` for which `pred` holds.
    fn wait_odom(
        &self,
        what: &str,
        since: Instant,
        timeout: Duration,
        pred: impl Fn(&OdomSample) -> bool,
    ) -> (Instant, OdomSample) {
        wait_for(
            &format!("odometry {what} (last: {:?})", self.last_odom()),
            timeout,
            || {
                snapshot(&self.odom)
                    .into_iter()
                    .find(|(t, o)| *t >= since && pred(o))
            },
        )
    }
}

impl Drop for Probe {
    fn drop(&mut self) {
        if let Some(rt) = self.rt.take() {
            rt.shutdown_timeout(Duration::from_secs(1));
        }
        drop(self.node.take());
    }
}

/// `navfield simulate` offline (a guarded process too): its JSON summary.
fn simulate_offline(ros: &mut Ros, world_file: &str, start: [f64; 3], goal: [f64; 3]) -> Value {
    let args = [
        "simulate".to_string(),
        "--world".into(),
        world(world_file).display().to_string(),
        "--rate".into(),
        "50".into(),
        format!("--start={:?},{:?},{:?}", start[0], start[1], start[2]),
        format!("--goal={:?},{:?},{:?}", goal[0], goal[1], goal[2]),
    ];
    let p = ros.spawn("simulate", &args);
    let status = ros.wait_exit(p, Duration::from_secs(60));
    let pr = ros.proc(p);
    assert!(
        status.success(),
        "navfield simulate: {status}: {}",
        pr.stderr()
    );
    let text = pr.stdout();
    let last = text
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .expect("a summary line");
    serde_json::from_str(last).expect("JSON summary")
}

/// Asserts a watch summary: succeeded without collision, final pose at `goal`.
fn assert_arrived(what: &str, status: ExitStatus, r: &Value, goal: [f64; 3]) -> [f64; 3] {
    assert_eq!(
        r["succeeded"],
        Value::Bool(true),
        "{what}: not succeeded: {r}"
    );
    assert_eq!(r["collided"], Value::Bool(false), "{what}: collision: {r}");
    assert_eq!(r["final_state"], "succeeded", "{what}: {r}");
    let states: Vec<&str> = r["states"]
        .as_array()
        .unwrap_or_else(|| panic!("{what}: no states: {r}"))
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert!(states.contains(&"navigating"), "{what}: {states:?}");
    assert!(
        !states.iter().any(|s| s.starts_with("refused")),
        "{what}: {states:?}"
    );
    assert!(status.success(), "{what}: watch exited with {status}: {r}");
    let p: Vec<f64> = r["final_pose"]
        .as_array()
        .unwrap_or_else(|| panic!("{what}: no final_pose: {r}"))
        .iter()
        .map(|v| v.as_f64().expect("number"))
        .collect();
    let (dp, dth) = (
        (p[0] - goal[0]).hypot(p[1] - goal[1]),
        angle_diff(p[2], goal[2]).abs(),
    );
    assert!(
        dp <= REST_MARGIN * XY_TOL && dth <= REST_MARGIN * YAW_TOL,
        "{what}: final pose {p:?} is {dp:.4} m / {dth:.4} rad from the goal {goal:?}"
    );
    [p[0], p[1], p[2]]
}

/// Asserts that `navfield simulate` reached the goal without a collision too, and that the
/// time to goal over DDS (sim time) is within 15 % of the offline one.
fn assert_like_offline(what: &str, r: &Value, offline: &Value) {
    assert_eq!(
        offline["reached"],
        Value::Bool(true),
        "{what} offline: {offline}"
    );
    assert_eq!(
        offline["collided"],
        Value::Bool(false),
        "{what} offline: {offline}"
    );
    let t_dds = r["time_to_goal_s"]
        .as_f64()
        .unwrap_or_else(|| panic!("{what}: no time_to_goal_s over DDS: {r}"));
    let t_off = offline["time_to_goal_s"]
        .as_f64()
        .unwrap_or_else(|| panic!("{what}: no time_to_goal_s offline: {offline}"));
    let rel = (t_dds - t_off).abs() / t_off;
    eprintln!(
        "[{what}] time to goal: DDS {t_dds:.2} s (sim time, {SPEED}x, {:.1} s wall), offline {t_off:.2} s; difference {:.1} %",
        r["wall_s"].as_f64().unwrap_or(f64::NAN),
        100.0 * rel
    );
    assert!(
        rel <= 0.15,
        "{what}: time to goal over DDS {t_dds} s vs offline {t_off} s: {:.1} % apart",
        100.0 * rel
    );
}

/// The robot stands still at `goal` (within the tolerances) a while after arriving.
fn assert_settled_at(what: &str, probe: &Probe, goal: [f64; 3]) {
    std::thread::sleep(Duration::from_millis(500));
    let (_, a) = probe.last_odom().expect("odometry");
    std::thread::sleep(Duration::from_millis(500));
    let (_, b) = probe.last_odom().expect("odometry");
    assert!(b.stamp > a.stamp, "{what}: odometry stopped coming ({a:?})");
    assert!(
        !b.moving() && b.x == a.x && b.y == a.y && b.yaw == a.yaw,
        "{what}: still moving after success: {a:?} then {b:?}"
    );
    let (dp, dth) = (
        b.distance_to(goal[0], goal[1]),
        angle_diff(b.yaw, goal[2]).abs(),
    );
    assert!(
        dp <= REST_MARGIN * XY_TOL && dth <= REST_MARGIN * YAW_TOL,
        "{what}: settled {dp:.4} m / {dth:.4} rad from the goal {goal:?}: {b:?}"
    );
    assert_eq!(
        probe.states().last().map(String::as_str),
        Some("succeeded"),
        "{what}"
    );
}

/// The robot really drove from `start` to `goal` over DDS: the first odometry is at the start,
/// the path is at least 0.9 of the straight distance long, and the sim robot reported no
/// collision (its latched ~/collision came, and was never true).
fn assert_drove(what: &str, probe: &Probe, start: [f64; 3], goal: [f64; 3]) {
    let odom: Vec<OdomSample> = snapshot(&probe.odom).into_iter().map(|(_, o)| o).collect();
    let first = odom.first().expect("odometry");
    assert!(
        first.distance_to(start[0], start[1]) < 1e-9,
        "{what}: the first odometry {first:?} is not at the start {start:?}"
    );
    let path: f64 = odom
        .windows(2)
        .map(|w| w[1].distance_to(w[0].x, w[0].y))
        .sum();
    let straight = (goal[0] - start[0]).hypot(goal[1] - start[1]);
    assert!(
        path > 0.9 * straight,
        "{what}: path length {path:.3} m, straight distance {straight:.3} m"
    );
    let collision: Vec<bool> = snapshot(&probe.collision)
        .into_iter()
        .map(|(_, c)| c)
        .collect();
    assert!(
        !collision.is_empty() && !collision.contains(&true),
        "{what}: ~/collision {collision:?}"
    );
}

// ---------------------------------------------------------------------------------------------
// The tests

/// Case 2 of the paper from its start (3.5, 3.5, 0) to (0, 0, 0) over DDS on sim time, against
/// `navfield simulate` offline at the same 50 Hz.
#[test]
fn case2_over_dds_arrives_like_the_offline_simulation() {
    let start = [3.5, 3.5, 0.0];
    let goal = [0.0, 0.0, 0.0];
    let mut ros = Ros::new("case2");
    ros.sim_robot("", "case2.yaml", start, true);
    ros.navigator("", "case2.yaml", true);
    let probe = ros.probe("");
    let w = ros.watch("", goal, 150.0);
    probe.wait_ready();
    ros.goal("", goal, None);
    let (status, r) = ros.watch_result(w, Duration::from_secs(200));
    eprintln!("[case2] watch: {r}");
    let fin = assert_arrived("case 2", status, &r, goal);
    assert_settled_at("case 2", &probe, goal);
    assert_drove("case 2", &probe, start, goal);

    let offline = simulate_offline(&mut ros, "case2.yaml", start, goal);
    eprintln!("[case2] offline: {offline}; final pose over DDS {fin:?}");
    assert_like_offline("case 2", &r, &offline);
}

/// Case 1 from a start off the saddle's stable manifold: around the pillar to the goal without
/// a collision, in about the time `navfield simulate` takes offline.
#[test]
fn case1_off_the_stable_manifold_arrives_without_collision() {
    let start = [-3.85, 0.3, 0.0];
    let goal = [0.0, 0.0, 0.0];
    let mut ros = Ros::new("case1");
    ros.sim_robot("", "case1.yaml", start, true);
    ros.navigator("", "case1.yaml", true);
    let probe = ros.probe("");
    let w = ros.watch("", goal, 150.0);
    probe.wait_ready();
    ros.goal("", goal, None);
    let (status, r) = ros.watch_result(w, Duration::from_secs(200));
    eprintln!("[case1] watch: {r}");
    let fin = assert_arrived("case 1", status, &r, goal);
    assert_settled_at("case 1", &probe, goal);
    assert_drove("case 1", &probe, start, goal);

    let offline = simulate_offline(&mut ros, "case1.yaml", start, goal);
    eprintln!("[case1] offline: {offline}; final pose over DDS {fin:?}");
    assert_like_offline("case 1", &r, &offline);
}

/// A second goal mid-run replaces the first; the robot arrives at the second.
#[test]
fn a_second_goal_preempts_the_first() {
    let start = [3.5, 3.5, 0.0];
    let first = [2.0, -2.0, 0.0];
    let second = [0.0, 0.0, 0.0];
    let mut ros = Ros::new("preempt");
    ros.sim_robot("", "case1.yaml", start, true);
    ros.navigator("", "case1.yaml", true);
    let probe = ros.probe("");
    let w = ros.watch("", second, 150.0);
    probe.wait_ready();
    let t0 = Instant::now();
    ros.goal("", first, None);
    probe.wait_state("navigating", t0, STARTUP, |s| s == "navigating");
    let (_, mid) = probe.wait_odom("0.5 m from the start", t0, Duration::from_secs(60), |o| {
        o.distance_to(start[0], start[1]) >= 0.5
    });
    eprintln!("[preempt] second goal sent at {mid:?}");
    let t_second = Instant::now();
    ros.goal("", second, None);
    let (status, r) = ros.watch_result(w, Duration::from_secs(200));
    eprintln!("[preempt] watch: {r}");
    let fin = assert_arrived("preemption", status, &r, second);
    assert!(
        (fin[0] - first[0]).hypot(fin[1] - first[1]) > 1.0,
        "ended near the first goal: {fin:?}"
    );
    let states = probe.states();
    let planning = states.iter().filter(|s| *s == "planning").count();
    assert_eq!(planning, 2, "two goals planned: {states:?}");
    assert_eq!(
        states.iter().filter(|s| *s == "succeeded").count(),
        1,
        "{states:?}"
    );
    assert!(
        snapshot(&probe.state)
            .iter()
            .all(|(t, s)| *t >= t_second || s != "succeeded"),
        "succeeded before the second goal: {states:?}"
    );
    assert_settled_at("preemption", &probe, second);
}

#[test]
fn a_small_fleet_in_one_process_arrives() {
    let mut ros = Ros::with_lease("fleet", DomainLease::claim_in(140, 10));
    // Case 2: its goals certify at κ 2 and are reached within the 35 s trip limit; the room
    // certifies at κ 3, where trips take minutes (median 132 s continuous).
    let world_file = world("case2.yaml").display().to_string();
    let args: Vec<String> = [
        "fleet",
        "--robots",
        "3",
        "--world",
        &world_file,
        "--seed",
        "1",
        "--trip-limit",
        "35",
        "--spacing",
        "0.5",
        "--timeout",
        "60",
        "--json",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let p = ros.spawn("fleet", &args);
    let (status, r) = ros.watch_result(p, Duration::from_secs(120));
    eprintln!("[fleet] arrived {} of {}", r["arrived"], r["robots"]);
    assert!(status.success(), "fleet: {status}: {r}");
    assert_eq!(r["robots"], 3);
    assert_eq!(r["arrived"], 3, "{r}");
    assert_eq!(r["collisions"], 0, "{r}");
    let per: Vec<&Value> = r["per_robot"].as_array().unwrap().iter().collect();
    let names: Vec<&str> = per.iter().filter_map(|p| p["namespace"].as_str()).collect();
    assert_eq!(names, ["/robot_0", "/robot_1", "/robot_2"]);
    for p in &per {
        assert!(p["cycles"].as_u64().unwrap() > 50, "{p}");
        assert_eq!(p["final_state"], "succeeded", "{p}");
    }
    let goals: Vec<[f64; 2]> = per
        .iter()
        .map(|p| {
            [
                p["goal"][0].as_f64().unwrap(),
                p["goal"][1].as_f64().unwrap(),
            ]
        })
        .collect();
    for (i, a) in goals.iter().enumerate() {
        for b in &goals[i + 1..] {
            assert!(
                (a[0] - b[0]).hypot(a[1] - b[1]) >= 0.5,
                "goals {goals:?} (--spacing 0.5)"
            );
        }
    }
}
