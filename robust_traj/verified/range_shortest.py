"""The shortest range plan (issue 22, section 2): the smallest duration, on a grid of
``resolution`` (1 ms), for which a range plan (``range_planner.plan_over_range``) exists
within ``|v| <= u_max`` (and ``|x'| <= speed_max`` where given), and that plan.

A move that can be made in T can be made in any longer time (wait at rest first: the
sampled plants at rest stay at rest), so feasibility grows with the duration and the
search brackets it:

1. **Floor.** No move of the actuated coordinate at all exists in the rigid move's
   shortest duration under the bounds (``Plant.min_duration``: the acceleration follows
   v through the lag, so |x''| <= u_max too): that duration, rounded down to the grid,
   is refused ``BY_RIGID``.
2. **Bracket.** Range plans at durations growing by ``GROWTH`` from 5 % above the floor
   until one succeeds (or ``t_max`` is passed: no plan).
3. **Bisection** on the grid between the longest refused and the shortest feasible
   duration, down to one ``resolution``.

A duration is feasible when the range plan succeeds (its residual checked on the grid);
it is refused only when the range plan's QP is infeasible, which DAQP finds and HiGHS'
linear programme confirms on the same rows (``RangeQP.feasible_point``): a proof for
the linearised grid plants with the remainder's corrections of the last iterate.  A
range plan that does not converge is no refusal: the bisection treats it as refused for
its search, but the answer says so (``refused_by`` NOT_PROVEN) when it is the duration
below the one found.  The calibrated pre-solve bound (``range_bound``) is not used.

No result depends on the clock: the QPs have no wall-clock limit.  ``time_limit`` bounds
the whole search (checked between range plans): running out of it ends the search with
``status`` TIME_LIMIT and no plan, "unknown", never a refusal.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from ..errors import InputError, check_number
from ..models.base import Plant
from ..status import INFEASIBLE, NOT_CONVERGED, SUCCESS, TIME_LIMIT
from .range_planner import RangePlan, plan_over_range

GROWTH = 1.25         # the bracket's durations grow by this factor
FIRST = 1.05          # the first trial this much above the floor
BY_RIGID = "rigid bound"  # no move of that duration exists under the bounds
BY_QP = "the QP on the linearised grid plants is infeasible (DAQP, confirmed by HiGHS)"
NOT_PROVEN = "not proven: the range plan there did not converge"


@dataclass
class ShortestRange:
    """What ``shortest_over_range`` found: ``range_plan`` at ``duration`` (None when
    none was found); ``refused`` the duration ``resolution`` below it (``refused_by``
    says how it was refused); ``estimate`` the floor; ``trials`` (duration, status,
    effort, worst residual, s) of every range plan in the order solved."""

    range_plan: RangePlan | None
    duration: float
    refused: float
    estimate: float
    u_max: float
    resolution: float
    speed_max: float | None = None
    status: str = NOT_CONVERGED
    refused_by: str = ""
    message: str = ""
    time_s: float = 0.0
    trials: list = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.range_plan is not None and self.range_plan.success

    @property
    def plan(self):
        return self.range_plan.plan if self.success else None

    @property
    def evaluations(self) -> int:
        return len(self.trials)

    def summary(self) -> dict:
        """The search in the form of the shortest move's (``ShortestResult.summary``)."""
        return dict(duration_s=self.duration, refused_s=self.refused,
                    estimate_s=self.estimate, u_max=self.u_max, speed_max=self.speed_max,
                    resolution_s=self.resolution, evaluations=self.evaluations,
                    estimates=0, search_time_s=self.time_s, status=self.status,
                    refused_by=self.refused_by, message=self.message, solver="qp",
                    compile_wait_s=0.0,
                    trials=[dict(duration_s=t, status=s, effort=e, worst_residual=w,
                                 time_s=dt) for t, s, e, w, dt in self.trials])


def shortest_over_range(plant: Plant, parameters: dict, ranges: dict, tolerance: float, *,
                        start: float, goal: float, window: float, u_max: float,
                        speed_max: float | None = None, sway: str | None = None,
                        time_limit: float = 60.0, points: int | None = None,
                        resolution: float = 1e-3, t_max: float | None = None,
                        start_state=None) -> ShortestRange:
    """The shortest range plan of ``start -> goal`` (module docstring); the arguments as
    ``plan_over_range``'s, ``u_max`` required; ``t_max`` (default 20 times the floor)
    the longest duration tried.  InputError for bad input."""
    t0 = time.perf_counter()
    if u_max is None:
        raise InputError("u_max", "the shortest range plan needs a bound on |v|")
    u_max = check_number("u_max", u_max, positive=True)
    if speed_max is not None:
        speed_max = check_number("speed_max", speed_max, positive=True)
    res = check_number("resolution", resolution, positive=True)
    limit = check_number("time_limit", time_limit, positive=True)
    if start_state is not None:
        raise InputError("start_state", "the shortest range plan is planned from rest")
    distance = abs(float(goal) - float(start))
    if distance == 0:
        raise InputError("goal", "a move of zero distance has no shortest duration")
    pvals = plant.parameter_vector(parameters)
    floor = plant.min_duration(distance, math.inf if speed_max is None else speed_max,
                               u_max, pvals)
    lo = math.floor(floor / res + 1e-9)  # grid steps: refused by the rigid bound
    out = ShortestRange(None, math.nan, lo * res, floor, u_max, res, speed_max)
    t_max = 20 * floor if t_max is None else check_number("t_max", t_max, positive=True)
    plan_kw = dict(start=start, goal=goal, window=window, sway=sway, u_max=u_max,
                   points=points, speed_max=speed_max, bound_check=False)
    search = _Search(plant, parameters, ranges, tolerance, plan_kw, out, t0 + limit)
    try:
        search.run(lo, t_max)
    except _OutOfTime as stop:
        out.status = TIME_LIMIT
        found = min(search.plans) * res if search.plans else None
        out.message = (f"the time limit ({limit:g} s) ran out at the range plan of "
                       f"{stop.args[0]:g} s: unknown (shortest feasible so far: "
                       f"{'none' if found is None else f'{found:g} s'}; longest refused "
                       f"{search.lo * res:g} s)")
    out.time_s = time.perf_counter() - t0
    return out


class _Search:
    """One search: the range plans found (by grid step), how each refused step was
    refused, and the bracket ``lo`` (refused) .. ``hi`` (feasible) in grid steps."""

    def __init__(self, plant, parameters, ranges, tolerance, plan_kw, out, deadline):
        self.plant, self.parameters, self.ranges = plant, parameters, ranges
        self.tolerance, self.plan_kw, self.out, self.deadline = tolerance, plan_kw, out, \
            deadline
        self.plans, self.how, self.lo = {}, {}, 0

    def trial(self, n) -> bool:
        """The range plan of ``n`` grid steps: feasible or refused (``how``)."""
        out, res = self.out, self.out.resolution
        left = self.deadline - time.perf_counter()
        if left <= 0:
            raise _OutOfTime(n * res)
        t1 = time.perf_counter()
        rp = plan_over_range(self.plant, self.parameters, self.ranges, self.tolerance,
                             duration=n * res, time_limit=left, **self.plan_kw)
        out.trials.append((n * res, str(rp.status), rp.effort, rp.worst,
                           time.perf_counter() - t1))
        if rp.status == TIME_LIMIT:
            raise _OutOfTime(n * res)
        if rp.success:
            self.plans[n] = rp
            return True
        self.how[n] = BY_QP if rp.status == INFEASIBLE else NOT_PROVEN
        return False

    def run(self, lo, t_max):
        """The bracket from the floor ``lo`` (grid steps, refused by the rigid bound),
        then the bisection (module docstring); the result into ``out``."""
        out, res = self.out, self.out.resolution
        self.lo, self.how[lo] = lo, BY_RIGID
        hi = max(lo + 1, math.ceil(FIRST * out.estimate / res))
        while not self.trial(hi):
            self.lo = hi
            if hi * res > t_max:
                out.status = NOT_CONVERGED
                out.message = (f"no range plan up to {hi * res:g} s (t_max {t_max:g} s) "
                               f"within |v| <= {out.u_max:g}: the last one: "
                               f"{out.trials[-1][1]}")
                return
            hi = max(hi + 1, math.ceil(hi * GROWTH))
        while hi - self.lo > 1:
            mid = (self.lo + hi) // 2
            if self.trial(mid):
                hi = mid
            else:
                self.lo = mid
        out.range_plan, out.duration, out.refused = self.plans[hi], hi * res, self.lo * res
        out.refused_by = self.how[self.lo]
        out.status = SUCCESS
        out.message = (f"{out.duration:g} s, {out.refused:g} s refused: {out.refused_by} "
                       f"({out.evaluations} range plans)")


class _OutOfTime(Exception):
    """The search's time limit ran out before the range plan at ``args[0]`` s."""
