"""Rest-to-rest profiles (harmonic, poly5, bangbang), shaped by an impulse sequence and
compressed so that the shaped move still takes ``tf``.

With s = t / Tc on [0, 1] and the displacement D, the unshaped profiles are

    harmonic  y = D/2 (1 - cos pi s)          y'' = D pi^2 / (2 Tc^2) cos(pi s)   (jumps at 0, Tc)
    poly5     y = D (10 s^3 - 15 s^4 + 6 s^5)  y'' = D / Tc^2 (60 s - 180 s^2 + 120 s^3)
    bangbang  y = 2 D s^2 (s < 1/2),  D (1 - 2 (1 - s)^2) (s >= 1/2)
              y'' = +-4 D / Tc^2             (the rigid time-optimal move; jumps at 0, Tc/2, Tc)

The shaped reference is the convolution with the impulses (A_i, t_i):

    v(t) = sum_i A_i a0(t - t_i),   a0 = 0 outside [0, Tc],   Tc = tf - t_n

so the move ends at tf = Tc + t_n (t_n the shaper's delay, its last impulse time).  The
breakpoints are every t_i and t_i + Tc, and t_i + f Tc for a profile's interior switches f
(``SWITCHES``: bangbang's 1/2): v is smooth between them (and jumps at them for the
harmonic and bangbang profiles, whose jerk is then not defined).  Amplitudes A_i >= 0
summing to 1 keep |v| within the base profile's peak: |v| <= sum_i A_i max |a0|.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputError, check_number
from ..planning.reference import Reference


def _harmonic(s, D, Tc):
    """(position, velocity, acceleration, jerk) of the harmonic profile at s in [0, 1]."""
    c, n = np.cos(np.pi * s), np.sin(np.pi * s)
    return (D / 2 * (1 - c), D * math.pi / (2 * Tc) * n, D * math.pi**2 / (2 * Tc**2) * c,
            -D * math.pi**3 / (2 * Tc**3) * n)


def _poly5(s, D, Tc):
    """(position, velocity, acceleration, jerk) of the quintic profile at s in [0, 1]."""
    return (D * (10 * s**3 - 15 * s**4 + 6 * s**5), D / Tc * (30 * s**2 - 60 * s**3 + 30 * s**4),
            D / Tc**2 * (60 * s - 180 * s**2 + 120 * s**3),
            D / Tc**3 * (60 - 360 * s + 360 * s**2))


def _harmonic_accel(s, D, Tc):
    return D * math.pi**2 / (2 * Tc**2) * math.cos(math.pi * s)


def _poly5_accel(s, D, Tc):
    return D / Tc**2 * s * (60 - 180 * s + 120 * s * s)


def _bangbang(s, D, Tc):
    """(position, velocity, acceleration, jerk) of the bang-bang profile at s in [0, 1]."""
    first = s < 0.5
    a = 4 * D / Tc**2
    return (np.where(first, 2 * D * s * s, D * (1 - 2 * (1 - s) ** 2)),
            np.where(first, a * Tc * s, a * Tc * (1 - s)), np.where(first, a, -a),
            np.zeros_like(s))


def _bangbang_accel(s, D, Tc):
    return 4 * D / Tc**2 if s < 0.5 else -4 * D / Tc**2


# name: (function, scalar acceleration, acceleration continuous at the ends)
PROFILES = {"harmonic": (_harmonic, _harmonic_accel, False),
            "poly5": (_poly5, _poly5_accel, True),
            "bangbang": (_bangbang, _bangbang_accel, False)}
# the fractions s of the compressed time where a profile's acceleration jumps inside
SWITCHES = {"bangbang": (0.5,)}


class ShapedProfile(Reference):
    """The profile ``kind`` moving ``distance`` in ``duration`` s, shaped by the impulses
    (A, T); A = [1], T = [0] is the unshaped profile."""

    def __init__(self, kind, distance, duration, amplitudes=(1.0,), times=(0.0,),
                 sample_period=None, name=None):
        if kind not in PROFILES:
            raise InputError("profile", f"unknown profile {kind!r}; known: {', '.join(PROFILES)}")
        self.kind = kind
        self._f, self._f_scalar, smooth_ends = PROFILES[kind]
        self.distance = check_number("distance", distance)
        self.duration = check_number("duration", duration, positive=True)
        A, T = np.asarray(amplitudes, float), np.asarray(times, float)
        if A.shape != T.shape or A.ndim != 1 or not len(A):
            raise InputError("impulses", "amplitudes and times must be equal-length 1-D lists")
        if abs(A.sum() - 1.0) > 1e-9:
            raise InputError("impulses", f"amplitudes must sum to 1, got {A.sum():.12g}")
        if sample_period is not None:
            ts = check_number("sample_period", sample_period, positive=True)
            n = self.duration / ts
            if abs(n - round(n)) > 1e-6:
                raise InputError("sample_period", f"{ts:g} s does not divide the motion "
                                 f"time {self.duration:g} s")
        self.A, self.T = A, T - T[0]
        self._impulses = [(float(a), float(t)) for a, t in zip(self.A, self.T)]
        self.delay = float(self.T[-1])
        self.compressed = self.duration - self.delay
        if self.compressed <= 0:
            raise InputError("duration", f"{self.duration:g} s is not longer than the "
                             f"shaper's delay {self.delay:.4g} s")
        self.continuous = smooth_ends
        self.name = name or kind
        inner = [self.T + f * self.compressed for f in SWITCHES.get(kind, ())]
        self.breakpoints = np.unique(np.round(np.concatenate(
            [[0.0, self.duration], self.T, self.T + self.compressed, *inner]), 12))

    def _sum(self, t, which):
        t = np.asarray(t, float)
        out = np.zeros_like(t)
        for a, ti in zip(self.A, self.T):
            s = (t - ti) / self.compressed
            inside = (s >= 0) & (s <= 1)
            val = self._f(np.clip(s, 0.0, 1.0), self.distance, self.compressed)[which]
            if which == 0:  # position holds D after the end
                val = np.where(s > 1, self.distance, val)
                inside = s >= 0
            out = out + a * np.where(inside, val, 0.0)
        return out

    def _accel(self, t):
        return self._sum(t, 2)

    def __call__(self, t):
        if np.ndim(t):
            return self.accel(t)
        t = float(t)  # the simulator's scalar path, in plain floats
        if not 0.0 <= t <= self.duration:
            return 0.0
        out, Tc = 0.0, self.compressed
        for a, ti in self._impulses:
            s = (t - ti) / Tc
            if 0.0 <= s <= 1.0:
                out += a * self._f_scalar(s, self.distance, Tc)
        return out

    def _jerk(self, t):
        return self._sum(t, 3)

    def position(self, t):
        return self._sum(t, 0)

    def velocity(self, t):
        return self._sum(t, 1)


def shaped_profile(kind, shaper_name, modes, distance, duration, sample_period=0.001,
                   name=None, **shaper_options):
    """``kind`` (harmonic, poly5, bangbang) shaped by a ``shaper_name`` shaper per mode of ``modes``
    ((omega rad/s, zeta) pairs), impulse times rounded to ``sample_period``, compressed to
    keep ``duration``."""
    from .shapers import design
    A, T = design(shaper_name, modes, sample_period, **shaper_options)
    return ShapedProfile(kind, distance, duration, A, T, sample_period=sample_period,
                         name=name or f"{shaper_name.upper()}, {kind}")
