//! A node's health without ROS, as `diagnostic_msgs/DiagnosticStatus` carries it: a level, a
//! message saying what is worst, and named values. [`Navigator::diagnosis`] makes the
//! navigator's; the nodes publish theirs on `/diagnostics` every second.
//!
//! [`Navigator::diagnosis`]: crate::control::navigator::Navigator::diagnosis

use std::fmt::Display;

/// `diagnostic_msgs/DiagnosticStatus` levels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// All is well.
    Ok = 0,
    /// Working, but something is off.
    Warn = 1,
    /// Not working as it should.
    Error = 2,
}

/// One status: the worst level found, what it was, and the values looked at.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnosis {
    /// The worst level of the checks.
    pub level: Level,
    /// The worst check's sentence ("ok" when all are).
    pub message: String,
    /// Named values, in a fixed order.
    pub values: Vec<(String, String)>,
}

impl Default for Diagnosis {
    fn default() -> Self {
        Diagnosis {
            level: Level::Ok,
            message: "ok".into(),
            values: Vec::new(),
        }
    }
}

impl Diagnosis {
    /// Records the value `key`.
    pub fn value(&mut self, key: &str, v: impl Display) {
        self.values.push((key.into(), v.to_string()));
    }

    /// A check at `level` saying `message`: kept if it is worse than any so far (the first of
    /// equal levels wins).
    pub fn check(&mut self, level: Level, message: impl Into<String>) {
        if level > self.level {
            self.level = level;
            self.message = message.into();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_worst_check_wins() {
        let mut d = Diagnosis::default();
        d.check(Level::Ok, "fine");
        assert_eq!((d.level, d.message.as_str()), (Level::Ok, "ok"));
        d.check(Level::Warn, "slow");
        d.check(Level::Warn, "also slow");
        assert_eq!(d.message, "slow");
        d.check(Level::Error, "stopped");
        d.check(Level::Warn, "slow again");
        assert_eq!((d.level, d.message.as_str()), (Level::Error, "stopped"));
        d.value("rate", 50.0);
        assert_eq!(d.values, [("rate".to_string(), "50".to_string())]);
    }
}
