# Double pendulum on a cart: Boscariol & Richiedei 2023, Sect. 4 (Tables 1-2).
name: crane
description: double pendulum on a cart, 0.3 m in 3 s, robust to the upper cable length L1
model: crane
model_options: {}
parameters: {L1: 0.47, L2: 0.391, m1: 0.192, m2: 0.203, g: 9.81, tau: 0.002}
move: {start: 0.0, goal: 0.3, duration: 3.0, sample_period: 0.01}
# (move.sample_period: the returned trajectory's point spacing; evaluation.sample_period: the
#  offline evaluation's, to which shaper impulse times are rounded)
planner: {robust: [L1], beta: 0.0, gamma: 500.0, u_max: null, cost_form: squared, smooth: false}
evaluation:
  residual_window: 3.0          # s after the move (the paper's 3-6 s)
  perturbation: {L1: 1.2}       # the paper's L1 + 20 %
  sample_period: 0.001
limits:                          # what the plant node refuses beyond (plant_node position_min ...)
  position_min: -0.5              # m, the travel: the move 0..0.3 m widened by 0.5 m each side
  position_max: 0.8
  velocity_max: 0.6               # m/s (the planner's moves: at most 0.25)
  acceleration_max: 2.0           # m/s^2 (at most 0.71, a ZVD move; 1 ms points)
