# Urakubo (2015), Sect. 3.4, Case 2: Case 1 plus a tall quartic pillar.
# O_2 = (z1 - 2.5)^4 + ((z2 - 0.5)/2.5)^4 - 1.
name: case2
navigation: { kappa: 2.0, lambda_s: 1.0e6, k_w: 0.1 }
robot_radius: 0.0
boundary:
  shape: superellipse
  center: [0.0, 0.0]
  semi_axes: [5.0, 5.0]
  exponent: 4
  disk_radius: 8.0
  disk_center: [0.0, 0.0]
obstacles:
  - name: O1
    shape: superellipse
    center: [-1.5, 0.0]
    semi_axes: [1.0, 1.0]
    exponent: 4
    disk_radius: 0.8
    disk_center: [-1.5, 0.0]
  - name: O2
    shape: superellipse
    center: [2.5, 0.5]
    semi_axes: [1.0, 2.5]
    exponent: 4
    disk_radius: 0.8
    disk_center: [2.5, 0.5]
start: [3.5, 3.5, 0.0]
goal: [0.0, 0.0, 0.0]
