"""Rigid rest-to-rest moves on [0, 1], the guesses the TPBVP starts from."""
from __future__ import annotations

import numpy as np

from ..bvp.mesh import graded_mesh

# a speed-bounded guess cruises at this fraction of the bound (halfway between the mean
# speed |D| / tf and the bound when that is lower)
GUESS_SPEED = 0.9


def poly5(s):
    """Rest-to-rest quintic on [0, 1]: value, first and second derivative."""
    return (10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4,
            60 * s - 180 * s**2 + 120 * s**3)


def cruise(s, peak):
    """Rest-to-rest unit move on [0, 1] whose speed peaks at ``peak`` (1 < peak <= 1.875):
    speed peak (P(a) + P(b) - 1), P the poly5, a = s / r and b = (1 - s) / r clipped to
    [0, 1], r = 1 - 1/peak (a ramp up, a coast, the ramp down).  Value, first and second
    derivative."""
    r = 1.0 - 1.0 / peak
    a = np.clip(s / r, 0.0, 1.0)
    b = np.clip((1.0 - s) / r, 0.0, 1.0)
    ramp = lambda x: 2.5 * x**4 - 3 * x**5 + x**6  # the integral of P from 0
    up, dup, _ = poly5(a)
    dn, ddn, _ = poly5(b)
    pos = r * ramp(a) + np.maximum(s - r, 0.0) + np.minimum(s, 1.0 - r) \
        + np.where(s > 1.0 - r, r * (0.5 - ramp(b)), 0.0) - s
    return peak * pos, peak * (up + dn - 1.0), peak * (dup - ddn) / r


def default_guess(ocp, mesh, plant, pvals, start, goal, tf, smooth, n_mid=None,
                  speed_max=None):
    """(s, Y): the graded mesh (``mesh`` its options, ``n_mid`` overriding) and a rigid
    move of the actuated coordinate on it, the rest at zero: the poly5, or under a speed
    bound below its peak 1.875 |D| / tf, the ``cruise`` at GUESS_SPEED of the bound."""
    layer = pvals[plant.parameter_names.index("tau")] if plant.lag else 0.0
    if smooth:
        layer = min(layer, 0.02 * tf) if layer > 0 else 0.02 * tf
    if n_mid:
        mesh = dict(mesh, n_mid=n_mid)
    s = graded_mesh(tf, layer, **mesh)
    D = goal - start
    ratio = np.inf if speed_max is None or D == 0 else speed_max * tf / abs(D)
    if ratio * GUESS_SPEED < 1.875:
        p, dp, ddp = cruise(s, max(GUESS_SPEED * ratio, 0.5 * (1.0 + ratio)))
    else:
        p, dp, ddp = poly5(s)
    Y = np.zeros((len(s), ocp.m))
    Y[:, :plant.n_states] = plant.guess_states(start + D * p, D * dp / tf, D * ddp / tf**2,
                                               pvals)
    if smooth:
        Y[:, ocp.nX - 1] = plant.guess_input(D * ddp / tf**2, pvals)
    return s, Y
