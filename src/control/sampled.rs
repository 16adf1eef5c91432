//! The sampled-data controller: a command computed at t_k and held for one period h, as a node
//! runs it.
//!
//! [`SampledDesign::Paper`] holds eq 54 as it is. [`SampledDesign::Retimed`] is an extension:
//! - **Retiming.** It holds s·ũ_L + [0, θ̇_d] (eq 54 with its feedback part scaled),
//!   s ∈ {1, 1/2, 1/4, …}. The system is driftless, so scaling u retimes the continuous path
//!   without changing it. s is the largest value for which the held arc stays in the
//!   (inflated) free space all along, ends where the law's feedback ũ_L differs from the one
//!   held (before scaling) by at most ρ‖ũ_L‖, and ends with Ṽ below its maximum over the last
//!   `descent_window` seconds. Within a step, Ṽ's running maximum over that window never
//!   rises, and no orbit of the loop is periodic within the window (a 2-cycle would need Ṽ
//!   below itself).
//! - **Escape without the skew term.** In steps 2-4 the feedback uses β = 0: the desired
//!   heading already points down the saddle, and β̂ ~ 1/g is what a held command cannot
//!   follow. In step 3 it runs at speed k_L (a retiming: the path is the α-term's) and lasts
//!   until z has also left a disk of radius `exit_radius` around S_i.
//! - **Stall watchdog.** Where no held arc lowers Ṽ (a narrow valley of V_n, or near the set H
//!   of Sect. 2.2, where the continuous law turns faster than any sample), s collapses. After
//!   `stall_time` s of s < `stall_scale` in step 1 or 3, or of Ṽ falling by less than the
//!   fraction `stall_progress` of itself, the controller runs a [`Manoeuvre`] (turn in place,
//!   drive straight, turn in place) planned so that Ṽ at its end is below Ṽ at the stall, and
//!   below the value of a saddle within `exit_radius` (R_i of eq 52 is only τ wide; in step 3,
//!   of its saddle), if it lowers Ṽ faster than the law did. So no step 3 lasts longer than
//!   `stall_time` without Ṽ falling, unless no manoeuvre within `manoeuvre_reach` goes below
//!   the saddle.
//! - **The base's limits** ([`Limits`]: per-axis speed and acceleration) lower s further, so
//!   |v| and |ω| stay within the speed limits and the held command changes by at most a·h per
//!   sample: the path is kept, only its timing changes. Where no s' ≤ s keeps the limits (the
//!   law's direction turned too far between samples), the path and free space win: s' exceeds
//!   them least, and the sample is counted. The descent check applies before limiting.
//! - **A base that responds late** (`base_response_time` > 0) gets the command for the pose
//!   where it will act on it: the measured pose advanced along the commands it has still to
//!   act on ([`SampledController::predicted`]).

use crate::control::escape::{EscapePoint, SaddleEscape, Step, Transition};
use crate::control::law::ControlParams;
use crate::control::limits::Limits;
use crate::control::manoeuvre::{v_tilde, Manoeuvre};
use crate::control::scenario::{Scenario, Tolerance};
use crate::model::unicycle::arc;
use crate::model::world::World;
use crate::State;
use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// How the command of one sample is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SampledDesign {
    /// Eq 54 held unchanged (zero-order hold of the paper's law).
    Paper,
    /// Eq 54 retimed per sample, with the escape and watchdog extensions (module docs).
    Retimed,
}

/// Parameters of the sampled controller; all but `design` apply to the retimed design only.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SampledParams {
    /// How a sample's command is chosen: eq 54 held, or retimed.
    pub design: SampledDesign,
    /// ρ: largest relative change of the law's command over one held arc.
    pub max_command_change: f64,
    /// Halvings of s tried before a sample holds still.
    pub max_halvings: u32,
    /// Ṽ after each held arc must be below its maximum over this past window, s.
    pub descent_window: f64,
    /// Step 3 lasts until z is at least this far from S_i, m; a stall this close to a saddle
    /// must end below its value.
    pub exit_radius: f64,
    /// A sample with retiming factor s below this is slow (counts towards a stall).
    pub stall_scale: f64,
    /// In step 1, Ṽ must fall by this fraction of itself every `stall_time` s (at 1 % per second
    /// it takes 100 s per factor e, and reaching a 1 cm tolerance takes about ten such factors).
    pub stall_progress: f64,
    /// The watchdog's window, s.
    pub stall_time: f64,
    /// Longest straight piece of a stall's [`Manoeuvre`], m.
    pub manoeuvre_reach: f64,
}

impl Default for SampledParams {
    fn default() -> Self {
        SampledParams {
            design: SampledDesign::Retimed,
            max_command_change: 1.0,
            max_halvings: 30,
            descent_window: 0.5,
            exit_radius: 0.2,
            stall_scale: 1.0 / 64.0,
            stall_progress: 1e-2,
            stall_time: 1.0,
            manoeuvre_reach: 0.5,
        }
    }
}

/// Points checked for clearance along each held arc, its end included.
pub const ARC_CHECKS: usize = 8;

/// The [`ARC_CHECKS`] points at which holding `u` for `h` from `z` is checked for clearance,
/// evenly spaced in time, the arc's end last.
pub fn arc_checkpoints(z: &State, u: &Vector2<f64>, h: f64) -> impl Iterator<Item = Point2<f64>> {
    let (z, u) = (*z, *u);
    (1..=ARC_CHECKS).map(move |k| {
        let zk = arc(&z, &u, h * k as f64 / ARC_CHECKS as f64);
        Point2::new(zk.x, zk.y)
    })
}

/// Whether holding `u` for `h` from `z` stays in the (inflated) free space, at [`ARC_CHECKS`]
/// points. With a `margin` (m), each point also keeps a disk of that radius free, or is at
/// least as clear as `from` ([`World::clearance`]): a robot already within the margin of an
/// obstacle may move, but not closer to it.
fn arc_is_free(world: &World, z: &State, u: &Vector2<f64>, h: f64, margin: f64, from: f64) -> bool {
    arc_checkpoints(z, u, h).all(|p| {
        let c = world.clearance(&p);
        c > 0.0 && (margin == 0.0 || c >= from || world.disk_is_free(&p, margin))
    })
}

/// Whether holding `u` for `h` from `z` stays in the free space ([`arc_is_free`]), and so does
/// the arc on which the base then stops ([`Limits::stopping_time`]: its response time and its
/// braking at the acceleration limits): a base that lags or cannot stop at once still stops in
/// the free space. Both keep [`Limits::pose_margin`] around them, or get no closer to an
/// obstacle than `z` is: the robot is where its odometry says only up to that margin. For the
/// paper's robot, the held arc alone.
fn arc_is_safe(world: &World, limits: &Limits, z: &State, u: &Vector2<f64>, h: f64) -> bool {
    let (stop, m) = (limits.stopping_time(u), limits.pose_margin);
    let from = if m > 0.0 {
        world.clearance(&Point2::new(z.x, z.y))
    } else {
        0.0
    };
    arc_is_free(world, z, u, h, m, from)
        && (stop == 0.0 || arc_is_free(world, &arc(z, u, h), u, stop, m, from))
}

/// One sample's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampledCommand {
    /// The command to hold, (v, ω).
    pub u: Vector2<f64>,
    /// Ṽ at the sampled state (eq 53).
    pub v: f64,
    /// The retiming factor s (1 for the paper's design; 0 when no held arc qualifies or the
    /// feedback is zero, and only θ̇_d is held).
    pub scale: f64,
    /// The state after holding `u` for h, by the model.
    pub next: State,
    /// Whether `u` is a piece of a stall [`Manoeuvre`], not the law's.
    pub manoeuvre: bool,
}

/// The sampled loop's controller: the supervisor on its own (retimed) clock, and the watchdog.
#[derive(Debug, Clone)]
pub struct SampledController {
    params: SampledParams,
    /// The base's speed and acceleration limits, kept by retiming.
    limits: Limits,
    /// The saddle-escape supervisor of Sect. 3.3, run on [`clock`](Self::clock).
    pub supervisor: SaddleEscape,
    /// The supervisor's time: advances by h per sample.
    pub clock: f64,
    /// Ṽ at the latest samples of the current step, newest last.
    recent: VecDeque<f64>,
    /// How far the held arcs of the latest samples of step 1 or 3 lower Ṽ by the model, newest
    /// last: the watchdog's measure of progress (the law's own, whether or not the base follows).
    planned: VecDeque<f64>,
    /// Consecutive slow samples (s < `stall_scale`) in step 1 or 3.
    slow: usize,
    /// Stall manoeuvres started so far.
    pub stalls: usize,
    /// Saddle escapes (steps 2-4) started so far.
    pub escapes: usize,
    /// The stall manoeuvre under way.
    manoeuvre: Option<Manoeuvre>,
    /// The command held last.
    last_u: Vector2<f64>,
    /// Samples where the limits could not be kept on the law's path (or a manoeuvre's).
    pub accel_exceeded: usize,
    /// The commands of the last `base_response_time` s with their hold times, newest last:
    /// those the base has still to act on ([`predicted`](Self::predicted)).
    in_flight: VecDeque<(f64, Vector2<f64>)>,
}

impl SampledController {
    /// The controller around `supervisor` (whose step 3 gets `exit_radius` in the retimed
    /// design), keeping `limits` (in the retimed design).
    pub fn new(params: SampledParams, limits: Limits, mut supervisor: SaddleEscape) -> Self {
        if params.design == SampledDesign::Retimed {
            supervisor.exit_radius = params.exit_radius;
        }
        SampledController {
            params,
            limits,
            supervisor,
            clock: 0.0,
            recent: VecDeque::new(),
            planned: VecDeque::new(),
            slow: 0,
            stalls: 0,
            escapes: 0,
            manoeuvre: None,
            last_u: Vector2::zeros(),
            accel_exceeded: 0,
            in_flight: VecDeque::new(),
        }
    }

    /// The parameters it was built with.
    pub fn params(&self) -> &SampledParams {
        &self.params
    }

    /// The command being held: the last one [`sample`](Self::sample) returned in the retimed
    /// design. The paper's design does not record it, so there it stays zero.
    pub fn held(&self) -> Vector2<f64> {
        self.last_u
    }

    /// The command at the sampled state `z` of the goal `sc`, to be held for `h` s. With a
    /// base that responds late (`base_response_time` > 0), the command is the one for the
    /// pose where the base will act on it ([`predicted`](Self::predicted)).
    pub fn sample(
        &mut self,
        sc: &Scenario,
        z: &State,
        h: f64,
        on: impl FnMut(Transition),
    ) -> SampledCommand {
        let at = self.predicted(z);
        let cmd = self.sample_at(sc, &at, h, on);
        let delay = self.limits.base_response_time;
        if delay > 0.0 {
            self.in_flight.push_back((h, cmd.u));
            while self.in_flight.len() > 1
                && self.in_flight.iter().skip(1).map(|(h, _)| h).sum::<f64>() >= delay
            {
                self.in_flight.pop_front();
            }
        }
        cmd
    }

    /// Where the base will be when it acts on a command sent now, from the measured pose `z`:
    /// a base whose response time is D (`base_response_time`, its latency plus its lag) acts
    /// on each command about D after it was sent, so over the next D s it runs the commands
    /// of the last D s, each for its hold time (the oldest for what is left of D). The
    /// dead-time predictor of Smith (1957), with the unicycle's exact arcs as the model; `z`
    /// itself for the paper's robot (D = 0).
    pub fn predicted(&self, z: &State) -> State {
        let delay = self.limits.base_response_time;
        if delay <= 0.0 {
            return *z;
        }
        // `sample` keeps only the commands that cover the delay: all but the oldest are run
        // whole, the oldest for what is left.
        let whole: f64 = self.in_flight.iter().skip(1).map(|(h, _)| h).sum();
        self.in_flight
            .iter()
            .enumerate()
            .fold(*z, |z, (i, (h, u))| {
                let t = if i == 0 { h.min(delay - whole) } else { *h };
                arc(&z, u, t.max(0.0))
            })
    }

    /// [`sample`](Self::sample) at the pose `z` the base will act from.
    fn sample_at(
        &mut self,
        sc: &Scenario,
        z: &State,
        h: f64,
        mut on: impl FnMut(Transition),
    ) -> SampledCommand {
        let (control, nf, world) = (&sc.control, &sc.nf, &sc.world);
        if let Some(cmd) = self.manoeuvre_sample(sc, z, h) {
            return cmd;
        }
        let t = self.clock;
        let before = std::mem::discriminant(&self.supervisor.step);
        let mut escapes = 0;
        self.supervisor.advance(t, z, nf, |tr| {
            escapes += usize::from(matches!(tr.to, Step::TurnIn { .. }));
            on(tr)
        });
        self.escapes += escapes;
        if std::mem::discriminant(&self.supervisor.step) != before {
            self.recent.clear();
            self.planned.clear();
        }
        if self.params.design == SampledDesign::Paper {
            let law = self.supervisor.command(control, nf, t, z);
            self.last_u = law.u;
            self.clock += h;
            return SampledCommand {
                u: law.u,
                v: law.v,
                scale: 1.0,
                next: arc(z, &law.u, h),
                manoeuvre: false,
            };
        }
        let alpha_only = ControlParams {
            beta: 0.0,
            ..*control
        };
        let law_params = match self.supervisor.step {
            Step::Descend => control,
            _ => &alpha_only,
        };
        let law = self.supervisor.command(law_params, nf, t, z);
        let bound = self.descent_bound(law.v, h);
        // Eq 54: u = ũ_L + [0, θ̇_d]; only the feedback ũ_L is scaled, θ_d keeps its own time.
        let ff = Vector2::new(0.0, self.supervisor.theta_d(t).1);
        let raw = law.u - ff;
        let mut feedback = raw;
        if matches!(self.supervisor.step, Step::Escape { .. }) && feedback.norm() > 0.0 {
            feedback *= control.k_l / feedback.norm();
        }
        let mut cmd = SampledCommand {
            u: ff,
            v: law.v,
            scale: 0.0,
            next: arc(z, &ff, h),
            manoeuvre: false,
        };
        let mut s = 1.0;
        for _ in 0..=self.params.max_halvings {
            if feedback == Vector2::zeros() {
                break;
            }
            let u = feedback * s + ff;
            if arc_is_safe(world, &self.limits, z, &u, h) {
                let next = arc(z, &u, h);
                let after = self.supervisor.command(law_params, nf, t + h, &next);
                let after_ff = Vector2::new(0.0, self.supervisor.theta_d(t + h).1);
                let change = (after.u - after_ff - raw).norm();
                if after.v < bound && change <= self.params.max_command_change * raw.norm() {
                    cmd = SampledCommand {
                        u,
                        v: law.v,
                        scale: s,
                        next,
                        manoeuvre: false,
                    };
                    break;
                }
            }
            s *= 0.5;
        }
        if cmd.scale > 0.0 {
            self.keep_limits(world, z, &mut cmd, (&feedback, &ff), h);
        } else if !self.limits.kept(&cmd.u, &self.last_u, h) {
            // No held arc qualifies: holding still wins over the acceleration limits.
            self.accel_exceeded += 1;
        }
        self.last_u = cmd.u;
        self.clock += h;
        let next = Point2::new(cmd.next.x, cmd.next.y);
        // Ṽ with the step's heading reference (θ_d is constant in steps 1 and 3, where the
        // watchdog runs).
        let reference = self.supervisor.goal_heading + self.supervisor.theta_d(self.clock).0;
        let drop = law.v - v_tilde(nf, &next, cmd.next.z, reference);
        if let Some(fell) = self.stalled(cmd.scale, law.v, drop, h) {
            self.recent.clear();
            self.planned.clear();
            self.slow = 0;
            self.on_stall(sc, z, law.v, fell / self.params.stall_time);
        }
        cmd
    }

    /// Whether a stall manoeuvre is under way.
    pub fn manoeuvring(&self) -> bool {
        self.manoeuvre.is_some()
    }

    /// The next command of the stall manoeuvre under way, if any; at its end (or if its next
    /// arc is not free) the law takes over again.
    fn manoeuvre_sample(&mut self, sc: &Scenario, z: &State, h: f64) -> Option<SampledCommand> {
        let m = self.manoeuvre.as_mut()?;
        let speed = self.limits.top_speed(sc.control.k_l);
        match m.command(z, h, &self.last_u, speed, &self.limits) {
            Some(u) if arc_is_safe(&sc.world, &self.limits, z, &u, h) => {
                if !self.limits.kept(&u, &self.last_u, h) {
                    self.accel_exceeded += 1;
                }
                let r = Point2::new(z.x, z.y);
                let v = v_tilde(&sc.nf, &r, z.z, self.supervisor.goal_heading);
                self.last_u = u;
                self.clock += h;
                Some(SampledCommand {
                    u,
                    v,
                    scale: 1.0,
                    next: arc(z, &u, h),
                    manoeuvre: true,
                })
            }
            _ => {
                self.manoeuvre = None;
                self.recent.clear();
                self.planned.clear();
                self.slow = 0;
                None
            }
        }
    }

    /// Samples in a window of `secs` at period `h`.
    fn window(secs: f64, h: f64) -> usize {
        ((secs / h).ceil() as usize).max(1)
    }

    /// Records Ṽ = `v` of this sample; the largest Ṽ over the descent window, which the held
    /// arc must end below.
    fn descent_bound(&mut self, v: f64, h: f64) -> f64 {
        let descent = Self::window(self.params.descent_window, h);
        let keep = descent.max(Self::window(self.params.stall_time, h) + 1);
        self.recent.push_back(v);
        while self.recent.len() > keep {
            self.recent.pop_front();
        }
        self.recent
            .iter()
            .rev()
            .take(descent)
            .copied()
            .fold(f64::MIN, f64::max)
    }

    /// Lowers `cmd`'s retiming factor to keep the limits (if any), where the slower arc is
    /// free too; counts the samples no factor keeps within them.
    fn keep_limits(
        &mut self,
        world: &World,
        z: &State,
        cmd: &mut SampledCommand,
        (feedback, ff): (&Vector2<f64>, &Vector2<f64>),
        h: f64,
    ) {
        if !self.limits.any() {
            return;
        }
        let (s, within) = self.limits.retime(feedback, ff, &self.last_u, cmd.scale, h);
        if !within {
            self.accel_exceeded += 1;
        }
        let u = feedback * s + ff;
        if s < cmd.scale && arc_is_safe(world, &self.limits, z, &u, h) {
            cmd.u = u;
            cmd.scale = s;
            cmd.next = arc(z, &u, h);
        }
    }

    /// The stall watchdog, after a sample with retiming factor `scale`, Ṽ = `v` and a held arc
    /// that lowers Ṽ by `drop` (by the model): in step 1 or 3, too many slow samples, or the arcs of
    /// the last `stall_time` lowering Ṽ by less than `stall_progress` of itself. Then how far
    /// they lowered it (0 if the window is not yet full).
    fn stalled(&mut self, scale: f64, v: f64, drop: f64, h: f64) -> Option<f64> {
        if !matches!(self.supervisor.step, Step::Descend | Step::Escape { .. }) {
            return None;
        }
        let n = Self::window(self.params.stall_time, h);
        let fell = (self.planned.len() >= n).then(|| self.planned.iter().sum::<f64>());
        self.planned.push_back(drop);
        while self.planned.len() > n {
            self.planned.pop_front();
        }
        let no_progress = fell.is_some_and(|f| f <= self.params.stall_progress * v);
        self.slow = if scale < self.params.stall_scale {
            self.slow + 1
        } else {
            0
        };
        (self.slow >= n || no_progress).then(|| fell.unwrap_or(0.0).max(0.0))
    }

    /// A saddle within `exit_radius` of `z` whose value Ṽ = `v` exceeds.
    fn saddle_near(&self, z: &State, v: f64) -> Option<EscapePoint> {
        let r = Point2::new(z.x, z.y);
        self.supervisor
            .saddles
            .iter()
            .copied()
            .find(|s| (r - s.position).norm() < self.params.exit_radius && v > s.value)
    }

    /// The watchdog's recovery in step 1 or 3, where the law lowered Ṽ = `v` at `rate` per
    /// second: a [`Manoeuvre`] from `z` that ends below Ṽ and lowers it faster; in step 1 also
    /// below the value of a saddle within `exit_radius`, in step 3 below the value of the
    /// saddle it escapes from (the end of step 3 the law did not reach: far from the goal the
    /// heading term is too weak to turn the robot onto the saddle's way down). With the escape
    /// off, none: the paper's law alone.
    fn on_stall(&mut self, sc: &Scenario, z: &State, v: f64, rate: f64) {
        if !self.supervisor.params.enabled {
            return;
        }
        let bound = match self.supervisor.step {
            Step::Descend => self.saddle_near(z, v).map_or(v, |s| s.value.min(v)),
            Step::Escape { saddle, .. } => self.supervisor.saddles[saddle].value.min(v),
            _ => return,
        };
        let (nf, world, gh) = (&sc.nf, &sc.world, self.supervisor.goal_heading);
        let speed = self.limits.top_speed(sc.control.k_l);
        // The drive brakes within the limits by itself (Manoeuvre::command); a base that lags
        // goes on for its response time after that: keep that much clear beyond its end, and
        // the odometry's error.
        let margin = speed[0] * self.limits.base_response_time + self.limits.pose_margin;
        let plan = Manoeuvre::plan(nf, world, &self.params, speed, margin, z, gh, bound);
        if let Some(m) = plan.filter(|m| m.v_start - m.v_end > rate * m.duration) {
            self.stalls += 1;
            self.manoeuvre = Some(m);
        }
    }

    /// The closed loop predicted from `z` by this controller (continued on a copy): poses
    /// every 1/`rate` s for up to `horizon` s, ending early within `tolerance` of the goal.
    /// Each command is taken to act at once (the commands in flight are not replayed).
    pub fn predict(
        &self,
        sc: &Scenario,
        z: &State,
        rate: f64,
        horizon: f64,
        tolerance: Tolerance,
    ) -> Vec<State> {
        let mut ctl = self.clone();
        let h = 1.0 / rate;
        let n = (horizon * rate).ceil() as usize;
        let mut out = Vec::with_capacity(n + 1);
        let mut z = *z;
        out.push(z);
        for _ in 0..n {
            let near = tolerance.contains(sc.goal_errors(self.supervisor.goal_heading, &z));
            if near || !sc.world.is_free(&Point2::new(z.x, z.y)) {
                break;
            }
            z = ctl.sample_at(sc, &z, h, |_| {}).next;
            out.push(z);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::escape::EscapeParams;
    use crate::control::ControllerConfig;
    use crate::model::world::World;

    fn case2(design: SampledDesign, escape: bool) -> Scenario {
        let w = World::from_yaml(include_str!("../../config/worlds/case2.yaml")).unwrap();
        let g = w.goal.unwrap();
        let cfg = ControllerConfig {
            escape: EscapeParams {
                enabled: escape,
                ..EscapeParams::default()
            },
            sampled: SampledParams {
                design,
                ..SampledParams::default()
            },
            ..ControllerConfig::default()
        };
        Scenario::from_config(w, g, cfg).unwrap()
    }

    #[test]
    fn the_held_command_is_the_last_one_sampled_in_both_designs() {
        for design in [SampledDesign::Paper, SampledDesign::Retimed] {
            let sc = case2(design, true);
            let z = State::new(3.5, 3.5, 0.0);
            let mut ctl = sc.sampled_controller(sc.goal_heading(z.z));
            let c = ctl.sample(&sc, &z, 0.02, |_| {});
            assert!(c.u.norm() > 0.0, "{design:?}");
            assert_eq!(ctl.held(), c.u, "{design:?}");
        }
    }

    #[test]
    fn a_late_base_is_commanded_for_the_pose_it_will_act_from() {
        let w = World::from_yaml(include_str!("../../config/worlds/case2.yaml")).unwrap();
        let g = w.goal.unwrap();
        let cfg = ControllerConfig {
            limits: Limits {
                base_response_time: 0.05,
                ..Limits::NONE
            },
            ..ControllerConfig::default()
        };
        let sc = Scenario::from_config(w, g, cfg).unwrap();
        let z = State::new(3.5, 3.5, 0.0);
        let mut ctl = sc.sampled_controller(sc.goal_heading(z.z));
        // Nothing in flight yet: the measured pose.
        assert_eq!(ctl.predicted(&z), z);
        let h = 0.02;
        let us: Vec<_> = (0..4).map(|_| ctl.sample(&sc, &z, h, |_| {}).u).collect();
        assert!(us.iter().all(|u| u.norm() > 0.0));
        // Over the next 0.05 s the base runs the commands of the last 0.05 s, oldest first:
        // 0.01 s of the second, then the third and the fourth for their hold times.
        let expect = arc(&arc(&arc(&z, &us[1], 0.01), &us[2], h), &us[3], h);
        assert!((ctl.predicted(&z) - expect).norm() < 1e-12);
        // The command sampled now is the law's at that pose, not at the measured one.
        let at = ctl.predicted(&z);
        let mut fresh = ctl.clone();
        let got = ctl.sample(&sc, &z, h, |_| {}).u;
        assert_eq!(got, fresh.sample_at(&sc, &at, h, |_| {}).u);
        // The paper's robot responds at once: its pose is the measured one.
        let mut ideal = case2(SampledDesign::Retimed, true).sampled_controller(0.0);
        ideal.sample(&case2(SampledDesign::Retimed, true), &z, h, |_| {});
        assert_eq!(ideal.predicted(&z), z);
    }

    #[test]
    fn with_the_escape_off_a_stall_starts_no_escape() {
        let z = State::new(3.5, 3.5, 0.0);
        for (escape, escaping) in [(false, false), (true, true)] {
            let sc = case2(SampledDesign::Retimed, escape);
            let mut ctl = sc.sampled_controller(sc.goal_heading(z.z));
            let v = sc.nf.v(&nalgebra::Vector3::new(z.x, z.y, 0.0));
            ctl.on_stall(&sc, &z, v, 0.0);
            assert_eq!(ctl.manoeuvring(), escaping, "escape {escape}");
            assert_eq!(ctl.stalls, usize::from(escaping));
        }
    }

    /// With a pose margin, an arc may not come closer to an obstacle than the margin, but a
    /// robot already inside it may move away (and not closer).
    #[test]
    fn arcs_keep_the_pose_margin_or_move_away_from_the_obstacle() {
        let w = World::from_yaml(include_str!("../../config/worlds/case2.yaml")).unwrap();
        // A point 8 mm off an obstacle's corner (on its surface at (3.0944, -1.9182)).
        let c = |x: f64, y: f64| w.clearance(&Point2::new(x, y));
        let (x0, y0) = (3.0944, -1.9182);
        let d = 1e-6;
        let g = Vector2::new(c(x0 + d, y0) - c(x0 - d, y0), c(x0, y0 + d) - c(x0, y0 - d));
        let n = g / g.norm();
        let p = Point2::new(x0, y0) + n * 0.008;
        let away = n.y.atan2(n.x);
        let limits = Limits {
            pose_margin: 0.015,
            ..Limits::NONE
        };
        // 5 mm in 0.05 s, towards the obstacle and away from it.
        let u = Vector2::new(0.1, 0.0);
        let towards = State::new(p.x, p.y, away + std::f64::consts::PI);
        let from = State::new(p.x, p.y, away);
        let end = arc(&towards, &u, 0.05);
        assert!(w.is_free(&Point2::new(end.x, end.y)));
        assert!(arc_is_safe(&w, &Limits::NONE, &towards, &u, 0.05));
        assert!(!arc_is_safe(&w, &limits, &towards, &u, 0.05));
        assert!(arc_is_safe(&w, &limits, &from, &u, 0.05));
        // Further out than the margin, towards it is fine again.
        let far = State::new(
            p.x + n.x * 0.03,
            p.y + n.y * 0.03,
            away + std::f64::consts::PI,
        );
        assert!(arc_is_safe(&w, &limits, &far, &u, 0.05));
    }
}
