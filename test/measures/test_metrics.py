"""Metrics on analytic signals with hand-computed values."""
import math

import numpy as np
import pytest

from robust_traj.shaping.profiles import ShapedProfile
from robust_traj.errors import InputError
from robust_traj.measures.metrics import (actual_input_metrics, check_window, peak_rms_of,
                                            reference_metrics, sampled_peak_rms, sway_metrics)


def test_poly5_reference_metrics_exact():
    """y'' = D/T^2 (60 s - 180 s^2 + 120 s^3): peak 10/sqrt(3) D/T^2 at s = 1/2 - 1/(2 sqrt 3),
    integral of (...)^2 over s is 120/7; jerk D/T^3 (60 - 360 s + 360 s^2): peak 60,
    integral of its square 720."""
    D, T = 0.4, 2.0
    m = reference_metrics(ShapedProfile("poly5", D, T))
    assert m["v_max"] == pytest.approx(10 / math.sqrt(3) * D / T**2, rel=1e-6)
    assert m["v_rms"] == pytest.approx(math.sqrt(120 / 7) * D / T**2, rel=1e-10)
    assert m["jerk_max"] == pytest.approx(60 * D / T**3, rel=1e-7)
    assert m["jerk_rms"] == pytest.approx(math.sqrt(720) * D / T**3, rel=1e-10)


def test_harmonic_reference_metrics_exact():
    """y'' = D pi^2/(2 T^2) cos(pi t/T): RMS = peak / sqrt 2; jerk undefined (jumps)."""
    D, T = 0.3, 3.0
    m = reference_metrics(ShapedProfile("harmonic", D, T))
    peak = D * math.pi**2 / (2 * T**2)
    assert m["v_max"] == pytest.approx(peak, rel=1e-9)
    assert m["v_rms"] == pytest.approx(peak / math.sqrt(2), rel=1e-9)
    assert m["jerk_max"] is None and m["jerk_rms"] is None


def test_shaped_rms_two_equal_impulses():
    """Two half-amplitude copies of a harmonic profile that do not overlap: the RMS over the
    whole move is sqrt(2 * (1/4) * peak^2 Tc / 2 / tf)."""
    D, Tc = 1.0, 1.0
    ref = ShapedProfile("harmonic", D, 2 * Tc, [0.5, 0.5], [0.0, Tc])
    peak = D * math.pi**2 / (2 * Tc**2)
    assert reference_metrics(ref)["v_rms"] == pytest.approx(
        math.sqrt(2 * 0.25 * peak**2 * Tc / 2 / (2 * Tc)), rel=1e-9)
    assert float(ref.position(2 * Tc)) == pytest.approx(D)


def test_sampled_sine():
    t = np.linspace(0.0, 2.0, 20001)
    peak, rms = sampled_peak_rms(t, 3 * np.sin(2 * np.pi * t))
    assert peak == pytest.approx(3.0, rel=1e-6)
    assert rms == pytest.approx(3 / math.sqrt(2), rel=1e-6)
    assert peak_rms_of(lambda x: 3 * np.sin(2 * np.pi * x), np.linspace(0, 2, 9))[1] == \
        pytest.approx(3 / math.sqrt(2), rel=1e-9)


def test_sway_metrics_transient_and_residual():
    """s = 2 sin(pi t) during the move (tf = 1: peak 2), then 0.1 sin(5 t).  The RMS is
    the sample mean (the plant's and the bags' measure): over the N = 10001 samples
    t_k = k/(N-1) of the move, sum sin^2(pi t_k) = (N-1)/2, so RMS = sqrt(2 (N-1)/N)
    (the continuous RMS sqrt 2 to 5e-5)."""
    t = np.linspace(0.0, 4.0, 40001)
    s = np.where(t <= 1.0, 2 * np.sin(np.pi * t), 0.1 * np.sin(5 * (t - 1.0)))
    m = sway_metrics(t, s, 1.0, 3.0)
    assert m["transient_peak"] == pytest.approx(2.0, rel=1e-6)
    n = 10001
    assert m["transient_rms"] == pytest.approx(math.sqrt(2 * (n - 1) / n), rel=1e-12)
    assert m["residual_peak"] == pytest.approx(0.1, rel=1e-6)
    assert m["residual_p2p"] == pytest.approx(0.2, rel=1e-6)
    with pytest.raises(InputError, match="window"):
        sway_metrics(t, s, 1.0, 5.0)


def test_actual_input_of_a_lagged_step():
    """a = 1 - exp(-t/tau) for a unit step reference: jerk (v - a)/tau = exp(-t/tau)/tau,
    peak 1/tau, and its mean square over [0, T] is (1 - exp(-2T/tau)) / (2 tau T)."""
    tau, T = 0.01, 1.0
    t = np.linspace(0.0, T, 200001)
    a = 1 - np.exp(-t / tau)
    m = actual_input_metrics(t, a, np.ones_like(t), tau, T)
    assert m["a_max"] == pytest.approx(1.0, rel=1e-9)
    assert m["a_jerk_max"] == pytest.approx(1 / tau, rel=1e-9)
    assert m["a_jerk_rms"] == pytest.approx(math.sqrt((1 - math.exp(-2 * T / tau))
                                                      / (2 * tau * T)), rel=1e-4)


def test_window_must_hold_a_period():
    assert check_window(2.0, [(3.64, 0.0)]) == 2.0
    with pytest.raises(InputError, match="period"):
        check_window(1.0, [(3.64, 0.0)])
