"""The time-varying shaper (shaping.varying): the ordinary shaper at a constant period,
and a rest-to-rest move of exactly its distance when the period varies."""
import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from robust_traj.errors import InputError
from robust_traj.shaping.profiles import ShapedProfile
from robust_traj.shaping.shapers import zvd
from robust_traj.shaping.varying import VaryingShapedProfile

C_ZVD = (0.0, 0.5, 1.0)


def test_a_constant_period_is_the_ordinary_shaper():
    """With T constant the profile is ShapedProfile's ZVD-shaped poly5, to rounding."""
    T = 1.7
    A, times = zvd(2 * math.pi / T)
    const = lambda t: (np.full(np.shape(t), T), np.zeros(np.shape(t)), np.zeros(np.shape(t)))
    vs = VaryingShapedProfile("poly5", 0.3, 3.0 - T, A, C_ZVD, const, 3.0)
    ref = ShapedProfile("poly5", 0.3, 3.0, A, times)
    t = np.linspace(-0.1, 3.1, 6401)
    assert np.max(np.abs(vs.accel(t) - ref.accel(t))) < 1e-14
    assert np.max(np.abs(vs.position(t) - ref.position(t))) < 1e-14
    assert vs.breakpoints == pytest.approx(ref.breakpoints, abs=1e-12)


def _falling_period(T0=2.0, T1=1.6, tf=3.5):
    """T(t) from T0 to T1 along a poly5 over [0, tf], with its derivatives."""
    def period(t):
        s = np.clip(np.asarray(t, float), 0.0, tf) / tf
        d = T1 - T0
        return (T0 + d * (10 * s**3 - 15 * s**4 + 6 * s**5),
                d / tf * (30 * s**2 - 60 * s**3 + 30 * s**4),
                d / tf**2 * (60 * s - 180 * s**2 + 120 * s**3))
    return period, tf - T1, tf


def test_a_varying_period_ends_at_rest_at_the_distance():
    """The acceleration integrates (trapezoid, 20 us) to the speed and the position of
    the shaped position's closed form, and the move ends at rest at D = 0.3: speed and
    acceleration zero after tf, position D; the velocity the derivative of the position."""
    period, Tc, tf = _falling_period()
    vs = VaryingShapedProfile("poly5", 0.3, Tc, [0.25, 0.5, 0.25], C_ZVD, period, tf)
    t = np.linspace(0.0, tf, 175001)
    v = cumulative_trapezoid(vs.accel(t), t, initial=0.0)
    y = cumulative_trapezoid(v, t, initial=0.0)
    assert np.max(np.abs(v - vs.velocity(t))) < 1e-9
    assert np.max(np.abs(y - vs.position(t))) < 1e-9
    assert vs.position(tf)[0] == pytest.approx(0.3, abs=1e-15)
    assert abs(vs.velocity(tf)[0]) < 1e-15 and abs(vs.accel(tf)) < 1e-12
    h = 1e-6
    tt = np.linspace(0.1, tf - 0.1, 50)
    fd = (vs.position(tt + h) - vs.position(tt - h)) / (2 * h)
    assert np.max(np.abs(fd - vs.velocity(tt))) < 1e-8


def test_a_fold_or_a_short_duration_is_refused():
    """Times changing faster than time (c T' >= 1), or a duration before the last
    impulse's profile ends, are InputError."""
    period, Tc, tf = _falling_period()
    fast = lambda t: (2.0 + 2.5 * np.asarray(t), np.full(np.shape(t), 2.5),
                      np.zeros(np.shape(t)))
    with pytest.raises(InputError, match="faster than time"):
        VaryingShapedProfile("poly5", 0.3, 1.0, [0.25, 0.5, 0.25], C_ZVD, fast, 2.0)
    with pytest.raises(InputError, match="ends before"):
        VaryingShapedProfile("poly5", 0.3, Tc, [0.25, 0.5, 0.25], C_ZVD, period, tf - 0.1)
