"""ROS 2 adapters over the core: the planner, plant and recorder nodes (wiring only),
message conversions, parameters, QoS, the shutdown path, execute_plan.

With ``robust_traj.apps.demo`` (which starts nodes), the only modules importing rclpy."""
