//! What a base can follow: per-axis speed and acceleration limits on the commands (v, ω).
//!
//! The unicycle is driftless, so scaling a command by one positive factor changes only the
//! speed along the law's path, not the path (the retiming of [`crate::sampled`]). The limits are
//! kept that way: the sampled controller lowers its retiming factor until |v| and |ω| are within
//! the speed limits and their change from the last command within the acceleration limits.
//! Where no factor keeps every limit (the law's direction turned too far between samples), the
//! path and the free space win, and the sample is counted.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// Per-axis limits of the commands (v, ω); 0 means none on that axis.
///
/// The default acceleration limits are those of Nav2's default configuration (nav2_bringup's
/// `nav2_params.yaml`: the velocity smoother's `max_accel` [2.5, 0.0, 3.2] and DWB's
/// `acc_lim_x` 2.5, `acc_lim_theta` 3.2), a typical indoor differential-drive base. The
/// default speeds have no per-axis limit: k_L of eq 51 bounds ‖(v, ω)‖.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Limits {
    /// Largest |v|, m/s (0: none).
    pub max_linear_speed: f64,
    /// Largest |ω|, rad/s (0: none).
    pub max_angular_speed: f64,
    /// Largest |Δv| per second between commands, m/s² (0: none).
    pub max_linear_accel: f64,
    /// Largest |Δω| per second between commands, rad/s² (0: none).
    pub max_angular_accel: f64,
    /// How long the base goes on moving by a command after the next one is sent (its command
    /// latency plus its actuator time constant), s.
    pub base_response_time: f64,
    /// Room kept free around the pose along every held arc and the arc on which the base
    /// then stops, m: what the odometry may be off by (0 for the paper's robot, whose pose
    /// is exact).
    pub pose_margin: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_linear_speed: 0.0,
            max_angular_speed: 0.0,
            max_linear_accel: 2.5,
            max_angular_accel: 3.2,
            base_response_time: 0.0,
            pose_margin: 0.0,
        }
    }
}

/// Slack for rounding when a limit is compared.
const SLACK: f64 = 1e-12;

impl Limits {
    /// No limit on any axis (the paper's robot).
    pub const NONE: Limits = Limits {
        max_linear_speed: 0.0,
        max_angular_speed: 0.0,
        max_linear_accel: 0.0,
        max_angular_accel: 0.0,
        base_response_time: 0.0,
        pose_margin: 0.0,
    };

    /// The speed limits (v, ω); 0 for none.
    pub fn speed(&self) -> [f64; 2] {
        [self.max_linear_speed, self.max_angular_speed]
    }

    /// The acceleration limits (v, ω); 0 for none.
    pub fn accel(&self) -> [f64; 2] {
        [self.max_linear_accel, self.max_angular_accel]
    }

    /// The largest speed on each axis under the norm bound `k_l` (eq 51) and the speed limits.
    pub fn top_speed(&self, k_l: f64) -> [f64; 2] {
        self.speed().map(|l| if l > 0.0 { l.min(k_l) } else { k_l })
    }

    /// Whether any limit is set.
    pub fn any(&self) -> bool {
        self.speed().iter().chain(&self.accel()).any(|&l| l > 0.0)
    }

    /// By how much `u`, sent after `last` with `h` s between them, exceeds its worst limit
    /// (≤ 0: within every limit), in the units of the axis.
    pub fn excess(&self, u: &Vector2<f64>, last: &Vector2<f64>, h: f64) -> f64 {
        self.constraints(u, &Vector2::zeros(), last, h)
            .map(|(_, c, d)| c.abs() - d)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Whether `u`, sent `h` s after `last`, keeps every limit.
    pub fn kept(&self, u: &Vector2<f64>, last: &Vector2<f64>, h: f64) -> bool {
        self.excess(u, last, h) <= SLACK
    }

    /// The constraints |x·f + c| ≤ d on the command x·`feedback` + `ff` sent `h` s after
    /// `last`, as (f, c, d): the speed limits, then (`accel`) the acceleration limits.
    fn constraints(
        &self,
        ff: &Vector2<f64>,
        feedback: &Vector2<f64>,
        last: &Vector2<f64>,
        h: f64,
    ) -> impl Iterator<Item = (f64, f64, f64)> {
        let (speed, accel) = (self.speed(), self.accel());
        let (ff, feedback, last) = (*ff, *feedback, *last);
        let speeds = (0..2)
            .filter(move |&i| speed[i] > 0.0)
            .map(move |i| (feedback[i], ff[i], speed[i]));
        let accels = (0..2)
            .filter(move |&i| accel[i] > 0.0)
            .map(move |i| (feedback[i], ff[i] - last[i], accel[i] * h));
        speeds.chain(accels)
    }

    /// How long the robot goes on along the arc of `u` after the command that is to stop it,
    /// s: the base's response time, then braking at the acceleration limits with both axes
    /// slowed in proportion (so it stops on that arc), which covers the arc of half the
    /// braking time. 0 for the paper's robot.
    pub fn stopping_time(&self, u: &Vector2<f64>) -> f64 {
        let a = self.accel();
        let braking = (0..2)
            .filter(|&i| a[i] > 0.0)
            .map(|i| u[i].abs() / a[i])
            .fold(0.0, f64::max);
        self.base_response_time + 0.5 * braking
    }

    /// The retiming of eq 54's command x·`feedback` + `ff` (the feed-forward keeps its own
    /// time): the largest s' ≤ `s` whose command keeps every limit after `last`, `h` s
    /// earlier, and true. If there is none: the s' that exceeds the acceleration limits least
    /// among those that keep the speed limits (which s' = 0 does unless `ff` alone breaks
    /// them), and false.
    pub fn retime(
        &self,
        feedback: &Vector2<f64>,
        ff: &Vector2<f64>,
        last: &Vector2<f64>,
        s: f64,
        h: f64,
    ) -> (f64, bool) {
        let all: Vec<_> = self.constraints(ff, feedback, last, h).collect();
        let speeds = all.len() - self.accel().iter().filter(|&&a| a > 0.0).count();
        let excess = |cons: &[(f64, f64, f64)], x: f64| {
            cons.iter()
                .map(|(f, c, d)| (f * x + c).abs() - d)
                .fold(f64::NEG_INFINITY, f64::max)
        };
        if let Some(x) = largest_within(&all, s, |x| excess(&all, x)) {
            return (x, true);
        }
        // The speed limits alone, then the least excess of the acceleration limits below them.
        let top = largest_within(&all[..speeds], s, |x| excess(&all[..speeds], x)).unwrap_or(0.0);
        let accels = &all[speeds..];
        let best = interval_ends(accels, top)
            .min_by(|a, b| {
                excess(accels, *a)
                    .total_cmp(&excess(accels, *b))
                    .then(b.total_cmp(a))
            })
            .unwrap_or(top);
        (best, false)
    }
}

/// The largest x in [0, `s`] within every constraint |x·f + c| ≤ d of `cons` (`excess` their
/// worst excess at x), if there is one.
fn largest_within(cons: &[(f64, f64, f64)], s: f64, excess: impl Fn(f64) -> f64) -> Option<f64> {
    let (mut lo, mut hi) = (0.0, s);
    for &(f, c, d) in cons.iter().filter(|(f, _, _)| *f != 0.0) {
        let (a, b) = ((-d - c) / f, (d - c) / f);
        lo = f64::max(lo, a.min(b));
        hi = f64::min(hi, a.max(b));
    }
    (lo <= hi && excess(hi) <= SLACK).then_some(hi)
}

/// 0, `s`, and the ends of each constraint's interval of x within [0, `s`]: the worst excess
/// is convex in x, so its least value on [0, `s`] is at one of them.
fn interval_ends(cons: &[(f64, f64, f64)], s: f64) -> impl Iterator<Item = f64> + '_ {
    let ends = cons
        .iter()
        .filter(|(f, _, _)| *f != 0.0)
        .flat_map(move |&(f, c, d)| [((-d - c) / f).clamp(0.0, s), ((d - c) / f).clamp(0.0, s)]);
    [0.0, s].into_iter().chain(ends)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn retiming_keeps_speed_and_acceleration_with_one_factor() {
        let l = Limits {
            max_linear_speed: 0.22,
            max_angular_speed: 2.8,
            ..Limits::NONE
        };
        let f = Vector2::new(0.8, 0.6);
        let (s, ok) = l.retime(&f, &Vector2::zeros(), &Vector2::zeros(), 1.0, 0.05);
        assert!(ok);
        assert!((s - 0.22 / 0.8).abs() < 1e-12, "{s}");
        // The direction of (v, ω) is kept: the path is the law's.
        let u = f * s;
        assert!((u.y / u.x - 0.75).abs() < 1e-12);

        let l = Limits::default();
        let last = Vector2::new(0.2, 0.0);
        let (s, ok) = l.retime(&f, &Vector2::zeros(), &last, 1.0, 0.05);
        assert!(ok && l.kept(&(f * s), &last, 0.05), "{s}");
        // ω from 0 may change by 3.2·0.05 = 0.16: s = 0.16 / 0.6.
        assert!((s - 0.16 / 0.6).abs() < 1e-12, "{s}");
    }

    #[test]
    fn where_no_factor_keeps_the_limits_the_least_excess_is_taken() {
        let l = Limits::default();
        // The law reverses ω: no s ≥ 0 brings it within 0.16 of the last 0.8.
        let (f, last) = (Vector2::new(0.0, -0.8), Vector2::new(0.0, 0.8));
        let (s, ok) = l.retime(&f, &Vector2::zeros(), &last, 1.0, 0.05);
        assert!(!ok);
        assert_eq!(s, 0.0);
        assert!((l.excess(&(f * s), &last, 0.05) - (0.8 - 0.16)).abs() < 1e-12);
        // No limits: nothing changes.
        assert_eq!(
            Limits::NONE.retime(&f, &Vector2::zeros(), &last, 0.5, 0.05),
            (0.5, true)
        );
        assert!(!Limits::NONE.any() && Limits::default().any());
    }

    #[test]
    fn stopping_covers_the_response_time_and_half_the_braking_time() {
        let l = Limits {
            base_response_time: 0.15,
            ..Limits::default()
        };
        // 1 m/s at 2.5 m/s² brakes in 0.4 s, covering the arc of 0.2 s; 1 rad/s at 3.2 rad/s²
        // in less.
        assert!((l.stopping_time(&Vector2::new(1.0, 1.0)) - 0.35).abs() < 1e-12);
        assert_eq!(Limits::NONE.stopping_time(&Vector2::new(1.0, 1.0)), 0.0);
    }

    #[test]
    fn top_speed_is_the_tighter_of_k_l_and_the_axis_limit() {
        let l = Limits {
            max_linear_speed: 0.22,
            ..Limits::NONE
        };
        assert_eq!(l.top_speed(1.0), [0.22, 1.0]);
    }
}
