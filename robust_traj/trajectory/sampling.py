"""A plan as sampled trajectory points (what ``JointTrajectory`` carries).

Sampling (``sample_plan``), for a plant driven by an acceleration reference v(t):
accelerations are v(t), with one-sided limits at the ends where v jumps; velocities and
positions are its exact integrals, ``w(t) = w_0 + int_0^t v``, ``p(t) = p_0 + int_0^t w``
(``p_0 = start``, ``w_0 = 0`` from rest; a re-plan's from its start state,
``reference_start``),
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


def reference_start(plant: Plant, plan) -> tuple[float, float]:
    """The reference's position and velocity at t = 0 of an acceleration-driven plan:
    ``(y + tau y', y' + tau a)`` of its start state (``(start, 0)`` at rest), whose second
    derivative is v (``(y + tau y')'' = y'' + tau a' = v``)."""
    st = getattr(plan, "start_state", None)
    if st is None:
        return plan.start, 0.0
    x = st.x
    y, w = float(x[plant.position_index]), float(x[plant.velocity_index])
    if not plant.lag:
        return y, w
    tau = float(plant.parameter_vector(plan.parameters)[plant.parameter_names.index("tau")])
    return y + tau * w, w + tau * float(x[plant.input_index])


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
        p0, w0 = reference_start(plant, plan)
        return TrajectorySamples(t, p0 + w0 * t + pos(t), w0 + vel(t), v(t))
    pvals = plant.parameter_vector(plan.parameters)
    x = at["x"]
    u = at["v"]
    acc = np.array([plant.rhs_numeric(xi, ui, pvals)[plant.velocity_index]
                    for xi, ui in zip(x, u)])
    return TrajectorySamples(t, x[:, plant.position_index], x[:, plant.velocity_index],
                             acc, u)
