//! Many closed loops from random starts, in parallel.

use crate::model::world::World;
use crate::sim::simulate::{simulate, RunSummary, Scenario, SimOptions};
use crate::State;
use nalgebra::Point2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::PI;

/// Draws [`random_pose`] makes before it gives up.
pub const POSE_DRAWS: usize = 10_000;

/// A pose uniform over the world's bounds with its heading in (-π, π], drawn until `accept`
/// takes its position; `None` after [`POSE_DRAWS`] draws.
pub fn random_pose(
    world: &World,
    rng: &mut impl Rng,
    accept: impl Fn(&Point2<f64>) -> bool,
) -> Option<State> {
    let (lo, hi) = world.bounds();
    (0..POSE_DRAWS).find_map(|_| {
        let p = Point2::new(rng.random_range(lo.x..hi.x), rng.random_range(lo.y..hi.y));
        let th = PI - rng.random_range(0.0..2.0 * PI);
        accept(&p).then(|| State::new(p.x, p.y, th))
    })
}

/// `n` start poses, uniform over the free space and headings in (-π, π], from `seed`; fewer
/// if the free space is too small to be hit in [`POSE_DRAWS`] draws.
pub fn random_starts(sc: &Scenario, n: usize, seed: u64) -> Vec<State> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map_while(|_| random_pose(&sc.world, &mut rng, |p| sc.world.is_free(p)))
        .collect()
}

/// What `navfield sweep` prints.
#[derive(Debug, Clone, Serialize)]
pub struct SweepSummary {
    /// Runs made, one per start.
    pub runs: usize,
    /// Runs that reached the goal ([`RunSummary::reached`]).
    pub reached: usize,
    /// Runs that collided.
    pub collisions: usize,
    /// Runs whose controller declared success on its odometry while the true pose was outside
    /// the tolerances (with a non-ideal robot; [`RunSummary::declared_s`]): not reached.
    pub declared_outside: usize,
    /// Entries into step 2 at a saddle, all runs.
    pub saddle_entries: usize,
    /// Rises of Ṽ beyond round-off, all runs ([`RunSummary::v_tilde_increases`]).
    pub v_tilde_increases: usize,
    /// Stall escapes of the sampled controller, all runs.
    pub stall_escapes: usize,
    /// Samples (all runs) where acceleration limits could not be kept on the path, and all
    /// samples (integrator steps in adaptive runs).
    pub accel_exceeded: [usize; 2],
    /// Median (nearest rank) time to goal of the runs that reached it, s; `None` if none did.
    pub median_time_to_goal_s: Option<f64>,
    /// 90th percentile (nearest rank) of the time to goal of the runs that reached it, s.
    pub p90_time_to_goal_s: Option<f64>,
    /// Longest time to goal of the runs that reached it, s.
    pub max_time_to_goal_s: Option<f64>,
    /// The start of the worst run (m, m, rad): one that did not arrive, else the slowest.
    pub worst_start: Option<[f64; 3]>,
    /// The worst run's summary.
    pub worst: Option<RunSummary>,
    /// Wall-clock time of the sweep, ms.
    pub wall_ms: f64,
}

/// The `f` quantile (0 to 1, nearest rank) of `sorted` (ascending); `None` if it is empty.
pub fn nearest_rank(sorted: &[f64], f: f64) -> Option<f64> {
    (!sorted.is_empty()).then(|| sorted[((sorted.len() - 1) as f64 * f).round() as usize])
}

/// Runs every start; `tick` is called after each run (for a progress bar).
pub fn sweep(
    sc: &Scenario,
    starts: &[State],
    opts: &SimOptions,
    tick: impl Fn() + Sync,
) -> (SweepSummary, Vec<RunSummary>) {
    let t0 = std::time::Instant::now();
    let runs: Vec<RunSummary> = starts
        .par_iter()
        .map(|s| {
            let (r, _) = simulate(sc, s, opts);
            tick();
            r
        })
        .collect();
    let mut times: Vec<f64> = runs
        .iter()
        .filter(|r| r.reached)
        .filter_map(|r| r.time_to_goal_s)
        .collect();
    times.sort_by(f64::total_cmp);
    let q = |f: f64| nearest_rank(&times, f);
    let worst = runs
        .iter()
        .enumerate()
        .max_by(|(_, a), (_, b)| {
            let key = |r: &RunSummary| (!r.reached, r.time_to_goal_s.unwrap_or(f64::INFINITY));
            let (ka, kb) = (key(a), key(b));
            ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
        })
        .map(|(i, r)| (i, r.clone()));
    let summary = SweepSummary {
        runs: runs.len(),
        reached: runs.iter().filter(|r| r.reached).count(),
        collisions: runs.iter().filter(|r| r.collided).count(),
        declared_outside: runs
            .iter()
            .filter(|r| r.declared_s.is_some() && !r.reached)
            .count(),
        saddle_entries: runs.iter().map(|r| r.saddle_entries).sum(),
        v_tilde_increases: runs.iter().map(|r| r.v_tilde_increases).sum(),
        stall_escapes: runs.iter().map(|r| r.stall_escapes).sum(),
        accel_exceeded: [
            runs.iter().map(|r| r.accel_exceeded).sum(),
            runs.iter().map(|r| r.steps).sum(),
        ],
        median_time_to_goal_s: q(0.5),
        p90_time_to_goal_s: q(0.9),
        max_time_to_goal_s: times.last().copied(),
        worst_start: worst
            .as_ref()
            .map(|(i, _)| [starts[*i].x, starts[*i].y, starts[*i].z]),
        worst: worst.map(|(_, r)| r),
        wall_ms: t0.elapsed().as_secs_f64() * 1e3,
    };
    (summary, runs)
}
