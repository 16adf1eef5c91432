# Parameters of `navfield navigator --params-file config/navigator.yaml`.
# ROS 2 parameter-file format: `/**` applies to any node name, `navigator` to the default one.
# Every value below is the default; each is also a ROS 2 parameter (`ros2 param get/set`).
/**:
  ros__parameters:
    use_sim_time: false        # take ROS time from /clock (rosgraph_msgs/Clock)
navigator:
  ros__parameters:
    world_file: ""             # world YAML; --world overrides (read-only)
    global_frame: odom         # frame of the world file, goals, the pose and markers; the pose comes from odometry in this frame, else through TF (read-only)
    robot_base_frame: base_link  # the robot's frame: odometry's child_frame_id (read-only)
    transform_tolerance: 0.1   # s: how old a transform from TF may be
    control_rate: 50.0         # Hz (read-only)
    control_trigger: odometry  # odometry (a command per odometry message) | timer (one per 1/control_rate) (read-only)
    stamped_cmd_vel: false     # publish TwistStamped instead of Twist (read-only)
    xy_goal_tolerance: 0.01    # m
    yaw_goal_tolerance: 0.01   # rad
    goal_check_samples: 3      # odometry messages in a row within the tolerances before a goal succeeds
    odom_timeout: 0.5          # s: older odometry stops the robot
    failure_tolerance: 5.0     # s: odometry stale this long aborts a navigate_to_pose goal (TIMEOUT)
    progress_timeout: 30.0     # s: a navigate_to_pose goal whose potential has not fallen by 0.1 % for this long is aborted (0: never)
    alpha: 10.0                # α, eq 42
    beta: 50.0                 # β, eq 10
    eps_g: 1.0e-6              # ε_g, eq 43
    saturation: bounded        # none (eq 42) | bounded (eq 51) | normalized (eq 59)
    k_l: 1.0                   # k_L, eq 51: speed bound
    k1: 0.5                    # k1, eq 59
    k2: 0.1                    # k2, eq 59
    saddle_escape: true        # Sect. 3.3
    tau: 0.01                  # τ, eq 52, m
    turn_time: 3.0             # T, eqs 56-57, s
    sampled_design: retimed    # retimed (held arcs that follow the continuous path) | paper (eq 54 held)
    max_command_change: 1.0    # ρ: the law's command may change by ρ‖u‖ over one held arc
    max_linear_speed: 0.0      # m/s: largest |v| of a command (0: none; k_l bounds ‖(v, ω)‖); commands are scaled as a whole
    max_angular_speed: 0.0     # rad/s: largest |ω| (0: none)
    max_linear_accel: 2.5      # m/s²: largest |Δv| per second between commands (0: none); Nav2's default
    max_angular_accel: 3.2     # rad/s²: largest |Δω| per second (0: none); Nav2's default
    base_response_time: 0.0    # s: the base's command latency + actuator time constant; each command is computed for where the base will act on it, and each held arc leaves room to stop after it
    pose_margin: 0.0           # m: room kept free around the pose on each held and stopping arc (what the odometry may be off by)
    plan_rate: 2.0             # Hz of ~/plan
    plan_horizon: 30.0         # s ahead in ~/plan
    map_resolution: 0.05       # m: cell size of ~/map, the inflated free space (read-only)
    autostart: true            # configure and activate at start; false: wait for a lifecycle manager (read-only)
    collision_topic: ""        # std_msgs/Bool topic whose true reports a collision: the robot stops, the goal is aborted; "": none (read-only)
