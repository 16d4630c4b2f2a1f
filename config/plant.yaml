# Parameters of plant_node (ros2 run robust_traj plant_node --ros-args --params-file ...).
# "live": may be set while the node runs (ros2 param set); the others are read-only.
plant:
  ros__parameters:
    plant: crane                    # scenario name or file: the model and its nominal values
    parameter_names: ["L1"]         # the simulated plant's parameters where they differ
    parameter_values: [0.564]       #   from the scenario's: here the crane's L1 + 20 %
    model: planning                 # planning (the model plans are made on) or evaluation (the
                                    #   scenario's evaluation model: beam 2 elements, beam5 the full 5)
    elements: 0                     # beam elements of the simulated model (0 = scenario's)
    residual_window: 0.0            # s after each move (0 = the scenario's)
    initial_position: .nan          # m or rad, at rest at start-up and after reset (.nan = the scenario's start)
    start_tolerance: 0.001          # live: m or rad (and per s): a trajectory whose first point is
                                    #   farther from where the plant will be, or not at rest, is refused
    step: 0.001                     # s, the plant's time step (at rest; longer trajectory intervals are split)
    publish_rate: 100.0             # live: Hz of simulation time, sway and joint_states
    rate_factor: 1.0                # live: simulated seconds per wall second (0 = as fast as possible)
    queue_size: 10                  # trajectories waiting while a move runs, >= 1
    joint_name: ""                  # the actuated joint a trajectory must name ("" = cart, beam_cart, motor)
    trajectory_topic: trajectory    # trajectory_msgs/JointTrajectory in
    plan_topic: plans               # robust_traj_interfaces/Plan in (the planner's predictions)
    sway_topic: sway                # robust_traj_interfaces/Sway out, sensor-data QoS
    joint_state_topic: joint_states # sensor_msgs/JointState out, sensor-data QoS
    summary_topic: move_summary     # robust_traj_interfaces/MoveSummary out, transient local (the last one)
    reset_service: reset            # std_srvs/srv/Trigger: back at rest, queue dropped
