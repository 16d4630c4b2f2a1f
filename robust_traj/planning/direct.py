"""Direct transcription of the (robust) optimal control problem: a cross-check of the
indirect (Pontryagin) planner, with no costates and no shared numerics.

For the state X, the control u and the runtime parameters P of an
:class:`~robust_traj.planning.pmp.OptimalControlProblem`, with X' = f(X, u, P) in physical
time and the running cost L(X, u, P), the problem

    min  int_0^tf L(X, u, P) dt   s.t.  X' = f(X, u, P),  X(0) = X_0,  X(tf) = X_f,
         (and -u_max <= u <= u_max when the problem is bounded and not smooth,
          -speed_max <= x' <= speed_max for the actuated velocity when a speed_max is given)

is discretised by Hermite-Simpson collocation in separated form on a mesh
0 = t_0 < ... < t_N = tf, h_k = t_{k+1} - t_k.  The unknowns are the states X_k and the
controls u_k at the nodes and X_{k+1/2}, u_{k+1/2} at the midpoints; with
f_k = f(X_k, u_k, P) and f_{k+1/2} = f(X_{k+1/2}, u_{k+1/2}, P) the constraints are

    X_{k+1/2} - (X_k + X_{k+1})/2 - h_k/8 (f_k - f_{k+1})            = 0   (k = 0..N-1)
    X_{k+1} - X_k - h_k/6 (f_k + 4 f_{k+1/2} + f_{k+1})              = 0   (k = 0..N-1)
    X_0 = boundary_state(start),   X_N = boundary_state(goal),

and the objective is the Simpson quadrature

    J = sum_k h_k/6 (L_k + 4 L_{k+1/2} + L_{k+1}).

The effort is the same quadrature of 1/2 v^2 (v the reference).  When the problem is
bounded and not smooth the control *is* the reference and gets the exact hard bound
|u| <= u_max at every node and midpoint (the indirect planner uses the smooth
saturation instead).  In smooth mode the control is the jerk w of the reference state z
and is left unbounded: with a bound the reference is the smooth saturation SAT(z) of the
model itself (with nu = 1e-9, the planner's default), so no bound is imposed here.

The mesh is graded towards both ends (``graded_mesh`` of the TPBVP solver) when a
boundary-layer time scale ``layer`` (s) is given, e.g. the drive lag tau; uniform
otherwise.  The initial guess is a rigid poly5 move, never the indirect solution.
The dynamics and the running cost are the problem's SX functions, each mapped over all
points (``Function.map``) and called once from a thin MX graph of the decision vector, so
that the exact Hessian of the Lagrangian is built from the derivatives of one SX function
(an all-SX graph would inline every copy: about 10 s to build for the robust crane at
N = 200, against 0.2 s).  IPOPT solves the NLP through ``casadi.nlpsol``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .guesses import poly5
from .pmp import OptimalControlProblem
from ..bvp.mesh import graded_mesh


@dataclass
class DirectResult:
    """Outcome of :func:`solve_direct`.

    Attributes
    ----------
    success, message : IPOPT's success flag and return status.
    cost, effort : Simpson quadratures of L and of 1/2 v^2.
    t : (2N+1,) times of the nodes and midpoints, interleaved (t_0, t_1/2, t_1, ...).
    X : (2N+1, nX) states at those times.
    v : (2N+1,) reference at those times ((2N+1, k) for k inputs).
    u : (2N+1,) control at those times (the jerk w in smooth mode, else v; (2N+1, k)).
    iterations : IPOPT iterations.
    solve_time_s, build_time_s : wall time of the IPOPT solve and of building the NLP.
    """

    success: bool
    message: str
    cost: float
    effort: float
    t: np.ndarray
    X: np.ndarray
    v: np.ndarray
    iterations: int
    solve_time_s: float
    u: np.ndarray | None = None
    build_time_s: float = float("nan")


def _interleave(nodes, mids):
    """Rows of ``nodes`` (N+1, ...) and ``mids`` (N, ...) in time order."""
    out = np.empty((len(nodes) + len(mids),) + nodes.shape[1:])
    out[0::2], out[1::2] = nodes, mids
    return out


def hermite_simpson_defects(X, F, h):
    """The collocation constraints of the module docstring, midpoint rows then node rows
    interval by interval: states ``X`` and rates ``F`` (n, 2N + 1) at the nodes and
    midpoints interleaved, intervals ``h`` (N,)."""
    K = X.shape[1]
    Xk, Xm, Xk1 = X[:, 0:K - 1:2], X[:, 1:K:2], X[:, 2:K:2]
    Fk, Fm, Fk1 = F[:, 0:K - 1:2], F[:, 1:K:2], F[:, 2:K:2]
    H = ca.repmat(ca.DM(h).T, X.shape[0], 1)
    g_mid = Xm - (Xk + Xk1) / 2 - H / 8 * (Fk - Fk1)
    g_node = Xk1 - Xk - H / 6 * (Fk + 4 * Fm + Fk1)
    return ca.vec(ca.vertcat(g_mid, g_node))


def simpson(vals, h):
    """Simpson's rule sum_k h_k/6 (L_k + 4 L_{k+1/2} + L_{k+1}) of the row ``vals`` at the
    nodes and midpoints interleaved."""
    K = vals.shape[1]
    return ca.sum2(ca.DM(h).T / 6 * (vals[:, 0:K - 1:2] + 4 * vals[:, 1:K:2]
                                     + vals[:, 2:K:2]))


def _bounds(ocp, n_w, nX, K, u_max, speed_max):
    """(lbx, ubx) of the decision vector: |u| <= u_max for a bounded, not smooth problem
    (one bound per input, u column-major k x K); |x'| <= speed_max on the velocity entry
    of every point's X (column-major nX x K)."""
    lbx = -np.inf * np.ones(n_w)
    ubx = np.inf * np.ones(n_w)
    if ocp.bounded and not ocp.smooth:
        bound = np.tile(np.broadcast_to(np.asarray(u_max, float), (ocp.n_inputs,)), K)
        lbx[nX * K:], ubx[nX * K:] = -bound, bound
    if speed_max is not None:
        iv = ocp.plant.velocity_index + nX * np.arange(K)
        lbx[iv], ubx[iv] = -float(speed_max), float(speed_max)
    return lbx, ubx


def _guess(ocp, pvals, start, goal, tf, s, u_max, speed_max=None):
    """Rigid poly5 guess of X (K, nX) and u (K,) at normalised times ``s`` (with
    ``speed_max``, the speed clipped to it: IPOPT starts from a point inside its bounds)."""
    plant = ocp.plant
    p, dp, ddp = poly5(s)
    if ocp.n_inputs > 1:  # every actuated coordinate on the poly5, u its acceleration
        D = np.asarray(goal, float) - np.asarray(start, float)
        acc = np.outer(ddp, D) / tf**2
        X = np.zeros((len(s), ocp.nX))
        X[:, :plant.n_states] = plant.guess_states(
            np.asarray(start, float) + np.outer(p, D), np.outer(dp, D) / tf, acc, pvals)
        u = np.clip(acc, -np.asarray(u_max, float), np.asarray(u_max, float)) \
            if ocp.bounded else acc
        return X, u
    dddp = 60 - 360 * s + 360 * s**2
    D = goal - start
    if speed_max is not None:
        dp = np.clip(dp, -speed_max * tf / abs(D), speed_max * tf / abs(D))
    acc = D * ddp / tf**2
    X = np.zeros((len(s), ocp.nX))
    X[:, :plant.n_states] = plant.guess_states(start + D * p, D * dp / tf, acc, pvals)
    if ocp.smooth:
        X[:, ocp.nX - 1] = plant.guess_input(acc, pvals)
        u = plant.guess_input(D * dddp / tf**3, pvals)  # jerk of the reference guess
    else:
        u = plant.guess_input(acc, pvals)
        if ocp.bounded:
            u = np.clip(u, -u_max, u_max)
    return X, np.asarray(u, float)


def solve_direct(ocp: OptimalControlProblem, pvals, start, goal, tf, beta=0.0, gamma=500.0,
                 u_max=None, eps=1.0, n_intervals=200, layer=None, max_iter=500,
                 print_level=0, speed_max=None, input_weights=None) -> DirectResult:
    """Solve the optimal control problem ``ocp`` by Hermite-Simpson direct collocation.

    Parameters
    ----------
    ocp : the optimal control problem (from ``Planner().problem(...).ocp``).
    pvals : plant parameter values, in the order of ``ocp.plant.parameters``.
    start, goal, tf : rest-to-rest move of the actuated coordinate and its duration (s).
    beta, gamma, eps : cost weights, as in the planner (eps only matters in smooth mode).
    u_max : input bound; required when ``ocp.bounded``, not allowed otherwise.
    n_intervals : intervals of the uniform part of the mesh (``graded_mesh``'s n_mid).
    layer : boundary-layer time scale (s) for grading the mesh at both ends, or None.
    speed_max : hard bound on the actuated velocity |x'| at every node and midpoint (the
        indirect planner's barrier is left out of the cost: ``ocp`` is not speed-bounded).
    input_weights : the effort weights of inputs 2.. of a plant with several inputs
        (``start``, ``goal`` then one value per actuated coordinate, ``u_max`` one bound
        per input or one for all).
    max_iter, print_level : IPOPT options.

    Returns
    -------
    DirectResult
    """
    t_build = time.perf_counter()
    pvals = np.asarray(pvals, float)
    tf = float(tf)
    if ocp.bounded and u_max is None:
        raise ValueError("the problem is bounded: u_max is required")
    if not ocp.bounded and u_max is not None:
        raise ValueError("u_max given but the problem is not bounded")
    P = ocp.runtime_vector(pvals, tf, beta, gamma, 1e-9, u_max if ocp.bounded else 1.0, eps,
                           weights=input_weights)
    x0 = ocp.boundary_state(start, pvals)
    x1 = ocp.boundary_state(goal, pvals)

    if layer is not None and layer > 0:
        s = graded_mesh(tf, float(layer), n_mid=int(n_intervals))
    else:
        s = np.linspace(0.0, 1.0, int(n_intervals) + 1)
    h = np.diff(tf * s)
    N, nX, nu = len(h), ocp.nX, ocp.n_inputs
    K = 2 * N + 1  # nodes and midpoints

    # decision vector: [X at all points (nX x K, interleaved), u at all points (nu x K)];
    # MX so that each mapped SX function stays a single call node (fast to differentiate)
    w = ca.MX.sym("w", nX * K + nu * K)
    Xall = ca.reshape(w[:nX * K], nX, K)
    Uall = ca.reshape(w[nX * K:], nu, K)
    Pdm = ca.DM(P)
    F = ocp.dynamics.map(K)(Xall, Uall, Pdm)
    Lall, Eall, _ = ocp.running_cost.map(K)(Xall, Uall, Pdm)
    g = ca.vertcat(Xall[:, 0] - ca.DM(x0), hermite_simpson_defects(Xall, F, h),
                   Xall[:, K - 1] - ca.DM(x1))
    J = simpson(Lall, h)
    quad = ca.Function("quad", [w], [J, simpson(Eall, h)])
    lbx, ubx = _bounds(ocp, w.shape[0], nX, K, u_max, speed_max)

    s_all = _interleave(s, (s[:-1] + s[1:]) / 2)
    Xg, ug = _guess(ocp, pvals, start, goal, tf, s_all, u_max, speed_max)
    w0 = np.concatenate([Xg.ravel(), ug.ravel()])  # column-major nX x K == row-major (K, nX)

    opts = {"print_time": False,
            "ipopt.hessian_approximation": "exact",
            "ipopt.tol": 1e-10,
            "ipopt.max_iter": int(max_iter),
            "ipopt.print_level": int(print_level),
            "ipopt.sb": "yes"}
    solver = ca.nlpsol("direct", "ipopt", {"x": w, "f": J, "g": g}, opts)
    build_time = time.perf_counter() - t_build

    t0 = time.perf_counter()
    sol = solver(x0=w0, lbx=lbx, ubx=ubx, lbg=0, ubg=0)
    solve_time = time.perf_counter() - t0
    stats = solver.stats()

    wopt = np.asarray(sol["x"]).ravel()
    cost, effort = (float(q) for q in quad(wopt))
    Xopt = wopt[:nX * K].reshape(K, nX)
    uopt = wopt[nX * K:].reshape(K, nu)
    _, _, vref = ocp.running_cost.map(K)(Xopt.T, uopt.T, Pdm)
    vref = np.asarray(vref).T
    if nu == 1:
        uopt, vref = uopt.ravel(), vref.ravel()
    return DirectResult(success=bool(stats["success"]), message=str(stats["return_status"]),
                        cost=cost, effort=effort, t=tf * s_all, X=Xopt,
                        v=vref, iterations=int(stats["iter_count"]),
                        solve_time_s=solve_time, u=uopt, build_time_s=build_time)
