//! Core benchmarks: V and its derivatives, the command, critical points, closed loops, sweeps,
//! and scaling with the number of obstacles. `cargo bench --bench core`; with `-- --test` each
//! benchmark runs once (a smoke test, no timing).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nalgebra::{Point2, Vector3};
use navfield::control::ControlParams;
use navfield::critical::critical_points;
use navfield::escape::EscapeParams;
use navfield::navigation::NavigationFunction;
use navfield::simulate::{simulate, Scenario, SimOptions};
use navfield::sweep::{random_starts, sweep};
use navfield::world::World;
use navfield::State;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::Duration;

fn world(name: &str) -> World {
    World::from_file(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("config/worlds")
            .join(name),
    )
    .unwrap()
}

fn scenario(w: World) -> Scenario {
    let g = w.goal.unwrap();
    Scenario::new(w, g, ControlParams::default(), EscapeParams::default()).unwrap()
}

/// `n` obstacles on a grid, alternating circles and rotated ellipses, in a rounded-square room;
/// the goal sits between the first four cells.
fn grid_world(n: usize) -> World {
    let cols = (n as f64).sqrt().ceil() as usize;
    let rows = n.div_ceil(cols);
    let s = 1.6;
    let cx = |c: usize| (c as f64 - (cols - 1) as f64 / 2.0) * s;
    let cy = |r: usize| (r as f64 - (rows - 1) as f64 / 2.0) * s;
    let mut yaml = format!(
        "name: grid{n}\nnavigation: {{ kappa: 4.0, lambda_s: 1.0e8, k_w: 0.1 }}\n\
         boundary: {{ shape: superellipse, center: [0.0, 0.0], semi_axes: [{:.3}, {:.3}], exponent: 4 }}\n\
         obstacles:\n",
        cx(cols - 1) + 1.5,
        cy(rows - 1) + 1.5
    );
    for k in 0..n {
        let (x, y) = (cx(k % cols), cy(k / cols));
        if k % 2 == 0 {
            yaml += &format!("  - {{ shape: circle, center: [{x:.3}, {y:.3}], radius: 0.3 }}\n");
        } else {
            yaml += &format!(
                "  - {{ shape: ellipse, center: [{x:.3}, {y:.3}], semi_axes: [0.4, 0.25], rotation: 0.6 }}\n"
            );
        }
    }
    yaml += &format!(
        "goal: [{:.3}, {:.3}, 0.0]\n",
        cx(0) + s / 2.0,
        cy(0) + s / 2.0
    );
    World::from_yaml(&yaml).unwrap()
}

/// `n` poses (x, y, heading error) uniform over the free space.
fn free_poses(w: &World, n: usize) -> Vec<Vector3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (lo, hi) = w.bounds();
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let p = Point2::new(rng.random_range(lo.x..hi.x), rng.random_range(lo.y..hi.y));
        if w.is_free(&p) {
            out.push(Vector3::new(p.x, p.y, rng.random_range(-3.0..3.0)));
        }
    }
    out
}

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
            sup.command(&sc.control, &sc.nf, 0.0, &z, goal_heading)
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
    let sc = scenario(w);
    let starts = random_starts(&sc, 200, 1);
    g.measurement_time(Duration::from_secs(20));
    g.bench_function("sweep_200", |b| {
        b.iter(|| sweep(&sc, &starts, &SimOptions::default(), || {}))
    });
    g.finish();

    let mut g = c.benchmark_group("case1");
    g.sample_size(10).measurement_time(Duration::from_secs(5));
    let sc = scenario(world("case1.yaml"));
    let start = State::new(-3.85, 0.0, 0.0);
    g.bench_function("simulate_adaptive", |b| {
        b.iter(|| simulate(&sc, &start, &SimOptions::default()))
    });
    g.finish();
}

const SCALING: [usize; 4] = [1, 3, 10, 30];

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
