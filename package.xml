<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!--
  navfield as a ROS 2 package, built by colcon-ros-cargo with cargo-ament-build
  (README, "In a ROS 2 workspace"). It installs lib/navfield/navigator,
  lib/navfield/sim_robot, share/navfield/config and share/navfield/launch
  (Cargo.toml's [package.metadata.ros]).

  The nodes speak DDS through ros2-client (pure Rust) and link no ROS library;
  the exec_depend entries are the interface packages whose types they publish,
  subscribe, serve or call (src/ros/msg.rs, src/ros/action.rs, ros2-client's
  parameter services and rosout), so that ROS 2 tools can show their messages,
  and what the launch file imports. name, version and license must stay those
  of Cargo.toml (scripts/check_ros_package.sh checks them).
-->
<package format="3">
  <name>navfield</name>
  <version>0.1.0</version>
  <description>Pose-stabilizing potential-field navigation for differential-drive robots (Urakubo 2015), with ROS 2 nodes</description>
  <maintainer email="navfield@example.invalid">navfield maintainers</maintainer>
  <license>MIT OR Apache-2.0</license>

  <exec_depend>action_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>nav2_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>unique_identifier_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
