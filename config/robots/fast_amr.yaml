# A fast warehouse AMR carrying a payload: high top speed, gentle accelerations (so that the
# load stays put), a slower drive loop and noisier odometry. The class of vehicle, not one
# product: top speeds of 1.5-2 m/s are what such AMRs and the Clearpath Jackal list; 1 m/s²
# and 2 rad/s² are common payload-safe limits. Lag, latency, noise and drops are estimates
# (a motor controller behind a CAN bus, odometry fused from wheels and an IMU), what navfield
# is tested with. navfield's k_l (1 m/s by default) is then the tighter speed bound.
max_linear_speed: 1.5
max_angular_speed: 2.0
max_linear_accel: 1.0
max_angular_accel: 2.0
actuator_time_constant: 0.1
command_latency: 0.05
odom_noise_xy: 0.005
odom_noise_yaw: 0.01
odom_drop_rate: 0.02
