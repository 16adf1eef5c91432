//! The simulated robot's logic without ROS: a unicycle with speed limits, a command timeout,
//! teleports, and contact with obstacles.

use crate::model::obstacle::{Side, Superellipse};
use crate::model::unicycle::arc;
use crate::model::world::World;
use crate::State;
use nalgebra::{Point2, Vector2};

/// Limits and timing of the simulated robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotParams {
    /// |v| limit, m/s.
    pub max_linear_speed: f64,
    /// |ω| limit, rad/s.
    pub max_angular_speed: f64,
    /// A command older than this (s) is replaced by zero.
    pub cmd_vel_timeout: f64,
}

impl Default for RobotParams {
    fn default() -> Self {
        RobotParams {
            max_linear_speed: 2.0,
            max_angular_speed: 4.0,
            cmd_vel_timeout: 1.0,
        }
    }
}

/// Where the robot touched an obstacle.
#[derive(Debug, Clone, PartialEq)]
pub struct Contact {
    pub obstacle: String,
    pub pose: State,
}

/// Obstacles grown by the robot's own radius (not the planning margin): touching means contact.
#[derive(Debug, Clone)]
struct Footprint {
    name: String,
    shape: Superellipse,
    side: Side,
}

/// The simulated robot.
#[derive(Debug, Clone)]
pub struct SimRobot {
    pub params: RobotParams,
    z: State,
    /// The command in force and when it arrived.
    cmd: Option<(f64, Vector2<f64>)>,
    contact: Option<Contact>,
    footprints: Vec<Footprint>,
}

impl SimRobot {
    /// A robot at `pose`; with a world, contact with its obstacles stops it.
    pub fn new(params: RobotParams, pose: State, world: Option<&World>) -> Self {
        let footprints = world
            .map(|w| {
                w.footprints
                    .iter()
                    .zip(&w.obstacles)
                    .map(|(fp, o)| {
                        let d = if o.side == Side::Inner {
                            w.robot_radius
                        } else {
                            -w.robot_radius
                        };
                        Footprint {
                            name: o.name.clone(),
                            shape: fp.inflated(d).unwrap_or_else(|| fp.clone()),
                            side: o.side,
                        }
                    })
                    .collect()
            })
            .unwrap_or_default();
        SimRobot {
            params,
            z: pose,
            cmd: None,
            contact: None,
            footprints,
        }
    }

    pub fn pose(&self) -> State {
        self.z
    }

    pub fn contact(&self) -> Option<&Contact> {
        self.contact.as_ref()
    }

    /// Takes a command at time `now`, clamped to the limits; non-finite commands are refused.
    pub fn command(&mut self, now: f64, v: f64, w: f64) -> Result<(), String> {
        if !(v.is_finite() && w.is_finite()) {
            return Err(format!("cmd_vel ({v}, {w}) is not finite, ignored"));
        }
        let u = Vector2::new(
            v.clamp(-self.params.max_linear_speed, self.params.max_linear_speed),
            w.clamp(
                -self.params.max_angular_speed,
                self.params.max_angular_speed,
            ),
        );
        self.cmd = Some((now, u));
        Ok(())
    }

    /// The velocity in force at `now` (zero after a timeout or a contact).
    pub fn velocity(&self, now: f64) -> Vector2<f64> {
        match self.cmd {
            Some((t, u)) if self.contact.is_none() && now - t <= self.params.cmd_vel_timeout => u,
            _ => Vector2::zeros(),
        }
    }

    /// Moves from `now` for `dt` on the exact arc; returns a new contact if one happened.
    pub fn step(&mut self, now: f64, dt: f64) -> Option<Contact> {
        let u = self.velocity(now);
        if u == Vector2::zeros() {
            return None;
        }
        // Sub-steps so that a thin obstacle is not jumped over.
        let n = ((u.x.abs() * dt) / 0.005).ceil().max(1.0) as usize;
        for _ in 0..n {
            let next = arc(&self.z, &u, dt / n as f64);
            if let Some(name) = self.touching(&next) {
                let c = Contact {
                    obstacle: name,
                    pose: self.z,
                };
                self.contact = Some(c.clone());
                return Some(c);
            }
            self.z = next;
        }
        None
    }

    fn touching(&self, z: &State) -> Option<String> {
        let p = Point2::new(z.x, z.y);
        self.footprints
            .iter()
            .find(|f| {
                let l = f.shape.level(p.x, p.y);
                match f.side {
                    Side::Inner => l <= 1.0,
                    Side::Boundary => l >= 1.0,
                }
            })
            .map(|f| f.name.clone())
    }

    /// Teleports (initialpose, reset): clears the command and any contact.
    pub fn teleport(&mut self, pose: State) {
        self.z = pose;
        self.cmd = None;
        self.contact = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world() -> World {
        World::from_yaml(include_str!("../../config/worlds/case1.yaml")).unwrap()
    }

    #[test]
    fn a_held_command_moves_on_the_arc_and_times_out() {
        let mut r = SimRobot::new(RobotParams::default(), State::new(0.0, 0.0, 0.0), None);
        r.command(0.0, 0.5, 0.2).unwrap();
        for k in 0..100 {
            r.step(k as f64 * 0.005, 0.005);
        }
        let want = arc(&State::zeros(), &Vector2::new(0.5, 0.2), 0.5);
        assert!((r.pose() - want).norm() < 1e-12);
        assert_eq!(r.velocity(1.6), Vector2::zeros());
        assert!(r.command(0.0, f64::NAN, 0.0).is_err());
    }

    #[test]
    fn speeds_are_clamped() {
        let mut r = SimRobot::new(RobotParams::default(), State::zeros(), None);
        r.command(0.0, 10.0, -10.0).unwrap();
        assert_eq!(r.velocity(0.0), Vector2::new(2.0, -4.0));
    }

    #[test]
    fn driving_into_an_obstacle_stops_at_contact() {
        let w = world();
        // Facing the pillar O1 (x in [-2.5, -0.5]) from x = 0.
        let mut r = SimRobot::new(
            RobotParams::default(),
            State::new(0.0, 0.0, std::f64::consts::PI),
            Some(&w),
        );
        r.command(0.0, 1.0, 0.0).unwrap();
        let mut hit = None;
        for k in 0..200 {
            if let Some(c) = r.step(k as f64 * 0.005, 0.005) {
                hit = Some(c);
                break;
            }
        }
        let c = hit.expect("contact");
        assert_eq!(c.obstacle, "O1");
        assert!(c.pose.x > -0.5 && c.pose.x < -0.49, "{c:?}");
        assert_eq!(r.velocity(0.5), Vector2::zeros());
        r.teleport(State::new(1.0, 1.0, 0.0));
        assert!(r.contact().is_none());
    }
}
