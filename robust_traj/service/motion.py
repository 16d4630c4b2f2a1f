"""The planning service's body: a request resolved, planned (or shaped), sampled,
re-simulated as the plant node would execute it, checked by the verification gate and
answered with its predicted figures.

Every returned plan is re-simulated through the nonlinear model before it is returned:
on the planning model (transient peak and RMS, residual peak over the scenario's residual
window; the gate's end and residual checks) and with each uncertain parameter (the
scenario's for a nominal plan) at ``1 - PERTURBATION`` and ``1 + PERTURBATION`` times its
value (the worst residual); for a range plan, with each of its parameters at both ends
of its range.

A re-plan (``request``'s from_plan_id, or a measured start state) is verified as the
whole move the plant executes: from a plan, the source's trajectory (and the ones it
replaced, ``MotionPlan.history``) up to the switch, then the new one, through the plant
node's own splice (``PlantSimulator.replace``, by ``simulation.whole_move.execute_move``),
nominal and perturbed; from a measured state, from that state (``execute_from_state``).
The gate judges the end of that whole move, the figures (peak, RMS, residual) are of the
whole move.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import InfeasibleError, InputError
from ..models.base import Plant
from ..planning.planner import Planner
from ..planning.result import PlanResult
from ..planning.shortest_move import shortest_plan
from ..shaping.shaped_plan import ShapedPlan, shaped_plan
from ..verified.range_planner import RangePlan, plan_over_range
from ..verified.range_shortest import shortest_over_range
from ..simulation.whole_move import Piece, execute_move
from ..trajectory.refusals import Refusal
from ..status import (INFEASIBLE, INVALID_REQUEST, NOT_CONVERGED, NOT_VERIFIED, SUCCESS,
                      TIME_LIMIT)
from ..trajectory.sampling import TrajectorySamples, sample_plan
from .gate import Gate
from .limits import MAX_POINTS, check_points
from .request import MotionRequest, ResolvedRequest, resolve_request

PERTURBATION = 0.2  # the +-20 % of predicted_worst_residual_sway
# the planner's argument names as the request calls them
_REQUEST_FIELD = {"u_max": "max_input", "start": "start_position", "goal": "goal_position",
                  "robust": "uncertain_parameters", "speed_max": "max_speed"}


@dataclass
class MotionPlan:
    """The answer to a request: the plan, its samples and the re-simulated predictions.
    ``success`` False means no samples and a message that says why; ``status`` says
    which outcome (``robust_traj.status``: SUCCESS, INVALID_REQUEST, INFEASIBLE (proven
    before solving, or by the solver), NOT_CONVERGED, NOT_VERIFIED (the gate refused
    it) or TIME_LIMIT: unknown whether a plan exists)."""

    success: bool
    message: str
    resolved: ResolvedRequest | None = None
    plan: PlanResult | ShapedPlan | None = None
    samples: TrajectorySamples | None = None
    predicted_peak: float = math.nan
    predicted_rms: float = math.nan
    predicted_residual: float = math.nan
    perturbed: dict = field(default_factory=dict)  # label -> residual
    residual_window: float = math.nan
    solve_time: float = math.nan
    redundant: tuple = ()  # uncertain parameters whose end conditions the others imply
    ranged: RangePlan | None = None  # a range plan's fine grid, samples and rounds
    status: str = ""
    field: str = ""  # INVALID_REQUEST, INFEASIBLE: the request's field at fault
    # a re-plan from a plan: the trajectories executed before this one, each cut at its
    # switch (the whole move is ``history`` then ``samples``)
    history: tuple = ()
    # where the whole move starts: None at rest (the first trajectory's first position),
    # else a measured state (``plant.state_names``)
    origin: np.ndarray | None = None

    def __post_init__(self):
        if not self.status:
            self.status = SUCCESS if self.success else NOT_CONVERGED

    @property
    def start_state(self):
        """A re-plan's StartState (None: a move from rest)."""
        return None if self.resolved is None else self.resolved.start_state

    @property
    def switch_time(self) -> float:
        """s after the source plan's start that a re-plan from a plan takes over (NaN)."""
        return math.nan if self.resolved is None else self.resolved.switch_time

    @property
    def points(self) -> int:
        """Trajectory points held, the history's included (what a store counts)."""
        return sum(len(p.samples.t) for p in self.history) + \
            (0 if self.samples is None else len(self.samples.t))

    def pieces(self) -> tuple:
        """The whole move: ``history`` then this plan's samples (to their end)."""
        return tuple(self.history) + (Piece(self.samples),)

    def continued_at(self, from_time: float) -> tuple:
        """(history, origin) of a re-plan that replaces this plan ``from_time`` s after its
        start."""
        return tuple(self.history) + (Piece(self.samples, float(from_time)),), self.origin

    @property
    def range_worst_residual(self) -> float:
        """The range plan's worst residual on its fine grid, the planner's figure
        (NaN for other plans)."""
        return self.ranged.worst if self.ranged is not None and self.success else math.nan

    @property
    def predicted_worst_residual(self) -> float:
        values = [self.predicted_residual] + list(self.perturbed.values())
        return float(max(values)) if self.success else math.nan


def predict(plant: Plant, parameters: dict, start: float, samples: TrajectorySamples,
            sway: str, window: float, perturb=(), perturbation: float = PERTURBATION,
            history=(), origin=None) -> dict:
    """Figures of executing the sampled plan, re-simulated through the nonlinear model
    with the actuator lag as the plant node does (``plant_simulator.execute``: the quintic
    rebuild of the points, compiled RK4 steps; it agrees with solve_ivp at rtol 1e-10 to
    about 1e-6 of the sway): on the planning model (``parameters``; ``end_state`` at the
    end of the residual window), and with each parameter named in ``perturb`` scaled by
    1 -+ ``perturbation`` (labels like ``"L1*1.2"``).  A re-plan's ``history`` (the
    trajectories it replaced, ``Piece``s) and ``origin`` (a measured start state) make
    it the whole move (``execute_move``)."""
    pvals = plant.parameter_vector(parameters)
    pieces = tuple(history) + (Piece(samples),)
    start = None if history else start
    run = execute_move(plant, pvals, pieces, window, start, origin)
    nominal = run.figures[sway]
    perturbed = {}
    for name in perturb:
        for factor in (1.0 - perturbation, 1.0 + perturbation):
            changed = dict(parameters)
            changed[name] *= factor
            figures = execute_move(plant, plant.parameter_vector(changed, bounded=False),
                                   pieces, window, start, origin).figures
            perturbed[f"{name}*{factor:g}"] = figures[sway].residual_peak
    return {"peak": nominal.transient_peak, "rms": nominal.transient_rms,
            "residual": nominal.residual_peak, "perturbed": perturbed,
            "end_state": run.end_state}


def plan_motion(planner: Planner, req: MotionRequest, scenarios: dict,
                tol: float = 1e-6, time_limit: float = 60.0, gate: Gate = Gate(),
                max_points: int = MAX_POINTS, plans=None) -> MotionPlan:
    """Resolve, plan, sample and verify ``req``.  Bad input, failed solves and plans that
    fail the ``gate`` when re-simulated give ``success=False`` with a message naming the
    problem, never samples.  The perturbed predictions are those of the uncertain
    parameters, or of the scenario's for a nominal plan (what it would leave).  With
    ``req.shortest`` the duration is searched (``planning.shortest_move``) and ``time_limit``
    bounds the whole search (its plans have none: the answer does not depend on the
    load; running out of it answers TIME_LIMIT, unknown).  With ``req``'s
    ``range_parameters`` it is a range plan (``verified.range_planner``; ``time_limit``
    bounds the whole plan), whose perturbed predictions are those of the range's
    parameters and whose gate bounds the nominal residual by the request's
    ``residual_tolerance``.  A plan of more than ``max_points`` points is refused: before
    solving, or for ``shortest`` once the duration is found.  ``plans`` finds the
    answered plans (plan_id -> MotionPlan: a ``PlanStore``, a mapping or a callable) that
    a re-plan's ``from_plan_id`` names; the answer of a re-plan is verified as the whole
    spliced move (module docstring)."""
    t0 = time.perf_counter()
    try:
        r = resolve_request(req, scenarios, max_points=max_points, plans=plans)
        r, plan, search, ranged = _solve(planner, r, tol, time_limit, max_points)
    except InputError as exc:
        name = _REQUEST_FIELD.get(exc.field, exc.field)
        if exc.field.startswith("u_max") and (req.max_inputs or "[" in exc.field):
            name = "max_inputs"  # a plant of several inputs: its bounds
        return MotionPlan(False, f"bad request: {name}: {exc.message}",
                          solve_time=time.perf_counter() - t0,
                          status=INFEASIBLE if isinstance(exc, InfeasibleError)
                          else INVALID_REQUEST, field=name)
    if search is not None and search.plan is None:
        speed = "" if r.speed_max is None else f" and max_speed {r.speed_max:g}"
        why = f"{search.message} (shortest)" if search.status == TIME_LIMIT else \
            f"no plan within max_input {_bound_text(r.u_max)}{speed} up to " \
            f"{search.refused:g} s (shortest)"
        return MotionPlan(False, why, r, solve_time=time.perf_counter() - t0,
                          status=search.status)
    if ranged is not None and not ranged.success:
        return MotionPlan(False, ranged.message, r, ranged=ranged,
                          solve_time=time.perf_counter() - t0,
                          status=ranged.status)
    if not plan.success:
        return MotionPlan(False, plan.message, r, solve_time=time.perf_counter() - t0,
                          status=getattr(plan, "status", NOT_CONVERGED))
    return _verified(r, plan, gate, t0, search, ranged)


def _solve(planner, r, tol, time_limit, max_points):
    """(r, plan, search, ranged): the plan of the resolved request ``r`` by the shortest
    search (``search``; ``r`` then with the duration found), the range planner
    (``ranged``), the planner or a shaper.  ``plan`` None when the search or the range
    plan found none."""
    search = ranged = None
    if r.shortest and r.ranges:
        search = shortest_over_range(r.plant, r.parameters, r.ranges, r.residual_tolerance,
                                     start=r.start, goal=r.goal,
                                     window=r.scenario.residual_window, sway=r.sway,
                                     u_max=r.u_max, speed_max=r.speed_max,
                                     time_limit=time_limit)
        ranged = search.range_plan
        if ranged is None:
            return r, None, search, None
        plan, r = ranged.plan, replace(r, duration=search.duration)
        check_points(r.duration, r.sample_period, max_points,
                     f"the shortest range plan found, {r.duration:g} s")
    elif r.shortest:
        search = shortest_plan(planner, r.plant, r.parameters, u_max=r.u_max,
                               start=r.start, goal=r.goal, robust=r.robust,
                               beta=r.beta, gamma=r.gamma, smooth=r.smooth,
                               cost_form=r.scenario.cost_form, sway=r.sway, tol=tol,
                               time_limit=time_limit, speed_max=r.speed_max,
                               start_state=r.start_state,
                               input_weights=r.scenario.input_weights)
        if search.plan is None:
            return r, None, search, None
        plan, r = search.plan, replace(r, duration=search.duration)
        check_points(r.duration, r.sample_period, max_points,
                     f"the shortest move found, {r.duration:g} s")
    elif r.ranges:
        ranged = plan_over_range(r.plant, r.parameters, r.ranges, r.residual_tolerance,
                                 start=r.start, goal=r.goal, duration=r.duration,
                                 window=r.scenario.residual_window, sway=r.sway,
                                 u_max=r.u_max, time_limit=time_limit,
                                 speed_max=r.speed_max)
        plan = ranged.plan if ranged.success else None
    elif r.method is None:
        plan = planner.plan(r.plant, r.parameters, start=r.start, goal=r.goal,
                            duration=r.duration, robust=r.robust, beta=r.beta,
                            gamma=r.gamma, u_max=r.u_max, smooth=r.smooth,
                            cost_form=r.scenario.cost_form, sway=r.sway, tol=tol,
                            time_limit=time_limit, speed_max=r.speed_max,
                            start_state=r.start_state,
                            input_weights=r.scenario.input_weights)
    else:
        plan = shaped_plan(r.plant, r.parameters, r.start, r.goal, r.duration, r.method,
                           r.robust, r.scenario.sample_period, r.u_max)
    return r, plan, search, ranged


def _verified(r, plan, gate, t0, search, ranged) -> MotionPlan:
    """The successful ``plan`` sampled, re-simulated (``predict``) and put to the
    ``gate``: the answer, refused NOT_VERIFIED when the gate or the samples say so."""
    window = r.scenario.residual_window
    samples = sample_plan(r.plant, plan, r.sample_period)
    unit = r.plant.sways[r.sway].unit
    if not np.all(np.isfinite(samples.accelerations)):
        return MotionPlan(False, "the plan did not verify: non-finite accelerations", r,
                          solve_time=time.perf_counter() - t0, status=NOT_VERIFIED)
    history, origin = _whole_move(r)
    try:
        pred = predict(r.plant, plan.parameters, r.start, samples, r.sway, window,
                       () if r.ranges else r.robust or r.scenario.robust, history=history,
                       origin=origin)
    except Refusal as exc:  # a re-plan whose points the plant's splice would not take
        return MotionPlan(False, f"the plan did not verify: the plant would refuse it: "
                                 f"{exc.message}", r, solve_time=time.perf_counter() - t0,
                          status=NOT_VERIFIED)
    for name, width in r.ranges.items():  # a range plan: at the ends of its range
        pred["perturbed"].update(predict(r.plant, plan.parameters, r.start, samples,
                                         r.sway, window, (name,), width)["perturbed"])
    why = gate.refusal(r.plant, r.goal, pred["end_state"], pred["peak"], pred["residual"],
                       unit, shaped=r.method is not None,
                       range_tolerance=r.residual_tolerance if r.ranges else None)
    if why:
        return MotionPlan(False, f"the plan did not verify: {why}", r,
                          solve_time=time.perf_counter() - t0, status=NOT_VERIFIED)
    out = MotionPlan(True, "", r, plan, samples, pred["peak"], pred["rms"], pred["residual"],
                     pred["perturbed"], window, time.perf_counter() - t0, ranged=ranged,
                     history=history, origin=origin)
    out.redundant = tuple(plan.diagnostics.redundant) if r.method is None else ()
    out.message = _message(r, plan, pred, unit, search, ranged, out.predicted_worst_residual)
    # the source plan is no longer needed (``history`` holds what it executed): a kept
    # answer must not keep the chain of the plans before it alive
    out.resolved = replace(r, source=None)
    return out


def _whole_move(r) -> tuple:
    """(history, origin) of the whole move the plan ``r`` asks for ends: nothing before it
    from rest; the source's trajectories up to the switch for a re-plan from a plan; the
    measured state for one from a measured state."""
    if r.source is not None:
        return r.source.continued_at(r.start_state.switch_time)
    if r.start_state is not None:
        return (), np.array(r.start_state.x, float)
    return (), None


def _replan_note(r) -> str:
    """What a re-plan starts from, for its message ("" for a move from rest)."""
    if r.source is not None:
        return (f" re-planned from plan {r.from_plan_id} at {r.switch_time:g} s (the "
                f"figures are of the whole move)")
    if r.start_state is not None:
        return " from a measured state (the figures are from it)"
    return ""


def _bound_text(u_max) -> str:
    """A bound in words: ``0.5``, or ``(0.5, 0.3)`` for one per input."""
    if np.ndim(u_max) == 0:
        return f"{u_max:g}"
    return "(" + ", ".join(f"{float(b):g}" for b in u_max) + ")"


def _message(r, plan, pred, unit, search, ranged, worst) -> str:
    """The message of a verified plan: what kind of plan, its predicted sway (``worst``
    the worst residual of the perturbed plants) and the planner's notes."""
    kind = ('robust to ' + ', '.join(r.robust) if r.robust else 'nominal') \
        if r.method is None else f"{r.method[0]}-shaped {r.method[1]}"
    if r.smooth and r.method is None:
        kind = f"smooth {kind}"
    if r.shortest:
        kind = f"shortest (within {_bound_text(r.u_max)} {r.plant.input_unit}) {kind}"
    notes = list(plan.diagnostics.notes) if r.method is None else []
    if r.shortest:  # how 1 ms shorter was refused
        notes = [f"shortest: {search.message}"] + notes
    if r.speed_max is not None:
        kind = (f"{kind}, within |x'| <= {r.speed_max:g} {r.plant.position_unit}/s (peak "
                f"{plan.diagnostics.peak_speed:.4g})")
    if ranged is not None:
        kind = "range (" + ", ".join(f"{n} +-{100 * w:g} %" for n, w in r.ranges.items()) + ")"
        if r.shortest:
            kind = f"shortest (within {_bound_text(r.u_max)} {r.plant.input_unit}) {kind}"
        if r.speed_max is not None:
            kind = (f"{kind}, within |x'| <= {r.speed_max:g} {r.plant.position_unit}/s "
                    f"(peak {plan.diagnostics.peak_speed:.4g})")
        notes = [f"worst residual over the range {ranged.worst:.4g} {unit} "
                 f"(residual_tolerance {r.residual_tolerance:g}; {len(ranged.grid)} grid "
                 f"points, linearised with the nonlinear remainder; effort "
                 f"{plan.effort:.4g})"] + notes[:1 if r.shortest else 0]
    return (f"{r.scenario.name}: {kind}"
            f" plan of {_position(r.start)} -> {_position(r.goal)} in {r.duration:g} s"
            f"{_replan_note(r)}; "
            f"predicted "
            f"{r.sway} sway: peak {pred['peak']:.4g} {unit}, residual "
            f"{pred['residual']:.3g} {unit}, worst residual at "
            f"{'the range ends' if r.ranges else '+-20 %'} "
            f"{worst:.3g} {unit}"
            + "".join(f"; {note}" for note in notes))


def _position(value) -> str:
    """A start or goal in a message: a number, or one per joint as ``(a, b)``."""
    arr = np.atleast_1d(np.asarray(value, float))
    return f"{float(arr[0]):g}" if np.ndim(value) == 0 else \
        "(" + ", ".join(f"{v:g}" for v in arr) + ")"
