# Body of: ros2 topic pub -r 10 /cmd_vel geometry_msgs/msg/Twist "$(cat msg_examples/cmd_vel.yaml)"
# 0.2 m/s forward while turning left at 0.3 rad/s. Publish it at a rate: the simulated
# robot stops when no cmd_vel arrives for cmd_vel_timeout (1.0 s).
linear:
  x: 0.2
  y: 0.0
  z: 0.0
angular:
  x: 0.0
  y: 0.0
  z: 0.3
