"""Simulation: the accurate re-simulation (solve_ivp), the compiled fixed-step stepper and
the plant simulator that executes trajectories one after another (the plant node's body
and every prediction)."""
