//! `navfield goal`: publish one goal pose and return once a subscriber has it.

use super::msg::geometry_msgs::{Pose, PoseStamped};
use super::msg::std_msgs::Header;
use super::{relative_name, reliable, RosClock, RosError};
use std::time::Duration;

/// Arguments of `navfield goal`.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct GoalArgs {
    /// Goal x, m.
    #[cfg_attr(feature = "cli", arg(allow_hyphen_values = true))]
    pub x: f64,
    /// Goal y, m.
    #[cfg_attr(feature = "cli", arg(allow_hyphen_values = true))]
    pub y: f64,
    /// Goal heading, rad.
    #[cfg_attr(feature = "cli", arg(allow_hyphen_values = true))]
    pub theta: f64,
    /// header.frame_id of the goal.
    #[cfg_attr(feature = "cli", arg(long, default_value = "odom"))]
    pub frame: String,
    /// Namespace of the navigator's goal_pose.
    #[cfg_attr(feature = "cli", arg(long, default_value = ""))]
    pub namespace: String,
    /// Seconds to wait for a subscriber.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = 10.0))]
    pub timeout: f64,
}

/// Publishes the goal on `<ns>/goal_pose`, as `ros2 topic pub --once` does.
pub async fn run(a: GoalArgs) -> Result<(), RosError> {
    for (name, v) in [("x", a.x), ("y", a.y), ("theta", a.theta)] {
        if !v.is_finite() {
            return Err(RosError::setting(name, v, "not a finite number"));
        }
    }
    let ns = super::namespace(&a.namespace)?;
    let context = super::context()?;
    let name = format!("goal_{}", std::process::id());
    let mut node = super::tool_node(&context, &ns, &name)?;
    let topic = relative_name(&ns, "goal_pose")?;
    let publisher = super::publisher::<PoseStamped>(&mut node, &topic, reliable(5))?;
    let spinner = node.spinner().map_err(RosError::dds("spinner"))?;
    tokio::spawn(spinner.spin());
    let full = if ns == "/" {
        "/goal_pose".to_string()
    } else {
        format!("{ns}/goal_pose")
    };
    tokio::time::timeout(
        Duration::from_secs_f64(a.timeout),
        publisher.wait_for_subscription(&node),
    )
    .await
    .map_err(|_| {
        RosError::NoAnswer(format!(
            "no subscriber on {full} after {} s (is the navigator running on this ROS_DOMAIN_ID?)",
            a.timeout
        ))
    })?;
    let msg = PoseStamped {
        header: Header::new(RosClock::wall().stamp(), a.frame.clone()),
        pose: Pose::planar(a.x, a.y, a.theta),
    };
    publisher
        .async_publish(msg)
        .await
        .map_err(RosError::dds(format!("publish on {full}")))?;
    // Reliable delivery needs the writer alive until the reader has acknowledged.
    tokio::time::sleep(Duration::from_millis(500)).await;
    println!(
        "goal ({}, {}, {}) in '{}' sent on {full}",
        a.x, a.y, a.theta, a.frame
    );
    Ok(())
}
