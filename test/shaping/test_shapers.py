"""Shaper identities: amplitudes, zero vibration at the design frequency (formula and a
simulated linear model), delays, insensitivity bands; shaped profiles vs Table 1."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from robust_traj.shaping.profiles import ShapedProfile, shaped_profile
from robust_traj.shaping.shapers import (SHAPERS, cascade, design, residual_vibration,
                                           round_times, shaper)
from robust_traj.errors import InputError
from robust_traj.models import Crane
from robust_traj.models.modes import linearised_modes

W = 2 * math.pi  # 1 Hz


@pytest.mark.parametrize("name", list(SHAPERS))
@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.2])
def test_amplitudes_sum_to_one_and_vibration_at_design(name, zeta):
    A, T = shaper(name, W, zeta)
    assert A.sum() == pytest.approx(1.0, abs=1e-12)
    assert T[0] == 0 and np.all(np.diff(T) > 0)
    expected = 0.05 if name in ("EI", "EI3") else 0.0
    assert residual_vibration(A, T, W, zeta) == pytest.approx(expected, abs=1e-9)


def test_ei_has_zero_slope_at_design_and_custom_tolerance():
    for zeta in (0.0, 0.1):
        A, T = shaper("EI", W, zeta, vtol=0.1)
        h = 1e-5 * W
        slope = (residual_vibration(A, T, W + h, zeta) - residual_vibration(A, T, W - h, zeta))
        assert abs(slope / (2 * h) * W) < 1e-6
        assert residual_vibration(A, T, W, zeta) == pytest.approx(0.1, abs=1e-9)


@pytest.mark.parametrize("name,delay", [("ZV", 0.5), ("ZVD", 1.0), ("EI", 1.0),
                                        ("NZV", 1 / 3), ("EI2", 1.5), ("EI3", 2.0)])
def test_delays_in_periods(name, delay):
    assert shaper(name, W)[1][-1] == pytest.approx(delay, abs=1e-12)


def band(name, vtol=0.05):
    """Width of the frequency band (as a fraction of the design frequency) with V <= vtol."""
    A, T = shaper(name, W)
    r = np.linspace(0.5, 1.5, 200001)
    ok = residual_vibration(A, T, W * r) <= vtol + 1e-12
    inside = r[ok & (np.abs(r - 1) < 0.5)]
    # the contiguous band around r = 1
    i = np.searchsorted(r, 1.0)
    lo = i
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    hi = i
    while hi < len(r) - 1 and ok[hi + 1]:
        hi += 1
    assert len(inside)
    return r[hi] - r[lo]


def test_insensitivity_bands_hand_computed():
    # ZV: V = |cos(pi r/2)| <= 0.05  ->  r in 1 +- (1 - 2 acos(0.05)/pi)
    assert band("ZV") == pytest.approx(2 * (1 - 2 * math.acos(0.05) / math.pi), abs=1e-4)
    # ZVD: V = cos^2(pi r/2)
    assert band("ZVD") == pytest.approx(2 * (1 - 2 * math.acos(math.sqrt(0.05)) / math.pi),
                                        abs=1e-4)
    # EI: V = |(1+V)/2 cos(pi r) + (1-V)/2|, the band edges where it equals +V
    edge = math.acos((3 * 0.05 - 1) / 1.05) / math.pi
    assert band("EI") == pytest.approx(2 * (1 - edge), abs=1e-4)
    assert band("NZV") < band("ZV") < band("ZVD") < band("EI")


def test_zero_residual_of_a_simulated_linear_oscillator():
    """A shaped poly5 move of a linear pendulum (theta'' + w^2 theta = -a) leaves no
    residual swing when the shaper is designed at w; the unshaped move does."""
    w = 3.0

    def residual(ref):
        f = lambda t, x: [x[1], -w * w * x[0] - float(ref(t))]
        x = [0.0, 0.0]
        for a, b in zip(ref.breakpoints[:-1], ref.breakpoints[1:]):
            x = solve_ivp(f, (a, b), x, rtol=1e-12, atol=1e-14, method="DOP853").y[:, -1]
        return math.hypot(x[0], x[1] / w)

    plain = residual(ShapedProfile("poly5", 1.0, 2.0))
    assert plain > 1e-3
    for name in ("ZV", "ZVD", "NZV"):
        A, T = shaper(name, w)
        assert residual(ShapedProfile("poly5", 1.0, 2.0 + T[-1], A, T)) < 1e-9 * plain * 1e3


def test_cascade_and_rounding():
    A, T = cascade(([0.5, 0.5], [0.0, 1.0]), ([0.5, 0.5], [0.0, 1.0]))
    assert np.allclose(A, [0.25, 0.5, 0.25]) and np.allclose(T, [0, 1, 2])
    assert np.allclose(round_times([0.0004, 0.0016, 0.5754], 0.001), [0.0, 0.002, 0.575])
    A, T = design("NZV", [(3.64, 0.0), (9.02, 0.0)], 0.001)
    assert len(A) == 9 and A.sum() == pytest.approx(1.0)
    assert np.allclose(T / 0.001, np.round(T / 0.001))


def test_crane_cascade_delays():
    """Paper: 0.808 s (NZV) and, in the text, 1.789 s (ZVD); the cascade's ZVD delay is
    T1 + T2 = 2.423 s, which is what reproduces Table 1 (docs/method.md)."""
    modes = linearised_modes(Crane())
    assert design("NZV", modes, 0.001)[1][-1] == pytest.approx(0.807, abs=1.5e-3)
    assert design("ZVD", modes, 0.001)[1][-1] == pytest.approx(2.423, abs=1e-9)


@pytest.mark.parametrize("label,peak,jerk_peak", [
    ("NZV, harmonic", 0.308, None), ("NZV, poly5", 0.214, 1.703),
    ("ZVD, harmonic", 0.704, None), ("ZVD, poly5", 0.706, 20.693)])
def test_table1_peak_accelerations_within_1pct(label, peak, jerk_peak):
    from robust_traj.measures.metrics import reference_metrics
    sh, kind = (s.strip() for s in label.split(","))
    ref = shaped_profile(kind, sh, linearised_modes(Crane()), 0.3, 3.0, 0.001)
    m = reference_metrics(ref)
    assert m["v_max"] == pytest.approx(peak, rel=0.01)
    if jerk_peak is None:
        assert m["jerk_max"] is None  # the harmonic profile jumps: no jerk
    else:
        assert m["jerk_max"] == pytest.approx(jerk_peak, rel=0.01)
    assert float(ref.position(3.0)) == pytest.approx(0.3, abs=1e-12)
    assert abs(float(ref.velocity(3.0))) < 1e-12


def test_bad_input():
    with pytest.raises(InputError, match="shaper"):
        shaper("ZVDD", W)
    with pytest.raises(InputError, match="omega"):
        shaper("ZV", -1.0)
    with pytest.raises(InputError, match="zeta"):
        shaper("ZV", W, 1.5)
    with pytest.raises(InputError, match="sample_period"):
        shaped_profile("poly5", "ZV", [(W, 0)], 1.0, 3.0005, sample_period=0.001)
    with pytest.raises(InputError, match="delay"):
        shaped_profile("poly5", "ZVD", [(1.0, 0)], 1.0, 3.0)
    with pytest.raises(InputError, match="profile"):
        ShapedProfile("cubic", 1.0, 1.0)
