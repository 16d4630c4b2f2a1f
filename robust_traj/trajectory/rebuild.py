"""The reference a plant applies when it executes sampled trajectory points.

Between two points with position, velocity and acceleration the position is the quintic
that matches all six values (as ros2_control's joint trajectory controller does), so the
applied acceleration is its cubic second derivative; a torque reference (``effort``) is
the not-a-knot cubic spline through the points (linear with fewer than four).  Outside
[t_0, t_N] the reference is zero.  ``state(t)`` gives the quintic's position, velocity and
acceleration at any time (also for a torque-driven plant, whose points describe the
motor coordinate): where a replacement must join the running move.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline, PPoly

from .refusals import INVALID, Refusal
from .sampling import TrajectorySamples


class SampledReference:
    """The input a plant applies when it executes ``samples``: per interval a cubic in the
    local time s = t - t_k, ``coefficients[k] = (c0, c1, c2, c3)``."""

    def __init__(self, samples: TrajectorySamples, use_effort: bool):
        t = np.asarray(samples.t, float)
        if t.ndim != 1 or len(t) < 2:
            raise Refusal(INVALID, "needs at least two points")
        h = np.diff(t)
        if not np.all(h > 0):
            raise Refusal(INVALID, "time_from_start must increase strictly")
        self.t = t
        self.use_effort = bool(use_effort)
        c = np.zeros((len(h), 4))
        self._quintic = None  # per interval (p0, w0, a0, q3, q4, q5), when the points have all
        if all(getattr(samples, n) is not None
               for n in ("positions", "velocities", "accelerations")):
            self._quintic = _quintics(samples, h)
        if use_effort:
            e = np.asarray(samples.effort, float)
            if len(e) >= 4 and np.all(np.isfinite(e)):
                c[:] = CubicSpline(t, e, bc_type="not-a-knot").c[::-1].T
            else:
                c[:, 0] = e[:-1]
                c[:, 1] = np.diff(e) / h
        else:
            if self._quintic is None:
                raise Refusal(INVALID, "every point needs position, velocity and "
                                       "acceleration")
            _, _, a0, q3, q4, q5 = self._quintic
            c[:, 0] = a0
            c[:, 1] = 6 * q3
            c[:, 2] = 12 * q4
            c[:, 3] = 20 * q5
        if not np.all(np.isfinite(c)):
            raise Refusal(INVALID, "non-finite positions, velocities, accelerations or "
                                   "efforts")
        self.coefficients = c
        self._poly = PPoly(c[:, ::-1].T.copy(), t)

    @property
    def start(self) -> float:
        return float(self.t[0])

    @property
    def end(self) -> float:
        return float(self.t[-1])

    @property
    def has_state(self) -> bool:
        """True when the points carry positions, velocities and accelerations (``state``)."""
        return self._quintic is not None

    def state(self, t: float) -> tuple[float, float, float]:
        """(position, velocity, acceleration) of the points' quintic at ``t`` (the
        trajectory's time, clamped to [t_0, t_N]): for an acceleration-driven plant the
        reference p_ref, w_ref and the applied acceleration; for a torque-driven one the
        motor coordinate the points describe.  ValueError without positions, velocities
        and accelerations."""
        if self._quintic is None:
            raise ValueError("the points have no positions, velocities and accelerations")
        tt = min(max(float(t), self.t[0]), self.t[-1])
        k = int(np.clip(np.searchsorted(self.t, tt, side="right") - 1, 0, len(self.t) - 2))
        s = tt - self.t[k]
        p0, w0, a0, q3, q4, q5 = (float(v[k]) for v in self._quintic)
        p = p0 + s * (w0 + s * (a0 / 2 + s * (q3 + s * (q4 + s * q5))))
        w = w0 + s * (a0 + s * (3 * q3 + s * (4 * q4 + s * 5 * q5)))
        a = a0 + s * (6 * q3 + s * (12 * q4 + s * 20 * q5))
        return p, w, a

    def __call__(self, t):
        """The reference at ``t`` (zero outside the trajectory)."""
        tt = np.asarray(t, float)
        out = self._poly(np.clip(tt, self.t[0], self.t[-1]))
        return np.where((tt < self.t[0]) | (tt > self.t[-1]), 0.0, out)


def _quintics(samples: TrajectorySamples, h: np.ndarray):
    """Per interval (p0, w0, a0, q3, q4, q5) of p(s) = p0 + w0 s + a0 s^2/2 + q3 s^3 +
    q4 s^4 + q5 s^5, the quintic meeting p, w, a at both of its points."""
    p, w, a = (np.asarray(x, float) for x in
               (samples.positions, samples.velocities, samples.accelerations))
    w0, w1, a0, a1 = w[:-1], w[1:], a[:-1], a[1:]
    A = p[1:] - p[:-1] - w0 * h - a0 * h**2 / 2
    B = w1 - w0 - a0 * h
    C = a1 - a0
    q3 = (20 * A - 8 * B * h + C * h**2) / (2 * h**3)
    q4 = (-30 * A + 14 * B * h - 2 * C * h**2) / (2 * h**4)
    q5 = (12 * A - 6 * B * h + C * h**2) / (2 * h**5)
    return p[:-1], w0, a0, q3, q4, q5


class JointsReference:
    """The references of a trajectory of several joints (``TrajectorySamples`` with 2-D
    arrays; acceleration-driven, one input per joint): joint k's ``SampledReference``
    in ``joints[k]``, and per interval the joints' cubics one after the other,
    ``coefficients[k] = (c0, c1, c2, c3)`` of joint 0, then of joint 1, ... (what the
    fixed-step plant of several inputs takes)."""

    use_effort = False

    def __init__(self, samples: TrajectorySamples):
        n = samples.joints
        self.joints = tuple(SampledReference(samples.joint(k), False) for k in range(n))
        self.t = self.joints[0].t
        self.coefficients = np.hstack([j.coefficients for j in self.joints])

    @property
    def start(self) -> float:
        return float(self.t[0])

    @property
    def end(self) -> float:
        return float(self.t[-1])

    @property
    def has_state(self) -> bool:
        return True

    def state(self, t: float):
        """(positions, velocities, accelerations) of the joints' quintics at ``t``, each an
        array of one value per joint."""
        p, w, a = zip(*(j.state(t) for j in self.joints))
        return np.array(p), np.array(w), np.array(a)

    def __call__(self, t):
        """The references at ``t``, shape ``t.shape + (joints,)`` (zero outside)."""
        return np.stack([j(t) for j in self.joints], axis=-1)
