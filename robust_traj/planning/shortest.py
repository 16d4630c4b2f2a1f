"""The shortest robust move: the smallest duration, on a grid of ``resolution`` (1 ms),
for which a rest-to-rest plan robust to the named parameters exists under a bound on
|v|, and that plan.

The search (``shortest_plan``):

1. **Estimate.** ``Planner.bound_needed`` gives, for a duration T, a lower bound on the
   peak |v| of any input that meets the move's end conditions (the robust ones
   included) on the linearised model: the larger of the plant's rigid-body bound and the
   dual bound of a linear programme (``Linearised.min_peak``).  A move that can be made
   in T can be made in any longer time (wait at rest first: the sensitivities of a plant
   at rest stay zero), so the bound needed falls as T grows and bisection on it gives
   ``T_est``, the shortest T the estimate allows, to ``resolution``.  No plan shorter
   than ``T_est - resolution`` exists on the linearised model.
2. **Confirm.** Real bounded plans (``Planner.plan`` with ``u_max``): a duration is
   feasible when the plan converges and its peak |v| is within the bound.  From 5 %
   above ``T_est`` upwards in growing steps until one is feasible, then bisection
   between the longest infeasible (at first ``T_est - resolution``) and the shortest
   feasible duration to ``resolution``, every plan warm-started from the feasible plan
   nearest to it.  A plan that fails (or runs out of its ``time_limit``) counts as
   infeasible: the result is the shortest duration this planner reaches, which can lie
   a little above the true shortest when the solver cannot reach a nearly bang-bang
   input.

The found duration is feasible; the one ``resolution`` shorter was refused (by the
planner or by the estimate).  A bound on the actuated velocity (the cart's speed) is not
offered: the planner has no state constraints, only the bound on |v|.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from ..errors import InputError, check_number

# peak |v| allowed above u_max: the sampled quartic reference of a saturated plan
PEAK_TOLERANCE = 1e-6
# wall-clock limit of each plan of the search (s; ``time_limit`` among ``plan_kw``
# overrides it): near the shortest duration the input is nearly bang-bang and a failing
# solve would otherwise run to the planner's 60 s; a plan that runs out of time counts
# as refused
TRIAL_TIME_LIMIT = 3.0


@dataclass
class ShortestResult:
    """What ``shortest_plan`` found.  ``plan`` is the plan at ``duration`` (None when no
    duration up to ``t_max`` was feasible); ``refused`` the longest duration found
    infeasible (``duration - resolution`` after a full search); ``estimate`` the shortest
    duration the linear-programme bound allows; ``evaluations`` the real plans solved,
    ``estimates`` the bound estimates; ``trials`` (duration, feasible, peak, message, wall time in s) of
    every real plan in the order solved."""
    plan: object
    duration: float
    refused: float
    estimate: float
    u_max: float
    resolution: float
    evaluations: int = 0
    estimates: int = 0
    time_s: float = 0.0
    trials: list = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.plan is not None

    def summary(self) -> dict:
        """The search in JSON-friendly form."""
        return dict(duration_s=self.duration, refused_s=self.refused,
                    estimate_s=self.estimate, u_max=self.u_max,
                    resolution_s=self.resolution, evaluations=self.evaluations,
                    estimates=self.estimates, search_time_s=self.time_s,
                    trials=[dict(duration_s=t, feasible=f, peak=p, message=m, time_s=w)
                            for t, f, p, m, w in self.trials])


def _grid(T, res, up=True) -> float:
    """T on the grid of ``res``, rounded up (or down), free of float noise."""
    k = T / res
    k = math.ceil(k - 1e-9) if up else math.floor(k + 1e-9)
    return round(k * res, 9)


def shortest_plan(planner, plant, params=None, *, u_max, start=0.0, goal=1.0, robust=(),
                  resolution=1e-3, t_max=None, **plan_kw) -> ShortestResult:
    """The shortest duration (a multiple of ``resolution`` s) for which ``planner.plan``
    finds a plan ``start -> goal`` robust to ``robust`` with peak |v| <= ``u_max``, and
    that plan.  ``plan_kw`` go to every ``plan`` call (beta, gamma, smooth, ...);
    ``t_max`` (s; default 20 times the estimate) ends the search with no plan; each plan
    has ``time_limit`` ``TRIAL_TIME_LIMIT`` unless ``plan_kw`` gives one.

    Raises InputError for bad input (as ``plan``), ``duration`` among ``plan_kw``, or a
    move of zero distance (no shortest duration)."""
    t0 = time.perf_counter()
    if "duration" in plan_kw:
        raise InputError("duration", "the shortest move searches the duration: give none")
    u_max = check_number("u_max", u_max, positive=True)
    res = check_number("resolution", resolution, positive=True)
    start, goal = check_number("start", start), check_number("goal", goal)
    if goal == start:
        raise InputError("goal", "a move of zero distance has no shortest duration")
    robust = tuple(robust or ())
    plan_kw.setdefault("time_limit", TRIAL_TIME_LIMIT)
    pvals = plant.parameter_vector(params)
    ends = planner.end_conditions(plant, robust, pvals, start, goal)
    out = ShortestResult(None, math.nan, math.nan, math.nan, u_max, res)

    def need(T):
        out.estimates += 1
        return planner.bound_needed(plant, ends, start, goal, T, pvals)

    # 1. the estimate: need(lo) > u_max >= need(hi); the rigid bound 4 |D| / T^2 is a
    # lower bound of need, so T below 2 sqrt(|D| / u_max) is out
    lo = _grid(2.0 * math.sqrt(abs(goal - start) / u_max), res, up=False)
    f = lambda T: math.log(need(T) / u_max)  # > 0: infeasible by the estimate
    while lo > res and f(lo) <= 0:
        lo = _grid(lo / 2, res, up=False)
    f_lo = f(lo) if lo > res else math.inf
    hi = max(_grid(1.5 * lo, res), lo + res)
    while (f_hi := f(hi)) > 0:
        lo, f_lo, hi = hi, f_hi, _grid(2 * hi, res)
    # regula falsi in log(need), kept inside the middle 80 % of the bracket, to the grid
    while hi - lo > 1.5 * res:
        w = hi - lo
        x = lo + w * f_lo / (f_lo - f_hi) if math.isfinite(f_lo) else lo + w / 2
        mid = _grid(min(max(x, lo + 0.1 * w), hi - 0.1 * w), res)
        mid = round(min(max(mid, lo + res), hi - res), 9)
        f_mid = f(mid)
        if f_mid > 0:
            lo, f_lo = mid, f_mid
        else:
            hi, f_hi = mid, f_mid
    out.estimate, refused = hi, lo
    t_max = 20.0 * hi if t_max is None else check_number("t_max", t_max, positive=True)

    # 2. real plans
    feasible = {}  # duration -> plan

    def attempt(T):
        nearest = min(feasible, key=lambda d: abs(d - T)) if feasible else None
        t1 = time.perf_counter()
        try:
            plan = planner.plan(plant, params, start=start, goal=goal, duration=T,
                                robust=robust, u_max=u_max,
                                warm_start=feasible.get(nearest), **plan_kw)
        except InputError as exc:
            if exc.field != "u_max":
                raise
            out.trials.append((T, False, math.nan, str(exc), time.perf_counter() - t1))
            return False
        out.evaluations += 1
        peak = planner._peak(plan) if plan.success else math.nan
        ok = plan.success and peak <= u_max * (1 + PEAK_TOLERANCE)
        out.trials.append((T, ok, peak, plan.message, time.perf_counter() - t1))
        if ok:
            feasible[T] = plan
        return ok

    # near the estimate's duration the input is nearly bang-bang, hard from the default
    # guess: the first plan 5 % above it, the shorter ones warm-started from it
    T, step = max(_grid(1.05 * hi, res), hi), 0.05
    while not attempt(T):
        refused = T
        if T >= t_max:
            out.refused, out.time_s = refused, time.perf_counter() - t0
            return out
        T = min(_grid(T * (1 + step), res), _grid(t_max, res, up=False))
        T = max(T, refused + res)
        step *= 2
    best = T
    while best - refused > 1.5 * res:
        mid = _grid((refused + best) / 2, res)
        if attempt(mid):
            best = mid
        else:
            refused = mid
    out.plan, out.duration, out.refused = feasible[best], best, refused
    out.time_s = time.perf_counter() - t0
    return out
