"""The library's front door: ``robust_traj.plan`` and its result (``api.library``)."""
