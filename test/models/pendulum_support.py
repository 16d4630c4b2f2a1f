"""The damping tests' shared checks of the double pendulum (crane and hoist): its energy,
written out independently of the models' Lagrangians, and a free decay fitted against
the damped linearised modes."""
import numpy as np
import pytest

from robust_traj.bags.sinusoids import fit_damped_sinusoids


def assert_decay_has_modes(t, sway, modes):
    """Two damped sinusoids fitted to the free decay ``sway`` at times ``t`` have the
    frequencies of ``modes`` ((omega, zeta) pairs) within 1e-4 and their damping ratios
    within 5e-3, relative; returns the fit."""
    fit = fit_damped_sinusoids(t, sway, 2, offset=False)
    assert fit is not None and fit.success
    for m, (w, z) in zip(fit.modes, modes):
        assert m.omega == pytest.approx(w, rel=1e-4)
        assert m.zeta == pytest.approx(z, rel=5e-3)
    return fit


def pendulum_energy(X, L1, L2, m1, m2, g):
    """T + V of the double pendulum hanging from a cart at rest, from the rows th1, th2
    (relative), th1', th2' of ``X`` ((4 or more, T)), upper cable length ``L1`` (a number
    or a row)."""
    p1, p2 = X[0], X[0] + X[1]
    d1, d2 = X[2], X[2] + X[3]
    T = 0.5 * m1 * (L1 * d1) ** 2 + 0.5 * m2 * ((L1 * d1) ** 2 + (L2 * d2) ** 2
                                                 + 2 * L1 * L2 * d1 * d2 * np.cos(p1 - p2))
    V = -g * (m1 * L1 * np.cos(p1) + m2 * (L1 * np.cos(p1) + L2 * np.cos(p2)))
    return T + V
