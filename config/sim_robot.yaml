# Parameters of the simulated robot: `navfield sim-robot --params-file config/sim_robot.yaml`.
# ROS 2 parameter-file format: `/**` applies to any node name; a section named after the
# node (`sim_robot:` or `/robot1/sim_robot:`) overrides it. Every value below is the default.
# (read-only) = read once at start-up; `ros2 param set` refuses it. `--robot FILE` (config/robots/)
# sets the base's keys below this file's.
/**:
  ros__parameters:
    world_file: ""            # (read-only) world YAML, e.g. config/worlds/case1.yaml; "" = free space, no obstacles
    physics_rate: 200.0       # (read-only) Hz of ROS time: physics substeps, and the tick rate in wall time
    odom_rate: 50.0           # (read-only) Hz of ROS time: odom (and tf) messages; at most physics_rate
    max_linear_speed: 2.0     # m/s: the base clamps |linear.x| of cmd_vel to this (0: no limit)
    max_angular_speed: 4.0    # rad/s: the base clamps |angular.z| to this (0: no limit)
    max_linear_accel: 0.0     # m/s²: the wheels' |dv/dt| limit (0: none)
    max_angular_accel: 0.0    # rad/s²: the wheels' |dω/dt| limit (0: none)
    actuator_time_constant: 0.0  # s: first-order lag from the command to the wheel velocity
    command_latency: 0.0      # s: from a cmd_vel arriving to the base acting on it
    odom_noise_xy: 0.0        # m: standard deviation of each odom message's x and y (contact uses the true pose)
    odom_noise_yaw: 0.0       # rad: standard deviation of each odom message's yaw
    odom_drop_rate: 0.0       # probability that an odom message (and its tf) is not sent
    cmd_vel_timeout: 1.0      # s of ROS time: the robot stops when no cmd_vel arrived for this long
    stamped_cmd_vel: false    # (read-only) cmd_vel as geometry_msgs/TwistStamped (Nav2 from Kilted) instead of Twist
    initial_pose: []          # [x, y, yaw] (m, m, rad) in map_frame (odom starts there too), also the target of ~/reset; [] = the world's start, else [0, 0, 0]
    odom_frame: odom          # header.frame_id of odom; parent frame of the TF (after frame_prefix)
    base_frame: base_link     # child_frame_id of odom; child frame of the TF (after frame_prefix)
    publish_tf: true          # publish odom_frame -> base_frame on tf (relative: /robot1/tf under --namespace robot1)
    map_frame: map            # the world's frame (obstacles, true pose); map_frame -> odom_frame on tf with each odom message, identity at start; "" = none
    frame_prefix: ""          # put before odom_frame and base_frame in odom and tf (e.g. robot1/); not before map_frame
    publish_clock: false      # (read-only) own a simulated time from 0 and publish /clock (others then need use_sim_time)
    speed_factor: 1.0         # (read-only) with publish_clock: simulated seconds per wall-clock second, > 0
    autostart: true           # (read-only) configure and activate at start; false: wait for a lifecycle manager (paused until active)
