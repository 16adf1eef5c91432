//! The offline loop with a real base (`navfield simulate|sweep --robot`): the robot profiles of
//! config/robots/, their plant and odometry, and what the navigator achieves with them.

use navfield::control::ControllerConfig;
use navfield::sim::base::RobotProfile;
use navfield::simulate::{simulate, Mode, Scenario, SimOptions};
use navfield::sweep::{random_starts, sweep};
use navfield::State;
use std::path::Path;

mod common;
use common::world;

fn profile(name: &str) -> RobotProfile {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("config/robots/{name}.yaml"));
    RobotProfile::from_file(&p).unwrap()
}

/// The world's scenario with the navigator's limits taken from the profile, as `--robot` does.
fn scenario(name: &str, robot: &RobotProfile) -> Scenario {
    let w = world(name);
    let g = w.goal.unwrap();
    let cfg = ControllerConfig {
        limits: robot.limits(),
        ..ControllerConfig::default()
    };
    Scenario::from_config(w, g, cfg).unwrap()
}

fn options(robot: RobotProfile, rate: f64, tolerance: f64) -> SimOptions {
    SimOptions {
        mode: Mode::Sampled { rate },
        xy_tolerance: tolerance,
        yaw_tolerance: tolerance,
        robot,
        seed: 5,
        ..SimOptions::default()
    }
}

#[test]
fn the_ideal_profile_is_the_ideal_loop() {
    let ideal = profile("ideal");
    assert!(ideal.is_ideal());
    let sc = scenario("case2.yaml", &ideal);
    let start = State::new(3.5, 3.5, 0.0);
    let a = simulate(&sc, &start, &options(ideal, 20.0, 0.01)).0;
    let b = simulate(
        &sc,
        &start,
        &SimOptions {
            mode: Mode::Sampled { rate: 20.0 },
            ..SimOptions::default()
        },
    )
    .0;
    assert!(a.reached);
    assert_eq!(
        (a.time_to_goal_s, a.steps, a.stall_escapes),
        (b.time_to_goal_s, b.steps, b.stall_escapes)
    );
}

#[test]
fn a_small_base_arrives_from_every_start_at_20_and_50_hz() {
    // Quick mode of the profile sweeps: 12 starts in Case 2, tolerances 5 cm / 0.05 rad.
    let robot = profile("small_base");
    let sc = scenario("case2.yaml", &robot);
    let starts = random_starts(&sc, 12, 3);
    for rate in [20.0, 50.0] {
        let (s, runs) = sweep(&sc, &starts, &options(robot, rate, 0.05), || {});
        assert_eq!((s.reached, s.collisions), (12, 0), "{rate} Hz: {s:?}");
        for r in &runs {
            // The true pose is within the tolerances where the controller declared success.
            assert!(
                r.final_position_error_m < 0.05 && r.final_heading_error_rad < 0.05,
                "{r:?}"
            );
        }
        // Counted samples stay a minority.
        assert!(
            s.accel_exceeded[0] * 5 < s.accel_exceeded[1],
            "{rate} Hz: {s:?}"
        );
    }
}

#[test]
fn runs_with_noisy_odometry_repeat_with_their_seed() {
    let robot = profile("small_base");
    let sc = scenario("case2.yaml", &robot);
    let start = State::new(3.5, 3.5, 0.0);
    let o = options(robot, 20.0, 0.05);
    let (a, b) = (simulate(&sc, &start, &o).0, simulate(&sc, &start, &o).0);
    assert_eq!((a.steps, a.time_to_goal_s), (b.steps, b.time_to_goal_s));
    let other = simulate(&sc, &start, &SimOptions { seed: 6, ..o }).0;
    assert!(a.reached && other.reached);
    assert_ne!(a.steps, other.steps, "another seed, other noise");
}

#[test]
fn a_base_that_lags_and_brakes_slowly_still_stops_in_the_free_space() {
    // The fast AMR (100 ms lag, 50 ms latency, 1 m/s²) in Case 1, where without the stopping
    // check (Limits::stopping_time) 2 of these 40 runs collided at 20 Hz.
    let robot = profile("fast_amr");
    assert!((robot.limits().base_response_time - 0.15).abs() < 1e-12);
    let sc = scenario("case1.yaml", &robot);
    let w = world("case1.yaml");
    let probe =
        Scenario::from_config(w.clone(), w.goal.unwrap(), ControllerConfig::default()).unwrap();
    let starts = random_starts(&probe, 40, 1);
    let (s, _) = sweep(&sc, &starts, &options(robot, 20.0, 0.05), || {});
    assert_eq!(s.collisions, 0, "{s:?}");
    assert!(s.reached >= 36, "{s:?}");
}

#[test]
fn a_stall_manoeuvre_leaves_room_for_the_base_to_overrun_its_drive() {
    // The small base in the room at 50 Hz from this start drove a manoeuvre's straight piece
    // up to 1 cm from the desk; its lag and latency (70 ms) carried it into the desk. The drive
    // now ends its response time's travel inside the free space.
    let robot = profile("small_base");
    let sc = scenario("room.yaml", &robot);
    let start = State::new(1.1759767862305184, -1.2993659560039497, -1.1019914808650721);
    let (r, _) = simulate(&sc, &start, &options(robot, 50.0, 0.05));
    assert!(!r.collided && r.reached, "{r:?}");
    assert!(r.stall_escapes >= 1, "{r:?}");
}

#[test]
fn noisy_odometry_keeps_its_margin_from_obstacles() {
    // The fast AMR (5 mm odometry noise) in Case 2 to (1, -2, 2.5) at 20 Hz from this start:
    // a stall manoeuvre's reverse drive grazed an obstacle's corner by 2 mm, which the noisy
    // pose showed free. Arcs now keep pose_margin (3 σ of the noise) free around the pose.
    let robot = profile("fast_amr");
    assert!((robot.limits().pose_margin - 0.015).abs() < 1e-12);
    let cfg = ControllerConfig {
        limits: robot.limits(),
        ..ControllerConfig::default()
    };
    let sc = Scenario::from_config(world("case2.yaml"), State::new(1.0, -2.0, 2.5), cfg).unwrap();
    let start = State::new(4.917771616233457, 1.020940900126548, -0.2100269779038877);
    let o = SimOptions {
        seed: 0,
        ..options(robot, 20.0, 0.05)
    };
    let (r, _) = simulate(&sc, &start, &o);
    assert!(!r.collided && r.reached, "{r:?}");
}

#[test]
fn success_needs_several_odometry_messages_inside_not_one_lucky_one() {
    // The fast AMR (10 mrad of yaw noise per message) in Case 1 at 50 Hz, tolerances 0.05:
    // a robot hovering at the tolerance draws a new error with every message. Judged on one
    // message, some runs "succeed" with the true heading outside; on three in a row, none.
    let amr = profile("fast_amr");
    let sc = scenario("case1.yaml", &amr);
    let starts = random_starts(&sc, 60, 1);
    let run = |k: u32| {
        let opts = SimOptions {
            goal_check_samples: k,
            seed: 0,
            ..options(amr, 50.0, 0.05)
        };
        sweep(&sc, &starts, &opts, || {}).0
    };
    let one = run(1);
    assert!(one.declared_outside > 0, "{one:?}");
    let three = run(3);
    assert_eq!(three.declared_outside, 0, "{three:?}");
    assert_eq!(three.reached, three.runs, "{three:?}");
}

#[test]
fn a_base_that_responds_late_is_commanded_for_where_it_will_be() {
    // The small base (latency 20 ms, lag 50 ms) in Case 1 to (3, -2, 0.5) at 50 Hz: computed
    // for the measured pose, the commands arrived late for the goal's short back-and-forth
    // moves and 3 of these 30 starts (13 of 100) were still wandering around it at 400 s;
    // computed for the pose where the base will act on them, every start arrives.
    let small = profile("small_base");
    let w = world("case1.yaml");
    let cfg = ControllerConfig {
        limits: small.limits(),
        ..ControllerConfig::default()
    };
    let sc = Scenario::from_config(w, State::new(3.0, -2.0, 0.5), cfg).unwrap();
    let starts = random_starts(&sc, 30, 1);
    let opts = SimOptions {
        seed: 0,
        ..options(small, 50.0, 0.05)
    };
    let s = sweep(&sc, &starts, &opts, || {}).0;
    assert_eq!((s.reached, s.collisions), (s.runs, 0), "{s:?}");
}
