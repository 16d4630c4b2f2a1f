"""A lower bound on a range plan's residual before solving: a request whose tolerance
no input within ``u_max`` can meet is refused before the QP (issue 19, section 3).

**The linearised bound (proven).**  Take plants of the range's fine grid (where a range
plan must meet the tolerance, ``range_planner.range_grid``; any subset will do, the
planner takes the nominal one and 11 of the 41 values of one parameter, 3 per axis of
several), each linearised at
rest at the start (``A_k = df/dx``, ``B_k = df/dv``, ``C_k = ds/dx``; the plants are
linear in the cart's position, so rest at the goal is rest at the start shifted by
``d_k = rest(goal) - rest(start)``), and ``ROWS`` times t_j of the residual window.  For
every input v with |v| <= u_max on [0, T] that brings the planning model's actuated
coordinate to rest at the goal (h_i . v = b_i: position, speed, lag state), the
linearised residual of plant k at t_j after the move is

    s_kj(v) = int_0^T g_kj(t) v(t) dt - c_kj,   g_kj(t) = C_k e^(A_k t_j) e^(A_k (T-t)) B_k,
                                                c_kj = C_k e^(A_k t_j) d_k.

For any multipliers lambda_kj, mu_i, with G = sum lambda_kj g_kj + sum mu_i h_i,
``sum lambda s = int G v - mu.b - lambda.c``, so

    max_kj |s_kj(v)| >= (lambda.c + mu.b - u_max int_0^T |G(t)| dt) / ||lambda||_1 =: L

for EVERY such v (piecewise constant or not): weak duality.  The multipliers are the dual
of the linear programme over ``PIECES`` constant pieces of v (min t subject to
|s_kj| <= t, the end rows, |v| <= u_max); they only make L tight, its validity does not
depend on them.  ``int |G|`` is the trapezoid on a grid of at least 40 points per period
of the fastest mode and 16 per piece (4 times finer changes L by 2e-4 relative on the
crane), and L is taken 1 % lower for the quadrature.  L is a lower bound on the peak
linearised residual over the window at the grid plants, the planner's figure.

**The nonlinear plants (calibrated, not proven).**  The planner's success is the
nonlinear re-simulated residual at the grid plants, which differs from the linearised
one by the linearisation error.  It is estimated on the LP's own best input: both
residuals at the range's nominal and end plants, nonlinear by the planner's compiled
re-simulation; ``delta`` is their largest difference.  A request is refused when
``L > tol + max(SAFETY * delta, tol)`` (so never below twice the tolerance).
Calibration, crane L1 +-20 %, 0.3 m in 3 s, u_max 0.14: L = 5.63 mm, the LP's optimum
6.40 mm, delta 3 um (1e-4 of the 31 mm transient peak); with SAFETY 10 the margin is the
tolerance itself, and 1 mm is refused with L 5.6 times it.  Checked against solved
plans: with u_max the plan's own peak, L is 0.726 mm for the 1 mm crane plan over L1
+-20 % (worst re-simulated 0.994 mm) and 0.0997 mm for the 1 mm beam plan over m_p
+-50 % (1.000 mm).  What is not proven: that no input's linearisation error exceeds
``SAFETY * delta``.

Not applied: without ``u_max`` (the LP is unbounded in v, and its optimum only tells
the discretisation apart from zero), and for a re-plan (the samples start moving).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import block_diag, expm
from scipy.optimize import linprog

from ..models.base import Plant
from ..planning.ensemble import residual_rows
from ..planning.linear_plants import rest_jacobians
from ..simulation.simulate import simulate_compiled
from ..measures.sway import sway_figures

PIECES = 200   # constant pieces of v in the LP (100 pieces gave no useful certificate)
ROWS = 40      # times of the residual window per plant
QUADRATURE_SLACK = 0.01  # L is taken this much lower (relative) for int |G|
SAFETY = 10.0  # the calibrated factor on the measured linearisation error


@dataclass
class ResidualBound:
    """``lower``: the proven linearised bound L; ``optimum``: the LP's (an achievable
    linearised residual of piecewise-constant inputs, L <= optimum); ``delta``: the
    linearisation error measured on the LP's input; ``margin``: max(SAFETY delta, tol);
    ``refuse``: L > tol + margin."""

    lower: float
    optimum: float
    delta: float
    margin: float
    refuse: bool

    def describe(self, unit: str) -> str:
        return (f"every input within the bound leaves the range's linearised grid plants "
                f"a residual of at least {self.lower:.4g} {unit} (an LP's dual bound), "
                f"above the tolerance plus a margin of {self.margin:.3g} {unit} for the "
                f"nonlinear model (verified.range_bound)")


def linear_systems(plant: Plant, P, start, sway):
    """(A, B, C) of ``plant`` linearised at rest at ``start`` for every row of parameter
    values ``P``: A = df/dx, B = df/dv, C = ds/dx of the sway measure ``sway``."""
    fun = rest_jacobians(plant, sway)
    out = []
    for p in P:
        A, B, C = (np.array(m, float) for m in fun(plant.rest_state(start, p), 0.0, p))
        out.append((A, B.reshape(-1), C.reshape(-1)))
    return out


def _piece_columns(A, B, T, pieces):
    """(n, pieces): the state at T left by a unit constant input on each piece."""
    m, h = len(B), T / pieces
    aug = np.zeros((m + 1, m + 1))
    aug[:m, :m], aug[:m, m] = A * h, B * h
    E = expm(aug)
    step, col = E[:m, :m], E[:m, m]
    cols = np.empty((m, pieces))
    for i in range(pieces - 1, -1, -1):
        cols[:, i] = col
        col = step @ col
    return cols


def _window_rows(A, C, window, rows, dt):
    """(rows, n): C e^(A t_j), t_j spread over the window on the re-simulation's output
    grid ``dt`` (the times whose largest residual the planner checks)."""
    times = np.unique(np.round(np.linspace(0.0, window, rows) / dt)) * dt
    out = np.empty((rows, len(C)))
    out[:] = C
    for j, t in enumerate(times):
        out[j] = C @ expm(A * t)
    return out


def _abs_integral(systems, weights, T, pieces) -> float:
    """int_0^T |G(t)| dt, G(t) = sum_k w_k . e^(A_k (T - t)) B_k (block-diagonal, one
    step matrix)."""
    A = block_diag(*[s[0] for s in systems])
    B = np.concatenate([s[1] for s in systems])
    w = np.concatenate(weights)
    fastest = float(np.max(np.abs(np.linalg.eigvals(A).imag), initial=1.0))
    fine = int(max(16 * pieces, math.ceil(40 * fastest * T / (2 * math.pi))))
    hf = T / fine
    step = expm(A.T * hf)
    G = np.empty(fine + 1)
    for j in range(fine + 1):
        G[j] = w @ B
        w = step @ w
    return float(np.sum(np.abs(G[1:]) + np.abs(G[:-1])) * hf / 2)


def residual_bound(plant: Plant, P, tol: float, *, start: float, goal: float,
                   duration: float, window: float, sway: str, u_max: float,
                   dt: float = 1e-3, check_plants=None) -> ResidualBound:
    """The bound of the module docstring for the plants ``P`` (rows of parameter values,
    the first the planning model), and the linearisation error measured at
    ``check_plants`` (rows of ``P``; default its first, second and last)."""
    T = float(duration)
    systems = linear_systems(plant, P, start, sway)
    idx = [plant.position_index, plant.velocity_index] + (
        [plant.input_index] if plant.input_index is not None else [])
    R, c, wrows, ends = [], [], [], []
    for k, ((A, B, C), p) in enumerate(zip(systems, P)):
        cols = _piece_columns(A, B, T, PIECES)
        d = plant.rest_state(goal, p) - plant.rest_state(start, p)
        rw = _window_rows(A, C, window, ROWS, dt)
        R.append(rw @ cols)
        c.append(rw @ d)
        wrows.append(rw)
        ends.append((cols, d))
        if k == 0:
            H, b = cols[idx], d[idx]
    R, c = np.vstack(R), np.concatenate(c)
    n = len(R)
    one = np.ones((n, 1))
    res = linprog(np.r_[np.zeros(PIECES), 1.0],
                  A_ub=np.vstack([np.hstack([R, -one]), np.hstack([-R, -one])]),
                  b_ub=np.r_[c, -c], A_eq=np.hstack([H, np.zeros((len(b), 1))]), b_eq=b,
                  bounds=[(-u_max, u_max)] * PIECES + [(0, None)], method="highs")
    if res.status != 0:  # no piecewise-constant input meets the end rows: no bound here
        return ResidualBound(0.0, math.nan, math.nan, math.nan, False)
    y = res.ineqlin.marginals
    lam, mu = y[:n] - y[n:], res.eqlin.marginals
    weights = []
    for k in range(len(systems)):
        w = lam[k * ROWS:(k + 1) * ROWS] @ wrows[k]
        if k == 0:
            w[idx] += mu
        weights.append(w)
    integral = _abs_integral(systems, weights, T, PIECES)
    norm = float(np.sum(np.abs(lam)))
    lower = max(s * float(lam @ c + mu @ b) - u_max * integral for s in (1.0, -1.0)) / norm
    lower = lower * (1 - QUADRATURE_SLACK) if lower > 0 else lower
    out = ResidualBound(lower, float(res.fun), math.nan, math.nan, False)
    if lower <= tol:
        return out  # nothing to refuse: the nonlinear check is not needed
    v = res.x[:PIECES]
    check = np.asarray(P[[0, 1, -1]] if check_plants is None else check_plants, float)
    linear = []  # the linearised residual peak of v, on the planner's fine rows
    for q in check:
        cols, d = ends[int(np.flatnonzero(np.all(np.isclose(P, q), axis=1))[0])]
        G = residual_rows(plant, q, goal, window, sway)
        linear.append(float(np.max(np.abs(G @ (cols @ v - d)))))
    out.delta = float(np.max(np.abs(_nonlinear_residuals(plant, check, v, start, T, window,
                                                         sway) - linear)))
    out.margin = max(SAFETY * out.delta, tol)
    out.refuse = lower > tol + out.margin
    return out


def _nonlinear_residuals(plant, P, v, start, T, window, sway):
    """The residual peak of the piecewise-constant input ``v`` at each row of ``P``,
    through the nonlinear model (``simulation.simulate_compiled``: DOP853 steps on a 1 ms
    grid joined with the pieces' ends, as the planner's re-simulation)."""
    from scipy.interpolate import PPoly
    breaks = np.linspace(0.0, T, len(v) + 1)
    reference = PPoly(np.asarray(v, float)[None, :], breaks)
    out = []
    for p in P:
        sim = simulate_compiled(plant, p, reference, T, t_end=T + window,
                                x0=plant.rest_state(start, p), dt=1e-3,
                                breakpoints=breaks[1:-1])
        y = plant.sway_numeric(sim.x.T, sway, p)
        out.append(sway_figures(sim.t, y, T, window).residual_peak)
    return np.array(out)
