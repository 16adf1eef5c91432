//! A real base, without ROS: what it does with a command (latency, per-axis clamping,
//! acceleration limits, a first-order lag) and what its odometry reports (noise, drops).
//!
//! A [`RobotProfile`] names these (`config/robots/*.yaml`). The simulated robot node and the
//! offline loops (`navfield simulate|sweep --robot FILE`) run the same [`Base`] and
//! [`Odometry`]; the ideal profile (the default) is the paper's robot: every command at once,
//! exactly, and odometry without error.

use crate::control::Limits;
use crate::model::unicycle::arc;
use crate::params::{Param, ParamError, Parameters, Rule};
use crate::State;
use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};

/// A base and its odometry. The default is the ideal robot (`config/robots/ideal.yaml`): speeds
/// clamped at 2 m/s and 4 rad/s (above the navigator's k_L), every other field 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotProfile {
    /// Largest |v|, m/s (0: none). The base clamps each axis on its own.
    pub max_linear_speed: f64,
    /// Largest |ω|, rad/s (0: none).
    pub max_angular_speed: f64,
    /// Largest |dv/dt| of the wheels, m/s² (0: none).
    pub max_linear_accel: f64,
    /// Largest |dω/dt|, rad/s² (0: none).
    pub max_angular_accel: f64,
    /// Time constant of the first-order lag from the command to the wheel velocity, s.
    pub actuator_time_constant: f64,
    /// From publishing a command to the base acting on it, s.
    pub command_latency: f64,
    /// Standard deviation of the position error of each odometry message, m (per axis).
    pub odom_noise_xy: f64,
    /// Standard deviation of the heading error of each odometry message, rad.
    pub odom_noise_yaw: f64,
    /// Probability that an odometry message is lost, 0-1.
    pub odom_drop_rate: f64,
}

impl Default for RobotProfile {
    fn default() -> Self {
        RobotProfile {
            max_linear_speed: 2.0,
            max_angular_speed: 4.0,
            max_linear_accel: 0.0,
            max_angular_accel: 0.0,
            actuator_time_constant: 0.0,
            command_latency: 0.0,
            odom_noise_xy: 0.0,
            odom_noise_yaw: 0.0,
            odom_drop_rate: 0.0,
        }
    }
}

/// Why a robot profile was not taken.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ProfileError {
    /// The file could not be read.
    #[error("cannot read robot profile {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Not YAML, or an unknown key or a value of the wrong type.
    #[error("robot profile {}: {source}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The YAML error, with its line and column.
        source: serde_yaml::Error,
    },
    /// A value breaks its rule.
    #[error("robot profile {}: {source}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The value, named by its key.
        source: ParamError,
    },
}

impl Parameters for RobotProfile {
    fn params() -> Vec<Param<Self>> {
        use Rule::{NonNegative, Within};
        type P = RobotProfile;
        // A table: one parameter a line.
        #[rustfmt::skip]
        let params = vec![
            Param::new("max_linear_speed", NonNegative, false, "|v| limit of the base (m/s, 0: none); faster commands are clamped on this axis alone", |p: &P| &p.max_linear_speed, |p| &mut p.max_linear_speed),
            Param::new("max_angular_speed", NonNegative, false, "|ω| limit of the base (rad/s, 0: none); faster commands are clamped on this axis alone", |p: &P| &p.max_angular_speed, |p| &mut p.max_angular_speed),
            Param::new("max_linear_accel", NonNegative, false, "|dv/dt| limit of the wheels (m/s², 0: none)", |p: &P| &p.max_linear_accel, |p| &mut p.max_linear_accel),
            Param::new("max_angular_accel", NonNegative, false, "|dω/dt| limit of the wheels (rad/s², 0: none)", |p: &P| &p.max_angular_accel, |p| &mut p.max_angular_accel),
            Param::new("actuator_time_constant", NonNegative, false, "first-order lag from the command to the wheel velocity (s, 0: none)", |p: &P| &p.actuator_time_constant, |p| &mut p.actuator_time_constant),
            Param::new("command_latency", NonNegative, false, "from receiving a command to acting on it (s)", |p: &P| &p.command_latency, |p| &mut p.command_latency),
            Param::new("odom_noise_xy", NonNegative, false, "standard deviation of each odometry message's x and y (m)", |p: &P| &p.odom_noise_xy, |p| &mut p.odom_noise_xy),
            Param::new("odom_noise_yaw", NonNegative, false, "standard deviation of each odometry message's yaw (rad)", |p: &P| &p.odom_noise_yaw, |p| &mut p.odom_noise_yaw),
            Param::new("odom_drop_rate", Within(0.0, 1.0), false, "probability that an odometry message is not sent (0-1)", |p: &P| &p.odom_drop_rate, |p| &mut p.odom_drop_rate),
        ];
        params
    }
}

/// Standard deviations of the odometry's position noise that [`RobotProfile::limits`] keeps
/// free around the pose (the odometry is off by more in 0.3 % of messages per axis).
pub const POSE_MARGIN_SIGMAS: f64 = 3.0;

impl RobotProfile {
    /// Reads and validates a profile (`config/robots/*.yaml`).
    pub fn from_file(path: &Path) -> Result<Self, ProfileError> {
        let text = std::fs::read_to_string(path).map_err(|source| ProfileError::Read {
            path: path.into(),
            source,
        })?;
        let p: RobotProfile = if text.trim().is_empty() {
            RobotProfile::default()
        } else {
            serde_yaml::from_str(&text).map_err(|source| ProfileError::Parse {
                path: path.into(),
                source,
            })?
        };
        for param in Self::params() {
            param
                .check(&param.get(&p))
                .map_err(|source| ProfileError::Invalid {
                    path: path.into(),
                    source,
                })?;
        }
        Ok(p)
    }

    /// The limits the navigator keeps for this base: its speeds and accelerations, its
    /// response time (latency plus lag), and three standard deviations of its odometry's
    /// position noise as the room kept around the pose ([`POSE_MARGIN_SIGMAS`]).
    pub fn limits(&self) -> Limits {
        Limits {
            max_linear_speed: self.max_linear_speed,
            max_angular_speed: self.max_angular_speed,
            max_linear_accel: self.max_linear_accel,
            max_angular_accel: self.max_angular_accel,
            base_response_time: self.command_latency + self.actuator_time_constant,
            pose_margin: POSE_MARGIN_SIGMAS * self.odom_noise_xy,
        }
    }

    /// Whether the base follows commands at once and exactly, with exact odometry.
    pub fn is_ideal(&self) -> bool {
        *self == RobotProfile::default()
    }
}

/// The base's drive: commands after the latency, clamped per axis, followed through the
/// acceleration limits and the lag.
#[derive(Debug, Clone)]
pub struct Base {
    profile: RobotProfile,
    /// Commands not yet acted on: (time they take effect, command), oldest first.
    pending: VecDeque<(f64, Vector2<f64>)>,
    /// The command the drive follows (as sent; clamped when used).
    target: Vector2<f64>,
    /// The wheel velocity (v, ω).
    velocity: Vector2<f64>,
}

impl Base {
    /// A base at rest.
    pub fn new(profile: RobotProfile) -> Self {
        Base {
            profile,
            pending: VecDeque::new(),
            target: Vector2::zeros(),
            velocity: Vector2::zeros(),
        }
    }

    /// New limits and timing (the velocity and the pending commands are kept; the command
    /// in force is clamped to the new limits).
    pub fn set_profile(&mut self, profile: RobotProfile) {
        self.profile = profile;
    }

    fn clamp(&self, u: Vector2<f64>) -> Vector2<f64> {
        let lim = [
            self.profile.max_linear_speed,
            self.profile.max_angular_speed,
        ];
        Vector2::from_fn(|i, _| {
            if lim[i] > 0.0 {
                u[i].clamp(-lim[i], lim[i])
            } else {
                u[i]
            }
        })
    }

    /// A command sent at `t` (s); the base acts on it `command_latency` s later.
    pub fn command(&mut self, t: f64, u: Vector2<f64>) {
        self.queue(t + self.profile.command_latency, u);
    }

    /// The base's own stop at `t` (a command timeout): the drive brings the wheels to rest
    /// from then on, through its acceleration limits and lag; what was pending is dropped.
    pub fn stop(&mut self, t: f64) {
        self.pending.clear();
        self.queue(t, Vector2::zeros());
    }

    fn queue(&mut self, at: f64, u: Vector2<f64>) {
        // A clock that went back (a reset) drops what was queued after it.
        while self.pending.back().is_some_and(|(a, _)| *a > at) {
            self.pending.pop_back();
        }
        self.pending.push_back((at, u));
    }

    /// Stops dead (a teleport, a contact): no velocity, nothing pending.
    pub fn halt(&mut self) {
        self.pending.clear();
        self.target = Vector2::zeros();
        self.velocity = Vector2::zeros();
    }

    /// The wheel velocity of the last [`step`](Self::step).
    pub fn velocity(&self) -> Vector2<f64> {
        self.velocity
    }

    /// Whether the wheels take the target at once (no lag, no acceleration limit).
    pub fn follows_at_once(&self) -> bool {
        let p = &self.profile;
        p.actuator_time_constant == 0.0 && p.max_linear_accel == 0.0 && p.max_angular_accel == 0.0
    }

    /// The command the drive follows at `t` (clamped), after the latency.
    pub fn target_at(&self, t: f64) -> Vector2<f64> {
        self.pending
            .iter()
            .take_while(|(a, _)| *a <= t)
            .last()
            .map_or(self.clamp(self.target), |(_, u)| self.clamp(*u))
    }

    /// Acts on the commands due by `t`.
    fn take_due(&mut self, t: f64) {
        while self.pending.front().is_some_and(|(a, _)| *a <= t) {
            let (_, u) = self.pending.pop_front().unwrap_or_default();
            self.target = u;
        }
    }

    /// The velocity over the next `dt` s from `t` (commands due by `t + dt/2` taken): the lag
    /// moves it a fraction 1 - e^(-dt/T) towards the target, at most the acceleration limit
    /// times `dt` per axis. The ideal base moves at the target at once.
    pub fn step(&mut self, t: f64, dt: f64) -> Vector2<f64> {
        self.take_due(t + 0.5 * dt);
        let tc = self.profile.actuator_time_constant;
        let gain = if tc > 0.0 {
            1.0 - (-dt / tc).exp()
        } else {
            1.0
        };
        let acc = [
            self.profile.max_linear_accel,
            self.profile.max_angular_accel,
        ];
        let target = self.clamp(self.target);
        for i in 0..2 {
            let mut d = (target[i] - self.velocity[i]) * gain;
            if acc[i] > 0.0 {
                d = d.clamp(-acc[i] * dt, acc[i] * dt);
            }
            self.velocity[i] += d;
        }
        self.velocity
    }

    /// Moves `z` for `dt` s from `t` ([`step`](Self::step), then the exact arc of that
    /// velocity).
    pub fn advance(&mut self, z: &State, t: f64, dt: f64) -> State {
        let u = self.step(t, dt);
        arc(z, &u, dt)
    }
}

/// The base's odometry: the true pose with independent Gaussian errors per message, some
/// messages lost; seeded, so a run repeats.
#[derive(Debug, Clone)]
pub struct Odometry {
    profile: RobotProfile,
    rng: ChaCha8Rng,
}

impl Odometry {
    /// Odometry of `profile`, its errors drawn from `seed`.
    pub fn new(profile: RobotProfile, seed: u64) -> Self {
        Odometry {
            profile,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// New noise and drop rate.
    pub fn set_profile(&mut self, profile: RobotProfile) {
        self.profile = profile;
    }

    /// A standard normal draw (Box-Muller).
    fn normal(&mut self) -> f64 {
        let u1: f64 = 1.0 - self.rng.random::<f64>();
        let u2: f64 = self.rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// What the odometry message for the true pose `z` says, or `None` if it is lost.
    pub fn measure(&mut self, z: &State) -> Option<State> {
        let p = self.profile;
        if p.odom_drop_rate > 0.0 && self.rng.random::<f64>() < p.odom_drop_rate {
            return None;
        }
        if p.odom_noise_xy == 0.0 && p.odom_noise_yaw == 0.0 {
            return Some(*z);
        }
        let (ex, ey, et) = (self.normal(), self.normal(), self.normal());
        Some(State::new(
            z.x + p.odom_noise_xy * ex,
            z.y + p.odom_noise_xy * ey,
            z.z + p.odom_noise_yaw * et,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn profile(text: &str) -> RobotProfile {
        serde_yaml::from_str(text).unwrap()
    }

    #[test]
    fn the_ideal_base_follows_at_once_and_exactly() {
        let mut b = Base::new(RobotProfile::default());
        b.command(0.0, Vector2::new(0.5, 0.4));
        let mut z = State::zeros();
        for k in 0..100 {
            z = b.advance(&z, k as f64 * 0.005, 0.005);
        }
        assert!((z - arc(&State::zeros(), &Vector2::new(0.5, 0.4), 0.5)).norm() < 1e-12);
        let mut o = Odometry::new(RobotProfile::default(), 1);
        assert_eq!(o.measure(&z), Some(z));
    }

    #[test]
    fn latency_lag_and_acceleration_are_the_profiles() {
        // Latency: nothing happens for 0.1 s.
        let mut b = Base::new(profile("command_latency: 0.1"));
        b.command(0.0, Vector2::new(1.0, 0.0));
        let mut t = 0.0;
        while t < 0.095 {
            assert_eq!(b.step(t, 0.005), Vector2::zeros(), "at {t}");
            t += 0.005;
        }
        assert_eq!(b.step(0.1, 0.005), Vector2::new(1.0, 0.0));
        // Lag: 1 - e^-1 of a step after one time constant.
        let mut b = Base::new(profile("actuator_time_constant: 0.2"));
        b.command(0.0, Vector2::new(1.0, -2.0));
        for k in 0..40 {
            b.step(k as f64 * 0.005, 0.005);
        }
        let want = 1.0 - (-1.0f64).exp();
        assert!((b.velocity() - Vector2::new(want, -2.0 * want)).norm() < 1e-12);
        // Acceleration: a ramp of 2 m/s², clamped speed 0.5.
        let mut b = Base::new(profile("max_linear_accel: 2.0\nmax_linear_speed: 0.5"));
        b.command(0.0, Vector2::new(3.0, 0.0));
        let v: Vec<f64> = (0..50).map(|k| b.step(k as f64 * 0.005, 0.005).x).collect();
        assert!((v[9] - 0.1).abs() < 1e-12, "{}", v[9]);
        assert_eq!(*v.last().unwrap(), 0.5);
    }

    #[test]
    fn odometry_noise_and_drops_have_the_profiles_statistics() {
        let p = profile("odom_noise_xy: 0.01\nodom_noise_yaw: 0.02\nodom_drop_rate: 0.1");
        let mut o = Odometry::new(p, 7);
        let z = State::new(1.0, 2.0, 3.0);
        let n = 20000;
        let got: Vec<State> = (0..n).filter_map(|_| o.measure(&z)).collect();
        let drop = 1.0 - got.len() as f64 / n as f64;
        // Binomial: sd sqrt(0.1 · 0.9 / n) = 0.0021.
        assert!((drop - 0.1).abs() < 0.01, "{drop}");
        let sd = |i: usize| {
            let m = got.iter().map(|q| q[i]).sum::<f64>() / got.len() as f64;
            let var = got.iter().map(|q| (q[i] - m).powi(2)).sum::<f64>() / got.len() as f64;
            (m - z[i], var.sqrt())
        };
        for (i, want) in [(0, 0.01), (1, 0.01), (2, 0.02)] {
            let (bias, s) = sd(i);
            assert!(
                bias.abs() < 4.0 * want / (got.len() as f64).sqrt(),
                "{i}: {bias}"
            );
            assert!((s / want - 1.0).abs() < 0.03, "{i}: {s}");
        }
        // Seeded: the same seed, the same messages.
        let (mut a, mut b) = (Odometry::new(p, 3), Odometry::new(p, 3));
        assert!((0..100).all(|_| a.measure(&z) == b.measure(&z)));
    }

    #[test]
    fn shipped_profiles_load_and_bad_values_are_named() {
        for f in ["ideal", "small_base", "fast_amr"] {
            let path =
                Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("config/robots/{f}.yaml"));
            RobotProfile::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
        }
        let ideal = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/robots/ideal.yaml");
        assert!(RobotProfile::from_file(&ideal).unwrap().is_ideal());
        let dir = std::env::temp_dir().join(format!("navfield_profile_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bad = dir.join("bad.yaml");
        std::fs::write(&bad, "odom_drop_rate: 1.5\n").unwrap();
        let e = RobotProfile::from_file(&bad).unwrap_err().to_string();
        assert!(e.contains("odom_drop_rate") && e.contains("1.5"), "{e}");
        std::fs::write(&bad, "max_linear_sped: 1.0\n").unwrap();
        let e = RobotProfile::from_file(&bad).unwrap_err().to_string();
        assert!(e.contains("max_linear_sped"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
