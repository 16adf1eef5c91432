//! The ROS 2 commands' shared options: a node's parameter file, world, namespace, name and
//! `--ros-args`.

use crate::ros::params::{ParamSpec, RosArgs};
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct NodeArgs {
    /// ROS 2 parameter file (`node_name: ros__parameters:`; `/**` matches any node).
    #[arg(long)]
    params_file: Option<PathBuf>,
    /// Robot profile (config/robots/*.yaml): sets the node's parameters it has (the
    /// navigator's speed and acceleration limits; all of the simulated robot's base), which a
    /// parameter file or -p can still override.
    #[arg(long)]
    robot: Option<PathBuf>,
    /// World file (overrides the parameter world_file).
    #[arg(long)]
    world: Option<PathBuf>,
    /// Namespace of the node and its topics, e.g. robot1.
    #[arg(long, default_value = "")]
    namespace: String,
    /// Node name (default: navigator / sim_robot).
    #[arg(long)]
    node_name: Option<String>,
}

impl NodeArgs {
    /// The plain options and the words of the `--ros-args` sections (`ros`) together; a
    /// namespace or node name given both ways is refused. Parameter files: the option's
    /// first, then those of `--ros-args` in order.
    pub fn start(
        self,
        default_name: &str,
        specs: &[ParamSpec],
        ros: &[String],
    ) -> Result<crate::ros::NodeArgs, String> {
        let r = RosArgs::parse(ros).map_err(|e| e.to_string())?;
        let both = |what: &str| format!("{what} given twice: as an option and in --ros-args");
        let params_files = self
            .params_file
            .into_iter()
            .chain(r.params_files.clone())
            .collect();
        let namespace = match (self.namespace.is_empty(), r.namespace.clone()) {
            (false, Some(_)) => return Err(both("the namespace (--namespace, __ns)")),
            (_, Some(ns)) => ns,
            (_, None) => self.namespace,
        };
        let node_name = match (self.node_name, r.node_name.clone()) {
            (Some(_), Some(_)) => return Err(both("the node name (--node-name, __node)")),
            (a, b) => a.or(b).unwrap_or_else(|| default_name.into()),
        };
        Ok(crate::ros::NodeArgs {
            params_files,
            robot: self.robot,
            world: self.world,
            namespace,
            node_name,
            overrides: r.overrides(specs).map_err(|e| e.to_string())?,
            remaps: r.remaps,
        })
    }
}
