//! The floor under the fleet's late-cycle figure: one 50 Hz tokio interval that does nothing,
//! timed like a navigator's control cycles (late = started more than 20 % of the period after
//! its deadline, or skipped). On a machine shared with other work this shows how late the
//! operating system alone wakes a periodic task.
//!
//! ```sh
//! cargo run --release --example timer_floor -- [SECONDS] [HZ]
//! ```

use navfield::ros::LoopStats;
use std::time::Duration;
use tokio::time::{interval, Instant, MissedTickBehavior};

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> Result<(), String> {
    let arg = |k: usize, default: f64| -> Result<f64, String> {
        match std::env::args().nth(k) {
            None => Ok(default),
            Some(s) => s
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v > 0.0)
                .ok_or_else(|| format!("argument {k} = '{s}': expected a number > 0")),
        }
    };
    let seconds = arg(1, 30.0)?;
    let hz = arg(2, 50.0)?;
    let period = 1.0 / hz;
    let stats = LoopStats::new(Duration::from_secs_f64(0.2 * period));
    let mut tick = interval(Duration::from_secs_f64(period));
    tick.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let end = Instant::now() + Duration::from_secs_f64(seconds);
    let mut last: Option<Instant> = None;
    while Instant::now() < end {
        let d = tick.tick().await;
        let missed = last.map_or(0, |l| {
            ((d - l).as_secs_f64() / period).round().max(1.0) as u64 - 1
        });
        last = Some(d);
        stats.record(Instant::now().saturating_duration_since(d), missed);
    }
    let s = stats.snapshot();
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "{{\"hz\":{hz},\"seconds\":{seconds},\"cycles\":{},\"late\":{},\"late_percent\":{:.3},\"missed\":{},\"lateness_median_ms\":{:.1},\"lateness_p99_ms\":{:.1},\"lateness_max_ms\":{:.2},\"loadavg_end\":\"{}\"}}",
        s.cycles,
        s.late,
        100.0 * s.late as f64 / s.cycles.max(1) as f64,
        s.missed,
        s.quantile(0.5).as_secs_f64() * 1e3,
        s.quantile(0.99).as_secs_f64() * 1e3,
        s.max_lateness.as_secs_f64() * 1e3,
        load.trim()
    );
    Ok(())
}
