//! The certificate of a world for one goal: named checks that V_n is a navigation function
//! there (Rimon–Koditschek: a unique minimum, non-degenerate critical points, maximal on the
//! obstacles), and that the controller can use it (no valley along a surface, not flat).
//!
//! The checks read the critical points ([`critical_points`](crate::model::critical)) and
//! sample V_n on rays normal to every obstacle surface and on the grid. They are decisive
//! (a failure refuses the goal, or makes navfield raise λ_s and κ) except
//! [`CheckName::MapFold`]: a fold of the star-to-sphere map that creates no critical point is
//! harmless in practice (Case 2 of the paper at λ_s = 1e6: every start arrives).

use crate::model::critical::{
    critical_points, map_stays_in_model_world, CriticalKind, CriticalReport, Warning,
};
use crate::model::navigation_function::NavigationFunction;
use crate::model::obstacle::Side;
use crate::model::world::{NavigationParams, Setting, Tuning, World, WorldError};
use crate::State;
use nalgebra::{Point2, SymmetricEigen, Vector2, Vector3};
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::PI;

/// Rays per obstacle surface for [`CheckName::SurfaceValleys`].
pub const VALLEY_RAYS: usize = 180;
/// O_i at the samples of each ray, from far to near: 1e-1 down to 1e-10, two per decade.
pub const VALLEY_LEVELS: usize = 19;
/// A ray fails when V_n falls towards the obstacle by more than this between two samples.
pub const VALLEY_TOLERANCE: f64 = 1e-9;
/// A valley deeper than this fails the check; shallower ones are reported only. Set between
/// the room's desk (κ 4, λ_s 1e8: depth 2.75e-2, 3 of 200 starts end against the desk) and
/// Case 2 with goal (1, -2, 2.5) (κ 3, λ_s 1e6: depth 3.0e-3, every start arrives
/// continuous and at 20 and 50 Hz).
pub const VALLEY_DEPTH_BOUND: f64 = 1e-2;
/// Rays whose fall lies within this distance (m) of a saddle are the saddle's, not a valley.
pub const SADDLE_EXEMPTION: f64 = 0.05;
/// The least V_n on the surfaces ([`surface_minimum`]) that passes. V_n is 1 on every
/// surface of a navigation function; at O_i = 1e-10 the worlds we certify give 0.983 (Case 1)
/// to 0.99999, while two random worlds (50 and 9 of `bench-worlds --seed 1`) whose continuous
/// runs hit the wall behind the goal, or crept against it, gave 0.005 and 0.10.
pub const SURFACE_VALUE_BOUND: f64 = 0.9;

/// The name of a check, as the certificate gives it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CheckName {
    /// r̂ (eq 37) stays in the model sphere world: every Ô_i(r̂) > 0 on the grid.
    ModelWorld,
    /// The star-to-sphere map does not fold (det ∂r̂/∂r > 0 on the grid). Information only.
    MapFold,
    /// Exactly one minimum: the goal.
    Minima,
    /// Minima − saddles + maxima = 1 − (number of inner obstacles).
    MorseCount,
    /// No degenerate critical point.
    Degenerate,
    /// Along rays normal to every surface, V_n rises towards the obstacle through its s_i layer.
    SurfaceValleys,
    /// ‖∇V_n‖ away from the critical points, and V's curvature at the goal, are large enough
    /// to arrive within t_max.
    Flatness,
    /// V_n is (close to) 1 on every surface, so that the law's descent keeps the robot off it.
    SurfaceValue,
    /// The gradient flow of V_n reaches a critical point within t_max / 2 from every start.
    FlowTime,
}

impl CheckName {
    /// Whether a failure refuses the goal.
    pub fn decisive(self) -> bool {
        self != CheckName::MapFold
    }
}

impl std::fmt::Display for CheckName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = match self {
            CheckName::ModelWorld => "model_world",
            CheckName::MapFold => "map_fold",
            CheckName::Minima => "minima",
            CheckName::MorseCount => "morse_count",
            CheckName::Degenerate => "degenerate",
            CheckName::SurfaceValleys => "surface_valleys",
            CheckName::Flatness => "flatness",
            CheckName::SurfaceValue => "surface_value",
            CheckName::FlowTime => "flow_time",
        };
        f.write_str(s)
    }
}

/// One check's outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    /// Which check.
    pub name: CheckName,
    /// Whether it passed.
    pub passed: bool,
    /// Whether a failure refuses the goal.
    pub decisive: bool,
    /// Its figure: the failing fraction of grid points, a count, or a Morse count.
    pub figure: f64,
    /// Where it failed (or the figure was taken), (x, y), if at one place.
    pub at: Option<[f64; 2]>,
    /// What was found, and where, in words.
    pub detail: String,
}

/// Whether V_n for one goal, with one κ and λ_s, passed every decisive check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Certificate {
    /// Every decisive check passed.
    pub passed: bool,
    /// κ of eq 36 used.
    pub kappa: f64,
    /// λ_s of eq 38 used.
    pub lambda_s: f64,
    /// The checks, in the order of [`CheckName`].
    pub checks: Vec<Check>,
    /// Wall time of the certification (critical points included; with the search, all of it), ms.
    pub ms: f64,
    /// Pairs (κ, λ_s) certified by the search to reach this one (1 without a search).
    pub tried: usize,
    /// Whether κ and λ_s were searched or fixed (`navigation.tuning`).
    pub tuning: Tuning,
}

impl Certificate {
    /// The first decisive check that failed.
    pub fn failure(&self) -> Option<&Check> {
        self.checks.iter().find(|c| c.decisive && !c.passed)
    }

    /// A few lines for a display (RViz text): the verdict with κ, λ_s and the time, then one
    /// line a check with its figure (`info` for a failed check that is information only).
    pub fn summary(&self) -> String {
        let verdict = match self.passed {
            true => "certified",
            false => "NOT certified",
        };
        let mut lines = vec![format!(
            "{verdict}: κ {}, λ_s {:e} ({} tried, {:.0} ms)",
            self.kappa, self.lambda_s, self.tried, self.ms
        )];
        for c in &self.checks {
            let mark = match (c.passed, c.decisive) {
                (true, _) => "ok",
                (false, true) => "FAILED",
                (false, false) => "info",
            };
            lines.push(format!("{} {mark} ({:.3e})", c.name, c.figure));
        }
        lines.join("\n")
    }
}

impl CheckName {
    /// What to change in the world when this check fails for every κ and λ_s tried.
    pub fn advice(self) -> &'static str {
        match self {
            CheckName::ModelWorld => {
                "obstacles are too close to each other or to the boundary for their model disks: \
                 move them apart or give them a smaller disk_radius"
            }
            CheckName::MapFold => "the map folds; this alone refuses nothing",
            CheckName::Minima => "move the goal, or the obstacle next to the minimum",
            CheckName::MorseCount | CheckName::Degenerate => {
                "V_n is not a Morse function with the critical points found: move the goal a \
                 little, or the obstacles apart"
            }
            CheckName::SurfaceValleys => {
                "the obstacle reaches far beyond its model disk: make it rounder (or split it \
                 into rounder pieces), or give it a larger disk_radius"
            }
            CheckName::Flatness => {
                "the field is too flat to arrive within t_max: move the goal away from the walls, \
                 or give the boundary a smaller disk_radius"
            }
            CheckName::FlowTime => {
                "the field is too flat on the way to the goal to arrive within t_max: move the \
                 goal towards the middle of the free space, or shrink the open space around it"
            }
            CheckName::SurfaceValue => {
                "V_n does not reach 1 on a surface near the goal: move the goal away from that \
                 surface"
            }
        }
    }
}

/// The largest κ the per-goal search tries (steps of 1 from its start).
pub const KAPPA_MAX: f64 = 8.0;
/// The largest λ_s the per-goal search tries (powers of ten from its start). s_i (eq 38) weighs
/// λ_s against products of the other obstacles' O_j, which grow like the fourth power of the
/// distance for quartics: random worlds with five or six obstacles keep r̂ in the model world
/// only from 1e12-1e16 on.
pub const LAMBDA_S_MAX: f64 = 1e20;

/// V_n for one goal with the κ and λ_s chosen for it, its critical points and its certificate.
#[derive(Debug, Clone)]
pub struct Tuned {
    /// V for the goal.
    pub nf: NavigationFunction,
    /// Its critical points, and the warnings (with [`Warning::Raised`] where the file's values
    /// were raised).
    pub critical: CriticalReport,
    /// Its certificate; [`Certificate::ms`] and [`Certificate::tried`] count the whole search.
    pub certificate: Certificate,
}

impl Tuned {
    /// This, if its certificate passed.
    pub fn certified(self) -> Result<Tuned, Uncertified> {
        match self.certificate.passed {
            true => Ok(self),
            false => Err(Uncertified {
                certificate: self.certificate,
            }),
        }
    }
}

/// A goal for which no κ and λ_s tried pass every decisive check. `Display` names the failed
/// check, where, and what to change in the world.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", refusal(certificate))]
pub struct Uncertified {
    /// The certificate that failed fewest decisive checks.
    pub certificate: Certificate,
}

fn refusal(c: &Certificate) -> String {
    let tried = match c.tuning {
        Tuning::Fixed => format!("with the fixed κ {} and λ_s {:e}", c.kappa, c.lambda_s),
        Tuning::Raise => format!(
            "for any κ up to {KAPPA_MAX} and λ_s up to {LAMBDA_S_MAX:e} ({} tried; fewest failures at \
             κ {}, λ_s {:e})",
            c.tried, c.kappa, c.lambda_s
        ),
    };
    match c.failure() {
        Some(f) => format!(
            "V_n is not certified {tried}: check {} failed{}: {}; {}",
            f.name,
            f.at.map_or(String::new(), |p| format!(" at ({:.3}, {:.3})", p[0], p[1])),
            f.detail,
            f.name.advice()
        ),
        None => format!("V_n is not certified {tried}"),
    }
}

/// Chooses κ and λ_s for `goal` as the world's `navigation` block says, and certifies V_n.
///
/// λ_s goes up from its start by powers of ten to [`LAMBDA_S_MAX`]; at each, κ goes up from its
/// start by 1 to [`KAPPA_MAX`]; the first pair whose certificate passes is taken (smallest λ_s,
/// then smallest κ). A λ_s whose map leaves the model world is passed over on the grid alone,
/// and a κ whose goal is too flat on one Hessian, while larger ones remain; κ stops rising at a
/// λ_s once the field is too flat away from the goal. With
/// [`Tuning::Fixed`] only the file's pair is certified. When nothing passes, the certificate
/// that failed fewest decisive checks (the first of them) is returned, not passed
/// ([`Tuned::certified`] tells). `WorldError` only where V cannot be built for the goal.
pub fn tune(world: &World, goal: &State) -> Result<Tuned, WorldError> {
    let started = std::time::Instant::now();
    let start = world.nav;
    let fixed = world.navigation.tuning == Tuning::Fixed;
    let steps = |from: f64, to: f64, next: fn(f64) -> f64| -> Vec<f64> {
        let mut v = vec![from];
        while !fixed && next(*v.last().unwrap()) <= to * (1.0 + 1e-12) {
            v.push(next(*v.last().unwrap()));
        }
        v
    };
    let lambdas = steps(start.lambda_s, LAMBDA_S_MAX, |l| l * 10.0);
    let kappas = steps(start.kappa, KAPPA_MAX, |k| k + 1.0);
    let goal_at = Point2::new(goal.x, goal.y);
    let (mut best, mut tried): (Option<(usize, Tuned)>, usize) = (None, 0);
    for (li, &lambda_s) in lambdas.iter().enumerate() {
        let at = |kappa| NavigationParams {
            kappa,
            lambda_s,
            ..start
        };
        let last_lambda = li + 1 == lambdas.len();
        let nf = NavigationFunction::with_params(world, goal_at, at(kappas[0]))?;
        if !last_lambda && !map_stays_in_model_world(world, &nf) {
            continue;
        }
        for (ki, &kappa) in kappas.iter().enumerate() {
            let nf = NavigationFunction::with_params(world, goal_at, at(kappa))?;
            let more = ki + 1 < kappas.len() || !last_lambda;
            if more && goal_curvature(&nf) < GOAL_CURVATURE_BOUND {
                continue;
            }
            let critical = critical_points(world, &nf, goal.z);
            let certificate = certify(world, &nf, &critical, started);
            tried += 1;
            log::debug!(
                "κ {kappa}, λ_s {lambda_s:e}: {}",
                match certificate.failure() {
                    Some(f) => format!("{} failed: {}", f.name, f.detail),
                    None => "passed".into(),
                }
            );
            let failures = certificate
                .checks
                .iter()
                .filter(|c| c.decisive && !c.passed)
                .count();
            let t = Tuned {
                nf,
                critical,
                certificate,
            };
            if failures == 0 {
                return Ok(finish(world, t, started, tried));
            }
            // ‖∇V_n‖ away from the goal only falls as κ grows (V_n flattens towards 1): a
            // field flat there at this κ is flatter at every larger one. (Not so the flow
            // time: random world 51 flows for 234 s at κ 2 and 122 s at κ 3, λ_s 1e6.)
            let flat =
                t.certificate.checks.iter().any(|c| {
                    c.name == CheckName::Flatness && !c.passed && c.figure < FLATNESS_BOUND
                });
            if best.as_ref().is_none_or(|b| failures < b.0) {
                best = Some((failures, t));
            }
            if flat {
                break;
            }
        }
    }
    let best = best.expect("the last pair is always certified").1;
    Ok(finish(world, best, started, tried))
}

/// The search's totals in the certificate, and a warning for each value of the file raised.
fn finish(world: &World, mut t: Tuned, started: std::time::Instant, tried: usize) -> Tuned {
    t.certificate.ms = started.elapsed().as_secs_f64() * 1e3;
    t.certificate.tried = tried;
    let used = t.nf.params();
    let given = [
        ("navigation.kappa", world.navigation.kappa, used.kappa),
        (
            "navigation.lambda_s",
            world.navigation.lambda_s,
            used.lambda_s,
        ),
    ];
    for (parameter, setting, to) in given {
        if let Setting::Value(from) = setting {
            if from != to {
                t.critical.warnings.push(Warning::Raised {
                    parameter,
                    from,
                    to,
                });
            }
        }
    }
    t
}

/// Grid points per side for [`CheckName::Flatness`].
pub const FLATNESS_GRID: usize = 100;
/// Points closer than this (m) to a critical point are not judged for flatness.
pub const FLATNESS_EXEMPTION: f64 = 0.5;
/// The gain α and the time limit t_max the flatness bounds are made for: the defaults of the
/// control law (eq 42) and of the offline runs.
pub const DESIGN_ALPHA: f64 = 10.0;
/// See [`DESIGN_ALPHA`], s.
pub const DESIGN_T_MAX: f64 = 400.0;
/// The smallest ‖∇V_n‖ allowed away from the critical points: there the law moves the robot at
/// about α‖∇V_n‖, so the bound is 1 cm/s at α = [`DESIGN_ALPHA`], at which a 4 m stretch takes
/// the whole [`DESIGN_T_MAX`].
pub const FLATNESS_BOUND: f64 = 0.01 / DESIGN_ALPHA;
/// The smallest eigenvalue of the Hessian of V at the goal allowed: near the goal the error
/// decays like exp(-α λ t), and going from 1 m to the 0.01 m tolerance (a factor e^4.6) must
/// take at most half of [`DESIGN_T_MAX`].
pub const GOAL_CURVATURE_BOUND: f64 = 2.0 * 4.605_170_185_988_091 / (DESIGN_ALPHA * DESIGN_T_MAX);

/// The free points of an (n + 1) x (n + 1) grid over the world's bounds at least
/// [`FLATNESS_EXEMPTION`] from every critical point in `points`, in parallel.
fn far_grid<'a>(
    world: &'a World,
    points: &'a [Point2<f64>],
    n: usize,
) -> impl ParallelIterator<Item = Point2<f64>> + 'a {
    let (lo, hi) = world.bounds();
    let h = (hi - lo) / n as f64;
    (0..(n + 1).pow(2)).into_par_iter().filter_map(move |k| {
        let (i, j) = (k / (n + 1), k % (n + 1));
        let p = Point2::new(lo.x + i as f64 * h.x, lo.y + j as f64 * h.y);
        let far = points.iter().all(|c| (c - p).norm() >= FLATNESS_EXEMPTION);
        (world.is_free(&p) && far).then_some(p)
    })
}

/// The smallest ‖∇V_n‖ on a grid of free points at least [`FLATNESS_EXEMPTION`] from every
/// critical point in `points`: its value, where, and the 1 % quantile.
pub fn flattest(
    world: &World,
    nf: &NavigationFunction,
    points: &[Point2<f64>],
) -> (f64, Point2<f64>, f64) {
    let mut g: Vec<(f64, Point2<f64>)> = far_grid(world, points, FLATNESS_GRID)
        .map(|p| (nf.vn_gradient(&p).1.norm(), p))
        // Where V_n is undefined the model-world check fails already.
        .filter(|(g, _)| g.is_finite())
        .collect();
    g.sort_by(|a, b| a.0.total_cmp(&b.0));
    match g.first() {
        Some(&(v, p)) => (v, p, g[g.len() / 100].0),
        None => (f64::INFINITY, nf.goal(), f64::INFINITY),
    }
}

/// The time the gradient flow ż = -α ∇V_n (α = [`DESIGN_ALPHA`]) takes from a grid of free
/// starts (every [`FLOW_STRIDE`]-th point of the flatness grid) to within
/// [`FLATNESS_EXEMPTION`] of a critical point in `points` (the goal, or a saddle, where the
/// escape of Sect. 3.3 takes over) or a surface: the longest, where it starts, and the median.
/// A flow is followed for at most [`DESIGN_T_MAX`] (its time is then just above it), and is
/// infinite where it stops short in [`FLOW_STEPS_MAX`] steps.
///
/// The pointwise bound of [`CheckName::Flatness`] misses a long way through a field that is
/// only moderately flat: random world 71 of `bench-worlds --seed 1` has ‖∇V_n‖ >= 1.2e-3
/// everywhere, yet flows of 700 s, and the law left 22 of 50 starts short of the goal.
pub fn flow_times(world: &World, nf: &NavigationFunction, points: &[Point2<f64>]) -> FlowTimes {
    let mut t: Vec<(f64, bool, Point2<f64>)> = far_grid(world, points, FLATNESS_GRID / FLOW_STRIDE)
        .map(|p| {
            let (t, surface) = flow_time(world, nf, points, p);
            (t, surface, p)
        })
        .collect();
    t.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (longest, _, from) = t.first().copied().unwrap_or((0.0, false, nf.goal()));
    FlowTimes {
        longest,
        from,
        median: t.get(t.len() / 2).map_or(0.0, |m| m.0),
        starts: t.len(),
        on_surfaces: t.iter().filter(|f| f.1).count(),
    }
}

/// What [`flow_times`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowTimes {
    /// The longest flow time, s.
    pub longest: f64,
    /// Its start.
    pub from: Point2<f64>,
    /// The median flow time, s.
    pub median: f64,
    /// Starts flowed.
    pub starts: usize,
    /// Flows that ended on a surface (see [`flow_time`]).
    pub on_surfaces: usize,
}

/// Grid stride of [`flow_times`]' starts.
pub const FLOW_STRIDE: usize = 4;
/// The longest flow time allowed, s: half of [`DESIGN_T_MAX`], the other half for what the
/// unicycle loses to the gradient flow (it moves only along its heading, and turns first).
pub const FLOW_TIME_BOUND: f64 = DESIGN_T_MAX / 2.0;
/// The longest path step of [`flow_time`], m.
const FLOW_STEP: f64 = 0.02;

/// The flow time of [`flow_times`] from `p`, and whether the flow ended on a surface: midpoint
/// steps along the direction of -∇V_n, of at most [`FLOW_STEP`], halved until V_n falls and
/// the point is free, each taking its length over the speed α‖∇V_n‖. A flow whose step falls
/// below [`FLOW_STEP_MIN`] has reached the thin s_i layer of a surface, where ∇V_n turns
/// within a step; it ends there (the surface checks judge the surfaces).
fn flow_time(
    world: &World,
    nf: &NavigationFunction,
    points: &[Point2<f64>],
    mut p: Point2<f64>,
) -> (f64, bool) {
    let (mut t, mut ds) = (0.0, FLOW_STEP);
    let (mut v, mut g) = nf.vn_gradient(&p);
    for _ in 0..FLOW_STEPS_MAX {
        if t > DESIGN_T_MAX || points.iter().any(|c| (c - p).norm() < FLATNESS_EXEMPTION) {
            return (t, false);
        }
        let mid = p - g * (0.5 * ds / g.norm());
        let (_, gm) = nf.vn_gradient(&mid);
        let q = p - gm * (ds / gm.norm());
        let (vq, gq) = nf.vn_gradient(&q);
        if vq.is_nan() || vq >= v || !world.is_free(&q) || !gq.norm().is_finite() {
            ds *= 0.5;
            if ds < FLOW_STEP_MIN {
                return (t, true);
            }
            continue;
        }
        t += ds / (DESIGN_ALPHA * gm.norm());
        (p, v, g) = (q, vq, gq);
        ds = (2.0 * ds).min(FLOW_STEP);
    }
    (f64::INFINITY, false)
}

/// Steps of [`flow_time`] (halvings included) before it gives up: at most 400 m of path.
const FLOW_STEPS_MAX: usize = 20_000;
/// The shortest step of [`flow_time`], m.
const FLOW_STEP_MIN: f64 = 1e-4;

/// A point of a ray where V_n falls towards an obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Valley {
    /// Index of the obstacle in the world (0: the boundary).
    pub obstacle: usize,
    /// Where V_n falls, (x, y).
    pub at: Point2<f64>,
    /// O_i there.
    pub o: f64,
    /// How far V_n falls along the ray below its largest value farther out.
    pub depth: f64,
}

/// The checks of V_n `nf` in `world`, given its critical points `critical`; `started` is when
/// the certification began (for [`Certificate::ms`]).
pub fn certify(
    world: &World,
    nf: &NavigationFunction,
    critical: &CriticalReport,
    started: std::time::Instant,
) -> Certificate {
    let mut checks = critical_checks(world, critical);
    checks.push(valley_check(world, nf, critical));
    // Flatness and the flows leave out the neighbourhoods of the critical points.
    let points: Vec<Point2<f64>> = critical.points.iter().map(|p| p.position()).collect();
    checks.push(flatness_check(world, nf, &points));
    checks.push(surface_value_check(world, nf));
    // The flows are the dearest check, and meaningful only in a field that passes the others;
    // one not run decides nothing.
    checks.push(match checks.iter().find(|c| c.decisive && !c.passed) {
        None => flow_time_check(world, nf, &points),
        Some(f) => Check {
            decisive: false,
            ..check(
                CheckName::FlowTime,
                false,
                f64::NAN,
                format!("not run: {} failed", f.name),
            )
        },
    });
    let p = nf.params();
    Certificate {
        passed: checks.iter().all(|c| c.passed || !c.decisive),
        kappa: p.kappa,
        lambda_s: p.lambda_s,
        checks,
        ms: started.elapsed().as_secs_f64() * 1e3,
        tried: 1,
        tuning: world.navigation.tuning,
    }
}

fn check(name: CheckName, passed: bool, figure: f64, detail: String) -> Check {
    Check {
        name,
        passed,
        decisive: name.decisive(),
        figure,
        at: None,
        detail,
    }
}

impl Check {
    fn at(self, p: Option<Point2<f64>>) -> Check {
        Check {
            at: p.map(|p| [p.x, p.y]),
            ..self
        }
    }
}

/// The checks that the critical-point search decides: the map on the grid, the minima, the
/// Morse count and degenerate points.
fn critical_checks(world: &World, critical: &CriticalReport) -> Vec<Check> {
    let (mut outside, mut folded, mut morse) = (None, None, None);
    for w in &critical.warnings {
        match w {
            Warning::MapLeavesModelWorld {
                points, free, at, ..
            } => outside = Some((*points, *free, *at, w)),
            Warning::MapFolds {
                points, free, at, ..
            } => folded = Some((*points, *free, *at, w)),
            Warning::MorseCount { found, .. } => morse = Some((*found, w)),
            _ => {}
        }
    }
    let map = |name, m: Option<(usize, usize, [f64; 2], &Warning)>| match m {
        Some((n, free, at, w)) => {
            let c = check(name, false, n as f64 / free.max(1) as f64, w.to_string());
            c.at(Some(Point2::new(at[0], at[1])))
        }
        None => check(name, true, 0.0, "none".into()),
    };
    let of = |kind: CriticalKind| -> Vec<Point2<f64>> {
        let at = critical.points.iter().filter(|p| p.kind == kind);
        at.map(|p| p.position()).collect()
    };
    let listed = |ps: &[Point2<f64>]| -> String {
        let each: Vec<String> = ps
            .iter()
            .map(|p| format!("({:.3}, {:.3})", p.x, p.y))
            .collect();
        each.join(", ")
    };
    let (minima, degenerate) = (of(CriticalKind::LocalMinimum), of(CriticalKind::Degenerate));
    let expected = Warning::expected_morse_count(world.inner().len());
    let (found, morse) = match morse {
        Some((found, w)) => (found, w.to_string()),
        None => (expected, format!("{expected}, as expected")),
    };
    vec![
        map(CheckName::ModelWorld, outside),
        map(CheckName::MapFold, folded),
        check(
            CheckName::Minima,
            minima.is_empty(),
            minima.len() as f64,
            match minima.is_empty() {
                true => "the goal only".into(),
                false => format!("besides the goal: {}", listed(&minima)),
            },
        )
        .at(minima.first().copied()),
        check(
            CheckName::MorseCount,
            found == expected,
            found as f64,
            morse,
        ),
        check(
            CheckName::Degenerate,
            degenerate.is_empty(),
            degenerate.len() as f64,
            match degenerate.is_empty() {
                true => "none".into(),
                false => listed(&degenerate),
            },
        )
        .at(degenerate.first().copied()),
    ]
}

/// [`CheckName::SurfaceValleys`]: the number of rays whose valley is deeper than
/// [`VALLEY_DEPTH_BOUND`]; the deepest in words, and how many shallower ones there are.
fn valley_check(world: &World, nf: &NavigationFunction, critical: &CriticalReport) -> Check {
    let saddles: Vec<Point2<f64>> = critical.saddles().map(|p| p.position()).collect();
    let mut valleys = surface_valleys(world, nf, &saddles);
    valleys.sort_by(|a, b| b.depth.total_cmp(&a.depth));
    let deep = valleys
        .iter()
        .filter(|v| v.depth > VALLEY_DEPTH_BOUND)
        .count();
    let detail = match valleys.first() {
        None => "none".to_string(),
        Some(v) => format!(
            "{deep} of {} rays deeper than {VALLEY_DEPTH_BOUND:.0e} ({} shallower); V_n falls by \
             {:.2e} towards {} at ({:.3}, {:.3}) (O_i = {:.1e}){}",
            VALLEY_RAYS * world.obstacles.len(),
            valleys.len() - deep,
            v.depth,
            world.obstacles[v.obstacle].name,
            v.at.x,
            v.at.y,
            v.o,
            match deep > 0 {
                true => ": robots can slide into that surface",
                false => "",
            }
        ),
    };
    let c = check(CheckName::SurfaceValleys, deep == 0, deep as f64, detail);
    c.at(valleys.first().map(|v| v.at))
}

/// [`CheckName::SurfaceValue`]: the least V_n on the surfaces against [`SURFACE_VALUE_BOUND`].
fn surface_value_check(world: &World, nf: &NavigationFunction) -> Check {
    match surface_minimum(world, nf) {
        None => check(
            CheckName::SurfaceValue,
            true,
            1.0,
            "no surface point".into(),
        ),
        Some((v, p)) => {
            let passed = v >= SURFACE_VALUE_BOUND;
            let detail =
                format!(
                "least V_n {v:.4} (bound {SURFACE_VALUE_BOUND}) at ({:.3}, {:.3}), O_i = 1e-10{}",
                p.x,
                p.y,
                if passed { "" } else { ": the law can take a robot onto that surface" }
            );
            check(CheckName::SurfaceValue, passed, v, detail).at(Some(p))
        }
    }
}

/// [`CheckName::Flatness`]: the smallest ‖∇V_n‖ away from the critical points against
/// [`FLATNESS_BOUND`], and the smallest Hessian eigenvalue at the goal against
/// [`GOAL_CURVATURE_BOUND`]; the figure is the former.
fn flatness_check(world: &World, nf: &NavigationFunction, points: &[Point2<f64>]) -> Check {
    let (g, at, q) = flattest(world, nf, points);
    let curvature = goal_curvature(nf);
    let detail = format!(
        "min ‖∇V_n‖ {g:.2e} (bound {FLATNESS_BOUND:.0e}) at ({:.3}, {:.3}), 1 % quantile {q:.2e}; \
         smallest Hessian eigenvalue at the goal {curvature:.2e} (bound {GOAL_CURVATURE_BOUND:.1e})",
        at.x, at.y
    );
    let passed = g >= FLATNESS_BOUND && curvature >= GOAL_CURVATURE_BOUND;
    let at = if g >= FLATNESS_BOUND && !passed {
        nf.goal()
    } else {
        at
    };
    check(CheckName::Flatness, passed, g, detail).at(Some(at))
}

/// [`CheckName::FlowTime`]: the longest flow time of [`flow_times`] against
/// [`FLOW_TIME_BOUND`]; the figure is that time, s.
fn flow_time_check(world: &World, nf: &NavigationFunction, points: &[Point2<f64>]) -> Check {
    let f = flow_times(world, nf, points);
    let detail = format!(
        "the gradient flow at α {DESIGN_ALPHA} takes up to {:.0} s (bound {FLOW_TIME_BOUND:.0} s, \
         followed up to {DESIGN_T_MAX:.0} s) from ({:.3}, {:.3}) to the goal or a saddle; median \
         {:.0} s over {} starts ({} ended on a surface)",
        f.longest, f.from.x, f.from.y, f.median, f.starts, f.on_surfaces
    );
    check(
        CheckName::FlowTime,
        f.longest <= FLOW_TIME_BOUND,
        f.longest,
        detail,
    )
    .at(Some(f.from))
}

/// The smallest eigenvalue of the Hessian of V at the goal (zero heading error): how fast the
/// law closes the last metre, see [`GOAL_CURVATURE_BOUND`].
pub fn goal_curvature(nf: &NavigationFunction) -> f64 {
    let g = nf.goal();
    let (_, _, h) = nf.v_hessian(&Vector3::new(g.x, g.y, 0.0));
    SymmetricEigen::new(h)
        .eigenvalues
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

/// Rays normal to every obstacle surface ([`VALLEY_RAYS`] each) along which V_n does not rise
/// towards the obstacle: the first fall of each failing ray, from far to near. Samples are at
/// O_i = 1e-1 ... 1e-10 (by the linearisation of O_i at the surface point) and must be free;
/// falls within [`SADDLE_EXEMPTION`] of a saddle are left out (a saddle next to a surface has
/// that profile and the saddle escape handles it).
pub fn surface_valleys(
    world: &World,
    nf: &NavigationFunction,
    saddles: &[Point2<f64>],
) -> Vec<Valley> {
    surface_rays(world)
        .par_iter()
        .filter_map(|ray| {
            let at = |l: usize| ray.at(10f64.powf(-1.0 - 0.5 * l as f64));
            let mut high: Option<f64> = None;
            let mut deepest: Option<(usize, f64)> = None;
            for l in 0..VALLEY_LEVELS {
                let p = at(l);
                if !world.is_free(&p) {
                    high = None;
                    continue;
                }
                let v = nf.vn(&p);
                let near_saddle = saddles.iter().any(|s| (s - p).norm() < SADDLE_EXEMPTION);
                match high {
                    Some(h)
                        if v < h - VALLEY_TOLERANCE
                            && !near_saddle
                            && deepest.is_none_or(|(_, d)| h - v > d) =>
                    {
                        deepest = Some((l, h - v));
                    }
                    _ => {}
                }
                high = Some(high.map_or(v, |h| h.max(v)));
            }
            let (l, depth) = deepest?;
            Some(Valley {
                obstacle: ray.obstacle,
                at: at(l),
                o: world.obstacles[ray.obstacle].at(&at(l)),
                depth,
            })
        })
        .collect()
}

/// The least V_n at the surfaces: over [`VALLEY_RAYS`] points of every obstacle surface, V_n
/// where O_i = 1e-10 on the normal into free space (by the linearisation of O_i there), and
/// where. V_n is 1 on every surface of a navigation function; where it is lower, the law's
/// descent does not keep the robot off that surface.
pub fn surface_minimum(world: &World, nf: &NavigationFunction) -> Option<(f64, Point2<f64>)> {
    surface_rays(world)
        .par_iter()
        .filter_map(|ray| {
            let p = ray.at(1e-10);
            world.is_free(&p).then(|| (nf.vn(&p), p))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
}

/// A ray normal to an obstacle surface, into free space, that the surface checks sample.
struct SurfaceRay {
    /// The obstacle's index in the world.
    obstacle: usize,
    /// The surface point.
    b: Point2<f64>,
    /// The unit normal into free space.
    n: Vector2<f64>,
    /// |∇O_i| along `n` at `b`.
    slope: f64,
}

impl SurfaceRay {
    /// The point on the ray where O_i = `o` by the linearisation of O_i at the surface.
    fn at(&self, o: f64) -> Point2<f64> {
        self.b + self.n * (o / self.slope)
    }
}

/// [`VALLEY_RAYS`] rays on every obstacle surface, at equal parameter steps of its boundary;
/// those where O_i does not rise into free space are left out.
fn surface_rays(world: &World) -> Vec<SurfaceRay> {
    (0..world.obstacles.len())
        .flat_map(|i| (0..VALLEY_RAYS).map(move |k| (i, k)))
        .filter_map(|(i, k)| {
            let o = &world.obstacles[i];
            let b = o
                .shape
                .boundary_point(2.0 * PI * k as f64 / VALLEY_RAYS as f64);
            let n = o.shape.normal(&b);
            let n = match o.side {
                Side::Inner => n,
                Side::Boundary => -n,
            };
            let slope = (o.at(&(b + n * 1e-6)) - o.at(&b)) / 1e-6;
            (slope.is_finite() && slope > 0.0).then_some(SurfaceRay {
                obstacle: i,
                b,
                n,
                slope,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::critical::critical_points;
    use crate::model::world::NavigationParams;

    fn certificate(yaml: &str, goal: [f64; 3], nav: Option<(f64, f64)>) -> Certificate {
        let mut w = World::from_yaml(yaml).unwrap();
        if let Some((kappa, lambda_s)) = nav {
            w.nav = NavigationParams {
                kappa,
                lambda_s,
                ..w.nav
            };
        }
        let started = std::time::Instant::now();
        let nf = NavigationFunction::new(&w, Point2::new(goal[0], goal[1])).unwrap();
        let critical = critical_points(&w, &nf, goal[2]);
        certify(&w, &nf, &critical, started)
    }

    fn check(c: &Certificate, name: CheckName) -> &Check {
        c.checks.iter().find(|k| k.name == name).unwrap()
    }

    const CASE1: &str = include_str!("../../config/worlds/case1.yaml");
    const CASE2: &str = include_str!("../../config/worlds/case2.yaml");
    const ROOM: &str = include_str!("../../tests/fixtures/certificate/room_hand_tuned.yaml");

    #[test]
    fn the_papers_cases_are_certified() {
        let c = certificate(CASE1, [0.0, 0.0, 0.0], None);
        assert!(c.passed && c.checks.iter().all(|k| k.passed), "{c:#?}");
        assert_eq!(c.checks.len(), 9);
        // Case 2 folds the map on 2.8 % of its free space, which is information only.
        let c = certificate(CASE2, [0.0, 0.0, 0.0], None);
        assert!(c.passed, "{c:#?}");
        let fold = check(&c, CheckName::MapFold);
        assert!(!fold.passed && !fold.decisive && (fold.figure - 574.0 / 20387.0).abs() < 1e-12);
        assert_eq!(check(&c, CheckName::MorseCount).figure, -1.0);
    }

    #[test]
    fn the_search_raises_kappa_where_a_check_fails_and_a_fixed_world_is_refused() {
        // Case 2, goal (1, -2): two spurious minima at the paper's κ 2, none at κ 3.
        let w = World::from_yaml(CASE2).unwrap();
        let t = tune(&w, &State::new(1.0, -2.0, 2.5)).unwrap();
        let c = &t.certificate;
        assert!(
            c.passed && (c.kappa, c.lambda_s, c.tried) == (3.0, 1e6, 2),
            "{c:#?}"
        );
        assert!(t.critical.warnings.iter().any(|w| matches!(
            w,
            Warning::Raised { parameter: "navigation.kappa", from, to } if (*from, *to) == (2.0, 3.0)
        )));
        // The hand-tuned room, fixed: refused by its desk valley, with what to change.
        let w = World::from_yaml(ROOM).unwrap();
        let u = tune(&w, &w.goal.unwrap()).unwrap().certified().unwrap_err();
        assert_eq!(u.certificate.tried, 1);
        let msg = u.to_string();
        for s in [
            "fixed κ 4 and λ_s 1e8",
            "surface_valleys failed at (1.589, -1.606)",
            "desk",
            "disk_radius",
        ] {
            assert!(msg.contains(s), "{msg}");
        }
    }

    #[test]
    fn a_degenerate_point_fails_its_check() {
        let w = World::from_yaml(CASE1).unwrap();
        let nf = NavigationFunction::new(&w, Point2::origin()).unwrap();
        let mut critical = critical_points(&w, &nf, 0.0);
        let degenerate = |c: &CriticalReport| {
            let checks = critical_checks(&w, c);
            checks
                .into_iter()
                .find(|k| k.name == CheckName::Degenerate)
                .unwrap()
        };
        assert!(degenerate(&critical).passed);
        let mut p = critical.points[1].clone();
        p.kind = CriticalKind::Degenerate;
        critical.points.push(p);
        let d = degenerate(&critical);
        assert!(
            !d.passed && d.figure == 1.0 && d.detail.contains("(-3."),
            "{d:?}"
        );
    }

    #[test]
    fn the_rooms_desk_valley_is_caught_with_its_old_values() {
        let c = certificate(ROOM, [4.0, 2.0, std::f64::consts::FRAC_PI_2], None);
        assert!(!c.passed);
        let v = check(&c, CheckName::SurfaceValleys);
        assert!(
            !v.passed && v.figure > 0.0 && v.detail.contains("desk"),
            "{v:?}"
        );
        assert_eq!(c.failure().map(|f| f.name), Some(CheckName::SurfaceValleys));
        assert!(check(&c, CheckName::Flatness).passed);
    }

    #[test]
    fn a_flat_field_and_a_broken_map_fail_their_checks() {
        let goal = [4.0, 2.0, std::f64::consts::FRAC_PI_2];
        // κ = 2: ‖∇V_n‖ ~ 1e-4 half a metre from the goal; robots creep (0 of 200 arrive).
        let c = certificate(ROOM, goal, Some((2.0, 1e8)));
        let f = check(&c, CheckName::Flatness);
        assert!(!f.passed && f.figure < FLATNESS_BOUND, "{f:?}");
        assert!(f.detail.contains("at the goal 3.97e-4"), "{f:?}");
        // κ = 6: the goal is steep, the rest flat (‖∇V_n‖ ~ 3e-7 near a wall).
        let c = certificate(ROOM, goal, Some((6.0, 1e8)));
        let f = check(&c, CheckName::Flatness);
        assert!(!f.passed && f.figure < 1e-5, "{f:?}");
        // λ_s = 1e6 is too small for four obstacles: r̂ leaves the model world.
        let c = certificate(ROOM, goal, Some((4.0, 1e6)));
        assert!(!check(&c, CheckName::ModelWorld).passed);
        // κ = 8: so flat near the walls (‖∇V_n‖ ~ 1e-11) that the Morse count is off: a saddle
        // there is not found (or is not Morse to rounding).
        let c = certificate(ROOM, goal, Some((8.0, 1e8)));
        let m = check(&c, CheckName::MorseCount);
        assert!(!m.passed && m.figure == -1.0, "{m:?}");
        // Goal (1, -2) of Case 2 has two spurious minima with κ = 2.
        let c = certificate(CASE2, [1.0, -2.0, 2.5], None);
        let m = check(&c, CheckName::Minima);
        assert!(!m.passed && m.figure == 2.0, "{m:?}");
    }

    #[test]
    fn a_goal_next_to_a_wall_where_v_n_stays_low_fails_the_surface_value() {
        // Random world 50: at κ 2, λ_s 1e15, which passed every other check, V_n is 0.005 on
        // the wall 0.3 m behind the goal, and the continuous law ran 49 of 50 starts into it.
        let file = crate::sim::worlds::random_world_file(50).unwrap();
        let yaml = serde_yaml::to_string(&file).unwrap();
        let w = World::from_yaml(&yaml).unwrap();
        let g = w.goal.unwrap();
        let c = certificate(&yaml, [g.x, g.y, g.z], Some((2.0, 1e15)));
        let s = check(&c, CheckName::SurfaceValue);
        assert!(!s.passed && s.figure < 0.05, "{s:?}");
        // (flow_time is not run where another check failed, and then decides nothing)
        assert!(
            c.checks.iter().all(|k| k.passed
                || k.name == CheckName::SurfaceValue
                || (k.name == CheckName::FlowTime && !k.decisive && k.figure.is_nan())),
            "{c:#?}"
        );
        assert!(!c.passed);
        // The paper's worlds pass it.
        for yaml in [CASE1, CASE2] {
            let c = certificate(yaml, [0.0, 0.0, 0.0], None);
            let s = check(&c, CheckName::SurfaceValue);
            assert!(s.passed && s.figure > 0.98, "{s:?}");
        }
    }
}
