"""The shortest robust move: the smallest duration, on a grid of ``resolution`` (1 ms),
for which a rest-to-rest plan robust to the named parameters exists under a bound on
|v|, and that plan.

The search (``shortest_plan``):

1. **Estimate.** ``Planner.bound_needed`` gives, for a duration T, a lower bound on the
   peak |v| of any input that meets the move's end conditions (the robust ones
   included) on the linearised model: the larger of the plant's rigid-body bound and the
   dual bound of a linear programme (``Linearised.min_peak``).  A move that can be made
   in T can be made in any longer time (wait at rest first: the sensitivities of a plant
   at rest stay zero), so the bound needed falls as T grows.  Its root ``T_est``, the
   shortest T the estimate allows, is found to ``resolution`` by secant steps in
   (log T, log bound) kept inside a bracket (each estimate is a linear programme, tens
   of ms).  ``plan`` refuses every T below ``T_est``; no plan shorter exists on the
   linearised model.
2. **Approach.** Trial plans (``Planner.plan`` with ``u_max``, the estimate's check
   already made, at the looser tolerance ``TRIAL_TOL`` and the work limits
   ``TRIAL_LIMITS``): the first cold, 5 % above ``T_est`` (growing until one is
   feasible); then each warm-started from the shortest feasible plan, a tenth of the
   gap between the two above the longest refused duration (at first ``T_est -
   resolution``) until a trial fails, halfway after that, down to ``resolution``
   (``APPROACH``).  A trial is feasible
   when it converges; one that fails within the work limits (below the shortest
   duration the nonlinear plant allows Newton's method stalls: the costates blow up)
   refuses its duration.
3. **Plan.** The plan at the shortest feasible trial duration, solved at the caller's
   tolerance and limits, warm-started from the trial plan there, and feasible when it
   converges with its peak |v| within the bound (``PEAK_TOLERANCE`` relative, or the
   tolerance when larger).  Should it fail, that duration is refused too and step 2
   continues above it with plans at the caller's tolerance (from the longer trial plans,
   else cold at growing durations).

The found duration is feasible; the one ``resolution`` shorter was refused
(``refused_by``), by the certified estimate or by a plan warm-started from a feasible
plan at most a few ms longer that converged above the bound or failed within the work
limits.  A cold plan's failure is no proof (``descend``): after the trials, and again
after the plan at the caller's tolerance, such a duration is retried warm from the
shortest feasible plan, and when that succeeds the search steps down from it (steps
doubling from 2 ms) until a warm plan fails, then approaches as in step 2.

**A bound on the actuated speed** (``speed_max`` among ``plan_kw``: every plan keeps
|x'| <= speed_max by the planner's barrier, ``speed_bound``) enters the estimate through
the linear programme with the speed rows (``Linearised.min_peak_within_speed``), which
is not a certified bound: a duration it refuses is retried as a cold failure is, and
the certified floor is the rigid move's ``Plant.min_duration``.  The search's plans use
the barrier weight SEARCH_SPEED_BARRIER.

**Several inputs** (``plant.n_inputs`` > 1, the hoist): ``u_max`` is one bound per input
(a number: the same for all).  The estimate is the rigid one only, the largest over the
actuated coordinates of 4 |D_k| / T^2 / u_max_k (each coordinate's acceleration follows
its input through the lag, so no move of D_k in T exists below it, whatever the other
inputs do: certified, ``BY_RIGID``); the linear programme of a linearisation at rest does
not bound a move that changes the plant (``linearised_along``).  A plan is feasible when
every input's peak is within its bound.

**No wall clock decides a result.**  The plans have no wall-clock limit (the work limits
bound each one: what they answer does not depend on the machine's load), and they run on
one numeric path: with a cold cache the search waits for the compiled solver (the
interpreted functions gcc compiles meanwhile give the same numbers, 16 times slower, but
switching solvers mid-search would lose the Newton factors a warm start reuses).  A
``time_limit`` bounds the whole search: running out of it ends the search with
``status`` TIME_LIMIT and no plan, "unknown" (what was feasible and refused so far in
the message), never a refusal.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, check_number
from . import inputs
from .pmp import COST_FORMS
from ..status import NOT_CONVERGED, SUCCESS, TIME_LIMIT
from .shortest_estimate import estimate_bracket, on_grid

# peak |v| allowed above u_max, relative: the sampled quartic reference of a saturated
# plan overshoots the bound between the collocation points (where the saturation holds
# it) by about the mesh's error; the plan's tolerance when that is larger
PEAK_TOLERANCE = 1e-6
# longest wait (s) for the compiled solver of a problem structure gcc is compiling
# (about 20-40 s for the robust crane on 2 shared cores)
COMPILE_WAIT = 600.0
# how the longest refused duration was refused (``ShortestResult.refused_by``)
BY_ESTIMATE = "estimate"  # the certified bound estimate (no speed bound)
BY_RIGID = "rigid bound"  # the rigid move's shortest duration within both bounds
BY_PEAK = "peak above the bound"  # a plan converged with its peak |v| above u_max
BY_WORK = "no convergence within the work limits"  # a warm plan failed within them
# tolerance of the trial plans (the caller's when that is looser): the found duration's
# plan is solved again at the caller's tolerance
TRIAL_TOL = 3e-2
# work limits of a trial plan: Newton iterations per mesh, refinements, mesh nodes
TRIAL_LIMITS = dict(max_iter=20, max_refinements=8, max_nodes=5000)
# the next trial lies this fraction of the gap between the longest refused and the
# shortest feasible duration above the refused one while no trial has failed (halfway
# afterwards): the bound estimate is close, the crane's shortest duration 1 ms above it,
# the joint's and the beam's on it (bench/README.md)
APPROACH = 0.1
# the speed barrier's relative weight in the plans of a search under a speed bound
# (unless ``speed_barrier`` is among ``plan_kw``; the planner's default
# VELOCITY_BARRIER_WEIGHT is 1e-3): the shortest duration is the same for every weight,
# but at 1e-3 warm-started trials failed up to 0.12 s above durations 1.0 reaches, and
# the final plan near the limit took 1.5-3 s at tol 1e-6 (bench/README.md)
SEARCH_SPEED_BARRIER = 1.0


@dataclass
class ShortestResult:
    """What ``shortest_plan`` found.  ``plan`` is the plan at ``duration`` (None when no
    duration up to ``t_max`` was feasible); ``refused`` the longest duration found
    infeasible (``duration - resolution`` after a full search); ``estimate`` the shortest
    duration the linear-programme bound allows; ``evaluations`` the real plans solved,
    ``estimates`` the bound estimates; ``trials`` (duration, feasible, peak, message,
    wall time in s, tolerance, outcome) of every real plan in the order solved, outcome
    "feasible", BY_PEAK, BY_WORK or TIME_LIMIT.  ``status`` SUCCESS (found, the
    duration below refused: ``refused_by`` says how), NOT_CONVERGED (no duration up to
    ``t_max`` feasible) or TIME_LIMIT (the search's ``time_limit`` ran out: unknown,
    ``message`` says what was known); ``solver`` "compiled" or "interpreted"."""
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
    estimate_time_s: float = 0.0
    speed_max: float | None = None  # the bound on the actuated speed, if any
    status: str = NOT_CONVERGED
    refused_by: str = ""
    message: str = ""
    solver: str = ""
    compile_wait_s: float = 0.0  # waiting for the compiled solver (a cold cache)

    @property
    def success(self) -> bool:
        return self.plan is not None

    def summary(self) -> dict:
        """The search in JSON-friendly form."""
        return dict(duration_s=self.duration, refused_s=self.refused,
                    estimate_s=self.estimate, u_max=self.u_max, speed_max=self.speed_max,
                    resolution_s=self.resolution, evaluations=self.evaluations,
                    estimates=self.estimates, search_time_s=self.time_s,
                    estimate_time_s=self.estimate_time_s, status=self.status,
                    refused_by=self.refused_by, message=self.message, solver=self.solver,
                    compile_wait_s=self.compile_wait_s,
                    trials=[dict(duration_s=t, feasible=f, peak=p, message=m, time_s=w,
                                 tol=tol, outcome=o)
                            for t, f, p, m, w, tol, o in self.trials])


class _OutOfTime(Exception):
    """The search's time limit ran out before the plan at ``args[0]`` s ended."""


def _structure(planner, plant, ends, plan_kw, speed_max):
    """The problem structure of the search's plans, built (a cold cache starts its
    compile in the background), or None for bad input (the first plan says why)."""
    cost_form, sway = plan_kw.get("cost_form", "squared"), plan_kw.get("sway")
    if not hasattr(planner, "problem") or cost_form not in COST_FORMS or \
            (sway is not None and sway not in plant.sways):
        return None
    return planner.problem(plant, ends.planned, True, bool(plan_kw.get("smooth")),
                           cost_form, sway, speed_max is not None)


def _wait_compiled(prob) -> str:
    """Wait for ``prob``'s compiled solver (at most COMPILE_WAIT s): the solver the
    search's plans run on, "compiled" or "interpreted" (no compiler, a failed compile)."""
    if prob is None:
        return ""
    prob.wait_compiled(COMPILE_WAIT)
    return "compiled" if prob.solver.codegen.get("compiled") else "interpreted"


def shortest_plan(planner, plant, params=None, *, u_max, start=0.0, goal=1.0, robust=(),
                  resolution=1e-3, t_max=None, time_limit=None, start_state=None,
                  **plan_kw) -> ShortestResult:
    """The shortest duration (a multiple of ``resolution`` s) for which ``planner.plan``
    finds a plan ``start -> goal`` robust to ``robust`` with peak |v| <= ``u_max``, and
    that plan.  ``plan_kw`` go to every ``plan`` call (beta, gamma, smooth, tol,
    speed_max, ...); ``t_max`` (s; default 20 times the estimate) is the longest duration
    tried: the search ends with no plan when nothing up to it is feasible.
    ``time_limit`` (s; None: none) bounds the whole search but the build and compile of
    its problem structure: running out of it ends the search with status TIME_LIMIT and
    no plan (module docstring).  ``start_state``: a re-plan from a moving state
    (``Planner.plan``'s), its floor the double integrator's minimum time
    (``moving_floor``).

    Raises InputError for bad input (as ``plan``), ``duration`` among ``plan_kw``, or a
    move of zero distance (no shortest duration)."""
    t0 = time.perf_counter()
    if "duration" in plan_kw:
        raise InputError("duration", "the shortest move searches the duration: give none")
    u_max = inputs.bounds(plant, u_max)
    res = check_number("resolution", resolution, positive=True)
    moving = start_state
    if moving is not None:
        plan_kw["start_state"] = moving
        start = moving.position
    start, goal = inputs.positions(plant, "start", start), inputs.positions(plant, "goal",
                                                                             goal)
    if np.all(np.asarray(goal) == np.asarray(start)) and moving is None:
        raise InputError("goal", "a move of zero distance has no shortest duration")
    limit = None if time_limit is None else \
        check_number("time_limit", time_limit, positive=True)
    for name in ("bound_check", "continuation", "warm_start"):
        plan_kw.pop(name, None)
    search = ShortestSearch(planner, plant, params, start, goal, tuple(robust or ()), u_max,
                            res, limit, plan_kw, t0)
    return search.run(t_max)


def moving_floor(plant, start_state, goal, u_max, res) -> float:
    """A duration no re-plan from ``start_state`` reaches rest at ``goal`` within, for an
    acceleration-driven plant: the double integrator's minimum time from the position
    error e = y - goal and speed w under |y''| <= u_max (the lag only slows it),

        T = (sgn(s) w + 2 sqrt(sgn(s) u e + w^2 / 2)) / u,   s = e + w |w| / (2 u);

    ``res`` for a torque-driven plant (the estimate's bracket then walks up from it)."""
    if not plant.input_name.startswith("acceleration"):
        return res
    e = start_state.position - goal
    w = float(start_state.x[plant.velocity_index])
    sgn = 1.0 if e + w * abs(w) / (2 * u_max) >= 0 else -1.0
    T = (sgn * w + 2.0 * math.sqrt(max(sgn * u_max * e + w * w / 2, 0.0))) / u_max
    return max(T, res)


class ShortestSearch:
    """One search of ``shortest_plan``: the move, the plans solved so far (feasible ones
    by duration and tolerance, durations refused warm) and the result being filled."""

    def __init__(self, planner, plant, params, start, goal, robust, u_max, res, limit,
                 plan_kw, t0):
        self.planner, self.plant, self.params = planner, plant, params
        self.start, self.goal, self.robust = start, goal, robust
        self.u_max, self.res, self.limit, self.t0 = u_max, res, limit, t0
        self.pvals = plant.parameter_vector(params)
        self.start_state = plan_kw.get("start_state")  # a re-plan's (None: from rest)
        self.several = inputs.count(plant) > 1
        if self.several:  # decided along a move (each plan decides along its own): the
            # set planned, whose problem structure the search builds first, along the
            # rigid floor's move (any duration gives the same generic rank)
            D = np.abs(np.asarray(goal) - np.asarray(start))
            floor = float(np.max(2.0 * np.sqrt(D / u_max)))
            self.ends = planner.end_conditions(plant, robust, self.pvals, start, goal,
                                               tf=floor)
        else:
            self.ends = planner.end_conditions(plant, robust, self.pvals, start, goal,
                                               self.start_state)
        shown = tuple(float(b) for b in u_max) if self.several else u_max
        self.out = ShortestResult(None, math.nan, math.nan, math.nan, shown, res)
        speed_max = plan_kw.get("speed_max")
        if speed_max is not None:
            speed_max = check_number("speed_max", speed_max, positive=True)
            plan_kw["speed_max"] = speed_max
            if plan_kw.get("speed_barrier") is None:
                plan_kw["speed_barrier"] = SEARCH_SPEED_BARRIER
        self.speed_max, self.plan_kw = speed_max, plan_kw
        self.trial_ok, self.full_ok = {}, {}  # duration -> feasible plan, per tolerance
        self.refused_warm = set()  # durations a plan warm-started from a longer one failed at
        self.deadline = None
        self.certified = self.hard = self.last = math.nan

    # -- step 1: the estimate ------------------------------------------------------------
    def log_excess(self, T) -> float:
        """log(bound needed in T / u_max): > 0 when the estimate refuses T."""
        self.out.estimates += 1
        if self.several:  # the rigid bound of every coordinate (module docstring)
            need = inputs.rigid_bounds(self.start, self.goal, T) / self.u_max
            return math.log(max(float(np.max(need)), 1e-300))
        moving = self.start_state is not None
        need = self.planner.bound_needed(self.plant, self.ends, self.start, self.goal, T,
                                         self.pvals, moving=moving)
        if self.speed_max is not None and need <= self.u_max and not moving:
            need = max(need, self.ends.min_peak_within_speed(T, self.speed_max))
        return math.log(need / self.u_max)

    def estimate(self):
        """(refused, estimate): the estimate's root bracketed on the grid, above the rigid
        floor 2 sqrt(|D| / u_max) (a lower bound of the bound needed 4 |D| / T^2; with a
        speed bound the rigid bang-coast-bang time)."""
        if self.several:
            D = np.abs(np.asarray(self.goal) - np.asarray(self.start))
            floor = float(np.max(2.0 * np.sqrt(D / self.u_max)))
        else:
            floor = 2.0 * math.sqrt(abs(self.goal - self.start) / self.u_max)
        if self.start_state is not None:
            floor = moving_floor(self.plant, self.start_state, self.goal, self.u_max,
                                 self.res)
        elif self.speed_max is not None:
            floor = max(floor, self.plant.min_duration(self.goal - self.start,
                                                       self.speed_max, self.u_max,
                                                       self.pvals))
        refused, est = estimate_bracket(self.log_excess, floor, self.res)
        self.certified = refused
        self.hard = refused if self.speed_max is None else on_grid(floor, self.res, up=False)
        return refused, est

    def set_tolerances(self):
        """The keywords of the plans at the caller's tolerance and of the trial plans."""
        tol = check_number("tol", self.plan_kw.get("tol", 1e-6), positive=True)
        self.full_kw = dict(self.plan_kw, tol=tol)
        self.trial_kw = dict(self.plan_kw, tol=max(TRIAL_TOL, tol))
        for name, limit_ in TRIAL_LIMITS.items():
            self.trial_kw[name] = min(limit_, self.plan_kw.get(name, limit_))
        self.peak_margin = max(PEAK_TOLERANCE, tol)

    def run(self, t_max) -> ShortestResult:
        """Estimate, wait for the compiled solver, then search (steps 2 and 3)."""
        out = self.out
        prob = _structure(self.planner, self.plant, self.ends, self.plan_kw,
                          self.speed_max)  # compiles meanwhile
        refused, est = self.estimate()
        out.speed_max, out.estimate = self.speed_max, est
        out.estimate_time_s = time.perf_counter() - self.t0
        t_max = 20.0 * est if t_max is None else check_number("t_max", t_max, positive=True)
        t_wait = time.perf_counter()
        out.solver = _wait_compiled(prob)  # one numeric path for every plan
        out.compile_wait_s = time.perf_counter() - t_wait
        self.deadline = None if self.limit is None else time.perf_counter() + self.limit
        self.set_tolerances()
        self.last = on_grid(t_max, self.res, up=False)  # the longest duration it may try
        try:
            return self.search(refused, est)
        except _OutOfTime as stop:  # unknown: what is known so far in the message
            return self.out_of_time(stop.args[0])

    # -- plans -------------------------------------------------------------------------
    def attempt(self, T, full, warm) -> bool:
        """A plan at T (at the caller's tolerance with ``full``, else a trial), warm from
        ``warm`` or cold; recorded in ``out.trials``, whether feasible."""
        out = self.out
        kw = self.full_kw if full else self.trial_kw
        left = None if self.deadline is None else self.deadline - time.perf_counter()
        if left is not None and left <= 0:
            raise _OutOfTime(T)
        t1 = time.perf_counter()
        plan = self.planner.plan(self.plant, self.params, start=self.start, goal=self.goal,
                                 duration=T, robust=self.robust, u_max=self.u_max,
                                 warm_start=warm, bound_check=False,
                                 continuation=warm is None, time_limit=left, **kw)
        out.evaluations += 1
        peak = self.peak(plan)
        # a trial counts when it converges: the saturation holds |v| within the bound at
        # every collocation point, and on a trial's coarse mesh the quartic between
        # them overshoots it (by up to 9e-3 relative at 3e-2 near the shortest duration)
        ok = plan.success and (not full or np.all(np.asarray(peak) <= np.asarray(
            self.u_max) * (1 + self.peak_margin)))
        outcome = "feasible" if ok else TIME_LIMIT if plan.status == TIME_LIMIT else \
            BY_PEAK if plan.success else BY_WORK
        out.trials.append((T, ok, peak, plan.message, time.perf_counter() - t1,
                           kw["tol"], outcome))
        if outcome == TIME_LIMIT:  # unknown: never a refusal
            raise _OutOfTime(T)
        if not ok and warm is not None:
            self.refused_warm.add(T)
        if ok:
            (self.full_ok if full else self.trial_ok)[T] = plan
        return ok

    def peak(self, plan):
        """The plan's peak |v| (one per input with several; NaN when it failed)."""
        if not plan.success:
            return [math.nan] * len(self.u_max) if self.several else math.nan
        if self.several:
            t = np.linspace(0.0, plan.duration, 16 * len(plan.t))
            return inputs.peaks(plan.v_poly(t)).tolist()
        return self.planner._peak(plan)

    def how(self, T) -> str:
        """How the duration T was refused."""
        if T <= self.hard:
            return BY_ESTIMATE if self.speed_max is None and not self.several else BY_RIGID
        return ([t[6] for t in self.out.trials if t[0] == T] or [""])[-1]

    def refusal(self, T) -> str:
        """The message of T's refusal: how, and the refusing plan's message."""
        last = [t for t in self.out.trials if t[0] == T]
        plan = f" (tol {last[-1][5]:g}: {last[-1][3]})" if T > self.hard and last else ""
        return f"{T:g} s refused: {self.how(T)}{plan}"

    # -- steps 2 and 3 -----------------------------------------------------------------
    def approach(self, refused, best, full):
        """The shortest feasible duration above ``refused`` (``best`` is feasible), each
        plan warm-started from the shortest feasible one (trial plans, or with ``full``
        plans at the caller's tolerance).  Returns (refused, best)."""
        frac, res = APPROACH, self.res
        while best - refused > 1.5 * res:
            T = on_grid(refused + frac * (best - refused), res)
            T = round(min(max(T, refused + res), best - res), 9)
            warm = self.full_ok.get(best) or self.trial_ok[best]
            if self.attempt(T, full, warm):
                best = T
            else:
                refused, frac = T, 0.5
        return refused, best

    def longer(self, T, step, refused):
        """The next duration of a cold growth, T (1 + step) on the grid and above
        ``refused``, at most ``last``; None once ``last`` has been refused."""
        if refused >= self.last:
            return None
        return min(max(on_grid(T * (1 + step), self.res), round(refused + self.res, 9)),
                   self.last)

    def descend(self, refused, best, full):
        """While ``refused`` is not proven (the estimate's, or a cold plan's failure): a
        plan there warm-started from ``best``; should it succeed, steps down doubling
        from 2 ``res`` (at least ``hard``) until one fails, then ``approach``."""
        pool, hard = (self.full_ok if full else self.trial_ok), self.hard
        while refused > hard and refused not in self.refused_warm:
            if not self.attempt(refused, full, pool[best]):
                break
            best, step = refused, 2 * self.res
            while True:
                T = round(max(best - step, hard), 9)
                if T <= hard or not self.attempt(T, full, pool[best]):
                    refused = T
                    break
                best, step = T, 2 * step
            refused, best = self.approach(refused, best, full)
        return refused, best

    def first_trial(self, refused, est):
        """(refused, T): the first feasible trial, cold, from 5 % above the estimate's
        duration growing (near it the input is nearly bang-bang, hard from the default
        guess); T None when nothing up to ``last`` is feasible."""
        if est > self.last:
            return refused, None
        T, step = min(max(on_grid(1.05 * est, self.res), est), self.last), 0.05
        while not self.attempt(T, False, None):
            refused = T
            T = self.longer(T, step, refused)
            if T is None:
                return refused, None
            step *= 2
        return refused, T

    def at_callers_tolerance(self, refused, best):
        """Step 3: (refused, best) with a plan at the caller's tolerance at ``best``, from
        the trial plan; should it fail there, the search continues above it at that
        tolerance (from the longer trial plans, else cold).  best None: none found, then
        ``refused`` the longest duration refused."""
        if best in self.full_ok:
            return refused, best
        failed = None
        for T in sorted(T for T in self.trial_ok if T >= best):
            if self.attempt(T, True, self.trial_ok[T]):
                if failed is not None:  # the trial-feasible durations below failed
                    return self.approach(failed, T, True)
                return refused, T
            failed = T
        T, step = failed, 0.05  # every trial-feasible duration failed there: longer, cold
        while True:
            T = self.longer(T, step, failed)
            if T is None:
                return failed, None
            step *= 2
            if self.attempt(T, True, None):
                return self.approach(failed, T, True)
            failed = T

    def search(self, refused, est) -> ShortestResult:
        """Steps 2 and 3 from the estimate's bracket: the result."""
        refused, T = self.first_trial(refused, est)
        if T is None:
            return self.give_up(refused)
        refused, best = self.approach(refused, T, False)
        refused, best = self.descend(refused, best, False)
        refused, best = self.at_callers_tolerance(refused, best)
        if best is None:
            return self.give_up(refused)
        # the duration below the found one is refused by the estimate when that is
        # certified (no speed bound), else by a plan warm-started from the found one: a
        # cold plan's failure (or the speed-bounded estimate) is not proof, retried
        refused, best = self.descend(refused, best, True)
        out = self.out
        out.plan, out.duration, out.refused = self.full_ok[best], best, refused
        out.status, out.refused_by = SUCCESS, self.how(refused)
        out.message = self.refusal(refused)
        out.time_s = time.perf_counter() - self.t0
        return out

    # -- endings -----------------------------------------------------------------------
    def give_up(self, refused) -> ShortestResult:
        """No plan up to ``refused``: NOT_CONVERGED."""
        out = self.out
        out.refused, out.time_s = refused, time.perf_counter() - self.t0
        out.status, out.refused_by = NOT_CONVERGED, self.how(refused)
        out.message = (f"no plan within the bound up to {refused:g} s; "
                       f"{self.refusal(refused)}")
        return out

    def out_of_time(self, at) -> ShortestResult:
        """The time limit ran out during the plan at ``at`` s: TIME_LIMIT, no plan, what
        is known so far in the message."""
        out = self.out
        feasible = sorted(set(self.full_ok) | set(self.trial_ok))
        best = feasible[0] if feasible else math.nan
        known = max([self.certified] + [T for T in self.refused_warm if not T > best])
        out.plan, out.duration, out.refused = None, best, known
        out.status, out.refused_by = TIME_LIMIT, self.how(known)
        out.message = (f"time limit of {self.limit:g} s reached: unknown whether a plan "
                       f"exists at {at:g} s, so the shortest duration is unknown ("
                       + (f"feasible at {best:g} s; " if feasible else "")
                       + f"{self.refusal(known)})")
        out.time_s = time.perf_counter() - self.t0
        return out
