"""Least-effort rest-to-rest move whose residual sway stays below a tolerance at a set of
sampled plants, by IPOPT: the range plan's former step (the range plan is now a QP,
``planning.range_qp``); its ``residual_rows`` serve ``verified.range_bound``.

For the plant ``x' = f(x, v, p)`` and sampled parameter values ``p_0 .. p_K`` (``p_0`` the
planning model's), every sample follows the same reference v(t) from rest at ``start``:

    min  E = int_0^tf 1/2 v^2 dt
    s.t. x_k' = f(x_k, v, p_k),   x_k(0) = rest(start)         (k = 0..K, one shared v)
                                 (a re-plan: x_k(0) = x0_k, where the running plan left
                                 sample k at the switch)
         y(tf) = goal, y'(tf) = 0, a(tf) = 0 for p_0   (the actuated coordinate at rest)
         |s_k(t_j)| <= tol_k,  t_j = j W / M, j = 0..M          (k = 0..K)

with ``s_k(t) = C_k e^{A_k t} (x_k(tf) - rest(goal))`` the linearised free oscillation of
sample k after the move (``A_k = df/dx``, ``C_k = ds/dx`` at rest at the goal with v = 0)
over the residual window ``W``, on a time grid fine enough that ``omega_max W / M <= 0.2``
(a sampled peak within 0.5 % of the continuous one).  The rows are linear in the
terminal state, scaled by ``1/tol_k``.  With ``exact=True`` the planning model instead
ends exactly at rest (``x_0(tf) = rest(goal)``, no rows for k = 0).

The optimal control problem is transcribed as in ``direct`` (Hermite-Simpson collocation
in separated form on a mesh graded towards both ends for the drive lag; the reference is
the quadratic through v at each interval's node, midpoint and node), the K + 1 plants
stacked into one state so that the stacked dynamics are one SX function mapped over the
points; IPOPT solves it (exact Hessian).  ``|v| <= u_max`` is a hard bound when given:
v is then linear on each interval (its midpoint value the mean of the nodes'), so that
the bound at the nodes holds everywhere.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.interpolate import PPoly
from scipy.linalg import expm

from ..errors import InputError
from ..models.base import Plant
from ..bvp.hermite import hermite_ppoly
from ..bvp.mesh import graded_mesh
from .direct import hermite_simpson_defects, simpson
from .guesses import hermite5, poly5, start_decay
from .start_state import actuated_acceleration
from ..status import INFEASIBLE, NOT_CONVERGED, TIME_LIMIT
from .result import PlanResult

OMEGA_STEP = 0.2   # omega_max * (W / M): the residual rows' time step
MAX_ROWS = 4000    # residual rows per sample at most


@dataclass
class EnsembleSolution:
    """The outcome of :func:`solve_ensemble`: ``plan`` (a PlanResult; ``success`` False
    with IPOPT's status when it failed), the decision vector for a warm start and the
    linearised residual of every sample (the planner's own figure, in the sway's unit)."""

    plan: PlanResult
    w: np.ndarray | None = None
    linear_residual: np.ndarray = field(default_factory=lambda: np.zeros(0))
    iterations: int = 0
    status: str = ""
    build_time_s: float = math.nan
    solve_time_s: float = math.nan


def _jacobians(plant: Plant, sway: str):
    """CasADi function (x, v, p) -> (df/dx, ds/dx), built once per plant object."""
    return plant.cached_function(("range_jac", sway), lambda: ca.Function(
        f"{plant.name}_range_jac", [plant.x, plant.v, plant.p],
        [ca.jacobian(plant.f, plant.x), ca.jacobian(plant.sways[sway].expr, plant.x)]))


def residual_rows(plant: Plant, pvals, goal: float, window: float, sway: str) -> np.ndarray:
    """``G`` (M+1, n): ``G (x(tf) - rest(goal))`` is the linearised sway at t_j after the
    move, t_j = j W / M (module docstring)."""
    pvals = np.asarray(pvals, float)
    A, C = (np.array(m) for m in _jacobians(plant, sway)(plant.rest_state(goal, pvals),
                                                          0.0, pvals))
    omega = float(np.max(np.abs(np.linalg.eigvals(A).imag), initial=0.0))
    M = int(min(MAX_ROWS, max(8, math.ceil(window * omega / OMEGA_STEP))))
    E = expm(A * (window / M))
    rows = np.empty((M + 1, A.shape[0]))
    row = C.reshape(-1)
    for j in range(M + 1):
        rows[j] = row
        row = row @ E
    return rows


def _stacked_dynamics(plant: Plant, P: np.ndarray) -> ca.Function:
    """(X stacked (n K), v) -> the K plants' right-hand sides, parameters ``P`` (K, np)
    built in as constants: one SX function."""
    n = plant.n_states
    K = P.shape[0]
    X = ca.SX.sym("X", n * K)
    v = ca.SX.sym("v")
    f = plant.function()
    out = [f(X[k * n:(k + 1) * n], v, ca.DM(P[k])) for k in range(K)]
    return ca.Function("ensemble", [X, v], [ca.vertcat(*out)])


def _guess(plant, P, x0, goal, tf, s):
    """(X (len(s), n K) of every sample, v) at normalised times ``s``: the rigid poly5
    move from rest; from a moving start (``x0`` not at rest) the quintic from the
    planning model's position, speed and acceleration (``guesses.hermite5``), each
    sample's other states decaying from its own start as (1 - s)^3."""
    n = plant.n_states
    x0 = np.asarray(x0, float).reshape(len(P), n)
    start = x0[0, plant.position_index]
    if np.array_equal(x0, np.array([plant.rest_state(start, p) for p in P])):
        pos, dp, ddp = poly5(s)
        D = goal - start
        acc = D * ddp / tf**2
        X = plant.guess_states(start + D * pos, D * dp / tf, acc, P[0])
        return np.tile(X, (1, len(P))), np.asarray(plant.guess_input(acc, P[0]), float)
    w0 = x0[0, plant.velocity_index]
    a0 = actuated_acceleration(plant, x0[0], P[0])
    pos, dp, ddp = hermite5(s, start, w0 * tf, a0 * tf**2, goal)
    acc = ddp / tf**2
    rigid = plant.guess_states(pos, dp / tf, acc, P[0])
    return np.hstack([start_decay(s, x, rigid) for x in x0]), \
        np.asarray(plant.guess_input(acc, P[0]), float)


def _quadratic_ppoly(t, v_nodes, v_mids) -> PPoly:
    """The reference: per interval the quadratic through v at the node, midpoint, node."""
    h = np.diff(t)
    a, m, b = v_nodes[:-1], v_mids, v_nodes[1:]
    c2 = 2 * (a - 2 * m + b) / h**2
    c1 = (4 * m - 3 * a - b) / h
    return PPoly(np.vstack([c2, c1, a]), t)


def solve_ensemble(plant: Plant, samples, tolerances, *, start: float, goal: float,
                   duration: float, window: float, sway: str | None = None,
                   u_max: float | None = None, n_intervals: int = 100, warm=None,
                   exact: bool = True, max_iter: int = 1000, time_limit: float = 60.0,
                   print_level: int = 0, x0=None) -> EnsembleSolution:
    """Solve the problem of the module docstring.

    Parameters
    ----------
    plant : the model; ``samples`` (K+1, n_params) parameter values, row 0 the planning
        model's, each kept within ``tolerances`` (K+1,; K with ``exact``, row 0 then
        planned exactly) of residual sway (the unit of ``plant.sways[sway]``) over
        ``window`` s after the move.
    start, goal, duration : the move.
    u_max : hard bound on |v| (None: unbounded).
    n_intervals : uniform intervals between the graded end layers (drive lag ``tau``).
    warm : an earlier solution's ``(samples, w)``: each sample starts from the states of
        the nearest earlier one, the reference from the earlier one.
    max_iter, time_limit : IPOPT's iteration and wall-clock (s) limits.
    x0 : a re-plan's start state of every sample, (K+1, n_states) (None: each at rest at
        ``start``); ``start`` is then the planning model's actuated position there.
    """
    t0 = time.perf_counter()
    sway = sway or plant.cost_sway
    P = np.atleast_2d(np.asarray(samples, float))
    tols = np.asarray(tolerances, float).reshape(-1)
    if len(tols) != len(P) - bool(exact) or np.any(tols <= 0):
        raise InputError("tolerances", f"one tolerance > 0 per sample (but the first when "
                                       f"exact), got {tols.tolist()} for {len(P)} samples")
    tf = float(duration)
    names = plant.parameter_names
    tau = P[0, names.index("tau")] if "tau" in names else 0.0
    s = graded_mesh(tf, float(tau), n_mid=int(n_intervals))
    x0 = np.concatenate([plant.rest_state(start, p) for p in P]) if x0 is None else \
        np.asarray(x0, float).reshape(-1)
    if len(x0) != plant.n_states * len(P) or not np.all(np.isfinite(x0)):
        raise InputError("x0", f"one finite start state of {plant.n_states} entries per "
                               f"sample ({len(P)})")
    start = float(x0[plant.position_index])
    nlp = _transcribe(plant, P, tols, tf * s, x0, goal, window, sway, u_max, exact)
    w0 = _initial_point(plant, P, s, x0, goal, tf, u_max, warm)
    opts = {"print_time": False, "ipopt.hessian_approximation": "exact",
            "ipopt.tol": 1e-9, "ipopt.constr_viol_tol": 1e-9,
            "ipopt.max_iter": int(max_iter), "ipopt.max_wall_time": float(time_limit),
            "ipopt.print_level": int(print_level),
            "ipopt.sb": "yes"}
    solver = ca.nlpsol("over_range", "ipopt", {"x": nlp.w, "f": nlp.J, "g": nlp.g}, opts)
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    sol = solver(x0=w0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    solve = time.perf_counter() - t1
    stats = solver.stats()
    wopt = np.asarray(sol["x"]).ravel()
    status = str(stats["return_status"])
    plan, linear = _plan_from(plant, P, nlp, wopt, stats, start, goal, tf, sway, u_max, t0)
    return EnsembleSolution(plan, wopt, linear, int(stats["iter_count"]), status, build,
                            solve)


@dataclass
class _Transcription:
    """The NLP of ``solve_ensemble``: decision vector ``w`` (the stacked states at the
    nodes and midpoints, then v there), cost ``J``, constraints ``g`` with bounds, the
    residual rows of each bounded sample (from ``first``) and the mesh."""

    w: ca.MX
    J: ca.MX
    g: ca.MX
    lbg: np.ndarray
    ubg: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    rows: list
    first: int
    t_nodes: np.ndarray


def _transcribe(plant, P, tols, t_nodes, x0, goal, window, sway, u_max,
                exact) -> _Transcription:
    """Hermite-Simpson collocation of the stacked plants on ``t_nodes``, their ends, the
    scaled residual rows and the bound (module docstring)."""
    Ks, n = len(P), plant.n_states
    h = np.diff(t_nodes)
    N = len(h)
    Kp = 2 * N + 1
    nS = n * Ks
    w = ca.MX.sym("w", nS * Kp + Kp)
    Xall = ca.reshape(w[:nS * Kp], nS, Kp)
    U = ca.reshape(w[nS * Kp:], 1, Kp)
    F = _stacked_dynamics(plant, P).map(Kp)(Xall, U)
    x1 = plant.rest_state(goal, P[0])
    xf = Xall[:, Kp - 1]
    ends = list(range(n)) if exact else [i for i in (plant.position_index,
                                                      plant.velocity_index,
                                                      plant.input_index) if i is not None]
    g = [Xall[:, 0] - ca.DM(x0), hermite_simpson_defects(Xall, F, h),
         xf[ends] - ca.DM(x1[ends])]
    lbg = [np.zeros(nS), np.zeros(2 * N * nS), np.zeros(len(ends))]
    ubg = [np.zeros(nS), np.zeros(2 * N * nS), np.zeros(len(ends))]
    rows = []
    first = 1 if exact else 0
    tols = np.concatenate([[np.inf], tols]) if exact else tols
    for k in range(first, Ks):
        G = residual_rows(plant, P[k], goal, window, sway)
        rows.append(G)
        rest = plant.rest_state(goal, P[k])
        g.append(ca.mtimes(ca.DM(G / tols[k]), xf[k * n:(k + 1) * n] - ca.DM(rest)))
        lbg.append(-np.ones(len(G)))
        ubg.append(np.ones(len(G)))
    J = simpson(0.5 * U**2, h)  # the control is the reference
    lbx = -np.inf * np.ones(w.shape[0])
    ubx = np.inf * np.ones(w.shape[0])
    if u_max is not None:  # v linear on each interval: within the bound everywhere
        lbx[nS * Kp:], ubx[nS * Kp:] = -u_max, u_max
        g.append((U[:, 1:Kp:2] - (U[:, 0:Kp - 1:2] + U[:, 2:Kp:2]) / 2).T)
        lbg.append(np.zeros(N))
        ubg.append(np.zeros(N))
    return _Transcription(w, J, ca.vertcat(*g), np.concatenate(lbg), np.concatenate(ubg),
                          lbx, ubx, rows, first, t_nodes)


def _initial_point(plant, P, s, x0, goal, tf, u_max, warm) -> np.ndarray:
    """The starting decision vector: the rigid poly5 move for every sample (v clipped to
    the bound), or from ``warm`` = (samples, w) on the same mesh each sample the states of
    the nearest earlier one and the earlier reference."""
    n = plant.n_states
    Kp = 2 * (len(s) - 1) + 1
    s_all = np.empty(Kp)
    s_all[0::2], s_all[1::2] = s, (s[:-1] + s[1:]) / 2
    X0, ug = _guess(plant, P, x0, goal, tf, s_all)  # (Kp, nS), sample-major columns
    if u_max is not None:
        ug = np.clip(ug, -u_max, u_max)
    if warm is not None:
        old_P, old_w = warm
        old_P = np.atleast_2d(old_P)
        if len(old_w) == n * len(old_P) * Kp + Kp:  # the same mesh
            Xold = old_w[:n * len(old_P) * Kp].reshape(Kp, n * len(old_P))
            for k, p in enumerate(P):
                j = int(np.argmin(np.linalg.norm((old_P - p) / P[0], axis=1)))
                X0[:, k * n:(k + 1) * n] = Xold[:, j * n:(j + 1) * n]
            ug = old_w[n * len(old_P) * Kp:]
    return np.concatenate([X0.ravel(), ug])


def _plan_from(plant, P, nlp: _Transcription, wopt, stats, start, goal, tf, sway, u_max,
               t0):
    """(plan, linearised residual of each bounded sample) from IPOPT's ``wopt``: the
    reference the quadratic through node, midpoint, node; the states the cubic Hermite
    interpolant; the effort by Simpson's rule."""
    n, Ks = plant.n_states, len(P)
    t_nodes = nlp.t_nodes
    h = np.diff(t_nodes)
    N = len(h)
    Kp, nS = 2 * N + 1, n * Ks
    status = str(stats["return_status"])
    Xopt = wopt[:nS * Kp].reshape(Kp, nS)
    v = wopt[nS * Kp:]
    linear = np.array([np.max(np.abs(G @ (Xopt[-1, k * n:(k + 1) * n]
                                          - plant.rest_state(goal, P[k]))))
                       for k, G in zip(range(nlp.first, Ks), nlp.rows)])
    options = dict(beta=0.0, gamma=0.0, u_max=u_max, smooth=False, sway=sway,
                   cost_form="squared")
    plan = PlanResult(bool(stats["success"]), status, plant.name,
                      plant.parameter_dict(P[0]), (), options, float(start), float(goal),
                      tf, solve_time_s=time.perf_counter() - t0,
                      state_names=plant.state_names, input_unit=plant.input_unit)
    if not plan.success:  # IPOPT's wall time (or CPU time) is no refusal: unknown
        plan.status = TIME_LIMIT if "Time" in status else \
            INFEASIBLE if "Infeasible" in status else NOT_CONVERGED
    plan.newton_iterations = int(stats["iter_count"])
    if not plan.success:
        return plan, linear
    Xn = Xopt[:, :n]
    fn = plant.function()
    Fn = np.asarray(fn.map(Kp)(Xn.T, v[None, :], ca.DM(P[0]))).T
    plan.t, plan.v = t_nodes, v[0::2].copy()
    plan.states = Xn[0::2].copy()
    plan.v_poly = _quadratic_ppoly(t_nodes, v[0::2], v[1::2])
    plan.state_spline = hermite_ppoly(t_nodes, Xn[0::2], Fn[0::2])
    plan.effort = plan.cost = float(np.sum(h / 6 * 0.5 * (v[0:-1:2]**2 + 4 * v[1::2]**2
                                                          + v[2::2]**2)))
    plan.mesh_nodes = N + 1
    return plan, linear
