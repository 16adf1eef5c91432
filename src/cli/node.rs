//! The ROS 2 commands' shared options: a node's parameter file, world, namespace, name and
//! `--ros-args`.

use clap::Args;
use navfield::ros::params::{ParamSpec, RosArgs};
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
    /// ROS 2 arguments, last: -p NAME:=VALUE, --params-file FILE, -r __ns:=NS, -r __node:=NAME.
    #[arg(long = "ros-args", num_args = 0.., allow_hyphen_values = true, value_name = "ARG")]
    ros_args: Option<Vec<String>>,
}

impl NodeArgs {
    /// The plain options and `--ros-args` together; an option given both ways is refused.
    pub fn start(
        self,
        default_name: &str,
        specs: &[ParamSpec],
    ) -> Result<navfield::ros::NodeArgs, String> {
        let r =
            RosArgs::parse(self.ros_args.as_deref().unwrap_or(&[])).map_err(|e| e.to_string())?;
        let both = |what: &str| format!("{what} given twice: as an option and in --ros-args");
        let params_file = match (self.params_file, r.params_file.clone()) {
            (Some(_), Some(_)) => return Err(both("--params-file")),
            (a, b) => a.or(b),
        };
        let namespace = match (self.namespace.is_empty(), r.namespace.clone()) {
            (false, Some(_)) => return Err(both("the namespace (--namespace, __ns)")),
            (_, Some(ns)) => ns,
            (_, None) => self.namespace,
        };
        let node_name = match (self.node_name, r.node_name.clone()) {
            (Some(_), Some(_)) => return Err(both("the node name (--node-name, __node)")),
            (a, b) => a.or(b).unwrap_or_else(|| default_name.into()),
        };
        Ok(navfield::ros::NodeArgs {
            params_file,
            robot: self.robot,
            world: self.world,
            namespace,
            node_name,
            overrides: r.overrides(specs).map_err(|e| e.to_string())?,
        })
    }
}
