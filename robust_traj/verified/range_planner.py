"""A plan robust over a range: residual sway at most ``tol`` for every value of the
uncertain parameters in ``nominal x (1 +- rel)``, at the least effort (issue 13,
section 4; made fast in issue 22, section 1).

1. the plants: the fine grid of the range, ``GRID_POINTS`` values per parameter (41 for
   one, 9 x 9 for two), every combination, with the planning model first;
2. each linearised at rest and discretised exactly for a reference linear between the
   nodes of a mesh graded towards both ends for the drive lag
   (``planning.linear_plants``, ``range_problem``); the effect of the nonlinear
   remainder on each plant's end state is added (Picard iteration to its settling);
3. the least-effort move with the planning model's actuated coordinate at rest at the
   goal and every plant's residual at most ``(1 - MARGIN) tol``, as the linearised free
   oscillation over the residual window from the corrected end state on rows every
   ``0.2 / omega_max`` s: a convex QP, solved by exchange of rows and a fixed point in
   the remainder's correction (``planning.range_qp``, DAQP);
4. the check: the same residual on rows four times as dense (a sampled peak within
   0.03 % of the continuous one); a plant above ``tol`` there gets its tolerance scaled
   down by ``(1 - MARGIN) tol / residual`` and step 3 runs again, warm (its rows kept);
5. between the plants: the points half a step of its level from every plant within
   ``BETWEEN_AT`` of ``tol`` are checked the same way (``RangeProblem.between``), and
   those above ``tol`` join the plants for another round (a uniform grid missed a
   bulge to 1.006 mm over L1 and L2 +-20 %).

The planning model is a point of the range like any other, so its residual is not zero
but at most ``tol`` (forcing it to zero costs 38 times the effort on the crane, L1
+-20 %, 1 mm).  The residuals reported are steps 4 and 5's, the planner's own figures: they
are checked against re-simulations of the nonlinear model on independent grids in
``test/verified/test_range.py`` and ``bench/range.py`` (the first-order correction
leaves 6e-9 m of the crane's 1 mm over L1 +-20 %, the rows 0.03 %).  This replaced an
exchange loop of IPOPT solves on up to 8 sampled plants with 41 re-simulations per
round (20-50 s on two cores; the QP takes tens of milliseconds, at the same effort to
0.06 %: bench/README.md).

With ``u_max`` (and from rest), a tolerance below what any input within the bound can
give the linearised plants, with a calibrated margin for the nonlinear ones, is refused
INFEASIBLE before solving (``range_bound``: the proof and the calibration; not with
``bound_check`` False).  A QP that DAQP finds infeasible, and HiGHS' LP on the same
rows too, is refused INFEASIBLE (the linearised grid plants with the remainder's
corrections cannot all be kept within the tolerance: the QP is convex);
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

from ..bvp.newton import single_threaded_blas
from ..errors import InputError, check_number
from ..models.base import Plant
from ..planning.result import PlanResult
from ..simulation.verify import sway_peaks
from ..status import INFEASIBLE, NOT_CONVERGED, SUCCESS, TIME_LIMIT
from ..trajectory.sampling import acceleration_driven
from .range_bound import residual_bound
from .range_problem import MARGIN, _values, range_problem, sample_starts  # noqa: F401

MAX_ROUNDS = 8
GRID_POINTS = {1: 41, 2: 9}  # fine-grid values per parameter, by the range's dimension
GRID_POINTS_MANY = 5
GRID_DT = 1e-3      # s, the re-simulations' output step (the residual peak agrees with
                    # that of the 0.25 ms grid to 2e-6 relative on the crane)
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
