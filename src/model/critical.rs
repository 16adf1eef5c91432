//! Critical points of V_n for one goal: found, classified, and checked against the Morse count.

use crate::model::navigation_function::NavigationFunction;
use crate::model::obstacle::Side;
use crate::model::world::World;
use nalgebra::{Point2, SymmetricEigen, Vector2, Vector3};
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::PI;

/// What a critical point is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CriticalKind {
    /// The minimum at the goal.
    Goal,
    /// A saddle S_i: the Hessian of V_n has one negative eigenvalue.
    Saddle,
    /// A minimum other than the goal: a defect of the world.
    LocalMinimum,
    /// A maximum of V_n: both eigenvalues of its Hessian negative.
    Maximum,
    /// A singular Hessian of V_n: V_n is not a Morse function there.
    Degenerate,
}

/// One critical point of V_n, as `navfield world` reports it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CriticalPoint {
    /// What the point is, by the eigenvalues of the Hessian of V_n.
    pub kind: CriticalKind,
    /// Position z1, m.
    pub x: f64,
    /// Position z2, m.
    pub y: f64,
    /// V_n at the point (= V with zero heading error).
    pub v: f64,
    /// Eigenvalues of the Hessian P of V at (x, y, goal heading), ascending (eq 77).
    pub hessian_eigenvalues: [f64; 3],
    /// θ_s: direction of the negative eigenvalue's eigenvector in [0, π), saddles only.
    pub theta_s: Option<f64>,
    /// Eq 50 with z_1 along the goal heading: ∂²V/∂z_1² >= 0, so the saddle can attract.
    pub attracting: Option<bool>,
}

impl CriticalPoint {
    /// (x, y) as a point, m.
    pub fn position(&self) -> Point2<f64> {
        Point2::new(self.x, self.y)
    }
}

/// All critical points found for one goal, and what is wrong with them.
#[derive(Debug, Clone, Serialize)]
pub struct CriticalReport {
    /// The goal first, then the other points by x, then y.
    pub points: Vec<CriticalPoint>,
    /// What is wrong with V for this goal, or was changed to make it right.
    pub warnings: Vec<Warning>,
}

/// Something wrong with V_n for one goal (or changed to make it right); `Display` gives the
/// sentence a user reads, with the parameter to change. Serialized as that sentence.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Warning {
    /// r̂ (eq 37) leaves the model world: V is not defined at those grid points.
    MapLeavesModelWorld {
        /// Free grid points where it does.
        points: usize,
        /// Free grid points in all.
        free: usize,
        /// One of them, (x, y).
        at: [f64; 2],
        /// The world's λ_s.
        lambda_s: f64,
    },
    /// The star-to-sphere map folds (det ∂r̂/∂r <= 0): V_n may have critical points there
    /// that are not the model world's.
    MapFolds {
        /// Free grid points where it does.
        points: usize,
        /// Free grid points in all.
        free: usize,
        /// One of them, (x, y).
        at: [f64; 2],
        /// The world's λ_s.
        lambda_s: f64,
    },
    /// The Morse count minima - saddles + maxima is not 1 - (number of inner obstacles).
    MorseCount {
        /// minima - saddles + maxima, as found.
        found: i64,
        /// Inner obstacles.
        obstacles: usize,
    },
    /// A local minimum besides the goal: the robot can stop there.
    SpuriousMinimum {
        /// Where, (x, y).
        at: [f64; 2],
        /// V_n there.
        v: f64,
        /// The κ in use.
        kappa: f64,
        /// The λ_s in use.
        lambda_s: f64,
    },
    /// A singular Hessian: V_n is not a Morse function there.
    Degenerate {
        /// Where, (x, y).
        at: [f64; 2],
    },
    /// κ or λ_s was raised from the world file's value for this goal: with it a decisive
    /// check of the certificate failed.
    Raised {
        /// `navigation.kappa` or `navigation.lambda_s`.
        parameter: &'static str,
        /// The file's value.
        from: f64,
        /// The value used.
        to: f64,
    },
}

impl Warning {
    /// The Morse count expected for a world with `obstacles` inner obstacles.
    pub fn expected_morse_count(obstacles: usize) -> i64 {
        1 - obstacles as i64
    }
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Warning::MapLeavesModelWorld { points, free, at, lambda_s } => write!(
                f,
                "r̂ (eq 37) leaves the model world at {points} of {free} free grid points (e.g. ({:.3}, {:.3})): \
                 V is not defined there; raise navigation.lambda_s (now {lambda_s:e})",
                at[0], at[1]
            ),
            Warning::MapFolds { points, free, at, lambda_s } => write!(
                f,
                "the star-to-sphere map folds (det ∂r̂/∂r <= 0) at {points} of {free} free grid points \
                 (e.g. ({:.3}, {:.3})): V_n may have critical points there that are not the model \
                 world's; raise navigation.lambda_s (now {lambda_s:e})",
                at[0], at[1]
            ),
            Warning::MorseCount { found, obstacles } => write!(
                f,
                "Morse count minima - saddles + maxima = {found}, expected 1 - {obstacles} = {}: \
                 some critical point was missed or V_n is not a Morse function here",
                Warning::expected_morse_count(obstacles)
            ),
            Warning::SpuriousMinimum { at, v, kappa, lambda_s } => write!(
                f,
                "spurious local minimum at ({:.4}, {:.4}), V = {v:.6}: the robot can stop there; \
                 raise navigation.kappa (now {kappa}), or navigation.lambda_s (now {lambda_s:e}) when the world \
                 has several or quartic obstacles, or move the disk radii/centres",
                at[0], at[1]
            ),
            Warning::Degenerate { at } => write!(
                f,
                "degenerate critical point at ({:.4}, {:.4}): V_n is not a Morse function there",
                at[0], at[1]
            ),
            Warning::Raised { parameter, from, to } => {
                let (from, to) = match parameter.ends_with("lambda_s") {
                    true => (format!("{from:e}"), format!("{to:e}")),
                    false => (from.to_string(), to.to_string()),
                };
                write!(
                    f,
                    "{parameter} raised from {from} to {to} for this goal: with {from} a \
                     decisive check of the certificate failed"
                )
            }
        }
    }
}

impl Serialize for Warning {
    /// As its sentence: `navfield world` prints warnings as text.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl CriticalReport {
    /// The saddles S_i.
    pub fn saddles(&self) -> impl Iterator<Item = &CriticalPoint> {
        self.points
            .iter()
            .filter(|p| p.kind == CriticalKind::Saddle)
    }

    /// How many minima besides the goal: places where the robot can stop short.
    pub fn spurious_minima(&self) -> usize {
        self.points
            .iter()
            .filter(|p| p.kind == CriticalKind::LocalMinimum)
            .count()
    }
}

/// Grid resolution of the seed search, per axis.
const GRID: usize = 160;
/// Newton iterations per seed.
const NEWTON_ITERS: usize = 60;
/// Distances of the seed layers from each obstacle surface, m.
const LAYERS: [f64; 4] = [1e-4, 1e-3, 1e-2, 5e-2];
/// Seeds on each side of a flagged layer point.
const SEED_SPREAD: usize = 1;
/// Critical points with 1 − V_n below this are rounding on an obstacle surface, not points.
const ON_SURFACE: f64 = 1e-9;
/// Points per layer.
const LAYER_POINTS: usize = 360;

/// Finds every critical point of V_n in free space.
///
/// Seeds: grid cells where ‖∇V_n‖ is a local minimum, and points in thin layers around each
/// obstacle, where saddles may hide. Each seed is refined by Newton's method on ∇V_n = 0.
pub fn critical_points(
    world: &World,
    nf: &NavigationFunction,
    goal_heading: f64,
) -> CriticalReport {
    let grid = Grid::sample(world, nf);
    let mut seeds = grid.gradient_minima();
    seeds.extend(surface_seeds(world, nf));
    let found = refine(world, nf, &seeds, grid.step.norm());

    let d = Vector2::new(goal_heading.cos(), goal_heading.sin());
    let mut points: Vec<CriticalPoint> = found
        .par_iter()
        .map(|p| classify(nf, p, &d, (p - nf.goal()).norm() < 1e-9))
        .collect();
    points.sort_by(|a, b| {
        (a.kind != CriticalKind::Goal)
            .cmp(&(b.kind != CriticalKind::Goal))
            .then(a.x.total_cmp(&b.x))
            .then(a.y.total_cmp(&b.y))
    });
    let warnings = warnings(world, nf, &grid, &points);
    CriticalReport { points, warnings }
}

/// Whether r̂ (eq 37) stays in the model world at every free point of the grid
/// [`critical_points`] uses: the map alone, without ∇V_n (for choosing λ_s before κ).
pub fn map_stays_in_model_world(world: &World, nf: &NavigationFunction) -> bool {
    let (lo, hi) = world.bounds();
    let step = Vector2::new((hi.x - lo.x) / GRID as f64, (hi.y - lo.y) / GRID as f64);
    (0..(GRID + 1) * (GRID + 1)).into_par_iter().all(|k| {
        let (i, j) = (k / (GRID + 1), k % (GRID + 1));
        let p = Point2::new(lo.x + i as f64 * step.x, lo.y + j as f64 * step.y);
        !world.is_free(&p) || nf.model_validity(&p).0 > 0.0
    })
}

/// V_n on the world's (GRID + 1)² grid: ‖∇V_n‖ per point (NaN outside free space), and where
/// the star-to-sphere map is invalid.
struct Grid {
    lo: Point2<f64>,
    step: Vector2<f64>,
    gnorm: Vec<f64>,
    /// Free grid points.
    free: usize,
    /// Free points where r̂ leaves the model world: how many, the first.
    outside: (usize, Option<Point2<f64>>),
    /// Free points where the map folds (det ∂r̂/∂r <= 0): how many, the first.
    folded: (usize, Option<Point2<f64>>),
}

impl Grid {
    fn sample(world: &World, nf: &NavigationFunction) -> Grid {
        let (lo, hi) = world.bounds();
        let step = Vector2::new((hi.x - lo.x) / GRID as f64, (hi.y - lo.y) / GRID as f64);
        let mut g = Grid {
            lo,
            step,
            gnorm: Vec::new(),
            free: 0,
            outside: (0, None),
            folded: (0, None),
        };
        // Per grid point, in parallel: ‖∇V_n‖, min_i Ô_i(r̂) and det ∂r̂/∂r.
        let cells: Vec<Option<(f64, f64, f64)>> = (0..(GRID + 1) * (GRID + 1))
            .into_par_iter()
            .map(|k| {
                let p = g.at(k / (GRID + 1), k % (GRID + 1));
                world.is_free(&p).then(|| {
                    let (_, grad) = nf.vn_gradient(&p);
                    let (min_o, det) = nf.model_validity(&p);
                    (grad.norm(), min_o, det)
                })
            })
            .collect();
        for (k, c) in cells.iter().enumerate() {
            let Some((_, min_o, det)) = *c else { continue };
            let p = g.at(k / (GRID + 1), k % (GRID + 1));
            g.free += 1;
            // The star-to-sphere map must land in the model world and not fold (eq 37).
            if min_o.is_nan() || min_o <= 0.0 {
                g.outside.0 += 1;
                g.outside.1.get_or_insert(p);
            } else if det.is_nan() || det <= 0.0 {
                g.folded.0 += 1;
                g.folded.1.get_or_insert(p);
            }
        }
        g.gnorm = cells.iter().map(|c| c.map_or(f64::NAN, |c| c.0)).collect();
        g
    }

    fn at(&self, i: usize, j: usize) -> Point2<f64> {
        Point2::new(
            self.lo.x + i as f64 * self.step.x,
            self.lo.y + j as f64 * self.step.y,
        )
    }

    fn norm(&self, i: usize, j: usize) -> f64 {
        self.gnorm[i * (GRID + 1) + j]
    }

    /// Inner grid points where ‖∇V_n‖ is a local minimum over its 8 neighbours.
    fn gradient_minima(&self) -> Vec<Point2<f64>> {
        let mut seeds = Vec::new();
        for i in 1..GRID {
            for j in 1..GRID {
                let c = self.norm(i, j);
                if !c.is_finite() {
                    continue;
                }
                let is_min = (-1i32..=1).all(|di| {
                    (-1i32..=1).all(|dj| {
                        let n = self.norm((i as i32 + di) as usize, (j as i32 + dj) as usize);
                        n >= c || n.is_nan()
                    })
                });
                if is_min {
                    seeds.push(self.at(i, j));
                }
            }
        }
        seeds
    }
}

/// ∇V_n at one point of a seed layer, split along the surface.
#[derive(Clone, Copy)]
struct LayerPoint {
    p: Point2<f64>,
    norm: f64,
    /// Along the tangent.
    along: f64,
    /// Along the normal into free space.
    across: f64,
}

/// Layers around each obstacle surface, where saddles can lie within millimetres of one: the
/// layer points where ∇V_n turns normal to the surface (its tangential part changes sign), where
/// ‖∇V_n‖ is a local minimum along the layer, and where its normal part changes sign from one
/// layer to the next (the floor of a valley along the surface lies between), with
/// [`SEED_SPREAD`] neighbours on each side.
fn surface_seeds(world: &World, nf: &NavigationFunction) -> Vec<Point2<f64>> {
    let mut seeds = Vec::new();
    for o in world.obstacles.iter() {
        let out = match o.side {
            Side::Inner => 1.0,
            Side::Boundary => -1.0,
        };
        let rings: Vec<Vec<Option<LayerPoint>>> = LAYERS
            .iter()
            .map(|d| {
                (0..LAYER_POINTS)
                    .into_par_iter()
                    .map(|k| {
                        let b = o
                            .shape
                            .boundary_point(2.0 * PI * k as f64 / LAYER_POINTS as f64);
                        let n = o.shape.normal(&b) * out;
                        let p = b + n * *d;
                        let g = nf.vn_gradient(&p).1;
                        let point = LayerPoint {
                            p,
                            norm: g.norm(),
                            along: g.x * -n.y + g.y * n.x,
                            across: g.dot(&n),
                        };
                        (world.is_free(&p) && point.norm.is_finite()).then_some(point)
                    })
                    .collect()
            })
            .collect();
        let mut flagged = vec![vec![false; LAYER_POINTS]; LAYERS.len()];
        let mut flag = |l: usize, k: usize| {
            for j in 0..=2 * SEED_SPREAD {
                flagged[l][(k + LAYER_POINTS + j - SEED_SPREAD) % LAYER_POINTS] = true;
            }
        };
        for (l, ring) in rings.iter().enumerate() {
            let at = |k: usize| ring[k % LAYER_POINTS];
            for k in 0..LAYER_POINTS {
                let Some(c) = ring[k] else { continue };
                let (before, after) = (at(k + LAYER_POINTS - 1), at(k + 1));
                let turns = after.is_some_and(|a| a.along.signum() != c.along.signum());
                let least = [before, after]
                    .iter()
                    .all(|n| n.is_none_or(|n| c.norm <= n.norm));
                let floor = rings
                    .get(l + 1)
                    .and_then(|r| r[k])
                    .is_some_and(|n| n.across.signum() != c.across.signum());
                if turns || least {
                    flag(l, k);
                }
                if floor {
                    flag(l, k);
                    flag(l + 1, k);
                }
            }
        }
        for (ring, flags) in rings.iter().zip(&flagged) {
            let points = ring.iter().zip(flags).filter(|(_, f)| **f);
            seeds.extend(points.filter_map(|(c, _)| c.map(|c| c.p)));
        }
    }
    seeds
}

/// Newton from every seed in parallel; the goal, then the first end of each point in seed order.
fn refine(
    world: &World,
    nf: &NavigationFunction,
    seeds: &[Point2<f64>],
    max_step: f64,
) -> Vec<Point2<f64>> {
    let ends: Vec<Option<Point2<f64>>> = seeds
        .par_iter()
        .map(|s| newton(world, nf, *s, max_step))
        .collect();
    let mut found: Vec<Point2<f64>> = vec![nf.goal()];
    for p in ends.into_iter().flatten() {
        // Where V_n is 1 to rounding the point is on a surface as far as f64 can tell.
        if 1.0 - nf.vn(&p) < ON_SURFACE {
            continue;
        }
        if found.iter().all(|q| (q - p).norm() > 1e-6) {
            found.push(p);
        }
    }
    found
}

/// What is wrong with V_n: the map's validity on `grid`, the Morse count and the kinds of
/// `points`.
fn warnings(
    world: &World,
    nf: &NavigationFunction,
    grid: &Grid,
    points: &[CriticalPoint],
) -> Vec<Warning> {
    let (free, lambda_s) = (grid.free, nf.params().lambda_s);
    let mut warnings = Vec::new();
    if let (points, Some(p)) = grid.outside {
        let at = [p.x, p.y];
        warnings.push(Warning::MapLeavesModelWorld {
            points,
            free,
            at,
            lambda_s,
        });
    }
    if let (points, Some(p)) = grid.folded {
        let at = [p.x, p.y];
        warnings.push(Warning::MapFolds {
            points,
            free,
            at,
            lambda_s,
        });
    }
    let count = |k: CriticalKind| points.iter().filter(|p| p.kind == k).count() as i64;
    let minima = count(CriticalKind::Goal) + count(CriticalKind::LocalMinimum);
    let found = minima - count(CriticalKind::Saddle) + count(CriticalKind::Maximum);
    let obstacles = world.inner().len();
    if found != Warning::expected_morse_count(obstacles) {
        warnings.push(Warning::MorseCount { found, obstacles });
    }
    let kappa = nf.params().kappa;
    let at = |p: &CriticalPoint| [p.x, p.y];
    let of = |k: CriticalKind| points.iter().filter(move |p| p.kind == k);
    for p in of(CriticalKind::LocalMinimum) {
        warnings.push(Warning::SpuriousMinimum {
            at: at(p),
            v: p.v,
            kappa,
            lambda_s,
        });
    }
    for p in of(CriticalKind::Degenerate) {
        warnings.push(Warning::Degenerate { at: at(p) });
    }
    warnings
}

/// Newton's method on ∇V_n = 0 from `p`, steps no longer than `max_step`, staying in free space.
fn newton(
    world: &World,
    nf: &NavigationFunction,
    mut p: Point2<f64>,
    max_step: f64,
) -> Option<Point2<f64>> {
    for _ in 0..NEWTON_ITERS {
        let (_, g, h) = nf.vn_hessian(&p);
        let mut dp = h.lu().solve(&(-g))?;
        if !dp.iter().all(|c| c.is_finite()) {
            return None;
        }
        if dp.norm() > max_step {
            dp *= max_step / dp.norm();
        }
        let mut q = p + dp;
        let mut tries = 0;
        while !world.is_free(&q) {
            dp *= 0.5;
            q = p + dp;
            tries += 1;
            if tries > 30 {
                return None;
            }
        }
        p = q;
        if dp.norm() < 1e-13 * (1.0 + p.coords.norm()) {
            break;
        }
    }
    let (_, g, h) = nf.vn_hessian(&p);
    let scale = h.norm() * 1e-9 + 1e-12;
    (g.norm() < scale).then_some(p)
}

fn classify(
    nf: &NavigationFunction,
    p: &Point2<f64>,
    heading: &Vector2<f64>,
    is_goal: bool,
) -> CriticalPoint {
    let (v, _, h2) = nf.vn_hessian(p);
    let (_, _, h3) = nf.v_hessian(&Vector3::new(p.x, p.y, 0.0));
    let mut ev3: Vec<f64> = SymmetricEigen::new(h3)
        .eigenvalues
        .iter()
        .copied()
        .collect();
    ev3.sort_by(f64::total_cmp);
    let eig = SymmetricEigen::new(h2);
    let (l0, l1) = (eig.eigenvalues[0], eig.eigenvalues[1]);
    let tiny = 1e-9 * h2.norm().max(1e-300);
    let kind = if l0.abs() < tiny || l1.abs() < tiny {
        CriticalKind::Degenerate
    } else if l0 > 0.0 && l1 > 0.0 {
        if is_goal {
            CriticalKind::Goal
        } else {
            CriticalKind::LocalMinimum
        }
    } else if l0 < 0.0 && l1 < 0.0 {
        CriticalKind::Maximum
    } else {
        CriticalKind::Saddle
    };
    let (theta_s, attracting) = if kind == CriticalKind::Saddle {
        let k = if l0 < 0.0 { 0 } else { 1 };
        let x = eig.eigenvectors.column(k);
        let th = x[1].atan2(x[0]).rem_euclid(PI);
        let th = if (PI - th) < 1e-12 { 0.0 } else { th };
        (Some(th), Some(heading.dot(&(h2 * heading)) >= 0.0))
    } else {
        (None, None)
    };
    CriticalPoint {
        kind,
        x: p.x,
        y: p.y,
        v,
        hessian_eigenvalues: [ev3[0], ev3[1], ev3[2]],
        theta_s,
        attracting,
    }
}
