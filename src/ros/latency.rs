//! `navfield latency`: odometry in, `cmd_vel` out, through DDS, timed from outside the navigator.
//!
//! The probe stands in for the robot of a running navigator: it sends a goal, then publishes
//! odometry alternately at two poses A and B whose commands differ, and for each sample
//! measures the time from publishing the pose to receiving the first `cmd_vel` equal to that
//! pose's command (learned in a warm-up). So the figure is what a robot sees: DDS both ways
//! plus however the navigator schedules its work (with `control_trigger: timer`, the wait for
//! its next tick; by default the command is computed when the odometry arrives).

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
    /// Heading of pose B minus that of A, rad.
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
    /// Samples sent.
    pub samples: usize,
    /// Samples with no matching `cmd_vel` within 0.5 s.
    pub lost: usize,
    /// Median odometry -> cmd_vel latency, ms.
    pub median_ms: f64,
    /// 90th percentile, ms.
    pub p90_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
    /// Largest, ms.
    pub max_ms: f64,
    /// Smallest, ms.
    pub min_ms: f64,
    /// The command (v, ω) at pose A.
    pub cmd_a: [f64; 2],
    /// The command (v, ω) at pose B.
    pub cmd_b: [f64; 2],
}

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
    let b_pose = State::new(pose.x, pose.y, pose.z + a.turn);
    let (cmd_a, cmd_b) = probe.warm_up(&pose, &b_pose).await?;
    let (mut lat, lost) = probe.measure([(b_pose, cmd_b), (pose, cmd_a)]).await?;
    lat.sort_by(f64::total_cmp);
    Ok(LatencyReport {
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

    /// Odometry at `pose`, the goal, and odometry at 50 Hz until the navigator drives.
    async fn start_navigating(&self, pose: &State, goal: &State) -> Result<(), RosError> {
        self.publish(pose)?;
        self.goal
            .publish(PoseStamped {
                header: Header::new(RosClock::wall().stamp(), self.args.frame.clone()),
                pose: Pose::planar(goal.x, goal.y, goal.z),
            })
            .map_err(RosError::dds("goal_pose"))?;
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

    /// The steady command at A and at B, which must differ.
    async fn warm_up(&self, a: &State, b: &State) -> Result<([f64; 2], [f64; 2]), RosError> {
        let publish = |z: &State| self.publish(z);
        let mut cmds = std::pin::pin!(self.cmds.async_stream());
        let cmd_a = learn(&publish, &mut cmds, *a).await?;
        let cmd_b = learn(&publish, &mut cmds, *b).await?;
        let cmd_a2 = learn(&publish, &mut cmds, *a).await?;
        if !close(&cmd_a, &cmd_a2) {
            return Err(RosError::setting(
                "--pose",
                show_pose(a),
                format!("the command at pose A is not steady ({cmd_a:?}, then {cmd_a2:?}): choose a --pose away from saddles"),
            ));
        }
        let differ = (cmd_a[0] - cmd_b[0]).abs().max((cmd_a[1] - cmd_b[1]).abs());
        if close(&cmd_a, &cmd_b) || differ < 1e-6 {
            return Err(RosError::setting(
                "--turn",
                self.args.turn,
                format!("the commands at A and B are equal ({cmd_a:?}): raise --turn"),
            ));
        }
        Ok((cmd_a, cmd_b))
    }

    /// `--samples` latencies (ms), alternating between the two poses and their commands,
    /// with random pauses around `--period-ms`; and how many got no command within 0.5 s.
    async fn measure(&self, poses: [(State, [f64; 2]); 2]) -> Result<(Vec<f64>, usize), RosError> {
        let mut cmds = std::pin::pin!(self.cmds.async_stream());
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut lat = Vec::with_capacity(self.args.samples);
        let mut lost = 0;
        for k in 0..self.args.samples {
            let (z, want) = poses[k % 2];
            // Drop what came before.
            while let Ok(Some(_)) = tokio::time::timeout(Duration::ZERO, cmds.next()).await {}
            let t0 = Instant::now();
            self.publish(&z)?;
            let got = tokio::time::timeout(Duration::from_millis(500), async {
                while let Some(m) = cmds.next().await {
                    if let Ok((m, _)) = m {
                        if close(&[m.linear.x, m.angular.z], &want) {
                            return true;
                        }
                    }
                }
                false
            })
            .await;
            match got {
                Ok(true) => lat.push(t0.elapsed().as_secs_f64() * 1e3),
                _ => lost += 1,
            }
            let pause = self.args.period_ms * rng.random_range(0.6..1.4);
            tokio::time::sleep(Duration::from_secs_f64(pause * 1e-3)).await;
        }
        Ok((lat, lost))
    }
}
