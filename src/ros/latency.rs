//! `navfield latency`: odometry in, `cmd_vel` out, through DDS, timed from outside the navigator.
//!
//! The probe stands in for the robot of a running navigator: it sends a goal, then publishes
//! odometry alternately at two poses A and B (B is A turned by `--turn`), and for each sample
//! measures the time from publishing the pose to receiving the next `cmd_vel`. By default the
//! navigator computes one command for each odometry message, so that is the answer to this
//! one (nothing is in flight: the probe drops what came before and waits `--period-ms`
//! between samples, more than the navigator's shortest time between commands). So the figure
//! is what a robot sees: DDS both ways plus the navigator's work; with `control_trigger:
//! timer` it is the wait for the next tick, whose command may still be from the odometry
//! before. (The command is not matched by its value: a robot whose odometry never moves is
//! stalled in the navigator's eyes, and its watchdog changes the command after
//! `stall_time`.)
//!
//! With `--measure goal` it times goal to motion instead: the robot stands at pose A (odometry
//! at 50 Hz throughout), and the probe sends two goals G and G' (G turned by `--turn`)
//! alternately on `goal_pose`, each timed from publishing it to the first non-zero `cmd_vel`
//! in the direction of that goal's command at A (the first command of a start from rest is
//! the law's scaled down by the acceleration limits, so it is recognised by its direction).
//! Each goal is certified anew (the navigator keeps no certificate), so the figure is DDS both
//! ways, the certification of the goal, and the wait for the next odometry message.

use super::msg::geometry_msgs::{
    Pose, PoseStamped, PoseWithCovariance, Twist, TwistWithCovariance,
};
use super::msg::nav_msgs::Odometry;
use super::msg::std_msgs::{Header, String as RosString};
use super::{latched, private_topic, relative_name, reliable, RosClock, RosError};
use crate::model::world::World;
use crate::sim::robot::show_pose;
use crate::State;
use futures::StreamExt;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Arguments of `navfield latency`.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct LatencyArgs {
    /// Namespace of the navigator.
    #[cfg_attr(feature = "cli", arg(long, default_value = ""))]
    pub namespace: String,
    /// Name of the navigator node (for `~/state`).
    #[cfg_attr(feature = "cli", arg(long, default_value = "navigator"))]
    pub navigator: String,
    /// The navigator's world (for the default pose and goal).
    #[cfg_attr(feature = "cli", arg(long, default_value = "config/worlds/case2.yaml"))]
    pub world: PathBuf,
    /// Pose A x,y,theta (default: the world file's start); B is A turned by --turn.
    #[cfg_attr(feature = "cli", arg(long, value_parser = crate::parse_pose, allow_hyphen_values = true))]
    pub pose: Option<State>,
    /// Heading of pose B minus that of A (goal mode: of goal G' minus G), rad.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 0.05))]
    pub turn: f64,
    /// Goal x,y,theta (default: the world file's goal).
    #[cfg_attr(feature = "cli", arg(long, value_parser = crate::parse_pose, allow_hyphen_values = true))]
    pub goal: Option<State>,
    /// Frame of odometry and goal (the navigator's `global_frame`).
    #[cfg_attr(feature = "cli", arg(long, default_value = "odom"))]
    pub frame: String,
    /// Timed samples.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1000))]
    pub samples: usize,
    /// Mean pause between samples, ms (at least 0.6 of it: above the navigator's shortest
    /// time between commands, 15 ms at 50 Hz; a random part of ±40 % spreads the phase).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 30.0))]
    pub period_ms: f64,
    /// Seconds to wait for the navigator.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 30.0))]
    pub timeout: f64,
    /// What is timed: `odometry` (odometry to command) or `goal` (goal to motion).
    #[cfg_attr(feature = "cli", arg(long, value_enum, default_value_t = Measure::Odometry))]
    pub measure: Measure,
}

/// What `navfield latency` times (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Measure {
    /// From an odometry message to the command for it.
    Odometry,
    /// From a `goal_pose` message to the first command for it (certification included).
    Goal,
}

impl LatencyArgs {
    /// Pose A and the goal: as given, else the world file's start and goal, each checked.
    pub fn poses(&self) -> Result<(State, State), RosError> {
        let w = World::from_file(&self.world).map_err(RosError::world(&self.world))?;
        let missing = |name: &str, key: &str| {
            RosError::setting(
                name,
                "(none)",
                format!("give {name} X,Y,THETA or a `{key}` in the world file"),
            )
        };
        let pose = self
            .pose
            .or(w.start)
            .ok_or_else(|| missing("--pose", "start"))?;
        w.check_pose("--pose", &pose)
            .map_err(RosError::world(&self.world))?;
        let goal = self
            .goal
            .or(w.goal)
            .ok_or_else(|| missing("--goal", "goal"))?;
        Ok((pose, goal))
    }
}

fn no_navigator(topic: String) -> RosError {
    RosError::NoAnswer(format!("no navigator subscribes {topic}"))
}

/// `name` in namespace `ns` ("/" or "/a/b") as `ros2 topic list` shows it.
fn topic(ns: &str, name: &str) -> String {
    format!("{}/{name}", ns.trim_end_matches('/'))
}

/// What `navfield latency` prints.
#[derive(Debug, Clone, Serialize)]
pub struct LatencyReport {
    /// What was timed.
    pub measure: Measure,
    /// Samples sent.
    pub samples: usize,
    /// Samples with no matching `cmd_vel` within [`ODOM_WAIT`] (odometry) or [`GOAL_WAIT`]
    /// (goal).
    pub lost: usize,
    /// Median latency, ms.
    pub median_ms: f64,
    /// 90th percentile, ms.
    pub p90_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
    /// Largest, ms.
    pub max_ms: f64,
    /// Smallest, ms.
    pub min_ms: f64,
    /// Goal mode: the command (v, ω) at pose A for goal G.
    pub cmd_a: Option<[f64; 2]>,
    /// Goal mode: the command (v, ω) at pose A for goal G'.
    pub cmd_b: Option<[f64; 2]>,
}

/// How long a sample waits for its command after odometry.
pub const ODOM_WAIT: Duration = Duration::from_millis(500);
/// How long a sample waits for its command after a goal (certification included).
pub const GOAL_WAIT: Duration = Duration::from_secs(2);

fn odom(frame: &str, z: &State) -> Odometry {
    Odometry {
        header: Header::new(RosClock::wall().stamp(), frame),
        child_frame_id: "base_link".into(),
        pose: PoseWithCovariance {
            pose: Pose::planar(z.x, z.y, z.z),
            covariance: [0.0; 36],
        },
        twist: TwistWithCovariance {
            twist: Twist::planar(0.0, 0.0),
            covariance: [0.0; 36],
        },
    }
}

/// The last command received while odometry at `z` goes out at 50 Hz for 0.4 s.
async fn learn<S, I, E>(
    publish: &impl Fn(&State) -> Result<(), RosError>,
    cmds: &mut S,
    z: State,
) -> Result<[f64; 2], RosError>
where
    S: futures::Stream<Item = Result<(Twist, I), E>> + Unpin,
{
    let mut last = None;
    let t0 = Instant::now();
    let mut next_pub = Instant::now();
    while t0.elapsed() < Duration::from_millis(400) {
        if Instant::now() >= next_pub {
            publish(&z)?;
            next_pub += Duration::from_millis(20);
        }
        if let Ok(Some(Ok((m, _)))) =
            tokio::time::timeout(Duration::from_millis(5), cmds.next()).await
        {
            last = Some([m.linear.x, m.angular.z]);
        }
    }
    last.ok_or_else(|| RosError::NoAnswer("no cmd_vel from the navigator".into()))
}

/// Equal up to round-off (the heading is unwrapped against the last odometry).
fn close(a: &[f64; 2], b: &[f64; 2]) -> bool {
    a.iter()
        .zip(b)
        .all(|(x, y)| (x - y).abs() <= 1e-9 * (1.0 + x.abs()))
}

/// Non-zero and the same direction as `b` up to round-off: the law's command scaled by a
/// positive factor, as the acceleration limits scale it while the robot starts.
fn same_direction(a: &[f64; 2], b: &[f64; 2]) -> bool {
    let (na, nb) = (a[0].hypot(a[1]), b[0].hypot(b[1]));
    na > 0.0
        && nb > 0.0
        && (a[0] * b[1] - a[1] * b[0]).abs() <= 1e-9 * na * nb
        && a[0] * b[0] + a[1] * b[1] > 0.0
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[k - 1]
}

/// Runs the probe against the navigator in `namespace`, from pose A `pose` to `goal`
/// ([`LatencyArgs::poses`]).
pub async fn run(a: LatencyArgs, (pose, goal): (State, State)) -> Result<LatencyReport, RosError> {
    check(&a)?;
    let probe = Probe::start(&a).await?;
    probe.start_navigating(&pose, &goal).await?;
    let ((cmd_a, cmd_b), (mut lat, lost)) = match a.measure {
        Measure::Odometry => {
            let b_pose = State::new(pose.x, pose.y, pose.z + a.turn);
            ((None, None), probe.measure([b_pose, pose]).await?)
        }
        Measure::Goal => {
            let goal_b = State::new(goal.x, goal.y, goal.z + a.turn);
            let (cmd_a, cmd_b) = probe.warm_up_goals(&pose, &goal, &goal_b).await?;
            let timed = probe
                .measure_goals(&pose, [(goal_b, cmd_b), (goal, cmd_a)])
                .await?;
            ((Some(cmd_a), Some(cmd_b)), timed)
        }
    };
    lat.sort_by(f64::total_cmp);
    Ok(LatencyReport {
        measure: a.measure,
        samples: a.samples,
        lost,
        median_ms: quantile(&lat, 0.5),
        p90_ms: quantile(&lat, 0.9),
        p99_ms: quantile(&lat, 0.99),
        max_ms: lat.last().copied().unwrap_or(f64::NAN),
        min_ms: lat.first().copied().unwrap_or(f64::NAN),
        cmd_a,
        cmd_b,
    })
}

fn check(a: &LatencyArgs) -> Result<(), RosError> {
    if a.samples == 0 {
        return Err(RosError::setting("--samples", 0, "must be at least 1"));
    }
    for (name, v) in [
        ("--period-ms", a.period_ms),
        ("--timeout", a.timeout),
        ("--turn", a.turn),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(RosError::setting(name, v, "must be finite and > 0"));
        }
    }
    Ok(())
}

/// The probe node: odometry and goals out, `cmd_vel` and the navigator's state in.
struct Probe {
    args: LatencyArgs,
    node: ros2_client::Node,
    odom: ros2_client::Publisher<Odometry>,
    goal: ros2_client::Publisher<PoseStamped>,
    cmds: ros2_client::Subscription<Twist>,
    states: ros2_client::Subscription<RosString>,
    deadline: Instant,
}

impl Probe {
    /// The node, its endpoints, and the navigator subscribed to both of its inputs.
    async fn start(a: &LatencyArgs) -> Result<Probe, RosError> {
        let ns = super::namespace(&a.namespace)?;
        let context = super::context()?;
        let name = format!("latency_probe_{}", std::process::id());
        let mut node = super::tool_node(&context, &ns, &name)?;
        let spinner = node.spinner().map_err(RosError::dds("spinner"))?;
        tokio::spawn(spinner.spin());
        let n = &mut node;
        let odom = super::publisher(n, &relative_name(&ns, "odom")?, reliable(10))?;
        let goal = super::publisher(n, &relative_name(&ns, "goal_pose")?, reliable(5))?;
        let cmds = super::subscription(n, &relative_name(&ns, "cmd_vel")?, reliable(10))?;
        let state = private_topic(&ns, &a.navigator, "state");
        let states = super::subscription(n, &state, latched())?;
        let probe = Probe {
            args: a.clone(),
            node,
            odom,
            goal,
            cmds,
            states,
            deadline: Instant::now() + Duration::from_secs_f64(a.timeout),
        };
        tokio::time::timeout(probe.left(), probe.goal.wait_for_subscription(&probe.node))
            .await
            .map_err(|_| no_navigator(topic(&ns, "goal_pose")))?;
        tokio::time::timeout(probe.left(), probe.odom.wait_for_subscription(&probe.node))
            .await
            .map_err(|_| no_navigator(topic(&ns, "odom")))?;
        Ok(probe)
    }

    fn left(&self) -> Duration {
        self.deadline.saturating_duration_since(Instant::now())
    }

    fn publish(&self, z: &State) -> Result<(), RosError> {
        self.odom
            .publish(odom(&self.args.frame, z))
            .map_err(RosError::dds("odom"))
    }

    fn send_goal(&self, goal: &State) -> Result<(), RosError> {
        self.goal
            .publish(PoseStamped {
                header: Header::new(RosClock::wall().stamp(), self.args.frame.clone()),
                pose: Pose::planar(goal.x, goal.y, goal.z),
            })
            .map_err(RosError::dds("goal_pose"))
    }

    /// Odometry at `pose`, the goal, and odometry at 50 Hz until the navigator drives.
    async fn start_navigating(&self, pose: &State, goal: &State) -> Result<(), RosError> {
        self.publish(pose)?;
        self.send_goal(goal)?;
        let mut states = std::pin::pin!(self.states.async_stream());
        loop {
            if Instant::now() > self.deadline {
                return Err(RosError::NoAnswer(
                    "the navigator did not start navigating in time".into(),
                ));
            }
            self.publish(pose)?;
            let Ok(Some(Ok((s, _)))) =
                tokio::time::timeout(Duration::from_millis(20), states.next()).await
            else {
                continue;
            };
            if s.data == "navigating" {
                return Ok(());
            }
            if s.data.starts_with("refused") || s.data == "succeeded" {
                return Err(RosError::setting(
                    "--goal",
                    show_pose(goal),
                    format!(
                        "navigator state '{}': choose another --pose or --goal",
                        s.data
                    ),
                ));
            }
        }
    }

    /// `--samples` latencies (ms), alternating between the two poses, each to the next
    /// command, with random pauses around `--period-ms`; and how many got no command within
    /// [`ODOM_WAIT`].
    async fn measure(&self, poses: [State; 2]) -> Result<(Vec<f64>, usize), RosError> {
        let mut cmds = std::pin::pin!(self.cmds.async_stream());
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut lat = Vec::with_capacity(self.args.samples);
        let mut lost = 0;
        for k in 0..self.args.samples {
            let z = poses[k % 2];
            // The pause comes first: the navigator answers odometry at most every 15 ms (at
            // 50 Hz), and the odometry of the start went out just now.
            let pause = self.args.period_ms * rng.random_range(0.6..1.4);
            tokio::time::sleep(Duration::from_secs_f64(pause * 1e-3)).await;
            // Drop what came before.
            while let Ok(Some(_)) = tokio::time::timeout(Duration::ZERO, cmds.next()).await {}
            let t0 = Instant::now();
            self.publish(&z)?;
            let got = tokio::time::timeout(ODOM_WAIT, async {
                while let Some(m) = cmds.next().await {
                    if m.is_ok() {
                        return true;
                    }
                }
                false
            })
            .await;
            match got {
                Ok(true) => lat.push(t0.elapsed().as_secs_f64() * 1e3),
                _ => lost += 1,
            }
        }
        Ok((lat, lost))
    }

    /// The steady command at pose A for goal G and for goal G', which must differ.
    async fn warm_up_goals(
        &self,
        pose: &State,
        g: &State,
        g_b: &State,
    ) -> Result<([f64; 2], [f64; 2]), RosError> {
        let publish = |z: &State| self.publish(z);
        let mut cmds = std::pin::pin!(self.cmds.async_stream());
        let cmd_a = learn(&publish, &mut cmds, *pose).await?;
        self.send_goal(g_b)?;
        let cmd_b = learn(&publish, &mut cmds, *pose).await?;
        self.send_goal(g)?;
        let cmd_a2 = learn(&publish, &mut cmds, *pose).await?;
        if !close(&cmd_a, &cmd_a2) {
            return Err(RosError::setting(
                "--goal",
                show_pose(g),
                format!("the command for this goal at pose A is not steady ({cmd_a:?}, then {cmd_a2:?}): choose a --pose away from saddles"),
            ));
        }
        if same_direction(&cmd_a, &cmd_b) {
            return Err(RosError::setting(
                "--turn",
                self.args.turn,
                format!("the commands for the two goals have one direction ({cmd_a:?}, {cmd_b:?}): raise --turn"),
            ));
        }
        Ok((cmd_a, cmd_b))
    }

    /// `--samples` goal-to-motion latencies (ms), alternating between the two goals (each
    /// recognised by its command's direction, [`same_direction`]), with
    /// odometry at `pose` every 20 ms throughout and random pauses around `--period-ms`
    /// after each command; and how many got no command within [`GOAL_WAIT`].
    async fn measure_goals(
        &self,
        pose: &State,
        goals: [(State, [f64; 2]); 2],
    ) -> Result<(Vec<f64>, usize), RosError> {
        let mut cmds = std::pin::pin!(self.cmds.async_stream());
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut lat = Vec::with_capacity(self.args.samples);
        let mut lost = 0;
        let mut next_odom = Instant::now();
        for k in 0..self.args.samples {
            let (g, want) = goals[k % 2];
            while let Ok(Some(_)) = tokio::time::timeout(Duration::ZERO, cmds.next()).await {}
            let t0 = Instant::now();
            self.send_goal(&g)?;
            let mut got = None;
            while t0.elapsed() < GOAL_WAIT {
                if Instant::now() >= next_odom {
                    self.publish(pose)?;
                    next_odom += Duration::from_millis(20);
                }
                let wait = next_odom.saturating_duration_since(Instant::now());
                if let Ok(Some(Ok((m, _)))) = tokio::time::timeout(wait, cmds.next()).await {
                    if same_direction(&[m.linear.x, m.angular.z], &want) {
                        got = Some(t0.elapsed());
                        break;
                    }
                }
            }
            match got {
                Some(d) => lat.push(d.as_secs_f64() * 1e3),
                None => lost += 1,
            }
            let pause =
                Duration::from_secs_f64(self.args.period_ms * rng.random_range(0.6..1.4) * 1e-3);
            let until = Instant::now() + pause;
            while Instant::now() < until {
                if Instant::now() >= next_odom {
                    self.publish(pose)?;
                    next_odom += Duration::from_millis(20);
                }
                tokio::time::sleep(
                    next_odom
                        .min(until)
                        .saturating_duration_since(Instant::now()),
                )
                .await;
            }
        }
        Ok((lat, lost))
    }
}
