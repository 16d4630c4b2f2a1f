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

A plant of several inputs (``plant.n_inputs`` > 1, the hoist: cart and hoist) gives one
column per joint (``plant.joint_names``): positions, velocities and accelerations of shape
(T, joints), each joint's the integrals of its own reference from its own start, as
above (``joint(k)`` is joint k's one-joint samples).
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
    """Points of a trajectory; ``effort`` is None unless torque-driven.  One joint: 1-D
    arrays; several joints: positions, velocities and accelerations of shape (T, joints)."""

    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    effort: np.ndarray | None = None

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    @property
    def joints(self) -> int:
        """The number of joints (columns of the 2-D arrays; 1 for 1-D ones)."""
        for values in (self.positions, self.velocities, self.accelerations):
            if values is not None:
                arr = np.asarray(values)
                return 1 if arr.ndim == 1 else int(arr.shape[1])
        return 1

    def joint(self, k: int) -> "TrajectorySamples":
        """Joint ``k``'s one-joint samples (itself for a one-joint trajectory)."""
        if self.joints == 1 and np.asarray(self.positions).ndim != 2:
            return self

        def col(values):
            return None if values is None else np.asarray(values, float)[:, k]
        return TrajectorySamples(self.t, col(self.positions), col(self.velocities),
                                 col(self.accelerations))


def drive_lags(plant: Plant, pvals) -> tuple:
    """Each actuated drive's time constant (0 without a lag), in ``plant.actuated``'s
    order: from the lag state's own rate at rest, ``d a'/d a = -1/tau`` (the crane's and
    the beam's ``tau``; the hoist's ``tau`` and ``tau_h``)."""
    if not getattr(plant, "lag", True):
        return (0.0,) * len(plant.actuated)
    J = np.array(plant.rest_jacobian()(plant.rest_state(plant.home, pvals),
                                       np.zeros(plant.n_inputs), pvals))
    return tuple(0.0 if i is None else float(-1.0 / J[i, i]) for _, _, i in plant.actuated)


def reference_start(plant: Plant, plan):
    """The reference's position and velocity at t = 0 of an acceleration-driven plan:
    ``(y + tau y', y' + tau a)`` of its start state (``(start, 0)`` at rest), whose second
    derivative is v (``(y + tau y')'' = y'' + tau a' = v``); for several inputs, arrays
    of one value per joint, each with its own drive's tau (``drive_lags``)."""
    st = getattr(plan, "start_state", None)
    if plant.n_inputs > 1:
        if st is None:
            p0 = np.asarray(plan.start, float)
            return p0, np.zeros_like(p0)
        x = np.asarray(st.x, float)
        taus = drive_lags(plant, plant.parameter_vector(plan.parameters))
        p0 = np.array([x[ip] + tau * x[iv] for (ip, iv, _), tau in zip(plant.actuated, taus)])
        w0 = np.array([x[iv] + (tau * x[ia] if ia is not None else 0.0)
                       for (_, iv, ia), tau in zip(plant.actuated, taus)])
        return p0, w0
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
        if plant.n_inputs > 1:  # (T, joints): each joint from its own start
            tt = t[:, None]
            return TrajectorySamples(t, p0[None, :] + w0[None, :] * tt + pos(t),
                                     w0[None, :] + vel(t), v(t))
        return TrajectorySamples(t, p0 + w0 * t + pos(t), w0 + vel(t), v(t))
    pvals = plant.parameter_vector(plan.parameters)
    x = at["x"]
    u = at["v"]
    acc = np.array([plant.rhs_numeric(xi, ui, pvals)[plant.velocity_index]
                    for xi, ui in zip(x, u)])
    return TrajectorySamples(t, x[:, plant.position_index], x[:, plant.velocity_index],
                             acc, u)
