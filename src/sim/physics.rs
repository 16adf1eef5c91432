//! The simulated robot on a time axis of integer nanoseconds: substeps split where odometry
//! is due and where a held command times out, so the pose follows the closed-form arcs of the
//! commands exactly and odometry stamps fall on their grid.

use crate::sim::base::{Odometry, RobotProfile};
use crate::sim::robot::{Contact, RobotError, SimRobot};
use crate::State;
use nalgebra::Vector2;

/// Nanoseconds per second.
pub const NS: i64 = 1_000_000_000;

/// Nanoseconds as seconds.
pub fn secs(ns: i64) -> f64 {
    ns as f64 * 1e-9
}

/// Seconds as whole nanoseconds, rounded (`as` saturates at the ends of i64 and maps NaN to 0).
pub fn nanos(s: f64) -> i64 {
    (s * 1e9).round() as i64
}

/// What the physics asks the node to publish.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// Odometry due at `t` (ns since the origin).
    Odom {
        /// The sample's stamp, ns since the origin, on the grid k / `odom_rate`.
        t: i64,
        /// The pose at `t` as the odometry measures it (m, m, rad; heading continuous): the
        /// true pose with the profile's noise.
        pose: State,
        /// (v, ω) in force at `t`, m/s and rad/s.
        velocity: Vector2<f64>,
    },
    /// The robot touched an obstacle in the substep starting at `t`.
    Contact {
        /// Start of the substep, ns since the origin.
        t: i64,
        /// Which obstacle, and the last pose before it.
        contact: Contact,
    },
}

/// The robot on a time axis of integer nanoseconds since the node's origin.
#[derive(Debug, Clone)]
pub struct Physics {
    /// The robot: pose, command in force, limits, contact.
    pub robot: SimRobot,
    /// Integrated up to here (ns since the origin).
    pub t: i64,
    /// Longest substep (ns).
    h: i64,
    odom_rate: f64,
    /// Index of the next odometry sample on the grid k / odom_rate.
    odom_k: i64,
    /// Send only the latest of several odometry samples that fall into one advance.
    skip_stale_odom: bool,
    /// Arrival time (ns) and raw value of the command in force, for its timeout and re-clamping.
    cmd: Option<(i64, f64, f64)>,
    /// The odometry's noise and drops.
    odometry: Odometry,
}

impl Physics {
    /// `robot` at time 0, with substeps of at most 1/`physics_rate` s and odometry at
    /// `odom_rate` Hz; with `skip_stale_odom`, one [`advance`](Self::advance) sends only the
    /// latest odometry sample that falls into it.
    pub fn new(robot: SimRobot, physics_rate: f64, odom_rate: f64, skip_stale_odom: bool) -> Self {
        let odometry = Odometry::new(robot.params.profile, 0);
        Physics {
            odometry,
            robot,
            t: 0,
            h: nanos(1.0 / physics_rate).max(1),
            odom_rate,
            odom_k: 0,
            skip_stale_odom,
            cmd: None,
        }
    }

    fn odom_time(&self, k: i64) -> i64 {
        (k as f64 * NS as f64 / self.odom_rate).round() as i64
    }

    /// Integrates up to `to` (ns since the origin; earlier values do nothing).
    pub fn advance(&mut self, to: i64, out: &mut Vec<Event>) {
        if self.skip_stale_odom && to > self.t {
            // The last grid index at or before `to`.
            let mut last = (secs(to) * self.odom_rate).floor() as i64;
            while self.odom_time(last) > to {
                last -= 1;
            }
            while self.odom_time(last + 1) <= to {
                last += 1;
            }
            self.odom_k = self.odom_k.max(last);
        }
        loop {
            if self.odom_time(self.odom_k) == self.t {
                if let Some(pose) = self.odometry.measure(&self.robot.pose()) {
                    out.push(Event::Odom {
                        t: self.t,
                        pose,
                        velocity: self.robot.velocity(secs(self.t)),
                    });
                }
                self.odom_k += 1;
            }
            if self.t >= to {
                break;
            }
            let mut end = (self.t + self.h).min(to).min(self.odom_time(self.odom_k));
            if let Some((at, _, _)) = self.cmd {
                let expiry = at + nanos(self.robot.params.cmd_vel_timeout);
                if expiry > self.t {
                    end = end.min(expiry);
                }
            }
            let dt = end - self.t;
            // The command in force at the substep's midpoint holds for all of it: with the
            // substeps split at arrivals and timeouts, that is the exact piecewise arc.
            let mid = secs(self.t) + 0.5 * secs(dt);
            if let Some(contact) = self.robot.step(mid, secs(dt)) {
                out.push(Event::Contact { t: self.t, contact });
            }
            self.t = end;
        }
    }

    /// Takes a command now (at `self.t`; advance first).
    pub fn command(&mut self, v: f64, w: f64) -> Result<(), RobotError> {
        self.robot.command(secs(self.t), v, w)?;
        self.cmd = Some((self.t, v, w));
        Ok(())
    }

    /// A new base profile (limits, lag, latency); the command in force is clamped again.
    pub fn set_profile(&mut self, profile: RobotProfile) {
        self.robot.set_profile(profile);
        self.odometry.set_profile(profile);
    }

    /// Draws the odometry's errors from `seed` from now on (runs repeat; robots differ).
    pub fn seed_odometry(&mut self, seed: u64) {
        self.odometry = Odometry::new(self.robot.params.profile, seed);
    }

    /// Puts the robot at `pose` (m, m, rad): the command in force and any contact are dropped.
    pub fn teleport(&mut self, pose: State) {
        self.robot.teleport(pose);
        self.cmd = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::unicycle::arc;
    use crate::model::world::World;
    use crate::sim::robot::RobotParams;

    fn phys(physics_rate: f64, odom_rate: f64, skip: bool) -> Physics {
        Physics::new(
            SimRobot::new(RobotParams::default(), State::zeros(), None),
            physics_rate,
            odom_rate,
            skip,
        )
    }

    #[test]
    fn a_command_follows_the_closed_form_arc_with_odometry_on_the_grid() {
        let mut p = phys(200.0, 50.0, false);
        let mut ev = Vec::new();
        p.advance(nanos(0.0123), &mut ev);
        p.command(0.5, 0.4).unwrap();
        // Late, irregular ticks.
        for t in [0.05, 0.0501, 0.2, 0.5337] {
            p.advance(nanos(t), &mut ev);
        }
        let want = arc(&State::zeros(), &Vector2::new(0.5, 0.4), 0.5337 - 0.0123);
        assert!(
            (p.robot.pose() - want).norm() < 1e-12,
            "{:?} vs {want:?}",
            p.robot.pose()
        );
        let stamps: Vec<i64> = ev
            .iter()
            .map(|e| match e {
                Event::Odom { t, .. } => *t,
                _ => panic!(),
            })
            .collect();
        assert_eq!(stamps, (0..=26).map(|k| k * 20_000_000).collect::<Vec<_>>());
        // Each sample has the pose on the arc at its stamp.
        for e in &ev {
            if let Event::Odom { t, pose, velocity } = e {
                let s = (secs(*t) - 0.0123).max(0.0);
                let u = if secs(*t) >= 0.0123 {
                    Vector2::new(0.5, 0.4)
                } else {
                    Vector2::zeros()
                };
                assert!((pose - arc(&State::zeros(), &u, s)).norm() < 1e-12);
                if *t > nanos(0.0123) {
                    assert_eq!(*velocity, u);
                }
            }
        }
    }

    #[test]
    fn the_timeout_ends_the_arc_exactly() {
        let mut p = phys(200.0, 50.0, false);
        p.robot.params.cmd_vel_timeout = 0.3333;
        let mut ev = Vec::new();
        p.command(1.0, -0.7).unwrap();
        p.advance(nanos(2.0), &mut ev);
        let want = arc(&State::zeros(), &Vector2::new(1.0, -0.7), 0.3333);
        assert!((p.robot.pose() - want).norm() < 1e-12);
    }

    #[test]
    fn stale_odometry_is_skipped_in_wall_time() {
        let mut p = phys(200.0, 50.0, true);
        let mut ev = Vec::new();
        p.advance(0, &mut ev);
        p.advance(nanos(1.0), &mut ev);
        let stamps: Vec<i64> = ev
            .iter()
            .filter_map(|e| {
                if let Event::Odom { t, .. } = e {
                    Some(*t)
                } else {
                    None
                }
            })
            .collect();
        assert_eq!(stamps, vec![0, NS]);
    }

    #[test]
    fn lowered_limits_clamp_the_command_in_force() {
        let mut p = phys(200.0, 50.0, false);
        p.command(1.5, 3.0).unwrap();
        let limits = |v, w| RobotProfile {
            max_linear_speed: v,
            max_angular_speed: w,
            ..RobotProfile::default()
        };
        p.set_profile(limits(1.0, 1.0));
        assert_eq!(p.robot.velocity(0.0), Vector2::new(1.0, 1.0));
        p.set_profile(limits(2.0, 4.0));
        assert_eq!(p.robot.velocity(0.0), Vector2::new(1.5, 3.0));
    }

    #[test]
    fn placements_in_obstacles_are_refused() {
        let w = World::from_yaml(include_str!("../../config/worlds/case1.yaml")).unwrap();
        let r = SimRobot::new(RobotParams::default(), w.start.unwrap(), Some(&w));
        assert!(r.check_placement("x", &w.start.unwrap()).is_ok());
        let e = r
            .check_placement("initialpose", &State::new(-1.5, 0.0, 0.0))
            .unwrap_err();
        assert!(
            matches!(&e, RobotError::PoseInObstacle { obstacle, .. } if obstacle == "O1"),
            "{e}"
        );
        assert!(r.check_placement("x", &State::new(9.0, 0.0, 0.0)).is_err());
    }

    #[test]
    fn driving_into_the_pillar_reports_contact_once() {
        let w = World::from_yaml(include_str!("../../config/worlds/case1.yaml")).unwrap();
        let mut p = Physics::new(
            SimRobot::new(RobotParams::default(), w.start.unwrap(), Some(&w)),
            200.0,
            50.0,
            false,
        );
        let mut ev = Vec::new();
        p.robot.params.cmd_vel_timeout = 10.0;
        p.command(1.0, 0.0).unwrap();
        p.advance(nanos(3.0), &mut ev);
        let contacts: Vec<&Contact> = ev
            .iter()
            .filter_map(|e| {
                if let Event::Contact { contact, .. } = e {
                    Some(contact)
                } else {
                    None
                }
            })
            .collect();
        assert_eq!(contacts.len(), 1);
        assert_eq!(contacts[0].obstacle, "O1");
        assert!(
            (p.robot.pose().x + 2.5).abs() < 0.01,
            "{:?}",
            p.robot.pose()
        );
    }
}
