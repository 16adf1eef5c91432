//! Controller parameter files (`--params`): the control law and the saddle-escape supervisor.

use crate::control::escape::EscapeParams;
use crate::control::sampled::SampledParams;
use crate::control::ControlParams;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A controller parameter file; every field has the paper's default.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    pub control: ControlParams,
    pub escape: EscapeParams,
    pub sampled: SampledParams,
}

impl ControllerConfig {
    /// Reads and validates a parameter file.
    pub fn from_file(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read parameter file {}: {e}", path.display()))?;
        Self::from_yaml(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parses and validates parameter YAML.
    pub fn from_yaml(text: &str) -> Result<Self, String> {
        // An empty file is all defaults.
        let cfg: ControllerConfig = if text.trim().is_empty() {
            ControllerConfig::default()
        } else {
            serde_yaml::from_str(text).map_err(|e| e.to_string())?
        };
        cfg.validate()?;
        Ok(cfg)
    }

    /// Names the first value that is out of range.
    pub fn validate(&self) -> Result<(), String> {
        self.control
            .validate()
            .map_err(|e| format!("control.{e}"))?;
        self.sampled
            .validate()
            .map_err(|e| format!("sampled.{e}"))?;
        let e = &self.escape;
        for (name, v) in [("tau", e.tau), ("turn_time", e.turn_time)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("escape.{name} = {v}: must be finite and > 0"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_papers_and_errors_name_the_field() {
        let c = ControllerConfig::from_yaml("").unwrap();
        assert_eq!(
            (c.control.alpha, c.control.beta, c.escape.tau),
            (10.0, 50.0, 0.01)
        );
        let e = ControllerConfig::from_yaml("control: { beta: -1 }").unwrap_err();
        assert!(e.contains("control.beta = -1"), "{e}");
        let e = ControllerConfig::from_yaml("control: { betta: 1 }").unwrap_err();
        assert!(e.contains("betta"), "{e}");
        let e = ControllerConfig::from_yaml("escape: { tau: .nan }").unwrap_err();
        assert!(e.contains("escape.tau = NaN"), "{e}");
    }

    #[test]
    fn the_shipped_file_is_the_defaults() {
        let c = ControllerConfig::from_yaml(include_str!("../../config/controller.yaml")).unwrap();
        assert_eq!(c, ControllerConfig::default());
    }
}
