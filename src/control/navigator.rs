//! The navigator's logic without ROS: goals, odometry, staleness, success, and the command.

use crate::control::config::ControllerConfig;
use crate::control::escape::{EscapeParams, Step};
use crate::control::law::{wrap_angle, ControlParams};
use crate::control::sampled::{SampledController, SampledParams};
use crate::control::scenario::Scenario;
use crate::model::critical::CriticalReport;
use crate::model::unicycle::arc;
use crate::model::world::World;
use crate::State;
use nalgebra::{Point2, Vector2};
use std::fmt;
use std::sync::Arc;

/// Navigator settings that are not ROS plumbing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavigatorParams {
    pub xy_goal_tolerance: f64,
    pub yaw_goal_tolerance: f64,
    /// Odometry older than this (s) stops the robot.
    pub odom_timeout: f64,
    pub control: ControlParams,
    pub escape: EscapeParams,
    pub sampled: SampledParams,
    /// Command rate, Hz (with [`ControlTrigger::Odometry`], at most 1/([`MIN_INTERVAL`]/`control_rate`)).
    pub control_rate: f64,
    pub trigger: ControlTrigger,
}

/// What starts a control cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlTrigger {
    /// Each odometry message, at most one every [`MIN_INTERVAL`]/`control_rate` s; the command
    /// is held until the next one. A timer at `control_rate` only stops a robot gone stale.
    Odometry,
    /// A timer at `control_rate`, on the latest odometry; each command is held 1/`control_rate` s.
    Timer,
}

/// With [`ControlTrigger::Odometry`]: the shortest time between commands, in periods of
/// `control_rate`, below 1 so that odometry at `control_rate` with jitter is not thinned out.
pub const MIN_INTERVAL: f64 = 0.75;

impl NavigatorParams {
    /// The controller part.
    pub fn controller(&self) -> ControllerConfig {
        ControllerConfig {
            control: self.control,
            escape: self.escape,
            sampled: self.sampled,
        }
    }
}

impl Default for NavigatorParams {
    fn default() -> Self {
        NavigatorParams {
            xy_goal_tolerance: 0.01,
            yaw_goal_tolerance: 0.01,
            odom_timeout: 0.5,
            control: ControlParams::default(),
            escape: EscapeParams::default(),
            sampled: SampledParams::default(),
            control_rate: 50.0,
            trigger: ControlTrigger::Odometry,
        }
    }
}

/// What the navigator is doing, as `~/state` shows it.
#[derive(Debug, Clone, PartialEq)]
pub enum NavState {
    Idle,
    Navigating,
    EscapingSaddle,
    /// The sampled controller's watchdog found no descent and is turning away (steps 2-4).
    EscapingStall,
    Succeeded,
    Canceled,
    /// A goal was taken; its critical points are being computed. The robot stands still.
    Planning,
    /// Waiting for (good) odometry while a goal is active.
    StaleOdom,
    Refused(String),
}

impl fmt::Display for NavState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NavState::Idle => write!(f, "idle"),
            NavState::Navigating => write!(f, "navigating"),
            NavState::EscapingSaddle => write!(f, "escaping_saddle"),
            NavState::EscapingStall => write!(f, "escaping_stall"),
            NavState::Succeeded => write!(f, "succeeded"),
            NavState::Canceled => write!(f, "canceled"),
            NavState::Planning => write!(f, "planning"),
            NavState::StaleOdom => write!(f, "stale_odom"),
            NavState::Refused(r) => write!(f, "refused: {r}"),
        }
    }
}

/// A checked goal waiting for its navigation function and critical points.
#[derive(Debug, Clone)]
pub struct GoalRequest {
    world: World,
    goal: State,
    config: ControllerConfig,
}

impl GoalRequest {
    /// Builds V and finds its critical points for the goal (tens of milliseconds).
    pub fn plan(self) -> Result<Scenario, String> {
        Scenario::from_config(self.world, self.goal, self.config).map_err(|e| e.to_string())
    }
}

/// The latest odometry, heading unwrapped.
#[derive(Debug, Clone, Copy)]
struct Odom {
    t: f64,
    z: State,
}

#[derive(Debug, Clone)]
struct ActiveGoal {
    sc: Arc<Scenario>,
    /// Goal heading, unwrapped against the first odometry after the goal.
    heading: Option<f64>,
    ctl: SampledController,
}

/// One control cycle's output.
#[derive(Debug, Clone, PartialEq)]
pub struct Tick {
    /// (v, ω); zero unless navigating.
    pub u: Vector2<f64>,
    pub state: NavState,
    /// Ṽ at the pose, while a goal is active.
    pub potential: Option<f64>,
}

/// The navigator: one world, at most one goal.
#[derive(Debug, Clone)]
pub struct Navigator {
    world: World,
    params: NavigatorParams,
    goal: Option<ActiveGoal>,
    odom: Option<Odom>,
    /// Mean time between odometry messages (exponential average), s.
    odom_period: Option<f64>,
    /// When the last command was computed.
    last_command: Option<f64>,
    state: NavState,
}

impl Navigator {
    pub fn new(world: World, params: NavigatorParams) -> Self {
        Navigator {
            world,
            params,
            goal: None,
            odom: None,
            odom_period: None,
            last_command: None,
            state: NavState::Idle,
        }
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn params(&self) -> &NavigatorParams {
        &self.params
    }

    pub fn state(&self) -> &NavState {
        &self.state
    }

    /// The active goal's scenario (V, critical points), if any.
    pub fn scenario(&self) -> Option<&Arc<Scenario>> {
        self.goal.as_ref().map(|g| &g.sc)
    }

    /// Changes gains and limits at run time; refuses invalid values and keeps the old ones.
    pub fn set_params(&mut self, p: NavigatorParams) -> Result<(), String> {
        for (name, v) in [
            ("xy_goal_tolerance", p.xy_goal_tolerance),
            ("yaw_goal_tolerance", p.yaw_goal_tolerance),
            ("odom_timeout", p.odom_timeout),
            ("tau", p.escape.tau),
            ("turn_time", p.escape.turn_time),
            ("control_rate", p.control_rate),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} = {v}: must be finite and > 0"));
            }
        }
        p.control.validate()?;
        p.sampled.validate()?;
        if let Some(g) = &mut self.goal {
            let config = p.controller();
            if config != g.sc.config() {
                let t = g.ctl.clock;
                let mut sup = g.ctl.supervisor.clone();
                sup.params = p.escape;
                g.ctl = SampledController::new(p.sampled, sup);
                g.ctl.clock = t;
                g.sc = Arc::new(g.sc.with_config(config));
            }
        }
        self.params = p;
        Ok(())
    }

    /// Takes odometry at time `now`; non-finite odometry is refused and counts as stale.
    pub fn on_odom(&mut self, now: f64, x: f64, y: f64, yaw: f64) -> Result<(), String> {
        for (name, v) in [("x", x), ("y", y), ("yaw", yaw)] {
            if !v.is_finite() {
                return Err(format!("odometry {name} = {v}: not finite, ignored"));
            }
        }
        let theta = match self.odom {
            Some(o) => o.z.z + wrap_angle(yaw - o.z.z),
            None => yaw,
        };
        if let Some(o) = self.odom {
            let dt = now - o.t;
            if dt > 0.0 && dt <= self.params.odom_timeout {
                self.odom_period = Some(self.odom_period.map_or(dt, |p| 0.9 * p + 0.1 * dt));
            }
        }
        self.odom = Some(Odom {
            t: now,
            z: State::new(x, y, theta),
        });
        Ok(())
    }

    /// A new goal preempts the old one. Refused goals stop the robot; the reason is returned.
    pub fn on_goal(
        &mut self,
        frame: &str,
        world_frame: &str,
        x: f64,
        y: f64,
        yaw: f64,
    ) -> Result<&CriticalReport, String> {
        let request = self.begin_goal(frame, world_frame, x, y, yaw)?;
        let planned = request.plan();
        self.finish_goal(planned)
    }

    /// First half of [`on_goal`](Self::on_goal): drops the old goal, checks the new one's
    /// frame and numbers, and returns the (slow) planning work to do, maybe on another thread.
    pub fn begin_goal(
        &mut self,
        frame: &str,
        world_frame: &str,
        x: f64,
        y: f64,
        yaw: f64,
    ) -> Result<GoalRequest, String> {
        self.goal = None;
        let check = || {
            if frame != world_frame {
                return Err(format!(
                    "goal frame '{frame}' is not the world frame '{world_frame}'"
                ));
            }
            for (name, v) in [("x", x), ("y", y), ("yaw", yaw)] {
                if !v.is_finite() {
                    return Err(format!("goal {name} = {v} is not finite"));
                }
            }
            Ok(())
        };
        if let Err(r) = check() {
            self.state = NavState::Refused(r.clone());
            return Err(r);
        }
        self.state = NavState::Planning;
        Ok(GoalRequest {
            world: self.world.clone(),
            goal: State::new(x, y, yaw),
            config: self.params.controller(),
        })
    }

    /// Second half of [`on_goal`](Self::on_goal): takes the planned goal, or refuses it.
    pub fn finish_goal(
        &mut self,
        planned: Result<Scenario, String>,
    ) -> Result<&CriticalReport, String> {
        let sc = match planned {
            Ok(sc) => Arc::new(sc),
            Err(r) => {
                self.state = NavState::Refused(r.clone());
                return Err(r);
            }
        };
        self.goal = Some(ActiveGoal {
            ctl: sc.sampled_controller(0.0),
            sc,
            heading: None,
        });
        self.state = NavState::Navigating;
        Ok(&self.goal.as_ref().expect("just set").sc.critical)
    }

    /// Drops the goal (or the one being planned) and stops.
    pub fn cancel(&mut self) {
        if self.goal.take().is_some() || self.state == NavState::Planning {
            self.state = NavState::Canceled;
        }
    }

    /// With [`ControlTrigger::Odometry`]: whether odometry taken at `now` starts a control cycle.
    pub fn command_due(&self, now: f64) -> bool {
        self.params.trigger == ControlTrigger::Odometry
            && self
                .last_command
                .is_none_or(|t| now - t >= MIN_INTERVAL / self.params.control_rate)
    }

    /// How long the next command will be held, s: 1/`control_rate` on the timer; with
    /// odometry, until the first odometry message (period P) at least
    /// [`MIN_INTERVAL`]/`control_rate` later, P ⌈MIN_INTERVAL/(P control_rate)⌉.
    pub fn hold_time(&self) -> f64 {
        let period = 1.0 / self.params.control_rate;
        match (self.params.trigger, self.odom_period) {
            (ControlTrigger::Odometry, Some(p)) => {
                let h = p * (MIN_INTERVAL * period / p).ceil().max(1.0);
                h.min(self.params.odom_timeout)
            }
            _ => period,
        }
    }

    /// The timer's cycle at `now`: a control cycle with [`ControlTrigger::Timer`]; with
    /// [`ControlTrigger::Odometry`] only the stop (or the state) when no odometry-driven command is
    /// due: no goal, or odometry older than `odom_timeout`.
    pub fn watchdog(&mut self, now: f64) -> Option<Tick> {
        let fresh = self
            .odom
            .is_some_and(|o| now - o.t <= self.params.odom_timeout);
        if self.params.trigger == ControlTrigger::Odometry && self.goal.is_some() && fresh {
            return None;
        }
        Some(self.tick(now))
    }

    /// One control cycle at time `now`.
    pub fn tick(&mut self, now: f64) -> Tick {
        let h = self.hold_time();
        let stop = |state: NavState, potential| Tick {
            u: Vector2::zeros(),
            state,
            potential,
        };
        let Some(g) = &mut self.goal else {
            return stop(self.state.clone(), None);
        };
        let odom = match self.odom {
            Some(o) if now - o.t <= self.params.odom_timeout => o,
            _ => {
                self.state = NavState::StaleOdom;
                return stop(self.state.clone(), None);
            }
        };
        let heading = match g.heading {
            Some(h) => h,
            None => {
                let h = g.sc.goal_heading(odom.z.z);
                g.ctl = g.sc.sampled_controller(h);
                g.heading = Some(h);
                h
            }
        };
        let z = odom.z;
        let within = |z: &State| {
            (Point2::new(z.x, z.y) - g.sc.nf.goal()).norm() < self.params.xy_goal_tolerance
                && (z.z - heading).abs() < self.params.yaw_goal_tolerance
        };
        // Arrived only if the held command, run until the stop takes effect (at most one hold
        // time), does not carry the robot out of the tolerances again.
        if within(&z) && within(&arc(&z, &g.ctl.held(), h)) {
            let v = g.sc.nf.v(&nalgebra::Vector3::new(z.x, z.y, z.z - heading));
            self.goal = None;
            self.state = NavState::Succeeded;
            return stop(NavState::Succeeded, Some(v));
        }
        self.last_command = Some(now);
        let sc = &g.sc;
        let cmd = g.ctl.sample(sc, &z, h, |_| {});
        self.state = match g.ctl.supervisor.step {
            Step::Descend => NavState::Navigating,
            _ if g.ctl.supervisor.escaping_stall() => NavState::EscapingStall,
            _ => NavState::EscapingSaddle,
        };
        Tick {
            u: cmd.u,
            state: self.state.clone(),
            potential: Some(cmd.v),
        }
    }

    /// The closed loop predicted from the latest pose at `rate` Hz for `horizon` s.
    pub fn plan(&self, rate: f64, horizon: f64) -> Vec<State> {
        match (&self.goal, self.odom) {
            (Some(g), Some(o)) => {
                let tol = (
                    self.params.xy_goal_tolerance,
                    self.params.yaw_goal_tolerance,
                );
                let ctl = match g.heading {
                    Some(_) => g.ctl.clone(),
                    None => g.sc.sampled_controller(g.sc.goal_heading(o.z.z)),
                };
                ctl.predict(&g.sc, &o.z, rate, horizon, tol)
            }
            _ => Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::unicycle::arc;

    fn nav() -> Navigator {
        let w = World::from_yaml(include_str!("../../config/worlds/case2.yaml")).unwrap();
        Navigator::new(w, NavigatorParams::default())
    }

    #[test]
    fn bad_goals_are_refused_with_a_reason_and_the_robot_stops() {
        let mut n = nav();
        n.on_odom(0.0, 3.5, 3.5, 0.0).unwrap();
        let e = n.on_goal("map", "odom", 0.0, 0.0, 0.0).unwrap_err();
        assert!(e.contains("'map'"), "{e}");
        assert_eq!(n.tick(0.0).u, Vector2::zeros());
        assert!(n.state().to_string().starts_with("refused: goal frame"));
        let e = n.on_goal("odom", "odom", f64::NAN, 0.0, 0.0).unwrap_err();
        assert!(e.contains("goal x = NaN"), "{e}");
        let e = n.on_goal("odom", "odom", -1.5, 0.0, 0.0).unwrap_err();
        assert!(e.contains("inside obstacle O1"), "{e}");
        let e = n.on_goal("odom", "odom", 7.0, 0.0, 0.0).unwrap_err();
        assert!(e.contains("outside"), "{e}");
        assert_eq!(n.tick(0.0).u, Vector2::zeros());
        // The next good goal is taken.
        n.on_goal("odom", "odom", 0.0, 0.0, 0.0).unwrap();
        let t = n.tick(0.0);
        assert_eq!(t.state, NavState::Navigating);
        assert!(t.u.norm() > 0.0);
    }

    #[test]
    fn stale_or_bad_odometry_stops_and_good_odometry_resumes() {
        let mut n = nav();
        n.on_goal("odom", "odom", 0.0, 0.0, 0.0).unwrap();
        assert_eq!(n.tick(0.0).state, NavState::StaleOdom);
        n.on_odom(0.0, 3.5, 3.5, 0.0).unwrap();
        assert!(n.tick(0.4).u.norm() > 0.0);
        let t = n.tick(0.51);
        assert_eq!((t.u, t.state), (Vector2::zeros(), NavState::StaleOdom));
        assert!(n.on_odom(0.6, f64::NAN, 3.5, 0.0).is_err());
        assert_eq!(n.tick(0.6).state, NavState::StaleOdom);
        n.on_odom(0.7, 3.5, 3.5, 0.0).unwrap();
        assert_eq!(n.tick(0.7).state, NavState::Navigating);
    }

    #[test]
    fn drives_to_the_goal_and_succeeds_then_cancel_and_preempt() {
        let mut n = nav();
        let mut z = State::new(3.5, 3.5, 0.0);
        n.on_goal("odom", "odom", 0.0, 0.0, 0.0).unwrap();
        let dt = 0.02;
        let mut t = 0.0;
        // Yaw arrives wrapped; the navigator unwraps it.
        while t < 200.0 {
            n.on_odom(t, z.x, z.y, crate::control::wrap_angle(z.z))
                .unwrap();
            let tick = n.tick(t);
            if tick.state == NavState::Succeeded {
                break;
            }
            z = arc(&z, &tick.u, dt);
            t += dt;
        }
        assert_eq!(n.state(), &NavState::Succeeded, "at t = {t}: {z:?}");
        assert_eq!(n.tick(t).u, Vector2::zeros());
        n.on_goal("odom", "odom", 1.0, 1.0, 0.0).unwrap();
        n.on_goal("odom", "odom", -1.0, 2.0, 0.0).unwrap();
        assert!((n.scenario().unwrap().nf.goal() - Point2::new(-1.0, 2.0)).norm() == 0.0);
        assert!(!n.plan(10.0, 5.0).is_empty());
        n.cancel();
        assert_eq!(n.tick(t).state, NavState::Canceled);
    }

    /// Odometry at `rate` Hz drives the commands; returns (commands, odometry messages, arrived).
    fn odometry_driven(rate: f64) -> (Navigator, usize, usize) {
        let mut n = nav();
        let mut z = State::new(3.5, 3.5, 0.0);
        n.on_goal("odom", "odom", 0.0, 0.0, 0.0).unwrap();
        let (mut u, mut commands, mut messages) = (Vector2::zeros(), 0, 0);
        let dt = 1.0 / rate;
        let mut t = 0.0;
        while t < 200.0 && n.scenario().is_some() {
            n.on_odom(t, z.x, z.y, z.z).unwrap();
            messages += 1;
            // The timer has nothing to do while odometry is fresh.
            assert!(n.watchdog(t + 0.001).is_none());
            if n.command_due(t) {
                u = n.tick(t).u;
                commands += 1;
            }
            z = arc(&z, &u, dt);
            t += dt;
        }
        assert_eq!(n.state(), &NavState::Succeeded, "{rate} Hz, t = {t}: {z:?}");
        (n, commands, messages)
    }

    #[test]
    fn odometry_triggers_the_command_and_sets_its_hold_time() {
        // Slower than control_rate (50 Hz): a command per message, held one odometry period.
        let (n, commands, messages) = odometry_driven(30.0);
        assert_eq!(commands, messages);
        assert!(
            (n.hold_time() - 1.0 / 30.0).abs() < 1e-9,
            "{}",
            n.hold_time()
        );
        // Faster: the first message at least 15 ms (MIN_INTERVAL / 50 Hz) after the last
        // command, every third at 160 Hz, is held three periods.
        let (n, commands, messages) = odometry_driven(160.0);
        assert!(
            commands.abs_diff(messages / 3) <= 1,
            "{commands} of {messages}"
        );
        assert!(
            (n.hold_time() - 3.0 / 160.0).abs() < 1e-9,
            "{}",
            n.hold_time()
        );
        // Stale odometry: the timer stops the robot.
        let mut n = nav();
        n.on_goal("odom", "odom", 0.0, 0.0, 0.0).unwrap();
        n.on_odom(0.0, 3.5, 3.5, 0.0).unwrap();
        assert!(n.tick(0.0).u.norm() > 0.0);
        let t = n.watchdog(0.51).expect("stale odometry is the timer's job");
        assert_eq!((t.u, t.state), (Vector2::zeros(), NavState::StaleOdom));
        // On the timer, every timer cycle is a control cycle, held 1/control_rate.
        let mut p = *n.params();
        p.trigger = ControlTrigger::Timer;
        n.set_params(p).unwrap();
        n.on_odom(0.6, 3.5, 3.5, 0.0).unwrap();
        assert!(!n.command_due(0.6));
        assert!(n.watchdog(0.6).unwrap().u.norm() > 0.0);
        assert_eq!(n.hold_time(), 0.02);
    }

    #[test]
    fn no_success_while_the_held_command_carries_the_robot_out_of_the_tolerances() {
        let mut n = nav();
        n.on_goal("odom", "odom", 0.0, 0.0, 0.0).unwrap();
        n.on_odom(0.0, 0.3, 0.0, 0.0).unwrap();
        let u = n.tick(0.0).u;
        // Premise: the held command turns faster than 0.2 rad/s.
        assert!(u.y.abs() > 0.2, "{u:?}");
        // At the goal, 9 mrad off in the direction of the turn: inside the tolerances, but
        // after 20 ms of that turn more than 10 mrad off.
        let yaw = 0.009 * u.y.signum();
        n.on_odom(0.02, 0.0, 0.0, yaw).unwrap();
        assert_ne!(n.tick(0.02).state, NavState::Succeeded);
        // The same pose with the robot at rest succeeds.
        let mut m = nav();
        m.on_goal("odom", "odom", 0.0, 0.0, 0.0).unwrap();
        m.on_odom(0.0, 0.0, 0.0, yaw).unwrap();
        assert_eq!(m.tick(0.0).state, NavState::Succeeded);
    }

    #[test]
    fn invalid_parameters_are_refused_and_the_old_ones_kept() {
        let mut n = nav();
        let mut p = *n.params();
        p.control.alpha = -1.0;
        assert!(n.set_params(p).unwrap_err().contains("alpha"));
        assert_eq!(n.params().control.alpha, 10.0);
        p.control.alpha = 5.0;
        n.set_params(p).unwrap();
        assert_eq!(n.params().control.alpha, 5.0);
    }
}
