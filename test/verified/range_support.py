"""The range tests' independent re-simulation: solve_ivp (DOP853, rtol 1e-10) through
the numpy model (``simulate_batch``), never the planner's figures nor its compiled
re-simulation."""
import numpy as np

from robust_traj.measures.sway import sway_figures
from robust_traj.models.scenarios import load_scenario
from robust_traj.simulation.simulate import simulate_batch

CRANE = load_scenario("crane")


def independent_residuals(reference, duration, breakpoints, factors, name="L1",
                          sc=CRANE):
    """Residual peak of the move ``reference`` on the scenario's plant with ``name`` x
    every factor, by solve_ivp through the numpy model."""
    plant = sc.plant()
    p0 = plant.parameter_vector(sc.parameters)
    P = np.tile(p0, (len(factors), 1))
    P[:, plant.parameter_names.index(name)] *= factors
    sway = plant.cost_sway
    t, Y = simulate_batch(plant, P, reference, duration,
                          t_end=duration + sc.residual_window,
                          x0=plant.rest_state(sc.start, p0), dt=2.5e-4,
                          breakpoints=breakpoints, outputs=lambda X: plant.sway_numeric(
                              X.transpose(1, 0, 2), sway, P.T[:, :, None])[:, None, :])
    return np.array([sway_figures(t, Y[k, 0], duration, sc.residual_window).residual_peak
                     for k in range(len(factors))])
