# The paper's robot: every command at once and exactly, odometry without error.
# The default of `navfield sim-robot` and of `navfield simulate|sweep` (no --robot).
max_linear_speed: 2.0        # m/s: the sim's clamp, above the navigator's k_l (1 m/s), so never reached
max_angular_speed: 4.0       # rad/s: likewise (0: no limit)
max_linear_accel: 0.0        # m/s², 0: no limit
max_angular_accel: 0.0       # rad/s², 0: no limit
actuator_time_constant: 0.0  # s: first-order lag from the command to the wheel velocity
command_latency: 0.0         # s: from cmd_vel to the base acting on it
odom_noise_xy: 0.0           # m: standard deviation of each odometry message's x and y
odom_noise_yaw: 0.0          # rad: standard deviation of each odometry message's yaw
odom_drop_rate: 0.0          # probability that an odometry message is lost
