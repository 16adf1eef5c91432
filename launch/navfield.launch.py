"""Both navfield nodes: the navigator and the simulated robot (ros2 launch navfield navfield.launch.py).

Launch arguments (`ros2 launch navfield navfield.launch.py --show-args`), named as Nav2's
bringup names them where it has them:

  namespace         namespace of both nodes and their topics, e.g. robot1 (default: none)
  world             world file of both nodes (default: the package's config/worlds/case2.yaml)
  navigator_params  the navigator's parameter file (default: config/navigator.yaml)
  sim_params        the simulated robot's parameter file (default: config/sim_robot.yaml)
  use_sim_time      the navigator takes ROS time from /clock; the simulated robot then
                    publishes /clock (its publish_clock) (default: false)
  autostart         both nodes configure and activate themselves; false: they wait,
                    unconfigured, for a lifecycle manager (default: true)
  use_simulator     start the simulated robot; false: the navigator alone, for a real base
                    (default: true)
  log_level         debug, info, warn or error (default: info)
  cmd_vel           the topic the navigator publishes its commands on, e.g. cmd_vel_nav for
                    a velocity smoother in between (Nav2's bringup remaps the controller so);
                    the simulated robot always listens on cmd_vel (default: cmd_vel)

The world file and the switches above are given as a parameter dictionary after the parameter
file, so they win over the file's values (launch_ros writes the dictionary to a parameter file
of its own for the node).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    share = get_package_share_directory('navfield')
    config = os.path.join(share, 'config')

    namespace = LaunchConfiguration('namespace')
    world = LaunchConfiguration('world')
    navigator_params = LaunchConfiguration('navigator_params')
    sim_params = LaunchConfiguration('sim_params')
    use_sim_time = LaunchConfiguration('use_sim_time')
    autostart = LaunchConfiguration('autostart')
    use_simulator = LaunchConfiguration('use_simulator')
    log_level = LaunchConfiguration('log_level')
    cmd_vel = LaunchConfiguration('cmd_vel')

    arguments = [
        DeclareLaunchArgument(
            'namespace', default_value='',
            description='Namespace of both nodes and their topics, e.g. robot1'),
        DeclareLaunchArgument(
            'world', default_value=os.path.join(config, 'worlds', 'case2.yaml'),
            description='World file (obstacles, workspace) of both nodes'),
        DeclareLaunchArgument(
            'navigator_params', default_value=os.path.join(config, 'navigator.yaml'),
            description="The navigator's ROS 2 parameter file"),
        DeclareLaunchArgument(
            'sim_params', default_value=os.path.join(config, 'sim_robot.yaml'),
            description="The simulated robot's ROS 2 parameter file"),
        DeclareLaunchArgument(
            'use_sim_time', default_value='false',
            description='The navigator uses /clock; the simulated robot publishes it'),
        DeclareLaunchArgument(
            'autostart', default_value='true',
            description='Configure and activate both nodes at start (else wait for a lifecycle manager)'),
        DeclareLaunchArgument(
            'use_simulator', default_value='true',
            description='Start the simulated robot (false: the navigator alone)'),
        DeclareLaunchArgument(
            'log_level', default_value='info',
            description='Log level: debug, info, warn or error'),
        DeclareLaunchArgument(
            'cmd_vel', default_value='cmd_vel',
            description="The navigator's command topic, e.g. cmd_vel_nav for a velocity smoother"),
    ]

    navigator = Node(
        package='navfield',
        executable='navigator',
        name='navigator',
        namespace=namespace,
        output='screen',
        parameters=[
            navigator_params,
            {'world_file': world, 'use_sim_time': use_sim_time, 'autostart': autostart},
        ],
        remappings=[('cmd_vel', cmd_vel)],
        ros_arguments=['--log-level', log_level],
    )

    sim_robot = Node(
        package='navfield',
        executable='sim_robot',
        name='sim_robot',
        namespace=namespace,
        output='screen',
        condition=IfCondition(use_simulator),
        parameters=[
            sim_params,
            {'world_file': world, 'publish_clock': use_sim_time, 'autostart': autostart},
        ],
        ros_arguments=['--log-level', log_level],
    )

    return LaunchDescription(arguments + [navigator, sim_robot])
