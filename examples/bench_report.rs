//! Tabulates criterion's medians for two saved baselines and plots the obstacle scaling:
//! `cargo run --release --example bench_report -- before new docs/bench_scaling.png`
//! after `cargo bench --bench core -- --save-baseline before` on the old code and
//! `cargo bench --bench core` on the new (criterion keeps the latest run as `new`).

use navfield::plot;
use plotters::prelude::*;
use std::path::Path;

const IDS: [&str; 6] = [
    "case2/v_gradient",
    "case2/command",
    "case2/v_hessian",
    "case2/critical_points",
    "case1/simulate_adaptive",
    "case2/sweep_200",
];
const SCALING: [usize; 4] = [1, 3, 10, 30];

/// Median and its 95 % confidence interval, in seconds.
fn median(id: &str, baseline: &str) -> Option<(f64, f64, f64)> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("target/criterion")
        .join(id)
        .join(baseline)
        .join("estimates.json");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()?;
    let m = &v["median"];
    let ns = |x: &serde_json::Value| x.as_f64().map(|t| t * 1e-9);
    Some((
        ns(&m["point_estimate"])?,
        ns(&m["confidence_interval"]["lower_bound"])?,
        ns(&m["confidence_interval"]["upper_bound"])?,
    ))
}

fn show(t: f64) -> String {
    match t {
        t if t < 1e-6 => format!("{:.0} ns", t * 1e9),
        t if t < 1e-3 => format!("{:.2} µs", t * 1e6),
        t if t < 1.0 => format!("{:.1} ms", t * 1e3),
        t => format!("{t:.2} s"),
    }
}

fn cell(m: Option<(f64, f64, f64)>) -> String {
    m.map_or("–".into(), |(m, lo, hi)| {
        format!("{} ({} – {})", show(m), show(lo), show(hi))
    })
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, old, new, png] = args.as_slice() else {
        eprintln!("usage: bench_report OLD_BASELINE NEW_BASELINE OUT.png");
        std::process::exit(2);
    };
    let ids: Vec<String> = IDS
        .iter()
        .map(|s| s.to_string())
        .chain(
            ["scaling_v_gradient", "scaling_critical_points"]
                .iter()
                .flat_map(|g| SCALING.iter().map(move |n| format!("{g}/{n}"))),
        )
        .collect();
    println!("| benchmark | {old}: median (95 % CI) | {new}: median (95 % CI) | {new}/{old} |");
    println!("|---|---|---|---|");
    for id in &ids {
        let (a, b) = (median(id, old), median(id, new));
        let ratio = match (a, b) {
            (Some(a), Some(b)) => format!("{:.2}", b.0 / a.0),
            _ => "–".into(),
        };
        println!("| `{id}` | {} | {} | {ratio} |", cell(a), cell(b));
    }

    plot::png(Path::new(png), (1200, 500), |root| draw(root, old, new))?;
    eprintln!("wrote {png}");
    Ok(())
}

/// The scaling benchmarks of both baselines, one panel per group.
fn draw(root: &plot::Area, old: &str, new: &str) -> Result<(), Box<dyn std::error::Error>> {
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, 2));
    for (area, (group, unit, scale, title)) in panels.iter().zip([
        (
            "scaling_v_gradient",
            "µs",
            1e6,
            "V and exact gradient, one evaluation",
        ),
        (
            "scaling_critical_points",
            "ms",
            1e3,
            "all critical points for a goal",
        ),
    ]) {
        let series: Vec<(&str, Vec<(f64, f64)>)> = [old, new]
            .iter()
            .map(|b| {
                let pts = SCALING
                    .iter()
                    .filter_map(|&n| {
                        median(&format!("{group}/{n}"), b).map(|m| (n as f64, m.0 * scale))
                    })
                    .collect();
                (*b, pts)
            })
            .collect();
        let all: Vec<f64> = series
            .iter()
            .flat_map(|s| s.1.iter().map(|p| p.1))
            .collect();
        if all.is_empty() {
            continue;
        }
        let lo = all.iter().copied().fold(f64::INFINITY, f64::min) * 0.7;
        let hi = all.iter().copied().fold(0.0, f64::max) * 1.4;
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d((0.8f64..40.0).log_scale(), (lo..hi).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("obstacles (inner, grid world)")
            .y_desc(format!("median, {unit}"))
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y}"))
            .light_line_style(WHITE)
            .draw()?;
        for (k, (name, pts)) in series.iter().enumerate() {
            let color = [RGBColor(150, 150, 150), RGBColor(31, 119, 180)][k % 2];
            plot::line_with_dots(&mut chart, *name, pts, color, 2)?;
        }
        plot::legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    }
    Ok(())
}
