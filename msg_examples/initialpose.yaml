# Body of: ros2 topic pub --once /initialpose geometry_msgs/msg/PoseWithCovarianceStamped "$(cat msg_examples/initialpose.yaml)"
# Teleports the simulated robot to x = 3.5, y = 3.5, yaw 0 (quaternion w = 1) in the odom frame.
# The covariance (row-major 6x6 over x, y, z, roll, pitch, yaw) is what RViz's
# "2D Pose Estimate" sends: 0.25 m^2 on x and y, 0.0685 rad^2 on yaw.
header:
  frame_id: odom
pose:
  pose:
    position:
      x: 3.5
      y: 3.5
      z: 0.0
    orientation:
      x: 0.0
      y: 0.0
      z: 0.0
      w: 1.0
  covariance: [0.25, 0.0, 0.0, 0.0, 0.0, 0.0,
               0.0, 0.25, 0.0, 0.0, 0.0, 0.0,
               0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
               0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
               0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
               0.0, 0.0, 0.0, 0.0, 0.0, 0.06853891945200942]
