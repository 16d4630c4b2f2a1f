"""A plan robust over a range: residual sway at most ``tol`` for every value of the
uncertain parameters in ``nominal x (1 +- rel)``, at the least effort (issue 13, section 4).

The exchange loop around ``planning.ensemble.solve_ensemble``:

1. samples: the planning model, the corners of the range (for one parameter also the
   middle of each half);
2. solve the least-effort problem with residual <= ``(1 - MARGIN) tol`` at every sample,
   the planning model included (the linearised free oscillation over the residual
   window, from the sample's nonlinear terminal state; the actuated coordinate ends at
   rest at the goal): the planning model is a point of the range like any other, so its
   residual is not zero but at most ``tol`` (forcing it to zero costs 37 times the
   effort on the crane, L1 +-20 %, 1 mm);
3. re-simulate the plan through the nonlinear model (``verify.sway_peaks``: compiled
   DOP853 on the 0.25 ms grid, the residual peak of ``measures.sway`` over the
   scenario's window, output every ``GRID_DT``) on a fine grid of the range:
   ``GRID_POINTS`` values per parameter (41 for one), never the planner's own figures;
4. if the worst re-simulated residual is <= ``tol``: done.  Otherwise every local
   maximum of the grid above ``tol`` becomes a sample (a grid point that is a sample
   already gets its tolerance scaled down by ``(1 - MARGIN) tol / residual``: the linear
   residual measure missed the nonlinear one there) and step 2 is solved again, warm.

With ``u_max`` (and from rest), a tolerance below what any input within the bound can
give the linearised plants, with a calibrated margin for the nonlinear ones, is refused
INFEASIBLE before solving (``range_bound``: the proof and the calibration).

It refuses (``success`` False, the reason in ``message``, ``status`` INFEASIBLE or
NOT_CONVERGED) when a solve fails (IPOPT's status: e.g. infeasible under the bound
``u_max``; a warm-started solve that fails otherwise is tried once more from the rigid
guess) or when ``MAX_ROUNDS`` rounds do not bring the worst residual below ``tol``.
Running out of ``time_limit`` (over the whole loop: IPOPT's wall-time limit is what is
left of it) is no refusal: ``status`` TIME_LIMIT, "unknown whether one exists".
"""
from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, check_number
from ..models.base import Plant
from ..planning.ensemble import solve_ensemble
from ..planning.result import PlanResult
from .range_bound import residual_bound
from ..status import INFEASIBLE, NOT_CONVERGED, SUCCESS, TIME_LIMIT
from ..trajectory.sampling import acceleration_driven
from ..simulation.simulate import simulate_compiled
from ..simulation.verify import sway_peaks

MARGIN = 0.01       # the samples' tolerance is (1 - MARGIN) tol
MAX_ROUNDS = 8
GRID_POINTS = {1: 41, 2: 9}  # fine-grid values per parameter, by the range's dimension
GRID_POINTS_MANY = 5
GRID_DT = 1e-3      # s, the fine grid's output step (the residual peak agrees with that
                    # of the 0.25 ms grid to 2e-6 relative on the crane)


@dataclass
class RangePlan:
    """A plan over a range and how it was checked.  ``plan`` is a ``PlanResult`` usable
    wherever a plan is (``robust`` names the range's parameters); ``grid`` (G, d) the fine
    grid's factors of the nominal values, ``residuals`` (G,) the re-simulated residual
    there; ``samples`` the parameter values the planner constrained (factors, (K, d));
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
    rounds: list = field(default_factory=list)  # per round: samples, worst, effort, s
    solve_time_s: float = math.nan
    status: str = NOT_CONVERGED

    @property
    def worst(self) -> float:
        return float(np.max(self.residuals)) if len(self.residuals) else math.nan

    @property
    def worst_at(self) -> dict:
        if not len(self.residuals):
            return {}
        row = self.grid[int(np.argmax(self.residuals))]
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
                "rounds": self.rounds, "effort": self.effort,
                "solve_time_s": self.solve_time_s, "status": self.status}


def check_range(plant: Plant, ranges, tolerance):
    """(names, half-widths, tolerance) checked; InputError naming the field."""
    if not ranges:
        raise InputError("robust_range", "give at least one NAME=REL")
    if not acceleration_driven(plant):
        raise InputError("robust_range", f"range plans are for the acceleration-driven "
                                         f"plants (crane, beam), not the {plant.name}")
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
                    max_rounds: int = MAX_ROUNDS, start_state=None) -> RangePlan:
    """The least-effort plan of ``start -> goal`` in ``duration`` s whose re-simulated
    residual ``sway`` (over ``window`` s after the move) is at most ``tolerance`` for every
    value of each parameter in ``ranges`` ({name: relative half-width}) on the fine grid
    (module docstring).  InputError for bad input; a refusal is ``success`` False.
    ``start_state`` (``planning.start_state.StartState``): a re-plan, every sampled plant
    starting where the running plan left it at the switch (``sample_starts``), ``start``
    then the state's position."""
    t0 = time.perf_counter()
    names, rels, tol = check_range(plant, ranges, tolerance)
    sway = sway or plant.cost_sway
    if sway not in plant.sways:
        raise InputError("sway", f"unknown sway {sway!r}; known: {', '.join(plant.sways)}")
    if u_max is not None:
        u_max = check_number("u_max", u_max, positive=True)
    tf = check_number("duration", duration, positive=True)
    unit = plant.sways[sway].unit
    out = RangePlan(False, "", None, names, rels, tol, sway, unit, tf)
    out.grid = range_grid(rels, points)
    if start_state is not None:
        start = start_state.position
    grid_starts = sample_starts(plant, start_state,
                                _values(plant, parameters, names, out.grid))
    factors = _initial_samples(names, rels)
    tols = np.full(len(factors), (1 - MARGIN) * tol)
    deadline = t0 + check_number("time_limit", time_limit, positive=True)
    warm, what = None, f"{tol:g} {unit} over " + ", ".join(
        f"{n} +-{100 * r:g} %" for n, r in zip(names, rels))
    solve = dict(start=start, goal=goal, duration=tf, window=window, sway=sway,
                 u_max=u_max, exact=False)
    refusal = u_max is not None and start_state is None and _bound_before_solving(
        plant, parameters, names, rels, tol, solve, what)
    if refusal:
        out.status, out.message, out.solve_time_s = INFEASIBLE, refusal, \
            time.perf_counter() - t0
        return out
    for k in range(int(max_rounds)):
        if deadline - time.perf_counter() <= 0:
            out.status = TIME_LIMIT
            out.message = (f"no plan within the time limit ({time_limit:g} s) for {what}: "
                           f"unknown whether one exists")
            break
        P = _values(plant, parameters, names, factors)
        sol = _solve_samples(plant, P, tols, warm, deadline,
                             dict(solve, x0=sample_starts(plant, start_state, P)))
        out.samples = factors.copy()
        if not sol.plan.success:
            out.status, out.message = _refusal(sol, deadline, time_limit, what, tf, u_max,
                                               plant, len(P))
            break
        warm = (P, sol.w)
        plan = sol.plan
        plan.start_state = start_state
        res = grid_residuals(plant, plan, parameters, names, out.grid, window, sway,
                             dt=GRID_DT, starts=grid_starts)
        worst = float(res.max())
        out.rounds.append({"samples": int(len(P)), "worst_residual": worst,
                           "effort": plan.effort, "time_s": time.perf_counter() - t0})
        out.plan, out.residuals = plan, res
        if worst <= tol:
            out.success, out.status = True, SUCCESS
            break
        factors, tols = _exchange(out.grid, res, tol, factors, tols)
    else:
        out.message = (f"the residual tolerance {what} was not reached in {max_rounds} "
                       f"rounds (worst re-simulated residual {out.worst:.4g} {unit})")
    out.solve_time_s = time.perf_counter() - t0
    if out.success:
        _label(out, len(factors), what)
    else:
        out.plan = None
    return out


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


def _initial_samples(names, rels) -> np.ndarray:
    """The first round's sampled factors: the nominal plant, then for one parameter the
    ends and midpoints of each half of its range, for several the corners."""
    levels = [(1 - r, 1 - r / 2, 1 + r / 2, 1 + r) if len(rels) == 1 else (1 - r, 1 + r)
              for r in rels]
    return np.vstack([np.ones(len(names))] + [np.array(c)
                                              for c in itertools.product(*levels)])


def _solve_samples(plant, P, tols, warm, deadline, solve):
    """``solve_ensemble`` on the sampled plants ``P`` within the time left, warm from the
    last round; a warm failure but infeasibility is tried once more from the rigid
    guess."""
    left = deadline - time.perf_counter()
    sol = solve_ensemble(plant, P, tols, warm=warm, time_limit=left, **solve)
    left = deadline - time.perf_counter()
    if not sol.plan.success and warm is not None and left > 0 \
            and "Infeasible" not in sol.status:  # once more, from the rigid guess
        sol = solve_ensemble(plant, P, tols, time_limit=left, **solve)
    return sol


def _refusal(sol, deadline, time_limit, what, tf, u_max, plant, n_samples):
    """(status, message) of a round whose ensemble problem failed: TIME_LIMIT (unknown),
    INFEASIBLE or NOT_CONVERGED."""
    if "Time" in sol.status or time.perf_counter() >= deadline:
        return TIME_LIMIT, (f"no plan within the time limit ({time_limit:g} s) for {what}: "
                            f"unknown whether one exists (IPOPT on {n_samples} sampled "
                            f"plants: {sol.status})")
    bound = f" with |v| <= {u_max:g} {plant.input_unit}" if u_max else ""
    status = sol.plan.status
    what_ = (f"cannot be met in {tf:g} s{bound} (the least-effort problem on "
             if status == INFEASIBLE else f"was not reached in {tf:g} s{bound} "
             f"(IPOPT did not converge on the least-effort problem on ")
    why = "infeasible" if status == INFEASIBLE else sol.status
    return status, (f"the residual tolerance {what} {what_}{n_samples} sampled plants: "
                    f"{why})")


def _exchange(grid, res, tol, factors, tols):
    """(factors, tols) of the next round: every local maximum of the grid's residual
    ``res`` above ``tol`` is sampled (tolerance (1 - MARGIN) tol), or when sampled already
    its tolerance tightened by (1 - MARGIN) tol / res."""
    for i in _local_maxima(grid, res, tol):
        near = np.flatnonzero(np.all(np.isclose(factors, grid[i], rtol=0, atol=1e-9),
                                     axis=1))
        if len(near):
            tols[near] *= (1 - MARGIN) * tol / res[i]
        else:
            factors = np.vstack([factors, grid[i]])
            tols = np.append(tols, (1 - MARGIN) * tol)
    return factors, tols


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
        f"converged: residual <= {what} (worst re-simulated {out.worst:.4g} {out.unit} at "
        + ", ".join(f"{n} x {f:.4g}" for n, f in out.worst_at.items())
        + f", {len(out.grid)} grid points; {n_samples} sampled plants, "
        f"{len(out.rounds)} rounds)")
