# A small indoor differential-drive base, modelled on the TurtleBot3 Burger.
# Speeds: the Burger's specification (ROBOTIS e-Manual: 0.22 m/s, 2.84 rad/s).
# Accelerations: the limits its Nav2 configuration uses (turtlebot3_navigation2's burger.yaml,
# DWB acc_lim_x 2.5 and acc_lim_theta 3.2, which are also Nav2's defaults).
# Lag, latency, noise and drops are estimates for a hobby-servo base with wheel odometry at
# 30-50 Hz over a serial link (not measured on a Burger): they are what navfield is tested with.
max_linear_speed: 0.22
max_angular_speed: 2.84
max_linear_accel: 2.5
max_angular_accel: 3.2
actuator_time_constant: 0.05
command_latency: 0.02
odom_noise_xy: 0.002
odom_noise_yaw: 0.005
odom_drop_rate: 0.01
