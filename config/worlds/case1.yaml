# Urakubo (2015), Sect. 3.4, Case 1: a quartic room and one quartic pillar.
# O_0 = 1 - (z1/5)^4 - (z2/5)^4,  O_1 = (z1 + 1.5)^4 + z2^4 - 1.
name: case1
navigation: { kappa: 2.0, lambda_s: 1.0e6, k_w: 0.1 }
robot_radius: 0.0          # the paper's robot is a point
boundary:
  shape: superellipse
  center: [0.0, 0.0]
  semi_axes: [5.0, 5.0]
  exponent: 4
  disk_radius: 8.0         # rho_0
  disk_center: [0.0, 0.0]  # p_0
obstacles:
  - name: O1
    shape: superellipse
    center: [-1.5, 0.0]
    semi_axes: [1.0, 1.0]
    exponent: 4
    disk_radius: 0.8         # rho_1
    disk_center: [-1.5, 0.0] # p_1
start: [-3.85, 0.0, 0.0]   # x, y, theta
goal: [0.0, 0.0, 0.0]
