"""A plan as sampled trajectory points (what ``JointTrajectory`` carries).

Sampling (``sample_plan``), for a plant driven by an acceleration reference v(t):
accelerations are v(t), with one-sided limits at the ends where v jumps; velocities and
positions are its exact integrals, ``w(t) = int_0^t v``, ``p(t) = start + int_0^t w``,
so the last point is at the goal with zero velocity (for the lagged plant ``int v = y' +
tau a`` and ``int int v = y + tau y'``, both at rest at tf).  For a torque-driven plant
(the joint) positions, velocities and accelerations are those of the actuated coordinate
from the planned states, and ``effort`` is the torque reference.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..models.base import Plant
from ..planning.result import PlanResult, sample_times
from ..shaping.shaped_plan import ShapedPlan


def acceleration_driven(plant: Plant) -> bool:
    """True when the plant's input is an acceleration reference (crane, beam), False when
    it is a torque (joint)."""
    return plant.input_name.startswith("acceleration")


@dataclass
class TrajectorySamples:
    """Points of a one-joint trajectory; ``effort`` is None unless torque-driven."""

    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    effort: np.ndarray | None = None

    @property
    def duration(self) -> float:
        return float(self.t[-1])


def sample_plan(plant: Plant, plan: PlanResult | ShapedPlan, dt: float) -> TrajectorySamples:
    """Points of ``plan`` every ``dt`` from 0 to its duration (module docstring); for a
    shaped move, exact from its profile's closed forms (its v is one-sided at the ends,
    where a harmonic profile jumps)."""
    if isinstance(plan, ShapedPlan):
        t = sample_times(plan.duration, dt)
        ref = plan.reference
        return TrajectorySamples(t, plan.start + ref.position(t), ref.velocity(t),
                                 ref.accel(t))
    t, at = plan.sample(dt)
    if acceleration_driven(plant):
        v = plan.v_poly
        vel = v.antiderivative(1)
        pos = v.antiderivative(2)
        return TrajectorySamples(t, plan.start + pos(t), vel(t), v(t))
    pvals = plant.parameter_vector(plan.parameters)
    x = at["x"]
    u = at["v"]
    acc = np.array([plant.rhs_numeric(xi, ui, pvals)[plant.velocity_index]
                    for xi, ui in zip(x, u)])
    return TrajectorySamples(t, x[:, plant.position_index], x[:, plant.velocity_index],
                             acc, u)
