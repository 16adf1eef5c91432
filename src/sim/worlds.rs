//! Random star worlds, and the benchmark that certifies each for its goal and drives random
//! starts to it (`navfield bench-worlds`).
//!
//! A world has a superellipse boundary (exponent 2 or 4, off the origin), a robot radius and
//! margin, and 1-6 obstacles (circles, rotated ellipses, rotated quartic superellipses) whose
//! inflated shapes keep [`MIN_GAP`] from each other and from the shrunk boundary. Its
//! `navigation` block is left out, as a new user would: κ and λ_s are `auto`.

use crate::control::config::ControllerConfig;
use crate::control::scenario::Scenario;
use crate::model::certificate::{tune, CheckName};
use crate::model::navigation_function::NavigationFunction;
use crate::model::world::{NavigationSpec, ShapeKind, ShapeSpec, World, WorldFile};
use crate::sim::ode::Tolerances;
use crate::sim::simulate::{Mode, SimOptions};
use crate::sim::sweep::{nearest_rank, random_pose, random_starts, sweep};
use crate::State;
use nalgebra::Point2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::f64::consts::PI;

/// The least distance between two inflated shapes, and between one and the shrunk boundary, m.
pub const MIN_GAP: f64 = 0.6;
/// Points of each outline at which [`MIN_GAP`] is checked.
const GAP_SAMPLES: usize = 180;
/// Placements tried for one obstacle before the world is drawn again.
const PLACEMENTS: usize = 200;
/// Whole worlds drawn for one seed before giving up.
const DRAWS: usize = 100;

/// The random world of `seed`, with a goal in its free space; `None` if [`DRAWS`] draws found
/// no valid one (not seen in practice).
pub fn random_world(seed: u64) -> Option<World> {
    World::from_spec(&random_world_file(seed)?).ok()
}

/// [`random_world`] as a world file (its YAML reproduces the world).
pub fn random_world_file(seed: u64) -> Option<WorldFile> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..DRAWS).find_map(|_| draw(&mut rng, seed))
}

fn draw(rng: &mut ChaCha8Rng, seed: u64) -> Option<WorldFile> {
    let a = rng.random_range(4.0..7.0);
    let b = rng.random_range(3.0..5.0);
    let boundary = ShapeSpec {
        name: Some("walls".into()),
        shape: ShapeKind::Superellipse,
        center: [rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0)],
        radius: None,
        semi_axes: Some([a, b]),
        exponent: Some(if rng.random_bool(0.5) { 2.0 } else { 4.0 }),
        rotation: 0.0,
        disk_radius: None,
        disk_center: None,
        star_center: None,
    };
    let mut file = WorldFile {
        name: Some(format!("random_{seed}")),
        navigation: NavigationSpec::default(),
        robot_radius: rng.random_range(0.1..0.3),
        inflation_margin: rng.random_range(0.0..0.1),
        boundary,
        obstacles: Vec::new(),
        start: None,
        goal: None,
    };
    let m = rng.random_range(1..=6);
    for i in 0..m {
        let placed = (0..PLACEMENTS).find_map(|_| {
            let mut f = file.clone();
            f.obstacles.push(obstacle(rng, &file.boundary, i));
            let w = World::from_spec(&f).ok()?;
            keeps_gaps(&w).then_some(f)
        });
        file = placed?;
    }
    let world = World::from_spec(&file).ok()?;
    // A goal the navigation function can be built for (outside every model disk).
    let goal = (0..PLACEMENTS).find_map(|_| {
        let g = random_pose(&world, rng, |p| world.is_free(p))?;
        NavigationFunction::new(&world, Point2::new(g.x, g.y))
            .ok()
            .map(|_| g)
    })?;
    file.goal = Some([goal.x, goal.y, goal.z]);
    Some(file)
}

fn obstacle(rng: &mut ChaCha8Rng, boundary: &ShapeSpec, i: usize) -> ShapeSpec {
    let [a, b] = boundary.semi_axes.unwrap_or([1.0, 1.0]);
    let c = boundary.center;
    let center = [
        c[0] + rng.random_range(-a..a),
        c[1] + rng.random_range(-b..b),
    ];
    let kind = rng.random_range(0..3);
    let big = rng.random_range(0.4..1.2);
    let small = rng.random_range(0.3..=big);
    let mut s = ShapeSpec {
        name: Some(format!("O{}", i + 1)),
        shape: ShapeKind::Circle,
        center,
        radius: None,
        semi_axes: None,
        exponent: None,
        rotation: 0.0,
        disk_radius: None,
        disk_center: None,
        star_center: None,
    };
    match kind {
        0 => s.radius = Some(0.75 * big),
        1 => {
            s.shape = ShapeKind::Ellipse;
            s.semi_axes = Some([big, small]);
            s.rotation = rng.random_range(0.0..PI);
        }
        _ => {
            s.shape = ShapeKind::Superellipse;
            s.semi_axes = Some([big, small]);
            s.exponent = Some(4.0);
            s.rotation = rng.random_range(0.0..PI);
        }
    }
    s
}

/// Whether every pair of inflated shapes (the boundary shrunk) is at least [`MIN_GAP`] apart,
/// on [`GAP_SAMPLES`] points of each outline.
fn keeps_gaps(w: &World) -> bool {
    let outline = |i: usize| -> Vec<Point2<f64>> {
        let s = &w.obstacles[i].shape;
        (0..GAP_SAMPLES)
            .map(|k| s.boundary_point(2.0 * PI * k as f64 / GAP_SAMPLES as f64))
            .collect()
    };
    let outlines: Vec<Vec<Point2<f64>>> = (0..w.obstacles.len()).map(outline).collect();
    (0..outlines.len()).all(|i| {
        (i + 1..outlines.len()).all(|j| {
            outlines[i]
                .iter()
                .all(|p| outlines[j].iter().all(|q| (p - q).norm() >= MIN_GAP))
        })
    })
}

/// What `navfield bench-worlds` measures.
#[derive(Debug, Clone)]
pub struct BenchSpec {
    /// Worlds, seeds `seed`, `seed + 1`, ...
    pub worlds: usize,
    /// The first world's seed.
    pub seed: u64,
    /// Random starts per world and mode.
    pub starts: usize,
    /// Sampled rates, Hz, besides the continuous law.
    pub rates: Vec<f64>,
    /// The runs' options (their `mode` is set per run).
    pub options: SimOptions,
}

/// One mode's runs over every certified world.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ModeTotals {
    /// `continuous`, or the rate in Hz.
    pub mode: String,
    /// Runs made.
    pub runs: usize,
    /// Runs that reached the goal.
    pub reached: usize,
    /// Runs that collided.
    pub collisions: usize,
    /// Median and 90th percentile (nearest rank) of the time to goal of the arrived runs, s.
    pub median_time_to_goal_s: Option<f64>,
    /// See `median_time_to_goal_s`.
    pub p90_time_to_goal_s: Option<f64>,
    /// The arrived runs' times to goal, ascending, s.
    #[serde(skip)]
    pub times_s: Vec<f64>,
}

/// A world that was not certified for its goal.
#[derive(Debug, Clone, Serialize)]
pub struct FailedWorld {
    /// Its seed.
    pub seed: u64,
    /// Inner obstacles.
    pub obstacles: usize,
    /// The goal.
    pub goal: [f64; 3],
    /// The first decisive check that failed (of the certificate that failed fewest).
    pub check: Option<CheckName>,
    /// Why, in words.
    pub reason: String,
}

/// A certified world in which some start did not arrive.
#[derive(Debug, Clone, Serialize)]
pub struct MissedWorld {
    /// Its seed.
    pub seed: u64,
    /// `continuous` or the rate.
    pub mode: String,
    /// Runs that did not arrive, of how many.
    pub missed: [usize; 2],
    /// The worst start.
    pub worst_start: Option<[f64; 3]>,
    /// The mode, to run the worst start again.
    #[serde(skip)]
    pub run_mode: Mode,
}

/// What `navfield bench-worlds` prints.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// Worlds drawn.
    pub worlds: usize,
    /// Worlds certified for their goal.
    pub certified: usize,
    /// Per mode, over the certified worlds.
    pub modes: Vec<ModeTotals>,
    /// Median and largest certification time, ms.
    pub certify_ms: [f64; 2],
    /// The worlds not certified, with their failed check.
    pub failing: Vec<FailedWorld>,
    /// Certified worlds where a start did not arrive.
    pub missed: Vec<MissedWorld>,
}

/// One world's outcome, reported as soon as it is done (a long run's progress).
#[derive(Debug, Clone, Serialize)]
pub struct WorldProgress {
    /// Its seed.
    pub seed: u64,
    /// Whether it was certified for its goal (`None`: not drawn, it had no valid layout).
    pub certified: Option<bool>,
    /// Its certification time, ms.
    pub certify_ms: Option<f64>,
    /// Per mode: `[reached, runs]`, in the report's mode order.
    pub reached: Vec<[usize; 2]>,
}

/// Draws `spec.worlds` worlds, certifies each for its goal, and sweeps each certified one
/// continuous and at every rate; `tick` after each world with its outcome.
pub fn bench_worlds(spec: &BenchSpec, mut tick: impl FnMut(&WorldProgress)) -> BenchReport {
    let mut modes: Vec<(Mode, ModeTotals)> = std::iter::once(Mode::Adaptive(Tolerances::default()))
        .chain(spec.rates.iter().map(|&rate| Mode::Sampled { rate }))
        .map(|m| {
            let name = match m {
                Mode::Sampled { rate } => format!("{rate} Hz"),
                _ => "continuous".into(),
            };
            let totals = ModeTotals {
                mode: name,
                ..ModeTotals::default()
            };
            (m, totals)
        })
        .collect();
    let (mut certified, mut ms, mut failing, mut missed) = (0, Vec::new(), Vec::new(), Vec::new());
    for k in 0..spec.worlds {
        let seed = spec.seed + k as u64;
        let mut progress = WorldProgress {
            seed,
            certified: None,
            certify_ms: None,
            reached: Vec::new(),
        };
        let Some(world) = random_world(seed) else {
            tick(&progress);
            continue;
        };
        let goal = world.goal.unwrap_or(State::new(0.0, 0.0, 0.0));
        let tuned = tune(&world, &goal).map(|t| t.certified());
        let fail = |check, reason: String| FailedWorld {
            seed,
            obstacles: world.inner().len(),
            goal: [goal.x, goal.y, goal.z],
            check,
            reason,
        };
        let t = match tuned {
            Err(e) => {
                failing.push(fail(None, e.to_string()));
                progress.certified = Some(false);
                tick(&progress);
                continue;
            }
            Ok(Err(u)) => {
                ms.push(u.certificate.ms);
                failing.push(fail(u.certificate.failure().map(|c| c.name), u.to_string()));
                (progress.certified, progress.certify_ms) = (Some(false), Some(u.certificate.ms));
                tick(&progress);
                continue;
            }
            Ok(Ok(t)) => t,
        };
        ms.push(t.certificate.ms);
        (progress.certified, progress.certify_ms) = (Some(true), Some(t.certificate.ms));
        certified += 1;
        let sc = Scenario::from_tuned(world, goal, t, ControllerConfig::default());
        let starts = random_starts(&sc, spec.starts, seed);
        for (mode, totals) in modes.iter_mut() {
            let before = [totals.reached, totals.runs];
            if let Some(m) = sweep_world(&sc, &starts, spec, seed, *mode, totals) {
                missed.push(m);
            }
            progress
                .reached
                .push([totals.reached - before[0], totals.runs - before[1]]);
        }
        tick(&progress);
    }
    let modes = modes
        .into_iter()
        .map(|(_, mut totals)| {
            totals.times_s.sort_by(f64::total_cmp);
            totals.median_time_to_goal_s = nearest_rank(&totals.times_s, 0.5);
            totals.p90_time_to_goal_s = nearest_rank(&totals.times_s, 0.9);
            totals
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    BenchReport {
        worlds: spec.worlds,
        certified,
        modes,
        certify_ms: [
            nearest_rank(&ms, 0.5).unwrap_or(f64::NAN),
            nearest_rank(&ms, 1.0).unwrap_or(f64::NAN),
        ],
        failing,
        missed,
    }
}

/// The world's `starts` in one mode, added to that mode's `totals`; the world as missed if a
/// start did not arrive or collided.
fn sweep_world(
    sc: &Scenario,
    starts: &[State],
    spec: &BenchSpec,
    seed: u64,
    mode: Mode,
    totals: &mut ModeTotals,
) -> Option<MissedWorld> {
    let opts = SimOptions {
        mode,
        ..spec.options
    };
    let (s, runs) = sweep(sc, starts, &opts, || {});
    totals.runs += s.runs;
    totals.reached += s.reached;
    totals.collisions += s.collisions;
    let arrived = runs.iter().filter(|r| r.reached);
    totals
        .times_s
        .extend(arrived.filter_map(|r| r.time_to_goal_s));
    (s.reached < s.runs || s.collisions > 0).then(|| MissedWorld {
        seed,
        mode: totals.mode.clone(),
        missed: [s.runs - s.reached, s.runs],
        worst_start: s.worst_start,
        run_mode: mode,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_worlds_are_valid_repeatable_and_keep_their_gaps() {
        for seed in 0..4 {
            let w = random_world(seed).expect("a world");
            assert!((1..=6).contains(&w.inner().len()));
            assert!(keeps_gaps(&w));
            let g = w.goal.unwrap();
            assert!(w.is_free(&Point2::new(g.x, g.y)));
            let again = random_world(seed).unwrap();
            assert_eq!(again.goal, w.goal);
            assert_eq!(again.obstacles.len(), w.obstacles.len());
            // Its YAML is the same world.
            let yaml = serde_yaml::to_string(&random_world_file(seed).unwrap()).unwrap();
            let read = World::from_yaml(&yaml).unwrap();
            assert_eq!(read.goal, w.goal);
            for (a, b) in read.obstacles.iter().zip(&w.obstacles) {
                assert_eq!(a.shape, b.shape, "{yaml}");
            }
        }
    }
}
