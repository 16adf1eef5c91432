//! The controller's configuration: the control law, the saddle-escape supervisor and the
//! sampled controller, each parameter defined once ([`ControllerConfig::params`]) for the
//! offline controller file (`--params`) and the navigator's ROS 2 parameters alike.

use crate::control::escape::EscapeParams;
use crate::control::law::{ControlParams, Saturation};
use crate::control::limits::Limits;
use crate::control::sampled::{SampledDesign, SampledParams};
use crate::params::{enum_param_type, Param, ParamError, Parameters, Rule};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

enum_param_type!(Saturation, SampledDesign);

/// A controller parameter file; every field has the paper's default.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// The law of eqs 42-43 and its saturation (section `control`).
    pub control: ControlParams,
    /// The saddle-escape supervisor of Sect. 3.3 (section `escape`).
    pub escape: EscapeParams,
    /// The sampled-data controller (section `sampled`).
    pub sampled: SampledParams,
    /// The base's speed and acceleration limits, kept by the sampled controller (section
    /// `limits`).
    pub limits: Limits,
}

/// Why a controller parameter file was not taken.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read parameter file {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Not YAML, or not of the file's schema (an unknown key, a value of the wrong type).
    #[error("{}{source}", path.as_ref().map(|p| format!("{}: ", p.display())).unwrap_or_default())]
    Parse {
        /// The file; `None` for text given directly ([`ControllerConfig::from_yaml`]).
        path: Option<PathBuf>,
        /// The YAML error, with its line and column.
        source: serde_yaml::Error,
    },
    /// A value breaks its parameter's rule.
    #[error("{}{source}", path.as_ref().map(|p| format!("{}: ", p.display())).unwrap_or_default())]
    Invalid {
        /// The file; `None` for text given directly ([`ControllerConfig::from_yaml`]).
        path: Option<PathBuf>,
        /// The first value out of range, named by its key in the file.
        source: ParamError,
    },
}

impl Parameters for ControllerConfig {
    /// The node's parameter names, with their keys in the controller file.
    fn params() -> Vec<Param<Self>> {
        let control =
            |p: Param<ControlParams>| p.lift(|c: &ControllerConfig| &c.control, |c| &mut c.control);
        let escape =
            |p: Param<EscapeParams>| p.lift(|c: &ControllerConfig| &c.escape, |c| &mut c.escape);
        let sampled =
            |p: Param<SampledParams>| p.lift(|c: &ControllerConfig| &c.sampled, |c| &mut c.sampled);
        let limits = |p: Param<Limits>| p.lift(|c: &ControllerConfig| &c.limits, |c| &mut c.limits);
        use Rule::{NonNegative, OneOf, Positive};
        // A table: one parameter a line.
        #[rustfmt::skip]
        let params = vec![
            control(Param::new("alpha", Positive, false, "α of eq 42", |c: &ControlParams| &c.alpha, |c| &mut c.alpha).at("control.alpha")),
            control(Param::new("beta", Positive, false, "β of eq 10 (β > 4α makes u -> 0 at the goal)", |c: &ControlParams| &c.beta, |c| &mut c.beta).at("control.beta")),
            control(Param::new("eps_g", Positive, false, "ε_g of eq 43", |c: &ControlParams| &c.eps_g, |c| &mut c.eps_g).at("control.eps_g")),
            control(Param::new("saturation", OneOf(&["none", "bounded", "normalized"]), false, "none (eq 42) | bounded (eq 51) | normalized (eq 59)", |c: &ControlParams| &c.saturation, |c| &mut c.saturation).at("control.saturation")),
            control(Param::new("k_l", Positive, false, "k_L of eq 51: speed bound ‖u‖ < k_L", |c: &ControlParams| &c.k_l, |c| &mut c.k_l).at("control.k_l")),
            control(Param::new("k1", Positive, false, "k1 of eq 59", |c: &ControlParams| &c.k1, |c| &mut c.k1).at("control.k1")),
            control(Param::new("k2", Positive, false, "k2 of eq 59", |c: &ControlParams| &c.k2, |c| &mut c.k2).at("control.k2")),
            escape(Param::new("saddle_escape", Rule::Any, false, "the saddle escape of Sect. 3.3", |e: &EscapeParams| &e.enabled, |e| &mut e.enabled).at("escape.enabled")),
            escape(Param::new("tau", Positive, false, "τ: radius of the saddle neighbourhoods R_i (eq 52), m", |e: &EscapeParams| &e.tau, |e| &mut e.tau).at("escape.tau")),
            escape(Param::new("turn_time", Positive, false, "T of eqs 56-57, s", |e: &EscapeParams| &e.turn_time, |e| &mut e.turn_time).at("escape.turn_time")),
            sampled(Param::new("sampled_design", OneOf(&["retimed", "paper"]), false, "retimed (held arcs that follow the continuous path) | paper (eq 54 held)", |s: &SampledParams| &s.design, |s| &mut s.design).at("sampled.design")),
            sampled(Param::new("max_command_change", Positive, false, "ρ: largest relative change of the law's command over one held arc", |s: &SampledParams| &s.max_command_change, |s| &mut s.max_command_change).at("sampled.max_command_change")),
            sampled(Param::new("max_halvings", Rule::Within(0.0, 60.0), false, "halvings of the retiming factor s tried before a sample holds still", |s: &SampledParams| &s.max_halvings, |s| &mut s.max_halvings).at("sampled.max_halvings").file_only()),
            sampled(Param::new("descent_window", Positive, false, "Ṽ after each held arc must be below its maximum over this past window, s", |s: &SampledParams| &s.descent_window, |s| &mut s.descent_window).at("sampled.descent_window").file_only()),
            sampled(Param::new("exit_radius", NonNegative, false, "step 3 also lasts until the robot is this far from the saddle, m", |s: &SampledParams| &s.exit_radius, |s| &mut s.exit_radius).at("sampled.exit_radius").file_only()),
            sampled(Param::new("stall_scale", Rule::AboveUpTo(0.0, 1.0), false, "a sample with retiming factor s below this is slow", |s: &SampledParams| &s.stall_scale, |s| &mut s.stall_scale).at("sampled.stall_scale").file_only()),
            sampled(Param::new("stall_progress", NonNegative, false, "a stall is Ṽ falling by less than this fraction of itself in stall_time", |s: &SampledParams| &s.stall_progress, |s| &mut s.stall_progress).at("sampled.stall_progress").file_only()),
            sampled(Param::new("stall_time", Positive, false, "the stall watchdog's window, s", |s: &SampledParams| &s.stall_time, |s| &mut s.stall_time).at("sampled.stall_time").file_only()),
            sampled(Param::new("manoeuvre_reach", Positive, false, "longest straight piece of a stall manoeuvre, m", |s: &SampledParams| &s.manoeuvre_reach, |s| &mut s.manoeuvre_reach).at("sampled.manoeuvre_reach").file_only()),
            limits(Param::new("max_linear_speed", NonNegative, false, "largest |v| of a command, m/s (0: none; k_l bounds ‖(v, ω)‖); the command is scaled as a whole, so the path is kept", |l: &Limits| &l.max_linear_speed, |l| &mut l.max_linear_speed).at("limits.max_linear_speed")),
            limits(Param::new("max_angular_speed", NonNegative, false, "largest |ω| of a command, rad/s (0: none); the command is scaled as a whole", |l: &Limits| &l.max_angular_speed, |l| &mut l.max_angular_speed).at("limits.max_angular_speed")),
            limits(Param::new("max_linear_accel", NonNegative, false, "largest |Δv| per second between commands, m/s² (0: none; default Nav2's 2.5)", |l: &Limits| &l.max_linear_accel, |l| &mut l.max_linear_accel).at("limits.max_linear_accel")),
            limits(Param::new("max_angular_accel", NonNegative, false, "largest |Δω| per second between commands, rad/s² (0: none; default Nav2's 3.2)", |l: &Limits| &l.max_angular_accel, |l| &mut l.max_angular_accel).at("limits.max_angular_accel")),
            limits(Param::new("base_response_time", NonNegative, false, "how long the base goes on by a command after the next is sent (command latency + actuator time constant), s; each command is computed for where the base will act on it, and each held arc leaves room to stop after it", |l: &Limits| &l.base_response_time, |l| &mut l.base_response_time).at("limits.base_response_time")),
            limits(Param::new("pose_margin", NonNegative, false, "room kept free around the pose along each held arc and the arc on which the base stops, m: what the odometry may be off by (--robot: 3 standard deviations of its position noise)", |l: &Limits| &l.pose_margin, |l| &mut l.pose_margin).at("limits.pose_margin")),
        ];
        params
    }
}

impl ControllerConfig {
    /// Reads and validates a parameter file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.into(),
            source,
        })?;
        Self::from_yaml(&text).map_err(|e| match e {
            ConfigError::Parse { source, .. } => ConfigError::Parse {
                path: Some(path.into()),
                source,
            },
            ConfigError::Invalid { source, .. } => ConfigError::Invalid {
                path: Some(path.into()),
                source,
            },
            other => other,
        })
    }

    /// Parses and validates parameter YAML; empty text is all defaults.
    pub fn from_yaml(text: &str) -> Result<Self, ConfigError> {
        // An empty file is all defaults.
        let cfg: ControllerConfig = if text.trim().is_empty() {
            ControllerConfig::default()
        } else {
            serde_yaml::from_str(text)
                .map_err(|source| ConfigError::Parse { path: None, source })?
        };
        cfg.validate()
            .map_err(|source| ConfigError::Invalid { path: None, source })?;
        Ok(cfg)
    }

    /// Names the first value that is out of range by its key in the file (`control.beta`).
    pub fn validate(&self) -> Result<(), ParamError> {
        for p in Self::params() {
            p.check(&p.get(self)).map_err(|e| match e {
                ParamError::Rule { value, rule, .. } => ParamError::Rule {
                    name: p.key.into(),
                    value,
                    rule,
                },
                other => other,
            })?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Value;

    #[test]
    fn defaults_are_the_papers_and_errors_name_the_field() {
        let c = ControllerConfig::from_yaml("").unwrap();
        assert_eq!(
            (c.control.alpha, c.control.beta, c.escape.tau),
            (10.0, 50.0, 0.01)
        );
        let e = ControllerConfig::from_yaml("control: { beta: -1 }").unwrap_err();
        assert!(
            matches!(&e, ConfigError::Invalid { source: ParamError::Rule { name, value: Value::Double(v), .. }, .. } if name == "control.beta" && *v == -1.0),
            "{e:?}"
        );
        assert!(e.to_string().contains("control.beta = -1"), "{e}");
        let e = ControllerConfig::from_yaml("control: { betta: 1 }").unwrap_err();
        assert!(matches!(e, ConfigError::Parse { .. }), "{e:?}");
        assert!(e.to_string().contains("betta"), "{e}");
        let e = ControllerConfig::from_yaml("escape: { tau: .nan }").unwrap_err();
        assert!(e.to_string().contains("escape.tau = NaN"), "{e}");
        let e = ControllerConfig::from_yaml("sampled: { max_halvings: 61 }").unwrap_err();
        assert!(e.to_string().contains("sampled.max_halvings = 61"), "{e}");
    }

    #[test]
    fn the_shipped_file_is_the_defaults_and_names_every_parameter() {
        let text = include_str!("../../config/controller.yaml");
        let c = ControllerConfig::from_yaml(text).unwrap();
        assert_eq!(c, ControllerConfig::default());
        for p in ControllerConfig::params() {
            let (section, field) = p.key.split_once('.').unwrap();
            assert!(
                text.contains(&format!("{section}:")) && text.contains(&format!("  {field}:")),
                "{} is not in config/controller.yaml",
                p.key
            );
        }
    }

    #[test]
    fn every_parameter_reaches_its_field_and_names_parse_as_the_enums() {
        let mut c = ControllerConfig::default();
        for p in ControllerConfig::params() {
            // The default passes its own rule, and a set value comes back.
            let v = p.check(&p.get(&c)).unwrap();
            p.set(&mut c, &v).unwrap();
            assert_eq!(p.get(&c), v, "{}", p.name);
            if let Rule::OneOf(names) = p.rule {
                for n in names {
                    p.set(&mut c, &Value::Text(n.to_string()))
                        .unwrap_or_else(|e| panic!("{}: {e}", p.name));
                    assert_eq!(p.get(&c), Value::Text(n.to_string()));
                }
            }
        }
    }
}
