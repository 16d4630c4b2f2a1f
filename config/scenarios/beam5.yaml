# The beam scenario on a five-element beam (issue 12 item 4): planned on its modal
# reduction (the two lowest clamped modes plus a static correction, models/modal.py),
# evaluated on the full five-element model (evaluation.model_options: modes 0).
# The full five-element model itself does not plan (its upper modes, up to 611 Hz, need
# a mesh of more than 20000 nodes).
name: beam5
description: five-element cantilever on a cart, 0.4 m in 1 s, robust to the tip mass m_p, planned on 2 modes
model: beam
model_options: {elements: 5, modes: 2}
parameters: {E: 7.0e10, rho: 3500.0, L: 0.915, b: 0.023, h: 0.002, m_p: 0.010, tau: 0.020}
move: {start: 0.0, goal: 0.4, duration: 1.0, sample_period: 0.01}
planner: {robust: [m_p], beta: 0.0, gamma: 500.0, u_max: null, cost_form: squared, smooth: false}
evaluation:
  residual_window: 2.0
  perturbation: {m_p: 1.2}
  sample_period: 0.001
  model_options: {modes: 0}     # the full five-element model
limits:                          # what the plant node refuses beyond (plant_node position_min ...)
  position_min: -0.5              # m, the travel: the move 0..0.4 m widened by 0.5 m each side
  position_max: 0.9
  velocity_max: 3.0               # m/s (the planner's moves: at most 1.27, a ZVD move)
  acceleration_max: 30.0          # m/s^2 (at most 12.9, a ZVD move; 1 ms points)
