# Parameters of planner_node (ros2 run robust_traj planner_node --ros-args --params-file ...).
# "live": may be set while the node runs (ros2 param set), the next request uses it; the
# others are read-only (set them here or with -p at start-up).
planner:
  ros__parameters:
    service_name: plan_motion       # robust_traj_interfaces/srv/PlanMotion
    plan_topic: plans               # robust_traj_interfaces/msg/Plan, transient local
    plan_history: 1                 # plans a late subscriber receives (the newest ones), >= 1
    get_plan_service: get_plan      # robust_traj_interfaces/srv/GetPlan: a stored plan by id,
                                    #   or the newest of a plant (execute_plan uses it)
    plan_store_size: 100            # plans the store behind get_plan keeps, the oldest
                                    #   dropped first, >= 1
    plan_store_points: 200000       # trajectory points it keeps in all (10 plans of
                                    #   max_points), the oldest plans dropped first, >= 1
    max_points: 20000               # a plan of more trajectory points (duration /
                                    #   sample_period + 1) is refused before solving; with
                                    #   shortest, the duration found is checked, >= 2
    long_solve_queue: 2             # range plans (range_parameters) in the long-solve worker
                                    #   process at once, solving or waiting; more are
                                    #   refused (ask again later), >= 1 and below threads
                                    #   (each holds an executor thread while it waits)
    scenario_files: [""]            # extra scenario YAML files, served under their name
    joint_names: ["crane:cart", "beam:beam_cart", "joint:motor"]   # trajectory joint per plant
    tolerance: 1.0e-6               # live: TPBVP collocation tolerance, > 0
    time_limit: 60.0                # live: s per solve (a shortest request or a range plan: the
                                    #   whole of it), > 0; running out answers "unknown" (status
                                    #   time_limit), never a refusal
    # the verification gate: every plan is re-simulated on its planning model before it is
    # returned, and refused (success: false, with the figures) beyond these
    goal_tolerance: 1.0e-4          # live: m or rad, |end position - goal| at the window's end
    rest_tolerance: 1.0e-4          # live: m/s or rad/s, |end velocity|
    residual_tolerance: 0.01        # live: nominal residual / transient peak of a plan
    shaped_residual_tolerance: 0.5  # live: the same for a shaped baseline (EI leaves 5 % of
                                    #   the unshaped residual by design)
    threads: 4                      # executor threads (requests served at once), >= 1
    prebuild: ["crane:L1"]          # planned once at start-up in the background, so the first
                                    #   request finds it built: 'plant' (nominal) or
                                    #   'plant:P1,P2' (robust to P1, P2); [""]: none
