"""``plan(..., from_plan=PLAN, at=T_S)`` and ``plan(..., start_state={...})``: a re-plan
from a running plan's state or from a measured one, through the planner directly
(``Planner.plan(start_state=...)``: the service's ``plan_motion`` re-plans from the
``MotionPlan``s it answered, kept by id, where the library starts from a ``Plan`` or a
plan file), sampled with t = 0 at the switch (``trajectory.sampling.sample_plan``) and
verified on the whole move (``verified.replan_check``: the running plan's reference up
to T_S, then the re-plan's, re-simulated; a measured start's re-plan from that state).
The service's verification gate is not applied on this path: a plan whose whole move
leaves a non-finite figure is refused NOT_VERIFIED.
"""
from __future__ import annotations

import math
import time
from collections.abc import Mapping

from ..errors import InputError, check_number
from ..planning.plan_file import load_plan as _load
from ..planning.result import PlanResult
from ..planning.start_state import StartState
from ..service.motion import MotionPlan
from ..service.request import resolve_request
from ..status import NOT_VERIFIED
from ..trajectory.sampling import sample_plan
from ..verified.replan_check import whole_move_check


def load_plan(path) -> PlanResult:
    """The planner's ``PlanResult`` saved by ``Plan.save`` (``planning.plan_file``):
    re-plan from it with ``plan(..., from_plan=it, at=T_S)``."""
    return _load(path)


def source_of(from_plan) -> PlanResult:
    """The ``PlanResult`` of ``from_plan`` (a ``Plan`` or a ``PlanResult``)."""
    result = getattr(from_plan, "motion", None)
    if result is not None:
        if not from_plan.success:
            raise InputError("from_plan", f"the plan failed ({from_plan.status}): nothing "
                                          f"to re-plan from")
        result = from_plan.result
    elif isinstance(from_plan, PlanResult):
        result = from_plan
    if not isinstance(result, PlanResult) or not result.success:
        raise InputError("from_plan", f"must be a successful plan of the planner (a Plan "
                                      f"or a loaded plan), got {from_plan!r:.80}")
    return result


def start_of(plant, from_plan, at, start_state):
    """(StartState, source PlanResult or None) of the re-plan keywords."""
    if from_plan is not None and start_state is not None:
        raise InputError("start_state", "a re-plan starts from from_plan or from a "
                                        "measured start_state, not both")
    if start_state is not None:
        if not isinstance(start_state, Mapping):
            raise InputError("start_state", f"must be a mapping of state names to "
                                            f"numbers, got {start_state!r:.80}")
        if at is not None:
            raise InputError("at", "at is the time in from_plan: leave it out with "
                                   "start_state")
        return StartState.measured(plant, list(start_state), list(start_state.values())), None
    source = source_of(from_plan)
    if at is None:
        raise InputError("at", "from_plan needs at: the time in it (s) to re-plan from")
    at = check_number("at", at)
    if not 0.0 <= at <= source.duration:
        raise InputError("at", f"{at:g} s is outside from_plan, which lasts "
                               f"{source.duration:g} s (0 <= at <= {source.duration:g})")
    return StartState.from_plan(plant, source, at), source


def refuse_other_kinds(kw) -> None:
    """InputError for the kinds of plan a re-plan is not."""
    for name, why in (("shortest", "the library's re-plan takes a duration: search the "
                                   "shortest re-plan with the CLI (plan --from --at "
                                   "--shortest) or the service"),
                      ("robust_range", "the library's re-plan is not a range plan: plan "
                                       "it with the CLI (plan --from FILE --at T_S "
                                       "--robust-range ...)"),
                      ("residual_tol", "the library's re-plan is not a range plan: plan "
                                       "it with the CLI (plan --from FILE --at T_S "
                                       "--robust-range ...)"),
                      ("method", "a shaped move starts at rest"),
                      ("start", "a re-plan starts where from_plan or start_state says: "
                                "leave out start")):
        if kw.get(name) not in (None, False, ""):
            raise InputError(name, why)


def replan_motion(planner, req, scenarios, st, source, tol, time_limit) -> MotionPlan:
    """The ``MotionPlan`` of a re-plan from ``st`` (module docstring)."""
    t0 = time.perf_counter()
    r = resolve_request(req, scenarios)
    plan = planner.plan(r.plant, r.parameters, start=r.start, goal=r.goal,
                        duration=r.duration, robust=r.robust, beta=r.beta, gamma=r.gamma,
                        u_max=r.u_max, smooth=r.smooth, cost_form=r.scenario.cost_form,
                        sway=r.sway, tol=tol, time_limit=time_limit,
                        speed_max=r.speed_max, start_state=st)
    if not plan.success:
        return MotionPlan(False, plan.message, r, solve_time=time.perf_counter() - t0,
                          status=plan.status)
    window = r.scenario.residual_window
    check = whole_move_check(r.plant, plan, source, window, None,
                             labels=r.robust or r.scenario.robust, sensitivities=False)
    figures = check["sways"][r.sway]
    perturbed = check["whole_move"]["perturbed"]
    values = [figures["transient_peak"], figures["residual_peak"], *perturbed.values()]
    if not all(math.isfinite(v) for v in values):
        return MotionPlan(False, "the re-plan did not verify: a non-finite figure of the "
                          "whole move", r, solve_time=time.perf_counter() - t0,
                          status=NOT_VERIFIED)
    samples = sample_plan(r.plant, plan, r.sample_period)
    out = MotionPlan(True, "", r, plan, samples, figures["transient_peak"],
                     figures["transient_rms"], figures["residual_peak"], perturbed, window,
                     time.perf_counter() - t0)
    out.redundant = tuple(plan.diagnostics.redundant)
    unit = r.plant.sways[r.sway].unit
    since = f"{st.switch_time:g} s into from_plan" if source is not None else \
        "a measured state"
    kind = "robust to " + ", ".join(r.robust) if r.robust else "nominal"
    out.message = (f"{r.scenario.name}: {kind} re-plan from {since} to {r.goal:g} in "
                   f"{r.duration:g} s; the whole move re-simulated: {r.sway} sway peak "
                   f"{figures['transient_peak']:.4g} {unit}, residual "
                   f"{figures['residual_peak']:.3g} {unit}, worst residual at +-20 % "
                   f"{out.predicted_worst_residual:.3g} {unit}")
    return out
