//! The offline commands: `world`, `simulate`, `sweep`, `control`.

use super::{bad, print_json, uncertified, Failure};
use crate::control::scenario::GoalError;
use crate::control::ControllerConfig;
use crate::model::certificate::tune;
use crate::ode::Tolerances;
use crate::plot::WorldFigure;
use crate::sampled::SampledDesign;
use crate::sim::base::RobotProfile;
use crate::sim::worlds::{random_world, random_world_file, BenchReport, BenchSpec};
use crate::simulate::{simulate, Mode, Sample, Scenario, SimOptions};
use crate::sweep::{random_starts, sweep, SweepSummary};
use crate::world::World;
use crate::{parse_pose, plot, State};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct CommonArgs {
    #[arg(long)]
    world: PathBuf,
    /// Goal pose x,y,theta (default: the world file's goal).
    #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
    goal: Option<State>,
    /// Controller parameter file (YAML; see config/controller.yaml).
    #[arg(long)]
    params: Option<PathBuf>,
    /// Turn the saddle escape of Sect. 3.3 off.
    #[arg(long)]
    no_saddle_escape: bool,
    /// Radius τ of the saddle neighbourhoods R_i (eq 52).
    #[arg(long)]
    tau: Option<f64>,
    /// Close the loop at this rate (Hz), holding the command; default continuous (adaptive).
    #[arg(long)]
    rate: Option<f64>,
    /// Sampled design with --rate: `retimed` (default) or `paper` (eq 54 held as it is).
    #[arg(long)]
    sampled_design: Option<String>,
    /// Simulated time limit, s.
    #[arg(long, default_value_t = 400.0)]
    t_max: f64,
    /// Position tolerance of "reached", m.
    #[arg(long, default_value_t = 0.01)]
    xy_tolerance: f64,
    /// Heading tolerance of "reached", rad.
    #[arg(long, default_value_t = 0.01)]
    yaw_tolerance: f64,
    /// Robot profile (YAML; see config/robots/): with --rate, the base follows the commands
    /// through its latency, limits and lag, and the controller sees noisy odometry (seeded by
    /// --odom-seed and the start); the navigator's limits default to the profile's.
    #[arg(long, value_parser = parse_profile)]
    robot: Option<RobotProfile>,
    /// Seed of the odometry's errors with --robot.
    #[arg(long, default_value_t = 0)]
    odom_seed: u64,
    /// With --robot: odometry messages in a row within the tolerances before the controller
    /// declares success (the navigator's goal_check_samples).
    #[arg(long, default_value_t = crate::control::DEFAULT_GOAL_CHECK_SAMPLES, value_parser = clap::value_parser!(u32).range(1..))]
    goal_check_samples: u32,
}

/// `--robot FILE`: the profile, or the error that names the file and the field.
fn parse_profile(path: &str) -> Result<RobotProfile, String> {
    RobotProfile::from_file(Path::new(path)).map_err(|e| e.to_string())
}

#[derive(Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// Start pose x,y,theta (default: the world file's start).
    #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
    start: Option<State>,
    /// Write the trajectory as CSV.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Plot the run: the path on the world (FILE) and time histories (FILE with `_time`).
    #[arg(long)]
    plot: Option<PathBuf>,
}

/// Arguments of `navfield sweep`.
#[derive(Args)]
pub struct SweepArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// Number of random start poses.
    #[arg(long, default_value_t = 200)]
    starts: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Sweep at each of these rates (Hz, comma-separated) with both sampled designs and once
    /// in continuous time; prints one JSON line per sweep.
    #[arg(long, value_delimiter = ',')]
    rates: Vec<f64>,
    /// With --rates: plot arrivals and median time to goal against the rate (PNG).
    #[arg(long)]
    plot: Option<PathBuf>,
}

/// Arguments of `navfield control`.
#[derive(Args)]
pub struct ControlArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// Pose x,y,theta.
    #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
    pose: State,
}

pub fn load_world(path: &Path) -> Result<World, Failure> {
    World::from_file(path).map_err(|e| bad(format!("{}: {e}", path.display())))
}

fn goal_of(world: &World, goal: Option<State>) -> Result<State, Failure> {
    goal.or(world.goal)
        .ok_or_else(|| bad("no goal: give --goal X,Y,THETA or a `goal` in the world file"))
}

fn scenario(c: &CommonArgs) -> Result<Scenario, Failure> {
    let world = load_world(&c.world)?;
    let goal = goal_of(&world, c.goal)?;
    let mut cfg = match &c.params {
        Some(p) => ControllerConfig::from_file(p).map_err(bad)?,
        None => ControllerConfig::default(),
    };
    // The navigator keeps the robot's limits unless the parameter file sets its own.
    if let Some(robot) = &c.robot {
        let own = c.params.as_ref().is_some_and(|p| sets_limits(p));
        if !own {
            cfg.limits = robot.limits();
        }
    }
    if c.no_saddle_escape {
        cfg.escape.enabled = false;
    }
    if let Some(t) = c.tau {
        cfg.escape.tau = t;
    }
    if let Some(d) = &c.sampled_design {
        cfg.sampled.design = serde_yaml::from_str(d).map_err(|_| {
            bad(format!(
                "--sampled-design = '{d}': expected `retimed` or `paper`"
            ))
        })?;
    }
    cfg.validate().map_err(bad)?;
    for (name, v) in [
        ("--t-max", c.t_max),
        ("--xy-tolerance", c.xy_tolerance),
        ("--yaw-tolerance", c.yaw_tolerance),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(format!("{name} = {v}: must be finite and > 0")));
        }
    }
    if let Some(r) = c.rate {
        if !(r.is_finite() && r > 0.0) {
            return Err(bad(format!("--rate = {r}: must be finite and > 0")));
        }
    }
    Scenario::from_config(world, goal, cfg).map_err(|e| {
        let msg = format!("{}: {e}", c.world.display());
        match e {
            GoalError::Uncertified(_) => uncertified(msg),
            _ => bad(msg),
        }
    })
}

/// Whether the controller parameter file at `p` has a `limits` section.
fn sets_limits(p: &Path) -> bool {
    std::fs::read_to_string(p)
        .ok()
        .and_then(|t| serde_yaml::from_str::<serde_yaml::Value>(&t).ok())
        .is_some_and(|v| v.get("limits").is_some())
}

pub fn options(c: &CommonArgs, record: bool) -> SimOptions {
    SimOptions {
        mode: match c.rate {
            Some(rate) => Mode::Sampled { rate },
            None => Mode::Adaptive(Tolerances::default()),
        },
        t_max: c.t_max,
        xy_tolerance: c.xy_tolerance,
        yaw_tolerance: c.yaw_tolerance,
        record_dt: record.then_some(0.01),
        robot: c.robot.unwrap_or_default(),
        seed: c.odom_seed,
        goal_check_samples: c.goal_check_samples,
    }
}

fn warn_critical(sc: &Scenario) {
    for w in &sc.critical.warnings {
        eprintln!("warning: {w}");
    }
}

/// `navfield world`: κ and λ_s chosen for a goal, the critical points of V_n, warnings, and the
/// certificate; exit code 3 (after the JSON) when the certificate fails.
pub fn world(world: &Path, goal: Option<State>, plot: Option<&Path>) -> Result<(), Failure> {
    let w = load_world(world)?;
    let g = goal_of(&w, goal)?;
    let t = tune(&w, &g).map_err(|e| bad(format!("{}: {e}", world.display())))?;
    if let Some(p) = plot {
        plot::world_plot(p, &WorldFigure::tuned(&w, &t, &g))
            .map_err(|e| Failure(1, e.to_string()))?;
    }
    print_json(&json!({
        "world": w.name,
        "goal": [g.x, g.y, g.z],
        "critical_points": t.critical.points,
        "warnings": t.critical.warnings,
        "certificate": t.certificate,
    }));
    match t.certified() {
        Ok(_) => Ok(()),
        Err(u) => Err(uncertified(format!("{}: {u}", world.display()))),
    }
}

/// `navfield simulate`: one closed loop.
pub fn simulate_one(a: &SimulateArgs) -> Result<(), Failure> {
    let sc = scenario(&a.common)?;
    warn_critical(&sc);
    let start = a
        .start
        .or(sc.world.start)
        .ok_or_else(|| bad("no start: give --start X,Y,THETA or a `start` in the world file"))?;
    sc.world.check_pose("start", &start).map_err(bad)?;
    let record = a.csv.is_some() || a.plot.is_some();
    let (summary, samples) = simulate(&sc, &start, &options(&a.common, record));
    if let Some(p) = &a.csv {
        write_csv(p, &samples).map_err(|e| Failure(1, format!("{}: {e}", p.display())))?;
    }
    if let Some(p) = &a.plot {
        plot_run(p, &sc, &samples, &start)?;
    }
    print_json(&summary);
    Ok(())
}

/// `navfield sweep`: random starts, once or at each rate with both sampled designs.
pub fn sweep_many(a: &SweepArgs) -> Result<(), Failure> {
    let sc = scenario(&a.common)?;
    warn_critical(&sc);
    let poses = random_starts(&sc, a.starts, a.seed);
    let run = |sc: &Scenario, opts: &SimOptions| {
        let bar = ProgressBar::new(poses.len() as u64);
        bar.set_style(
            ProgressStyle::with_template("{bar:40} {pos}/{len} runs {elapsed}")
                .expect("valid template"),
        );
        let (summary, _) = sweep(sc, &poses, opts, || bar.inc(1));
        bar.finish_and_clear();
        summary
    };
    if a.rates.is_empty() {
        if a.plot.is_some() {
            return Err(bad("--plot needs --rates"));
        }
        print_json(&run(&sc, &options(&a.common, false)));
        return Ok(());
    }
    if let Some(r) = a.rates.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
        return Err(bad(format!("--rates: {r} is not a rate > 0")));
    }
    let pct = |s: &SweepSummary| 100.0 * s.reached as f64 / s.runs.max(1) as f64;
    let median = |s: &SweepSummary| s.median_time_to_goal_s.unwrap_or(f64::NAN);
    let mut opts = options(&a.common, false);
    opts.mode = Mode::Adaptive(Tolerances::default());
    let cont = run(&sc, &opts);
    print_json(&json!({"mode": "continuous", "summary": cont}));
    let mut series = Vec::new();
    for design in [SampledDesign::Paper, SampledDesign::Retimed] {
        let mut cfg = sc.config();
        cfg.sampled.design = design;
        let sc = sc.with_config(cfg);
        let mut pts = Vec::new();
        for &rate in &a.rates {
            opts.mode = Mode::Sampled { rate };
            let s = run(&sc, &opts);
            print_json(&json!({"mode": "sampled", "design": design, "rate": rate, "summary": s}));
            pts.push((rate, pct(&s), median(&s)));
        }
        let name = match design {
            SampledDesign::Paper => "eq 54 held (paper)",
            SampledDesign::Retimed => "retimed (navfield)",
        };
        series.push((name.to_string(), pts));
    }
    if let Some(p) = &a.plot {
        let title = format!(
            "{}: {} random starts, seed {}",
            sc.world.name,
            poses.len(),
            a.seed
        );
        plot::rate_plot(p, &title, &series, (pct(&cont), median(&cont)))
            .map_err(|e| Failure(1, e.to_string()))?;
    }
    Ok(())
}

/// `navfield control`: the command at one pose at the start of a goal.
pub fn control(a: &ControlArgs) -> Result<(), Failure> {
    let sc = scenario(&a.common)?;
    sc.world.check_pose("pose", &a.pose).map_err(bad)?;
    let (u, v) = sc.command_at(&a.pose, a.common.rate);
    print_json(&json!({ "u1": u.x, "u2": u.y, "v": v }));
    Ok(())
}

/// Plots the watched or simulated path on the world with V_n's contours.
pub fn plot_path(
    world: &Path,
    goal: Option<State>,
    path: &[Sample],
    p: &Path,
) -> Result<(), Failure> {
    let w = load_world(world)?;
    let g = goal
        .or(w.goal)
        .ok_or_else(|| bad("--plot needs --goal or a goal in the world file"))?;
    let t = tune(&w, &g).map_err(bad)?;
    let start = path.first().map(|s| State::new(s.x, s.y, s.theta));
    let fig = WorldFigure {
        runs: &[path],
        start: start.as_ref(),
        ..WorldFigure::tuned(&w, &t, &g)
    };
    plot::world_plot(p, &fig).map_err(|e| Failure(1, e.to_string()))
}

fn plot_run(p: &Path, sc: &Scenario, samples: &[Sample], start: &State) -> Result<(), Failure> {
    let fail = |e: plot::PlotError| Failure(1, e.to_string());
    let fig = WorldFigure {
        runs: &[samples],
        start: Some(start),
        ..WorldFigure::scenario(sc)
    };
    plot::world_plot(p, &fig).map_err(fail)?;
    let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("run");
    let time_path = p.with_file_name(format!("{stem}_time.png"));
    plot::time_plot(&time_path, samples).map_err(fail)
}

fn write_csv(path: &Path, samples: &[Sample]) -> std::io::Result<()> {
    use std::io::Write;
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(f, "t,x,y,theta,u1,u2,v_tilde,theta_d,step,manoeuvre")?;
    for s in samples {
        writeln!(
            f,
            "{},{},{},{},{},{},{},{},{},{}",
            s.t,
            s.x,
            s.y,
            s.theta,
            s.u1,
            s.u2,
            s.v_tilde,
            s.theta_d,
            s.step,
            u8::from(s.manoeuvre)
        )?;
    }
    f.flush()
}

/// Arguments of `navfield bench-worlds`.
#[derive(Args)]
pub struct BenchWorldsArgs {
    /// Random worlds (seeds --seed, --seed + 1, ...).
    #[arg(long, default_value_t = 100)]
    worlds: usize,
    /// The first world's seed (each world's starts use its own seed).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Random starts per world and mode.
    #[arg(long, default_value_t = 50)]
    starts: usize,
    /// Sampled rates, Hz, as well as the continuous law (comma-separated; `--rates` alone for none).
    #[arg(long, value_delimiter = ',', num_args = 0.., default_value = "20,50")]
    rates: Vec<f64>,
    /// Time limit of each run, s.
    #[arg(long, default_value_t = 400.0)]
    t_max: f64,
    /// Plot of the share of runs arrived over time per mode (PNG), and beside it one figure
    /// per refused world (its failed checks marked) and per world and mode where a start did
    /// not arrive (the worst start's path).
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Writes each world's file to this directory as `random_<seed>.yaml` (to run one again
    /// with `navfield simulate` or `sweep`).
    #[arg(long)]
    save: Option<PathBuf>,
}

/// `navfield bench-worlds`: certify random worlds for their goals and sweep the certified ones.
pub fn bench_worlds(a: &BenchWorldsArgs) -> Result<(), Failure> {
    if let Some(r) = a.rates.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
        return Err(bad(format!("--rates: {r} is not a rate > 0")));
    }
    if !(a.t_max.is_finite() && a.t_max > 0.0) {
        return Err(bad(format!(
            "--t-max = {}: must be finite and > 0",
            a.t_max
        )));
    }
    if let Some(dir) = &a.save {
        save_worlds(dir, a.seed, a.worlds)?;
    }
    let spec = BenchSpec {
        worlds: a.worlds,
        seed: a.seed,
        starts: a.starts,
        rates: a.rates.clone(),
        options: SimOptions {
            t_max: a.t_max,
            ..SimOptions::default()
        },
    };
    let bar = ProgressBar::new(a.worlds as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} worlds {elapsed}")
            .expect("valid template"),
    );
    // On a terminal a bar; otherwise (a log file) one JSON line per world on stderr, so that a
    // long run shows its progress and what it found so far.
    let terminal = std::io::stderr().is_terminal();
    let report = crate::sim::worlds::bench_worlds(&spec, |w| {
        if terminal {
            bar.inc(1);
        } else if let Ok(line) = serde_json::to_string(w) {
            eprintln!("{line}");
        }
    });
    bar.finish_and_clear();
    print_json(&report);
    match &a.plot {
        Some(p) => plot_bench(p, &spec, &report).map_err(|e| Failure(1, e.to_string())),
        None => Ok(()),
    }
}

/// `navfield bench-worlds --save`: the world files of seeds `seed..seed + n`.
fn save_worlds(dir: &Path, seed: u64, n: usize) -> Result<(), Failure> {
    let io = |p: &Path, e: std::io::Error| Failure(1, format!("--save: {}: {e}", p.display()));
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    for s in seed..seed + n as u64 {
        let Some(file) = random_world_file(s) else {
            continue;
        };
        let yaml = serde_yaml::to_string(&file).map_err(|e| Failure(1, e.to_string()))?;
        let p = dir.join(format!("random_{s}.yaml"));
        std::fs::write(&p, yaml).map_err(|e| io(&p, e))?;
    }
    Ok(())
}

/// The figures of `navfield bench-worlds --plot`.
fn plot_bench(p: &Path, spec: &BenchSpec, report: &BenchReport) -> Result<(), plot::PlotError> {
    let series: Vec<_> = report
        .modes
        .iter()
        .map(|m| (m.mode.as_str(), &m.times_s[..], m.runs))
        .collect();
    let title = format!(
        "{} of {} random worlds certified (seeds {}-{}), {} starts each",
        report.certified,
        report.worlds,
        spec.seed,
        spec.seed + spec.worlds as u64 - 1,
        spec.starts
    );
    plot::arrival_plot(p, &title, &series, spec.options.t_max)?;
    let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("bench");
    let beside = |name: String| p.with_file_name(format!("{stem}_{name}.png"));
    let tuned = |seed| {
        let w = random_world(seed)?;
        let g = w.goal?;
        tune(&w, &g).ok().map(|t| (w, g, t))
    };
    for f in &report.failing {
        if let Some((w, g, t)) = tuned(f.seed) {
            plot::world_plot(
                &beside(format!("seed{}", f.seed)),
                &WorldFigure::tuned(&w, &t, &g),
            )?;
        }
    }
    for m in &report.missed {
        let (Some((w, g, t)), Some([x, y, th])) = (tuned(m.seed), m.worst_start) else {
            continue;
        };
        let sc = Scenario::from_tuned(w, g, t, ControllerConfig::default());
        let start = State::new(x, y, th);
        let opts = SimOptions {
            mode: m.run_mode,
            record_dt: Some(0.05),
            ..spec.options
        };
        let (_, samples) = simulate(&sc, &start, &opts);
        let fig = WorldFigure {
            runs: &[&samples],
            start: Some(&start),
            ..WorldFigure::scenario(&sc)
        };
        let mode = m.mode.replace(' ', "");
        plot::world_plot(&beside(format!("seed{}_{mode}", m.seed)), &fig)?;
    }
    Ok(())
}
