//! PNG figures in the manner of the paper: the world with contours of V_n and paths (Figs 4, 6),
//! and time histories of a run (Fig 5).

use crate::critical::{CriticalKind, CriticalPoint};
use crate::navigation::NavigationFunction;
use crate::obstacle::Superellipse;
use crate::simulate::Sample;
use crate::world::World;
use crate::State;
use nalgebra::Point2;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::f64::consts::PI;
use std::fmt;
use std::path::{Path, PathBuf};

/// A figure could not be drawn or written.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotError {
    pub path: PathBuf,
    pub cause: String,
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "cannot write plot {}: {}",
            self.path.display(),
            self.cause
        )
    }
}

impl std::error::Error for PlotError {}

type Res = Result<(), Box<dyn std::error::Error>>;
type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

const FONT: &str = "sans-serif";
const RUN_COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];
const OBSTACLE: RGBColor = RGBColor(150, 150, 150);
const SADDLE: RGBColor = RGBColor(214, 39, 40);
const MINIMUM: RGBColor = RGBColor(200, 0, 200);

/// Registers the embedded DejaVu Sans once, so text renders without system fonts.
fn fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

fn finish(path: &Path, r: Res) -> Result<(), PlotError> {
    r.map_err(|e| PlotError {
        path: path.to_path_buf(),
        cause: e.to_string(),
    })
}

/// The world, contours of V_n, critical points, paths, start and goal, as a 900x900 PNG.
pub fn world_plot(
    path: &Path,
    world: &World,
    nf: &NavigationFunction,
    critical: &[CriticalPoint],
    runs: &[&[Sample]],
    start: Option<&State>,
    goal: &State,
) -> Result<(), PlotError> {
    fonts();
    finish(
        path,
        draw_world(path, world, nf, critical, runs, start, goal),
    )
}

/// Time histories of one run: u1 and u2, θ and θ_d, and Ṽ (log scale), as a PNG.
pub fn time_plot(path: &Path, samples: &[Sample]) -> Result<(), PlotError> {
    fonts();
    finish(path, draw_time(path, samples))
}

/// A few-stop viridis colour map on [0, 1].
fn viridis(t: f64) -> RGBColor {
    const S: [(f64, f64, f64); 5] = [
        (68., 1., 84.),
        (59., 82., 139.),
        (33., 145., 140.),
        (94., 201., 98.),
        (253., 231., 37.),
    ];
    let u = t.clamp(0.0, 1.0) * 4.0;
    let (k, f) = ((u.floor() as usize).min(3), u - u.floor().min(3.0));
    let m = |a: f64, b: f64| (a + f * (b - a)).round() as u8;
    RGBColor(
        m(S[k].0, S[k + 1].0),
        m(S[k].1, S[k + 1].1),
        m(S[k].2, S[k + 1].2),
    )
}

/// Tick labels without trailing zeros or "-0".
fn tick(v: &f64) -> String {
    let r = (v * 1e6).round() / 1e6;
    format!("{}", if r == 0.0 { 0.0 } else { r })
}

/// The legend corner covering the fewest of the (normalised) points.
fn free_corner(pts: &[(f64, f64)]) -> SeriesLabelPosition {
    use SeriesLabelPosition::*;
    let boxes = [
        (UpperRight, 0.65, 1.0, 0.7, 1.0),
        (UpperLeft, 0.0, 0.35, 0.7, 1.0),
        (LowerRight, 0.65, 1.0, 0.0, 0.3),
        (LowerLeft, 0.0, 0.35, 0.0, 0.3),
        (UpperMiddle, 0.33, 0.67, 0.7, 1.0),
        (LowerMiddle, 0.33, 0.67, 0.0, 0.3),
    ];
    let n = |b: &(SeriesLabelPosition, f64, f64, f64, f64)| {
        pts.iter()
            .filter(|p| p.0 >= b.1 && p.0 <= b.2 && p.1 >= b.3 && p.1 <= b.4)
            .count()
    };
    boxes
        .iter()
        .min_by_key(|b| n(b))
        .map_or(UpperRight, |b| b.0.clone())
}

fn outline(s: &Superellipse, n: usize) -> Vec<(f64, f64)> {
    (0..=n)
        .map(|k| s.boundary_point(2.0 * PI * k as f64 / n as f64))
        .map(|p| (p.x, p.y))
        .collect()
}

fn differs(a: &Superellipse, b: &Superellipse) -> bool {
    (a.semi_axes - b.semi_axes).abs().max() > 1e-9
}

/// Marching squares on a grid of `v` (NaN = not free): segments of the level `l`.
fn contour(
    v: &[f64],
    n: usize,
    x: impl Fn(usize) -> f64,
    y: impl Fn(usize) -> f64,
    l: f64,
) -> Vec<[(f64, f64); 2]> {
    let at = |i: usize, j: usize| v[i * (n + 1) + j];
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            // Corners counter-clockwise; edge k joins corner k and k+1.
            let c = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
            let val = c.map(|(a, b)| at(a, b));
            if val.iter().any(|w| !w.is_finite()) {
                continue;
            }
            let cross = |k: usize| {
                let (a, b) = (val[k], val[(k + 1) % 4]);
                ((a < l) != (b < l)).then(|| {
                    let t = (l - a) / (b - a);
                    let (p, q) = (c[k], c[(k + 1) % 4]);
                    (
                        x(p.0) + t * (x(q.0) - x(p.0)),
                        y(p.1) + t * (y(q.1) - y(p.1)),
                    )
                })
            };
            let e: Vec<(usize, (f64, f64))> =
                (0..4).filter_map(|k| cross(k).map(|p| (k, p))).collect();
            match e.len() {
                2 => out.push([e[0].1, e[1].1]),
                4 => {
                    // Ambiguous cell: the centre decides which corners connect.
                    let centre = val.iter().sum::<f64>() / 4.0;
                    let p = e.iter().map(|q| q.1).collect::<Vec<_>>();
                    if (centre < l) == (val[0] < l) {
                        out.extend([[p[0], p[1]], [p[2], p[3]]]);
                    } else {
                        out.extend([[p[3], p[0]], [p[1], p[2]]]);
                    }
                }
                _ => {}
            }
        }
    }
    out
}

fn arrow(chart: &mut Chart, p: (f64, f64), th: f64, len: f64, color: RGBColor) -> Res {
    let (c, s) = (th.cos(), th.sin());
    let tip = (p.0 + len * c, p.1 + len * s);
    let h = 0.3 * len;
    let base = (tip.0 - h * c, tip.1 - h * s);
    let wing = |sg: f64| (base.0 - sg * 0.5 * h * s, base.1 + sg * 0.5 * h * c);
    chart.draw_series(std::iter::once(PathElement::new(
        vec![p, base],
        color.stroke_width(3),
    )))?;
    chart.draw_series(std::iter::once(Polygon::new(
        vec![tip, wing(1.0), wing(-1.0)],
        color.filled(),
    )))?;
    Ok(())
}

fn star(r: f64) -> Vec<(i32, i32)> {
    (0..10)
        .map(|k| {
            let a = -PI / 2.0 + PI * k as f64 / 5.0;
            let rr = if k % 2 == 0 { r } else { 0.42 * r };
            ((rr * a.cos()).round() as i32, (rr * a.sin()).round() as i32)
        })
        .collect()
}

/// One legend entry: a small pixel-space icon and its text.
type Icon = Box<dyn Fn(&DrawingArea<BitMapBackend, plotters::coord::Shift>, (i32, i32)) -> Res>;

fn draw_world(
    path: &Path,
    world: &World,
    nf: &NavigationFunction,
    critical: &[CriticalPoint],
    runs: &[&[Sample]],
    start: Option<&State>,
    goal: &State,
) -> Res {
    let root = BitMapBackend::new(path, (900, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, rest) = root.split_vertically(44);
    let (main, legend) = rest.split_vertically(900 - 44 - 46);
    top.titled(&format!("{}: contours of V_n", world.name), (FONT, 26))?;

    // Equal aspect: widen the shorter data span to the plot area's pixel shape.
    let (margin, xl, yl) = (12u32, 48u32, 60u32);
    let (aw, ah) = main.dim_in_pixel();
    let (pw, ph) = ((aw - 2 * margin - yl) as f64, (ah - 2 * margin - xl) as f64);
    let (lo, hi) = world.bounds();
    let pad = 0.03 * (hi - lo).max();
    let (cx, cy) = ((lo.x + hi.x) / 2.0, (lo.y + hi.y) / 2.0);
    let scale = ((hi.x - lo.x + 2.0 * pad) / pw).max((hi.y - lo.y + 2.0 * pad) / ph);
    let (hx, hy) = (0.5 * scale * pw, 0.5 * scale * ph);
    let mut chart = ChartBuilder::on(&main)
        .margin(margin)
        .x_label_area_size(xl)
        .y_label_area_size(yl)
        .build_cartesian_2d(cx - hx..cx + hx, cy - hy..cy + hy)?;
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
    chart.plotting_area().fill(&OBSTACLE)?;
    chart.draw_series(std::iter::once(Polygon::new(
        outline(&world.footprints[0], 720),
        WHITE.filled(),
    )))?;
    for fp in &world.footprints[1..] {
        chart.draw_series(std::iter::once(Polygon::new(
            outline(fp, 720),
            OBSTACLE.filled(),
        )))?;
    }
    for fp in &world.footprints {
        chart.draw_series(LineSeries::new(outline(fp, 720), BLACK.stroke_width(2)))?;
    }
    let mut inflated = false;
    for (o, fp) in world.obstacles.iter().zip(&world.footprints) {
        if differs(&o.shape, fp) {
            inflated = true;
            let style = RGBColor(80, 80, 80).stroke_width(1);
            chart.draw_series(DashedLineSeries::new(outline(&o.shape, 720), 6, 4, style))?;
        }
    }

    // Contours of V_n on a grid over the free space.
    let n = 300;
    let gx = |i: usize| lo.x + (hi.x - lo.x) * i as f64 / n as f64;
    let gy = |j: usize| lo.y + (hi.y - lo.y) * j as f64 / n as f64;
    let mut v = vec![f64::NAN; (n + 1) * (n + 1)];
    for i in 0..=n {
        for j in 0..=n {
            let p = Point2::new(gx(i), gy(j));
            if world.is_free(&p) {
                v[i * (n + 1) + j] = nf.vn(&p);
            }
        }
    }
    // Levels at quantiles of V_n over the free cells, so every world gets evenly spread lines.
    let mut sorted: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let levels = 18;
    for k in 1..=levels {
        let Some(&l) = sorted.get(k * sorted.len() / (levels + 1)) else {
            break;
        };
        let color = viridis(0.9 * (k - 1) as f64 / (levels - 1) as f64);
        let segs = contour(&v, n, gx, gy, l);
        chart.draw_series(
            segs.into_iter()
                .map(|s| PathElement::new(s.to_vec(), color.stroke_width(1))),
        )?;
    }

    // Paths.
    for (k, run) in runs.iter().enumerate() {
        let pts = run
            .iter()
            .filter(|s| s.x.is_finite() && s.y.is_finite())
            .map(|s| (s.x, s.y));
        chart.draw_series(LineSeries::new(
            pts,
            RUN_COLORS[k % RUN_COLORS.len()].stroke_width(3),
        ))?;
    }

    // Start and goal with heading arrows.
    let len = 0.05 * (hi - lo).max();
    if let Some(s) = start {
        arrow(&mut chart, (s.x, s.y), s.z, len, BLACK)?;
        chart.draw_series(std::iter::once(Circle::new(
            (s.x, s.y),
            7,
            RGBColor(0, 150, 0).filled(),
        )))?;
        chart.draw_series(std::iter::once(Circle::new(
            (s.x, s.y),
            7,
            BLACK.stroke_width(1),
        )))?;
    }
    arrow(&mut chart, (goal.x, goal.y), goal.z, len, BLACK)?;
    chart.draw_series(std::iter::once(
        EmptyElement::at((goal.x, goal.y))
            + Polygon::new(star(13.0), RGBColor(255, 200, 0).filled())
            + PathElement::new(
                [star(13.0), vec![star(13.0)[0]]].concat(),
                BLACK.stroke_width(1),
            ),
    ))?;

    // Critical points.
    let label = (FONT, 16).into_font().color(&SADDLE);
    for c in critical {
        let p = (c.x, c.y);
        match c.kind {
            CriticalKind::Saddle => {
                let text = format!("θs = {:.2}", c.theta_s.unwrap_or(f64::NAN));
                let (tw, th) = root.estimate_text_size(&text, &label)?;
                let (tw, th) = (tw as i32, th as i32);
                chart.draw_series(std::iter::once(
                    EmptyElement::at(p)
                        + Rectangle::new([(8, -th - 12), (tw + 14, -6)], WHITE.mix(0.85).filled())
                        + Cross::new((0, 0), 7, SADDLE.stroke_width(3))
                        + Text::new(text, (11, -th - 9), label.clone()),
                ))?;
            }
            CriticalKind::LocalMinimum => {
                chart.draw_series(std::iter::once(TriangleMarker::new(p, 9, MINIMUM.filled())))?;
            }
            CriticalKind::Maximum | CriticalKind::Degenerate => {
                chart.draw_series(std::iter::once(Circle::new(p, 6, MINIMUM.stroke_width(2))))?;
            }
            CriticalKind::Goal => {}
        }
    }

    // Legend strip under the chart.
    let mut items: Vec<(String, Icon)> = Vec::new();
    let line = |c: RGBColor, w: u32| -> Icon {
        Box::new(move |a, (x, y)| {
            Ok(a.draw(&PathElement::new(
                vec![(x, y), (x + 24, y)],
                c.stroke_width(w),
            ))?)
        })
    };
    items.push(("V_n contours".into(), line(viridis(0.45), 2)));
    items.push((
        "obstacle".into(),
        Box::new(|a, (x, y)| {
            Ok(a.draw(&Rectangle::new(
                [(x + 4, y - 7), (x + 20, y + 7)],
                OBSTACLE.filled(),
            ))?)
        }),
    ));
    if inflated {
        items.push(("inflated".into(), line(RGBColor(80, 80, 80), 1)));
    }
    if critical.iter().any(|c| c.kind == CriticalKind::Saddle) {
        items.push((
            "saddle".into(),
            Box::new(|a, (x, y)| {
                Ok(a.draw(&Cross::new((x + 12, y), 6, SADDLE.stroke_width(3)))?)
            }),
        ));
    }
    if critical
        .iter()
        .any(|c| c.kind == CriticalKind::LocalMinimum)
    {
        items.push((
            "local min".into(),
            Box::new(|a, (x, y)| {
                Ok(a.draw(&TriangleMarker::new((x + 12, y), 8, MINIMUM.filled()))?)
            }),
        ));
    }
    if critical
        .iter()
        .any(|c| matches!(c.kind, CriticalKind::Maximum | CriticalKind::Degenerate))
    {
        items.push((
            "max/degenerate".into(),
            Box::new(|a, (x, y)| {
                Ok(a.draw(&Circle::new((x + 12, y), 6, MINIMUM.stroke_width(2)))?)
            }),
        ));
    }
    for k in 0..runs.len().min(RUN_COLORS.len()) {
        let name = if runs.len() == 1 {
            "path".to_string()
        } else {
            format!("run {}", k + 1)
        };
        items.push((name, line(RUN_COLORS[k], 3)));
    }
    if start.is_some() {
        items.push((
            "start".into(),
            Box::new(|a, (x, y)| {
                Ok(a.draw(&Circle::new((x + 12, y), 7, RGBColor(0, 150, 0).filled()))?)
            }),
        ));
    }
    items.push((
        "goal".into(),
        Box::new(|a, (x, y)| {
            Ok(a.draw(
                &(EmptyElement::at((x + 12, y))
                    + Polygon::new(star(11.0), RGBColor(255, 200, 0).filled())),
            )?)
        }),
    ));
    let font = (FONT, 16).into_font();
    let widths: Vec<i32> = items
        .iter()
        .map(|(t, _)| {
            legend
                .estimate_text_size(t, &font.clone().into())
                .map(|s| s.0 as i32 + 52)
        })
        .collect::<Result<_, _>>()?;
    let mut x = (900 - widths.iter().sum::<i32>()).max(10) / 2;
    for ((text, icon), w) in items.iter().zip(&widths) {
        icon(&legend, (x, 18))?;
        legend.draw(&Text::new(text.clone(), (x + 30, 11), font.clone()))?;
        x += w;
    }
    root.present()?;
    Ok(())
}

/// (min, max) of the finite values, widened if empty or flat.
fn span(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if lo > hi {
        (-1.0, 1.0)
    } else if hi - lo < 1e-9 * (1.0 + lo.abs()) {
        (lo - 0.5, hi + 0.5)
    } else {
        let p = 0.06 * (hi - lo);
        (lo - p, hi + p)
    }
}

fn draw_time(path: &Path, samples: &[Sample]) -> Res {
    let root = BitMapBackend::new(path, (900, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((3, 1));
    let (t0, t1) = span(samples.iter().map(|s| s.t));
    let (t0, t1) = if samples.is_empty() {
        (0.0, 1.0)
    } else {
        (t0.max(samples[0].t), t1)
    };
    let fin = |s: &&Sample, f: fn(&Sample) -> f64| f(s).is_finite() && s.t.is_finite();
    type Series = (&'static str, fn(&Sample) -> f64, RGBColor);
    let specs: [(&str, [Series; 2]); 2] = [
        (
            "u1 [m/s], u2 [rad/s]",
            [
                ("u1 [m/s]", |s| s.u1, RUN_COLORS[0]),
                ("u2 [rad/s]", |s| s.u2, RUN_COLORS[1]),
            ],
        ),
        (
            "θ, θ_d [rad]",
            [
                ("θ", |s| s.theta, RUN_COLORS[2]),
                ("θ_d", |s| s.theta_d, RUN_COLORS[3]),
            ],
        ),
    ];
    // Supervisor steps 2-4 shaded: intervals of consecutive samples with step != 1.
    let mut escape: Vec<(f64, f64)> = Vec::new();
    for w in samples.windows(2) {
        if w[0].step != 1 {
            match escape.last_mut() {
                Some(e) if e.1 == w[0].t => e.1 = w[1].t,
                _ => escape.push((w[0].t, w[1].t)),
            }
        }
    }
    let shade = RGBColor(255, 220, 150).mix(0.5).filled();
    for (k, (desc, series)) in specs.iter().enumerate() {
        let (y0, y1) = span(
            samples
                .iter()
                .flat_map(|s| series.iter().map(move |f| (f.1)(s))),
        );
        let mut c = ChartBuilder::on(&panels[k])
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .build_cartesian_2d(t0..t1, y0..y1)?;
        c.configure_mesh()
            .light_line_style(WHITE.mix(0.0))
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .y_desc(*desc)
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .draw()?;
        c.draw_series(
            escape
                .iter()
                .map(|e| Rectangle::new([(e.0, y0), (e.1, y1)], shade)),
        )?;
        for (name, f, color) in series {
            let pts = samples.iter().filter(|s| fin(s, *f)).map(|s| (s.t, f(s)));
            c.draw_series(LineSeries::new(pts, color.stroke_width(2)))?
                .label(*name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        if k == 0 && !escape.is_empty() {
            c.draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())?
                .label("saddle escape (steps 2-4)")
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], shade));
        }
        let norm: Vec<(f64, f64)> = samples
            .iter()
            .flat_map(|s| {
                series
                    .iter()
                    .map(move |f| ((s.t - t0) / (t1 - t0), ((f.1)(s) - y0) / (y1 - y0)))
            })
            .collect();
        c.configure_series_labels()
            .position(free_corner(&norm))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 15))
            .draw()?;
    }
    let v = |s: &Sample| s.v_tilde.max(1e-12);
    let (v0, v1) = samples
        .iter()
        .map(v)
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
    let (v0, v1) = if v0 > v1 {
        (1e-12, 1.0)
    } else if v1 < v0 * 1.01 {
        (v0 / 2.0, v1 * 2.0)
    } else {
        (v0 / 1.5, v1 * 1.5)
    };
    let mut c = ChartBuilder::on(&panels[2])
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(70)
        .build_cartesian_2d(t0..t1, (v0..v1).log_scale())?;
    c.configure_mesh()
        .light_line_style(WHITE.mix(0.0))
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .x_desc("t [s]")
        .x_label_formatter(&tick)
        .y_desc("Ṽ")
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .draw()?;
    c.draw_series(
        escape
            .iter()
            .map(|e| Rectangle::new([(e.0, v0), (e.1, v1)], shade)),
    )?;
    let pts = samples
        .iter()
        .filter(|s| s.t.is_finite() && v(s).is_finite())
        .map(|s| (s.t, v(s)));
    c.draw_series(LineSeries::new(pts, RUN_COLORS[4].stroke_width(2)))?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("navfield-plot-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn check_png(p: &Path) {
        let b = std::fs::read(p).unwrap();
        assert!(b.starts_with(b"\x89PNG\r\n\x1a\n"), "{}", p.display());
        assert!(b.len() > 10_000, "{}: {} bytes", p.display(), b.len());
    }

    #[test]
    fn writes_both_plots_for_a_tiny_run() {
        let w = World::from_yaml(include_str!("../config/worlds/case1.yaml")).unwrap();
        let nf = NavigationFunction::new(&w, Point2::origin()).unwrap();
        let run: Vec<Sample> = (0..50)
            .map(|k| {
                let t = k as f64 * 0.2;
                let a = PI * (1.0 - t / 10.0);
                Sample {
                    t,
                    x: 3.0 * a.cos(),
                    y: 3.0 * a.sin(),
                    theta: a - PI / 2.0,
                    u1: 0.3,
                    u2: -0.1,
                    v_tilde: (-t).exp(),
                    theta_d: 0.0,
                    step: if (3..6).contains(&k) { 3 } else { 1 },
                }
            })
            .collect();
        let saddle = CriticalPoint {
            kind: CriticalKind::Saddle,
            x: -2.7,
            y: 0.0,
            v: 0.5,
            hessian_eigenvalues: [-1.0, 1.0, 2.0],
            theta_s: Some(PI / 2.0),
            attracting: Some(true),
        };
        let d = tmp("ok");
        let (a, b) = (d.join("world.png"), d.join("time.png"));
        let start = State::new(-3.85, 0.0, 0.0);
        world_plot(
            &a,
            &w,
            &nf,
            &[saddle],
            &[&run],
            Some(&start),
            &State::zeros(),
        )
        .unwrap();
        time_plot(&b, &run).unwrap();
        check_png(&a);
        check_png(&b);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn unwritable_path_is_an_error() {
        let w = World::from_yaml(include_str!("../config/worlds/case1.yaml")).unwrap();
        let nf = NavigationFunction::new(&w, Point2::origin()).unwrap();
        let p = std::env::temp_dir().join("navfield-no-such-dir-7f3a/x/plot.png");
        let e = world_plot(&p, &w, &nf, &[], &[], None, &State::zeros()).unwrap_err();
        assert!(e.to_string().contains("plot.png"), "{e}");
        assert!(time_plot(&p, &[]).is_err());
    }
}
