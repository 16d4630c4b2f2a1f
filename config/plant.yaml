# Parameters of plant_node (ros2 run robust_traj plant_node --ros-args --params-file ...)
plant:
  ros__parameters:
    plant: crane                    # scenario name or file: the model and its nominal values
    parameter_names: ["L1"]         # the simulated plant's parameters where they differ
    parameter_values: [0.564]       #   from the scenario's: here the crane's L1 + 20 %
    elements: 0                     # beam elements of the simulated model (0 = scenario's)
    residual_window: 0.0            # s after each move (0 = the scenario's)
    step: 0.001                     # s, the plant's time step (at rest; longer trajectory intervals are split)
    publish_rate: 100.0             # Hz of simulation time, sway and joint_states
    rate_factor: 1.0                # simulated seconds per wall second (0 = as fast as possible)
    queue_size: 10                  # trajectories waiting while a move runs
    joint_name: ""                  # name of the actuated joint ("" = cart / motor)
    trajectory_topic: trajectory
    plan_topic: plans
    sway_topic: sway
    joint_state_topic: joint_states
    summary_topic: move_summary
    reset_service: reset            # std_srvs/srv/Trigger: back at rest, queue dropped
