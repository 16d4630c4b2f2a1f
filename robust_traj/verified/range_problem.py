"""The range plan's problem on the plants of its grid (``range_planner``): the grid's
plants (the planning model first) linearised on the reference's mesh
(``planning.linear_plants``), their QP (``planning.range_qp``) and check rows, the plan
of a QP solution, and the points between the grid's checked next to the plants near
the tolerance (and appended as plants when above it).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import PPoly

from ..bvp.hermite import hermite_ppoly
from ..errors import InputError
from ..models.base import Plant
from ..planning.linear_plants import dyadic_mesh, linearise_samples, rhs_at
from ..planning.range_qp import SETTLED, RangeQP
from ..planning.result import PlanResult
from ..simulation.simulate import simulate_compiled

MARGIN = 0.01       # the plants' tolerance in the QP is (1 - MARGIN) tol
MESH_INTERVALS = 40  # uniform intervals of the reference's mesh (the crane's effort
                     # over L1 +-20 % moves by 5e-5 relative from 40 to 400, over L1
                     # and L2 +-20 % by 4e-3: bench/range.py)
QP_ROW_STEP = 0.2     # the QP's rows: omega_max W / M (a sampled peak within 0.5 %)
CHECK_ROW_STEP = 0.05  # the check's rows (within 0.03 %)
BETWEEN_AT = 0.9     # plants above this share of the tolerance: their neighbours half
                     # a step of their level away are checked too (and planned when
                     # above it; the grid's level 0, its half-step points 1, ...)
MAX_LEVEL = 4        # the finest step: the grid's / 2^MAX_LEVEL


def _values(plant, parameters, names, factors):
    """Parameter vectors (len(factors), n_params) with ``names`` scaled by ``factors``."""
    base = plant.parameter_vector(parameters)
    idx = [plant.parameter_names.index(n) for n in names]
    out = np.tile(base, (len(factors), 1))
    out[:, idx] *= np.asarray(factors, float)
    return out


def sample_starts(plant, start_state, P):
    """A re-plan's start state of each parameter vector of ``P`` (None: from rest): where
    the running plan's reference, from rest at its start, leaves that plant at the switch
    (``simulate_compiled``, 1 ms output grid joined with the plan's nodes); a measured
    state is every plant's (it carries no model error)."""
    if start_state is None:
        return None
    source = start_state.source
    if source is None:
        return np.tile(start_state.x, (len(P), 1))
    if getattr(source, "start_state", None) is not None:
        raise InputError("start_state", "a range re-plan starts from a plan that started "
                                        "at rest (its sampled plants' states at the switch "
                                        "are not known for a chain of re-plans), or from a "
                                        "measured state")
    t_s = start_state.switch_time
    out = []
    for p in P:
        x = plant.rest_state(source.start, p)
        if t_s > 0:
            knots = source.v_poly.x[source.v_poly.x < t_s]
            x = simulate_compiled(plant, p, source.v_poly, t_s, t_end=t_s, x0=x, dt=1e-3,
                                  breakpoints=knots).x[-1]
        out.append(np.asarray(x, float))
    return np.array(out)


def _planning_model_first(grid):
    """(factors, back): the plants of the QP, the planning model (factors 1) first and
    then the grid's others, and where each grid row is among them."""
    nominal = np.flatnonzero(np.all(np.isclose(grid, 1.0, rtol=0, atol=1e-12), axis=1))
    if len(nominal):
        order = np.r_[nominal[0], np.delete(np.arange(len(grid)), nominal[0])]
        return grid[order], np.argsort(order)
    return np.vstack([np.ones(grid.shape[1]), grid]), np.arange(1, len(grid) + 1)


@dataclass
class RangeProblem:
    """The range's QP (``planning.range_qp``) on the grid plants ``factors`` (the
    planning model first; ``back`` where each grid row is among them), their check
    rows, and the move."""

    plant: Plant
    factors: np.ndarray
    back: np.ndarray
    lin: object
    e0: np.ndarray
    qp: RangeQP
    check: np.ndarray
    start: float
    goal: float
    sway: str
    u_max: float | None
    build: dict = field(default_factory=dict)  # range_problem's arguments
    # each plant's refinement level: 0 the grid's (and the planning model's), l + 1 a
    # point half of level l's step from a plant of level l
    levels: np.ndarray = field(default_factory=lambda: np.zeros(0, int))

    def extended(self, picked, tols, active):
        """(problem, tols, active) with the last ``between`` check's points ``picked``
        (booleans) appended as plants (their linearisations reused; tolerance
        (1 - MARGIN) tol, no rows yet; the others keep theirs)."""
        cand, levels, lin_c, e0_c, d_c = self._between
        rows = np.flatnonzero(picked)
        kw = self.build
        lin = self.lin.joined(lin_c, rows)
        e0 = np.vstack([self.e0, e0_c[rows]])
        qp = RangeQP(lin, e0, kw["window"], self.u_max, QP_ROW_STEP, kw["speed_max"])
        qp.speed_max = self.qp.speed_max
        old_d = getattr(self.qp, "_picard", None)
        if old_d is not None:
            qp._picard = np.concatenate([old_d, d_c[rows]])
        prob = RangeProblem(self.plant, np.vstack([self.factors, cand[rows]]), self.back,
                            lin, e0, qp, lin.residual_rows(kw["window"], CHECK_ROW_STEP),
                            self.start, self.goal, self.sway, self.u_max, kw,
                            np.concatenate([self.levels, levels[rows]]))
        tol = self.build["tolerance"]
        tols = np.concatenate([tols, np.full(len(rows), (1 - MARGIN) * tol)])
        if active is not None and active.shape[1] == qp.c.shape[1]:
            active = np.vstack([active, np.zeros((len(rows), active.shape[1]), bool)])
        else:
            active = None
        return prob, tols, active

    def between(self, sol, res, tol):
        """(factors (R, d), levels (R,), residuals (R,)): the points half a step of its
        level (along one axis or more) from every plant whose residual is above
        BETWEEN_AT tol, up to MAX_LEVEL, not among the plants, evaluated as the plants
        are (``residuals``) at ``sol``."""
        grid, rels = self.build["grid"], self.build["rels"]
        d = grid.shape[1]
        hot = (res > BETWEEN_AT * tol) & (self.levels < MAX_LEVEL)
        none = np.zeros((0, d)), np.zeros(0, int), np.zeros(0)
        if not hot.any():
            return none
        half = np.array([np.min(np.diff(np.unique(grid[:, j]))) / 2
                         if len(np.unique(grid[:, j])) > 1 else 0.0 for j in range(d)])
        steps = np.array(list(itertools.product((-1, 0, 1), repeat=d)))
        steps = steps[np.any(steps != 0, axis=1)] * half
        scale = 2.0 ** -self.levels[hot]
        cand = (self.factors[hot][:, None, :]
                + scale[:, None, None] * steps[None]).reshape(-1, d)
        level = np.repeat(self.levels[hot] + 1, len(steps))
        origin = np.repeat(np.flatnonzero(hot), len(steps))  # the plant it is next to
        lo, hi = 1 - np.asarray(rels), 1 + np.asarray(rels)
        inside = np.all((cand >= lo - 1e-12) & (cand <= hi + 1e-12), axis=1)
        cand, level, origin = cand[inside], level[inside], origin[inside]
        cand, first = np.unique(np.round(cand, 12), axis=0, return_index=True)
        level, origin = level[first], origin[first]
        near = np.array([np.any(np.all(np.isclose(self.factors, c, rtol=0, atol=1e-9),
                                       axis=1)) for c in cand], bool)
        cand, level, origin = cand[~near], level[~near], origin[~near]
        if not len(cand):
            return none
        b = self.build
        P = _values(self.plant, b["parameters"], b["names"], cand)
        lin = linearise_samples(self.plant, P, self.lin.t, self.goal, self.sway)
        starts = sample_starts(self.plant, b["start_state"], P)
        x0 = np.array([self.plant.rest_state(self.start, p) for p in P]) \
            if starts is None else starts
        e0 = x0 - lin.rest()
        check = lin.residual_rows(b["window"], CHECK_ROW_STEP)
        known = getattr(self.qp, "_picard", None)  # its neighbour's: a near start

        def settled(old, new):
            moved = np.abs(np.einsum("kmi,ki->km", check, new - old))
            return float(moved.max()) <= SETTLED * tol
        delta, d = lin.remainder_correction(
            e0, sol.v, settled, start=None if known is None else known[origin],
            trajectory=True)
        ends = lin.end_deviation(e0, sol.v) + delta
        self._between = (cand, level, lin, e0, d)
        return cand, level, np.max(np.abs(np.einsum("kmi,ki->km", check, ends)), axis=1)

    def peak_speed(self, sol, sub: int = 8) -> float:
        """The planning model's peak |x'| of the actuated coordinate at ``sol``: exact
        for the linear chain at ``sub`` points per interval."""
        _, E = self.lin.dense_deviations(self.e0[0], sol.v, 0, sub)
        return float(np.max(np.abs(E[:, self.plant.velocity_index])))

    def residuals(self, sol) -> np.ndarray:
        """Each plant's residual peak on the check's rows at ``sol`` (with its remainder
        corrections), in the order of ``factors``."""
        ends = self.lin.end_deviation(self.e0, sol.v) + sol.delta
        return np.max(np.abs(np.einsum("kmi,ki->km", self.check, ends)), axis=1)

    def plan(self, sol, start_state=None) -> PlanResult:
        """The PlanResult of the QP's nodal reference ``sol.v``: v linear between the
        mesh nodes; the planning model's states at the nodes its linearised ones (the
        actuated lag chain's exact) with the cubic Hermite interpolant through f there;
        the effort ``1/2 v' Q v`` (exact for the piecewise-linear v)."""
        plant, lin = self.plant, self.lin
        t, v = lin.t, sol.v
        X = lin.node_deviations(self.e0[0], v, 0) + plant.rest_state(self.goal, lin.P[0])
        F = rhs_at(plant, X, v, np.tile(lin.P[0], (len(t), 1)))
        options = dict(beta=0.0, gamma=0.0, u_max=self.u_max, smooth=False, sway=self.sway,
                       cost_form="squared")
        plan = PlanResult(True, "solved", plant.name, plant.parameter_dict(lin.P[0]), (),
                          options, float(self.start), float(self.goal), float(t[-1]),
                          state_names=plant.state_names, input_unit=plant.input_unit)
        plan.t, plan.v, plan.states = t, v.copy(), X
        plan.v_poly = PPoly(np.vstack([np.diff(v) / np.diff(t), v[:-1]]), t)
        plan.state_spline = hermite_ppoly(t, X, F)
        plan.effort = plan.cost = sol.effort
        plan.mesh_nodes = len(t)
        plan.newton_iterations = sol.qp_solves
        plan.start_state = start_state
        return plan


def range_problem(plant, parameters, names, grid, *, start, goal, duration, window, sway,
                  u_max=None, start_state=None, speed_max=None, tolerance=None,
                  rels=None) -> RangeProblem:
    """The ``RangeProblem`` of the grid ``grid`` (factors of ``names``) for the move
    ``start -> goal`` in ``duration`` s (``start_state``: a re-plan's, every plant from
    where the running plan left it); ``tolerance`` and ``rels`` (the range's
    half-widths) for ``extended`` and ``between``."""
    build = dict(parameters=parameters, names=names, grid=grid, window=window,
                 start_state=start_state, speed_max=speed_max, tolerance=tolerance,
                 rels=rels if rels is not None else np.max(np.abs(grid - 1), axis=0))
    factors, back = _planning_model_first(grid)
    P = _values(plant, parameters, names, factors)
    starts = sample_starts(plant, start_state, P)
    x0 = np.array([plant.rest_state(start, p) for p in P]) if starts is None else starts
    e0 = x0 - np.array([plant.rest_state(goal, p) for p in P])
    names_p = plant.parameter_names
    tau = float(P[0, names_p.index("tau")]) if "tau" in names_p else 0.0
    lin = linearise_samples(plant, P, dyadic_mesh(duration, tau, MESH_INTERVALS, 1), goal,
                            sway)
    return RangeProblem(plant, factors, back, lin, e0,
                        RangeQP(lin, e0, window, u_max, QP_ROW_STEP, speed_max),
                        lin.residual_rows(window, CHECK_ROW_STEP), start, goal, sway,
                        u_max, build, np.zeros(len(factors), int))
