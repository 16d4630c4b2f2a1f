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


def hermite5(s, p0, w0, a0, p1):
    """The quintic on [0, 1] from value p0, slope w0 and curvature a0 at 0 to rest at p1
    at 1: value, first and second derivative (in s)."""
    A, B, C = p1 - p0 - w0 - a0 / 2, -w0 - a0, -a0
    c3, c4, c5 = (20 * A - 8 * B + C) / 2, (-30 * A + 14 * B - 2 * C) / 2, \
        (12 * A - 6 * B + C) / 2
    p = p0 + w0 * s + a0 * s**2 / 2 + c3 * s**3 + c4 * s**4 + c5 * s**5
    dp = w0 + a0 * s + 3 * c3 * s**2 + 4 * c4 * s**3 + 5 * c5 * s**4
    ddp = a0 + 6 * c3 * s + 12 * c4 * s**2 + 20 * c5 * s**3
    return p, dp, ddp


def moving_cruise(s, p0, w0, p1, peak):
    """A move on [0, 1] from p0 at slope w0 to rest at p1 whose slope stays near ``peak``
    times the rest of the distance: the start's slope fading, w0 (1 - P(s / r)), while a
    ``cruise`` of the distance left, D' = p1 - p0 - w0 r / 2, ramps up over the same r =
    1 - 1/peak.  Value, first and second derivative; None when D' is not of the sign of
    the move (the start runs away from the goal, or overshoots it)."""
    r = 1.0 - 1.0 / peak
    rest = p1 - p0 - w0 * r / 2
    if rest * (p1 - p0) <= 0:
        return None
    a = np.clip(s / r, 0.0, 1.0)
    P, dP, _ = poly5(a)
    ramp = 2.5 * a**4 - 3 * a**5 + a**6  # the integral of P from 0
    c, dc, ddc = cruise(s, peak)
    p = p0 + w0 * (np.minimum(s, r) - r * ramp) + rest * c
    dp = w0 * (1.0 - P) + rest * dc
    ddp = -w0 * np.where(s < r, dP, 0.0) / r + rest * ddc
    return p, dp, ddp


def moving_guess(ocp, mesh, plant, pvals, goal, tf, X0, acc0, n_mid=None, speed_max=None):
    """(s, Y) of a re-plan from ``X0`` (``ocp.initial_state``): the actuated coordinate
    on the quintic from its position, speed and acceleration ``acc0`` to rest at
    ``goal`` (under a speed bound its peak exceeds GUESS_SPEED of, the
    ``moving_cruise`` at that speed); every other entry of X (the unactuated
    coordinates, the sensitivities, the reference) from its start value to zero as
    (1 - s)^3."""
    layer = pvals[plant.parameter_names.index("tau")] if plant.lag else 0.0
    if ocp.smooth:
        layer = min(layer, 0.02 * tf) if layer > 0 else 0.02 * tf
    if n_mid:
        mesh = dict(mesh, n_mid=n_mid)
    s = graded_mesh(tf, layer, **mesh)
    pi, vi = plant.position_index, plant.velocity_index
    p, dp, ddp = hermite5(s, X0[pi], X0[vi] * tf, acc0 * tf**2, goal)
    if speed_max is not None and np.max(np.abs(dp)) / tf > GUESS_SPEED * speed_max:
        left = abs(goal - X0[pi] - X0[vi] * tf * 0.25)  # about D' at r = 1/2
        peak = GUESS_SPEED * speed_max * tf / max(left, 1e-300)
        if 1.0 < peak <= 1.875:
            found = moving_cruise(s, X0[pi], X0[vi] * tf, goal, peak)
            if found is not None:
                p, dp, ddp = found
    Y = np.zeros((len(s), ocp.m))
    Y[:, :ocp.nX] = start_decay(s, X0, plant.guess_states(p, dp / tf, ddp / tf**2, pvals))
    Y[0, :ocp.nX] = X0
    return s, Y


def start_decay(s, x0, rigid):
    """States from a moving start on [0, 1]: every entry of ``x0`` decaying to zero as
    (1 - s)^3, but the columns the rigid move ``rigid`` (len(s) rows, its first columns
    those of ``x0``) sets, its nonzero ones."""
    X = np.outer((1.0 - s) ** 3, x0)
    for i in range(rigid.shape[1]):
        if np.any(rigid[:, i]):
            X[:, i] = rigid[:, i]
    return X


def lag_layer(plant, pvals) -> float:
    """The boundary layer of the graded mesh: the shortest drive lag (``tau``, and
    ``tau_*`` of further drives), 0 without lag."""
    if not plant.lag:
        return 0.0
    lags = [pvals[k] for k, name in enumerate(plant.parameter_names)
            if name == "tau" or name.startswith("tau_")]
    return float(min(lags))


def _several_inputs(ocp, plant, pvals, start, goal, tf, s):
    """Y of a rigid move of every actuated coordinate on the poly5, the rest zero."""
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    D = goal - start
    p, dp, ddp = poly5(s)
    Y = np.zeros((len(s), ocp.m))
    Y[:, :plant.n_states] = plant.guess_states(
        start[None, :] + np.outer(p, D), np.outer(dp, D) / tf, np.outer(ddp, D) / tf**2,
        pvals)
    return Y


def default_guess(ocp, mesh, plant, pvals, start, goal, tf, smooth, n_mid=None,
                  speed_max=None):
    """(s, Y): the graded mesh (``mesh`` its options, ``n_mid`` overriding) and a rigid
    move of the actuated coordinate on it, the rest at zero: the poly5, or under a speed
    bound below its peak 1.875 |D| / tf, the ``cruise`` at GUESS_SPEED of the bound.
    With several inputs every actuated coordinate moves on the poly5 from its start to
    its goal (``start``, ``goal``: one value each)."""
    layer = lag_layer(plant, pvals)
    if smooth:
        layer = min(layer, 0.02 * tf) if layer > 0 else 0.02 * tf
    if n_mid:
        mesh = dict(mesh, n_mid=n_mid)
    s = graded_mesh(tf, layer, **mesh)
    if getattr(plant, "n_inputs", 1) > 1:
        return s, _several_inputs(ocp, plant, pvals, start, goal, tf, s)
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
