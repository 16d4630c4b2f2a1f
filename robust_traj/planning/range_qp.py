"""The least-effort move whose residual stays within a tolerance at many sampled plants,
as a sequence of convex quadratic programmes (issue 22, section 1): the fast step of
the range plan (``verified.range_planner``).

On the plants of ``linear_plants`` (linearised at rest, exact for a reference v linear
between the mesh nodes) the problem of ``ensemble`` is a QP in the nodal values v:

    min  1/2 v' Q v            (Q: int_0^tf 1/2 v^2 dt of the piecewise-linear v, exact)
    s.t. the planning model's actuated coordinate at rest at the goal    (3 equalities)
         |G_k (Psi_k e0_k + T_k v + delta_k)_j| <= tol_k     (every sample k, row j)
         |v_i| <= u_max                                       (when bounded)
         |x'(t_i)| <= speed_max    (the planning model's actuated speed at the nodes)

with ``G_k`` the residual rows (the linearised free oscillation over the window, as in
``ensemble``) and ``delta_k`` the first-order effect of the nonlinear remainder on the
end state (``LinearPlants.remainder_correction``), taken from the previous iterate: a
fixed-point iteration that stops when the plan meets every row with the correction of
its own v.  The rows enter by exchange: the QP holds only rows that some iterate brought
within ``NEAR`` of their tolerance (the local maxima in time of each sample's residual,
and their neighbours in time), and DAQP (a dual active-set method, through CasADi's
``conic``) solves it exactly; every row is checked after each solve.

A QP that DAQP finds infeasible is infeasible for the linearised plants with those
corrections (the problem is convex: no local optimum hides a feasible point).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .linear_plants import ROW_STEP, LinearPlants

MAX_ITERATIONS = 12
FEASIBILITY = 1e-3   # a row met within this share of its tolerance (the QP's tolerances are
                     # (1 - MARGIN) tol with MARGIN 1e-2; the check is against tol)
SETTLED = 5e-4       # the remainder's Picard iteration stops when no row moves more
                     # than this share of its tolerance
FAR = 1e-2           # an iterate whose rows are this much over (after one Picard step)
                     # gets its rows without the correction iterated to the end
NEAR = 0.9           # rows above this share of their tolerance (time maxima) join the QP
DAQP_OPTIONS = {"primal_tol": 1e-10}


@dataclass
class QPSolution:
    """``v`` (N+1,) the nodal reference (None when it failed); ``status`` "solved",
    "infeasible" or "not converged"; ``delta`` (K, n) the remainder corrections of ``v``;
    ``scaled`` (K, M+1) the rows' |residual| / tol at v (with delta); ``qp_solves``,
    ``rows`` (how many rows the last QP held)."""

    v: np.ndarray | None
    status: str
    message: str = ""
    delta: np.ndarray | None = None
    scaled: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    effort: float = math.nan
    qp_solves: int = 0
    rows: int = 0
    active: np.ndarray | None = None  # the rows the QP held, for a warm next solve


def effort_matrix(t: np.ndarray) -> np.ndarray:
    """Q with 1/2 v' Q v = int 1/2 v^2 dt for v linear between the nodes ``t``:
    per interval h/3 on the diagonal, h/6 beside it."""
    h = np.diff(t)
    Q = np.zeros((len(t), len(t)))
    i = np.arange(len(h))
    Q[i, i] += h / 3
    Q[i + 1, i + 1] += h / 3
    Q[i, i + 1] += h / 6
    Q[i + 1, i] += h / 6
    return Q


def dense_dm(a) -> ca.DM:
    """A dense CasADi matrix of the 2-D array ``a`` (through a list: CasADi's own numpy
    conversion takes twice as long)."""
    a = np.asarray(a, float)
    return ca.DM(ca.Sparsity.dense(*a.shape), a.ravel(order="F").tolist())


class RangeQP:
    """The QP of the module docstring on ``lin`` (row 0 of its samples the planning
    model), from the start deviations ``e0`` (K, n), with residual rows over
    ``window`` s every ``row_step / omega_max``."""

    def __init__(self, lin: LinearPlants, e0, window: float, u_max: float | None = None,
                 row_step: float = ROW_STEP, speed_max: float | None = None):
        self.lin = lin
        self.e0 = np.asarray(e0, float)
        self.G = lin.residual_rows(window, row_step)
        self.R = self.G @ lin.T                                          # (K, M+1, N+1)
        self.c = np.einsum("kmi,ki->km", self.G,
                           np.einsum("kij,kj->ki", lin.Psi[:, 0], self.e0))
        self.Q = effort_matrix(lin.t)
        self._Q = dense_dm(self.Q)
        plant = lin.plant
        ends = [i for i in (plant.position_index, plant.velocity_index, plant.input_index)
                if i is not None]
        self.E = lin.T[0][ends]
        self.e = -(lin.Psi[0, 0] @ self.e0[0])[ends]
        self.u_max = u_max
        self.speed_max = speed_max  # on the planning model's actuated speed at the nodes
        if speed_max is not None:
            M, W = lin.node_map(0)
            vi = plant.velocity_index
            self.S, self.s = M[:, vi, :], W[:, vi, :] @ self.e0[0]

    def seed_rows(self, v, tols, active):
        """``active`` with the rows ``solve`` would add at ``v`` for the plants that have
        none (plants just appended): their residual's time maxima above NEAR and the
        neighbours (``None``: for every plant)."""
        tols = np.asarray(tols, float)
        add = _rows_to_add(self.scaled_rows(v, self.correction(v, tols), tols))
        if active is None:
            return add
        empty = ~active.any(axis=1)
        out = active.copy()
        out[empty] = add[empty]
        return out

    def correction(self, v, tols, iterations: int | None = None) -> np.ndarray:
        """delta (K, n) of ``v``: the remainder's correction iterated (from the last
        call's) until no row moves by more than SETTLED of its tolerance ``tols`` (K,),
        or ``iterations`` Picard steps."""
        kw = {} if iterations is None else {"max_iterations": iterations}
        delta, self._picard = self.lin.remainder_correction(
            self.e0, v, self._settled(tols), start=getattr(self, "_picard", None),
            trajectory=True, **kw)
        return delta

    def _settled(self, tols):
        """The Picard iteration's test: no residual row moved by more than SETTLED of its
        tolerance."""
        tols = np.asarray(tols, float)

        def converged(old, new):
            moved = np.abs(np.einsum("kmi,ki->km", self.G, new - old)) / tols[:, None]
            return float(moved.max()) <= SETTLED
        return converged

    def scaled_rows(self, v, delta, tols) -> np.ndarray:
        """|residual row| / tol of every sample at ``v`` with the corrections ``delta``."""
        s = self.R @ v + self.c + np.einsum("kmi,ki->km", self.G, delta)
        return np.abs(s) / np.asarray(tols, float)[:, None]

    def _qp(self, active, delta, tols):
        """One QP with the rows ``active`` (K, M+1 booleans): (v, status)."""
        k, j = np.nonzero(active)
        off = self.c[k, j] + np.einsum("ri,ri->r", self.G[k, j], delta[k])
        A = [self.E, self.R[k, j] / tols[k, None]]
        lba = [self.e, (-tols[k] - off) / tols[k]]
        uba = [self.e, (tols[k] - off) / tols[k]]
        if self.speed_max is not None:
            A.append(self.S)
            lba.append(-self.speed_max - self.s)
            uba.append(self.speed_max - self.s)
        A, lba, uba = np.vstack(A), np.concatenate(lba), np.concatenate(uba)
        nv = len(self.lin.t)
        bound = np.inf if self.u_max is None else float(self.u_max)
        solver = ca.conic("range_qp", "daqp",
                          {"h": ca.Sparsity.dense(nv, nv), "a": ca.Sparsity.dense(*A.shape)},
                          {"error_on_fail": False, "daqp": DAQP_OPTIONS})
        out = solver(h=self._Q, g=np.zeros(nv), a=dense_dm(A), lba=lba, uba=uba,
                     lbx=np.full(nv, -bound), ubx=np.full(nv, bound))
        stats = solver.stats()
        if stats.get("success", False):
            return np.asarray(out["x"]).ravel(), "solved"
        flag = str(stats.get("return_status", ""))
        return None, "infeasible" if "nfeasib" in flag or "-1" == flag else flag

    def _failure(self, status, active, delta, tols):
        """(status, message) of a QP DAQP did not solve: "infeasible" when DAQP found it
        infeasible and HiGHS' linear programme on the same rows and corrections finds no
        feasible point either (a subset of the rows without one: neither has the whole),
        else "not converged"."""
        if status != "infeasible":
            return "not converged", f"DAQP: {status}"
        if self.feasible_point(active, delta, tols):
            return "not converged", ("DAQP found the QP infeasible, HiGHS found a feasible "
                                     "point: not proven")
        return "infeasible", "DAQP and HiGHS' linear programme: no feasible point"

    def feasible_point(self, active, delta, tols) -> bool:
        """Whether HiGHS (``scipy.optimize.linprog``) finds a point meeting the rows
        ``active`` (K, M+1 booleans) with the corrections ``delta``, the end conditions
        and the bounds: an independent check of DAQP's infeasibility."""
        from scipy.optimize import linprog
        tols = np.asarray(tols, float)
        k, j = np.nonzero(active)
        o = (self.c[k, j] + np.einsum("ri,ri->r", self.G[k, j], delta[k])) / tols[k]
        R = self.R[k, j] / tols[k, None]
        A_ub, b_ub = [R, -R], [1 - o, 1 + o]
        if self.speed_max is not None:
            A_ub += [self.S, -self.S]
            b_ub += [self.speed_max - self.s, self.speed_max + self.s]
        bound = None if self.u_max is None else float(self.u_max)
        nv = self.R.shape[-1]
        res = linprog(np.zeros(nv), A_ub=np.vstack(A_ub),
                      b_ub=np.concatenate(b_ub), A_eq=self.E, b_eq=self.e,
                      bounds=[(None if bound is None else -bound, bound)] * nv,
                      method="highs")
        return res.status != 2

    def solve(self, tols, max_iterations: int = MAX_ITERATIONS,
              active=None) -> QPSolution:
        """The exchange and the remainder's fixed point (module docstring); ``tols``
        (K,) each sample's tolerance; ``active`` rows to start with (None: none)."""
        tols = np.asarray(tols, float)
        K = self.lin.K
        active = np.zeros(self.c.shape, bool) if active is None else active.copy()
        delta = np.zeros((K, self.lin.n))
        out = QPSolution(None, "not converged")
        for it in range(int(max_iterations)):
            v, status = self._qp(active, delta, tols)
            out.qp_solves, out.rows = it + 1, int(active.sum())
            if v is None:
                out.status, out.message = self._failure(status, active, delta, tols)
                return out
            delta = self.correction(v, tols, iterations=1)  # warm: one Picard step
            scaled = self.scaled_rows(v, delta, tols)
            if scaled.max() <= 1 + FAR:  # near: the correction to the end
                delta = self.correction(v, tols)
                scaled = self.scaled_rows(v, delta, tols)
            out.v, out.delta, out.scaled, out.active = v, delta, scaled, active.copy()
            out.effort = float(0.5 * v @ self.Q @ v)
            if not (scaled > 1 + FEASIBILITY).any():
                out.status = "solved"
                return out
            active |= _rows_to_add(scaled)
        out.status = "not converged"
        out.message = (f"the rows were not all met after {max_iterations} QPs (worst "
                       f"{float(out.scaled.max()):.4g} of its tolerance)")
        return out


def _rows_to_add(scaled) -> np.ndarray:
    """Booleans (K, M+1): the rows above NEAR of their tolerance that are local maxima in
    time, and their neighbours in time (the peaks move between the rows as v changes)."""
    add = (scaled > NEAR) & _local_maxima_in_time(scaled)
    add[:, 1:] |= add[:, :-1].copy()
    add[:, :-1] |= add[:, 1:].copy()
    return add


def _local_maxima_in_time(scaled) -> np.ndarray:
    """Booleans (K, M+1): the rows not below either time neighbour."""
    left = np.concatenate([np.full((scaled.shape[0], 1), -np.inf), scaled[:, :-1]], axis=1)
    right = np.concatenate([scaled[:, 1:], np.full((scaled.shape[0], 1), -np.inf)], axis=1)
    return (scaled >= left) & (scaled >= right)
