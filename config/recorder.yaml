# Parameters of bag_recorder (ros2 run robust_traj bag_recorder --ros-args --params-file ...).
# All read-only: set them here or with -p at start-up.
bag_recorder:
  ros__parameters:
    output: ""                      # bag directory, must not exist ("" = rosbag2_<date>)
    storage: mcap                   # mcap or sqlite3
    topics: ["plans", "sway", "joint_states", "move_summary"]   # relative to the namespace
    depth: 20000                    # history of the best-effort subscriptions (samples), >= 1
    drain_time: 0.3                 # s: at stop, take what is queued until quiet this long (at most 5 s)
