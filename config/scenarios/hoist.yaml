# Overhead crane that hoists while it travels (the crane's double pendulum, models/hoist.py):
# the cart travels 0.3 m while the hoist shortens the upper cable from 0.8 m to 0.47 m.
name: hoist
description: double pendulum on a cart hoisting while it travels, 0.3 m of travel and 0.8 m to 0.47 m of cable in 3 s, robust to the rigging length L2
model: hoist
model_options: {}
parameters: {L2: 0.391, m1: 0.192, m2: 0.203, g: 9.81, tau: 0.002, tau_h: 0.01, dL: 0.0}
move: {start: [0.0, 0.8], goal: [0.3, 0.47], duration: 3.0, sample_period: 0.01}
# (start, goal: [cart position, cable length] in m; the cable length is the hoist encoder's,
#  the physical upper length is l + dL)
planner: {robust: [L2], beta: 0.0, gamma: 500.0, u_max: null, cost_form: squared, smooth: false,
          input_weights: [1.0]}
# (input_weights: w_h of the effort 1/2 (v^2 + w_h v_h^2), the cable's acceleration weighed
#  like the cart's)
evaluation:
  residual_window: 3.0          # s after the move
  perturbation: {L2: 1.2}       # the rigging 20 % longer
  sample_period: 0.001
limits:                          # the cart's (the actuated position of trajectory.checks.Limits)
  position_min: -0.5              # m, the travel: the move 0..0.3 m widened by 0.5 m each side
  position_max: 0.8
  velocity_max: 0.6               # m/s
  acceleration_max: 2.0           # m/s^2
joint_limits:                    # the joints after the cart: the cable's drive
  hoist: {position_min: 0.2, position_max: 1.2, velocity_max: 0.6, acceleration_max: 2.0}
