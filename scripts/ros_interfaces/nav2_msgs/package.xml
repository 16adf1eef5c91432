<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!--
  A subset of Nav2's nav2_msgs (Kilted): only action/NavigateToPose.action,
  copied unchanged from
  https://github.com/ros-navigation/navigation2/blob/kilted/nav2_msgs/action/NavigateToPose.action
  nav2_msgs has no PyPI wheel; scripts/setup_ros_python.sh builds this package's
  rclpy types into .venv-ros. The package name must stay nav2_msgs: DDS matches
  endpoints by type name (nav2_msgs::action::dds_::NavigateToPose_SendGoal_Request_).
-->
<package format="3">
  <name>nav2_msgs</name>
  <version>1.4.2</version>
  <description>NavigateToPose from nav2_msgs (a subset of the upstream package)</description>
  <maintainer email="navfield@example.invalid">navfield</maintainer>
  <license>Apache-2.0</license>
  <url type="repository">https://github.com/ros-navigation/navigation2</url>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>action_msgs</depend>
  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
