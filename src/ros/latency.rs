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
    /// Frame of odometry and goal (the navigator's `world_frame`).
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
    let ns = super::namespace(&a.namespace)?;
    let context = super::context()?;
    let mut node = super::tool_node(
        &context,
        &ns,
        &format!("latency_probe_{}", std::process::id()),
    )?;
    let spinner = node.spinner().map_err(RosError::dds("spinner"))?;
    tokio::spawn(spinner.spin());
    let odom_pub =
        super::publisher::<Odometry>(&mut node, &relative_name(&ns, "odom")?, reliable(10))?;
    let goal_pub =
        super::publisher::<PoseStamped>(&mut node, &relative_name(&ns, "goal_pose")?, reliable(5))?;
    let cmd_sub =
        super::subscription::<Twist>(&mut node, &relative_name(&ns, "cmd_vel")?, reliable(10))?;
    let state_sub = super::subscription::<RosString>(
        &mut node,
        &private_topic(&ns, &a.navigator, "state"),
        latched(),
    )?;
    let mut cmds = std::pin::pin!(cmd_sub.async_stream());
    let mut states = std::pin::pin!(state_sub.async_stream());
    let deadline = Instant::now() + Duration::from_secs_f64(a.timeout);
    let left = || deadline.saturating_duration_since(Instant::now());

    tokio::time::timeout(left(), goal_pub.wait_for_subscription(&node))
        .await
        .map_err(|_| no_navigator(topic(&ns, "goal_pose")))?;
    tokio::time::timeout(left(), odom_pub.wait_for_subscription(&node))
        .await
        .map_err(|_| no_navigator(topic(&ns, "odom")))?;
    let a_pose = pose;
    let b_pose = State::new(pose.x, pose.y, pose.z + a.turn);
    let publish = |z: &State| {
        odom_pub
            .publish(odom(&a.frame, z))
            .map_err(RosError::dds("odom"))
    };
    publish(&a_pose)?;
    goal_pub
        .publish(PoseStamped {
            header: Header::new(RosClock::wall().stamp(), a.frame.clone()),
            pose: Pose::planar(goal.x, goal.y, goal.z),
        })
        .map_err(RosError::dds("goal_pose"))?;
    // Until the navigator drives: odometry at 50 Hz keeps it fresh.
    loop {
        if Instant::now() > deadline {
            return Err(RosError::NoAnswer(
                "the navigator did not start navigating in time".into(),
            ));
        }
        publish(&a_pose)?;
        if let Ok(Some(Ok((s, _)))) =
            tokio::time::timeout(Duration::from_millis(20), states.next()).await
        {
            if s.data == "navigating" {
                break;
            }
            if s.data.starts_with("refused") || s.data == "succeeded" {
                return Err(RosError::setting(
                    "--goal",
                    show_pose(&goal),
                    format!(
                        "navigator state '{}': choose another --pose or --goal",
                        s.data
                    ),
                ));
            }
        }
    }
    // Warm-up: the command at each pose, once it is steady.
    let cmd_a = learn(&publish, &mut cmds, a_pose).await?;
    let cmd_b = learn(&publish, &mut cmds, b_pose).await?;
    let cmd_a2 = learn(&publish, &mut cmds, a_pose).await?;
    if !close(&cmd_a, &cmd_a2) {
        return Err(RosError::setting(
            "--pose",
            show_pose(&pose),
            format!("the command at pose A is not steady ({cmd_a:?}, then {cmd_a2:?}): choose a --pose away from saddles"),
        ));
    }
    if close(&cmd_a, &cmd_b) || (cmd_a[0] - cmd_b[0]).abs().max((cmd_a[1] - cmd_b[1]).abs()) < 1e-6
    {
        return Err(RosError::setting(
            "--turn",
            a.turn,
            format!("the commands at A and B are equal ({cmd_a:?}): raise --turn"),
        ));
    }

    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut lat = Vec::with_capacity(a.samples);
    let mut lost = 0;
    for k in 0..a.samples {
        let (z, want) = if k % 2 == 0 {
            (b_pose, cmd_b)
        } else {
            (a_pose, cmd_a)
        };
        // Drop what came before.
        while let Ok(Some(_)) = tokio::time::timeout(Duration::ZERO, cmds.next()).await {}
        let t0 = Instant::now();
        publish(&z)?;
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
        let pause = a.period_ms * rng.random_range(0.6..1.4);
        tokio::time::sleep(Duration::from_secs_f64(pause * 1e-3)).await;
    }
    // Leave the navigator idle.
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
