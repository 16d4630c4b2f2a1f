# Parameters of planner_node (ros2 run robust_traj planner_node --ros-args --params-file ...)
planner:
  ros__parameters:
    service_name: plan_motion       # robust_traj_interfaces/srv/PlanMotion
    plan_topic: plans               # robust_traj_interfaces/msg/Plan, transient local
    plan_history: 10                # plans a late subscriber receives
    scenario_files: [""]            # extra scenario YAML files, served under their name
    joint_names: ["crane:cart", "beam:cart", "joint:motor"]   # trajectory joint per plant
    tolerance: 1.0e-6               # TPBVP collocation tolerance
    time_limit: 60.0                # s per solve
    threads: 4                      # executor threads (concurrent requests)
