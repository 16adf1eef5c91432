//! The certificate of a world for one goal: named checks that V_n is a navigation function
//! there (Rimon–Koditschek: a unique minimum, non-degenerate critical points, maximal on the
//! obstacles), and that the controller can use it (no valley along a surface, not flat).
//!
//! The checks read the critical points ([`critical_points`](crate::model::critical)) and
//! sample V_n on rays normal to every obstacle surface and on the grid. They are decisive
//! (a failure refuses the goal, or makes navfield raise λ_s and κ) except
//! [`CheckName::MapFold`]: a fold of the star-to-sphere map that creates no critical point is
//! harmless in practice (Case 2 of the paper at λ_s = 1e6: every start arrives).

use crate::model::critical::{CriticalKind, CriticalReport, Warning};
use crate::model::navigation_function::NavigationFunction;
use crate::model::obstacle::Side;
use crate::model::world::World;
use nalgebra::Point2;
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::PI;

/// Rays per obstacle surface for [`CheckName::SurfaceValleys`].
pub const VALLEY_RAYS: usize = 180;
/// O_i at the samples of each ray, from far to near: 1e-1 down to 1e-10, two per decade.
pub const VALLEY_LEVELS: usize = 19;
/// A ray fails when V_n falls towards the obstacle by more than this between two samples.
pub const VALLEY_TOLERANCE: f64 = 1e-9;
/// Rays whose fall lies within this distance (m) of a saddle are the saddle's, not a valley.
pub const SADDLE_EXEMPTION: f64 = 0.05;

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
    /// Wall time of the certification (critical points included), ms.
    pub ms: f64,
}

impl Certificate {
    /// The first decisive check that failed.
    pub fn failure(&self) -> Option<&Check> {
        self.checks.iter().find(|c| c.decisive && !c.passed)
    }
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

/// The smallest ‖∇V_n‖ on a grid of free points at least [`FLATNESS_EXEMPTION`] from every
/// critical point in `points`: its value, where, and the 1 % quantile.
pub fn flattest(
    world: &World,
    nf: &NavigationFunction,
    points: &[Point2<f64>],
) -> (f64, Point2<f64>, f64) {
    let (lo, hi) = world.bounds();
    let h = (hi - lo) / FLATNESS_GRID as f64;
    let mut g: Vec<(f64, Point2<f64>)> = (0..(FLATNESS_GRID + 1).pow(2))
        .into_par_iter()
        .filter_map(|k| {
            let (i, j) = (k / (FLATNESS_GRID + 1), k % (FLATNESS_GRID + 1));
            let p = Point2::new(lo.x + i as f64 * h.x, lo.y + j as f64 * h.y);
            let far = points.iter().all(|c| (c - p).norm() >= FLATNESS_EXEMPTION);
            (world.is_free(&p) && far).then(|| (nf.vn_gradient(&p).1.norm(), p))
        })
        // Where V_n is undefined the model-world check fails already.
        .filter(|(g, _)| g.is_finite())
        .collect();
    g.sort_by(|a, b| a.0.total_cmp(&b.0));
    match g.first() {
        Some(&(v, p)) => (v, p, g[g.len() / 100].0),
        None => (f64::INFINITY, nf.goal(), f64::INFINITY),
    }
}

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
    checks.push(flatness_check(world, nf, critical));
    let p = nf.params();
    Certificate {
        passed: checks.iter().all(|c| c.passed || !c.decisive),
        kappa: p.kappa,
        lambda_s: p.lambda_s,
        checks,
        ms: started.elapsed().as_secs_f64() * 1e3,
    }
}

fn check(name: CheckName, passed: bool, figure: f64, detail: String) -> Check {
    Check {
        name,
        passed,
        decisive: name.decisive(),
        figure,
        detail,
    }
}

/// The checks that the critical-point search decides: the map on the grid, the minima, the
/// Morse count and degenerate points.
fn critical_checks(world: &World, critical: &CriticalReport) -> Vec<Check> {
    let (mut outside, mut folded, mut morse) = (None, None, None);
    for w in &critical.warnings {
        match w {
            Warning::MapLeavesModelWorld { points, free, .. } => {
                outside = Some((*points, *free, w))
            }
            Warning::MapFolds { points, free, .. } => folded = Some((*points, *free, w)),
            Warning::MorseCount { found, .. } => morse = Some((*found, w)),
            _ => {}
        }
    }
    let map = |name, m: Option<(usize, usize, &Warning)>| match m {
        Some((n, free, w)) => check(name, false, n as f64 / free.max(1) as f64, w.to_string()),
        None => check(name, true, 0.0, "none".into()),
    };
    let of = |kind: CriticalKind| -> Vec<String> {
        let at = critical.points.iter().filter(|p| p.kind == kind);
        at.map(|p| format!("({:.3}, {:.3})", p.x, p.y)).collect()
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
                false => format!("besides the goal: {}", minima.join(", ")),
            },
        ),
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
                false => degenerate.join(", "),
            },
        ),
    ]
}

/// [`CheckName::SurfaceValleys`]: the number of failing rays; the deepest fall in words.
fn valley_check(world: &World, nf: &NavigationFunction, critical: &CriticalReport) -> Check {
    let saddles: Vec<Point2<f64>> = critical.saddles().map(|p| p.position()).collect();
    let mut valleys = surface_valleys(world, nf, &saddles);
    valleys.sort_by(|a, b| b.depth.total_cmp(&a.depth));
    let detail = match valleys.first() {
        None => "none".to_string(),
        Some(v) => format!(
            "{} of {} rays; V_n falls by {:.2e} towards {} at ({:.3}, {:.3}) (O_i = {:.1e}): \
             robots can slide along that surface",
            valleys.len(),
            VALLEY_RAYS * world.obstacles.len(),
            v.depth,
            world.obstacles[v.obstacle].name,
            v.at.x,
            v.at.y,
            v.o
        ),
    };
    let n = valleys.len();
    check(CheckName::SurfaceValleys, n == 0, n as f64, detail)
}

/// [`CheckName::Flatness`]: the smallest ‖∇V_n‖ away from the critical points against
/// [`FLATNESS_BOUND`], and the smallest Hessian eigenvalue at the goal against
/// [`GOAL_CURVATURE_BOUND`]; the figure is the former.
fn flatness_check(world: &World, nf: &NavigationFunction, critical: &CriticalReport) -> Check {
    let points: Vec<Point2<f64>> = critical.points.iter().map(|p| p.position()).collect();
    let (g, at, q) = flattest(world, nf, &points);
    let curvature = critical
        .points
        .iter()
        .find(|p| p.kind == CriticalKind::Goal)
        .map_or(f64::NAN, |p| {
            p.hessian_eigenvalues
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min)
        });
    let detail = format!(
        "min ‖∇V_n‖ {g:.2e} (bound {FLATNESS_BOUND:.0e}) at ({:.3}, {:.3}), 1 % quantile {q:.2e}; \
         smallest Hessian eigenvalue at the goal {curvature:.2e} (bound {GOAL_CURVATURE_BOUND:.1e})",
        at.x, at.y
    );
    let passed = g >= FLATNESS_BOUND && curvature >= GOAL_CURVATURE_BOUND;
    check(CheckName::Flatness, passed, g, detail)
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
    let rays: Vec<(usize, usize)> = (0..world.obstacles.len())
        .flat_map(|i| (0..VALLEY_RAYS).map(move |k| (i, k)))
        .collect();
    rays.par_iter()
        .filter_map(|&(i, k)| {
            let o = &world.obstacles[i];
            let b = o
                .shape
                .boundary_point(2.0 * PI * k as f64 / VALLEY_RAYS as f64);
            // The normal into free space, and |∇O_i| along it.
            let n = o.shape.normal(&b);
            let n = match o.side {
                Side::Inner => n,
                Side::Boundary => -n,
            };
            let slope = (o.at(&(b + n * 1e-6)) - o.at(&b)) / 1e-6;
            if !(slope.is_finite() && slope > 0.0) {
                return None;
            }
            let mut high: Option<f64> = None;
            let mut valley: Option<Valley> = None;
            for l in 0..VALLEY_LEVELS {
                let target = 10f64.powf(-1.0 - 0.5 * l as f64);
                let p = b + n * (target / slope);
                if !world.is_free(&p) {
                    high = None;
                    continue;
                }
                let v = nf.vn(&p);
                let near_saddle = saddles.iter().any(|s| (s - p).norm() < SADDLE_EXEMPTION);
                match high {
                    Some(h) if v < h - VALLEY_TOLERANCE && !near_saddle => {
                        let depth = h - v;
                        if valley.is_none_or(|w| depth > w.depth) {
                            valley = Some(Valley {
                                obstacle: i,
                                at: p,
                                o: o.at(&p),
                                depth,
                            });
                        }
                    }
                    _ => {}
                }
                high = Some(high.map_or(v, |h| h.max(v)));
            }
            valley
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
    const ROOM: &str = include_str!("../../config/worlds/room.yaml");

    #[test]
    fn the_papers_cases_are_certified() {
        let c = certificate(CASE1, [0.0, 0.0, 0.0], None);
        assert!(c.passed && c.checks.iter().all(|k| k.passed), "{c:#?}");
        assert_eq!(c.checks.len(), 7);
        // Case 2 folds the map on 2.8 % of its free space, which is information only.
        let c = certificate(CASE2, [0.0, 0.0, 0.0], None);
        assert!(c.passed, "{c:#?}");
        let fold = check(&c, CheckName::MapFold);
        assert!(!fold.passed && !fold.decisive && (fold.figure - 574.0 / 20387.0).abs() < 1e-12);
        assert_eq!(check(&c, CheckName::MorseCount).figure, -1.0);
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
        // With λ_s = 1e9 the room's Morse count is off by one at κ = 4: the saddle in the
        // desk's valley lies closer to its surface than the search's thinnest layer.
        let c = certificate(ROOM, goal, Some((4.0, 1e9)));
        let m = check(&c, CheckName::MorseCount);
        assert!(!m.passed && m.figure == -2.0, "{m:?}");
        // Goal (1, -2) of Case 2 has two spurious minima with κ = 2.
        let c = certificate(CASE2, [1.0, -2.0, 2.5], None);
        let m = check(&c, CheckName::Minima);
        assert!(!m.passed && m.figure == 2.0, "{m:?}");
    }
}
