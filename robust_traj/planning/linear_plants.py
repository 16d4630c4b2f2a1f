"""Sampled plants linearised at rest and discretised exactly for a piecewise-linear
reference: the model of the fast range plan (``range_qp``; issue 22, section 1).

For sample k (parameters ``p_k``), in the deviation ``e = x - rest(goal)`` with the
Jacobians at rest ``A_k = df/dx``, ``B_k = df/dv``:

    e' = A_k e + B_k v + r_k(x),      r_k = f(x, v, p_k) - A_k e - B_k v

(``r_k`` the nonlinear remainder; the plants are linear in the actuated position, so
rest at the goal is rest at the start shifted).  On the mesh t_0 < .. < t_N with v linear
on each interval (v_i at the nodes) the linear part is exact:

    e_{i+1} = Phi_i e_i + (G0_i - G1_i / h_i) v_i + (G1_i / h_i) v_{i+1},
    [Phi_i G0_i G1_i] = the top block row of expm(h_i [[A, B, 0], [0, 0, 1], [0, 0, 0]]),

so that ``e_N = Psi_0 e_0 + T v`` (``Psi_i = Phi_{N-1} .. Phi_i``, ``T`` the terminal
map).  The remainder's effect on the end state, to first order in it, is

    delta_k = int_0^tf Psi_k(t) r_k(x_k(t)) dt          (trapezoid on the mesh nodes)

along the linear trajectory x_k(t): the correction that ``range_qp`` adds to the linear
end state.  It neglects the remainder's change by delta itself, a relative O(|x|^2) of
delta: 1e-7 m on the crane's 1 mm plans over L1 +-20 %, where delta is 2-3 um, but
2.6 mm of 24 mm for the violent plan over L1 and L2 +-20 % (swings of 0.12 rad), so
``remainder_correction`` iterates it (Picard) until it settles.  For the actuated lag
chain of an acceleration-driven plant the remainder is 0 (it is linear).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.linalg import expm

from ..models.base import SYMBOLIC, Plant
from ..native.codegen import compile_functions
from ..native.compiled_map import CompiledMap

ROW_STEP = 0.2  # omega_max * (W / M): the residual rows' time step (as ensemble's)
MAX_PICARD = 6  # Picard iterations of the remainder's correction at most
DYADIC_RTOL = 1e-10  # a width is the smallest times 2^p to this (relative): squarings give
                     # expm(Z w0 2^p), off from expm(Z w) by about ||Z w|| times the gap


_RHS = {}


def compiled_rhs(plant: Plant) -> ca.Function:
    """f(x, v, p) compiled (``native.codegen``, cached on disk; CasADi's virtual machine
    where no compiler is found), once per plant structure."""
    return _rhs_entry(plant)[0]


def _rhs_entry(plant: Plant):
    """(f compiled or not, its ``CompiledMap`` or None) of the plant's structure."""
    key = (plant.name, plant.structure)
    entry = _RHS.get(key)
    if entry is None:
        with SYMBOLIC:
            return _RHS.get(key) or _build_rhs_entry(plant, key)
    return entry


def _build_rhs_entry(plant: Plant, key):
    """``_rhs_entry``'s build (under ``SYMBOLIC``)."""
    name = f"rhs_{plant.name}_{plant.n_states}"
    f = ca.Function(name, [plant.x, plant.v, plant.p], [plant.f])
    (fun,), info = compile_functions([f], name)
    fast = None
    if info.get("library") and fun.class_name() == "External":
        try:
            fast = CompiledMap(info["library"], name, [False, False, False])
        except (RuntimeError, OSError, AttributeError):
            fast = None
    entry = _RHS[key] = (fun, fast)
    return entry


def rhs_at(plant: Plant, X, V, P) -> np.ndarray:
    """f at M points: ``X`` (M, n), ``V`` (M,), ``P`` (M, n_p) -> (M, n); through the
    compiled loop of ``native.compiled_map`` (no conversion to CasADi's matrices), else
    CasADi's mapped function."""
    fun, fast = _rhs_entry(plant)
    X = np.ascontiguousarray(X, float)
    M = len(X)
    if fast is not None:
        out = np.empty_like(X)
        fast([X, np.ascontiguousarray(np.reshape(V, (M, 1)), float),
              np.ascontiguousarray(P, float)], [out], M)
        return out
    return np.asarray(fun.map(M)(X.T, np.reshape(V, (1, M)), np.asarray(P).T)).T


def rest_jacobians(plant: Plant, sway: str) -> ca.Function:
    """(x, v, p) -> (df/dx, df/dv, ds/dx), built once per plant object and sway."""
    return plant.cached_function(("lin_jac", sway), lambda: ca.Function(
        f"{plant.name}_lin_jac", [plant.x, plant.v, plant.p],
        [ca.jacobian(plant.f, plant.x), ca.jacobian(plant.f, plant.v),
         ca.jacobian(plant.sways[sway].expr, plant.x)]))


@dataclass
class LinearPlants:
    """K plants linearised at rest at ``goal`` on the mesh ``t`` (N + 1 nodes).

    ``A`` (K, n, n), ``B`` (K, n), ``C`` (K, n) the Jacobians; ``Phi`` (K, N, n, n),
    ``G0``, ``G1`` (K, N, n) the exact interval maps (``G1`` the module docstring's
    ``G1_i / h_i``, the response to a unit increase of v over the interval); ``Psi`` (K, N+1, n, n)
    the propagators to the end; ``T`` (K, n, N+1) the terminal maps."""

    plant: Plant
    P: np.ndarray
    t: np.ndarray
    goal: float
    sway: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Phi: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    Psi: np.ndarray
    T: np.ndarray

    @property
    def K(self) -> int:
        return len(self.P)

    @property
    def n(self) -> int:
        return self.plant.n_states

    def joined(self, other: "LinearPlants", rows) -> "LinearPlants":
        """These plants and ``other``'s ``rows`` (the same plant, mesh, goal and sway)."""
        pick = np.asarray(rows, int)
        cat = {f: np.concatenate([getattr(self, f), getattr(other, f)[pick]])
               for f in ("P", "A", "B", "C", "Phi", "G0", "G1", "Psi", "T")}
        return LinearPlants(self.plant, t=self.t, goal=self.goal, sway=self.sway, **cat)

    def rest(self) -> np.ndarray:
        """rest(goal) of every sample, (K, n)."""
        return np.array([self.plant.rest_state(self.goal, p) for p in self.P])

    def end_deviation(self, e0, v) -> np.ndarray:
        """e(t_N) of every sample, (K, n), from the start deviations ``e0`` (K, n)."""
        return np.einsum("kij,kj->ki", self.Psi[:, 0], e0) + self.T @ v

    def node_deviations(self, e0, v, k: int | None = None) -> np.ndarray:
        """e(t_i) of every sample at every node, (K, N+1, n) (the forward recursion);
        of sample ``k`` alone, (N+1, n), when given (``e0`` then its (n,))."""
        Phi, G0, G1 = (self.Phi, self.G0, self.G1) if k is None else \
            (self.Phi[k:k + 1], self.G0[k:k + 1], self.G1[k:k + 1])
        e = np.array(e0, float).reshape(len(Phi), self.n)
        out = np.empty((len(Phi), len(self.t), self.n))
        out[:, 0] = e
        for i in range(len(self.t) - 1):
            e = np.einsum("kij,kj->ki", Phi[:, i], e) + G0[:, i] * v[i] \
                + G1[:, i] * (v[i + 1] - v[i])
            out[:, i + 1] = e
        return out if k is None else out[0]

    def node_map(self, k: int = 0):
        """(M (N+1, n, N+1), W (N+1, n, n)): sample k's ``e(t_i) = W_i e0 + M_i v``."""
        N1, n = len(self.t), self.n
        M = np.zeros((N1, n, N1))
        W = np.empty((N1, n, n))
        W[0] = np.eye(n)
        for i in range(N1 - 1):
            M[i + 1] = self.Phi[k, i] @ M[i]
            M[i + 1, :, i] += self.G0[k, i] - self.G1[k, i]
            M[i + 1, :, i + 1] += self.G1[k, i]
            W[i + 1] = self.Phi[k, i] @ W[i]
        return M, W

    def dense_deviations(self, e0, v, k: int = 0, sub: int = 8):
        """(times, e (T, n)): sample k's exact linear trajectory at ``sub`` points per
        interval (the node's and ``sub - 1`` between), and the last node: the augmented
        state [e; v(t); v'] stepped by expm(h Z / sub) (dyadic widths: squarings)."""
        t, n = self.t, self.n
        h = np.diff(t)
        Z = np.zeros((1, n + 2, n + 2))
        Z[0, :n, :n], Z[0, :n, n], Z[0, n, n + 1] = self.A[k], self.B[k], 1.0
        widths, which = interval_widths(t)
        Es = batched_expm_at(Z, widths / sub)[0]
        nodes = self.node_deviations(e0, v, k)
        times, out = [], []
        for i in range(len(h)):
            z = np.concatenate([nodes[i], [v[i], (v[i + 1] - v[i]) / h[i]]])
            for j in range(sub):
                times.append(t[i] + j * h[i] / sub)
                out.append(z[:n])
                z = Es[which[i]] @ z
        times.append(t[-1])
        out.append(nodes[-1])
        return np.array(times), np.array(out)

    def remainder_correction(self, e0, v, converged=None, max_iterations: int = MAX_PICARD,
                             start=None, trajectory: bool = False):
        """delta (K, n): the nonlinear remainder's effect on the end state along the
        linear trajectories from ``e0`` under ``v``, by Picard iteration of

            d' = A d + r(x_lin + d),   d(0) = 0      (d = x - x_lin, exact)

        with the trapezoid on the mesh nodes, d_{i+1} = Phi_i d_i + h_i/2 (Phi_i r_i +
        r_{i+1}); the first iterate is the first-order correction of the module
        docstring.  It stops when ``converged(d_old, d_new)`` (end values, (K, n)) holds
        (None: when no entry of the end value moved by more than 1e-3 of the largest),
        after ``max_iterations`` at most.  ``start``: an earlier call's d (K, N+1, n) to
        iterate from (a nearby v's: fewer iterations); ``trajectory``: return (delta,
        d) instead of delta."""
        K, N1, n = self.K, len(self.t), self.n
        E = self.node_deviations(e0, v)
        rest = self.rest()[:, None, :]
        V = np.tile(v, K)
        Pn = np.repeat(self.P, N1, axis=0)
        h = np.diff(self.t)
        warm = start is not None and np.shape(start) == E.shape
        d = np.array(start, float) if warm else np.zeros_like(E)
        for it in range(int(max_iterations)):
            D = E + d
            F = rhs_at(self.plant, (D + rest).reshape(K * N1, n), V, Pn).reshape(K, N1, n)
            R = F - np.einsum("kij,ktj->kti", self.A, D) - self.B[:, None, :] * v[None, :, None]
            new = np.empty_like(d)
            new[:, 0] = 0.0
            for i in range(N1 - 1):
                new[:, i + 1] = np.einsum("kij,kj->ki", self.Phi[:, i],
                                          new[:, i] + (h[i] / 2) * R[:, i]) \
                    + (h[i] / 2) * R[:, i + 1]
            old, d = d[:, -1], new
            if it == 0 and not warm:
                continue
            done = converged(old, d[:, -1]) if converged is not None else \
                np.max(np.abs(d[:, -1] - old)) <= 1e-3 * np.max(np.abs(d[:, -1]))
            if done:
                break
        return (d[:, -1], d) if trajectory else d[:, -1]

    def residual_rows(self, window: float, step: float = ROW_STEP) -> np.ndarray:
        """``G`` (K, M+1, n): ``G_k e(t_N)`` is sample k's linearised sway at t_j = j W / M
        after the move, ``C_k expm(A_k t_j)``; M from the fastest mode of the samples,
        ``omega_max W / M <= step``."""
        omega = max(float(np.max(np.abs(np.linalg.eigvals(self.A).imag), initial=0.0)),
                    1e-9)
        M = int(max(8, math.ceil(window * omega / step)))
        E = batched_expm_at(self.A, [window / M])[:, 0]
        b = max(1, int(math.isqrt(M + 1)))  # rows j = q b + r: C E^(q b) E^r
        powers = np.empty((self.K, b, self.n, self.n))
        powers[:, 0] = np.eye(self.n)
        for r in range(1, b):
            powers[:, r] = powers[:, r - 1] @ E
        step_b = powers[:, b - 1] @ E
        Q = -(-(M + 1) // b)
        heads = np.empty((self.K, Q, self.n))
        head = self.C.copy()
        for q in range(Q):
            heads[:, q] = head
            head = np.einsum("ki,kij->kj", head, step_b)
        rows = np.einsum("kqi,krij->kqrj", heads, powers).reshape(self.K, Q * b, self.n)
        return rows[:, :M + 1]


def batched_expm_at(Z, widths) -> np.ndarray:
    """expm(Z_k w_j) for every matrix of ``Z`` (K, m, m) and width of ``widths`` (W,):
    (K, W, m, m).  Widths that are the smallest times a power of two (``dyadic_mesh``) are
    squarings of the smallest's; the smallest's is a Taylor series of 16 terms after
    scaling ||Z w|| below 1/2 (truncation below 1e-20)."""
    widths = np.asarray(widths, float)
    w0 = float(widths.min())
    norm = float(np.max(np.abs(Z).sum(axis=-1))) * w0
    s = max(0, int(math.ceil(math.log2(max(norm, 1e-300) / 0.5))))
    X = Z * (w0 / 2**s)
    E = np.broadcast_to(np.eye(Z.shape[-1]), Z.shape).copy()
    term = E.copy()
    for j in range(1, 17):
        term = term @ X / j
        E = E + term
    for _ in range(s):
        E = E @ E
    ratio = widths / w0
    powers = np.round(np.log2(ratio)).astype(int)
    out = np.empty((Z.shape[0], len(widths)) + Z.shape[1:])
    if np.all(np.abs(2.0**powers - ratio) <= DYADIC_RTOL * ratio):
        cur, level = E, 0
        for j in np.argsort(powers):
            while level < powers[j]:
                cur, level = cur @ cur, level + 1
            out[:, j] = cur
        return out
    for j, w in enumerate(widths):  # not dyadic: each width on its own
        out[:, j] = expm(Z * w)
    return out


def dyadic_mesh(tf: float, layer: float, n_mid: int = 100, per_level: int = 2) -> np.ndarray:
    """Mesh on [0, tf]: ``n_mid`` uniform intervals of width h in the middle and towards
    both ends ``per_level`` intervals of each width h / 2, h / 4, .. down to the first
    below ``layer / 4`` (the lag's boundary layers, as ``bvp.mesh.graded_mesh``): every
    width is the smallest times a power of two, so that their matrix exponentials are
    squarings of one (``batched_expm_at``)."""
    levels = 0
    if layer > 0:
        while True:
            edge = per_level * sum(2.0**-j for j in range(1, levels + 1))
            h = tf / (n_mid + 2 * edge)
            if h / 2**levels < layer / 4 or levels > 40:
                break
            levels += 1
    edge = per_level * sum(2.0**-j for j in range(1, levels + 1))
    h = tf / (n_mid + 2 * edge)
    left = [h / 2**j for j in range(levels, 0, -1) for _ in range(per_level)]
    steps = np.array(left + [h] * n_mid + left[::-1])
    t = np.concatenate([[0.0], np.cumsum(steps)])
    t[-1] = tf
    return t


def interval_widths(t):
    """(widths, which): the distinct widths of the mesh ``t``'s intervals and each
    interval's, exact up to the rounding of the nodes (a dyadic mesh's w0 2^p exactly,
    w0 from the whole span; else equal ones grouped at their mean)."""
    h = np.diff(t)
    powers = np.round(np.log2(h / h.min()))
    if np.all(np.abs(h / h.min() - 2.0**powers) <= 1e-9 * 2.0**powers):
        levels, which = np.unique(powers, return_inverse=True)
        widths = (t[-1] - t[0]) / np.sum(2.0**powers) * 2.0**levels
    else:
        _, which = np.unique(np.round(h / h.min(), 9), return_inverse=True)
        widths = np.bincount(which.reshape(-1), h) / np.bincount(which.reshape(-1))
    return widths, which.reshape(-1)


def linearise_samples(plant: Plant, P, t_nodes, goal: float, sway: str) -> LinearPlants:
    """``LinearPlants`` of the parameter rows ``P`` (K, n_params) on ``t_nodes``."""
    P = np.atleast_2d(np.asarray(P, float))
    K, n = len(P), plant.n_states
    t = np.asarray(t_nodes, float)
    fun = rest_jacobians(plant, sway).map(K)
    X = np.array([plant.rest_state(goal, p) for p in P]).T
    Aall, Ball, Call = (np.asarray(m) for m in fun(X, np.zeros((1, K)), P.T))
    A = Aall.reshape(n, K, n).transpose(1, 0, 2)
    B = Ball.reshape(n, K).T
    C = Call.reshape(K, n)
    h = np.diff(t)
    widths, which = interval_widths(t)
    Z = np.zeros((K, n + 2, n + 2))
    Z[:, :n, :n] = A
    Z[:, :n, n] = B
    Z[:, n, n + 1] = 1.0
    Ez = batched_expm_at(Z, widths)[:, which]  # (K, N, n+2, n+2), per interval
    Phi = Ez[:, :, :n, :n]
    G0 = Ez[:, :, :n, n]
    G1 = Ez[:, :, :n, n + 1] / h[None, :, None]
    N = len(h)
    Psi = np.empty((K, N + 1, n, n))
    T = np.zeros((K, n, N + 1))
    Pm = np.broadcast_to(np.eye(n), (K, n, n)).copy()
    Psi[:, N] = Pm
    for i in range(N - 1, -1, -1):
        T[:, :, i + 1] += np.einsum("kij,kj->ki", Pm, G1[:, i])
        T[:, :, i] += np.einsum("kij,kj->ki", Pm, G0[:, i] - G1[:, i])
        Pm = Pm @ Phi[:, i]
        Psi[:, i] = Pm
    return LinearPlants(plant, P, t, float(goal), sway, A, B, C, Phi, G0, G1, Psi, T)
