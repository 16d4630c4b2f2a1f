# Flexible beam carried by a cart: Boscariol & Richiedei 2023, Sect. 5 (Tables 3-4).
# rho = 3500 kg/m^3 reproduces the paper's 1.53 / 14.34 Hz with one element (only E/rho
# matters); textbook aluminium (2700) gives 1.69 / 15.8 Hz.
name: beam
description: cantilever on a cart, 0.4 m in 1 s, robust to the tip mass m_p
model: beam
model_options: {elements: 1}
parameters: {E: 7.0e10, rho: 3500.0, L: 0.915, b: 0.023, h: 0.002, m_p: 0.010, tau: 0.020}
move: {start: 0.0, goal: 0.4, duration: 1.0, sample_period: 0.01}
# (move.sample_period: the returned trajectory's point spacing; evaluation.sample_period: the
#  offline evaluation's, to which shaper impulse times are rounded)
planner: {robust: [m_p], beta: 0.0, gamma: 500.0, u_max: null, cost_form: squared, smooth: false}
evaluation:
  residual_window: 2.0
  perturbation: {m_p: 1.5}      # the paper's m_p + 50 %
  sample_period: 0.001
  model_options: {elements: 2}   # the paper evaluates on a two-element model
limits:                          # what the plant node refuses beyond (plant_node position_min ...)
  position_min: -0.5              # m, the travel: the move 0..0.4 m widened by 0.5 m each side
  position_max: 0.9
  velocity_max: 3.0               # m/s (the planner's moves: at most 1.27, a ZVD move)
  acceleration_max: 30.0          # m/s^2 (at most 12.9, a ZVD move; 1 ms points)
