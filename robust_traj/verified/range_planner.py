"""A plan robust over a range: residual sway at most ``tol`` for every value of the
uncertain parameters in ``nominal x (1 +- rel)``, at the least effort (issue 13,
section 4; made fast in issue 22, section 1).

1. the plants: the fine grid of the range, ``GRID_POINTS`` values per parameter (41 for
   one, 9 x 9 for two), every combination, with the planning model first;
2. each linearised at rest and discretised exactly for a reference linear between the
   nodes of a mesh graded towards both ends for the drive lag
   (``planning.linear_plants``); the effect of the nonlinear remainder on each plant's
   end state is added to first order;
3. the least-effort move with the planning model's actuated coordinate at rest at the
   goal and every plant's residual at most ``(1 - MARGIN) tol``, as the linearised free
   oscillation over the residual window from the corrected end state on rows every
   ``0.2 / omega_max`` s: a convex QP, solved by exchange of rows and a fixed point in
   the remainder's correction (``planning.range_qp``, DAQP);
4. the check: the same residual on rows four times as dense (a sampled peak within
   0.03 % of the continuous one); a plant above ``tol`` there gets its tolerance scaled
   down by ``(1 - MARGIN) tol / residual`` and step 3 runs again, warm (its rows kept).

The planning model is a point of the range like any other, so its residual is not zero
but at most ``tol`` (forcing it to zero costs 38 times the effort on the crane, L1
+-20 %, 1 mm).  The residuals reported are step 4's, the planner's own figures: they
are checked against re-simulations of the nonlinear model on independent grids in
``test/verified/test_range.py`` and ``bench/range.py`` (the first-order correction
leaves 6e-9 m of the crane's 1 mm, the rows 0.03 %).  This replaced an exchange loop of
IPOPT solves on up to 8 sampled plants with 41 re-simulations per round (20-50 s on two
cores; the QP takes tens of milliseconds, at the same effort to 0.06 %: bench/README.md).

With ``u_max`` (and from rest), a tolerance below what any input within the bound can
give the linearised plants, with a calibrated margin for the nonlinear ones, is refused
INFEASIBLE before solving (``range_bound``: the proof and the calibration).  A QP that
DAQP finds infeasible is refused INFEASIBLE (the linearised grid plants with the
remainder's corrections cannot all be kept within the tolerance: the QP is convex);
``MAX_ROUNDS`` rounds that do not bring the check within ``tol`` are NOT_CONVERGED.
Running out of ``time_limit`` (checked between the rounds; no result depends on the
clock otherwise) is no refusal: ``status`` TIME_LIMIT, "unknown whether one exists".
"""
from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, check_number
from ..models.base import Plant
from ..bvp.hermite import hermite_ppoly
from ..bvp.newton import single_threaded_blas
from ..planning.linear_plants import dyadic_mesh, linearise_samples, rhs_at
from ..planning.range_qp import SETTLED, RangeQP
from ..planning.result import PlanResult
from .range_bound import residual_bound
from ..status import INFEASIBLE, NOT_CONVERGED, SUCCESS, TIME_LIMIT
from scipy.interpolate import PPoly
from ..trajectory.sampling import acceleration_driven
from ..simulation.simulate import simulate_compiled
from ..simulation.verify import sway_peaks

MARGIN = 0.01       # the plants' tolerance in the QP is (1 - MARGIN) tol
MAX_ROUNDS = 8
GRID_POINTS = {1: 41, 2: 9}  # fine-grid values per parameter, by the range's dimension
GRID_POINTS_MANY = 5
GRID_DT = 1e-3      # s, the re-simulations' output step (the residual peak agrees with
                    # that of the 0.25 ms grid to 2e-6 relative on the crane)
MESH_INTERVALS = 40  # uniform intervals of the reference's mesh (the crane's effort
                     # over L1 +-20 % moves by 5e-5 relative from 40 to 400, over L1
                     # and L2 +-20 % by 4e-3: bench/range.py)
QP_ROW_STEP = 0.2     # the QP's rows: omega_max W / M (a sampled peak within 0.5 %)
CHECK_ROW_STEP = 0.05  # the check's rows (within 0.03 %)
BETWEEN_AT = 0.9     # plants above this share of the tolerance: their neighbours half
                     # a step of their level away are checked too (and planned when
                     # above it; the grid's level 0, its half-step points 1, ...)
MAX_LEVEL = 4        # the finest step: the grid's / 2^MAX_LEVEL


@dataclass
class RangePlan:
    """A plan over a range and how it was checked.  ``plan`` is a ``PlanResult`` usable
    wherever a plan is (``robust`` names the range's parameters); ``grid`` (G, d) the fine
    grid's factors of the nominal values, ``residuals`` (G,) the planner's residual there
    (the linearised plants with the remainder's correction, on the check's rows);
    ``samples`` the plants the QP held (factors, (K, d): the grid, the planning model
    first);
    ``status`` SUCCESS, INFEASIBLE, NOT_CONVERGED or TIME_LIMIT (``robust_traj.status``)."""

    success: bool
    message: str
    plan: PlanResult | None
    names: tuple
    half_widths: tuple
    tolerance: float
    sway: str
    unit: str
    duration: float = math.nan
    grid: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    residuals: np.ndarray = field(default_factory=lambda: np.zeros(0))
    samples: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    # the points checked between the grid's (``between``), around its points within
    # BETWEEN_AT of the tolerance, and their residuals
    between: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    between_residuals: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rounds: list = field(default_factory=list)  # per round: samples, worst, effort, s
    solve_time_s: float = math.nan
    status: str = NOT_CONVERGED

    @property
    def worst(self) -> float:
        res = np.concatenate([self.residuals, self.between_residuals])
        return float(np.max(res)) if len(res) else math.nan

    @property
    def worst_at(self) -> dict:
        if not len(self.residuals):
            return {}
        res = np.concatenate([self.residuals, self.between_residuals])
        rows = self.grid if not len(self.between_residuals) else \
            np.vstack([self.grid, self.between])
        row = rows[int(np.argmax(res))]
        return {n: float(f) for n, f in zip(self.names, row)}

    @property
    def effort(self) -> float:
        return self.plan.effort if self.plan is not None and self.plan.success else math.nan

    def summary(self) -> dict:
        """The JSON of ``plan --robust-range``'s ``range`` entry."""
        return {"parameters": list(self.names), "half_widths": list(self.half_widths),
                "residual_tolerance": self.tolerance, "sway": self.sway,
                "sway_unit": self.unit, "worst_residual": self.worst,
                "worst_at": self.worst_at, "grid_points": int(len(self.grid)),
                "grid_residuals": self.residuals.tolist(),
                "grid_factors": self.grid.tolist(), "samples": self.samples.tolist(),
                "between_points": int(len(self.between_residuals)),
                "between_factors": self.between.tolist(),
                "between_residuals": self.between_residuals.tolist(),
                "rounds": self.rounds, "effort": self.effort,
                "solve_time_s": self.solve_time_s, "status": self.status}


def check_range(plant: Plant, ranges, tolerance):
    """(names, half-widths, tolerance) checked; InputError naming the field."""
    if not ranges:
        raise InputError("robust_range", "give at least one NAME=REL")
    if not acceleration_driven(plant):
        raise InputError("robust_range", f"range plans are for the acceleration-driven "
                                         f"plants (crane, beam), not the {plant.name}")
    if plant.n_inputs != 1 or plant.position_dependent:
        raise InputError("robust_range", f"range plans are for plants of one input "
                                         f"linearised at rest, not the {plant.name}")
    names, rels = [], []
    for name, rel in dict(ranges).items():
        plant.parameter(name)  # unknown names raise
        rel = check_number(f"robust_range[{name}]", rel, positive=True)
        if rel >= 1:
            raise InputError("robust_range", f"{name}: the relative half-width must be "
                                             f"< 1, got {rel:g}")
        names.append(name)
        rels.append(rel)
    tol = check_number("residual_tolerance", tolerance, positive=True)
    return tuple(names), tuple(rels), tol


def range_grid(rels, points=None) -> np.ndarray:
    """Factors (G, d) of the fine grid: ``points`` values per parameter (default
    ``GRID_POINTS``) from 1 - rel to 1 + rel, every combination."""
    d = len(rels)
    n = points or GRID_POINTS.get(d, GRID_POINTS_MANY)
    axes = [np.linspace(1 - r, 1 + r, n) for r in rels]
    return np.array(list(itertools.product(*axes)))


def _values(plant, parameters, names, factors):
    """Parameter vectors (len(factors), n_params) with ``names`` scaled by ``factors``."""
    base = plant.parameter_vector(parameters)
    idx = [plant.parameter_names.index(n) for n in names]
    out = np.tile(base, (len(factors), 1))
    out[:, idx] *= np.asarray(factors, float)
    return out


def grid_residuals(plant, plan, parameters, names, grid, window, sway,
                   dt: float = 2.5e-4, starts=None) -> np.ndarray:
    """The re-simulated residual peak of ``plan`` at every row of ``grid`` (factors), on
    the output grid ``dt``; a re-plan's from each row's start state (``starts``, rows as
    ``grid``'s; None: from rest)."""
    p0 = plant.parameter_vector(parameters)
    P = _values(plant, parameters, names, grid)
    return np.array([sway_peaks(plant, p, plan, window, sway, reference=p0, dt=dt,
                                x0=None if starts is None else starts[i])["residual_peak"]
                     for i, p in enumerate(P)])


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


def _local_maxima(grid, res, over):
    """Indices of the grid points above ``over`` not below any grid neighbour (one step
    along one axis)."""
    axes = [np.unique(grid[:, j]) for j in range(grid.shape[1])]
    index = {tuple(np.searchsorted(a, row[j]) for j, a in enumerate(axes)): i
             for i, row in enumerate(grid)}
    out = []
    for key, i in index.items():
        if res[i] <= over:
            continue
        nbrs = [index.get(key[:j] + (key[j] + d,) + key[j + 1:])
                for j in range(len(key)) for d in (-1, 1)]
        if all(res[i] >= res[k] for k in nbrs if k is not None):
            out.append(i)
    return out


def plan_over_range(plant: Plant, parameters: dict, ranges: dict, tolerance: float, *,
                    start: float, goal: float, duration: float, window: float,
                    sway: str | None = None, u_max: float | None = None,
                    points: int | None = None, time_limit: float = 120.0,
                    max_rounds: int = MAX_ROUNDS, start_state=None,
                    speed_max: float | None = None, bound_check: bool = True) -> RangePlan:
    """The least-effort plan of ``start -> goal`` in ``duration`` s whose residual
    ``sway`` (over ``window`` s after the move) is at most ``tolerance`` for every value
    of each parameter in ``ranges`` ({name: relative half-width}) on the fine grid
    (module docstring).  InputError for bad input; a refusal is ``success`` False.
    ``start_state`` (``planning.start_state.StartState``): a re-plan, every grid plant
    starting where the running plan left it at the switch (``sample_starts``), ``start``
    then the state's position.  ``speed_max``: |x'| of the planning model's actuated
    coordinate at most this, everywhere (the QP bounds it at the nodes; the check
    measures it exactly at 8 points per interval and lowers the nodes' bound by twice
    what it finds above).  ``bound_check`` False: no refusal before solving (``range_bound``
    is calibrated for the nonlinear plants, not proven)."""
    t0 = time.perf_counter()
    names, rels, tol = check_range(plant, ranges, tolerance)
    sway = sway or plant.cost_sway
    if sway not in plant.sways:
        raise InputError("sway", f"unknown sway {sway!r}; known: {', '.join(plant.sways)}")
    if u_max is not None:
        u_max = check_number("u_max", u_max, positive=True)
    if speed_max is not None:
        speed_max = check_number("speed_max", speed_max, positive=True)
    tf = check_number("duration", duration, positive=True)
    deadline = t0 + check_number("time_limit", time_limit, positive=True)
    unit = plant.sways[sway].unit
    out = RangePlan(False, "", None, names, rels, tol, sway, unit, tf)
    out.grid = range_grid(rels, points)
    if start_state is not None:
        start = start_state.position
    what = f"{tol:g} {unit} over " + ", ".join(
        f"{n} +-{100 * r:g} %" for n, r in zip(names, rels))
    solve = dict(start=start, goal=goal, duration=tf, window=window, sway=sway,
                 u_max=u_max)
    refusal = bound_check and u_max is not None and start_state is None and \
        _bound_before_solving(
        plant, parameters, names, rels, tol, solve, what)
    if refusal:
        out.status, out.message, out.solve_time_s = INFEASIBLE, refusal, \
            time.perf_counter() - t0
        return out
    prob = range_problem(plant, parameters, names, out.grid, start=start, goal=goal,
                         duration=tf, window=window, sway=sway, u_max=u_max,
                         start_state=start_state, speed_max=speed_max, tolerance=tol,
                         rels=rels)
    with single_threaded_blas():  # small matrices: threads only wait for a core
        _rounds(prob, out, deadline, time_limit, max_rounds, what, speed_max, start_state,
                t0)
    out.solve_time_s = time.perf_counter() - t0
    if out.success:
        _label(out, len(out.samples), what)
    else:
        out.plan = None
    return out


def _rounds(prob, out, deadline, time_limit, max_rounds, what, speed_max, start_state,
            t0):
    """The rounds of the module docstring's steps 3 and 4 into ``out``."""
    tol, tf, plant = out.tolerance, out.duration, prob.plant
    tols = np.full(prob.lin.K, (1 - MARGIN) * tol)
    active = None
    for _ in range(int(max_rounds)):
        if deadline - time.perf_counter() <= 0:
            out.status = TIME_LIMIT
            out.message = (f"no plan within the time limit ({time_limit:g} s) for {what}: "
                           f"unknown whether one exists")
            return
        sol = prob.qp.solve(tols, active=active)
        out.samples = prob.factors.copy()
        if sol.status != "solved":
            out.status, out.message = _refusal(sol, what, tf, prob.u_max, plant, prob.lin.K)
            return
        active = sol.active
        res = prob.residuals(sol)
        worst = float(res.max())
        out.rounds.append({"samples": prob.lin.K, "worst_residual": worst,
                           "effort": sol.effort, "qp_solves": sol.qp_solves,
                           "rows": sol.rows, "time_s": time.perf_counter() - t0})
        out.plan, out.residuals = prob.plan(sol, start_state), res[prob.back]
        speed = prob.peak_speed(sol) if speed_max is not None else None
        if speed is not None:
            out.rounds[-1]["peak_speed"] = speed
            out.plan.options["speed_max"] = speed_max
            out.plan.record(peak_speed=speed, speed_bound_active=True)
        fast = speed is not None and speed > speed_max
        if worst <= tol and not fast:
            out.between, levels, out.between_residuals = prob.between(sol, res, tol)
            high = out.between_residuals > tol
            out.rounds[-1].update(between_points=int(len(high)),
                                  worst_between=float(np.max(out.between_residuals,
                                                             initial=0.0)))
            if not high.any():
                out.success, out.status = True, SUCCESS
                return
            prob, tols, active = prob.extended(high, tols, active)
            active = prob.qp.seed_rows(sol.v, tols, active)
            continue
        over = res > tol
        tols[over] *= (1 - MARGIN) * tol / res[over]
        if fast:  # above the bound between the nodes: the nodes' bound lowered by twice
            prob.qp.speed_max -= 2 * (speed - speed_max)  # the overshoot
    out.message = (f"the residual tolerance {what} was not reached in {max_rounds} "
                   f"rounds (worst residual {out.worst:.4g} {out.unit})")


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

    def extended(self, picked, tols, active):
        """(problem, tols, active) with the last ``between`` check's points ``picked``
        (booleans) appended as plants (their linearisations reused; tolerance
        (1 - MARGIN) tol, no rows yet; the others keep theirs)."""
        cand, levels, lin_c, e0_c, d_c = self._between
        rows = np.flatnonzero(picked)
        kw = dict(self.build)
        old = kw.get("extra")
        kw["extra"] = cand[rows] if old is None else np.vstack([old, cand[rows]])
        kw["extra_levels"] = np.concatenate([kw["extra_levels"], levels[rows]]).astype(int)
        lin = self.lin.joined(lin_c, rows)
        e0 = np.vstack([self.e0, e0_c[rows]])
        qp = RangeQP(lin, e0, kw["window"], self.u_max, QP_ROW_STEP, kw["speed_max"])
        qp.speed_max = self.qp.speed_max
        old_d = getattr(self.qp, "_picard", None)
        if old_d is not None:
            qp._picard = np.concatenate([old_d, d_c[rows]])
        prob = RangeProblem(self.plant, np.vstack([self.factors, cand[rows]]), self.back,
                            lin, e0, qp, lin.residual_rows(kw["window"], CHECK_ROW_STEP),
                            self.start, self.goal, self.sway, self.u_max, kw)
        tol = self.build["tolerance"]
        tols = np.concatenate([tols, np.full(len(rows), (1 - MARGIN) * tol)])
        if active is not None and active.shape[1] == qp.c.shape[1]:
            active = np.vstack([active, np.zeros((len(rows), active.shape[1]), bool)])
        else:
            active = None
        return prob, tols, active

    @property
    def levels(self) -> np.ndarray:
        """Each plant's refinement level: 0 the grid's (and the planning model's), l + 1
        a point half of level l's step from a plant of level l."""
        extra = self.build.get("extra_levels", np.zeros(0, int))
        return np.concatenate([np.zeros(len(self.factors) - len(extra), int), extra])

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
                  rels=None, extra=None, extra_levels=None) -> RangeProblem:
    """The ``RangeProblem`` of the grid ``grid`` (factors of ``names``) for the move
    ``start -> goal`` in ``duration`` s (``start_state``: a re-plan's, every plant from
    where the running plan left it), with the plants ``extra`` (factors) after the
    grid's; ``tolerance`` and ``rels`` (the range's half-widths) for ``extended`` and
    ``between``."""
    build = dict(plant=plant, parameters=parameters, names=names, grid=grid, start=start,
                 goal=goal, duration=duration, window=window, sway=sway, u_max=u_max,
                 start_state=start_state, speed_max=speed_max, tolerance=tolerance,
                 rels=rels if rels is not None else np.max(np.abs(grid - 1), axis=0),
                 extra=extra, extra_levels=np.zeros(0 if extra is None else len(extra), int)
                 if extra_levels is None else np.asarray(extra_levels, int))
    factors, back = _planning_model_first(grid)
    if extra is not None and len(extra):
        factors = np.vstack([factors, extra])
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
                        u_max, build)


def _bound_before_solving(plant, parameters, names, rels, tol, solve, what) -> str:
    """The refusal's message when ``range_bound.residual_bound`` proves the tolerance out
    of reach (else ""), at the nominal plant and a coarse subset of the fine grid (11
    values of one parameter, 3 per axis of several): plants where every accepted plan
    meets the tolerance."""
    coarse = range_grid(rels, 11 if len(rels) == 1 else 3)
    P = _values(plant, parameters, names, np.vstack([np.ones(len(rels)), coarse]))
    bound = residual_bound(plant, P, tol, start=solve["start"], goal=solve["goal"],
                           duration=solve["duration"], window=solve["window"],
                           sway=solve["sway"], u_max=solve["u_max"], dt=GRID_DT)
    if not bound.refuse:
        return ""
    return (f"the residual tolerance {what} cannot be met in {solve['duration']:g} s with "
            f"|v| <= {solve['u_max']:g} {plant.input_unit}, refused before solving: "
            f"{bound.describe(plant.sways[solve['sway']].unit)}: infeasible")


def _refusal(sol, what, tf, u_max, plant, n_plants):
    """(status, message) of a round whose QP failed: INFEASIBLE (DAQP found the QP
    infeasible) or NOT_CONVERGED."""
    bound = f" with |v| <= {u_max:g} {plant.input_unit}" if u_max else ""
    if sol.status == "infeasible":
        return INFEASIBLE, (f"the residual tolerance {what} cannot be met in {tf:g} s"
                            f"{bound} (the QP on the {n_plants} linearised grid plants "
                            f"is infeasible: {sol.message}): infeasible")
    return NOT_CONVERGED, (f"the residual tolerance {what} was not reached in {tf:g} s"
                           f"{bound} (the QP on the {n_plants} linearised grid plants: "
                           f"{sol.message or sol.status})")


def _label(out: RangePlan, n_samples, what):
    """The converged range plan's plan: robust to the range's names, with the range among
    its options, the figures among its diagnostics and the message."""
    plan = out.plan
    plan.robust = out.names
    plan.solve_time_s = out.solve_time_s
    plan.options.update(robust_range=dict(zip(out.names, out.half_widths)),
                        residual_tolerance=out.tolerance)
    plan.record(range_worst_residual=out.worst, range_samples=n_samples,
                range_rounds=len(out.rounds))
    out.message = plan.message = (
        f"converged: residual <= {what} (worst {out.worst:.4g} {out.unit} at "
        + ", ".join(f"{n} x {f:.4g}" for n, f in out.worst_at.items())
        + f" of {len(out.grid)} grid points and {len(out.between)} between them, linearised "
        f"with the nonlinear remainder; "
        f"{sum(r['qp_solves'] for r in out.rounds)} QPs in {len(out.rounds)} "
        f"round{'' if len(out.rounds) == 1 else 's'})")
