# Body of: ros2 topic pub --once /goal_pose geometry_msgs/msg/PoseStamped "$(cat msg_examples/goal_pose.yaml)"
# A goal at x = 0, y = 0 with heading 0 (yaw 0 is the quaternion w = 1) in the odom frame;
# the stamp is left at zero.
header:
  frame_id: odom
pose:
  position:
    x: 0.0
    y: 0.0
    z: 0.0
  orientation:
    x: 0.0
    y: 0.0
    z: 0.0
    w: 1.0
