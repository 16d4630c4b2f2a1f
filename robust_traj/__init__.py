"""robust_traj: robust rest-to-rest motion planning for underactuated machines.

The core (models, planning, evaluation) is free of ROS; ``robust_traj.ros`` holds the
thin ROS 2 adapters.
"""

__version__ = "0.1.0"
