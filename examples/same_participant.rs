//! Does a sample reach a reader of the same DDS participant? With localhost-only discovery
//! (`ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`), rustdds 0.15.1 matched the two endpoints but
//! sent nothing: the reader proxy of its own participant has only a loopback locator, which
//! it used only for peers it had observed on loopback, and it never observes itself
//! (fixed by `patches/rustdds/0003-own-participant-is-same-host.patch`: all three modes receive).
//!
//! ```sh
//! ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=60 \
//!     cargo run --release --example same_participant -- [one|two|apart]
//! ```
//! `one`: writer and reader in one node; `two`: in two nodes of one context; `apart`: in two
//! contexts (two participants) of one process. Prints what the reader got within 5 s.

use futures::StreamExt;
use navfield::ros::msg::std_msgs::String as RosString;
use navfield::ros::{best_effort, context, publisher, relative_name, reliable, subscription};
use ros2_client::{NodeName, NodeOptions};
use std::time::Duration;

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mode = std::env::args().nth(1).unwrap_or_else(|| "one".into());
    if !["one", "two", "apart"].contains(&mode.as_str()) {
        return Err(format!("mode '{mode}': expected one, two or apart").into());
    }
    let opts = || {
        NodeOptions::new()
            .enable_rosout(false)
            .start_parameter_services(false)
    };
    let node = |ctx: &ros2_client::Context, name: &str| {
        ctx.new_node(NodeName::new("/", name).expect("valid name"), opts())
    };
    let ctx_a = context()?;
    let ctx_b = if mode == "apart" {
        context()?
    } else {
        ctx_a.clone()
    };
    let mut a = node(&ctx_a, "writer")?;
    let mut b = if mode == "one" {
        None
    } else {
        Some(node(&ctx_b, "reader")?)
    };
    let name = relative_name("/", "same_participant_probe")?;
    let p = publisher::<RosString>(&mut a, &name, reliable(5))?;
    let s = subscription::<RosString>(b.as_mut().unwrap_or(&mut a), &name, best_effort(5))?;
    tokio::spawn(async move {
        for k in 0..50 {
            let _ = p.publish(RosString {
                data: format!("sample {k}"),
            });
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    });
    let mut st = std::pin::pin!(s.async_stream());
    match tokio::time::timeout(Duration::from_secs(5), st.next()).await {
        Ok(Some(Ok((m, _)))) => println!("{mode}: received '{}'", m.data),
        Ok(other) => println!("{mode}: stream ended: {:?}", other.map(|r| r.map(|_| ()))),
        Err(_) => println!("{mode}: nothing received in 5 s"),
    }
    Ok(())
}
