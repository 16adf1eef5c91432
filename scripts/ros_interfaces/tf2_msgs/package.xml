<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!--
  A subset of geometry2's tf2_msgs: only msg/TFMessage.msg, copied unchanged from
  https://github.com/ros2/geometry2/blob/rolling/tf2_msgs/msg/TFMessage.msg
  (the file has not changed since 2010; upstream's license is BSD-3-Clause).
  tf2_msgs has no PyPI wheel; scripts/setup_ros_python.sh builds this package's
  rclpy types into .venv-ros. The package name must stay tf2_msgs: DDS matches
  endpoints by type name (tf2_msgs::msg::dds_::TFMessage_).
-->
<package format="3">
  <name>tf2_msgs</name>
  <version>0.39.1</version>
  <description>TFMessage from tf2_msgs (a subset of the upstream package)</description>
  <maintainer email="navfield@example.invalid">navfield</maintainer>
  <license>BSD-3-Clause</license>
  <url type="repository">https://github.com/ros2/geometry2</url>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
