# A hand-written room: 12 m x 8 m with rounded-square walls and four pieces of furniture.
# Not from the paper. Every footprint keeps at least 0.8 m from the walls and from every
# other footprint, so the inflated shapes (robot 0.2 m + margin 0.05 m) stay well apart.
name: room
navigation:
  kappa: auto         # chosen per goal with lambda_s: the smallest pair whose certificate passes
  lambda_s: auto
  k_w: 1.0           # heading weight: the default 0.1 left the heading reversed for minutes near the goal (median 171 s against 132 s, seed 777)
robot_radius: 0.2     # m
inflation_margin: 0.05  # m, extra clearance on top of the robot radius
boundary:
  name: walls
  shape: superellipse
  center: [0.0, 0.0]
  semi_axes: [6.0, 4.0]   # 12 m x 8 m
  exponent: 4             # the boundary's exponent must be an even integer
  # disk_radius (rho_0) defaults to 1.6 x the largest shrunk semi-axis; p_0, q_0 to the centre.
obstacles:
  - name: round_table
    shape: circle
    center: [-3.5, 1.5]
    radius: 0.7
  - name: sofa
    shape: ellipse
    center: [-3.0, -1.8]
    semi_axes: [1.2, 0.5]
  - name: pillar
    shape: superellipse
    center: [0.5, 1.2]
    semi_axes: [0.8, 0.8]
    exponent: 4
  - name: desk
    shape: ellipse
    center: [3.2, -1.0]
    semi_axes: [1.5, 0.6]
    rotation: 0.5          # rad, counter-clockwise
start: [-4.8, 0.0, 0.0]    # x [m], y [m], theta [rad]
goal: [4.0, 2.0, 1.5707963267948966]
