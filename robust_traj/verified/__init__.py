"""Planners that verify by re-simulation: the range plan (``range_planner``), whose
exchange loop re-simulates the plant over the range and adds the worst values."""
