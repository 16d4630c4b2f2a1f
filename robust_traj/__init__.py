"""robust_traj: robust rest-to-rest motion planning for underactuated machines.

Packages, in the order the data flows (each imports only those before it): ``measures``
(the yardstick), ``models``, ``planning`` and ``shaping``, ``trajectory``, ``simulation``,
``service``; beside them ``bags`` and ``studies`` (offline); on top the ROS adapters
(``ros``, the only ones importing rclpy) and the applications (``apps``).
"""

__version__ = "0.1.0"
