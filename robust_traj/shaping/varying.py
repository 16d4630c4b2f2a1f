"""A shaper whose impulse times follow a period that changes during the move (the hoist's
"re-tuned to the instantaneous length"), applied to the position of a rest-to-rest profile
so that the move still ends at rest at its distance.

With the base profile y0 (``profiles.PROFILES``: poly5, harmonic) of ``distance`` D over
[0, Tc], amplitudes A_i (summing to 1) and impulse times c_i T(t) (c_i fixed multiples of
the period T(t), ZVD: c = 0, 1/2, 1), the shaped position and its derivatives are

    y(t)   = sum_i A_i y0(u_i(t)),                   u_i(t) = t - c_i T(t)
    y'(t)  = sum_i A_i y0'(u_i) u_i'                  u_i'   = 1 - c_i T'(t)
    y''(t) = sum_i A_i [y0''(u_i) u_i'^2 + y0'(u_i) u_i'']    u_i'' = -c_i T''(t)

with y0 = 0 before 0 and D after Tc (its derivatives zero there).  With a constant T this
is the ordinary shaper (``profiles.ShapedProfile``).  Shaping the position rather than the
acceleration keeps the end exact: once every u_i is past Tc the position is D and the
speed and acceleration are zero, whereas sum_i A_i y0''(u_i(t)) would integrate to a
nonzero end speed when the times vary.  Each u_i must increase (c_i T' < 1); the move
ends at the time ``duration`` the caller gives, which must be where the last u_i reaches
Tc.  ``period(t)`` returns (T, T', T'') as arrays for array t.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from ..errors import InputError, check_number
from ..planning.reference import Reference
from .profiles import PROFILES, SWITCHES


class VaryingShapedProfile(Reference):
    """``kind`` moving ``distance`` in ``compressed`` s, shaped by amplitudes ``A`` at times
    ``multiples`` x ``period(t)``; the move lasts ``duration`` s (v = 0 after)."""

    def __init__(self, kind, distance, compressed, amplitudes, multiples, period,
                 duration, name=None):
        if kind not in PROFILES or kind in SWITCHES:
            known = ", ".join(k for k in PROFILES if k not in SWITCHES)
            raise InputError("profile", f"unknown profile {kind!r} for a time-varying "
                                        f"shaper; known: {known}")
        self.kind, self._f = kind, PROFILES[kind][0]
        self.continuous = PROFILES[kind][2]
        self.distance = check_number("distance", distance)
        self.compressed = check_number("compressed", compressed, positive=True)
        self.duration = check_number("duration", duration, positive=True)
        self.A = np.asarray(amplitudes, float)
        self.c = np.asarray(multiples, float)
        if self.A.shape != self.c.shape or abs(self.A.sum() - 1.0) > 1e-9:
            raise InputError("impulses", "amplitudes (summing to 1) and multiples must be "
                                         "equal-length lists")
        self.period = period
        self.name = name or f"time-varying shaper, {kind}"
        self._check_monotone()
        self.breakpoints = self._breakpoints()

    def _terms(self, t):
        """Per impulse (u, u', u''), each (n_impulses, len(t))."""
        T, dT, ddT = (np.asarray(z, float) for z in self.period(t))
        c = self.c[:, None]
        return t - c * T, 1.0 - c * dT, -c * ddT

    def _base(self, u):
        """(y0, y0', y0'', y0''') at u, with y0 = D after Tc and 0 before 0."""
        s = np.clip(u / self.compressed, 0.0, 1.0)
        pos, vel, acc, jerk = self._f(s, self.distance, self.compressed)
        inside = (u >= 0.0) & (u <= self.compressed)
        return (np.where(u > self.compressed, self.distance, np.where(inside, pos, 0.0)),
                np.where(inside, vel, 0.0), np.where(inside, acc, 0.0),
                np.where(inside, jerk, 0.0))

    def _check_monotone(self):
        t = np.linspace(0.0, self.duration, 2001)
        _, du, _ = self._terms(t)
        if np.min(du) <= 0.0:
            raise InputError("period", "the impulse times change faster than time "
                                       "(c_i T'(t) >= 1): the shaped profile folds back")
        u, _, _ = self._terms(np.array([self.duration]))
        if np.min(u) < self.compressed - 1e-9:
            raise InputError("duration", f"{self.duration:g} s ends before the last "
                                         "shaped impulse's profile does")

    def _breakpoints(self):
        """0, duration and where some u_i(t) crosses 0 or Tc (the base profile's ends)."""
        pts = [0.0, self.duration]
        for i in range(len(self.c)):
            for edge in (0.0, self.compressed):
                g = lambda t, i=i, e=edge: float(self._terms(np.array([t]))[0][i, 0]) - e
                if g(0.0) < 0.0 < g(self.duration):
                    pts.append(brentq(g, 0.0, self.duration, xtol=1e-14))
        return np.unique(np.round(pts, 12))

    def position(self, t):
        t = np.atleast_1d(np.asarray(t, float))
        u, _, _ = self._terms(t)
        return np.sum(self.A[:, None] * self._base(u)[0], axis=0)

    def velocity(self, t):
        t = np.atleast_1d(np.asarray(t, float))
        u, du, _ = self._terms(t)
        return np.sum(self.A[:, None] * self._base(u)[1] * du, axis=0)

    def _accel(self, t):
        t = np.atleast_1d(np.asarray(t, float))
        u, du, ddu = self._terms(t)
        _, vel, acc, _ = self._base(u)
        return np.sum(self.A[:, None] * (acc * du**2 + vel * ddu), axis=0)

    def accel(self, t):
        scalar = np.ndim(t) == 0
        t, inside = self._mask(t)
        out = np.where(inside, self._accel(np.clip(t, 0.0, self.duration)), 0.0)
        return float(out[0]) if scalar else out.reshape(np.shape(t))

    def __call__(self, t):
        return self.accel(t)
