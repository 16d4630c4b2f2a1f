"""The Hermite interpolant of a collocation solution on its mesh x: through the node
values Y with derivative D1 = y' (C^1 cubic) and, for MIRK6, second derivative
D2 = y'' (C^2 quintic).  On interval i, with h = x_{i+1} - x_i and theta in [0, 1],

    y(x_i + theta h) = sum_k w_k(theta) d_k,   d = (y_i, h F_i, h^2 G_i, y_{i+1}, h F_{i+1},
                                                    h^2 G_{i+1}),

w the quintic basis (``collocation.QUINTIC``; the cubic one, ``CUBIC``, without the G
terms).  ``hermite_ppoly`` builds it as a scipy PPoly; ``hermite_at`` and
``hermite_on_grid`` evaluate it at given points without building it (the mesh transfer
and the plan's quadrature points).
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicHermiteSpline, PPoly

from .collocation import QUINTIC


# the cubic Hermite basis (weights of y_a, h F_a, y_b, h F_b) in powers t^0..t^3
CUBIC = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [-3.0, -2.0, 3.0, -1.0],
                  [2.0, 1.0, -2.0, 1.0]])


def _hermite_data(x, Y, D1, D2):
    """The interpolant's data per interval, (k, N, m): (y_a, h F_a, h^2 G_a, y_b, h F_b,
    h^2 G_b) with D2, else (y_a, h F_a, y_b, h F_b); and the basis matrix that goes with
    it (``QUINTIC`` or ``CUBIC``)."""
    h = np.diff(x)[:, None]
    if D2 is None:
        return np.stack([Y[:-1], h * D1[:-1], Y[1:], h * D1[1:]]), CUBIC
    h2 = h * h
    return np.stack([Y[:-1], h * D1[:-1], h2 * D2[:-1], Y[1:], h * D1[1:],
                     h2 * D2[1:]]), QUINTIC


def hermite_at(x, Y, D1, D2, cell, theta):
    """The Hermite interpolant of ``hermite_ppoly`` at x[cell] + theta h[cell] (arrays
    of equal length), without building it: y = sum_k w_k(theta) d_k with d the data of
    the interval (``_hermite_data``: y_a, h F_a, h^2 G_a, y_b, h F_b, h^2 G_b) and w the
    quintic basis (``QUINTIC``); without D2 the cubic one, d = (y_a, h F_a, y_b, h F_b) and
    w = (2t^3 - 3t^2 + 1, t^3 - 2t^2 + t, 3t^2 - 2t^3, t^3 - t^2) (``CUBIC``)."""
    data, basis = _hermite_data(x, Y, D1, D2)
    w = np.vander(np.asarray(theta, float), len(basis), increasing=True) @ basis
    return np.matmul(w[:, None, :], data[:, cell].transpose(1, 0, 2))[:, 0]


def hermite_on_grid(x, Y, D1, D2, thetas):
    """``hermite_at`` at every theta of ``thetas`` on every interval, theta-major: row
    j N + i is interval i at thetas[j]."""
    data, basis = _hermite_data(x, Y, D1, D2)
    w = np.vander(np.asarray(thetas, float), len(basis), increasing=True) @ basis
    k, N, m = data.shape
    return (w @ data.reshape(k, N * m)).reshape(len(w) * N, m)


def hermite_ppoly(x, Y, D1, D2=None):
    """Piecewise-polynomial interpolant (scipy PPoly, axis 0 along x) through Y with
    derivative D1 (cubic Hermite) and, when given, second derivative D2 (quintic)."""
    if D2 is None:
        return CubicHermiteSpline(x, Y, D1, axis=0)
    data, basis = _hermite_data(x, Y, D1, D2)                 # (6, N, m)
    k, N, m = data.shape
    a = (basis @ data.reshape(k, N * m)).reshape(k, N, m)   # theta powers 0..5
    h = np.diff(x)[:, None]
    c = a / h[None] ** np.arange(k)[:, None, None]
    return PPoly(c[::-1].copy(), x)
