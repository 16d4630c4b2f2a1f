"""A reference profile v(t) of the actuated coordinate, whatever produced it (a plan, a
shaped profile): the interface the simulator, the metrics and the plots use.

A ``Reference`` has a ``duration`` (v = 0 outside [0, duration]), ``breakpoints`` (the
times where v or its derivative may jump: the simulator never steps across them),
``pieces`` (a finer partition on each interval of which v is smooth, for exact quadrature)
and vectorised ``accel`` (v), ``jerk`` (v', None where v is discontinuous inside the move),
``velocity`` and ``position`` of the rigid actuated coordinate.  ``ref(t)`` is v(t).
"""
from __future__ import annotations

import numpy as np


class Reference:
    """Base class; subclasses implement ``_accel`` and optionally the others."""

    name: str = "reference"
    duration: float
    breakpoints: np.ndarray
    continuous: bool = True  # v continuous on (0, duration)

    @property
    def pieces(self) -> np.ndarray:
        return self.breakpoints

    def _mask(self, t):
        t = np.asarray(t, float)
        return t, (t >= 0.0) & (t <= self.duration)

    def accel(self, t):
        t, inside = self._mask(t)
        return np.where(inside, self._accel(np.clip(t, 0.0, self.duration)), 0.0)

    def jerk(self, t):
        t, inside = self._mask(t)
        return np.where(inside, self._jerk(np.clip(t, 0.0, self.duration)), 0.0)

    def __call__(self, t):
        return float(self.accel(t)) if np.ndim(t) == 0 else self.accel(t)

    def _accel(self, t):
        raise NotImplementedError

    def _jerk(self, t):
        raise NotImplementedError

    def velocity(self, t):
        raise NotImplementedError

    def position(self, t):
        raise NotImplementedError


class PlanReference(Reference):
    """The reference of a planner result (``PlanResult``): a quartic per mesh interval,
    possibly jumping at 0 and tf (the lag's boundary layers)."""

    def __init__(self, plan, name=None):
        plan.require()
        self.plan = plan
        self.name = name or "TPBVP"
        self.duration = float(plan.duration)
        self.breakpoints = np.array([0.0, self.duration])
        self._poly = plan.v_poly
        self._dpoly = plan.v_poly.derivative()

    @property
    def pieces(self):
        return np.asarray(self.plan.t, float)

    def _accel(self, t):
        return self._poly(t)

    def _jerk(self, t):
        return self._dpoly(t)

    def _states(self, t, index):
        t = np.clip(np.asarray(t, float), 0.0, self.duration)
        return self.plan.at_time(t)["x"][..., index]

    def velocity(self, t):
        names = self.plan.state_names
        return self._states(t, names.index("dy") if "dy" in names else names.index("w1"))

    def position(self, t):
        names = self.plan.state_names
        idx = names.index("y") if "y" in names else names.index("q1")
        return self._states(t, idx)
