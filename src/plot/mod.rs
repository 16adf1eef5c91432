//! PNG figures in the manner of the paper: the world with contours of V_n and paths (Figs 4, 6),
//! and time histories of a run (Fig 5).

use crate::control::scenario::Scenario;
use crate::model::certificate::{Certificate, Check, Tuned};
use crate::model::critical::{CriticalKind as K, CriticalPoint};
use crate::model::navigation_function::NavigationFunction;
use crate::model::obstacle::Superellipse;
use crate::model::world::World;
use crate::sim::simulate::Sample;
use crate::State;
use nalgebra::{Point2, Vector2};
use plotters::coord::CoordTranslate;
use plotters::prelude::*;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// A figure could not be drawn or written.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("cannot write plot {}: {cause}", path.display())]
pub struct PlotError {
    /// The figure's file.
    pub path: PathBuf,
    /// What went wrong, as the drawing or the file system said it.
    pub cause: String,
}

type Res = Result<(), Box<dyn std::error::Error>>;
/// A figure's drawing area (an RGB buffer, written by [`png`]).
pub type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

const FONT: &str = "sans-serif";
const SIZE: (u32, u32) = (900, 900);
const RUNS: [u32; 5] = [0x1f77b4, 0xff7f0e, 0x2ca02c, 0x9467bd, 0x8c564b];
const WALL: RGBColor = RGBColor(150, 150, 150);
const DASH: RGBColor = RGBColor(80, 80, 80);
const SADDLE: RGBColor = RGBColor(214, 39, 40);
const MINIMUM: RGBColor = RGBColor(200, 0, 200);
const FAILED: RGBColor = RGBColor(230, 0, 0);

fn run_color(k: usize) -> RGBColor {
    let c = RUNS[k % RUNS.len()];
    RGBColor((c >> 16) as u8, (c >> 8) as u8, c as u8)
}

/// The colour of contour `f` in [0, 1] (low V_n: violet, high: green).
fn level_color(f: f64) -> HSLColor {
    HSLColor(0.78 - 0.45 * f, 0.75, 0.35)
}

/// Registers the embedded DejaVu Sans once, so text renders without system fonts.
fn fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

/// Draws a `size` figure with `draw` and writes it to `path` as an 8-bit RGB PNG (encoded with
/// the `png` crate: plotters' own encoder pulls in the whole `image` crate for this one job).
pub fn png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Area) -> Res,
) -> Result<(), PlotError> {
    fonts();
    let mut pixels = vec![255u8; size.0 as usize * size.1 as usize * 3];
    let drawn = (|| -> Res {
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        draw(&root)?;
        root.present()?;
        Ok(())
    })();
    finish(path, drawn.and_then(|()| write_png(path, size, &pixels)))
}

fn write_png(path: &Path, (w, h): (u32, u32), rgb: &[u8]) -> Res {
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut enc = ::png::Encoder::new(file, w, h);
    enc.set_color(::png::ColorType::Rgb);
    enc.set_depth(::png::BitDepth::Eight);
    enc.write_header()?.write_image_data(rgb)?;
    Ok(())
}

/// A line through `pts` with a dot at each, named `label` in the legend.
pub fn line_with_dots<'a, CT: CoordTranslate<From = (f64, f64)>>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, CT>,
    label: impl Into<String>,
    pts: &[(f64, f64)],
    color: RGBColor,
    width: u32,
) -> Res {
    let style = color.stroke_width(width);
    chart
        .draw_series(LineSeries::new(pts.iter().copied(), style))?
        .label(label)
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
    chart.draw_series(
        pts.iter()
            .map(|&p| Circle::new(p, width + 2, color.filled())),
    )?;
    Ok(())
}

/// The legend of `chart`, boxed, at `position`.
pub fn legend<'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, CT>,
    position: SeriesLabelPosition,
) -> Res {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 15))
        .draw()?;
    Ok(())
}

fn finish(path: &Path, r: Res) -> Result<(), PlotError> {
    let cause = |e: Box<dyn std::error::Error>| e.to_string();
    r.map_err(|e| PlotError {
        path: path.to_path_buf(),
        cause: cause(e),
    })
}

/// What [`world_plot`] draws: the world, contours of V_n, its critical points, the checks of a
/// certificate that failed where they failed, paths, start and goal.
#[derive(Clone, Copy)]
pub struct WorldFigure<'a> {
    /// The world.
    pub world: &'a World,
    /// V for the goal.
    pub nf: &'a NavigationFunction,
    /// Its critical points.
    pub critical: &'a [CriticalPoint],
    /// Its certificate: each failed check with a place is marked there.
    pub certificate: Option<&'a Certificate>,
    /// Paths.
    pub runs: &'a [&'a [Sample]],
    /// The start (with its heading).
    pub start: Option<&'a State>,
    /// The goal (with its heading).
    pub goal: &'a State,
}

impl<'a> WorldFigure<'a> {
    /// The world and V of a certification for `goal` (passed or not), without paths.
    pub fn tuned(world: &'a World, t: &'a Tuned, goal: &'a State) -> Self {
        WorldFigure {
            world,
            nf: &t.nf,
            critical: &t.critical.points,
            certificate: Some(&t.certificate),
            runs: &[],
            start: world.start.as_ref(),
            goal,
        }
    }

    /// A scenario's world and V, without paths.
    pub fn scenario(sc: &'a Scenario) -> Self {
        WorldFigure {
            world: &sc.world,
            nf: &sc.nf,
            critical: &sc.critical.points,
            certificate: Some(&sc.certificate),
            runs: &[],
            start: None,
            goal: &sc.goal,
        }
    }

    /// The checks to mark: failed, with a place.
    fn failed(&self) -> impl Iterator<Item = (&'a Check, [f64; 2])> {
        let checks = self.certificate.map_or(&[][..], |c| &c.checks[..]);
        checks
            .iter()
            .filter(|c| !c.passed)
            .filter_map(|c| c.at.map(|at| (c, at)))
    }
}

/// A [`WorldFigure`] as a 900x900 PNG.
pub fn world_plot(path: &Path, fig: &WorldFigure) -> Result<(), PlotError> {
    png(path, SIZE, |root| draw_world(root, fig))
}

/// Time histories of one run: u1 and u2, θ and θ_d, and Ṽ (log scale), as a 900x900 PNG.
pub fn time_plot(path: &Path, samples: &[Sample]) -> Result<(), PlotError> {
    png(path, SIZE, |root| draw_time(root, samples))
}

/// Tick labels without trailing zeros or "-0".
fn tick(v: &f64) -> String {
    let r = (v * 1e6).round() / 1e6;
    format!("{}", if r == 0.0 { 0.0 } else { r })
}

fn outline(s: &Superellipse) -> Vec<(f64, f64)> {
    let p = (0..=720).map(|k| s.boundary_point(PI * k as f64 / 360.0));
    p.map(|p| (p.x, p.y)).collect()
}

type Seg = [(f64, f64); 2];

/// Marching squares on the (n+1)² grid `v` at `lo + h (i, j)` (NaN = not free): level `l`.
fn contour(v: &[f64], n: usize, lo: Point2<f64>, h: Vector2<f64>, l: f64) -> Vec<Seg> {
    const C: [(usize, usize); 4] = [(0, 0), (1, 0), (1, 1), (0, 1)]; // counter-clockwise
    let mut out = Vec::new();
    for (i, j) in (0..n).flat_map(|i| (0..n).map(move |j| (i, j))) {
        let val = C.map(|(a, b)| v[(i + a) * (n + 1) + j + b]);
        if val.iter().any(|w| !w.is_finite()) {
            continue;
        }
        // The crossing on edge k, from corner k to corner k + 1.
        let cross = |k: usize| {
            let (a, b) = (C[k], C[(k + 1) % 4]);
            let t = (l - val[k]) / (val[(k + 1) % 4] - val[k]);
            let at = |i: usize, a: usize, b: usize| (i + a) as f64 + t * (b as f64 - a as f64);
            (lo.x + h.x * at(i, a.0, b.0), lo.y + h.y * at(j, a.1, b.1))
        };
        let edges = (0..4).filter(|&k| (val[k] < l) != (val[(k + 1) % 4] < l));
        let p: Vec<(f64, f64)> = edges.map(cross).collect();
        let centre_low = val.iter().sum::<f64>() / 4.0 < l;
        match p.len() {
            2 => out.push([p[0], p[1]]),
            // Ambiguous cell: the centre value decides which corners connect.
            4 if centre_low == (val[0] < l) => out.extend([[p[0], p[1]], [p[2], p[3]]]),
            4 => out.extend([[p[3], p[0]], [p[1], p[2]]]),
            _ => {}
        }
    }
    out
}

/// Markers, drawn in pixels both on the chart and in the legend.
#[derive(Clone, Copy)]
enum Mark {
    Line(ShapeStyle),
    Dashed,
    Wall,
    Saddle,
    Minimum,
    Other,
    Failed,
    Start,
    Goal,
}

fn star((x, y): (i32, i32), r: f64) -> Vec<(i32, i32)> {
    let at = |q: f64, r: f64| (x + (r * q.cos()) as i32, y + (r * q.sin()) as i32);
    (0..=10)
        .map(|k| at(-PI / 2.0 + PI * k as f64 / 5.0, r * [1.0, 0.42][k % 2]))
        .collect()
}

fn mark(a: &Area, m: Mark, (x, y): (i32, i32)) -> Res {
    let line = |x0: i32, x1: i32, s: ShapeStyle| a.draw(&PathElement::new([(x0, y), (x1, y)], s));
    match m {
        Mark::Line(s) => line(x - 12, x + 12, s)?,
        Mark::Dashed => {
            (0..3).try_for_each(|k| line(x - 12 + 9 * k, x - 6 + 9 * k, DASH.into()))?
        }
        Mark::Wall => a.draw(&Rectangle::new(
            [(x - 8, y - 7), (x + 8, y + 7)],
            WALL.filled(),
        ))?,
        Mark::Saddle => a.draw(&Cross::new((x, y), 7, SADDLE.stroke_width(3)))?,
        Mark::Minimum => a.draw(&TriangleMarker::new((x, y), 9, MINIMUM.filled()))?,
        Mark::Other => a.draw(&Circle::new((x, y), 6, MINIMUM.stroke_width(2)))?,
        Mark::Failed => {
            a.draw(&Circle::new((x, y), 11, FAILED.stroke_width(3)))?;
            a.draw(&Cross::new((x, y), 6, FAILED.stroke_width(3)))?;
        }
        Mark::Start => {
            a.draw(&Circle::new((x, y), 7, RGBColor(0, 150, 0).filled()))?;
            a.draw(&Circle::new((x, y), 7, BLACK))?;
        }
        Mark::Goal => {
            let s = star((x, y), 13.0);
            a.draw(&Polygon::new(s.clone(), RGBColor(255, 200, 0).filled()))?;
            a.draw(&PathElement::new(s, BLACK))?;
        }
    }
    Ok(())
}

/// A heading arrow of `len` pixels from pixel `p`.
fn arrow(a: &Area, p: (i32, i32), th: f64, len: f64) -> Res {
    let (c, s) = (th.cos(), -th.sin()); // pixel y points down
    let at = |r: f64, w: f64| (p.0 + (r * c - w * s) as i32, p.1 + (r * s + w * c) as i32);
    let stem = [p, at(0.7 * len, 0.0)];
    a.draw(&PathElement::new(stem, BLACK.stroke_width(3)))?;
    let (r, w) = (0.68 * len, 0.17 * len);
    let head = [at(len, 0.0), at(r, w), at(r, -w)];
    a.draw(&Polygon::new(head, BLACK.filled()))?;
    Ok(())
}

/// Contours of V_n on a 300² grid over the free space, at 18 quantiles of its values there,
/// each with its colour.
fn contours(world: &World, nf: &NavigationFunction) -> Vec<(HSLColor, Vec<Seg>)> {
    let (lo, hi) = world.bounds();
    let n = 300;
    let h = (hi - lo) / n as f64;
    let mut v = vec![f64::NAN; (n + 1) * (n + 1)];
    for i in 0..=n {
        for j in 0..=n {
            let p = lo + h.component_mul(&Vector2::new(i as f64, j as f64));
            if world.is_free(&p) {
                v[i * (n + 1) + j] = nf.vn(&p);
            }
        }
    }
    let mut sorted: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let levels = 18;
    (1..=levels)
        .map_while(|k| sorted.get(k * sorted.len() / (levels + 1)).map(|&l| (k, l)))
        .map(|(k, l)| {
            let color = level_color((k - 1) as f64 / (levels - 1) as f64);
            (color, contour(&v, n, lo, h, l))
        })
        .collect()
}

fn draw_world(root: &Area, fig: &WorldFigure) -> Res {
    let (world, critical, runs, goal) = (fig.world, fig.critical, fig.runs, fig.goal);
    root.fill(&WHITE)?;
    let (top, rest) = root.split_vertically(44);
    let (main, legend) = rest.split_vertically(SIZE.1 - 44 - 46);
    top.titled(&format!("{}: contours of V_n", world.name), (FONT, 26))?;

    // Equal aspect: widen the shorter data span to the plot area's pixel shape.
    let (margin, xl, yl) = (12u32, 48u32, 60u32);
    let (aw, ah) = main.dim_in_pixel();
    let (pw, ph) = ((aw - 2 * margin - yl) as f64, (ah - 2 * margin - xl) as f64);
    let (lo, hi) = world.bounds();
    let (span, mid) = ((hi - lo) * 1.06, nalgebra::center(&lo, &hi));
    let scale = (span.x / pw).max(span.y / ph);
    let (hx, hy) = (0.5 * scale * pw, 0.5 * scale * ph);
    let mut chart = ChartBuilder::on(&main)
        .margin(margin)
        .x_label_area_size(xl)
        .y_label_area_size(yl)
        .build_cartesian_2d(mid.x - hx..mid.x + hx, mid.y - hy..mid.y + hy)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("z1 [m]")
        .y_desc("z2 [m]")
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .draw()?;

    // Walls: everything outside the boundary footprint, then the inner footprints.
    chart.plotting_area().fill(&WALL)?;
    for (i, fp) in world.footprints.iter().enumerate() {
        let fill = if i == 0 { WHITE } else { WALL };
        chart.draw_series([Polygon::new(outline(fp), fill.filled())])?;
        chart.draw_series(LineSeries::new(outline(fp), BLACK.stroke_width(2)))?;
    }
    let mut inflated = false;
    for (o, fp) in world.obstacles.iter().zip(&world.footprints) {
        if (o.shape.semi_axes - fp.semi_axes).abs().max() > 1e-9 {
            inflated = true;
            chart.draw_series(DashedLineSeries::new(outline(&o.shape), 6, 4, DASH.into()))?;
        }
    }

    for (color, segs) in contours(world, fig.nf) {
        chart.draw_series(segs.into_iter().map(|s| PathElement::new(s, color)))?;
    }

    for (k, run) in runs.iter().enumerate() {
        let pts = run
            .iter()
            .map(|s| (s.x, s.y))
            .filter(|p| p.0.is_finite() && p.1.is_finite());
        chart.draw_series(LineSeries::new(pts, run_color(k).stroke_width(3)))?;
    }

    // Start, goal, then critical points on top, in pixels.
    let px = |x: f64, y: f64| chart.backend_coord(&(x, y));
    let len = 0.05 * (hi - lo).max() / scale;
    if let Some(s) = fig.start {
        arrow(root, px(s.x, s.y), s.z, len)?;
        mark(root, Mark::Start, px(s.x, s.y))?;
    }
    arrow(root, px(goal.x, goal.y), goal.z, len)?;
    mark(root, Mark::Goal, px(goal.x, goal.y))?;
    for c in critical {
        mark_critical(root, c, px(c.x, c.y))?;
    }
    for (c, at) in fig.failed() {
        mark_failed(root, c, px(at[0], at[1]))?;
    }

    world_legend(&legend, fig, inflated)
}

/// A failed check's mark at pixel `p`, with its name.
fn mark_failed(root: &Area, c: &Check, p: (i32, i32)) -> Res {
    let label = (FONT, 16).into_font().color(&FAILED);
    let text = format!("{} failed", c.name);
    let (w, h) = root.estimate_text_size(&text, &label)?;
    // Right of the mark, or left of it where the figure ends.
    let right = p.0 + 10 + w as i32 + 6 < root.dim_in_pixel().0 as i32;
    let x = if right { p.0 + 10 } else { p.0 - 16 - w as i32 };
    let y = p.1 + 8;
    let bg = WHITE.mix(0.85).filled();
    root.draw(&Rectangle::new(
        [(x, y), (x + w as i32 + 6, y + h as i32 + 6)],
        bg,
    ))?;
    root.draw(&Text::new(text, (x + 3, y + 3), label))?;
    mark(root, Mark::Failed, p)
}

/// A critical point's mark at pixel `p` (a saddle with its θ_s).
fn mark_critical(root: &Area, c: &CriticalPoint, p: (i32, i32)) -> Res {
    let label = (FONT, 16).into_font().color(&SADDLE);
    match c.kind {
        K::Saddle => {
            let text = format!("θs = {:.2}", c.theta_s.unwrap_or(f64::NAN));
            let (w, h) = root.estimate_text_size(&text, &label)?;
            let (x, y) = (p.0 + 8, p.1 - h as i32 - 12);
            let bg = WHITE.mix(0.85).filled();
            root.draw(&Rectangle::new([(x, y), (x + w as i32 + 6, p.1 - 6)], bg))?;
            root.draw(&Text::new(text, (x + 3, y + 3), label.clone()))?;
            mark(root, Mark::Saddle, p)?;
        }
        K::LocalMinimum => mark(root, Mark::Minimum, p)?,
        K::Maximum | K::Degenerate => mark(root, Mark::Other, p)?,
        K::Goal => {}
    }
    Ok(())
}

/// The legend strip under the world chart: contours, obstacles, the kinds of critical points
/// present, the runs, start and goal.
fn world_legend(legend: &Area, fig: &WorldFigure, inflated: bool) -> Res {
    let (critical, runs, start) = (fig.critical, fig.runs.len(), fig.start.is_some());
    let has = |k: &[K]| critical.iter().any(|c| k.contains(&c.kind));
    let contours = Mark::Line(level_color(0.5).stroke_width(2));
    let mut items: Vec<(String, Mark)> = vec![("V_n contours".into(), contours)];
    items.push(("obstacle".into(), Mark::Wall));
    let other = has(&[K::Maximum, K::Degenerate]);
    for (on, name, m) in [
        (inflated, "inflated", Mark::Dashed),
        (has(&[K::Saddle]), "saddle", Mark::Saddle),
        (has(&[K::LocalMinimum]), "local min", Mark::Minimum),
        (other, "max/degenerate", Mark::Other),
        (fig.failed().next().is_some(), "failed check", Mark::Failed),
    ] {
        if on {
            items.push((name.into(), m));
        }
    }
    for k in 0..runs.min(if runs > 3 { 1 } else { 3 }) {
        let name = match runs {
            1 => "path".into(),
            2 | 3 => format!("run {}", k + 1),
            m => format!("{m} runs"),
        };
        items.push((name, Mark::Line(run_color(k).stroke_width(3))));
    }
    if start {
        items.push(("start".into(), Mark::Start));
    }
    items.push(("goal".into(), Mark::Goal));
    let font: TextStyle = (FONT, 16).into();
    let mut widths = Vec::new();
    for (t, _) in &items {
        widths.push(legend.estimate_text_size(t, &font)?.0 as i32 + 30);
    }
    // Gaps between entries shrink so that the strip fits the width.
    let free = SIZE.0 as i32 - 20 - widths.iter().sum::<i32>();
    let gap = (free / items.len() as i32).clamp(6, 22);
    let mut x = (SIZE.0 as i32 - widths.iter().sum::<i32>() - gap * items.len() as i32) / 2;
    for ((text, m), w) in items.iter().zip(&widths) {
        mark(legend, *m, (x + 12, 18))?;
        legend.draw(&Text::new(text.clone(), (x + 30, 11), font.clone()))?;
        x += w + gap;
    }
    Ok(())
}

/// (min, max) of the finite values, padded, or widened if empty or flat.
fn span(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let v: Vec<f64> = v.filter(|x| x.is_finite()).collect();
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if v.is_empty() {
        return (-1.0, 1.0);
    }
    let p = (0.06 * (hi - lo)).max(1e-3 * (1.0 + lo.abs()));
    (lo - p, hi + p)
}

/// The upper legend position covering the fewest of the (normalised) points.
fn free_corner(pts: &[(f64, f64)]) -> SeriesLabelPosition {
    use SeriesLabelPosition::*;
    let n = |a: f64| {
        pts.iter()
            .filter(|p| p.1 > 0.7 && (p.0 - a).abs() < 0.2)
            .count()
    };
    let options = [(UpperRight, 0.85), (UpperLeft, 0.15), (UpperMiddle, 0.5)];
    options
        .into_iter()
        .min_by_key(|b| n(b.1))
        .map_or(UpperRight, |b| b.0)
}

/// Log-axis tick labels: the axis carries log10 of the value.
fn exp_tick(y: &f64) -> String {
    match (y - y.round()).abs() < 1e-6 {
        true => format!("1e{}", y.round()),
        false => format!("{:.1e}", 10f64.powf(*y)),
    }
}

fn ok(p: &(f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

type Series = (&'static str, fn(&Sample) -> f64, RGBColor);

fn draw_time(root: &Area, samples: &[Sample]) -> Res {
    root.fill(&WHITE)?;
    let (t0, t1) = match samples.first() {
        Some(s) => (s.t, span(samples.iter().map(|s| s.t)).1),
        None => (0.0, 1.0),
    };
    let u: [Series; 2] = [
        ("u1 [m/s]", |s| s.u1, run_color(0)),
        ("u2 [rad/s]", |s| s.u2, run_color(1)),
    ];
    let th: [Series; 2] = [
        ("θ", |s| s.theta, run_color(2)),
        ("θ_d (rel. to goal)", |s| s.theta_d, run_color(3)),
    ];
    let v: [Series; 1] = [("Ṽ", |s| s.v_tilde.max(1e-12).log10(), run_color(4))];
    let panels: [(&str, &[Series]); 3] = [
        ("u1 [m/s], u2 [rad/s]", &u),
        ("θ, θ_d [rad]", &th),
        ("Ṽ (log scale)", &v),
    ];
    // Supervisor steps 2-4 shaded: runs of consecutive samples with step != 1.
    let mut escape: Vec<(f64, f64)> = Vec::new();
    for w in samples.windows(2).filter(|w| w[0].step != 1) {
        match escape.last_mut() {
            Some(e) if e.1 == w[0].t => e.1 = w[1].t,
            _ => escape.push((w[0].t, w[1].t)),
        }
    }
    let shade = RGBColor(255, 220, 150).mix(0.5).filled();
    for (k, ((desc, series), area)) in panels.iter().zip(root.split_evenly((3, 1))).enumerate() {
        let last = k == panels.len() - 1;
        let line = |f: &Series| samples.iter().map(|s| (s.t, f.1(s))).filter(ok).collect();
        let pts: Vec<Vec<(f64, f64)>> = series.iter().map(line).collect();
        let (y0, y1) = span(pts.iter().flatten().map(|p| p.1));
        let y1 = if last { y1 } else { y1 + 0.4 * (y1 - y0) }; // headroom for the legend
        let mut c = ChartBuilder::on(&area)
            .margin(12)
            .x_label_area_size(if last { 48 } else { 30 })
            .y_label_area_size(70)
            .build_cartesian_2d(t0..t1, y0..y1)?;
        let fmt: &dyn Fn(&f64) -> String = if last { &exp_tick } else { &tick };
        c.configure_mesh()
            .light_line_style(WHITE.mix(0.0))
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .x_desc(if last { "t [s]" } else { "" })
            .y_desc(*desc)
            .x_label_formatter(&tick)
            .y_label_formatter(fmt)
            .draw()?;
        let band = |e: &(f64, f64)| Rectangle::new([(e.0, y0), (e.1, y1)], shade);
        c.draw_series(escape.iter().map(band))?;
        for (&(name, _, color), p) in series.iter().zip(&pts) {
            let style = color.stroke_width(2);
            c.draw_series(LineSeries::new(p.iter().copied(), style))?
                .label(name)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
        }
        if last {
            continue;
        }
        if k == 0 && !escape.is_empty() {
            c.draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())?
                .label("saddle escape (steps 2-4)")
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], shade));
        }
        let norm = |p: &(f64, f64)| ((p.0 - t0) / (t1 - t0), (p.1 - y0) / (y1 - y0));
        let norm: Vec<(f64, f64)> = pts.iter().flatten().map(norm).collect();
        legend(&mut c, free_corner(&norm))?;
    }
    Ok(())
}

/// One mode's arrivals for [`arrival_plot`]: its name, the arrived runs' times to goal
/// (ascending, s) and the runs made.
pub type ArrivalSeries<'a> = (&'a str, &'a [f64], usize);

/// The share of runs arrived by each time, one line per mode, up to `t_max`: a 900x600 PNG.
pub fn arrival_plot(
    path: &Path,
    title: &str,
    series: &[ArrivalSeries],
    t_max: f64,
) -> Result<(), PlotError> {
    png(path, (900, 600), |root| {
        draw_arrivals(root, title, series, t_max)
    })
}

fn draw_arrivals(root: &Area, title: &str, series: &[ArrivalSeries], t_max: f64) -> Res {
    root.fill(&WHITE)?;
    let root = root.titled(title, (FONT, 22))?;
    let mut c = ChartBuilder::on(&root)
        .margin(16)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_max, 0.0..105.0)?;
    c.configure_mesh()
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .x_desc("time [s]")
        .y_desc("runs arrived [%]")
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .draw()?;
    for (k, (name, times, runs)) in series.iter().enumerate() {
        let pct = |i: usize| 100.0 * i as f64 / (*runs).max(1) as f64;
        // A step up at each arrival, then level to t_max.
        let steps = times
            .iter()
            .enumerate()
            .flat_map(|(i, &t)| [(t, pct(i)), (t, pct(i + 1))]);
        let pts: Vec<(f64, f64)> = std::iter::once((0.0, 0.0))
            .chain(steps)
            .chain([(t_max, pct(times.len()))])
            .collect();
        let style = run_color(k).stroke_width(3);
        let label = format!("{name}: {} of {runs} arrived", times.len());
        c.draw_series(LineSeries::new(pts, style))?
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
    }
    legend(&mut c, SeriesLabelPosition::LowerRight)
}

/// One design's sweep results by control rate: (rate Hz, arrivals %, median time to goal s).
pub type RateSeries = (String, Vec<(f64, f64, f64)>);

/// Arrivals and median time to goal against the control rate, one line per design, and the
/// continuous law as a dashed level: a 900x700 PNG.
pub fn rate_plot(
    path: &Path,
    title: &str,
    series: &[RateSeries],
    continuous: (f64, f64),
) -> Result<(), PlotError> {
    png(path, (900, 700), |root| {
        draw_rates(root, title, series, continuous)
    })
}

fn draw_rates(root: &Area, title: &str, series: &[RateSeries], continuous: (f64, f64)) -> Res {
    root.fill(&WHITE)?;
    let root = root.titled(title, (FONT, 24))?;
    let rates = span(series.iter().flat_map(|s| s.1.iter().map(|p| p.0)));
    type Panel<'a> = (&'a str, fn(&(f64, f64, f64)) -> f64, f64);
    let panels: [Panel; 2] = [
        ("arrivals [%]", |p| p.1, continuous.0),
        ("median time to goal [s]", |p| p.2, continuous.1),
    ];
    for (k, ((desc, f, level), area)) in panels.iter().zip(root.split_evenly((2, 1))).enumerate() {
        let ys = series
            .iter()
            .flat_map(|s| s.1.iter().map(f))
            .chain([*level]);
        let (y0, y1) = if k == 0 {
            (0.0, 105.0)
        } else {
            (0.0, span(ys).1 * 1.15)
        };
        let mut c = ChartBuilder::on(&area)
            .margin(14)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d((rates.0 * 0.9..rates.1 * 1.1).log_scale(), y0..y1)?;
        c.configure_mesh()
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .x_desc("control rate [Hz] (command held between samples)")
            .y_desc(*desc)
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .draw()?;
        for (j, (name, pts)) in series.iter().enumerate() {
            let line: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, f(p))).filter(ok).collect();
            line_with_dots(&mut c, name.clone(), &line, run_color(j), 3)?;
        }
        if level.is_finite() {
            let style = BLACK.stroke_width(1);
            let dashes = (0..40).map(|i| {
                let a = rates.0 * 0.9 * ((rates.1 * 1.1) / (rates.0 * 0.9)).powf(i as f64 / 40.0);
                let b = a * ((rates.1 * 1.1) / (rates.0 * 0.9)).powf(0.5 / 40.0);
                PathElement::new([(a, *level), (b, *level)], style)
            });
            c.draw_series(dashes)?
                .label("continuous law (paper)")
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 8, y)], style));
        }
        let corner = match k {
            0 => SeriesLabelPosition::LowerRight,
            _ => SeriesLabelPosition::UpperRight,
        };
        legend(&mut c, corner)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case1() -> (World, NavigationFunction) {
        let w = World::from_yaml(include_str!("../../config/worlds/case1.yaml")).unwrap();
        let nf = NavigationFunction::new(&w, Point2::origin()).unwrap();
        (w, nf)
    }

    fn check_png(p: &Path) {
        let b = std::fs::read(p).unwrap();
        assert!(b.starts_with(b"\x89PNG\r\n\x1a\n"), "{}", p.display());
        assert!(b.len() > 10_000, "{}: {} bytes", p.display(), b.len());
    }

    #[test]
    fn writes_both_plots_for_a_tiny_run() {
        let (w, nf) = case1();
        let critical = crate::model::critical::critical_points(&w, &nf, 0.0).points;
        let run: Vec<Sample> = (0..50)
            .map(|k| {
                let (t, a) = (k as f64 * 0.2, PI * (1.0 - k as f64 / 50.0));
                let (x, y, theta) = (3.0 * a.cos(), 3.0 * a.sin(), a - PI / 2.0);
                let step = if (3..6).contains(&k) { 3 } else { 1 };
                Sample {
                    t,
                    x,
                    y,
                    theta,
                    u1: 0.3,
                    u2: -0.1,
                    v_tilde: (-t).exp(),
                    theta_d: 0.0,
                    step,
                    scale: 1.0,
                    manoeuvre: false,
                }
            })
            .collect();
        let d = std::env::temp_dir().join(format!("navfield-plot-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let (a, b) = (d.join("world.png"), d.join("time.png"));
        let start = State::new(-3.85, 0.0, 0.0);
        let fig = WorldFigure {
            world: &w,
            nf: &nf,
            critical: &critical,
            certificate: None,
            runs: &[&run],
            start: Some(&start),
            goal: &State::zeros(),
        };
        world_plot(&a, &fig).unwrap();
        time_plot(&b, &run).unwrap();
        check_png(&a);
        check_png(&b);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_failed_check_is_marked_where_it_failed() {
        let text = include_str!("../../tests/fixtures/certificate/room_hand_tuned.yaml");
        let w = World::from_yaml(text).unwrap();
        let g = w.goal.unwrap();
        let t = crate::model::certificate::tune(&w, &g).unwrap();
        let fig = WorldFigure::tuned(&w, &t, &g);
        let failed: Vec<_> = fig.failed().map(|(c, at)| (c.name, at)).collect();
        assert_eq!(failed.len(), 1, "{failed:?}");
        assert_eq!(failed[0].0.to_string(), "surface_valleys");
        assert!((failed[0].1[0] - 1.589).abs() < 0.01, "{failed:?}");
        let p = std::env::temp_dir().join(format!("navfield-failed-{}.png", std::process::id()));
        world_plot(&p, &fig).unwrap();
        check_png(&p);
        let _ = std::fs::remove_file(&p);
    }

    #[test]
    fn unwritable_path_is_an_error() {
        let (w, nf) = case1();
        let p = std::env::temp_dir().join("navfield-no-such-dir-7f3a/x/plot.png");
        let fig = WorldFigure {
            world: &w,
            nf: &nf,
            critical: &[],
            certificate: None,
            runs: &[],
            start: None,
            goal: &State::zeros(),
        };
        let e = world_plot(&p, &fig).unwrap_err();
        assert!(e.to_string().contains("plot.png"), "{e}");
        assert!(time_plot(&p, &[]).is_err());
    }
}
