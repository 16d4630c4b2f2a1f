"""The bang-bang base profile (``profiles``, kind ``bangbang``): the rigid time-optimal
move +-4 D / Tc^2, its interior switch a breakpoint of every shaped copy, the shaped peak
within the base's (positive impulses), and no residual on a linear pendulum when shaped
at its frequency."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from robust_traj.errors import InputError
from robust_traj.measures.metrics import reference_metrics
from robust_traj.shaping.profiles import ShapedProfile
from robust_traj.shaping.shapers import shaper
from robust_traj.shaping.varying import VaryingShapedProfile


def test_rigid_move_and_switch():
    ref = ShapedProfile("bangbang", 0.3, 1.5)
    t = np.linspace(0, 1.5, 3001)
    a = 4 * 0.3 / 1.5**2
    assert np.allclose(ref.accel(t[t < 0.75]), a) and np.allclose(ref.accel(t[t > 0.75]), -a)
    assert float(ref.position(1.5)) == pytest.approx(0.3, abs=1e-15)
    assert float(ref.velocity(1.5)) == pytest.approx(0.0, abs=1e-15)
    assert float(ref.position(0.75)) == pytest.approx(0.15, abs=1e-15)
    assert np.allclose(np.gradient(ref.position(t), t)[1:-1], ref.velocity(t)[1:-1], atol=2e-4)
    assert 0.75 in ref.breakpoints
    assert reference_metrics(ref)["v_max"] == pytest.approx(a, rel=1e-9)
    assert ref(0.5) == pytest.approx(a) and ref(1.0) == pytest.approx(-a)


def test_shaped_switches_and_peak():
    A, T = shaper("EI2", 3.64)
    ref = ShapedProfile("bangbang", 0.3, 1.55 + T[-1], A, T)
    assert np.all(np.isin(np.round(T + 1.55 / 2, 12), ref.breakpoints))
    t = np.linspace(0, ref.duration, 200001)
    assert np.max(np.abs(ref.accel(t))) <= 4 * 0.3 / 1.55**2 * (1 + 1e-12)
    assert float(ref.position(ref.duration)) == pytest.approx(0.3, abs=1e-14)


def test_no_residual_of_a_shaped_linear_pendulum():
    w = 3.0

    def residual(ref):
        f = lambda t, x: [x[1], -w * w * x[0] - float(ref(t))]  # noqa: E731
        x = [0.0, 0.0]
        for a, b in zip(ref.breakpoints[:-1], ref.breakpoints[1:]):
            x = solve_ivp(f, (a, b), x, rtol=1e-12, atol=1e-14, method="DOP853").y[:, -1]
        return math.hypot(x[0], x[1] / w)

    assert residual(ShapedProfile("bangbang", 1.0, 1.7)) > 1e-2
    for name in ("ZV", "EI2"):
        A, T = shaper(name, w)
        assert residual(ShapedProfile("bangbang", 1.0, 1.7 + T[-1], A, T)) < 1e-9


def test_not_for_the_varying_shaper():
    with pytest.raises(InputError, match="profile"):
        VaryingShapedProfile("bangbang", 0.3, 2.0, [0.5, 0.5], [0, 0.5],
                             lambda t: (np.ones_like(t), 0 * t, 0 * t), 3.0)
