//! World files: every defect in `tests/fixtures/bad_worlds/` is refused with a message that
//! names the field (and the value, where there is one); the shipped worlds and the good
//! fixtures load; random mutations of a world never panic.

use approx::assert_abs_diff_eq;
use nalgebra::Point2;
use navfield::certificate::tune;
use navfield::critical::{critical_points, map_stays_in_model_world, Warning};
use navfield::navigation::NavigationFunction;
use navfield::world::{Setting, Tuning, World, WorldError};
use proptest::prelude::*;
use proptest::sample::{select, Index};
use proptest::test_runner::{RngAlgorithm, TestRng, TestRunner};
use std::cell::Cell;
use std::collections::BTreeSet;
use std::path::Path;
use std::sync::mpsc;
use std::time::Duration;

const BAD: &str = "tests/fixtures/bad_worlds";
const GOOD: &str = "tests/fixtures/good_worlds";

/// Which variant of [`WorldError`] a fixture must produce.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    /// `Parse`, with `line` and `column` set; the line is checked when given.
    Parse(Option<usize>),
    /// `Invalid`, with exactly this `field`.
    Invalid(&'static str),
}
use Kind::*;

/// One fixture and what refusing it must look like.
struct Case {
    file: &'static str,
    kind: Kind,
    /// Substrings of the `Display` message: the field, then the value (where there is one).
    says: &'static [&'static str],
}

const fn case(file: &'static str, kind: Kind, says: &'static [&'static str]) -> Case {
    Case { file, kind, says }
}

#[rustfmt::skip]
const CASES: &[Case] = &[
    // Syntax and schema: serde_yaml, with a position.
    case("malformed_indentation.yaml", Parse(Some(6)), &["did not find expected key"]),
    case("tab_indentation.yaml", Parse(Some(9)), &["tab character"]),
    case("unknown_top_level_field.yaml", Parse(Some(2)), &["unknown field `robot_radious`"]),
    case("unknown_obstacle_field.yaml", Parse(Some(10)), &["obstacles[0]", "unknown field `semi_axis`"]),
    case("unknown_navigation_field.yaml", Parse(Some(2)), &["navigation", "unknown field `lambda`"]),
    case("missing_boundary.yaml", Parse(Some(2)), &["missing field `boundary`"]),
    case("missing_center.yaml", Parse(Some(8)), &["obstacles[0]", "missing field `center`"]),
    case("empty.yaml", Parse(Some(1)), &["missing field `boundary`"]),
    case("list_not_mapping.yaml", Parse(Some(2)), &["invalid type: sequence", "WorldFile"]),
    case("shape_triangle.yaml", Parse(Some(8)), &["obstacles[0].shape", "unknown variant `triangle`"]),
    case("center_not_a_number.yaml", Parse(Some(9)), &["obstacles[0].center[0]", "\"one\""]),
    case("three_semi_axes.yaml", Parse(Some(10)), &["obstacles[0].semi_axes", "invalid length 3"]),
    case("start_two_components.yaml", Parse(Some(7)), &["start", "invalid length 2"]),
    case("duplicate_key.yaml", Parse(Some(2)), &["duplicate field `robot_radius`"]),
    // Values: World::from_spec.
    case("circle_without_radius.yaml", Invalid("obstacles[0].radius"), &["obstacles[0].radius", "missing", "circle"]),
    case("ellipse_without_semi_axes.yaml", Invalid("obstacles[0].semi_axes"), &["obstacles[0].semi_axes", "missing", "ellipse"]),
    case("superellipse_without_exponent.yaml", Invalid("obstacles[0].exponent"), &["obstacles[0].exponent", "missing", "superellipse"]),
    case("ellipse_with_radius.yaml", Invalid("obstacles[0].radius"), &["obstacles[0].radius", "not used by shape ellipse"]),
    case("ellipse_with_exponent.yaml", Invalid("obstacles[0].exponent"), &["obstacles[0].exponent", "not used by shape ellipse"]),
    case("nan_semi_axis.yaml", Invalid("obstacles[0].semi_axes[0]"), &["obstacles[0].semi_axes[0]", "NaN"]),
    case("negative_semi_axis.yaml", Invalid("obstacles[0].semi_axes[1]"), &["obstacles[0].semi_axes[1]", "-0.5"]),
    case("zero_radius.yaml", Invalid("obstacles[0].radius"), &["obstacles[0].radius", "0.0"]),
    case("exponent_below_two.yaml", Invalid("obstacles[0].exponent"), &["obstacles[0].exponent", "1.5", "from 2 to 100"]),
    case("boundary_odd_exponent.yaml", Invalid("boundary.exponent"), &["boundary.exponent", "3.0", "even integer"]),
    case("rotation_inf.yaml", Invalid("obstacles[0].rotation"), &["obstacles[0].rotation", "inf"]),
    case("disk_center_nan.yaml", Invalid("obstacles[0].disk_center"), &["obstacles[0].disk_center", "NaN"]),
    case("star_center_outside.yaml", Invalid("obstacles[0].star_center"), &["obstacles[0].star_center", "[1.0, 0.8]"]),
    case("negative_robot_radius.yaml", Invalid("robot_radius"), &["robot_radius", "-0.1"]),
    case("negative_inflation_margin.yaml", Invalid("inflation_margin"), &["inflation_margin", "-0.05"]),
    case("kappa_zero.yaml", Invalid("navigation.kappa"), &["navigation.kappa", "0.0"]),
    case("kappa_word.yaml", Parse(Some(2)), &["navigation.kappa", "\"often\"", "a number or `auto`"]),
    case("tuning_fixed_with_auto.yaml", Invalid("navigation.tuning"), &["navigation.tuning", "fixed", "navigation.lambda_s"]),
    case("kappa_below_one.yaml", Invalid("navigation.kappa"), &["navigation.kappa", "0.5", ">= 1"]),
    case("lambda_s_inf.yaml", Invalid("navigation.lambda_s"), &["navigation.lambda_s", "inf"]),
    case("k_w_negative.yaml", Invalid("navigation.k_w"), &["navigation.k_w", "-0.1"]),
    case("boundary_shrinks_to_nothing.yaml", Invalid("boundary.radius"), &["boundary.radius", "1.2 m", "nothing is left"]),
    // Layout: check_layout.
    case("overlapping_obstacles.yaml", Invalid("obstacles[0]"), &["obstacles[0]", "\"left\"", "overlaps obstacles[1] (right)"]),
    case("overlap_after_inflation.yaml", Invalid("obstacles[0]"), &["obstacles[0]", "\"left\"", "overlaps obstacles[1] (right) after inflation"]),
    case("obstacle_outside_boundary.yaml", Invalid("obstacles[0]"), &["obstacles[0]", "\"sticks_out\"", "outside the workspace boundary"]),
    case("model_disks_overlap.yaml", Invalid("obstacles[0].disk_radius"), &["obstacles[0].disk_radius", "2.5", "overlaps that of obstacles[1]"]),
    case("model_disk_outside_boundary_disk.yaml", Invalid("obstacles[0].disk_radius"), &["obstacles[0].disk_radius", "9.0", "boundary's model disk"]),
    // Poses: World::check_pose.
    case("start_inside_obstacle.yaml", Invalid("start"), &["start", "[2.2, 0.1, 0.0]", "inside obstacle pillar"]),
    case("start_within_robot_radius.yaml", Invalid("start"), &["start", "[3.2, 0.0, 0.0]", "inflated by 0.3 m"]),
    case("goal_outside_boundary.yaml", Invalid("goal"), &["goal", "[7.0, 0.0, 0.0]", "outside"]),
    case("goal_nan_heading.yaml", Invalid("goal[2]"), &["goal[2]", "NaN"]),
];

/// Fixtures on which `World::from_yaml` once did not return (an unbounded search in
/// `Superellipse::inflated`); now refused by the bounds on exponents and sizes.
#[rustfmt::skip]
const HANGS: &[Case] = &[
    case("huge_exponent_with_inflation.yaml", Invalid("obstacles[0].exponent"), &["obstacles[0].exponent", "5000"]),
    case("tiny_semi_axis_with_inflation.yaml", Invalid("obstacles[0].semi_axes[0]"), &["obstacles[0].semi_axes[0]", "1e-200"]),
];

/// Runs `f` on another thread: `Ok(Ok(v))`, `Ok(Err(panic message))`, or `Err(())` on timeout.
fn bounded<T: Send + 'static>(
    secs: u64,
    f: impl FnOnce() -> T + Send + std::panic::UnwindSafe + 'static,
) -> Result<Result<T, String>, ()> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(f).map_err(|p| {
            p.downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "non-string panic".into())
        });
        let _ = tx.send(r);
    });
    rx.recv_timeout(Duration::from_secs(secs)).map_err(|_| ())
}

fn yaml_files(dir: &str) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{dir}: {e}"))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "yaml" || x == "yml"))
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect()
}

/// Checks one refusal against its expectation; `Err` describes the mismatch.
fn check(c: &Case, r: Result<World, WorldError>) -> Result<(), String> {
    let e = match r {
        Ok(_) => return Err(format!("{}: loaded, expected {:?}", c.file, c.kind)),
        Err(e) => e,
    };
    let msg = e.to_string();
    match (&c.kind, &e) {
        (Parse(want_line), WorldError::Parse { line, column, .. }) => {
            if line.is_none() || column.is_none() {
                return Err(format!("{}: parse error without a position: {e:?}", c.file));
            }
            if want_line.is_some() && *line != *want_line {
                return Err(format!(
                    "{}: line {line:?}, expected {want_line:?}: {msg}",
                    c.file
                ));
            }
        }
        (Invalid(want), WorldError::Invalid { field, .. }) => {
            if field != want {
                return Err(format!(
                    "{}: field `{field}`, expected `{want}`: {msg}",
                    c.file
                ));
            }
        }
        _ => return Err(format!("{}: {e:?}, expected {:?}", c.file, c.kind)),
    }
    for s in c.says {
        if !msg.contains(s) {
            return Err(format!("{}: message {msg:?} lacks {s:?}", c.file));
        }
    }
    Ok(())
}

#[test]
fn every_bad_world_is_refused_with_a_message_naming_the_field() {
    let mut failures = Vec::new();
    for c in CASES {
        let path = Path::new(BAD).join(c.file);
        let r = bounded(30, move || World::from_file(&path));
        match r {
            Ok(Ok(r)) => {
                if let Err(m) = check(c, r) {
                    failures.push(m)
                }
            }
            Ok(Err(p)) => failures.push(format!("{}: panicked: {p}", c.file)),
            Err(()) => failures.push(format!("{}: no answer within 30 s", c.file)),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_bad_fixture_has_an_expectation() {
    let files = yaml_files(BAD);
    let listed: Vec<&str> = CASES.iter().chain(HANGS).map(|c| c.file).collect();
    let known: BTreeSet<String> = listed.iter().map(|s| s.to_string()).collect();
    assert_eq!(known.len(), listed.len(), "a fixture is listed twice");
    let unlisted: Vec<_> = files.difference(&known).collect();
    let missing: Vec<_> = known.difference(&files).collect();
    assert!(
        unlisted.is_empty(),
        "fixtures without an expectation in CASES: {unlisted:?}"
    );
    assert!(
        missing.is_empty(),
        "expectations without a fixture file: {missing:?}"
    );
}

/// Each once-hanging input is refused, in bounded time, naming the field.
#[test]
fn once_hanging_inputs_are_refused_in_time() {
    let mut failures = Vec::new();
    for c in HANGS {
        let path = Path::new(BAD).join(c.file);
        match bounded(10, move || World::from_file(&path)) {
            Ok(Ok(r)) => {
                if let Err(m) = check(c, r) {
                    failures.push(m)
                }
            }
            Ok(Err(p)) => failures.push(format!("{}: panicked: {p}", c.file)),
            Err(()) => failures.push(format!("{}: no answer within 10 s", c.file)),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn a_missing_file_is_an_io_error_naming_the_path() {
    let p = Path::new(BAD).join("no_such_world.yaml");
    match World::from_file(&p) {
        Err(e @ WorldError::Io { .. }) => {
            assert!(e.to_string().contains("no_such_world.yaml"), "{e}")
        }
        other => panic!("expected Io, got {other:?}"),
    }
}

fn load(p: &Path) -> World {
    World::from_file(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn shipped_worlds_load() {
    for (f, m) in [("case1.yaml", 1), ("case2.yaml", 2), ("room.yaml", 4)] {
        let w = load(&Path::new("config/worlds").join(f));
        assert_eq!(w.inner().len(), m, "{f}");
        assert!(w.start.is_some() && w.goal.is_some(), "{f}");
    }
}

#[test]
fn good_fixtures_load() {
    let files = yaml_files(GOOD);
    assert!(!files.is_empty());
    for f in files {
        load(&Path::new(GOOD).join(f));
    }
}

/// The room keeps what config/README.md promises of it.
#[test]
fn room_has_the_advertised_layout() {
    let w = load(Path::new("config/worlds/room.yaml"));
    assert_eq!(w.navigation.kappa, Setting::Auto);
    assert_eq!(w.navigation.lambda_s, Setting::Auto);
    assert_eq!(w.navigation.tuning, Tuning::Raise);
    assert_abs_diff_eq!(w.inflation, 0.25, epsilon = 1e-12);
    let fp = &w.footprints;
    assert_eq!(fp[0].exponent, 4.0);
    assert_eq!((fp[0].semi_axes.x, fp[0].semi_axes.y), (6.0, 4.0));
    let kinds: Vec<(f64, bool, bool)> = fp[1..]
        .iter()
        .map(|s| {
            (
                s.exponent,
                s.semi_axes.x == s.semi_axes.y,
                s.rotation.angle() != 0.0,
            )
        })
        .collect();
    assert!(kinds.contains(&(2.0, true, false)), "a circle");
    assert!(
        kinds.contains(&(2.0, false, false)),
        "an axis-aligned ellipse"
    );
    assert!(kinds.iter().any(|k| k.0 == 4.0), "a quartic");
    assert!(kinds.contains(&(2.0, false, true)), "a rotated ellipse");
    // Footprint gaps of at least 0.8 m (walls included), on finely sampled outlines.
    let n = 1500;
    let outline = |s: &navfield::obstacle::Superellipse| -> Vec<Point2<f64>> {
        (0..n)
            .map(|k| s.boundary_point(2.0 * std::f64::consts::PI * k as f64 / n as f64))
            .collect()
    };
    let outlines: Vec<_> = fp.iter().map(outline).collect();
    for i in 0..fp.len() {
        for j in (i + 1)..fp.len() {
            let gap = outlines[i]
                .iter()
                .flat_map(|p| outlines[j].iter().map(move |q| (p - q).norm()))
                .fold(f64::INFINITY, f64::min);
            assert!(gap >= 0.8, "gap between shapes {i} and {j} is {gap:.3} m");
        }
    }
}

/// The defaults config/README.md documents.
#[test]
fn defaults_are_as_documented() {
    let w = load(&Path::new(GOOD).join("minimal.yaml"));
    assert_eq!((w.nav.kappa, w.nav.lambda_s, w.nav.k_w), (2.0, 1e6, 0.1));
    assert_eq!(w.inflation, 0.0);
    assert_eq!(w.name, "world");
    assert!(w.start.is_none() && w.goal.is_none());
    let b = w.boundary();
    assert_eq!(b.name, "boundary");
    assert_eq!(b.disk_radius, 1.6 * 5.0);
    assert_eq!(b.disk_center, Point2::new(0.0, 0.0));
    assert_eq!(b.star_center, Point2::new(0.0, 0.0));
    let o = &w.inner()[0];
    assert_eq!(o.name, "obstacles[0]");
    assert_eq!(o.shape.rotation.angle(), 0.0);
    assert_abs_diff_eq!(o.disk_radius, 0.8 * 0.5, epsilon = 1e-12);
    assert_eq!(o.disk_center, Point2::new(1.0, 2.0));
    assert_eq!(o.star_center, Point2::new(1.0, 2.0));
}

/// Inflation: the least uniform semi-axis change covering the robot disk, which for an
/// eccentric ellipse is more than robot_radius + inflation_margin; ρ_i follows the inflated shape.
#[test]
fn inflation_of_eccentric_shapes_exceeds_the_robot_radius() {
    let w = load(&Path::new(GOOD).join("inflated.yaml"));
    assert_abs_diff_eq!(w.inflation, 0.3, epsilon = 1e-12);
    let circle = &w.inner()[0];
    let grow_c = circle.shape.semi_axes.x - w.footprints[1].semi_axes.x;
    assert!((0.3..0.301).contains(&grow_c), "circle grows by {grow_c}");
    let ellipse = &w.inner()[1];
    let grow_e = ellipse.shape.semi_axes.x - w.footprints[2].semi_axes.x;
    assert!(
        grow_e > 0.35,
        "a 2 x 0.5 ellipse grows by {grow_e}, more than 0.3"
    );
    assert_abs_diff_eq!(
        ellipse.shape.semi_axes.y,
        ellipse.shape.semi_axes.x - 1.5,
        epsilon = 1e-9
    );
    assert_abs_diff_eq!(
        ellipse.disk_radius,
        0.8 * ellipse.shape.semi_axes.min(),
        epsilon = 1e-12
    );
    let b = w.boundary();
    let shrink = w.footprints[0].semi_axes.x - b.shape.semi_axes.x;
    assert!(shrink >= 0.3, "boundary shrinks by {shrink}");
    assert_abs_diff_eq!(
        b.disk_radius,
        1.6 * b.shape.semi_axes.max(),
        epsilon = 1e-12
    );
}

/// Replacements that hit the validation paths rather than only the parser.
const TOKENS: &[&str] = &[
    ".nan",
    ".inf",
    "-.inf",
    "-1",
    "0",
    "1.5",
    "3",
    "1e308",
    "-0.0",
    "[]",
    "[1, 2, 3]",
    "{}",
    "~",
    "\"x\"",
    "circle",
    "ellipse",
    "triangle",
    ":",
    "- ",
    "#",
    "  ",
    "\t",
    "0.8",
    "9",
];

/// Bytes a byte edit may write: YAML's punctuation, digits, and what numbers are made of.
const BYTES: &[u8] = b" :-[],{}#.0123456789en\n\t";

/// An edit of one line of a world file.
#[derive(Debug, Clone)]
enum LineEdit {
    Remove(Index),
    /// A copy of the first line, inserted before the second.
    Duplicate(Index, Index),
    Swap(Index, Index),
    /// The line's value (after its last ':', ',' or '[', up to ',', ']', '}' or '#') replaced.
    ReplaceValue(Index, &'static str),
    /// The line's indentation set to this many spaces.
    Reindent(Index, usize),
}

/// An edit of the file's bytes.
#[derive(Debug, Clone)]
enum ByteEdit {
    Remove(Index),
    Insert(Index, u8),
    Set(Index, u8),
    InsertToken(Index, &'static str),
}

/// One to three edits of a world file, all of lines or all of bytes.
#[derive(Debug, Clone)]
enum Mutation {
    Lines(Vec<LineEdit>),
    Bytes(Vec<ByteEdit>),
}

fn line_edit() -> impl Strategy<Value = LineEdit> {
    prop_oneof![
        1 => any::<Index>().prop_map(LineEdit::Remove),
        1 => any::<(Index, Index)>().prop_map(|(i, j)| LineEdit::Duplicate(i, j)),
        1 => any::<(Index, Index)>().prop_map(|(i, j)| LineEdit::Swap(i, j)),
        4 => (any::<Index>(), select(TOKENS)).prop_map(|(i, t)| LineEdit::ReplaceValue(i, t)),
        1 => (any::<Index>(), 0..6usize).prop_map(|(i, n)| LineEdit::Reindent(i, n)),
    ]
}

fn byte_edit() -> impl Strategy<Value = ByteEdit> {
    prop_oneof![
        any::<Index>().prop_map(ByteEdit::Remove),
        any::<(Index, u8)>().prop_map(|(i, b)| ByteEdit::Insert(i, b)),
        (any::<Index>(), select(BYTES)).prop_map(|(i, b)| ByteEdit::Set(i, b)),
        (any::<Index>(), select(TOKENS)).prop_map(|(i, t)| ByteEdit::InsertToken(i, t)),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        2 => prop::collection::vec(line_edit(), 1..=3).prop_map(Mutation::Lines),
        1 => prop::collection::vec(byte_edit(), 1..=3).prop_map(Mutation::Bytes),
    ]
}

fn mutate(base: &str, m: &Mutation) -> String {
    match m {
        Mutation::Lines(edits) => {
            let mut lines: Vec<String> = base.lines().map(str::to_string).collect();
            for e in edits {
                match e {
                    LineEdit::Remove(i) => {
                        lines.remove(i.index(lines.len()));
                    }
                    LineEdit::Duplicate(i, j) => {
                        let l = lines[i.index(lines.len())].clone();
                        lines.insert(j.index(lines.len()), l);
                    }
                    LineEdit::Swap(i, j) => {
                        let (i, j) = (i.index(lines.len()), j.index(lines.len()));
                        lines.swap(i, j);
                    }
                    LineEdit::ReplaceValue(i, t) => {
                        let i = i.index(lines.len());
                        let l = &lines[i];
                        let cut = l.rfind([':', ',', '[']).map_or(0, |k| k + 1);
                        let tail = l[cut..].trim_start_matches(' ');
                        let end = tail.find([',', ']', '}', '#']).unwrap_or(tail.len());
                        let head = &l[..l.len() - tail.len()];
                        lines[i] = format!("{head}{t}{}", &tail[end..]);
                    }
                    LineEdit::Reindent(i, n) => {
                        let i = i.index(lines.len());
                        lines[i] = " ".repeat(*n) + lines[i].trim_start();
                    }
                }
                if lines.is_empty() {
                    lines.push(String::new());
                }
            }
            lines.join("\n")
        }
        Mutation::Bytes(edits) => {
            let mut bytes = base.as_bytes().to_vec();
            for e in edits {
                match e {
                    ByteEdit::Remove(i) if !bytes.is_empty() => {
                        bytes.remove(i.index(bytes.len()));
                    }
                    ByteEdit::Set(i, b) if !bytes.is_empty() => {
                        let i = i.index(bytes.len());
                        bytes[i] = *b;
                    }
                    ByteEdit::Insert(i, b) => {
                        let at = i.index(bytes.len() + 1);
                        bytes.insert(at, *b);
                    }
                    ByteEdit::InsertToken(i, t) => {
                        let at = i.index(bytes.len() + 1);
                        bytes.splice(at..at, t.bytes());
                    }
                    ByteEdit::Remove(_) | ByteEdit::Set(..) => {}
                }
            }
            String::from_utf8_lossy(&bytes).into_owned()
        }
    }
}

/// 200 mutations of Case 2's world file (a fixed seed, so every run tries the same ones), each
/// loaded in bounded time: loaded, or refused with a message; never a panic or a hang. A failing
/// mutation is shrunk to a smallest one that still fails.
#[test]
fn mutated_worlds_never_panic() {
    let base = std::fs::read_to_string("config/worlds/case2.yaml").unwrap();
    let config = ProptestConfig {
        cases: 200,
        failure_persistence: None,
        // A hang costs 30 s a try: shrink for at most a few minutes.
        max_shrink_time: 180_000,
        ..ProptestConfig::default()
    };
    let mut runner =
        TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha));
    let (ok, refused, invalid) = (Cell::new(0), Cell::new(0), Cell::new(0));
    let result = runner.run(&mutation(), |m| {
        let text = mutate(&base, &m);
        let t = text.clone();
        match bounded(30, move || World::from_yaml(&t).map(|_| ())) {
            Ok(Ok(Ok(()))) => ok.set(ok.get() + 1),
            Ok(Ok(Err(e))) => {
                refused.set(refused.get() + 1);
                if matches!(e, WorldError::Invalid { .. }) {
                    invalid.set(invalid.get() + 1);
                }
                prop_assert!(!e.to_string().is_empty(), "empty message for\n{text}");
            }
            Ok(Err(p)) => prop_assert!(false, "panicked: {p}\n{text}"),
            Err(()) => prop_assert!(false, "no answer within 30 s\n{text}"),
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let (ok, refused, invalid) = (ok.get(), refused.get(), invalid.get());
    // Both outcomes occur, so the mutations reach the validation as well as the parser.
    assert!(
        ok > 0 && invalid > 0,
        "ok {ok}, refused {refused} ({invalid} invalid)"
    );
    assert_eq!(ok + refused, 200, "every case ran once");
    eprintln!("mutations: {ok} loaded, {refused} refused ({invalid} by validation)");
}

/// The fenced YAML example in config/README.md.
fn readme_example() -> String {
    let md = std::fs::read_to_string("config/README.md").unwrap();
    let start = md
        .find("```yaml\n")
        .expect("a ```yaml block in config/README.md")
        + 8;
    let len = md[start..].find("```").expect("the block's end");
    md[start..start + len].to_string()
}

#[test]
fn readme_example_loads_and_its_goal_is_usable() {
    let w = World::from_yaml(&readme_example()).unwrap_or_else(|e| panic!("README example: {e}"));
    assert_eq!(w.inner().len(), 2);
    let g = w.goal.unwrap();
    NavigationFunction::new(&w, Point2::new(g.x, g.y)).unwrap();
}

/// What `navfield world --world config/worlds/room.yaml` reports: certified at κ 3, λ_s 1e8
/// (the first pair tried in full), the goal and one saddle per obstacle, no warnings.
#[test]
fn room_has_a_clean_navigation_function_for_its_goal() {
    let w = load(Path::new("config/worlds/room.yaml"));
    let t = tune(&w, &w.goal.unwrap()).unwrap();
    let c = &t.certificate;
    assert!(c.passed, "{c:#?}");
    assert_eq!((c.kappa, c.lambda_s, c.tried), (3.0, 1e8, 1));
    assert!(t.critical.warnings.is_empty(), "{:#?}", t.critical.warnings);
    assert_eq!(t.critical.spurious_minima(), 0);
    assert_eq!(t.critical.saddles().count(), w.inner().len());
}

/// Four obstacles need λ_s = 1e8: with the paper's 1e6 (where `auto` starts), r̂ leaves the
/// model world, which the search sees on the grid alone.
#[test]
fn a_too_small_lambda_s_is_reported_as_an_invalid_star_to_sphere_map() {
    let mut w = load(Path::new("config/worlds/room.yaml"));
    let g = w.goal.unwrap();
    let check = |w: &World| {
        let nf = NavigationFunction::new(w, Point2::new(g.x, g.y)).unwrap();
        (
            map_stays_in_model_world(w, &nf),
            critical_points(w, &nf, g.z).warnings,
        )
    };
    w.nav.kappa = 3.0;
    w.nav.lambda_s = 1e8;
    assert_eq!(check(&w), (true, vec![]));
    w.nav.lambda_s = 1e6;
    let (stays, warnings) = check(&w);
    assert!(!stays);
    assert!(
        warnings.iter().any(
            |m| matches!(m, Warning::MapLeavesModelWorld { lambda_s, .. } if *lambda_s == 1e6)
        ),
        "{warnings:?}"
    );
}

#[test]
fn a_continuous_run_where_the_law_is_not_smooth_stops_at_the_step_budget() {
    use navfield::certificate::{tune, CheckName};
    use navfield::simulate::{simulate, Scenario, SimOptions, MAX_ADAPTIVE_STEPS};
    // Random world 9 (six obstacles) at κ 3, λ_s 1e16, which passed every check before
    // `surface_value` refused it (V_n 0.10 on the surface next to the goal): from this start
    // near the goal the robot creeps next to the set H, where the √g of eq 43 makes the law's
    // Jacobian unbounded; both integrators' steps fall to microseconds (11 M steps in 20 s
    // before the budget). The run is made with that V_n, uncertified, on purpose.
    let w = navfield::sim::worlds::random_world(9).unwrap();
    let goal = w.goal.unwrap();
    let t = tune(&w, &goal).unwrap();
    let failed: Vec<_> = t
        .certificate
        .checks
        .iter()
        .filter(|c| c.decisive && !c.passed)
        .map(|c| c.name)
        .collect();
    assert_eq!(
        failed,
        [CheckName::SurfaceValue],
        "{}",
        t.certificate.summary()
    );
    assert_eq!((t.certificate.kappa, t.certificate.lambda_s), (3.0, 1e16));
    let sc = Scenario::from_tuned(w, goal, t, Default::default());
    let start = navfield::State::new(2.5465, -0.0711, 0.0289);
    let (r, _) = simulate(&sc, &start, &SimOptions::default());
    assert_eq!(r.steps, MAX_ADAPTIVE_STEPS, "{r:?}");
    assert!(!r.reached && !r.collided && r.t_end < 400.0, "{r:?}");
}

#[test]
fn a_field_slow_to_flow_is_refused_though_nowhere_flat_and_the_search_finds_a_faster_one() {
    use navfield::certificate::{CheckName, FLATNESS_BOUND, FLOW_TIME_BOUND};
    use navfield::simulate::{simulate, Scenario, SimOptions};
    // Random world 71 of `bench-worlds --seed 1`: at κ 2, λ_s 1e6 ‖∇V_n‖ >= 1.2e-3 away from
    // the critical points (the flatness bound is 1e-3), yet the gradient flow takes up to
    // about 700 s, and the continuous law left 22 of 50 starts short of the goal in 400 s.
    let mut w = navfield::sim::worlds::random_world(71).unwrap();
    let goal = w.goal.unwrap();
    let start = navfield::State::new(-2.803038408054353, -1.1742798929498113, -2.5081661066838477);
    w.navigation.tuning = Tuning::Fixed;
    (w.nav.kappa, w.nav.lambda_s) = (2.0, 1e6);
    let fixed = tune(&w, &goal).unwrap();
    let c = &fixed.certificate;
    let named = |n: CheckName| c.checks.iter().find(|k| k.name == n).unwrap().clone();
    let (flat, flow) = (named(CheckName::Flatness), named(CheckName::FlowTime));
    assert!(flat.passed && flat.figure >= FLATNESS_BOUND, "{flat:?}");
    assert!(!flow.passed && flow.figure > FLOW_TIME_BOUND, "{flow:?}");
    assert_eq!(
        c.failure().map(|f| f.name),
        Some(CheckName::FlowTime),
        "{}",
        c.summary()
    );
    let slow = Scenario::from_tuned(w.clone(), goal, fixed, Default::default());
    let (r, _) = simulate(&slow, &start, &SimOptions::default());
    assert!(!r.reached, "{r:?}");
    // The search goes on to κ 3, where the flow is fast enough, and from that start the
    // law arrives.
    w.navigation.tuning = Tuning::Raise;
    let raised = tune(&w, &goal).unwrap().certified().unwrap();
    let c = &raised.certificate;
    assert_eq!((c.kappa, c.lambda_s), (3.0, 1e6), "{}", c.summary());
    let flow = c
        .checks
        .iter()
        .find(|k| k.name == CheckName::FlowTime)
        .unwrap();
    assert!(flow.passed && flow.figure <= FLOW_TIME_BOUND, "{flow:?}");
    let fast = Scenario::from_tuned(w, goal, raised, Default::default());
    let (r, _) = simulate(&fast, &start, &SimOptions::default());
    assert!(r.reached && !r.collided, "{r:?}");
}
