# Parameters of plant_node (ros2 run robust_traj plant_node --ros-args --params-file ...).
# "live": may be set while the node runs (ros2 param set); the others are read-only.
plant:
  ros__parameters:
    plant: crane                    # scenario name or file: the model and its nominal values
    parameter_names: ["L1"]         # the simulated plant's parameters where they differ
    parameter_values: [0.564]       #   from the scenario's: here the crane's L1 + 20 %
    model: planning                 # planning (the model plans are made on) or evaluation (the
                                    #   scenario's evaluation model: beam 2 elements, beam5 the full 5)
    elements: 0                     # beam elements of the simulated model (0 = scenario's; beam models only)
    residual_window: 0.0            # s after each move (0 = the scenario's)
    initial_position: .nan          # m or rad, at rest at start-up and after reset (.nan = the scenario's start)
    start_tolerance: 0.001          # live: m or rad (and per s): a trajectory whose first point is
                                    #   farther from where the plant will be, or not at rest, or whose
                                    #   last point moves faster (per s), is refused
    step: 0.001                     # s, the plant's time step (at rest; longer trajectory intervals are split)
    publish_rate: 100.0             # live: Hz of simulation time, sway and joint_states
    rate_factor: 1.0                # live: simulated seconds per wall second (0 = as fast as it can
                                    #   while a move runs)
    queue_size: 10                  # trajectories waiting while a move runs, >= 1
    max_points: 20000               # a trajectory with more points is refused (counted before converting)
    # Limits: a point, or the reference rebuilt between points, beyond them is refused; .nan =
    # the scenario's `limits:` section (config/scenarios/*.yaml; unlimited where it has none).
    position_min: .nan              # m or rad, travel range (crane -0.5, beam -0.5, joint -0.5)
    position_max: .nan              # m or rad (crane 0.8, beam 0.9, joint 0.6)
    velocity_max: .nan              # m/s or rad/s, largest |velocity| (crane 0.6, beam 3, joint 2)
    acceleration_max: .nan          # m/s^2 or rad/s^2, largest |acceleration| (crane 2, beam 30,
                                    #   joint 15: the motor side's points)
    effort_max: .nan                # Nm, the torque-driven joint's largest |effort| (joint 15)
    end_acceleration_tolerance: .nan  # m/s^2 or rad/s^2, largest |acceleration| of the last point
                                    #   (.nan = acceleration_max; its last velocity must be within
                                    #   start_tolerance: a move ends at rest)
    joint_name: ""                  # the actuated joint a trajectory must name ("" = cart, beam_cart, motor)
    trajectory_topic: trajectory    # trajectory_msgs/JointTrajectory in
    plan_topic: plans               # robust_traj_interfaces/Plan in (the planner's predictions)
    sway_topic: sway                # robust_traj_interfaces/Sway out, sensor-data QoS
    joint_state_topic: joint_states # sensor_msgs/JointState out, sensor-data QoS
    summary_topic: move_summary     # robust_traj_interfaces/MoveSummary out, transient local (the last one)
    reset_service: reset            # std_srvs/srv/Trigger: back at rest, queue dropped
