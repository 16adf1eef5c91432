//! Tabulates `navfield fleet --json` reports and plots how the fleet scales with N:
//! `cargo run --release --example fleet_report -- docs/fleet_scaling.png N1.json N5.json ...`
//! (each file one report, as `scripts/fleet.sh N --json` prints it; one series per
//! `control_trigger`).

use navfield::plot;
use plotters::prelude::*;
use serde_json::Value;

fn num(r: &Value, k: &str) -> f64 {
    r[k].as_f64().unwrap_or(f64::NAN)
}

fn trigger(r: &Value) -> String {
    r["control_trigger"].as_str().unwrap_or("timer").to_string()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let Some((png, files)) = args[1..].split_first().filter(|(_, f)| !f.is_empty()) else {
        eprintln!("usage: fleet_report OUT.png REPORT.json...");
        std::process::exit(2);
    };
    let mut reports: Vec<Value> = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(f).map_err(|e| format!("{f}: {e}"))?;
        reports.push(serde_json::from_str(&text).map_err(|e| format!("{f}: {e}"))?);
    }
    reports.sort_by(|a, b| {
        (trigger(a), num(a, "robots"))
            .partial_cmp(&(trigger(b), num(b, "robots")))
            .unwrap()
    });

    println!("| trigger | N | arrived | collisions | cycles | late | lateness median / p99 / max, ms | arrival median / max, s | CPU, % of one core | peak RSS, MB | load start → end |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &reports {
        let load = |k: &str| r[k][0].as_f64().map_or("–".into(), |l| format!("{l:.2}"));
        println!(
            "| {} | {} | {} | {} | {} | {} ({:.3} %) | {:.1} / {:.1} / {:.1} | {:.1} / {:.1} | {:.1} | {:.1} | {} → {} |",
            trigger(r),
            num(r, "robots"),
            num(r, "arrived"),
            num(r, "collisions"),
            num(r, "cycles"),
            num(r, "late_cycles"),
            num(r, "late_percent"),
            num(r, "lateness_median_ms"),
            num(r, "lateness_p99_ms"),
            num(r, "lateness_max_ms"),
            num(r, "arrival_median_s"),
            num(r, "arrival_max_s"),
            num(r, "cpu_percent_of_one_core"),
            num(r, "peak_rss_mb"),
            load("loadavg_start"),
            load("loadavg_end"),
        );
    }

    plot::png(std::path::Path::new(png), (1500, 450), |root| {
        draw(root, &reports)
    })?;
    eprintln!("wrote {png}");
    Ok(())
}

/// Late cycles, CPU and memory against N, one line per control trigger.
fn draw(root: &plot::Area, reports: &[Value]) -> Result<(), Box<dyn std::error::Error>> {
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, 3));
    let mut triggers: Vec<String> = reports.iter().map(trigger).collect();
    triggers.dedup();
    let n_max = reports.iter().map(|r| num(r, "robots")).fold(1.0, f64::max);
    for (area, (key, title, unit)) in panels.iter().zip([
        ("late_percent", "late control cycles", "% of cycles"),
        (
            "cpu_percent_of_one_core",
            "CPU of the fleet process",
            "% of one core",
        ),
        ("peak_rss_mb", "peak memory (VmHWM)", "MB"),
    ]) {
        let hi = reports.iter().map(|r| num(r, key)).fold(0.0, f64::max) * 1.15 + 1e-9;
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..n_max * 1.05, 0f64..hi)?;
        chart
            .configure_mesh()
            .x_desc("robot pairs N (50 Hz each)")
            .y_desc(unit)
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y}"))
            .light_line_style(WHITE)
            .draw()?;
        if key == "late_percent" {
            let goal = RGBColor(200, 60, 60);
            chart
                .draw_series(LineSeries::new(
                    [(0.0, 1.0), (n_max * 1.05, 1.0)],
                    goal.stroke_width(1),
                ))?
                .label("goal: < 1 % at N = 50")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], goal));
        }
        for (k, t) in triggers.iter().enumerate() {
            let color = [RGBColor(31, 119, 180), RGBColor(150, 150, 150)][k % 2];
            let pts: Vec<(f64, f64)> = reports
                .iter()
                .filter(|r| &trigger(r) == t)
                .map(|r| (num(r, "robots"), num(r, key)))
                .filter(|p| p.1.is_finite())
                .collect();
            plot::line_with_dots(&mut chart, format!("control_trigger: {t}"), &pts, color, 2)?;
        }
        plot::legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    }
    Ok(())
}
