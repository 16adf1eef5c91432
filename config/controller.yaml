# Controller parameters for `navfield simulate|sweep|control --params FILE`.
# Every field is optional; the values below are the defaults (the paper's, Sect. 3.4, for
# `control` and `escape`).
control:
  alpha: 10.0          # α of eq 42
  beta: 50.0           # β of eq 10 (β > 4α makes u -> 0 at the goal)
  eps_g: 1.0e-6        # ε_g of eq 43
  saturation: bounded  # none (eq 42) | bounded (eq 51) | normalized (eq 59)
  k_l: 1.0             # k_L of eq 51: ‖u‖ < k_L
  k1: 0.5              # k1 of eq 59 (not given in the paper)
  k2: 0.1              # k2 of eq 59 (not given in the paper)
escape:
  enabled: true        # the saddle escape of Sect. 3.3
  tau: 0.01            # τ, radius of R_i (eq 52)
  turn_time: 3.0       # T of eqs 56-57, s
sampled:               # the loop as a node runs it: command held for 1/rate s (--rate, the nodes)
  design: retimed      # retimed (held arcs that follow the continuous path) | paper (eq 54 held)
  max_command_change: 1.0  # ρ: the law's command may change by ρ‖u‖ over one held arc
  max_halvings: 30     # halvings of the retiming factor s before holding still
  descent_window: 0.5  # s: Ṽ after each arc below its maximum over this window
  exit_radius: 0.2     # m: step 3 also lasts until this far from the saddle
  stall_scale: 0.015625    # s below this is a slow sample
  stall_progress: 1.0e-2   # a stall is Ṽ falling by less than this fraction of itself ...
  stall_time: 1.0      # ... in this many seconds; also how long slow samples make a stall
  manoeuvre_reach: 0.5 # m: longest straight piece of a stall manoeuvre (turn, drive, turn)
limits:                # the base's limits, kept by scaling each command as a whole (the path is kept)
  max_linear_speed: 0.0    # m/s: largest |v| (0: none; k_l bounds ‖(v, ω)‖)
  max_angular_speed: 0.0   # rad/s: largest |ω| (0: none)
  max_linear_accel: 2.5    # m/s²: largest |Δv| per second between commands (0: none); Nav2's default
  max_angular_accel: 3.2   # rad/s²: largest |Δω| per second between commands (0: none); Nav2's default
  base_response_time: 0.0  # s: the base's command latency + actuator time constant; each command is computed for where the base will act on it, and each held arc leaves room to stop after it
  pose_margin: 0.0         # m: room kept free around the pose on each held and stopping arc (what the odometry may be off by)
