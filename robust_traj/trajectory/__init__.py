"""Trajectories: a plan as sampled points (what a JointTrajectory carries) and the
reference a plant rebuilds from such points."""
