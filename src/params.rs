//! Named parameters, each defined once.
//!
//! A [`Param`] gives a parameter's name, its rule, whether it is read-only, its description,
//! and how it reads and writes the plain struct it configures; the default is that struct's
//! `Default`. The offline controller file, the nodes' parameter files, their ROS 2 parameter
//! declarations and descriptors, and run-time changes all go through these definitions, so a
//! new parameter is one definition (and its documentation).

use serde::de::DeserializeOwned;
use serde::Serialize;
use std::fmt;
use std::sync::Arc;

/// A parameter's value, as a parameter file or a ROS 2 parameter holds it.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A boolean.
    Bool(bool),
    /// An integer; taken where a double is declared ([`Param::coerce`]).
    Integer(i64),
    /// A floating-point number.
    Double(f64),
    /// A string, also the serde name of a unit-variant enum ([`enum_name`]).
    Text(String),
    /// An array of floating-point numbers, e.g. a pose `[x, y, yaw]`.
    Doubles(Vec<f64>),
}

impl Value {
    /// The type's name, as errors give it: `bool`, `integer`, `double`, `string`,
    /// `double array`.
    pub fn type_name(&self) -> &'static str {
        match self {
            Value::Bool(_) => "bool",
            Value::Integer(_) => "integer",
            Value::Double(_) => "double",
            Value::Text(_) => "string",
            Value::Doubles(_) => "double array",
        }
    }
}

impl fmt::Display for Value {
    /// As a person writes it: `2`, `true`, `'odom'`, `[1, 2, 0.5]`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Bool(b) => write!(f, "{b}"),
            Value::Integer(i) => write!(f, "{i}"),
            Value::Double(d) => write!(f, "{d}"),
            Value::Text(s) => write!(f, "'{s}'"),
            Value::Doubles(a) => {
                let items: Vec<String> = a.iter().map(f64::to_string).collect();
                write!(f, "[{}]", items.join(", "))
            }
        }
    }
}

/// What a value must be, in words, when it breaks a [`Rule`] ("must be finite and > 0").
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct RuleBroken(pub String);

impl From<&str> for RuleBroken {
    fn from(s: &str) -> Self {
        RuleBroken(s.to_string())
    }
}

/// What a value must be beyond its type.
#[derive(Debug, Clone, Copy)]
pub enum Rule {
    /// Any value of the type.
    Any,
    /// A finite number > 0.
    Positive,
    /// A finite number >= 0 (0 is often "off").
    NonNegative,
    /// A number in `(low, high]`.
    AboveUpTo(f64, f64),
    /// A number in `[low, high]`.
    Within(f64, f64),
    /// One of these names.
    OneOf(&'static [&'static str]),
    /// A check of its own, naming the problem (e.g. a frame id, a pose).
    Check(fn(&Value) -> Result<(), RuleBroken>),
}

impl Rule {
    /// Whether `v` keeps the rule; the error says what it must be.
    pub fn check(&self, v: &Value) -> Result<(), RuleBroken> {
        let x = match v {
            Value::Double(x) => Some(*x),
            Value::Integer(i) => Some(*i as f64),
            _ => None,
        };
        let number = |ok: fn(f64) -> bool, what: &str| match x {
            Some(x) if x.is_finite() && ok(x) => Ok(()),
            _ => Err(RuleBroken::from(what)),
        };
        match *self {
            Rule::Any => Ok(()),
            Rule::Positive => number(|x| x > 0.0, "must be finite and > 0"),
            Rule::NonNegative => number(|x| x >= 0.0, "must be finite and >= 0"),
            Rule::AboveUpTo(lo, hi) => match x {
                Some(x) if x > lo && x <= hi => Ok(()),
                _ => Err(RuleBroken(format!("must be in ({lo}, {hi}]"))),
            },
            Rule::Within(lo, hi) => match x {
                Some(x) if x >= lo && x <= hi => Ok(()),
                _ => Err(RuleBroken(format!("must be in [{lo}, {hi}]"))),
            },
            Rule::OneOf(names) => match v {
                Value::Text(s) if names.contains(&s.as_str()) => Ok(()),
                _ => Err(RuleBroken(format!("must be one of {}", names.join(", ")))),
            },
            Rule::Check(f) => f(v),
        }
    }

    /// The rule in words, for a descriptor's constraints ("" for [`Rule::Any`]).
    pub fn describe(&self) -> String {
        match *self {
            Rule::Any => String::new(),
            Rule::Positive => "finite, > 0".into(),
            Rule::NonNegative => "finite, >= 0".into(),
            Rule::AboveUpTo(lo, hi) => format!("in ({lo}, {hi}]"),
            Rule::Within(lo, hi) => format!("in [{lo}, {hi}]"),
            Rule::OneOf(names) => format!("one of {}", names.join(", ")),
            Rule::Check(_) => "see the description".into(),
        }
    }

    /// The closed numeric range a ROS 2 descriptor can state, where the rule has one (the
    /// open low end of [`Rule::AboveUpTo`] is stated as closed).
    pub fn range(&self) -> Option<(f64, f64)> {
        match *self {
            Rule::Within(lo, hi) | Rule::AboveUpTo(lo, hi) => Some((lo, hi)),
            _ => None,
        }
    }
}

/// Parameters that were renamed: (old, new).
pub const RENAMED: &[(&str, &str)] = &[("world_frame", "global_frame")];

/// The error for a name no parameter has: [`ParamError::Renamed`] for an old name, else
/// [`ParamError::Unknown`] listing the `known` names.
pub fn unknown(name: &str, known: String) -> ParamError {
    match RENAMED.iter().find(|(old, _)| *old == name) {
        Some(&(_, now)) => ParamError::Renamed {
            name: name.into(),
            now,
        },
        None => ParamError::Unknown {
            name: name.into(),
            known,
        },
    }
}

/// Why a value was not taken.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ParamError {
    /// No parameter has that name.
    #[error("unknown parameter '{name}' (known: {known})")]
    Unknown {
        /// The name asked for.
        name: String,
        /// Every known name, comma-separated.
        known: String,
    },
    /// The value is not of the parameter's type.
    #[error("parameter {name} = {value}: expected {expected}, got {got}")]
    Type {
        /// The parameter's name.
        name: String,
        /// The value offered, after [`Param::coerce`].
        value: Value,
        /// The parameter's type name ([`Value::type_name`]).
        expected: &'static str,
        /// The value's type name.
        got: &'static str,
    },
    /// The value breaks the parameter's [`Rule`], or does not fit its field (e.g. a negative
    /// integer for a `u32`).
    #[error("parameter {name} = {value}: {rule}")]
    Rule {
        /// The parameter's name, or its key in the controller file where
        /// [`ControllerConfig::validate`](crate::control::ControllerConfig::validate) names it.
        name: String,
        /// The value offered, after [`Param::coerce`].
        value: Value,
        /// What the value must be, in words.
        rule: String,
    },
    /// A ROS 2 value no parameter here can hold (a byte or string array, not set).
    #[error("parameter {name} = {value}: expected {expected}, got {got}")]
    Unrepresentable {
        /// The parameter's name.
        name: String,
        /// The value as ROS 2 shows it.
        value: String,
        /// The parameter's type name.
        expected: &'static str,
        /// The value's ROS 2 type name.
        got: &'static str,
    },
    /// A parameter that has a new name.
    #[error("parameter '{name}' is now called '{now}'")]
    Renamed {
        /// The old name.
        name: String,
        /// The new one.
        now: &'static str,
    },
    /// A run-time change of a read-only parameter.
    #[error("parameter {name} is read-only: restart the node to change it")]
    ReadOnly {
        /// The parameter's name.
        name: String,
    },
}

impl ParamError {
    /// The parameter the error is about.
    pub fn name(&self) -> &str {
        match self {
            ParamError::Unknown { name, .. }
            | ParamError::Renamed { name, .. }
            | ParamError::Type { name, .. }
            | ParamError::Rule { name, .. }
            | ParamError::Unrepresentable { name, .. }
            | ParamError::ReadOnly { name } => name,
        }
    }
}

/// A Rust type a parameter can hold.
pub trait ParamType: Sized {
    /// The [`Value`] variant's type name, for errors.
    const TYPE: &'static str;
    /// The value as the [`Value`] variant of [`TYPE`](Self::TYPE).
    fn to_value(&self) -> Value;
    /// The Rust value of `v`; `None` if `v` is another variant or out of the type's range.
    fn from_value(v: &Value) -> Option<Self>;
}

impl ParamType for f64 {
    const TYPE: &'static str = "double";
    fn to_value(&self) -> Value {
        Value::Double(*self)
    }
    fn from_value(v: &Value) -> Option<Self> {
        match v {
            Value::Double(x) => Some(*x),
            _ => None,
        }
    }
}

impl ParamType for u32 {
    const TYPE: &'static str = "integer";
    fn to_value(&self) -> Value {
        Value::Integer(*self as i64)
    }
    fn from_value(v: &Value) -> Option<Self> {
        match v {
            Value::Integer(i) => u32::try_from(*i).ok(),
            _ => None,
        }
    }
}

impl ParamType for bool {
    const TYPE: &'static str = "bool";
    fn to_value(&self) -> Value {
        Value::Bool(*self)
    }
    fn from_value(v: &Value) -> Option<Self> {
        match v {
            Value::Bool(b) => Some(*b),
            _ => None,
        }
    }
}

impl ParamType for String {
    const TYPE: &'static str = "string";
    fn to_value(&self) -> Value {
        Value::Text(self.clone())
    }
    fn from_value(v: &Value) -> Option<Self> {
        match v {
            Value::Text(s) => Some(s.clone()),
            _ => None,
        }
    }
}

impl ParamType for Vec<f64> {
    const TYPE: &'static str = "double array";
    fn to_value(&self) -> Value {
        Value::Doubles(self.clone())
    }
    fn from_value(v: &Value) -> Option<Self> {
        match v {
            Value::Doubles(a) => Some(a.clone()),
            _ => None,
        }
    }
}

/// A unit-variant enum's name as serde writes it (`snake_case` in this crate).
pub fn enum_name<E: Serialize>(e: &E) -> String {
    match serde_yaml::to_value(e) {
        Ok(serde_yaml::Value::String(s)) => s,
        _ => String::new(),
    }
}

/// The unit-variant enum of that name, as serde reads it.
pub fn enum_from_name<E: DeserializeOwned>(name: &str) -> Option<E> {
    serde_yaml::from_value(serde_yaml::Value::String(name.to_string())).ok()
}

/// Implements [`ParamType`] for unit-variant enums through their serde names.
macro_rules! enum_param_type {
    ($($t:ty),*) => {$(
        impl $crate::params::ParamType for $t {
            const TYPE: &'static str = "string";
            fn to_value(&self) -> $crate::params::Value {
                $crate::params::Value::Text($crate::params::enum_name(self))
            }
            fn from_value(v: &$crate::params::Value) -> Option<Self> {
                match v {
                    $crate::params::Value::Text(s) => $crate::params::enum_from_name(s),
                    _ => None,
                }
            }
        }
    )*};
}
pub(crate) use enum_param_type;

type Getter<T> = Arc<dyn Fn(&T) -> Value + Send + Sync>;
type Setter<T> = Arc<dyn Fn(&mut T, &Value) -> Option<()> + Send + Sync>;

/// One parameter of the struct `T`.
pub struct Param<T> {
    /// The name of the ROS 2 parameter, and the name errors give.
    pub name: &'static str,
    /// Where a nested file (the offline controller file) holds it, e.g. `control.alpha`.
    pub key: &'static str,
    /// One line for the ROS 2 descriptor: what the parameter is, with its unit.
    pub description: &'static str,
    /// Taken once, at start-up; changes at run time are refused.
    pub read_only: bool,
    /// Only in files (the offline controller file), not a node's ROS 2 parameter.
    pub file_only: bool,
    /// What a value must be beyond its type.
    pub rule: Rule,
    type_name: &'static str,
    get: Getter<T>,
    set: Setter<T>,
}

impl<T> Clone for Param<T> {
    fn clone(&self) -> Self {
        Param {
            get: self.get.clone(),
            set: self.set.clone(),
            ..*self
        }
    }
}

impl<T> fmt::Debug for Param<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Param")
            .field("name", &self.name)
            .field("read_only", &self.read_only)
            .field("rule", &self.rule)
            .finish()
    }
}

impl<T: 'static> Param<T> {
    /// A parameter held by the field that `field` reaches (a `&mut` into `T`).
    pub fn new<V: ParamType + 'static>(
        name: &'static str,
        rule: Rule,
        read_only: bool,
        description: &'static str,
        get: fn(&T) -> &V,
        field: fn(&mut T) -> &mut V,
    ) -> Self {
        Param {
            name,
            key: name,
            description,
            read_only,
            file_only: false,
            rule,
            type_name: V::TYPE,
            get: Arc::new(move |t| get(t).to_value()),
            set: Arc::new(move |t, v| {
                *field(t) = V::from_value(v)?;
                Some(())
            }),
        }
    }

    /// The same parameter on a struct `U` that holds a `T`.
    pub fn lift<U: 'static>(self, get: fn(&U) -> &T, field: fn(&mut U) -> &mut T) -> Param<U> {
        let (g, s) = (self.get, self.set);
        Param {
            name: self.name,
            key: self.key,
            description: self.description,
            read_only: self.read_only,
            file_only: self.file_only,
            rule: self.rule,
            type_name: self.type_name,
            get: Arc::new(move |u| g(get(u))),
            set: Arc::new(move |u, v| s(field(u), v)),
        }
    }

    /// The same parameter, held at `key` in a nested file.
    pub fn at(self, key: &'static str) -> Self {
        Param { key, ..self }
    }

    /// The same parameter, in files only.
    pub fn file_only(self) -> Self {
        Param {
            file_only: true,
            ..self
        }
    }

    /// The value in `t`.
    pub fn get(&self, t: &T) -> Value {
        (self.get)(t)
    }

    /// The type's name ([`ParamType::TYPE`]).
    pub fn type_name(&self) -> &'static str {
        self.type_name
    }

    /// `v` as this parameter's type where it converts without loss (an integer where a
    /// double is declared), else `v` itself.
    pub fn coerce(&self, v: &Value) -> Value {
        match v {
            Value::Integer(i) if self.type_name == f64::TYPE => Value::Double(*i as f64),
            other => other.clone(),
        }
    }

    /// Checks `v` (coerced) against the type and the rule; returns the value to take.
    pub fn check(&self, v: &Value) -> Result<Value, ParamError> {
        let v = self.coerce(v);
        if v.type_name() != self.type_name {
            return Err(ParamError::Type {
                name: self.name.into(),
                value: v.clone(),
                expected: self.type_name,
                got: v.type_name(),
            });
        }
        match self.rule.check(&v) {
            Ok(()) => Ok(v),
            Err(RuleBroken(rule)) => Err(ParamError::Rule {
                name: self.name.into(),
                value: v,
                rule,
            }),
        }
    }

    /// Checks `v` and writes it into `t`.
    pub fn set(&self, t: &mut T, v: &Value) -> Result<(), ParamError> {
        let v = self.check(v)?;
        (self.set)(t, &v).ok_or_else(|| ParamError::Rule {
            name: self.name.into(),
            value: v.clone(),
            rule: "not a valid value".into(),
        })
    }
}

/// A struct configured by named parameters.
pub trait Parameters: Default + Sized + 'static {
    /// Every parameter, each once.
    fn params() -> Vec<Param<Self>>;

    /// Checks every value of `self` against its rule.
    fn check_all(&self) -> Result<(), ParamError> {
        Self::params()
            .iter()
            .try_for_each(|p| p.check(&p.get(self)).map(|_| ()))
    }

    /// Sets the parameter `name` to `v` (checked).
    fn set_named(&mut self, name: &str, v: &Value) -> Result<(), ParamError> {
        let params = Self::params();
        let p = params.iter().find(|p| p.name == name).ok_or_else(|| {
            unknown(
                name,
                params.iter().map(|p| p.name).collect::<Vec<_>>().join(", "),
            )
        })?;
        p.set(self, v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Default, PartialEq)]
    struct Inner {
        gain: f64,
    }

    #[derive(Debug, Default, PartialEq)]
    struct Outer {
        inner: Inner,
        name: String,
    }

    impl Parameters for Outer {
        fn params() -> Vec<Param<Self>> {
            vec![
                Param::new(
                    "gain",
                    Rule::Positive,
                    false,
                    "a gain",
                    |i: &Inner| &i.gain,
                    |i| &mut i.gain,
                )
                .lift(|o: &Outer| &o.inner, |o| &mut o.inner),
                Param::new(
                    "name",
                    Rule::OneOf(&["a", "b"]),
                    true,
                    "a name",
                    |o: &Outer| &o.name,
                    |o| &mut o.name,
                ),
            ]
        }
    }

    #[test]
    fn set_checks_type_and_rule_and_names_the_parameter() {
        let mut o = Outer::default();
        o.set_named("gain", &Value::Double(2.0)).unwrap();
        assert_eq!(o.inner.gain, 2.0);
        let e = o.set_named("gain", &Value::Double(-1.0)).unwrap_err();
        assert!(matches!(&e, ParamError::Rule { name, .. } if name == "gain"));
        assert_eq!(e.to_string(), "parameter gain = -1: must be finite and > 0");
        let e = o.set_named("gain", &Value::Text("x".into())).unwrap_err();
        assert!(matches!(
            e,
            ParamError::Type {
                expected: "double",
                got: "string",
                ..
            }
        ));
        let e = o.set_named("gian", &Value::Double(1.0)).unwrap_err();
        assert!(matches!(e, ParamError::Unknown { .. }));
        assert!(e.to_string().contains("known: gain, name"), "{e}");
        assert!(o.set_named("name", &Value::Text("c".into())).is_err());
        o.set_named("name", &Value::Text("b".into())).unwrap();
        assert_eq!(o.name, "b");
        assert_eq!(o.inner.gain, 2.0);
    }
}
