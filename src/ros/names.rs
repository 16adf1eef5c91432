//! Topic, service and action names as rcl resolves them: relative to the node's namespace,
//! `~/` for the node's own, absolute from `/`, then the command line's remapping rules
//! (`-r [node:]from:=to`, the first matching rule wins).

use super::RosError;
use ros2_client::Name;

/// A remapping rule `[node:]from:=to`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    /// The node the rule is for (`nav:cmd_vel:=x`), or every node.
    pub node: Option<String>,
    /// The name it matches, as written (relative, `~/`, or absolute).
    pub from: String,
    /// The name it gives.
    pub to: String,
}

/// Whether `name` is a valid ROS name: `~`, `~/...`, or tokens of letters, digits and
/// underscores (not starting with a digit) between single slashes.
fn valid(name: &str) -> bool {
    let rest = match name.strip_prefix('~') {
        Some("") => return true,
        Some(r) => match r.strip_prefix('/') {
            Some(r) => r,
            None => return false,
        },
        None => name.strip_prefix('/').unwrap_or(name),
    };
    !rest.is_empty()
        && rest.split('/').all(|t| {
            !t.is_empty()
                && !t.starts_with(|c: char| c.is_ascii_digit())
                && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        })
}

impl Remap {
    /// Parses `from:=to` or `node:from:=to`; `Err` says what is wrong.
    pub fn parse(rule: &str) -> Result<Remap, String> {
        let (lhs, to) = rule
            .split_once(":=")
            .ok_or_else(|| "expected FROM:=TO".to_string())?;
        let (node, from) = match lhs.split_once(':') {
            Some((n, f)) => (Some(n.to_string()), f),
            None => (None, lhs),
        };
        for (what, n) in [("FROM", from), ("TO", to)] {
            if !valid(n) {
                return Err(format!(
                    "{what} '{n}' is not a ROS name (tokens of letters, digits and _, \
                     separated by /; ~/ for the node's own)"
                ));
            }
        }
        if node
            .as_deref()
            .is_some_and(|n| !valid(n) || n.contains('/'))
        {
            return Err(format!(
                "node name '{}' is not valid",
                node.unwrap_or_default()
            ));
        }
        Ok(Remap {
            node,
            from: from.into(),
            to: to.into(),
        })
    }
}

/// The names of one node: its namespace (`""` or `/robot1`), its name and the rules.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Names {
    ns: String,
    node: String,
    remaps: Vec<Remap>,
}

impl Names {
    /// The names of node `node` in namespace `ns` (from [`super::namespace`]: `""` or
    /// `/a/b`), with the rules `remaps`.
    pub fn new(ns: &str, node: &str, remaps: Vec<Remap>) -> Self {
        Names {
            ns: ns.trim_end_matches('/').to_string(),
            node: node.to_string(),
            remaps,
        }
    }

    /// `name` made absolute: `/x` stays, `~/x` is `<ns>/<node>/x`, `x` is `<ns>/x`.
    fn expand(&self, name: &str) -> String {
        if name.starts_with('/') {
            return name.to_string();
        }
        match name.strip_prefix('~') {
            Some(rest) => format!("{}/{}{rest}", self.ns, self.node),
            None => format!("{}/{name}", self.ns),
        }
    }

    /// The fully qualified name of `name` after the rules: e.g. `cmd_vel` in `/robot1` with
    /// `-r cmd_vel:=cmd_vel_nav` is `/robot1/cmd_vel_nav`.
    pub fn full(&self, name: &str) -> String {
        let full = self.expand(name);
        self.remaps
            .iter()
            .filter(|r| r.node.as_ref().is_none_or(|n| *n == self.node))
            .find(|r| self.expand(&r.from) == full)
            .map_or(full, |r| self.expand(&r.to))
    }

    /// [`full`](Self::full) as a `ros2_client::Name`.
    pub fn resolve(&self, name: &str) -> Result<Name, RosError> {
        let full = self.full(name);
        let (ns, base) = full.rsplit_once('/').expect("expanded names are absolute");
        let ns = if ns.is_empty() { "/" } else { ns };
        Name::new(ns, base).map_err(RosError::dds(format!("name '{full}'")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(ns: &str, rules: &[&str]) -> Names {
        let remaps = rules.iter().map(|r| Remap::parse(r).unwrap()).collect();
        Names::new(ns, "navigator", remaps)
    }

    #[test]
    fn names_expand_in_the_namespace_and_the_first_matching_rule_wins() {
        let n = names("", &[]);
        assert_eq!(n.full("cmd_vel"), "/cmd_vel");
        assert_eq!(n.full("~/state"), "/navigator/state");
        assert_eq!(n.full("/clock"), "/clock");
        let n = names(
            "/robot1",
            &[
                "cmd_vel:=cmd_vel_nav",
                "/robot1/cmd_vel:=never",
                "~/state:=/status",
                "other:odom:=x",
            ],
        );
        assert_eq!(n.full("cmd_vel"), "/robot1/cmd_vel_nav");
        assert_eq!(n.full("~/state"), "/status");
        // A rule for another node does not apply; absolute rules match the expanded name.
        assert_eq!(n.full("odom"), "/robot1/odom");
        let n = names(
            "/robot1",
            &["/robot1/odom:=/odom", "navigator:goal_pose:=~/goal"],
        );
        assert_eq!(n.full("odom"), "/odom");
        assert_eq!(n.full("goal_pose"), "/robot1/navigator/goal");
        let name = n.resolve("goal_pose").unwrap();
        assert_eq!(name.to_string(), "/robot1/navigator/goal");
        assert_eq!(
            names("", &[]).resolve("/diagnostics").unwrap().to_string(),
            "/diagnostics"
        );
    }

    #[test]
    fn bad_rules_say_what_is_wrong() {
        assert_eq!(Remap::parse("cmd_vel").unwrap_err(), "expected FROM:=TO");
        assert!(Remap::parse("cmd vel:=x")
            .unwrap_err()
            .contains("FROM 'cmd vel'"));
        assert!(Remap::parse("a:=b//c").unwrap_err().contains("TO 'b//c'"));
        assert!(Remap::parse("a:=1x").is_err());
        assert_eq!(
            Remap::parse("nav:a:=~/b").unwrap(),
            Remap {
                node: Some("nav".into()),
                from: "a".into(),
                to: "~/b".into()
            }
        );
    }
}
