//! `navfield watch`: follow a navigation over DDS, print progress, record the driven path.

use super::msg::builtin_interfaces::TimeExt;
use super::msg::nav_msgs::Odometry;
use super::msg::std_msgs::{Bool, Float64, String as RosString};
use super::{best_effort, latched, private_topic, relative_name, reliable, RosError};
use crate::sim::simulate::Sample;
use crate::State;
use futures::StreamExt;
use serde::Serialize;
use std::time::{Duration, Instant};

/// Arguments of `navfield watch`.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct WatchArgs {
    /// Namespace of the navigator and the simulated robot.
    #[cfg_attr(feature = "cli", arg(long, default_value = ""))]
    pub namespace: String,
    /// Name of the navigator node (for `~/state`, `~/potential`).
    #[cfg_attr(feature = "cli", arg(long, default_value = "navigator"))]
    pub navigator: String,
    /// Name of the simulated robot (for `~/collision`).
    #[cfg_attr(feature = "cli", arg(long, default_value = "sim_robot"))]
    pub sim_robot: String,
    /// Goal x,y,theta, for the distance shown.
    #[cfg_attr(feature = "cli", arg(long, value_parser = crate::parse_pose, allow_hyphen_values = true))]
    pub goal: Option<State>,
    /// Wall-clock limit, s.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 300.0))]
    pub timeout: f64,
    /// Seconds between progress lines on stderr (0: none).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 1.0))]
    pub progress: f64,
}

/// How a watched navigation ended.
#[derive(Debug, Clone, Serialize)]
pub struct WatchResult {
    /// Whether the navigator reported `succeeded`.
    pub succeeded: bool,
    /// Whether the simulated robot reported contact.
    pub collided: bool,
    /// The navigator's last `~/state`.
    pub final_state: String,
    /// Every `~/state` seen, in order.
    pub states: Vec<String>,
    /// Odometry time from the first motion to success, s.
    pub time_to_goal_s: Option<f64>,
    /// The last odometry pose (x, y, θ).
    pub final_pose: Option<[f64; 3]>,
    /// Odometry messages received.
    pub odom_messages: usize,
    /// Wall time watched, s.
    pub wall_s: f64,
    /// The driven path (odometry), for plots.
    #[serde(skip)]
    pub path: Vec<Sample>,
}

/// Watches until the navigator reports success, a collision or refusal happens, or the timeout.
pub async fn run(a: WatchArgs) -> Result<WatchResult, RosError> {
    let ns = super::namespace(&a.namespace)?;
    let context = super::context()?;
    let mut node = super::tool_node(&context, &ns, &format!("watch_{}", std::process::id()))?;
    let odom =
        super::subscription::<Odometry>(&mut node, &relative_name(&ns, "odom")?, best_effort(50))?;
    let state = super::subscription::<RosString>(
        &mut node,
        &private_topic(&ns, &a.navigator, "state"),
        latched(),
    )?;
    let potential = super::subscription::<Float64>(
        &mut node,
        &private_topic(&ns, &a.navigator, "potential"),
        reliable(10),
    )?;
    let collision = super::subscription::<Bool>(
        &mut node,
        &private_topic(&ns, &a.sim_robot, "collision"),
        latched(),
    )?;
    let spinner = node.spinner().map_err(RosError::dds("spinner"))?;
    tokio::spawn(spinner.spin());

    let start = Instant::now();
    let mut w = Watch::new(&a);
    let mut odom_s = Box::pin(odom.async_stream());
    let mut state_s = Box::pin(state.async_stream());
    let mut pot_s = Box::pin(potential.async_stream());
    let mut coll_s = Box::pin(collision.async_stream());
    let deadline = tokio::time::sleep(Duration::from_secs_f64(a.timeout));
    tokio::pin!(deadline);
    let shutdown = super::shutdown_signal();
    tokio::pin!(shutdown);
    loop {
        let done = tokio::select! {
            _ = &mut deadline => {
                let last = w.r.states.last().cloned().unwrap_or_default();
                w.r.final_state = format!("timeout after {} s (last state: {last})", a.timeout);
                true
            }
            _ = &mut shutdown => { w.r.final_state = "interrupted".into(); true }
            Some(Ok((o, _))) = odom_s.next() => { w.on_odom(&o); false }
            Some(Ok((s, _))) = state_s.next() => w.on_state(s.data),
            Some(Ok((p, _))) = pot_s.next() => { w.v_now = p.data; false }
            Some(Ok((c, _))) = coll_s.next() => w.on_collision(c.data),
        };
        if done {
            break;
        }
    }
    w.r.wall_s = start.elapsed().as_secs_f64();
    Ok(w.r)
}

/// What the watcher has seen so far; one method per message.
struct Watch {
    r: WatchResult,
    goal: Option<State>,
    progress: f64,
    v_now: f64,
    t_first_motion: Option<f64>,
    last_print: Instant,
    navigating: bool,
}

impl Watch {
    fn new(a: &WatchArgs) -> Self {
        Watch {
            r: WatchResult {
                succeeded: false,
                collided: false,
                final_state: String::new(),
                states: Vec::new(),
                time_to_goal_s: None,
                final_pose: None,
                odom_messages: 0,
                wall_s: 0.0,
                path: Vec::new(),
            },
            goal: a.goal,
            progress: a.progress,
            v_now: f64::NAN,
            t_first_motion: None,
            last_print: Instant::now(),
            navigating: false,
        }
    }

    /// Odometry: the path (while navigating), the first motion, and a progress line.
    fn on_odom(&mut self, o: &Odometry) {
        let (p, tw) = (&o.pose.pose, &o.twist.twist);
        let t = o.header.stamp.as_secs_f64();
        let (x, y, th) = (p.position.x, p.position.y, p.orientation.yaw());
        let moving = tw.linear.x.abs() + tw.angular.z.abs() > 0.0;
        if moving && self.t_first_motion.is_none() && self.navigating {
            self.t_first_motion = Some(t);
        }
        let r = &mut self.r;
        r.odom_messages += 1;
        r.final_pose = Some([x, y, th]);
        if self.navigating || r.path.is_empty() {
            r.path.push(Sample {
                t,
                x,
                y,
                theta: th,
                u1: tw.linear.x,
                u2: tw.angular.z,
                v_tilde: self.v_now,
                theta_d: 0.0,
                step: 1,
                scale: 1.0,
                manoeuvre: false,
            });
        }
        if self.progress > 0.0 && self.last_print.elapsed().as_secs_f64() >= self.progress {
            self.last_print = Instant::now();
            let d = self.goal.map(|g| (x - g.x).hypot(y - g.y));
            eprintln!(
                "t={:7.2}s  state={:<16} pose=({:6.3}, {:6.3}, {:6.3})  distance={}  V={:.3e}",
                t,
                r.states.last().map(String::as_str).unwrap_or("?"),
                x,
                y,
                th,
                d.map_or("?".into(), |d| format!("{d:.3} m")),
                self.v_now
            );
        }
    }

    /// A navigator state; whether the watch is over (success, or a refusal after driving).
    fn on_state(&mut self, s: String) -> bool {
        let r = &mut self.r;
        if r.states.last() != Some(&s) {
            eprintln!("state: {s}");
            r.states.push(s.clone());
        }
        self.navigating |= matches!(
            s.as_str(),
            "navigating" | "escaping_saddle" | "escaping_stall"
        );
        if s == "succeeded" && self.navigating {
            r.succeeded = true;
            r.time_to_goal_s = match (self.t_first_motion, r.path.last()) {
                (Some(t0), Some(last)) => Some(last.t - t0),
                _ => None,
            };
            r.final_state = s;
            return true;
        }
        if s.starts_with("refused") && self.navigating {
            r.final_state = s;
            return true;
        }
        false
    }

    /// The sim robot's collision flag; whether the watch is over.
    fn on_collision(&mut self, collided: bool) -> bool {
        if collided {
            self.r.collided = true;
            self.r.final_state = "collision".into();
            eprintln!("collision reported by the simulated robot");
        }
        collided
    }
}
