//! Core benchmarks: V and its derivatives, the command, critical points, closed loops, sweeps,
//! and scaling with the number of obstacles. `cargo bench --bench core`; with `-- --test` each
//! benchmark runs once (a smoke test, no timing).

mod common;

use common::{free_poses, grid_world, scenario, world, SCALING};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nalgebra::{Point2, Vector3};
use navfield::certificate::tune;
use navfield::control::manoeuvre::Manoeuvre;
use navfield::critical::critical_points;
use navfield::navigation::NavigationFunction;
use navfield::simulate::{simulate, SimOptions};
use navfield::sweep::{random_starts, sweep};
use navfield::world::World;
use navfield::State;
use std::hint::black_box;
use std::time::Duration;

/// Benchmarks `f` over `poses` in turn, one pose an iteration.
fn per_pose<R>(
    c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    id: BenchmarkId,
    poses: &[Vector3<f64>],
    mut f: impl FnMut(&Vector3<f64>) -> R,
) {
    c.bench_function(id, |b| {
        let mut k = 0;
        b.iter(|| {
            k = (k + 1) % poses.len();
            f(black_box(&poses[k]))
        })
    });
}

fn evaluation(c: &mut Criterion) {
    let sc = scenario(world("case2.yaml"));
    let poses = free_poses(&sc.world, 256);
    let mut g = c.benchmark_group("case2");
    per_pose(
        &mut g,
        BenchmarkId::from_parameter("v_gradient"),
        &poses,
        |q| sc.nf.v_gradient(q),
    );
    per_pose(
        &mut g,
        BenchmarkId::from_parameter("v_hessian"),
        &poses,
        |q| sc.nf.v_hessian(q),
    );
    let goal_heading = sc.goal.z;
    let sup = sc.supervisor(goal_heading);
    per_pose(
        &mut g,
        BenchmarkId::from_parameter("command"),
        &poses,
        |q| {
            let z = State::new(q.x, q.y, q.z + goal_heading);
            sup.command(&sc.control, &sc.nf, 0.0, &z)
        },
    );
    g.finish();
}

fn heavy(c: &mut Criterion) {
    let mut g = c.benchmark_group("case2");
    g.sample_size(10).measurement_time(Duration::from_secs(4));
    let w = world("case2.yaml");
    let goal = w.goal.unwrap();
    g.bench_function("critical_points", |b| {
        b.iter(|| {
            let nf = NavigationFunction::new(&w, Point2::new(goal.x, goal.y)).unwrap();
            critical_points(&w, &nf, goal.z)
        })
    });
    // The per-goal certificate with its κ, λ_s search, as a goal gets it (budget 100 ms).
    g.bench_function("certify", |b| b.iter(|| tune(&w, &goal).unwrap()));
    let sc = scenario(w);
    let starts = random_starts(&sc, 200, 1);
    g.measurement_time(Duration::from_secs(20));
    g.bench_function("sweep_200", |b| {
        b.iter(|| sweep(&sc, &starts, &SimOptions::default(), || {}))
    });
    g.finish();

    let mut g = c.benchmark_group("room");
    g.sample_size(10).measurement_time(Duration::from_secs(5));
    let w = world("room.yaml");
    let goal = w.goal.unwrap();
    // Budget 250 ms.
    g.bench_function("certify", |b| b.iter(|| tune(&w, &goal).unwrap()));
    g.finish();

    // A stall manoeuvre's plan runs inside one control cycle (20 ms at 50 Hz).
    let mut g = c.benchmark_group("room");
    let sc = scenario(w);
    let poses = free_poses(&sc.world, 64);
    per_pose(
        &mut g,
        BenchmarkId::from_parameter("manoeuvre_plan"),
        &poses,
        |q| {
            let z = State::new(q.x, q.y, q.z + sc.goal.z);
            let p = &sc.sampled;
            Manoeuvre::plan(
                &sc.nf,
                &sc.world,
                p,
                sc.limits.top_speed(sc.control.k_l),
                0.0,
                &z,
                sc.goal.z,
                f64::INFINITY,
            )
        },
    );
    g.finish();

    let mut g = c.benchmark_group("case1");
    g.sample_size(10).measurement_time(Duration::from_secs(5));
    let sc = scenario(world("case1.yaml"));
    let start = State::new(-3.85, 0.0, 0.0);
    g.bench_function("simulate_adaptive", |b| {
        b.iter(|| simulate(&sc, &start, &SimOptions::default()))
    });
    g.finish();

    // The room's own start: 231 s of simulated time, stiff in part (DOPRI5 and RODAS4).
    let mut g = c.benchmark_group("room");
    g.sample_size(10).measurement_time(Duration::from_secs(5));
    let sc = scenario(world("room.yaml"));
    let start = sc.world.start.expect("room.yaml has a start");
    g.bench_function("simulate_adaptive", |b| {
        b.iter(|| simulate(&sc, &start, &SimOptions::default()))
    });
    g.finish();
}

fn scaling(c: &mut Criterion) {
    let worlds: Vec<World> = SCALING.iter().map(|&n| grid_world(n)).collect();
    let mut g = c.benchmark_group("scaling_v_gradient");
    for (w, &n) in worlds.iter().zip(&SCALING) {
        let goal = w.goal.unwrap();
        let nf = NavigationFunction::new(w, Point2::new(goal.x, goal.y)).unwrap();
        let poses = free_poses(w, 256);
        per_pose(&mut g, BenchmarkId::from_parameter(n), &poses, |q| {
            nf.v_gradient(q)
        });
    }
    g.finish();
    let mut g = c.benchmark_group("scaling_critical_points");
    g.sample_size(10).measurement_time(Duration::from_secs(5));
    for (w, &n) in worlds.iter().zip(&SCALING) {
        let goal = w.goal.unwrap();
        g.bench_function(BenchmarkId::from_parameter(n), |b| {
            b.iter(|| {
                let nf = NavigationFunction::new(w, Point2::new(goal.x, goal.y)).unwrap();
                critical_points(w, &nf, goal.z)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, evaluation, heavy, scaling);
criterion_main!(benches);
