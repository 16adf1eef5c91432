//! ROS 2 parameters: declarations with checks, and parameter files (`node: ros__parameters:`).

use super::RosError;
use crate::params::{Param, ParamError, Parameters, Value};
use crate::sim::base::RobotProfile;
use ros2_client::parameters::{NumericRange, ParameterDescriptor};
use ros2_client::{NodeOptions, ParameterValue};
use serde_yaml::Value as Yaml;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};

type Check = Arc<dyn Fn(&Value) -> Result<Value, ParamError> + Send + Sync>;

/// One declared parameter, from its [`Param`](crate::params::Param) definition.
#[derive(Clone)]
pub struct ParamSpec {
    /// The parameter's name.
    pub name: &'static str,
    /// Its default, declared at start-up unless a file or `-p` gives another.
    pub default: ParameterValue,
    /// What it sets, with its unit.
    pub description: &'static str,
    /// The rule in words ("finite, > 0"; "" for any value of the type).
    pub constraints: String,
    /// Read only once, at start-up; `ros2 param set` is refused.
    pub read_only: bool,
    /// The closed range a descriptor states ([`Rule::range`](crate::params::Rule::range)).
    pub range: Option<(f64, f64)>,
    check: Check,
}

impl ParamSpec {
    /// What `describe_parameters` (`ros2 param describe`, rqt_reconfigure) shows for it.
    pub fn descriptor(&self) -> ParameterDescriptor {
        let range = match (self.range, &self.default) {
            (None, _) => NumericRange::NotSpecified,
            (Some((lo, hi)), ParameterValue::Integer(_)) => NumericRange::IntegerRange {
                from_value: lo.ceil() as i64,
                to_value: hi.floor() as i64,
                step: 0,
            },
            (Some((lo, hi)), _) => NumericRange::FloatingPointRange {
                from_value: lo,
                to_value: hi,
                step: 0.0,
            },
        };
        ParameterDescriptor {
            name: self.name.into(),
            param_type: self.default.to_parameter_type(),
            description: self.description.into(),
            additional_constraints: self.constraints.clone(),
            read_only: self.read_only,
            dynamic_typing: false,
            range,
        }
    }
}

/// A node's parameters at start-up: `T`'s defaults, then the robot profile's values of the
/// parameters `T` has (`--robot`), then the parameter file's sections for the node `fqn`,
/// then `--world` (as `world_file`), then the `-p` overrides, each value checked by its
/// definition. Also returns the values given (for `use_sim_time`).
pub fn node_values<T: Parameters>(
    args: &super::NodeArgs,
    fqn: &str,
) -> Result<(T, Vec<(String, ParameterValue)>), RosError> {
    let specs = specs_of::<T>();
    let mut values = match &args.robot {
        Some(p) => robot_values(p, &specs)?,
        None => Vec::new(),
    };
    for p in &args.params_files {
        for (name, v) in load_file(p, fqn, &specs)? {
            values.retain(|(n, _)| *n != name);
            values.push((name, v));
        }
    }
    if let Some(w) = &args.world {
        values.retain(|(n, _)| n != "world_file");
        values.push((
            "world_file".into(),
            ParameterValue::String(w.display().to_string()),
        ));
    }
    apply_overrides(&mut values, &args.overrides, &specs)?;
    let mut t = T::default();
    apply(&mut t, &values)?;
    Ok((t, values))
}

/// The values of a robot profile (`config/robots/*.yaml`) for the parameters among `specs`.
fn robot_values(
    path: &Path,
    specs: &[ParamSpec],
) -> Result<Vec<(String, ParameterValue)>, RosError> {
    let profile = RobotProfile::from_file(path).map_err(|e| RosError::ParamsFile(e.to_string()))?;
    let has = |name: &str| specs.iter().any(|s| s.name == name);
    let mut values: Vec<_> = RobotProfile::params()
        .into_iter()
        .filter(|p| has(p.name))
        .map(|p| (p.name.to_string(), to_ros(&p.get(&profile))))
        .collect();
    // The navigator's own view of the base: how long it responds, how far its odometry errs.
    let limits = profile.limits();
    for (name, v) in [
        ("base_response_time", limits.base_response_time),
        ("pose_margin", limits.pose_margin),
    ] {
        if has(name) {
            values.push((name.into(), ParameterValue::Double(v)));
        }
    }
    Ok(values)
}

/// Whether the values given set `use_sim_time`.
pub fn use_sim_time(values: &[(String, ParameterValue)]) -> bool {
    values.iter().any(|(n, v)| n == "use_sim_time" && v.bool())
}

/// Changes of a running node's parameters, each checked already: (name, value).
pub type Changes = mpsc::Receiver<(String, ParameterValue)>;

/// Node options with every parameter of `T` declared at its value in `values` (with its
/// descriptor) and the parameter services on. Every value, also a declared one, is checked by
/// its definition and then by `also` (for rules over several values); once `started` is set,
/// read-only parameters and `use_sim_time` are refused, and accepted changes arrive on the
/// returned channel.
pub fn node_options<T: Parameters>(
    values: &T,
    started: &Arc<AtomicBool>,
    also: impl Fn(&str, &ParameterValue) -> Result<(), ParamError> + Send + Sync + 'static,
) -> (NodeOptions, Changes) {
    let specs = specs_of::<T>();
    let (tx, rx) = mpsc::channel();
    let (started_v, started_a) = (started.clone(), started.clone());
    let options = NodeOptions::new()
        .enable_rosout(true)
        .start_parameter_services(true);
    // ros2-client takes the reasons as strings.
    let options = declare_all(options, values)
        .parameter_validator(Box::new(move |name, value| {
            let started = started_v.load(Ordering::SeqCst);
            if name == "use_sim_time" {
                return match started {
                    true => {
                        Err("use_sim_time is read-only here: set it in the parameter file".into())
                    }
                    false => Ok(()),
                };
            }
            let check = || {
                let spec = spec(&specs, name)?;
                if spec.read_only && started {
                    return Err(ParamError::ReadOnly { name: name.into() });
                }
                also(name, &validate(spec, value)?)
            };
            check().map_err(|e| e.to_string())
        }))
        .parameter_set_action(Box::new(move |name, value| {
            if started_a.load(Ordering::SeqCst) {
                // The node's loop may be gone at shutdown; nothing to do then.
                let _ = tx.send((name.to_string(), value.clone()));
            }
            Ok(())
        }));
    (options, rx)
}

/// `options` with every ROS 2 parameter of `T` declared at its value in `values`, each with
/// its descriptor.
pub fn declare_all<T: Parameters>(mut options: NodeOptions, values: &T) -> NodeOptions {
    for p in T::params().into_iter().filter(|p| !p.file_only) {
        let value = to_ros(&p.get(values));
        let spec = spec_of(p);
        options = options.declare_parameter_with_descriptor(spec.name, value, spec.descriptor());
    }
    options
}

impl std::fmt::Debug for ParamSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ParamSpec")
            .field("name", &self.name)
            .field("default", &self.default)
            .field("read_only", &self.read_only)
            .finish()
    }
}

/// The ROS 2 parameters of a node configured by `T`, defaults from `T::default()`.
pub fn specs_of<T: Parameters>() -> Vec<ParamSpec> {
    T::params()
        .into_iter()
        .filter(|p| !p.file_only)
        .map(spec_of)
        .collect()
}

fn spec_of<T: Parameters>(p: Param<T>) -> ParamSpec {
    ParamSpec {
        name: p.name,
        default: to_ros(&p.get(&T::default())),
        description: p.description,
        constraints: p.rule.describe(),
        read_only: p.read_only,
        range: p.rule.range(),
        check: Arc::new(move |v| p.check(v)),
    }
}

/// A ROS 2 parameter value as a [`Value`], where a navfield parameter can hold it.
pub fn from_ros(v: &ParameterValue) -> Option<Value> {
    Some(match v {
        ParameterValue::Boolean(b) => Value::Bool(*b),
        ParameterValue::Integer(i) => Value::Integer(*i),
        ParameterValue::Double(d) => Value::Double(*d),
        ParameterValue::String(s) => Value::Text(s.clone()),
        ParameterValue::DoubleArray(a) => Value::Doubles(a.clone()),
        ParameterValue::IntegerArray(a) => Value::Doubles(a.iter().map(|i| *i as f64).collect()),
        // An empty YAML list has no element type.
        ParameterValue::StringArray(a) if a.is_empty() => Value::Doubles(vec![]),
        ParameterValue::BooleanArray(a) if a.is_empty() => Value::Doubles(vec![]),
        _ => return None,
    })
}

/// A [`Value`] as a ROS 2 parameter value.
pub fn to_ros(v: &Value) -> ParameterValue {
    match v {
        Value::Bool(b) => ParameterValue::Boolean(*b),
        Value::Integer(i) => ParameterValue::Integer(*i),
        Value::Double(d) => ParameterValue::Double(*d),
        Value::Text(s) => ParameterValue::String(s.clone()),
        Value::Doubles(a) => ParameterValue::DoubleArray(a.clone()),
    }
}

fn type_name(v: &ParameterValue) -> &'static str {
    match v {
        ParameterValue::NotSet => "not set",
        ParameterValue::Boolean(_) => "bool",
        ParameterValue::Integer(_) => "integer",
        ParameterValue::Double(_) => "double",
        ParameterValue::String(_) => "string",
        ParameterValue::ByteArray(_) => "byte array",
        ParameterValue::BooleanArray(_) => "bool array",
        ParameterValue::IntegerArray(_) => "integer array",
        ParameterValue::DoubleArray(_) => "double array",
        ParameterValue::StringArray(_) => "string array",
    }
}

/// Coerces `v` to the type of `spec` (an integer where a double is declared is fine) and checks it.
pub fn validate(spec: &ParamSpec, v: &ParameterValue) -> Result<ParameterValue, ParamError> {
    let value = from_ros(v).ok_or_else(|| ParamError::Unrepresentable {
        name: spec.name.into(),
        value: format!("{v:?}"),
        expected: type_name(&spec.default),
        got: type_name(v),
    })?;
    (spec.check)(&value).map(|v| to_ros(&v))
}

/// A parameter value as a person writes it.
pub fn show(v: &ParameterValue) -> String {
    match from_ros(v) {
        Some(v) => v.to_string(),
        None => format!("{v:?}"),
    }
}

/// Sets the parameters `values` (from a file, `-p`, or `ros2 param set`, checked already) in `t`.
pub fn apply<T: Parameters>(
    t: &mut T,
    values: &[(String, ParameterValue)],
) -> Result<(), ParamError> {
    for (name, v) in values {
        if name == "use_sim_time" {
            continue;
        }
        let value = from_ros(v).ok_or_else(|| ParamError::Unrepresentable {
            name: name.clone(),
            value: format!("{v:?}"),
            expected: "a navfield parameter type",
            got: type_name(v),
        })?;
        t.set_named(name, &value)?;
    }
    Ok(())
}

/// The spec of `name`, or [`ParamError::Unknown`] listing every known name.
pub fn spec<'a>(specs: &'a [ParamSpec], name: &str) -> Result<&'a ParamSpec, ParamError> {
    specs
        .iter()
        .find(|s| s.name == name)
        .ok_or_else(|| crate::params::unknown(name, known(specs)))
}

/// `use_sim_time`, which every node has and no definition declares: a bool.
fn sim_time_value(v: &Yaml, text: impl ToString) -> Result<ParameterValue, RosError> {
    match v {
        Yaml::Bool(b) => Ok(ParameterValue::Boolean(*b)),
        _ => Err(RosError::setting(
            "parameter use_sim_time",
            text,
            "expected bool",
        )),
    }
}

/// Whether a parameter-file section named `key` applies to the node `fqn` (e.g. `/robot1/navigator`).
fn section_applies(key: &str, fqn: &str) -> bool {
    let base = fqn.rsplit('/').next().unwrap_or(fqn);
    let key = key.trim();
    key == "/**"
        || key == fqn
        || key.trim_start_matches('/') == fqn.trim_start_matches('/')
        || key == base
        || key == format!("/**/{base}")
}

fn to_param(name: &str, v: &Yaml) -> Result<ParameterValue, RosError> {
    Ok(match v {
        Yaml::Bool(b) => ParameterValue::Boolean(*b),
        Yaml::Number(n) if n.is_i64() => ParameterValue::Integer(n.as_i64().unwrap_or_default()),
        Yaml::Number(n) => ParameterValue::Double(n.as_f64().unwrap_or(f64::NAN)),
        Yaml::String(s) => ParameterValue::String(s.clone()),
        Yaml::Sequence(items) => {
            if items.iter().all(|i| matches!(i, Yaml::Bool(_))) && !items.is_empty() {
                ParameterValue::BooleanArray(items.iter().filter_map(Yaml::as_bool).collect())
            } else if items.iter().all(|i| i.as_i64().is_some()) && !items.is_empty() {
                ParameterValue::IntegerArray(items.iter().filter_map(Yaml::as_i64).collect())
            } else if items.iter().all(|i| i.as_f64().is_some()) {
                ParameterValue::DoubleArray(items.iter().filter_map(Yaml::as_f64).collect())
            } else if items.iter().all(|i| i.as_str().is_some()) {
                ParameterValue::StringArray(
                    items
                        .iter()
                        .filter_map(|i| i.as_str().map(String::from))
                        .collect(),
                )
            } else {
                return Err(RosError::setting(
                    format!("parameter {name}"),
                    format!("{items:?}"),
                    "a list must hold values of one type",
                ));
            }
        }
        other => {
            return Err(RosError::setting(
                format!("parameter {name}"),
                format!("{other:?}"),
                "unsupported value",
            ))
        }
    })
}

fn flatten(prefix: &str, v: &Yaml, out: &mut Vec<(String, Yaml)>) {
    match v {
        Yaml::Mapping(m) => {
            for (k, v) in m {
                let k = match k {
                    Yaml::String(s) => s.clone(),
                    other => format!("{other:?}"),
                };
                let name = if prefix.is_empty() {
                    k
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&name, v, out);
            }
        }
        _ => out.push((prefix.to_string(), v.clone())),
    }
}

/// The values a parameter file gives the node `fqn`, checked against `specs`; wildcard
/// sections (`/**`) first, then the node's own, later ones overriding earlier ones.
pub fn load_file(
    path: &Path,
    fqn: &str,
    specs: &[ParamSpec],
) -> Result<Vec<(String, ParameterValue)>, RosError> {
    let text = std::fs::read_to_string(path).map_err(|source| RosError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_file(&text, fqn, specs).map_err(|e| RosError::File {
        path: path.to_path_buf(),
        source: Box::new(e),
    })
}

/// As [`load_file`], from text.
pub fn parse_file(
    text: &str,
    fqn: &str,
    specs: &[ParamSpec],
) -> Result<Vec<(String, ParameterValue)>, RosError> {
    let not_one = |what: String| RosError::ParamsFile(what);
    let doc: Yaml = serde_yaml::from_str(text).map_err(|e| not_one(e.to_string()))?;
    let Yaml::Mapping(top) = doc else {
        return Err(not_one(
            "expected a mapping of node names to `ros__parameters`".into(),
        ));
    };
    let mut sections: Vec<(bool, &Yaml)> = Vec::new();
    for (k, v) in &top {
        let key = k
            .as_str()
            .ok_or_else(|| not_one(format!("node name {k:?} is not a string")))?;
        if !section_applies(key, fqn) {
            continue;
        }
        let Yaml::Mapping(m) = v else {
            return Err(not_one(format!("{key}: expected `ros__parameters:`")));
        };
        for (kk, _) in m {
            if kk.as_str() != Some("ros__parameters") {
                return Err(not_one(format!(
                    "{key}: unknown key {kk:?}, expected `ros__parameters`"
                )));
            }
        }
        if let Some(p) = m.get("ros__parameters") {
            sections.push((key.contains("**"), p));
        }
    }
    sections.sort_by_key(|(wild, _)| !*wild);
    let mut out: Vec<(String, ParameterValue)> = Vec::new();
    for (_, p) in sections {
        let mut flat = Vec::new();
        flatten("", p, &mut flat);
        for (name, v) in flat {
            if name == "use_sim_time" {
                out.push((name, sim_time_value(&v, format!("{v:?}"))?));
                continue;
            }
            let pv = validate(spec(specs, &name)?, &to_param(&name, &v)?)?;
            out.retain(|(n, _)| *n != name);
            out.push((name, pv));
        }
    }
    Ok(out)
}

fn known(specs: &[ParamSpec]) -> String {
    let mut v: Vec<&str> = specs.iter().map(|s| s.name).collect();
    v.push("use_sim_time");
    v.join(", ")
}

/// Puts `overrides` over the values from a file (as `-p name:=value` would), each checked
/// against its spec like a file's value.
pub fn apply_overrides(
    values: &mut Vec<(String, ParameterValue)>,
    overrides: &[(String, ParameterValue)],
    specs: &[ParamSpec],
) -> Result<(), ParamError> {
    for (name, v) in overrides {
        if name == "use_sim_time" {
            values.retain(|(n, _)| n != name);
            values.push((name.clone(), v.clone()));
            continue;
        }
        let v = validate(spec(specs, name)?, v)?;
        values.retain(|(n, _)| n != name);
        values.push((name.clone(), v));
    }
    Ok(())
}

/// What the ROS 2 command line's `--ros-args` sections give a node, as rcl reads them.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct RosArgs {
    /// `-p name:=value` in order; each value is YAML, as rcl reads it.
    pub params: Vec<(String, String)>,
    /// `--params-file FILE`, in order: a later file's values win (launch_ros passes one per
    /// parameter dictionary).
    pub params_files: Vec<PathBuf>,
    /// `-r __ns:=/ns`.
    pub namespace: Option<String>,
    /// `-r __node:=name`.
    pub node_name: Option<String>,
    /// `-r [node:]from:=to` for topics, services and actions, in order.
    pub remaps: Vec<super::names::Remap>,
    /// `--log-level LEVEL` (logger `None`) and `--log-level NAME:=LEVEL`.
    pub log_levels: Vec<(Option<String>, log::LevelFilter)>,
}

/// A ROS 2 log level word (`debug`, `info`, `warn`, `error`, `fatal`, `unset`; any case) as a
/// filter; `fatal` is `error`, `unset` is `info`.
fn log_level(word: &str) -> Option<log::LevelFilter> {
    use log::LevelFilter as L;
    Some(match word.to_ascii_lowercase().as_str() {
        "debug" => L::Debug,
        "info" | "unset" => L::Info,
        "warn" | "warning" => L::Warn,
        "error" | "fatal" => L::Error,
        _ => return None,
    })
}

/// Splits a command line into its own words and the words of its `--ros-args` sections, each
/// running to a `--` or to the end (rcl's rule; there may be several).
pub fn split_ros_args<S: AsRef<str>>(args: &[S]) -> (Vec<String>, Vec<String>) {
    let (mut own, mut ros, mut inside) = (Vec::new(), Vec::new(), false);
    for a in args.iter().map(|a| a.as_ref().to_string()) {
        match (inside, a.as_str()) {
            (false, "--ros-args") => inside = true,
            (true, "--") => inside = false,
            (true, "--ros-args") => {}
            (true, _) => ros.push(a),
            (false, _) => own.push(a),
        }
    }
    (own, ros)
}

impl RosArgs {
    /// Parses the words of the `--ros-args` sections: `-p`/`--param NAME:=VALUE`,
    /// `--params-file FILE`, `-r`/`--remap` `__ns:=NS`, `__node:=NAME` and `[node:]from:=to`,
    /// `--log-level [NAME:=]LEVEL`; anything else is refused by name.
    pub fn parse(words: &[String]) -> Result<Self, RosError> {
        let refuse = |word: String, reason: &str| RosError::Argument {
            word,
            reason: reason.into(),
        };
        let mut r = RosArgs::default();
        let mut it = words.iter();
        while let Some(w) = it.next() {
            let mut value = |what: &str| {
                it.next()
                    .cloned()
                    .ok_or_else(|| refuse(w.clone(), &format!("expected {what} after it")))
            };
            match w.as_str() {
                "-p" | "--param" => {
                    let a = value("NAME:=VALUE")?;
                    let (n, v) = a
                        .split_once(":=")
                        .ok_or_else(|| refuse(format!("{w} {a}"), "expected NAME:=VALUE"))?;
                    r.params.push((n.to_string(), v.to_string()));
                }
                "--params-file" => r.params_files.push(PathBuf::from(value("FILE")?)),
                "-r" | "--remap" => {
                    let a = value("FROM:=TO")?;
                    match a.split_once(":=") {
                        Some(("__ns", ns)) => r.namespace = Some(ns.to_string()),
                        Some(("__node" | "__name", n)) => r.node_name = Some(n.to_string()),
                        _ => r.remaps.push(
                            super::names::Remap::parse(&a)
                                .map_err(|e| refuse(format!("{w} {a}"), &e))?,
                        ),
                    }
                }
                "--log-level" => {
                    let a = value("LEVEL or NAME:=LEVEL")?;
                    let (name, level) = match a.split_once(":=") {
                        Some((n, l)) => (Some(n.to_string()), l),
                        None => (None, a.as_str()),
                    };
                    let level = log_level(level).ok_or_else(|| {
                        refuse(
                            format!("{w} {a}"),
                            "expected a level: debug, info, warn, error or fatal",
                        )
                    })?;
                    r.log_levels.push((name, level));
                }
                other => {
                    return Err(refuse(
                        other.into(),
                        "not supported (supported: -p NAME:=VALUE, --params-file FILE, \
                         -r __ns:=NAMESPACE, -r __node:=NAME, -r FROM:=TO, \
                         --log-level [NAME:=]LEVEL)",
                    ))
                }
            }
        }
        Ok(r)
    }

    /// The log filter for `env_logger` these `--log-level`s make of `base` (the default
    /// filter): `LEVEL` sets navfield's own messages, `NAME:=LEVEL` those of `rustdds` and
    /// `ros2_client` for a middleware logger (`rcl*`, `rmw*`, `rustdds`, `ros2_client`), else
    /// navfield's (a node's logger is named after the node). `None` without `--log-level`.
    pub fn log_filter(&self, base: &str) -> Option<String> {
        if self.log_levels.is_empty() {
            return None;
        }
        let mut parts: Vec<String> = base.split(',').map(String::from).collect();
        for (name, level) in &self.log_levels {
            let l = level.to_string().to_ascii_lowercase();
            let middleware = name.as_deref().is_some_and(|n| {
                n.starts_with("rcl") || n.starts_with("rmw") || n == "rustdds" || n == "ros2_client"
            });
            if middleware {
                parts.retain(|p| !p.starts_with("rustdds=") && !p.starts_with("ros2_client="));
                parts.push(format!("rustdds={l}"));
                parts.push(format!("ros2_client={l}"));
            } else {
                parts.retain(|p| p.contains('=') && !p.starts_with("navfield="));
                parts.insert(0, l.clone());
                parts.push(format!("navfield={l}"));
            }
        }
        Some(parts.join(","))
    }

    /// The `-p` values, checked against `specs` like a parameter file's.
    pub fn overrides(
        &self,
        specs: &[ParamSpec],
    ) -> Result<Vec<(String, ParameterValue)>, RosError> {
        let mut out = Vec::new();
        for (name, text) in &self.params {
            let v: Yaml = serde_yaml::from_str(text).map_err(|e| RosError::Argument {
                word: format!("-p {name}:={text}"),
                reason: format!("not a YAML value: {e}"),
            })?;
            if name == "use_sim_time" {
                out.push((name.clone(), sim_time_value(&v, text)?));
                continue;
            }
            out.push((
                name.clone(),
                validate(spec(specs, name)?, &to_param(name, &v)?)?,
            ));
        }
        Ok(out)
    }
}

/// The value of `name` after the file: the file's, else the default.
pub fn value_of(
    specs: &[ParamSpec],
    file: &[(String, ParameterValue)],
    name: &str,
) -> ParameterValue {
    file.iter()
        .find(|(n, _)| n == name)
        .map(|(_, v)| v.clone())
        .or_else(|| {
            specs
                .iter()
                .find(|s| s.name == name)
                .map(|s| s.default.clone())
        })
        .unwrap_or(ParameterValue::NotSet)
}

/// Reading typed values out of a parameter value.
pub trait ParamExt {
    /// A double (an integer converted), else NaN.
    fn f64(&self) -> f64;
    /// True only for a boolean true.
    fn bool(&self) -> bool;
    /// A string, else empty.
    fn string(&self) -> String;
    /// A double or integer array, else empty.
    fn f64s(&self) -> Vec<f64>;
}

impl ParamExt for ParameterValue {
    fn f64(&self) -> f64 {
        match self {
            ParameterValue::Double(d) => *d,
            ParameterValue::Integer(i) => *i as f64,
            _ => f64::NAN,
        }
    }
    fn bool(&self) -> bool {
        matches!(self, ParameterValue::Boolean(true))
    }
    fn string(&self) -> String {
        match self {
            ParameterValue::String(s) => s.clone(),
            _ => String::new(),
        }
    }
    fn f64s(&self) -> Vec<f64> {
        match self {
            ParameterValue::DoubleArray(a) => a.clone(),
            ParameterValue::IntegerArray(a) => a.iter().map(|i| *i as f64).collect(),
            _ => Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn specs() -> Vec<ParamSpec> {
        specs_of::<crate::control::navigator::NavigatorParams>()
    }

    #[test]
    fn sections_apply_by_wildcard_and_name_and_later_wins() {
        let text = "navigator:\n  ros__parameters:\n    alpha: 3\n/**:\n  ros__parameters:\n    alpha: 2.0\n    global_frame: map\nother:\n  ros__parameters:\n    nonsense: 1\n";
        let v = parse_file(text, "/robot1/navigator", &specs()).unwrap();
        assert_eq!(value_of(&specs(), &v, "alpha"), ParameterValue::Double(3.0));
        assert_eq!(
            value_of(&specs(), &v, "global_frame"),
            ParameterValue::String("map".into())
        );
    }

    #[test]
    fn a_robot_profile_gives_the_navigator_its_limits_response_time_and_pose_margin() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/robots/fast_amr.yaml");
        let v = robot_values(&path, &specs()).unwrap();
        let get = |name: &str| {
            v.iter()
                .find(|(n, _)| n == name)
                .map(|(_, v)| v.clone())
                .unwrap_or_else(|| panic!("{name} not set by the profile: {v:?}"))
        };
        assert_eq!(get("max_linear_accel"), ParameterValue::Double(1.0));
        let near = |name: &str, want: f64| match get(name) {
            ParameterValue::Double(x) => assert!((x - want).abs() < 1e-12, "{name} = {x}"),
            other => panic!("{name} = {other:?}"),
        };
        // Latency 0.05 s + lag 0.1 s; 3 σ of the 5 mm position noise.
        near("base_response_time", 0.15);
        near("pose_margin", 0.015);
        // The simulated robot's own keys are not the navigator's.
        assert!(v.iter().all(|(n, _)| n != "odom_noise_xy"), "{v:?}");
    }

    #[test]
    fn descriptors_come_from_the_definitions() {
        let d = specs()
            .iter()
            .find(|s| s.name == "control_rate")
            .unwrap()
            .descriptor();
        assert_eq!(d.description, "control loop rate, Hz");
        assert_eq!(d.additional_constraints, "finite, > 0");
        assert!(d.read_only);
        assert_eq!(d.range, NumericRange::NotSpecified);
        let of = |name: &str| {
            let p = crate::control::ControllerConfig::params()
                .into_iter()
                .find(|p| p.name == name)
                .unwrap();
            spec_of(p).descriptor()
        };
        assert_eq!(
            of("max_halvings").range,
            NumericRange::IntegerRange {
                from_value: 0,
                to_value: 60,
                step: 0
            }
        );
        assert_eq!(
            of("stall_scale").range,
            NumericRange::FloatingPointRange {
                from_value: 0.0,
                to_value: 1.0,
                step: 0.0
            }
        );
        assert_eq!(of("stall_scale").additional_constraints, "in (0, 1]");
    }

    #[test]
    fn errors_name_the_parameter_and_value() {
        let parse = |text: &str| parse_file(text, "/navigator", &specs()).unwrap_err();
        let e = parse("/**:\n  ros__parameters:\n    alpha: -1.0\n");
        assert!(
            matches!(&e, RosError::Parameter(ParamError::Rule { name, value: Value::Double(v), .. }) if name == "alpha" && *v == -1.0),
            "{e}"
        );
        assert_eq!(
            e.to_string(),
            "parameter alpha = -1: must be finite and > 0"
        );
        let e = parse("/**:\n  ros__parameters:\n    alpah: 1.0\n");
        assert!(
            matches!(&e, RosError::Parameter(ParamError::Unknown { name, known }) if name == "alpah" && known.contains("alpha")),
            "{e}"
        );
        let e = parse("/**:\n  ros__parameters:\n    alpha: fast\n");
        assert!(
            matches!(
                &e,
                RosError::Parameter(ParamError::Type {
                    expected: "double",
                    got: "string",
                    ..
                })
            ),
            "{e}"
        );
        let e = parse("/**:\n  params:\n    alpha: 1\n");
        assert!(
            matches!(&e, RosError::ParamsFile(m) if m.contains("ros__parameters")),
            "{e}"
        );
        assert!(matches!(parse("- 1\n"), RosError::ParamsFile(_)));
        let e = parse("/**:\n  ros__parameters:\n    use_sim_time: 1\n");
        assert!(
            matches!(&e, RosError::Setting { name, rule, .. } if name == "parameter use_sim_time" && rule == "expected bool"),
            "{e}"
        );
    }

    #[test]
    fn the_command_lines_launch_ros_writes_are_taken() {
        // What launch_ros 0.28 (Kilted) passes for Node(name=..., namespace=..., parameters=
        // [file, dict], remappings=[...], ros_arguments=['--log-level', 'debug']).
        let argv = [
            "navfield",
            "navigator",
            "--ros-args",
            "--log-level",
            "debug",
            "--ros-args",
            "-r",
            "__node:=nav",
            "-r",
            "__ns:=/robot1",
            "--params-file",
            "/share/navigator.yaml",
            "--params-file",
            "/tmp/launch_params_a1b2",
            "-r",
            "cmd_vel:=cmd_vel_nav",
            "-r",
            "/tf:=tf",
            "--",
            "--world",
            "w.yaml",
            "--ros-args",
            "-p",
            "k_l:=0.5",
            "--log-level",
            "rcl:=warn",
        ];
        let (own, ros) = split_ros_args(&argv);
        assert_eq!(own, ["navfield", "navigator", "--world", "w.yaml"]);
        let r = RosArgs::parse(&ros).unwrap();
        assert_eq!(r.namespace.as_deref(), Some("/robot1"));
        assert_eq!(r.node_name.as_deref(), Some("nav"));
        assert_eq!(
            r.params_files,
            [
                PathBuf::from("/share/navigator.yaml"),
                PathBuf::from("/tmp/launch_params_a1b2")
            ]
        );
        let rules: Vec<_> = r
            .remaps
            .iter()
            .map(|m| (m.from.as_str(), m.to.as_str()))
            .collect();
        assert_eq!(rules, [("cmd_vel", "cmd_vel_nav"), ("/tf", "tf")]);
        assert_eq!(r.params, [("k_l".to_string(), "0.5".to_string())]);
        let f = r.log_filter(crate::ros::DEFAULT_LOG_FILTER).unwrap();
        assert!(f.starts_with("debug,"), "{f}");
        assert!(
            f.contains("navfield=debug") && f.ends_with("rustdds=warn,ros2_client=warn"),
            "{f}"
        );
        assert!(RosArgs::default().log_filter("info").is_none());
    }

    #[test]
    fn ros_args_give_parameters_namespace_and_node_name() {
        let w = |s: &str| s.split(' ').map(String::from).collect::<Vec<_>>();
        let r = RosArgs::parse(&w(
            "-p alpha:=2 --param global_frame:=map -r __ns:=/robot1 --remap __node:=nav --params-file f.yaml -p use_sim_time:=true",
        ))
        .unwrap();
        assert_eq!(r.namespace.as_deref(), Some("/robot1"));
        assert_eq!(r.node_name.as_deref(), Some("nav"));
        assert_eq!(r.params_files, [PathBuf::from("f.yaml")]);
        assert_eq!(
            r.overrides(&specs()).unwrap(),
            vec![
                ("alpha".to_string(), ParameterValue::Double(2.0)),
                (
                    "global_frame".to_string(),
                    ParameterValue::String("map".into())
                ),
                ("use_sim_time".to_string(), ParameterValue::Boolean(true)),
            ]
        );
        // Refused by name and value.
        let overrides = |args: &str| {
            RosArgs::parse(&w(args))
                .unwrap()
                .overrides(&specs())
                .unwrap_err()
        };
        let e = overrides("-p alpha:=-1");
        assert!(
            matches!(&e, RosError::Parameter(ParamError::Rule { name, .. }) if name == "alpha"),
            "{e}"
        );
        let e = overrides("-p alpha:=abc");
        assert!(
            matches!(
                &e,
                RosError::Parameter(ParamError::Type {
                    expected: "double",
                    ..
                })
            ),
            "{e}"
        );
        let e = overrides("-p gamma:=1");
        assert!(
            matches!(&e, RosError::Parameter(ParamError::Unknown { name, .. }) if name == "gamma"),
            "{e}"
        );
        // A renamed parameter says what it is called now.
        let e = overrides("-p world_frame:=map");
        assert_eq!(
            e.to_string(),
            "parameter 'world_frame' is now called 'global_frame'"
        );
        let e = overrides("-p use_sim_time:=1");
        assert!(
            matches!(&e, RosError::Setting { name, value, .. } if name == "parameter use_sim_time" && value == "1"),
            "{e}"
        );
        for (args, word, reason) in [
            ("-p alpha", "-p alpha", "NAME:=VALUE"),
            ("-p", "-p", "expected NAME:=VALUE after it"),
            ("-r cmd_vel", "-r cmd_vel", "expected FROM:=TO"),
            ("-r cmd_vel:=a//b", "-r cmd_vel:=a//b", "not a ROS name"),
            ("--log-level loud", "--log-level loud", "expected a level"),
            ("--enclave /x", "--enclave", "not supported"),
        ] {
            let e = RosArgs::parse(&w(args)).unwrap_err();
            assert!(
                matches!(&e, RosError::Argument { word: x, reason: r } if x == word && r.contains(reason)),
                "{args}: {e}"
            );
        }
    }
}
