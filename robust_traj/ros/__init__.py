"""ROS 2 adapters over the core: the planner and plant nodes, conversions, the demo.

Only this subpackage imports rclpy and the message packages."""
