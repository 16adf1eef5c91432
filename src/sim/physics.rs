//! The simulated robot on a time axis of integer nanoseconds: substeps split where odometry
//! is due and where a held command times out, so the pose follows the closed-form arcs of the
//! commands exactly and odometry stamps fall on their grid.
//!
//! Frames (REP-105): the world, its obstacles and the true pose are in the map frame; the
//! odometry reports the pose in the odometry frame, which lies at map -> odom in the map
//! (identity at the start). A teleport in the odometry frame moves the robot and its odometry;
//! a placement in the map frame moves the robot and map -> odom together, so the odometry
//! does not jump.

use crate::diagnostics::{Diagnosis, Level};
use crate::sim::base::{Odometry, RobotProfile};
use crate::sim::robot::{Contact, PlacementFrame, RobotError, SimRobot};
use crate::State;
use nalgebra::{Rotation2, Vector2};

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

/// The planar transform `a` ∘ `b` (x, y, yaw): `b` given in the frame `a` places, in `a`'s
/// parent frame. Headings add (not wrapped).
pub fn compose(a: &State, b: &State) -> State {
    let p = Rotation2::new(a.z) * Vector2::new(b.x, b.y);
    State::new(a.x + p.x, a.y + p.y, a.z + b.z)
}

/// The inverse of the planar transform `a`: `compose(a, inverse(a))` is the identity.
pub fn inverse(a: &State) -> State {
    let p = Rotation2::new(-a.z) * Vector2::new(a.x, a.y);
    State::new(-p.x, -p.y, -a.z)
}

/// What the physics asks the node to publish.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// Odometry due at `t` (ns since the origin).
    Odom {
        /// The sample's stamp, ns since the origin, on the grid k / `odom_rate`.
        t: i64,
        /// The pose at `t` in the odometry frame as the odometry measures it (m, m, rad;
        /// heading continuous): (map -> odom)⁻¹ ∘ the true pose, with the profile's noise.
        pose: State,
        /// (v, ω) in force at `t`, m/s and rad/s.
        velocity: Vector2<f64>,
        /// map -> odom at `t` (x, y, yaw).
        map_to_odom: State,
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
    /// map -> odom: where the odometry frame lies in the map (x, y, yaw).
    map_to_odom: State,
    /// Odometry samples sent and lost (the profile's drops).
    odom_counts: (u64, u64),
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
            map_to_odom: State::zeros(),
            odom_counts: (0, 0),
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
                let sample = self.odometry.measure(&self.odom_pose());
                match sample {
                    Some(_) => self.odom_counts.0 += 1,
                    None => self.odom_counts.1 += 1,
                }
                if let Some(pose) = sample {
                    out.push(Event::Odom {
                        t: self.t,
                        pose,
                        velocity: self.robot.velocity(secs(self.t)),
                        map_to_odom: self.map_to_odom,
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

    /// The simulated robot's health now: ERROR in contact with an obstacle, WARN when the
    /// base stopped because no `cmd_vel` came for `cmd_vel_timeout`; the command's age, the
    /// odometry sent and lost, the true pose and map -> odom.
    pub fn diagnosis(&self) -> Diagnosis {
        let mut d = Diagnosis::default();
        let age = self.cmd.map(|(at, _, _)| secs(self.t - at));
        d.value(
            "command age (s)",
            age.map_or("none".into(), |a| format!("{a:.3}")),
        );
        let (sent, lost) = self.odom_counts;
        d.value("odometry sent", sent);
        d.value("odometry dropped", lost);
        let z = self.robot.pose();
        d.value(
            "pose (map)",
            format!("({:.3}, {:.3}, {:.3})", z.x, z.y, z.z),
        );
        let m = self.map_to_odom;
        d.value(
            "map -> odom",
            format!("({:.3}, {:.3}, {:.3})", m.x, m.y, m.z),
        );
        if let (Some(a), true) = (age, self.robot.timed_out()) {
            let msg = format!(
                "no cmd_vel for {a:.1} s (cmd_vel_timeout {} s): the base stopped",
                self.robot.params.cmd_vel_timeout
            );
            d.check(Level::Warn, msg);
        }
        if let Some(c) = self.robot.contact() {
            d.value("contact", &c.obstacle);
            d.check(
                Level::Error,
                format!("in contact with obstacle '{}'", c.obstacle),
            );
        }
        d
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

    /// map -> odom (x, y, yaw).
    pub fn map_to_odom(&self) -> State {
        self.map_to_odom
    }

    /// The true pose in the odometry frame, without the odometry's noise.
    pub fn odom_pose(&self) -> State {
        compose(&inverse(&self.map_to_odom), &self.robot.pose())
    }

    /// The true pose (in the map) of the pose `z` given in `frame`.
    pub fn true_pose(&self, frame: PlacementFrame, z: &State) -> State {
        match frame {
            PlacementFrame::Odom => compose(&self.map_to_odom, z),
            PlacementFrame::Map => *z,
        }
    }

    /// Puts the robot at `z` given in `frame` (check [`true_pose`](Self::true_pose) first):
    /// in the odometry frame the odometry jumps to `z`; in the map frame map -> odom becomes
    /// `z` ∘ (odometry pose)⁻¹, so the odometry stays where it was. The command in force and
    /// any contact are dropped.
    pub fn place(&mut self, frame: PlacementFrame, z: &State) {
        let truth = self.true_pose(frame, z);
        if frame == PlacementFrame::Map {
            self.map_to_odom = compose(z, &inverse(&self.odom_pose()));
        }
        self.teleport(truth);
    }

    /// Back to the start (`~/reset`): map -> odom the identity, the robot at `z` in both.
    pub fn reset(&mut self, z: &State) {
        self.map_to_odom = State::zeros();
        self.teleport(*z);
    }

    /// Stops the robot at once where it is (a lifecycle deactivate): the command in force is
    /// dropped, a contact stays.
    pub fn halt(&mut self) {
        self.robot.halt();
        self.cmd = None;
    }

    /// Puts the robot at the true pose `pose` (m, m, rad): the command in force and any
    /// contact are dropped.
    fn teleport(&mut self, pose: State) {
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
            if let Event::Odom {
                t, pose, velocity, ..
            } = e
            {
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
    fn the_diagnosis_warns_of_a_timed_out_command_and_counts_odometry() {
        let mut p = phys(200.0, 50.0, false);
        let mut ev = Vec::new();
        let d = p.diagnosis();
        assert_eq!(d.level, Level::Ok);
        assert!(d
            .values
            .contains(&("command age (s)".into(), "none".into())));
        p.command(0.2, 0.0).unwrap();
        p.advance(nanos(0.5), &mut ev);
        assert_eq!(p.diagnosis().level, Level::Ok);
        p.advance(nanos(1.5), &mut ev);
        let d = p.diagnosis();
        assert_eq!(d.level, Level::Warn);
        assert!(
            d.message.starts_with("no cmd_vel for 1.5 s"),
            "{}",
            d.message
        );
        assert!(
            d.values.contains(&("odometry sent".into(), "76".into())),
            "{d:?}"
        );
        assert!(d.values.contains(&("odometry dropped".into(), "0".into())));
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

    /// The odometry samples of `ev`: (stamp, pose in odom, map -> odom).
    fn odom_samples(ev: &[Event]) -> Vec<(i64, State, State)> {
        ev.iter()
            .filter_map(|e| match e {
                Event::Odom {
                    t,
                    pose,
                    map_to_odom,
                    ..
                } => Some((*t, *pose, *map_to_odom)),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn planar_transforms_compose_in_order_and_invert() {
        use std::f64::consts::FRAC_PI_2;
        let t = State::new(1.0, 2.0, FRAC_PI_2);
        let q = State::new(1.0, 0.0, 0.25);
        // q's x axis is t's y axis: one step along it from (1, 2).
        let c = compose(&t, &q);
        assert!(
            (c - State::new(1.0, 3.0, FRAC_PI_2 + 0.25)).norm() < 1e-12,
            "{c:?}"
        );
        assert!((compose(&q, &t) - State::new(2.0, 2.0, FRAC_PI_2 + 0.25)).norm() > 0.5);
        assert!(compose(&t, &inverse(&t)).norm() < 1e-12);
        assert!(compose(&inverse(&t), &t).norm() < 1e-12);
        assert!((compose(&inverse(&t), &c) - q).norm() < 1e-12);
    }

    #[test]
    fn odometry_is_continuous_across_an_initialpose_in_map() {
        let mut p = phys(200.0, 50.0, false);
        let mut ev = Vec::new();
        p.command(0.5, 0.4).unwrap();
        p.advance(nanos(1.0), &mut ev);
        let before = p.odom_pose();
        assert_eq!(
            before,
            p.robot.pose(),
            "map -> odom is the identity at the start"
        );
        assert!(odom_samples(&ev).iter().all(|s| s.2 == State::zeros()));

        let want = State::new(-2.0, 3.0, 2.5);
        p.place(PlacementFrame::Map, &want);
        assert_eq!(p.robot.pose(), want);
        assert!(
            (p.odom_pose() - before).norm() < 1e-12,
            "the odometry jumped"
        );
        let t = p.map_to_odom();
        assert!((compose(&t, &p.odom_pose()) - want).norm() < 1e-12);
        assert!((t.z - (2.5 - 0.4)).abs() < 1e-12, "{t:?}");

        // The next samples: the odometry where it was (the command is dropped), the new map -> odom.
        ev.clear();
        p.advance(nanos(1.1), &mut ev);
        let s = odom_samples(&ev);
        assert_eq!(s.len(), 5);
        assert!(s
            .iter()
            .all(|(_, z, m)| (z - before).norm() < 1e-12 && *m == t));

        // Driving on: the same body motion in both frames, from where each was.
        let u = Vector2::new(0.3, -0.2);
        p.command(u.x, u.y).unwrap();
        p.advance(nanos(1.6), &mut ev);
        assert!((p.odom_pose() - arc(&before, &u, 0.5)).norm() < 1e-9);
        assert!((p.robot.pose() - arc(&want, &u, 0.5)).norm() < 1e-9);
    }

    #[test]
    fn an_initialpose_in_odom_teleports_through_a_rotated_map_to_odom() {
        use std::f64::consts::FRAC_PI_2;
        let mut p = phys(200.0, 50.0, false);
        let t = State::new(1.0, 2.0, FRAC_PI_2);
        p.place(PlacementFrame::Map, &t); // from the odometry's origin: map -> odom = t
        assert!((p.map_to_odom() - t).norm() < 1e-12);

        let q = State::new(1.0, 0.0, 0.25);
        let truth = State::new(1.0, 3.0, FRAC_PI_2 + 0.25);
        assert!((p.true_pose(PlacementFrame::Odom, &q) - truth).norm() < 1e-12);
        p.place(PlacementFrame::Odom, &q);
        assert!(
            (p.robot.pose() - truth).norm() < 1e-12,
            "{:?}",
            p.robot.pose()
        );
        assert!(
            (p.map_to_odom() - t).norm() < 1e-12,
            "a teleport in odom moved map -> odom"
        );
        let mut ev = Vec::new();
        p.advance(nanos(0.1), &mut ev);
        let s = odom_samples(&ev);
        assert!(!s.is_empty());
        assert!(s
            .iter()
            .all(|(_, z, m)| (z - q).norm() < 1e-12 && (m - t).norm() < 1e-12));

        // ~/reset: back to the start, map -> odom the identity again.
        let z0 = State::new(0.5, -0.5, 0.1);
        p.reset(&z0);
        assert_eq!(
            (p.map_to_odom(), p.robot.pose(), p.odom_pose()),
            (State::zeros(), z0, z0)
        );
    }

    #[test]
    fn contact_is_judged_on_the_true_pose_in_the_map() {
        let w = World::from_yaml(include_str!("../../config/worlds/case1.yaml")).unwrap();
        let start = w.start.unwrap(); // (-3.85, 0, 0), facing the pillar O1 around (-1.5, 0)
        let mut p = Physics::new(
            SimRobot::new(RobotParams::default(), start, Some(&w)),
            200.0,
            50.0,
            false,
        );
        // The robot is 1.5 m further left in the map than its odometry says.
        p.place(PlacementFrame::Map, &State::new(-3.85, 1.5, 0.0));
        assert!((p.map_to_odom() - State::new(0.0, 1.5, 0.0)).norm() < 1e-12);
        // A placement in odom: free where the odometry puts it, in O1 in the map.
        let q = State::new(-1.5, -1.5, 0.0);
        assert!(p.robot.check_placement("x", &q).is_ok());
        let truth = p.true_pose(PlacementFrame::Odom, &q);
        let e = p.robot.check_placement("initialpose", &truth).unwrap_err();
        assert!(
            matches!(&e, RobotError::PoseInObstacle { obstacle, .. } if obstacle == "O1"),
            "{e}"
        );
        // Driving 3 m along +x passes O1 in the map, though the odometry's path crosses it.
        let mut ev = Vec::new();
        p.robot.params.cmd_vel_timeout = 10.0;
        p.command(1.0, 0.0).unwrap();
        p.advance(nanos(3.0), &mut ev);
        assert!(!ev.iter().any(|e| matches!(e, Event::Contact { .. })));
        assert!((p.odom_pose() - State::new(-0.85, 0.0, 0.0)).norm() < 1e-9);
        assert!(p.robot.touching(&p.odom_pose()).is_some());
    }
}
