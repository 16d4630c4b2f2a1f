"""Applications: the ``robust-traj`` command line and the end-to-end ROS demo."""
