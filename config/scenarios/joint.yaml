# Elastic joint with a cubic spring: Boscariol & Gasparetto 2016 (Sect. IV excerpt).
# tau = 0 (lag: false) is the paper's torque-driven model.  The robust move is longer
# (3.75 s instead of 2 s) to keep the peak torque of the nominal one, as in the paper.
name: joint
description: elastic joint, 0.1 rad to 0 in 2 s (robust to k in 3.75 s)
model: joint
model_options: {lag: false}
parameters: {J1: 1.0, J2: 1.0, k: 1.0}
move: {start: 0.1, goal: 0.0, duration: 2.0, duration_robust: 3.75, sample_period: 0.01}
# (move.sample_period: the returned trajectory's point spacing; evaluation.sample_period: the
#  offline evaluation's, to which shaper impulse times are rounded)
planner: {robust: [k], beta: 0.0, gamma: 500.0, u_max: null, cost_form: squared, smooth: false}
evaluation:
  residual_window: 10.0
  perturbation: {k: 1.3}        # the paper's k + 30 %
  sample_period: 0.001
limits:                          # what the plant node refuses beyond (plant_node position_min ...)
  position_min: -0.5              # rad, the motor side q1: the move 0.1..0 rad overshoots to -0.14..0.24
  position_max: 0.6
  velocity_max: 2.0               # rad/s of q1 (the planner's moves: at most 0.62)
  acceleration_max: 15.0          # rad/s^2 of q1 (at most 4.7)
  effort_max: 15.0                # Nm, the torque (at most 4.7)
