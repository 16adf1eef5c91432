//! ROS 2 parameters: declarations with checks, and parameter files (`node: ros__parameters:`).

use ros2_client::ParameterValue;
use serde_yaml::Value;
use std::path::{Path, PathBuf};

/// One declared parameter.
#[derive(Debug, Clone)]
pub struct ParamSpec {
    pub name: &'static str,
    pub default: ParameterValue,
    pub description: &'static str,
    /// Read only once, at start-up; `ros2 param set` is refused.
    pub read_only: bool,
    /// Range check beyond the type; `Err` names the problem.
    pub check: fn(&ParameterValue) -> Result<(), String>,
}

/// Any value of the declared type.
pub fn any(_: &ParameterValue) -> Result<(), String> {
    Ok(())
}

/// A finite double > 0.
pub fn positive(v: &ParameterValue) -> Result<(), String> {
    match v {
        ParameterValue::Double(x) if x.is_finite() && *x > 0.0 => Ok(()),
        _ => Err("must be a finite number > 0".into()),
    }
}

/// A finite double >= 0.
pub fn non_negative(v: &ParameterValue) -> Result<(), String> {
    match v {
        ParameterValue::Double(x) if x.is_finite() && *x >= 0.0 => Ok(()),
        _ => Err("must be a finite number >= 0".into()),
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
pub fn validate(spec: &ParamSpec, v: &ParameterValue) -> Result<ParameterValue, String> {
    let v = match (&spec.default, v) {
        (ParameterValue::Double(_), ParameterValue::Integer(i)) => {
            ParameterValue::Double(*i as f64)
        }
        (ParameterValue::DoubleArray(_), ParameterValue::IntegerArray(a)) => {
            ParameterValue::DoubleArray(a.iter().map(|i| *i as f64).collect())
        }
        (d, v) if std::mem::discriminant(d) == std::mem::discriminant(v) => v.clone(),
        // An empty YAML list parses as an empty double array; accept it for any array type.
        (ParameterValue::StringArray(_), ParameterValue::DoubleArray(a)) if a.is_empty() => {
            ParameterValue::StringArray(vec![])
        }
        (d, v) => {
            return Err(format!(
                "parameter {} = {v:?}: expected {}, got {}",
                spec.name,
                type_name(d),
                type_name(v)
            ))
        }
    };
    (spec.check)(&v).map_err(|e| format!("parameter {} = {}: {e}", spec.name, show(&v)))?;
    Ok(v)
}

/// A parameter value as a person writes it.
pub fn show(v: &ParameterValue) -> String {
    match v {
        ParameterValue::Boolean(b) => b.to_string(),
        ParameterValue::Integer(i) => i.to_string(),
        ParameterValue::Double(d) => d.to_string(),
        ParameterValue::String(s) => format!("'{s}'"),
        ParameterValue::DoubleArray(a) => format!("{a:?}"),
        ParameterValue::IntegerArray(a) => format!("{a:?}"),
        ParameterValue::BooleanArray(a) => format!("{a:?}"),
        ParameterValue::StringArray(a) => format!("{a:?}"),
        other => format!("{other:?}"),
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

fn to_param(name: &str, v: &Value) -> Result<ParameterValue, String> {
    Ok(match v {
        Value::Bool(b) => ParameterValue::Boolean(*b),
        Value::Number(n) if n.is_i64() => ParameterValue::Integer(n.as_i64().unwrap_or_default()),
        Value::Number(n) => ParameterValue::Double(n.as_f64().unwrap_or(f64::NAN)),
        Value::String(s) => ParameterValue::String(s.clone()),
        Value::Sequence(items) => {
            if items.iter().all(|i| matches!(i, Value::Bool(_))) && !items.is_empty() {
                ParameterValue::BooleanArray(items.iter().filter_map(Value::as_bool).collect())
            } else if items.iter().all(|i| i.as_i64().is_some()) && !items.is_empty() {
                ParameterValue::IntegerArray(items.iter().filter_map(Value::as_i64).collect())
            } else if items.iter().all(|i| i.as_f64().is_some()) {
                ParameterValue::DoubleArray(items.iter().filter_map(Value::as_f64).collect())
            } else if items.iter().all(|i| i.as_str().is_some()) {
                ParameterValue::StringArray(
                    items
                        .iter()
                        .filter_map(|i| i.as_str().map(String::from))
                        .collect(),
                )
            } else {
                return Err(format!(
                    "parameter {name}: a list must hold values of one type"
                ));
            }
        }
        other => return Err(format!("parameter {name}: unsupported value {other:?}")),
    })
}

fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, Value)>) {
    match v {
        Value::Mapping(m) => {
            for (k, v) in m {
                let k = match k {
                    Value::String(s) => s.clone(),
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
) -> Result<Vec<(String, ParameterValue)>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read parameter file {}: {e}", path.display()))?;
    parse_file(&text, fqn, specs).map_err(|e| format!("{}: {e}", path.display()))
}

/// As [`load_file`], from text.
pub fn parse_file(
    text: &str,
    fqn: &str,
    specs: &[ParamSpec],
) -> Result<Vec<(String, ParameterValue)>, String> {
    let doc: Value = serde_yaml::from_str(text).map_err(|e| e.to_string())?;
    let Value::Mapping(top) = doc else {
        return Err("expected a mapping of node names to `ros__parameters`".into());
    };
    let mut sections: Vec<(bool, &Value)> = Vec::new();
    for (k, v) in &top {
        let key = k
            .as_str()
            .ok_or_else(|| format!("node name {k:?} is not a string"))?;
        if !section_applies(key, fqn) {
            continue;
        }
        let Value::Mapping(m) = v else {
            return Err(format!("{key}: expected `ros__parameters:`"));
        };
        for (kk, _) in m {
            if kk.as_str() != Some("ros__parameters") {
                return Err(format!(
                    "{key}: unknown key {kk:?}, expected `ros__parameters`"
                ));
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
                match v {
                    Value::Bool(b) => out.push((name, ParameterValue::Boolean(b))),
                    other => {
                        return Err(format!("parameter use_sim_time = {other:?}: expected bool"))
                    }
                }
                continue;
            }
            let spec = specs
                .iter()
                .find(|s| s.name == name)
                .ok_or_else(|| format!("unknown parameter '{name}' (known: {})", known(specs)))?;
            let pv = validate(spec, &to_param(&name, &v)?)?;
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
) -> Result<(), String> {
    for (name, v) in overrides {
        if name == "use_sim_time" {
            values.retain(|(n, _)| n != name);
            values.push((name.clone(), v.clone()));
            continue;
        }
        let spec = specs
            .iter()
            .find(|s| s.name == name)
            .ok_or_else(|| format!("unknown parameter '{name}' (known: {})", known(specs)))?;
        let v = validate(spec, v)?;
        values.retain(|(n, _)| n != name);
        values.push((name.clone(), v));
    }
    Ok(())
}

/// What the ROS 2 command line's `--ros-args` section gives a node.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct RosArgs {
    /// `-p name:=value` in order; each value is YAML, as rcl reads it.
    pub params: Vec<(String, String)>,
    pub params_file: Option<PathBuf>,
    /// `-r __ns:=/ns`.
    pub namespace: Option<String>,
    /// `-r __node:=name`.
    pub node_name: Option<String>,
}

impl RosArgs {
    /// Parses the words after `--ros-args`: `-p`/`--param NAME:=VALUE`, `--params-file FILE`,
    /// `-r`/`--remap __ns:=NS` and `__node:=NAME`; anything else is refused by name.
    pub fn parse(words: &[String]) -> Result<Self, String> {
        let mut r = RosArgs::default();
        let mut it = words.iter();
        while let Some(w) = it.next() {
            let mut value = |what: &str| {
                it.next()
                    .cloned()
                    .ok_or_else(|| format!("--ros-args {w}: expected {what} after it"))
            };
            match w.as_str() {
                "-p" | "--param" => {
                    let a = value("NAME:=VALUE")?;
                    let (n, v) = a
                        .split_once(":=")
                        .ok_or_else(|| format!("--ros-args {w} {a}: expected NAME:=VALUE"))?;
                    r.params.push((n.to_string(), v.to_string()));
                }
                "--params-file" => {
                    if r.params_file.is_some() {
                        return Err("--ros-args: only one --params-file is supported".into());
                    }
                    r.params_file = Some(PathBuf::from(value("FILE")?));
                }
                "-r" | "--remap" => {
                    let a = value("FROM:=TO")?;
                    match a.split_once(":=") {
                        Some(("__ns", ns)) => r.namespace = Some(ns.to_string()),
                        Some(("__node" | "__name", n)) => r.node_name = Some(n.to_string()),
                        _ => {
                            return Err(format!(
                                "--ros-args {w} {a}: only __ns:=NAMESPACE and __node:=NAME are supported \
                                 (topic names are fixed; use --namespace for a robot's topics)"
                            ))
                        }
                    }
                }
                other => {
                    return Err(format!(
                        "--ros-args {other}: not supported (supported: -p NAME:=VALUE, \
                         --params-file FILE, -r __ns:=NAMESPACE, -r __node:=NAME)"
                    ))
                }
            }
        }
        Ok(r)
    }

    /// The `-p` values, checked against `specs` like a parameter file's.
    pub fn overrides(&self, specs: &[ParamSpec]) -> Result<Vec<(String, ParameterValue)>, String> {
        let mut out = Vec::new();
        for (name, text) in &self.params {
            let v: Value = serde_yaml::from_str(text)
                .map_err(|e| format!("-p {name}:={text}: not a YAML value: {e}"))?;
            if name == "use_sim_time" {
                match v {
                    Value::Bool(b) => out.push((name.clone(), ParameterValue::Boolean(b))),
                    _ => return Err(format!("parameter use_sim_time = {text}: expected bool")),
                }
                continue;
            }
            let spec = specs
                .iter()
                .find(|s| s.name == name)
                .ok_or_else(|| format!("unknown parameter '{name}' (known: {})", known(specs)))?;
            out.push((name.clone(), validate(spec, &to_param(name, &v)?)?));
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
    fn f64(&self) -> f64;
    fn bool(&self) -> bool;
    fn string(&self) -> String;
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
        vec![
            ParamSpec {
                name: "alpha",
                default: ParameterValue::Double(10.0),
                description: "",
                read_only: false,
                check: positive,
            },
            ParamSpec {
                name: "world_frame",
                default: ParameterValue::String("odom".into()),
                description: "",
                read_only: true,
                check: any,
            },
        ]
    }

    #[test]
    fn sections_apply_by_wildcard_and_name_and_later_wins() {
        let text = "navigator:\n  ros__parameters:\n    alpha: 3\n/**:\n  ros__parameters:\n    alpha: 2.0\n    world_frame: map\nother:\n  ros__parameters:\n    nonsense: 1\n";
        let v = parse_file(text, "/robot1/navigator", &specs()).unwrap();
        assert_eq!(value_of(&specs(), &v, "alpha"), ParameterValue::Double(3.0));
        assert_eq!(
            value_of(&specs(), &v, "world_frame"),
            ParameterValue::String("map".into())
        );
    }

    #[test]
    fn errors_name_the_parameter_and_value() {
        let e = parse_file(
            "/**:\n  ros__parameters:\n    alpha: -1.0\n",
            "/navigator",
            &specs(),
        )
        .unwrap_err();
        assert!(e.contains("alpha = -1"), "{e}");
        let e = parse_file(
            "/**:\n  ros__parameters:\n    alpah: 1.0\n",
            "/navigator",
            &specs(),
        )
        .unwrap_err();
        assert!(e.contains("unknown parameter 'alpah'"), "{e}");
        let e = parse_file(
            "/**:\n  ros__parameters:\n    alpha: fast\n",
            "/navigator",
            &specs(),
        )
        .unwrap_err();
        assert!(e.contains("expected double, got string"), "{e}");
        let e = parse_file("/**:\n  params:\n    alpha: 1\n", "/navigator", &specs()).unwrap_err();
        assert!(e.contains("ros__parameters"), "{e}");
        assert!(parse_file("- 1\n", "/navigator", &specs()).is_err());
    }

    #[test]
    fn ros_args_give_parameters_namespace_and_node_name() {
        let w = |s: &str| s.split(' ').map(String::from).collect::<Vec<_>>();
        let r = RosArgs::parse(&w(
            "-p alpha:=2 --param world_frame:=map -r __ns:=/robot1 --remap __node:=nav --params-file f.yaml -p use_sim_time:=true",
        ))
        .unwrap();
        assert_eq!(r.namespace.as_deref(), Some("/robot1"));
        assert_eq!(r.node_name.as_deref(), Some("nav"));
        assert_eq!(r.params_file, Some(PathBuf::from("f.yaml")));
        assert_eq!(
            r.overrides(&specs()).unwrap(),
            vec![
                ("alpha".to_string(), ParameterValue::Double(2.0)),
                (
                    "world_frame".to_string(),
                    ParameterValue::String("map".into())
                ),
                ("use_sim_time".to_string(), ParameterValue::Boolean(true)),
            ]
        );
        // Refused by name and value.
        for (args, needle) in [
            ("-p alpha:=-1", "alpha = -1"),
            ("-p alpha:=abc", "expected double"),
            ("-p beta:=1", "unknown parameter 'beta'"),
            ("-p use_sim_time:=1", "use_sim_time = 1"),
        ] {
            let e = RosArgs::parse(&w(args))
                .unwrap()
                .overrides(&specs())
                .unwrap_err();
            assert!(e.contains(needle), "{args}: {e}");
        }
        for (args, needle) in [
            ("-p alpha", "NAME:=VALUE"),
            ("-p", "expected NAME:=VALUE after it"),
            ("-r cmd_vel:=x", "only __ns"),
            ("--log-level debug", "--log-level: not supported"),
            ("--params-file a --params-file b", "only one --params-file"),
        ] {
            let e = RosArgs::parse(&w(args)).unwrap_err();
            assert!(e.contains(needle), "{args}: {e}");
        }
    }
}
