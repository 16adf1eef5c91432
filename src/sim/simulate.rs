//! Closed-loop runs without ROS: adaptive (reference) and sampled with the command held.

use crate::control::escape::{SaddleEscape, Step, Transition};
use crate::control::sampled::{arc_checkpoints, SampledController, ARC_CHECKS};
pub use crate::control::Scenario;
use crate::control::{Feedback, GoalCheck, Tolerance, DEFAULT_GOAL_CHECK_SAMPLES};
use crate::model::unicycle::{arc, velocity};
use crate::sim::base::{Base, Odometry, RobotProfile};
use crate::sim::ode::{locate_crossing, Integrator, Tolerances};
use crate::sim::switching::Switching;
use crate::State;
use nalgebra::{Point2, Vector2};
use serde::Serialize;

/// How the loop is closed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// Continuous time: DOPRI5, and RODAS4 where the loop is stiff ([`Switching`]), with the
    /// supervisor's switches located on the dense output.
    Adaptive(Tolerances),
    /// Command computed at `rate` Hz and held; the robot moves on exact arcs.
    Sampled {
        /// Commands per second, Hz; each is held 1/`rate` s.
        rate: f64,
    },
}

/// Run options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    /// Continuous time or sampled.
    pub mode: Mode,
    /// Longest run, s.
    pub t_max: f64,
    /// Position tolerance of "reached", m.
    pub xy_tolerance: f64,
    /// Heading tolerance of "reached", rad.
    pub yaw_tolerance: f64,
    /// Keep a sample at most this often (s); 0 keeps every step, `None` keeps none.
    pub record_dt: Option<f64>,
    /// The base the sampled loop drives and its odometry ([`RobotProfile`]); the ideal one
    /// (the default) follows every command at once and exactly, with exact odometry.
    pub robot: RobotProfile,
    /// The odometry's errors are drawn from this and the start.
    pub seed: u64,
    /// With a non-ideal robot: odometry messages in a row within the declared tolerances
    /// before the controller declares success ([`GoalCheck`]).
    pub goal_check_samples: u32,
}

impl SimOptions {
    /// The tolerances of "reached".
    pub fn tolerance(&self) -> Tolerance {
        Tolerance {
            xy: self.xy_tolerance,
            yaw: self.yaw_tolerance,
        }
    }
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            mode: Mode::Adaptive(Tolerances::default()),
            t_max: 400.0,
            xy_tolerance: 0.01,
            yaw_tolerance: 0.01,
            record_dt: None,
            robot: RobotProfile::default(),
            seed: 0,
            goal_check_samples: DEFAULT_GOAL_CHECK_SAMPLES,
        }
    }
}

/// One recorded instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    /// Time since the start, s.
    pub t: f64,
    /// Position z1, m.
    pub x: f64,
    /// Position z2, m.
    pub y: f64,
    /// Heading θ, rad, continuous (not wrapped).
    pub theta: f64,
    /// Forward speed u1 commanded, m/s.
    pub u1: f64,
    /// Turn rate u2 commanded, rad/s.
    pub u2: f64,
    /// Ṽ (eq 53).
    pub v_tilde: f64,
    /// θ_d (eqs 56-57), relative to the goal heading.
    pub theta_d: f64,
    /// The supervisor's step, 1-4.
    pub step: u8,
    /// The sampled controller's retiming factor s (1 in continuous time).
    pub scale: f64,
    /// Whether the command is a piece of the sampled controller's stall manoeuvre.
    pub manoeuvre: bool,
}

/// What `navfield simulate` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// Whether the run ended within the tolerances, without a collision.
    pub reached: bool,
    /// First time within the tolerances, s (located on the dense output in adaptive runs, at
    /// a sample in sampled runs); `None` if never.
    pub time_to_goal_s: Option<f64>,
    /// When the controller declared success, s (runs with a non-ideal robot, on its odometry;
    /// `None` otherwise): where the true pose was outside the tolerances then, the run has
    /// this time but no `time_to_goal_s` and is not `reached`.
    pub declared_s: Option<f64>,
    /// Distance from the goal position at the end, m.
    pub final_position_error_m: f64,
    /// |θ - θ_goal| at the end, rad, with θ_goal unwrapped against the start heading.
    pub final_heading_error_rad: f64,
    /// Least min_i O_i(r) met (obstacle functions of eq 33, inflated; no unit): <= 0 is a
    /// collision.
    pub min_obstacle_value: f64,
    /// Whether the path left the inflated free space; the run stops there.
    pub collided: bool,
    /// Times step 1 went to step 2 for a saddle (z in R_i with V(z) > V(z_si)).
    pub saddle_entries: usize,
    /// [start, end] of each step 3 at a saddle, s (one still open ends at `t_end`).
    pub escape_intervals: Vec<[f64; 2]>,
    /// Visited states where Ṽ rose by more than [`V_TILDE_ROUNDOFF`] (relative) over the
    /// previous one; eq 55 says it never rises.
    pub v_tilde_increases: usize,
    /// Stall manoeuvres started by the sampled controller's watchdog.
    pub stall_escapes: usize,
    /// Largest |u1| commanded, m/s.
    pub max_abs_u1: f64,
    /// Largest |u2| commanded, rad/s.
    pub max_abs_u2: f64,
    /// Largest |Δu1|/h between held commands, m/s² (sampled runs; 0 otherwise).
    pub max_commanded_linear_accel: f64,
    /// Largest |Δu2|/h between held commands, rad/s² (sampled runs; 0 otherwise).
    pub max_commanded_angular_accel: f64,
    /// Samples where the limits could not be kept on the path.
    pub accel_exceeded: usize,
    /// Time the run stopped, s: settled within a tenth of the tolerances, collided, `t_max`,
    /// or a failed integration (or [`MAX_ADAPTIVE_STEPS`] spent).
    pub t_end: f64,
    /// Accepted integrator steps (adaptive) or held commands (sampled).
    pub steps: usize,
    /// Wall-clock time of the run, ms.
    pub wall_ms: f64,
}

/// An increase of Ṽ beyond this (relative) is counted as a violation of eq 55.
pub const V_TILDE_ROUNDOFF: f64 = 1e-9;

/// Most integrator steps of one continuous run; the run stops there (`t_end` before `t_max`,
/// not reached). Case 1 takes 4,460. A run that needs this many sits where the law is not
/// smooth: next to the set H of Sect. 2.2 with ‖Bᵀ∇V‖ small, the √g of eq 43 makes ∂f/∂y grow
/// without bound (in one random world the Jacobian's largest eigenvalue went from -7e3 to -1e6
/// as the difference step shrank from 1e-4 to 1e-8), and both methods' steps fall to
/// microseconds while the robot creeps.
pub const MAX_ADAPTIVE_STEPS: usize = 2_000_000;

/// How far inside the tolerances the offline loop's controller declares success, in standard
/// deviations of the odometry's noise, as README "On a real robot" advises a user to set a
/// navigator's tolerances: with [`DEFAULT_GOAL_CHECK_SAMPLES`] messages in a row inside, a
/// pose on the tolerance passes a window of three with probability Φ(-2)³ ≈ 1.2e-5.
pub const DECLARE_MARGIN: f64 = 2.0;

/// Book-keeping shared by both modes.
struct Recorder<'a> {
    sc: &'a Scenario,
    opts: &'a SimOptions,
    goal_heading: f64,
    samples: Vec<Sample>,
    last_rec: f64,
    s: RunSummary,
    last_v: Option<f64>,
    escape_open: Option<f64>,
    scale: f64,
    manoeuvre: bool,
}

impl<'a> Recorder<'a> {
    fn new(sc: &'a Scenario, opts: &'a SimOptions, goal_heading: f64) -> Self {
        Recorder {
            sc,
            opts,
            goal_heading,
            samples: Vec::new(),
            last_rec: f64::NEG_INFINITY,
            s: RunSummary {
                reached: false,
                time_to_goal_s: None,
                declared_s: None,
                final_position_error_m: f64::NAN,
                final_heading_error_rad: f64::NAN,
                min_obstacle_value: f64::INFINITY,
                collided: false,
                saddle_entries: 0,
                escape_intervals: Vec::new(),
                v_tilde_increases: 0,
                stall_escapes: 0,
                max_abs_u1: 0.0,
                max_abs_u2: 0.0,
                max_commanded_linear_accel: 0.0,
                max_commanded_angular_accel: 0.0,
                accel_exceeded: 0,
                t_end: 0.0,
                steps: 0,
                wall_ms: 0.0,
            },
            last_v: None,
            escape_open: None,
            scale: 1.0,
            manoeuvre: false,
        }
    }

    /// Whether the run drives a non-ideal robot (sampled runs only).
    fn plant(&self) -> bool {
        matches!(self.opts.mode, Mode::Sampled { .. }) && !self.opts.robot.is_ideal()
    }

    fn errors(&self, z: &State) -> (f64, f64) {
        self.sc.goal_errors(self.goal_heading, z)
    }

    fn within(&self, z: &State) -> bool {
        self.opts.tolerance().contains(self.errors(z))
    }

    /// The controller declared success at `t`: the time to goal is that time (the true pose is
    /// judged at the end).
    fn declared(&mut self, t: f64) {
        self.s.declared_s = Some(t);
    }

    /// Settled well inside the tolerances: the run can stop.
    fn settled(&self, z: &State) -> bool {
        self.opts.tolerance().scaled(0.1).contains(self.errors(z))
    }

    fn transition(&mut self, tr: Transition) {
        match (tr.from, tr.to) {
            (Step::Descend, Step::TurnIn { .. }) => self.s.saddle_entries += 1,
            (_, Step::Escape { .. }) => self.escape_open = Some(tr.t),
            (Step::Escape { .. }, _) => {
                if let Some(t0) = self.escape_open.take() {
                    self.s.escape_intervals.push([t0, tr.t]);
                }
            }
            _ => {}
        }
    }

    /// Records the state at time `t` and the command there; false once the run must stop (collision).
    fn visit(
        &mut self,
        t: f64,
        z: &State,
        sup: &SaddleEscape,
        sup_t: f64,
        fb: &Feedback,
        force: bool,
    ) -> bool {
        let clearance = self.sc.world.clearance(&Point2::new(z.x, z.y));
        self.s.min_obstacle_value = self.s.min_obstacle_value.min(clearance);
        let (th_d, _) = sup.theta_d(sup_t);
        if let Some(prev) = self.last_v {
            if fb.v > prev + V_TILDE_ROUNDOFF * prev.max(1e-300) + 1e-300 {
                self.s.v_tilde_increases += 1;
            }
        }
        self.last_v = Some(fb.v);
        self.s.max_abs_u1 = self.s.max_abs_u1.max(fb.u.x.abs());
        self.s.max_abs_u2 = self.s.max_abs_u2.max(fb.u.y.abs());
        let keep = match self.opts.record_dt {
            None => false,
            Some(dt) => force || t - self.last_rec >= dt,
        };
        if keep {
            self.last_rec = t;
            self.samples.push(Sample {
                t,
                x: z.x,
                y: z.y,
                theta: z.z,
                u1: fb.u.x,
                u2: fb.u.y,
                v_tilde: fb.v,
                theta_d: th_d,
                step: sup.step.number(),
                scale: self.scale,
                manoeuvre: self.manoeuvre,
            });
        }
        if self.s.time_to_goal_s.is_none() && self.within(z) && !self.plant() {
            self.s.time_to_goal_s = Some(t);
        }
        if clearance <= 0.0 {
            self.s.collided = true;
            return false;
        }
        true
    }

    fn finish(
        mut self,
        t: f64,
        z: &State,
        steps: usize,
        started: std::time::Instant,
    ) -> (RunSummary, Vec<Sample>) {
        if let Some(t0) = self.escape_open.take() {
            self.s.escape_intervals.push([t0, t]);
        }
        let (p, h) = self.errors(z);
        self.s.final_position_error_m = p;
        self.s.final_heading_error_rad = h;
        if self.plant() {
            // Arrived when the controller declared success with the true pose within the
            // tolerances.
            self.s.time_to_goal_s = self.s.declared_s.filter(|_| self.within(z));
        }
        self.s.reached = !self.s.collided && self.within(z) && self.s.time_to_goal_s.is_some();
        self.s.t_end = t;
        self.s.steps = steps;
        self.s.wall_ms = started.elapsed().as_secs_f64() * 1e3;
        (self.s, self.samples)
    }
}

/// Runs one closed loop from `start`.
pub fn simulate(sc: &Scenario, start: &State, opts: &SimOptions) -> (RunSummary, Vec<Sample>) {
    let started = std::time::Instant::now();
    let goal_heading = sc.goal_heading(start.z);
    let mut rec = Recorder::new(sc, opts, goal_heading);
    let mut sup = sc.supervisor(goal_heading);
    sup.advance(0.0, start, &sc.nf, |tr| rec.transition(tr));
    let (t, z, steps) = match opts.mode {
        Mode::Sampled { rate } => run_sampled(sc, opts, &mut rec, sup, *start, rate),
        Mode::Adaptive(tol) => {
            let solver = Switching::new(0.0, *start, tol);
            run_adaptive(sc, opts, &mut rec, sup, *start, solver)
        }
    };
    rec.finish(t, &z, steps, started)
}

/// The sampled-data loop: a command held for 1/`rate` s; returns the last time, the true
/// state and the number of samples. With the ideal robot the command is followed on its exact
/// arc and the run stops settled within a tenth of the tolerances. With another
/// [`RobotProfile`] the base follows it through its latency, limits and lag (in substeps of at
/// most 5 ms), the controller sees the odometry (noisy; a lost message leaves the command held
/// one more period), and the run stops when the odometry is within the tolerances less
/// [`DECLARE_MARGIN`] standard deviations of its noise (at most halved) for
/// `goal_check_samples` messages in a row, as a navigator with those tolerances declares success: `reached` then judges the true
/// pose there against the tolerances.
fn run_sampled(
    sc: &Scenario,
    opts: &SimOptions,
    rec: &mut Recorder,
    sup: SaddleEscape,
    mut z: State,
    rate: f64,
) -> (f64, State, usize) {
    let (mut t, mut steps) = (0.0, 0);
    let dt = 1.0 / rate;
    let mut ctl = SampledController::new(sc.sampled, sc.limits, sup);
    let mut last_u: Vector2<f64> = Vector2::zeros();
    let plant = !opts.robot.is_ideal();
    let mut base = Base::new(opts.robot);
    let seed = [z.x, z.y, z.z]
        .iter()
        .fold(opts.seed, |h, c| h.rotate_left(17) ^ c.to_bits());
    let mut odometry = Odometry::new(opts.robot, seed);
    let mut fb = Feedback::default();
    let substeps = (dt / 0.005).ceil().max(1.0) as usize;
    let tol = opts.tolerance();
    let declare = Tolerance {
        xy: (tol.xy - DECLARE_MARGIN * opts.robot.odom_noise_xy).max(0.5 * tol.xy),
        yaw: (tol.yaw - DECLARE_MARGIN * opts.robot.odom_noise_yaw).max(0.5 * tol.yaw),
    };
    let mut check = GoalCheck::new(opts.goal_check_samples);
    loop {
        let seen = if plant { odometry.measure(&z) } else { Some(z) };
        match seen {
            // The odometry has been within the tolerances for long enough: the controller
            // declares success.
            Some(q) if plant && steps > 0 && check.observe(t, declare.contains(rec.errors(&q))) => {
                rec.declared(t);
                break;
            }
            Some(q) => {
                let cmd = ctl.sample(sc, &q, dt, |tr| rec.transition(Transition { t, ..tr }));
                fb = Feedback {
                    u: cmd.u,
                    v: cmd.v,
                    ..Default::default()
                };
                rec.scale = cmd.scale;
                rec.manoeuvre = cmd.manoeuvre;
                base.command(t, cmd.u);
            }
            // Lost: the command stays held.
            None => {}
        }
        rec.s.stall_escapes = ctl.stalls;
        rec.s.accel_exceeded = ctl.accel_exceeded;
        let s = &mut rec.s;
        s.max_commanded_linear_accel = s
            .max_commanded_linear_accel
            .max((fb.u.x - last_u.x).abs() / dt);
        s.max_commanded_angular_accel = s
            .max_commanded_angular_accel
            .max((fb.u.y - last_u.y).abs() / dt);
        last_u = fb.u;
        if !rec.visit(t, &z, &ctl.supervisor, ctl.clock, &fb, steps == 0) {
            break;
        }
        if t >= opts.t_max - 0.5 * dt || (!plant && rec.settled(&z)) {
            break;
        }
        if plant {
            // The base's motion, its clearance at every substep.
            let h = dt / substeps as f64;
            for k in 0..substeps {
                z = base.advance(&z, t + k as f64 * h, h);
                let c = sc.world.clearance(&Point2::new(z.x, z.y));
                rec.s.min_obstacle_value = rec.s.min_obstacle_value.min(c);
            }
        } else {
            // Clearance along the arc, not only at its ends (the end is visited next).
            for p in arc_checkpoints(&z, &fb.u, dt).take(ARC_CHECKS - 1) {
                let c = sc.world.clearance(&p);
                rec.s.min_obstacle_value = rec.s.min_obstacle_value.min(c);
            }
            z = arc(&z, &fb.u, dt);
        }
        if rec.s.min_obstacle_value <= 0.0 {
            rec.s.collided = true;
            break;
        }
        steps += 1;
        t = steps as f64 * dt;
    }
    (t, z, steps)
}

/// The continuous law, integrated by `solver` with its switches located on the dense output;
/// returns the last time, state and the number of accepted steps.
fn run_adaptive<I: Integrator>(
    sc: &Scenario,
    opts: &SimOptions,
    rec: &mut Recorder,
    mut sup: SaddleEscape,
    mut z: State,
    mut solver: I,
) -> (f64, State, usize) {
    let (mut t, mut steps) = (0.0, 0);
    let fb = sup.command(&sc.control, &sc.nf, t, &z);
    if !rec.visit(t, &z, &sup, t, &fb, true) {
        return (t, z, steps);
    }
    solver.set_max_step(0.05);
    let mut g0 = sup.switch_function(t, &z, &sc.nf);
    while t < opts.t_max && !rec.settled(&z) {
        if steps >= MAX_ADAPTIVE_STEPS {
            log::warn!(
                "integration stopped at t = {t}: {steps} steps (the law is not smooth here; see simulate::MAX_ADAPTIVE_STEPS)"
            );
            break;
        }
        let t_stop = sup
            .next_time_event()
            .map_or(opts.t_max, |te| te.min(opts.t_max));
        // θ_d changes with time only in the turns (eqs 56-57).
        solver.set_time_dependent(sup.next_time_event().is_some());
        // The law at the last stage evaluated: the accepted step's end (FSAL).
        let mut last: Option<(f64, State, Feedback)> = None;
        let step = {
            let sup = &sup;
            let mut rhs = |t: f64, y: &State| {
                let fb = sup.command(&sc.control, &sc.nf, t, y);
                last = Some((t, *y, fb));
                velocity(y, &fb.u)
            };
            match solver.step(&mut rhs, t_stop) {
                Ok(s) => s,
                Err(e) => {
                    log::warn!("integration stopped at t = {t}: {e}");
                    break;
                }
            }
        };
        steps += 1;
        let g1 = sup.switch_function(step.t1, &step.y1, &sc.nf);
        let (t_end, z_end, switched) = if g1 <= 0.0 && g0 > 0.0 && sup.next_time_event().is_none() {
            let mut g = |tt: f64, y: &State| sup.switch_function(tt, y, &sc.nf);
            let tc = locate_crossing(&step, &mut g, g0, g1, 1e-12);
            (tc, step.dense(tc), true)
        } else {
            (step.t1, step.y1, g1 <= 0.0)
        };
        // The first time within tolerance, located on the dense output.
        if rec.s.time_to_goal_s.is_none() && rec.within(&z_end) {
            let mut g = |_: f64, y: &State| opts.tolerance().excess(rec.errors(y));
            let a = g(step.t0, &step.y0);
            let b = g(t_end, &z_end);
            if a > 0.0 && b <= 0.0 {
                let tg = locate_crossing(&step, &mut g, a, b, 1e-9);
                rec.s.time_to_goal_s = Some(tg.min(t_end));
            }
        }
        t = t_end;
        z = z_end;
        if switched {
            sup.advance(t, &z, &sc.nf, |tr| rec.transition(tr));
            solver.restart(t, z);
        }
        let fb = match last {
            Some((tl, zl, fb)) if !switched && tl == t && zl == z => fb,
            _ => sup.command(&sc.control, &sc.nf, t, &z),
        };
        if !rec.visit(t, &z, &sup, t, &fb, switched) {
            break;
        }
        g0 = if !switched && t == step.t1 && z == step.y1 {
            g1
        } else {
            sup.switch_function(t, &z, &sc.nf)
        };
    }
    (t, z, steps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::ControllerConfig;
    use crate::model::world::World;
    use crate::sim::ode::Dopri5;

    fn paper_case(file: &str) -> (Scenario, State) {
        let w = World::from_yaml(file).unwrap();
        let (goal, start) = (w.goal.unwrap(), w.start.unwrap());
        (
            Scenario::from_config(w, goal, ControllerConfig::default()).unwrap(),
            start,
        )
    }

    fn adaptive_with<I: Integrator>(sc: &Scenario, start: &State, solver: I) -> RunSummary {
        let opts = SimOptions::default();
        let goal_heading = sc.goal_heading(start.z);
        let mut rec = Recorder::new(sc, &opts, goal_heading);
        let mut sup = sc.supervisor(goal_heading);
        sup.advance(0.0, start, &sc.nf, |tr| rec.transition(tr));
        let (t, z, steps) = run_adaptive(sc, &opts, &mut rec, sup, *start, solver);
        rec.finish(t, &z, steps, std::time::Instant::now()).0
    }

    /// The switching integrator gives DOPRI5's run within the tolerances' reach, in Case 1
    /// (stiff in step 3: RODAS4 takes most of it) and Case 2 (never stiff: DOPRI5 throughout,
    /// the same steps), with far fewer steps where the loop is stiff.
    #[test]
    fn switching_to_rodas4_keeps_dopri5s_runs_with_fewer_steps() {
        for (file, stiff) in [
            (include_str!("../../config/worlds/case1.yaml"), true),
            (include_str!("../../config/worlds/case2.yaml"), false),
        ] {
            let (sc, start) = paper_case(file);
            let tol = Tolerances::default();
            let explicit = adaptive_with(&sc, &start, Dopri5::new(0.0, start, tol));
            let switching = adaptive_with(&sc, &start, Switching::new(0.0, start, tol));
            assert!(explicit.reached && switching.reached);
            assert_eq!(switching.v_tilde_increases, 0);
            assert_eq!(explicit.saddle_entries, switching.saddle_entries);
            let (a, b) = (
                explicit.time_to_goal_s.unwrap(),
                switching.time_to_goal_s.unwrap(),
            );
            assert!((a - b).abs() < 1e-2, "time to goal {a} vs {b}");
            assert_eq!(
                explicit.escape_intervals.len(),
                switching.escape_intervals.len()
            );
            for (p, q) in explicit
                .escape_intervals
                .iter()
                .zip(&switching.escape_intervals)
            {
                assert!((p[0] - q[0]).abs() < 1e-6, "escape starts {p:?} vs {q:?}");
                assert!((p[1] - q[1]).abs() < 1e-2, "escape ends {p:?} vs {q:?}");
            }
            if stiff {
                assert!(
                    switching.steps * 10 < explicit.steps,
                    "{} steps against DOPRI5's {}",
                    switching.steps,
                    explicit.steps
                );
            } else {
                assert_eq!(switching.steps, explicit.steps);
            }
        }
    }
}
