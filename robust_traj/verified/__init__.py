"""Planners that verify over a range: the range plan (``range_planner``), whose QP holds
every plant of the range's fine grid, and its bound before solving (``range_bound``)."""
