# Controller parameters for `navfield simulate|sweep|control --params FILE`.
# Every field is optional; the values below are the defaults (the paper's, Sect. 3.4).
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
