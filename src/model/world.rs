//! The world: YAML schema, validation, and the validated obstacle set (index 0 is the boundary).

use crate::model::obstacle::{Side, StarObstacle, Superellipse};
use crate::State;
use nalgebra::{Point2, UnitComplex, Vector2};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;
use std::path::{Path, PathBuf};

/// Parameters of the navigation function (eqs 36-41).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct NavigationParams {
    /// κ of eq 36.
    pub kappa: f64,
    /// λ_s of eq 38.
    pub lambda_s: f64,
    /// k_w of eq 41.
    pub k_w: f64,
}

impl Default for NavigationParams {
    /// The smallest κ and λ_s the per-goal search tries (where `auto` starts), and k_w = 0.1.
    fn default() -> Self {
        NavigationParams {
            kappa: 2.0,
            lambda_s: 1e6,
            k_w: 0.1,
        }
    }
}

/// κ or λ_s as a world file gives it: a number, or `auto` (navfield chooses it per goal).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Setting {
    /// Chosen per goal, from the smallest value the search tries.
    #[default]
    Auto,
    /// This value, raised per goal only where a decisive check fails (unless
    /// `navigation.tuning` is `fixed`).
    Value(f64),
}

impl<'de> Deserialize<'de> for Setting {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = Setting;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number or `auto`")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Setting, E> {
                Ok(Setting::Value(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Setting, E> {
                Ok(Setting::Value(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Setting, E> {
                Ok(Setting::Value(v as f64))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Setting, E> {
                match v {
                    "auto" => Ok(Setting::Auto),
                    _ => Err(E::invalid_value(serde::de::Unexpected::Str(v), &self)),
                }
            }
        }
        d.deserialize_any(Visitor)
    }
}

impl Serialize for Setting {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Setting::Auto => s.serialize_str("auto"),
            Setting::Value(v) => s.serialize_f64(*v),
        }
    }
}

impl Setting {
    /// The value, or `auto_start` for `auto`.
    pub fn or(self, auto_start: f64) -> f64 {
        match self {
            Setting::Auto => auto_start,
            Setting::Value(v) => v,
        }
    }
}

/// Whether κ and λ_s may be raised for a goal whose certificate fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Tuning {
    /// Raised from the given values (or chosen, for `auto`) until every decisive check passes.
    #[default]
    Raise,
    /// Kept as given: a goal whose certificate fails is refused.
    Fixed,
}

/// The `navigation` block of a world file.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct NavigationSpec {
    /// κ of eq 36 (`auto` if omitted).
    #[serde(default)]
    pub kappa: Setting,
    /// λ_s of eq 38 (`auto` if omitted).
    #[serde(default)]
    pub lambda_s: Setting,
    /// k_w of eq 41 (0.1 if omitted).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_w: Option<f64>,
    /// `raise` (default) or `fixed`.
    #[serde(default)]
    pub tuning: Tuning,
}

/// Kinds of shape a world file may name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ShapeKind {
    /// A circle: `radius`.
    Circle,
    /// An ellipse: `semi_axes`, `rotation`.
    Ellipse,
    /// |x/a|^n + |y/b|^n = 1: `semi_axes`, `exponent`, `rotation`.
    Superellipse,
}

/// One shape as written in a world file.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeSpec {
    /// The shape's name in messages (default O1, O2, ... and `boundary`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Which kind of shape.
    pub shape: ShapeKind,
    /// Centre (x, y), m.
    pub center: [f64; 2],
    /// Circle only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// Ellipse and superellipse.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub semi_axes: Option<[f64; 2]>,
    /// Superellipse only (>= 2; even for the boundary).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exponent: Option<f64>,
    /// Radians, counter-clockwise.
    #[serde(default)]
    pub rotation: f64,
    /// ρ_i; default 0.8 x the smallest inflated semi-axis (1.6 x the largest for the boundary).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disk_radius: Option<f64>,
    /// p_i; default the shape's centre.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disk_center: Option<[f64; 2]>,
    /// q_i; default the shape's centre.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub star_center: Option<[f64; 2]>,
}

/// A world file as written (and as `navfield bench-worlds --save` writes one).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct WorldFile {
    /// The world's name (default: the file's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// κ, λ_s and k_w of V (eqs 36-41), and how they are chosen per goal.
    #[serde(default)]
    pub navigation: NavigationSpec,
    /// Obstacles grow and the boundary shrinks by `robot_radius + inflation_margin`.
    #[serde(default)]
    pub robot_radius: f64,
    /// Extra clearance beyond the robot's radius, m.
    #[serde(default)]
    pub inflation_margin: f64,
    /// The outer boundary O_0 of the workspace.
    pub boundary: ShapeSpec,
    /// The obstacles O_1..O_M inside it.
    #[serde(default)]
    pub obstacles: Vec<ShapeSpec>,
    /// `[x, y, theta]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<[f64; 3]>,
    /// `[x, y, theta]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal: Option<[f64; 3]>,
}

/// A validated world.
#[derive(Debug, Clone)]
pub struct World {
    /// The world's name.
    pub name: String,
    /// κ, λ_s and k_w of V (eqs 36-41): the values the per-goal search starts from.
    pub nav: NavigationParams,
    /// κ and λ_s as the file gives them, and whether they may be raised.
    pub navigation: NavigationSpec,
    /// O_0 (the boundary) then O_1..O_M, inflated.
    pub obstacles: Vec<StarObstacle>,
    /// The same shapes before inflation, for drawing.
    pub footprints: Vec<Superellipse>,
    /// The robot's own radius, m (part of `inflation`).
    pub robot_radius: f64,
    /// Total inflation: robot radius plus margin, m.
    pub inflation: f64,
    /// The file's default start pose, if any.
    pub start: Option<State>,
    /// The file's default goal pose, if any.
    pub goal: Option<State>,
}

/// Why a world (or a pose in it) was refused.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WorldError {
    /// The file could not be read.
    #[error("cannot read world file {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why it could not be read.
        source: std::io::Error,
    },
    /// Not YAML of the world schema; `line` and `column` (1-based) where serde_yaml knows them.
    #[error("{}", parse_message(source, *line, *column))]
    Parse {
        /// serde_yaml's error.
        source: serde_yaml::Error,
        /// Line of the error, 1-based.
        line: Option<usize>,
        /// Column of the error, 1-based.
        column: Option<usize>,
    },
    /// A value breaks a rule: the field, its value and the rule.
    #[error("{field} = {value}: {reason}")]
    Invalid {
        /// The field, as the file names it (`obstacles[1].radius`).
        field: String,
        /// Its value as written.
        value: String,
        /// The rule it breaks.
        reason: String,
    },
}

/// serde_yaml's message, with the position in front unless it says it already.
fn parse_message(e: &serde_yaml::Error, line: Option<usize>, column: Option<usize>) -> String {
    let reason = e.to_string();
    match (line, column) {
        (Some(l), Some(c)) if !reason.contains(" at line ") => {
            format!("line {l}, column {c}: {reason}")
        }
        _ => reason,
    }
}

impl WorldError {
    /// A value breaking a rule: `field = value: reason`.
    pub fn invalid(
        field: impl Into<String>,
        value: impl fmt::Debug,
        reason: impl Into<String>,
    ) -> Self {
        WorldError::Invalid {
            field: field.into(),
            value: format!("{value:?}"),
            reason: reason.into(),
        }
    }
}

/// Angles at which shapes are sampled for the overlap checks.
const OVERLAP_SAMPLES: usize = 720;

/// The free space of a world on a grid ([`World::free_grid`]).
#[derive(Debug, Clone, PartialEq)]
pub struct FreeGrid {
    /// The corner of cell (0, 0), at the lowest x and y.
    pub origin: Point2<f64>,
    /// The cells' side, m.
    pub resolution: f64,
    /// Cells along x.
    pub width: usize,
    /// Cells along y.
    pub height: usize,
    /// Row-major from the origin (rows along +y): whether the cell is free.
    pub free: Vec<bool>,
}

impl World {
    /// Reads and validates a world file.
    pub fn from_file(path: &Path) -> Result<World, WorldError> {
        let text = std::fs::read_to_string(path).map_err(|source| WorldError::Io {
            path: path.into(),
            source,
        })?;
        World::from_yaml(&text)
    }

    /// Parses and validates world YAML.
    pub fn from_yaml(text: &str) -> Result<World, WorldError> {
        let file: WorldFile = serde_yaml::from_str(text).map_err(|source| {
            let loc = source.location();
            WorldError::Parse {
                line: loc.as_ref().map(|l| l.line()),
                column: loc.as_ref().map(|l| l.column()),
                source,
            }
        })?;
        World::from_spec(&file)
    }

    /// Validates a parsed world file.
    pub fn from_spec(file: &WorldFile) -> Result<World, WorldError> {
        let spec = file.navigation;
        let start = NavigationParams::default();
        let nav = NavigationParams {
            kappa: spec.kappa.or(start.kappa),
            lambda_s: spec.lambda_s.or(start.lambda_s),
            k_w: spec.k_w.unwrap_or(start.k_w),
        };
        positive("navigation.kappa", nav.kappa)?;
        if nav.kappa < 1.0 {
            return Err(WorldError::invalid(
                "navigation.kappa",
                nav.kappa,
                "must be >= 1",
            ));
        }
        positive("navigation.lambda_s", nav.lambda_s)?;
        positive("navigation.k_w", nav.k_w)?;
        if spec.tuning == Tuning::Fixed {
            for (field, v) in [("kappa", spec.kappa), ("lambda_s", spec.lambda_s)] {
                if v == Setting::Auto {
                    return Err(WorldError::invalid(
                        "navigation.tuning",
                        "fixed",
                        format!("needs a number for navigation.{field}, not auto"),
                    ));
                }
            }
        }
        for (field, v) in [
            ("robot_radius", file.robot_radius),
            ("inflation_margin", file.inflation_margin),
        ] {
            non_negative(field, v)?;
            if v > SIZE_RANGE.1 {
                return Err(WorldError::invalid(
                    field,
                    v,
                    format!("must be at most {} m", SIZE_RANGE.1),
                ));
            }
        }
        let inflation = file.robot_radius + file.inflation_margin;

        let mut obstacles = Vec::with_capacity(file.obstacles.len() + 1);
        let mut footprints = Vec::with_capacity(file.obstacles.len() + 1);
        let (b, fp) = build_obstacle("boundary", &file.boundary, Side::Boundary, inflation)?;
        obstacles.push(b);
        footprints.push(fp);
        for (i, spec) in file.obstacles.iter().enumerate() {
            let (o, fp) = build_obstacle(&format!("obstacles[{i}]"), spec, Side::Inner, inflation)?;
            obstacles.push(o);
            footprints.push(fp);
        }
        check_layout(&obstacles)?;

        let world = World {
            name: file.name.clone().unwrap_or_else(|| "world".into()),
            nav,
            navigation: spec,
            obstacles,
            footprints,
            robot_radius: file.robot_radius,
            inflation,
            start: file.start.map(State::from),
            goal: file.goal.map(State::from),
        };
        if let Some(s) = world.start {
            world.check_pose("start", &s)?;
        }
        if let Some(g) = world.goal {
            world.check_pose("goal", &g)?;
        }
        Ok(world)
    }

    /// The boundary O_0.
    pub fn boundary(&self) -> &StarObstacle {
        &self.obstacles[0]
    }

    /// The inner obstacles O_1..O_M.
    pub fn inner(&self) -> &[StarObstacle] {
        &self.obstacles[1..]
    }

    /// The (inflated) free space on a grid of `resolution` m over the boundary's bounding box:
    /// a cell is free when its centre is ([`is_free`](Self::is_free)).
    pub fn free_grid(&self, resolution: f64) -> FreeGrid {
        let (lo, hi) = self.bounds();
        let cells = |extent: f64| ((extent / resolution).ceil() as usize).max(1);
        let (width, height) = (cells(hi.x - lo.x), cells(hi.y - lo.y));
        let free = (0..height)
            .flat_map(|row| (0..width).map(move |col| (row, col)))
            .map(|(row, col)| {
                let c = |k: usize| (k as f64 + 0.5) * resolution;
                self.is_free(&Point2::new(lo.x + c(col), lo.y + c(row)))
            })
            .collect();
        FreeGrid {
            origin: lo,
            resolution,
            width,
            height,
            free,
        }
    }

    /// min_i O_i(r): positive exactly in the (inflated) free space.
    pub fn clearance(&self, p: &Point2<f64>) -> f64 {
        self.obstacles
            .iter()
            .map(|o| o.at(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// The obstacle with the smallest O_i at `p`, and that value.
    pub fn closest(&self, p: &Point2<f64>) -> (usize, f64) {
        self.obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| (i, o.at(p)))
            .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a })
    }

    /// Whether `p` is in the inflated free space.
    pub fn is_free(&self, p: &Point2<f64>) -> bool {
        self.clearance(p) > 0.0
    }

    /// Whether the disk of radius `r` around `p` lies in the (inflated) free space, at its
    /// centre and 16 points of its rim.
    pub fn disk_is_free(&self, p: &Point2<f64>, r: f64) -> bool {
        self.is_free(p)
            && (0..16).all(|k| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / 16.0;
                self.is_free(&Point2::new(p.x + r * a.cos(), p.y + r * a.sin()))
            })
    }

    /// Refuses a pose that is not finite or not in free space, naming `field`.
    pub fn check_pose(&self, field: &str, z: &State) -> Result<(), WorldError> {
        let v = [z.x, z.y, z.z];
        if let Some(k) = v.iter().position(|c| !c.is_finite()) {
            return Err(WorldError::invalid(
                format!("{field}[{k}]"),
                v[k],
                "must be finite",
            ));
        }
        let (i, o) = self.closest(&Point2::new(z.x, z.y));
        if o <= 0.0 {
            let what = if i == 0 {
                "is outside the (shrunk) workspace boundary".to_string()
            } else {
                format!(
                    "is inside obstacle {} (inflated by {} m)",
                    self.obstacles[i].name, self.inflation
                )
            };
            return Err(WorldError::invalid(field, v, what));
        }
        Ok(())
    }

    /// Axis-aligned box around the workspace boundary: (min, max).
    pub fn bounds(&self) -> (Point2<f64>, Point2<f64>) {
        let fp = &self.footprints[0];
        let (mut lo, mut hi) = (
            Point2::new(f64::MAX, f64::MAX),
            Point2::new(f64::MIN, f64::MIN),
        );
        for k in 0..OVERLAP_SAMPLES {
            let p = fp.boundary_point(2.0 * PI * k as f64 / OVERLAP_SAMPLES as f64);
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
        (lo, hi)
    }
}

fn positive(field: &str, v: f64) -> Result<(), WorldError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(WorldError::invalid(field, v, "must be finite and > 0"))
    }
}

/// Largest superellipse exponent accepted (beyond it |x/a|^n over- or underflows).
pub const MAX_EXPONENT: f64 = 100.0;
/// Sizes (semi-axes, radii) accepted, m.
pub const SIZE_RANGE: (f64, f64) = (1e-3, 1e4);

/// A length in [`SIZE_RANGE`].
fn size(field: &str, v: f64) -> Result<(), WorldError> {
    if v.is_finite() && (SIZE_RANGE.0..=SIZE_RANGE.1).contains(&v) {
        Ok(())
    } else {
        Err(WorldError::invalid(
            field,
            v,
            format!(
                "must be a length from {} to {} m",
                SIZE_RANGE.0, SIZE_RANGE.1
            ),
        ))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), WorldError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(WorldError::invalid(field, v, "must be finite and >= 0"))
    }
}

fn finite_point(field: &str, p: [f64; 2]) -> Result<Point2<f64>, WorldError> {
    if p.iter().all(|c| c.is_finite()) {
        Ok(Point2::new(p[0], p[1]))
    } else {
        Err(WorldError::invalid(field, p, "must be finite"))
    }
}

fn build_obstacle(
    at: &str,
    s: &ShapeSpec,
    side: Side,
    inflation: f64,
) -> Result<(StarObstacle, Superellipse), WorldError> {
    let f = |name: &str| format!("{at}.{name}");
    let center = finite_point(&f("center"), s.center)?;
    let (semi_axes, exponent) = axes_and_exponent(&f, s)?;
    if side == Side::Boundary && (exponent.fract() != 0.0 || exponent as i64 % 2 != 0) {
        return Err(WorldError::invalid(
            f("exponent"),
            exponent,
            "the boundary's exponent must be an even integer",
        ));
    }
    if !s.rotation.is_finite() {
        return Err(WorldError::invalid(
            f("rotation"),
            s.rotation,
            "must be finite",
        ));
    }
    let footprint = Superellipse {
        center,
        semi_axes: Vector2::new(semi_axes[0], semi_axes[1]),
        exponent,
        rotation: UnitComplex::new(s.rotation),
    };
    let grow = match side {
        Side::Inner => inflation,
        Side::Boundary => -inflation,
    };
    let shape = footprint.inflated(grow).ok_or_else(|| {
        let (field, value) = match s.shape {
            ShapeKind::Circle => (f("radius"), format!("{}", semi_axes[0])),
            _ => (f("semi_axes"), format!("{semi_axes:?}")),
        };
        WorldError::Invalid {
            field,
            value,
            reason: format!("nothing is left after shrinking by the inflation {inflation} m"),
        }
    })?;
    let disk_radius = match s.disk_radius {
        Some(r) => {
            positive(&f("disk_radius"), r)?;
            r
        }
        None => match side {
            Side::Inner => 0.8 * shape.semi_axes.min(),
            Side::Boundary => 1.6 * shape.semi_axes.max(),
        },
    };
    let disk_center = match s.disk_center {
        Some(p) => finite_point(&f("disk_center"), p)?,
        None => center,
    };
    let star_center = match s.star_center {
        Some(p) => finite_point(&f("star_center"), p)?,
        None => center,
    };
    if shape.level(star_center.x, star_center.y) >= 1.0 {
        return Err(WorldError::invalid(
            f("star_center"),
            [star_center.x, star_center.y],
            "must lie strictly inside the (inflated) shape",
        ));
    }
    let name = s.name.clone().unwrap_or_else(|| at.to_string());
    Ok((
        StarObstacle {
            name,
            shape,
            side,
            disk_radius,
            disk_center,
            star_center,
        },
        footprint,
    ))
}

/// The footprint's semi-axes and exponent from the fields its shape kind uses; a field the
/// kind does not use, or one it needs and lacks, is an error naming it (`f` makes field names).
fn axes_and_exponent(
    f: &dyn Fn(&str) -> String,
    s: &ShapeSpec,
) -> Result<([f64; 2], f64), WorldError> {
    let forbid = |name: &str, present: bool, kind: &str| {
        if present {
            Err(WorldError::invalid(
                f(name),
                "given",
                format!("is not used by shape {kind}; remove it"),
            ))
        } else {
            Ok(())
        }
    };
    match s.shape {
        ShapeKind::Circle => {
            forbid("semi_axes", s.semi_axes.is_some(), "circle")?;
            forbid("exponent", s.exponent.is_some(), "circle")?;
            let r = s.radius.ok_or_else(|| {
                WorldError::invalid(f("radius"), "missing", "required for shape circle")
            })?;
            size(&f("radius"), r)?;
            Ok(([r, r], 2.0))
        }
        ShapeKind::Ellipse | ShapeKind::Superellipse => {
            let kind = if s.shape == ShapeKind::Ellipse {
                "ellipse"
            } else {
                "superellipse"
            };
            forbid("radius", s.radius.is_some(), kind)?;
            let ax = s.semi_axes.ok_or_else(|| {
                WorldError::invalid(
                    f("semi_axes"),
                    "missing",
                    format!("required for shape {kind}"),
                )
            })?;
            for (k, a) in ax.iter().enumerate() {
                size(&f(&format!("semi_axes[{k}]")), *a)?;
            }
            let n = if s.shape == ShapeKind::Ellipse {
                forbid("exponent", s.exponent.is_some(), "ellipse")?;
                2.0
            } else {
                let n = s.exponent.ok_or_else(|| {
                    WorldError::invalid(f("exponent"), "missing", "required for shape superellipse")
                })?;
                if !n.is_finite() || !(2.0..=MAX_EXPONENT).contains(&n) {
                    return Err(WorldError::invalid(
                        f("exponent"),
                        n,
                        format!("must be a number from 2 to {MAX_EXPONENT}"),
                    ));
                }
                n
            };
            Ok((ax, n))
        }
    }
}

/// Inflated obstacles pairwise disjoint and inside the boundary; model disks likewise.
fn check_layout(obs: &[StarObstacle]) -> Result<(), WorldError> {
    let field = |i: usize| {
        if i == 0 {
            "boundary".to_string()
        } else {
            format!("obstacles[{}]", i - 1)
        }
    };
    // "obstacles[1] (pillar)", or just "obstacles[1]" when it has no name of its own.
    let label = |i: usize| {
        if obs[i].name == field(i) {
            field(i)
        } else {
            format!("{} ({})", field(i), obs[i].name)
        }
    };
    for i in 1..obs.len() {
        let c = obs[i].shape.center;
        for k in 0..OVERLAP_SAMPLES {
            let p = obs[i]
                .shape
                .boundary_point(2.0 * PI * k as f64 / OVERLAP_SAMPLES as f64);
            if obs[0].at(&p) <= 0.0 {
                return Err(WorldError::invalid(
                    field(i),
                    obs[i].name.clone(),
                    "reaches outside the workspace boundary after inflation",
                ));
            }
            for j in 1..obs.len() {
                if j != i && (obs[j].at(&p) <= 0.0 || obs[j].at(&c) <= 0.0) {
                    return Err(WorldError::invalid(
                        field(i),
                        obs[i].name.clone(),
                        format!("overlaps {} after inflation", label(j)),
                    ));
                }
            }
        }
        let d0 = (obs[i].disk_center - obs[0].disk_center).norm();
        if d0 + obs[i].disk_radius >= obs[0].disk_radius {
            return Err(WorldError::invalid(
                format!("{}.disk_radius", field(i)),
                obs[i].disk_radius,
                "the model disk must lie inside the boundary's model disk",
            ));
        }
        for j in (i + 1)..obs.len() {
            let d = (obs[i].disk_center - obs[j].disk_center).norm();
            if d <= obs[i].disk_radius + obs[j].disk_radius {
                return Err(WorldError::invalid(
                    format!("{}.disk_radius", field(i)),
                    obs[i].disk_radius,
                    format!("the model disk overlaps that of {}", field(j)),
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_free_grid_marks_obstacles_and_the_outside() {
        let w = World::from_yaml(include_str!("../../config/worlds/case2.yaml")).unwrap();
        let g = w.free_grid(0.1);
        let (lo, hi) = w.bounds();
        assert_eq!(g.origin, lo);
        assert!(g.width as f64 * 0.1 >= hi.x - lo.x && (g.width - 1) as f64 * 0.1 < hi.x - lo.x);
        assert_eq!(g.free.len(), g.width * g.height);
        let at = |x: f64, y: f64| {
            let (col, row) = (((x - lo.x) / 0.1) as usize, ((y - lo.y) / 0.1) as usize);
            g.free[row * g.width + col]
        };
        // The goal and the start are free; O1's centre (-1.5, 0) and the corner are not.
        assert!(at(0.05, 0.05) && at(3.5, 3.5));
        assert!(!at(-1.5, 0.0));
        assert!(!at(lo.x + 0.01, lo.y + 0.01));
        let free = g.free.iter().filter(|f| **f).count();
        assert!(
            free > g.free.len() / 3 && free < g.free.len(),
            "{free} of {}",
            g.free.len()
        );
    }

    #[test]
    fn inflated_shapes_contain_the_swept_footprint() {
        // The robot disk of radius d centred anywhere outside the inflated shape clears the footprint.
        let d = 0.3;
        for (n, rot, ax) in [
            (2.0, 0.0, [1.0, 0.5]),
            (4.0, 0.7, [1.0, 2.5]),
            (2.5, -0.3, [0.6, 0.6]),
        ] {
            let fp = Superellipse {
                center: Point2::new(0.2, -0.1),
                semi_axes: Vector2::new(ax[0], ax[1]),
                exponent: n,
                rotation: UnitComplex::new(rot),
            };
            let inflated = fp.inflated(d).unwrap();
            for k in 0..720 {
                let q = inflated.boundary_point(2.0 * PI * k as f64 / 720.0);
                for m in 0..72 {
                    let a = 2.0 * PI * m as f64 / 72.0;
                    let p = q + Vector2::new(a.cos(), a.sin()) * (d * 0.999);
                    assert!(fp.level(p.x, p.y) > 1.0 - 1e-9, "n={n} k={k} m={m}");
                }
            }
            let shrunk = fp.inflated(-d * 0.5).unwrap();
            for k in 0..720 {
                let q = shrunk.boundary_point(2.0 * PI * k as f64 / 720.0);
                for m in 0..72 {
                    let a = 2.0 * PI * m as f64 / 72.0;
                    let p = q + Vector2::new(a.cos(), a.sin()) * (d * 0.5 * 0.999);
                    assert!(fp.level(p.x, p.y) < 1.0 + 1e-9, "shrunk n={n} k={k} m={m}");
                }
            }
        }
    }
}
