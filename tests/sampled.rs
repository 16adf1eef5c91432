//! The sampled-data controller (src/sampled.rs): what the paper's held law fails at, and what
//! the retimed design guarantees instead.

use navfield::control::{ControllerConfig, Limits};
use navfield::critical::Warning;
use navfield::params::{ParamError, Value};
use navfield::sampled::{SampledDesign, SampledParams};
use navfield::simulate::{simulate, Mode, RunSummary, Sample, Scenario, SimOptions};
use navfield::sweep::{random_starts, sweep};
use navfield::State;

mod common;
use common::world;

fn scenario(name: &str, goal: Option<State>, design: SampledDesign) -> Scenario {
    with_sampled(
        name,
        goal,
        SampledParams {
            design,
            ..SampledParams::default()
        },
    )
}

fn with_sampled(name: &str, goal: Option<State>, sampled: SampledParams) -> Scenario {
    let w = world(name);
    let g = goal.unwrap_or(w.goal.unwrap());
    let cfg = ControllerConfig {
        sampled,
        ..ControllerConfig::default()
    };
    Scenario::from_config(w, g, cfg).unwrap()
}

fn run(sc: &Scenario, start: State, rate: f64, record: bool) -> (RunSummary, Vec<Sample>) {
    let opts = SimOptions {
        mode: Mode::Sampled { rate },
        record_dt: record.then_some(0.0),
        ..SimOptions::default()
    };
    simulate(sc, &start, &opts)
}

/// Samples k with z_{k+2} = z_k while the command is not zero: the frozen 2-cycle.
fn two_cycles(samples: &[Sample]) -> usize {
    samples
        .windows(3)
        .filter(|w| {
            let d =
                (w[2].x - w[0].x).abs() + (w[2].y - w[0].y).abs() + (w[2].theta - w[0].theta).abs();
            d < 1e-12 && (w[0].u1.abs() + w[0].u2.abs()) > 1e-9
        })
        .count()
}

#[test]
fn case1_papers_start_escapes_and_arrives_where_the_held_paper_law_freezes() {
    let start = State::new(-3.85, 0.0, 0.0);
    let paper = scenario("case1.yaml", None, SampledDesign::Paper);
    let (r, s) = run(&paper, start, 50.0, true);
    assert!(!r.reached, "{r:?}");
    assert!(two_cycles(&s) > 1000, "{}", two_cycles(&s));
    let sc = scenario("case1.yaml", None, SampledDesign::Retimed);
    for rate in [10.0, 20.0, 50.0, 100.0] {
        let (r, s) = run(&sc, start, rate, true);
        assert!(r.reached && !r.collided, "{rate} Hz: {r:?}");
        assert_eq!(two_cycles(&s), 0, "{rate} Hz");
        // The start is on the saddle's stable manifold, where Ṽ falls ever more slowly: the
        // watchdog's manoeuvres take the robot past the saddle before it reaches R_i.
        assert!((1..=10).contains(&r.stall_escapes), "{rate} Hz: {r:?}");
        assert!(r.final_position_error_m < 0.01 && r.final_heading_error_rad < 0.01);
    }
}

#[test]
fn a_start_inside_r_i_takes_the_papers_escape_in_the_sampled_loop() {
    // 5 mm from Case 1's saddle at (-3.362, 0), inside R_i (τ = 1 cm).
    let sc = scenario("case1.yaml", None, SampledDesign::Retimed);
    for rate in [20.0, 50.0] {
        let (r, _) = run(&sc, State::new(-3.357, 0.0, 0.0), rate, false);
        assert!(r.reached && !r.collided, "{rate} Hz: {r:?}");
        assert_eq!(r.saddle_entries, 1, "{rate} Hz: {r:?}");
        // It left the saddle along θ_s by at least the exit radius.
        assert_eq!(r.escape_intervals.len(), 1, "{rate} Hz: {r:?}");
    }
}

/// Runs from `start` at 20 and 50 Hz: each arrives with no collision, with at least one and at
/// most `most` stall manoeuvres.
fn arrives_after_manoeuvres(sc: &Scenario, start: State, most: usize) {
    for rate in [20.0, 50.0] {
        let (r, _) = run(sc, start, rate, false);
        assert!(r.reached && !r.collided, "{rate} Hz: {r:?}");
        assert!((1..=most).contains(&r.stall_escapes), "{rate} Hz: {r:?}");
    }
}

#[test]
fn a_start_next_to_a_saddle_arrives_where_stall_escapes_turned_in_place() {
    // Case 2, goal (-2.5, 2.5, -2): the start is next to the saddle at (4.67, -0.41). With stall
    // escapes along -∇V_n (steps 2-4) the 50 Hz loop ran 34 of them in 300 s and ended 1.53 m
    // from the goal at 400 s; the continuous law arrives after 152 s.
    let sc = scenario(
        "case2.yaml",
        Some(State::new(-2.5, 2.5, -2.0)),
        SampledDesign::Retimed,
    );
    arrives_after_manoeuvres(&sc, State::new(4.624, -0.556, 2.438), 20);
}

#[test]
fn a_step_3_that_does_not_lower_v_tilde_gets_a_manoeuvre_below_its_saddle() {
    // The room, its own goal, from next to its flat saddle at (-5.55, -0.92) (Hessian
    // eigenvalues -8e-3 and 3e-5): step 3 runs the α-term alone, and 10 m from the goal the
    // heading term is too weak to turn the robot onto the saddle's way down; the robot drove
    // back and forth across the saddle until 400 s. The watchdog now also runs in step 3 and
    // plans a manoeuvre that ends below the saddle's value.
    let sc = scenario("room.yaml", None, SampledDesign::Retimed);
    for rate in [20.0, 50.0] {
        let (r, _) = run(&sc, State::new(-5.3097, -0.8782, -2.3354), rate, false);
        assert!(r.reached && !r.collided, "{rate} Hz: {r:?}");
        let [t0, t1] = r.escape_intervals[0];
        assert!(t1 - t0 < 10.0, "{rate} Hz: step 3 for {} s", t1 - t0);
    }
}

#[test]
fn a_start_that_slides_into_a_narrow_valley_arrives() {
    // No held arc of the law lowers Ṽ on the valley floor (curvature 0.9 across, ‖∇V_n‖ 4e-4
    // along); stall escapes along -∇V_n ran 40 times and the robot ended 8.6 m from the goal.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/stall/valley_by_the_wall.yaml");
    let w = navfield::world::World::from_file(&path).unwrap();
    let g = w.goal.unwrap();
    let sc = Scenario::from_config(w, g, ControllerConfig::default()).unwrap();
    arrives_after_manoeuvres(&sc, State::new(-4.1319, 3.1881, -2.3137), 20);
}

#[test]
fn case2_start_arrives_at_20_and_50_hz() {
    let sc = scenario("case2.yaml", None, SampledDesign::Retimed);
    for rate in [20.0, 50.0] {
        let (r, _) = run(&sc, State::new(3.5, 3.5, 0.0), rate, false);
        assert!(r.reached && !r.collided, "{rate} Hz: {r:?}");
    }
}

/// The windowed descent of Ṽ: within a step, each sample's Ṽ is at most the maximum of the
/// previous `descent_window` seconds, and strictly below it unless the robot held still. A stall
/// manoeuvre is not the law: the window starts again after it.
fn check_windowed_descent(samples: &[Sample], rate: f64, p: &SampledParams) -> usize {
    let w = ((p.descent_window * rate).ceil() as usize).max(1);
    let mut checked = 0;
    let mut seg_start = 0;
    for k in 1..samples.len() {
        let manoeuvre = samples[k].manoeuvre || samples[k - 1].manoeuvre;
        if samples[k].step != samples[k - 1].step || manoeuvre {
            seg_start = k;
            continue;
        }
        let lo = seg_start.max(k.saturating_sub(w));
        let max = samples[lo..k]
            .iter()
            .map(|s| s.v_tilde)
            .fold(f64::MIN, f64::max);
        let moved = samples[k - 1].scale > 0.0;
        let v = samples[k].v_tilde;
        // Steps 2 and 4 move θ_d while holding still, and the watchdog clears the window.
        if samples[k].step == 1 || samples[k].step == 3 {
            assert!(
                if moved { v < max } else { v <= max },
                "t = {}: Ṽ {v} vs window max {max} (step {}, s {})",
                samples[k].t,
                samples[k].step,
                samples[k - 1].scale
            );
            checked += 1;
        }
    }
    checked
}

#[test]
fn v_tilde_falls_below_its_window_maximum_at_every_sample() {
    for (name, start) in [
        ("case1.yaml", State::new(-3.85, 0.0, 0.0)),
        ("case2.yaml", State::new(3.5, 3.5, 0.0)),
        ("case2.yaml", State::new(-2.0, -3.0, 2.5)),
    ] {
        let sc = scenario(name, None, SampledDesign::Retimed);
        for rate in [20.0, 50.0] {
            let (r, s) = run(&sc, start, rate, true);
            assert!(r.reached, "{name} {rate} Hz: {r:?}");
            let n = check_windowed_descent(&s, rate, &sc.sampled);
            assert!(n > 100, "{name}: {n}");
        }
    }
}

#[test]
fn a_start_facing_an_obstacle_does_not_jump_its_barrier() {
    // Case 2: O1's inflated boundary 0.14 m ahead at 20 Hz; one held step is up to 5 cm.
    let w = world("case2.yaml");
    let o1 = &w.inner()[0];
    let c = o1.disk_center;
    let mut start = None;
    for k in 0..2000 {
        let x = c.x + 3.0 - k as f64 * 0.001;
        let p = nalgebra::Point2::new(x, c.y);
        if !w.is_free(&nalgebra::Point2::new(x - 0.14, c.y)) && w.is_free(&p) {
            start = Some(State::new(x, c.y, std::f64::consts::PI));
            break;
        }
    }
    let start = start.expect("a pose 0.14 m in front of O1");
    let paper = scenario("case2.yaml", None, SampledDesign::Paper);
    let (r, _) = run(&paper, start, 20.0, false);
    assert!(r.collided, "the held paper law jumps the barrier: {r:?}");
    let sc = scenario("case2.yaml", None, SampledDesign::Retimed);
    for rate in [10.0, 20.0, 50.0] {
        let (r, _) = run(&sc, start, rate, false);
        assert!(
            !r.collided && r.min_obstacle_value > 0.0,
            "{rate} Hz: {r:?}"
        );
        assert!(r.reached, "{rate} Hz: {r:?}");
    }
}

fn sweep_all_arrive(name: &str, goal: Option<State>, rate: f64) {
    let sc = scenario(name, goal, SampledDesign::Retimed);
    let starts = random_starts(&sc, 200, 1);
    let opts = SimOptions {
        mode: Mode::Sampled { rate },
        ..SimOptions::default()
    };
    let (s, _) = sweep(&sc, &starts, &opts, || {});
    assert_eq!(
        (s.reached, s.collisions),
        (200, 0),
        "{name} {goal:?} {rate} Hz: {s:?}"
    );
}

#[test]
fn sweeps_of_200_starts_all_arrive_in_case1_and_case2_at_20_and_50_hz() {
    for rate in [20.0, 50.0] {
        sweep_all_arrive("case1.yaml", None, rate);
        sweep_all_arrive("case2.yaml", None, rate);
    }
}

#[test]
fn sweeps_to_goals_off_the_origin_all_arrive() {
    for rate in [20.0, 50.0] {
        sweep_all_arrive("case2.yaml", Some(State::new(1.0, -2.0, 2.5)), rate);
        sweep_all_arrive("case1.yaml", Some(State::new(2.0, 3.0, -2.0)), rate);
    }
}

#[test]
fn a_goal_with_spurious_minima_gets_a_larger_kappa() {
    let sc = scenario(
        "case2.yaml",
        Some(State::new(1.0, -2.0, 2.5)),
        SampledDesign::Retimed,
    );
    assert_eq!(sc.nf.params().kappa, 3.0);
    assert_eq!(sc.critical.spurious_minima(), 0);
    assert!(
        sc.critical.warnings.contains(&Warning::Raised {
            parameter: "navigation.kappa",
            from: 2.0,
            to: 3.0
        }),
        "{:?}",
        sc.critical.warnings
    );
    // The paper's goal keeps the world's κ.
    let sc = scenario("case2.yaml", None, SampledDesign::Retimed);
    assert_eq!(sc.nf.params().kappa, 2.0);
}

fn with_limits(name: &str, limits: Limits) -> Scenario {
    let w = world(name);
    let g = w.goal.unwrap();
    let cfg = ControllerConfig {
        limits,
        ..ControllerConfig::default()
    };
    Scenario::from_config(w, g, cfg).unwrap()
}

/// A small base's limits (TurtleBot3 Burger: 0.22 m/s, 2.84 rad/s; Nav2's accelerations).
const SMALL_BASE: Limits = Limits {
    max_linear_speed: 0.22,
    max_angular_speed: 2.84,
    max_linear_accel: 2.5,
    max_angular_accel: 3.2,
    base_response_time: 0.0,
    pose_margin: 0.0,
};

/// Samples whose command breaks an acceleration limit after the one before.
fn accel_breaks(s: &[Sample], l: &Limits, rate: f64) -> usize {
    let [a, b] = l.accel().map(|a| if a > 0.0 { a } else { f64::INFINITY });
    s.windows(2)
        .filter(|w| {
            (w[1].u1 - w[0].u1).abs() * rate > a + 1e-9
                || (w[1].u2 - w[0].u2).abs() * rate > b + 1e-9
        })
        .count()
}

#[test]
fn limits_hold_sample_by_sample_except_where_counted_and_keep_arrival() {
    for (what, limits) in [
        ("Nav2's default accelerations", Limits::default()),
        ("a small base", SMALL_BASE),
    ] {
        let sc = with_limits("case2.yaml", limits);
        for rate in [20.0, 50.0] {
            let (r, s) = run(&sc, State::new(3.5, 3.5, 0.0), rate, true);
            assert!(r.reached && !r.collided, "{what}, {rate} Hz: {r:?}");
            // Speeds always.
            let [v, w] = limits
                .speed()
                .map(|l| if l > 0.0 { l } else { f64::INFINITY });
            let fast = s
                .iter()
                .filter(|q| q.u1.abs() > v + 1e-9 || q.u2.abs() > w + 1e-9);
            assert_eq!(fast.count(), 0, "{what}, {rate} Hz");
            // Accelerations except where counted, and those are few.
            let breaks = accel_breaks(&s, &limits, rate);
            assert!(
                breaks <= r.accel_exceeded,
                "{what}, {rate} Hz: {breaks} vs {r:?}"
            );
            assert!(r.accel_exceeded * 10 < r.steps, "{what}, {rate} Hz: {r:?}");
        }
    }
    // Without limits the law asks for more than either.
    let free = with_limits("case2.yaml", Limits::NONE);
    let (f, _) = run(&free, State::new(3.5, 3.5, 0.0), 20.0, false);
    assert!(
        f.max_commanded_linear_accel > 2.5 && f.max_commanded_angular_accel > 3.2,
        "{f:?}"
    );
}

/// The largest distance from a position of `a` to the polyline of positions `b`, m.
fn distance_to_path(a: &[Sample], b: &[Sample]) -> f64 {
    let seg = |p: (f64, f64), q: &Sample, r: &Sample| {
        let (dx, dy) = (r.x - q.x, r.y - q.y);
        let l2 = dx * dx + dy * dy;
        let t = if l2 > 0.0 {
            (((p.0 - q.x) * dx + (p.1 - q.y) * dy) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (p.0 - q.x - t * dx).hypot(p.1 - q.y - t * dy)
    };
    a.iter()
        .map(|p| {
            b.windows(2)
                .map(|w| seg((p.x, p.y), &w[0], &w[1]))
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max)
}

#[test]
fn speed_limits_change_the_timing_not_the_path() {
    // Case 2's start descends in step 1 (no saddle escape) until, near the goal, the watchdog
    // takes over; up to there the path is the law's.
    let start = State::new(3.5, 3.5, 0.0);
    let free = with_limits("case2.yaml", Limits::NONE);
    let slow = with_limits(
        "case2.yaml",
        Limits {
            max_linear_accel: 0.0,
            max_angular_accel: 0.0,
            ..SMALL_BASE
        },
    );
    let (rf, f) = run(&free, start, 50.0, true);
    let (rs, s) = run(&slow, start, 50.0, true);
    assert!(rf.reached && rs.reached, "{rf:?} {rs:?}");
    let law = |x: &[Sample]| -> Vec<Sample> {
        x.iter()
            .take_while(|q| q.step == 1 && !q.manoeuvre)
            .cloned()
            .collect()
    };
    let (f, s) = (law(&f), law(&s));
    // The limits were in force: the free law drives faster than 0.22 m/s.
    assert!(f.iter().any(|q| q.u1.abs() > 0.3));
    assert!(s.iter().all(|q| q.u1.abs() <= 0.22 + 1e-12));
    // Most of the way to the goal (Ṽ from its start to below a fifth of it) ...
    let (v0, v1) = (s[0].v_tilde, s.last().unwrap().v_tilde);
    assert!(v1 < 0.2 * v0, "{v0} -> {v1}");
    // ... and later (the same arcs, slower) ...
    let at = |x: &[Sample]| x.iter().find(|q| q.v_tilde < 0.5 * v0).unwrap().t;
    assert!(at(&s) > at(&f), "{} s vs {} s", at(&s), at(&f));
    // ... on the free law's path, to the millimetre.
    let d = distance_to_path(&s, &f);
    assert!(d < 1e-3, "the limited path is {d} m from the free one");
}

#[test]
fn bad_sampled_parameters_are_named() {
    let bad = |sampled: SampledParams| {
        let cfg = ControllerConfig {
            sampled,
            ..ControllerConfig::default()
        };
        match cfg.validate().unwrap_err() {
            ParamError::Rule { name, value, .. } => (name, value),
            other => panic!("{other:?}"),
        }
    };
    let (name, value) = bad(SampledParams {
        max_command_change: f64::NAN,
        ..SampledParams::default()
    });
    assert_eq!(name, "sampled.max_command_change");
    assert!(matches!(value, Value::Double(v) if v.is_nan()));
    let cfg = ControllerConfig {
        limits: Limits {
            max_linear_accel: -1.0,
            ..Limits::default()
        },
        ..ControllerConfig::default()
    };
    match cfg.validate().unwrap_err() {
        ParamError::Rule { name, value, .. } => assert_eq!(
            (name.as_str(), value),
            ("limits.max_linear_accel", Value::Double(-1.0))
        ),
        other => panic!("{other:?}"),
    }
}
