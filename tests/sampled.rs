//! The sampled-data controller (src/sampled.rs): what the paper's held law fails at, and what
//! the retimed design guarantees instead.

use navfield::control::ControllerConfig;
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

#[test]
fn acceleration_limits_hold_except_where_counted_and_keep_arrival() {
    let limits = SampledParams {
        max_linear_accel: 1.0,
        max_angular_accel: 2.0,
        ..SampledParams::default()
    };
    let sc = with_sampled("case2.yaml", None, limits);
    let (r, s) = run(&sc, State::new(3.5, 3.5, 0.0), 20.0, true);
    assert!(r.reached && !r.collided, "{r:?}");
    let exceeded = s
        .windows(2)
        .filter(|w| {
            (w[1].u1 - w[0].u1).abs() * 20.0 > 1.0 + 1e-9
                || (w[1].u2 - w[0].u2).abs() * 20.0 > 2.0 + 1e-9
        })
        .count();
    assert!(
        exceeded <= r.accel_exceeded,
        "{exceeded} vs {}",
        r.accel_exceeded
    );
    assert!(r.accel_exceeded * 10 < r.steps, "{r:?}");
    let free = scenario("case2.yaml", None, SampledDesign::Retimed);
    let (f, _) = run(&free, State::new(3.5, 3.5, 0.0), 20.0, false);
    assert!(f.max_accel[0] > 1.0, "{f:?}");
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
    let (name, value) = bad(SampledParams {
        max_linear_accel: -1.0,
        ..SampledParams::default()
    });
    assert_eq!(
        (name.as_str(), value),
        ("sampled.max_linear_accel", Value::Double(-1.0))
    );
}
