//! Reproduction of Urakubo (2015), Sect. 3.4, and the library's behaviour beyond it.

use approx::assert_abs_diff_eq;
use nalgebra::Point2;
use navfield::control::ControlParams;
use navfield::critical::{critical_points, CriticalKind, Warning};
use navfield::escape::EscapeParams;
use navfield::navigation::NavigationFunction;
use navfield::simulate::{simulate, Mode, RunSummary, Scenario, SimOptions};
use navfield::State;
use std::f64::consts::PI;

mod common;
use common::world;

fn scenario(name: &str, goal: Option<State>, escape: EscapeParams) -> Scenario {
    let w = world(name);
    let g = goal.unwrap_or(w.goal.unwrap());
    Scenario::new(w, g, ControlParams::default(), escape).unwrap()
}

fn run(sc: &Scenario, start: State, mode: Mode) -> RunSummary {
    let opts = SimOptions {
        mode,
        ..SimOptions::default()
    };
    simulate(sc, &start, &opts).0
}

fn adaptive() -> Mode {
    Mode::Adaptive(Default::default())
}

#[test]
fn case1_has_one_saddle_at_the_papers_point() {
    let sc = scenario("case1.yaml", None, EscapeParams::default());
    let saddles: Vec<_> = sc.critical.saddles().collect();
    assert_eq!(saddles.len(), 1, "{:?}", sc.critical.points);
    let s = saddles[0];
    // The paper prints (-3.36, 0.0); θ_s = π/2.
    assert_eq!((s.x * 100.0).round() / 100.0, -3.36);
    assert_abs_diff_eq!(s.y, 0.0, epsilon = 0.005);
    assert_abs_diff_eq!(s.theta_s.unwrap(), PI / 2.0, epsilon = 1e-9);
    assert_eq!(s.attracting, Some(true));
    assert!(
        sc.critical.warnings.is_empty(),
        "{:?}",
        sc.critical.warnings
    );
}

#[test]
fn case2_has_two_saddles_near_the_papers_points() {
    let sc = scenario("case2.yaml", None, EscapeParams::default());
    let saddles: Vec<_> = sc.critical.saddles().collect();
    assert_eq!(saddles.len(), 2, "{:?}", sc.critical.points);
    for (s, (x, y)) in saddles.iter().zip([(-4.23, 0.27), (4.60, 1.02)]) {
        assert!(
            (s.x - x).abs() < 0.01 && (s.y - y).abs() < 0.01,
            "{s:?} vs ({x}, {y})"
        );
    }
    let kinds: Vec<_> = sc.critical.points.iter().map(|p| p.kind).collect();
    assert_eq!(
        kinds.iter().filter(|k| **k == CriticalKind::Goal).count(),
        1
    );
    // With the paper's λ_s = 1e6 the map folds on about 3 % of Case 2's free space; nothing else.
    let w = &sc.critical.warnings;
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        matches!(
            w[0],
            Warning::MapFolds {
                points: 574,
                free: 20387,
                ..
            }
        ),
        "{w:?}"
    );
}

#[test]
fn case1_escapes_the_saddle_and_arrives() {
    let sc = scenario("case1.yaml", None, EscapeParams::default());
    let r = run(&sc, State::new(-3.85, 0.0, 0.0), adaptive());
    assert!(r.reached, "{r:?}");
    assert_eq!(r.saddle_entries, 1, "{r:?}");
    assert_eq!(r.escape_intervals.len(), 1);
    let [a, b] = r.escape_intervals[0];
    assert!(a > 4.0 && a < 8.0 && b > a + 20.0, "{r:?}");
    assert!(!r.collided && r.min_obstacle_value > 0.0);
    assert_eq!(r.v_tilde_increases, 0, "eq 55 violated: {r:?}");
    assert!(r.max_abs_u1 < 1.0, "eq 51 bounds ‖ũ_L‖ by k_L = 1: {r:?}");
}

#[test]
fn case1_escape_timeline_matches_the_paper_with_a_wider_neighbourhood() {
    // The paper's printed step-3 interval 5.1 < t <= 46.7 is reproduced with τ ≈ 0.08, not 0.01.
    let esc = EscapeParams {
        tau: 0.08,
        ..EscapeParams::default()
    };
    let sc = scenario("case1.yaml", None, esc);
    let r = run(&sc, State::new(-3.85, 0.0, 0.0), adaptive());
    assert!(r.reached);
    let [a, b] = r.escape_intervals[0];
    assert!((a - 5.1).abs() < 0.5 && (b - 46.7).abs() < 0.5, "{r:?}");
}

#[test]
fn case1_without_the_escape_stays_at_the_saddle() {
    let esc = EscapeParams {
        enabled: false,
        ..EscapeParams::default()
    };
    let sc = scenario("case1.yaml", None, esc);
    let r = run(&sc, State::new(-3.85, 0.0, 0.0), adaptive());
    assert!(!r.reached);
    let s = sc.critical.saddles().next().unwrap().position();
    assert!(
        (r.final_position_error_m - s.coords.norm()).abs() < 1e-3,
        "{r:?}"
    );
    assert_eq!(r.v_tilde_increases, 0);
}

#[test]
fn case2_arrives_without_entering_a_saddle_neighbourhood() {
    let sc = scenario("case2.yaml", None, EscapeParams::default());
    let r = run(&sc, State::new(3.5, 3.5, 0.0), adaptive());
    assert!(r.reached && !r.collided, "{r:?}");
    assert_eq!(r.saddle_entries, 0);
    assert_eq!(r.v_tilde_increases, 0);
}

#[test]
fn a_goal_away_from_the_origin_with_a_heading_is_reached() {
    let goal = State::new(-0.5, 2.5, 1.0);
    let sc = scenario("case2.yaml", Some(goal), EscapeParams::default());
    assert_eq!(
        sc.critical.spurious_minima(),
        0,
        "{:?}",
        sc.critical.warnings
    );
    for start in [
        State::new(3.5, 3.5, 0.0),
        State::new(-3.5, -3.0, 2.0),
        State::new(0.5, -3.5, -2.5),
        State::new(4.0, -2.0, 3.0),
    ] {
        let r = run(&sc, start, adaptive());
        assert!(r.reached && !r.collided, "{start:?}: {r:?}");
        assert!(r.final_heading_error_rad < 0.01);
        assert_eq!(r.v_tilde_increases, 0, "{start:?}");
    }
    let r = run(&sc, State::new(3.5, 3.5, 0.0), Mode::Sampled { rate: 50.0 });
    assert!(r.reached && !r.collided, "sampled at 50 Hz: {r:?}");
}

#[test]
fn a_goal_heading_far_from_the_start_is_taken_the_short_way() {
    // Goal heading 3.0 from heading -3.0: the error starts at 2π - 6 = 0.283, not -6.
    let goal = State::new(0.0, 0.0, 3.0);
    let sc = scenario("case2.yaml", Some(goal), EscapeParams::default());
    let r = run(&sc, State::new(1.0, 1.0, -3.0), adaptive());
    assert!(r.reached, "{r:?}");
}

#[test]
fn spurious_minima_are_reported_and_vanish_with_a_larger_kappa() {
    // Goal (1, -2) in Case 2 has two spurious minima with κ = 2 and none with κ = 3.
    let mut w = world("case2.yaml");
    let goal = Point2::new(1.0, -2.0);
    let nf = NavigationFunction::new(&w, goal).unwrap();
    let rep = critical_points(&w, &nf, 2.5);
    let minima: Vec<_> = rep
        .points
        .iter()
        .filter(|p| p.kind == CriticalKind::LocalMinimum)
        .collect();
    assert_eq!(minima.len(), 2, "{:?}", rep.points);
    assert!(minima
        .iter()
        .any(|p| (p.x + 0.08).abs() < 0.01 && (p.y - 4.28).abs() < 0.01));
    assert!(minima
        .iter()
        .any(|p| (p.x + 2.86).abs() < 0.01 && (p.y - 1.54).abs() < 0.01));
    assert!(rep
        .warnings
        .iter()
        .any(|m| matches!(m, Warning::SpuriousMinimum { kappa, .. } if *kappa == 2.0)));
    w.nav.kappa = 3.0;
    let nf = NavigationFunction::new(&w, goal).unwrap();
    let rep = critical_points(&w, &nf, 2.5);
    assert_eq!(rep.spurious_minima(), 0, "{:?}", rep.points);
    assert!(
        rep.warnings
            .iter()
            .all(|m| matches!(m, Warning::MapFolds { .. })),
        "{:?}",
        rep.warnings
    );
}

#[test]
fn sampled_at_50hz_case2_arrives() {
    let sc = scenario("case2.yaml", None, EscapeParams::default());
    let r = run(&sc, State::new(3.5, 3.5, 0.0), Mode::Sampled { rate: 50.0 });
    assert!(r.reached && !r.collided, "{r:?}");
}
