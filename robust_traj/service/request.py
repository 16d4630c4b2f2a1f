"""A motion request as the planning service takes it (``PlanMotion.srv``'s fields), and
the same request resolved against its scenario and checked.

Conventions: ``duration``, ``sample_period`` and ``gamma`` equal to 0 take the scenario's
values; ``max_input = 0`` is unbounded; ``start_position = goal_position = 0`` takes the
scenario's move; ``beta`` is used as given; ``max_speed`` > 0 bounds the actuated speed
(``planning.speed_bound``; the planner's plans only); ``shortest`` searches the shortest
duration (``planning.shortest_move``; ``duration`` 0 and ``max_input`` > 0 then);
``range_parameters`` with ``range_half_widths`` and ``residual_tolerance`` ask for a range
plan (``verified.range_planner``: the residual at most the tolerance for every value in
nominal x (1 +- half-width), at the least effort; max_input its hard bound).
``method``: ``""`` or ``"tpbvp"`` is the planner (robust to ``uncertain_parameters``,
nominal when empty); a shaper, e.g. ``"zvd"`` or ``"nzv/harmonic"``, is that input-shaped
baseline (``shaping.shaped_plan``; acceleration-driven plants), whose
``uncertain_parameters`` only choose the perturbed predictions (beta, gamma and smooth do
not apply).  A plant of several inputs (the hoist) takes ``start_positions``,
``goal_positions`` and ``max_inputs``, one value per joint (``joints``), and refuses
what it cannot do yet by name.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, check_number as _finite, clip
from ..models.base import Plant
from ..models.scenarios import Scenario
from ..planning.result import PlanResult
from ..planning.start_state import StartState
from ..shaping.shaped_plan import method_name, parse_method
from ..trajectory.sampling import acceleration_driven
from . import joints
from .limits import MAX_POINTS, check_points, check_range_validity

MAX_DURATION = 600.0  # s: the longest move (its re-simulations' cost grows with it)
MAX_RATE_TIME = 3e5  # the fastest rate at rest (rad/s) times the simulated time (s)
# s: a re-plan's switch must be this far inside the running plan (the plant's splice,
# ``PlantSimulator.replace``, takes a switch strictly inside the running move)
SWITCH_EDGE = 1e-6
MAX_CHAIN = 20  # trajectories in one whole move (a re-plan of a re-plan of ...)


@dataclass
class MotionRequest:
    """The fields of ``PlanMotion.srv``'s request (zeros mean "the scenario's value")."""

    plant: str
    parameter_names: list = field(default_factory=list)
    parameter_values: list = field(default_factory=list)
    uncertain_parameters: list = field(default_factory=list)
    start_position: float = 0.0
    goal_position: float = 0.0
    duration: float = 0.0
    beta: float = 0.0
    gamma: float = 0.0
    max_input: float = 0.0
    sample_period: float = 0.0
    smooth: bool = False
    sway_measure: str = ""
    method: str = ""
    shortest: bool = False
    range_parameters: list = field(default_factory=list)
    range_half_widths: list = field(default_factory=list)
    residual_tolerance: float = 0.0
    max_speed: float = 0.0
    from_plan_id: str = ""     # a re-plan from this answered plan, ``from_time`` s after its start
    from_time: float = 0.0
    start_state_names: list = field(default_factory=list)   # a re-plan from a measured state
    start_state_values: list = field(default_factory=list)
    # a plant of several inputs (``joints``): one value per joint; empty: the scalars
    start_positions: list = field(default_factory=list)
    goal_positions: list = field(default_factory=list)
    max_inputs: list = field(default_factory=list)


@dataclass
class ResolvedRequest:
    """A request with every default filled in, checked, ready for the planner."""

    scenario: Scenario
    plant: Plant
    parameters: dict
    robust: tuple
    start: float | np.ndarray  # several inputs: one value per joint
    goal: float | np.ndarray
    duration: float
    beta: float
    gamma: float
    u_max: float | np.ndarray | None
    sample_period: float
    smooth: bool
    sway: str
    method: tuple | None = None  # None: the planner; (SHAPER, profile): a shaped baseline
    shortest: bool = False  # search the shortest duration (``duration`` the one found)
    ranges: dict = field(default_factory=dict)  # range plan: {name: relative half-width}
    residual_tolerance: float = 0.0  # of the range plan, in the sway's unit
    speed_max: float | None = None  # bound on the actuated speed (None: none)
    start_state: StartState | None = None  # a re-plan's start (None: at rest at ``start``)
    from_plan_id: str = ""  # a re-plan from that plan (``start_state.switch_time`` s in)
    source: object = None  # that plan (``motion.MotionPlan``), for the spliced re-simulation

    @property
    def switch_time(self) -> float:
        """s after the source plan's start that this re-plan takes over (NaN: none)."""
        st = self.start_state
        return math.nan if st is None or st.switch_time is None else st.switch_time

    def as_request(self) -> MotionRequest:
        """The resolved values in the request's own form (for the Plan message)."""
        several = joints.several(self.plant)
        return MotionRequest(
            plant=self.scenario.name, parameter_names=list(self.parameters),
            parameter_values=[float(v) for v in self.parameters.values()],
            uncertain_parameters=list(self.robust),
            start_position=0.0 if several else self.start,
            goal_position=0.0 if several else self.goal, duration=self.duration,
            beta=self.beta, gamma=self.gamma,
            max_input=0.0 if several else self.u_max or 0.0, sample_period=self.sample_period,
            smooth=self.smooth, sway_measure=self.sway, method=method_name(self.method),
            shortest=self.shortest, range_parameters=list(self.ranges),
            range_half_widths=[float(v) for v in self.ranges.values()],
            residual_tolerance=self.residual_tolerance, max_speed=self.speed_max or 0.0,
            from_plan_id=self.from_plan_id,
            from_time=0.0 if math.isnan(self.switch_time) else self.switch_time,
            **_start_state_fields(self.start_state),
            **joints.as_lists(self.plant, self.start, self.goal, self.u_max))


def _start_state_fields(st) -> dict:
    """start_state_names/values of a re-plan's start (empty lists at rest)."""
    if st is None:
        return {"start_state_names": [], "start_state_values": []}
    d = st.as_dict()
    return {"start_state_names": list(d), "start_state_values": list(d.values())}


def resolve_request(req: MotionRequest, scenarios: dict,
                    max_points: int = MAX_POINTS, plans=None) -> ResolvedRequest:
    """Check ``req`` and fill its defaults from ``scenarios[req.plant]``; InputError names
    the offending field.  A plan of more than ``max_points`` trajectory points is refused
    (with ``shortest`` the duration is not known yet: ``service.motion`` checks the one
    found); so is a range plan that ``limits.check_range_validity`` refuses.  ``plans``
    finds the answered plans a re-plan starts from (``from_plan_id``): a ``PlanStore``,
    a mapping or a callable, plan_id -> ``motion.MotionPlan`` or None (``_replan``)."""
    # a plant of several inputs refuses what it cannot do before anything else is read
    early = scenarios[req.plant].plant() if req.plant in scenarios else None
    if early is not None:
        _check_inputs(req, early)
    source = _source(req, plans)
    name = req.plant or (source.resolved.scenario.name if source is not None else "")
    if name not in scenarios:
        raise InputError("plant", f"unknown plant {clip(name)!r}; available: "
                                  f"{', '.join(sorted(scenarios))}")
    sc = scenarios[name]
    if source is not None and source.resolved.scenario.name != sc.name:
        raise InputError("from_plan_id", f"plan {clip(req.from_plan_id)} is of the "
                                         f"{source.resolved.scenario.name}, not of the "
                                         f"{sc.name}: a re-plan continues the same plant")
    plant = early if early is not None else sc.plant()
    if early is None:
        _check_inputs(req, plant)
    several = joints.several(plant)
    params = _parameters(req, sc, plant, source)
    pvals = plant.parameter_vector(params, field="parameter_values[{}]")  # physical ranges
    robust = _uncertain(req, plant)
    start_state = _start_state(req, plant, source)
    start, goal = joints.move(req, sc, plant) if several else _move(req, sc, start_state)
    ranges, tol = _ranges(req, plant, robust)
    shortest = bool(req.shortest)
    duration = _duration(req, sc, plant, pvals, tuple(ranges) or robust, shortest)
    beta = _finite("beta", req.beta, nonnegative=True)
    gamma = _finite("gamma", req.gamma, nonnegative=True) or sc.gamma
    u_max = joints.bounds(req, plant) if several else \
        _finite("max_input", req.max_input, nonnegative=True) or None
    if shortest and u_max is None:
        raise InputError("max_input", "shortest needs a bound: max_input > 0")
    dt = (_finite("sample_period", req.sample_period, nonnegative=True)
          or sc.trajectory_sample_period)
    if dt > duration / 2:
        raise InputError("sample_period", f"{dt} s leaves fewer than 2 intervals in the "
                                          f"{duration} s move")
    if not shortest:
        check_points(duration, dt, max_points, f"the {duration:g} s move")
    sway = req.sway_measure or plant.cost_sway
    if sway not in plant.sways:
        raise InputError("sway_measure", f"unknown sway measure {sway!r} of {plant.name}; "
                                         f"known: {', '.join(plant.sways)}")
    method, speed_max = _method_and_speed(req, plant, pvals, shortest, goal - start, u_max)
    if start_state is not None:
        _check_replan(req, method, ranges)
        _check_whole_move(req, sc, plant, pvals, source, duration)
    if ranges:
        _check_range_request(req, method, shortest, speed_max, beta)
        check_range_validity(plant, params, ranges, tol, start, goal,
                             plant.sways[sway].unit, duration, u_max)
    return ResolvedRequest(sc, plant, params, robust, start, goal, duration, beta, gamma,
                           u_max, dt, bool(req.smooth), sway, method, shortest, ranges, tol,
                           speed_max, start_state, req.from_plan_id if source else "",
                           source)


def _check_inputs(req: MotionRequest, plant: Plant):
    """The fields a plant of several inputs cannot take, or the lists a single-input
    plant does not take (``joints``): InputError naming the field."""
    if joints.several(plant):
        joints.check_unsupported(req, plant)
    else:
        joints.check_single_input(req, plant)


# ---------------------------------------------------------------------------- re-plans
# A re-plan starts from a moving state instead of at rest: where an answered plan
# (``from_plan_id``) is ``from_time`` s after its start, with the sensitivities it
# carried there, or a measured state (``start_state_names``/``_values``; S = 0).  Then:
# start_position must be 0 (the start is the state's position) and goal_position is
# taken as given (0 is a goal, not "the scenario's move"); from a plan, the parameters
# are the source plan's resolved values (request overrides must equal them: the carried
# sensitivities are of those values) and the source must be a planner plan (a shaped
# baseline or a range plan carries no solution to start from); uncertain_parameters are
# the request's as ever (empty: a nominal re-plan); shapers and range plans start from
# rest and are refused.

def _lookup(plans, plan_id: str):
    """The plan ``plan_id`` of ``plans`` (a PlanStore, a mapping or a callable), or None."""
    if plans is None:
        return None
    return plans.get(plan_id) if hasattr(plans, "get") else plans(plan_id)


def _source(req: MotionRequest, plans):
    """The answered plan a re-plan starts from (None: not a re-plan from a plan)."""
    pid = str(req.from_plan_id)
    if pid and (list(req.start_state_names) or list(req.start_state_values)):
        raise InputError("from_plan_id", "give either from_plan_id (a re-plan from a "
                                         "running plan) or start_state_names/"
                                         "start_state_values (from a measured state), "
                                         "not both")
    if not pid:
        if _finite("from_time", req.from_time) != 0.0:
            raise InputError("from_time", "applies to a re-plan from a plan: give "
                                          "from_plan_id")
        return None
    source = _lookup(plans, pid)
    if source is None:
        kept = getattr(plans, "describe", None)
        raise InputError("from_plan_id", f"unknown plan_id {clip(pid)!r}: "
                         + (kept() if kept else "the planner keeps the last plans it "
                                                "answered"))
    if isinstance(source.plan, PlanResult) and source.ranged is None:
        return source
    what = "a range plan" if getattr(source, "ranged", None) is not None else \
        "a shaped baseline"
    raise InputError("from_plan_id", f"plan {clip(pid)} is {what}: it carries no "
                                     f"planner solution (states and sensitivities) to "
                                     f"start from; re-plan from a measured state "
                                     f"(start_state_names/start_state_values) instead")


def _start_state(req: MotionRequest, plant: Plant, source) -> StartState | None:
    """Where a re-plan starts (None: at rest at start_position)."""
    if source is not None:
        t_s, length = _finite("from_time", req.from_time), source.plan.duration
        if not SWITCH_EDGE < t_s < length - SWITCH_EDGE:
            raise InputError("from_time", f"{t_s:g} s: the switch must fall inside the "
                                          f"running plan {clip(req.from_plan_id)}, 0 < "
                                          f"from_time < {length:g} (at its ends it is at "
                                          f"rest: plan from rest there)")
        return StartState.from_plan(plant, source.plan, t_s)
    names, values = list(req.start_state_names), list(req.start_state_values)
    if not names and not values:
        return None
    if len(names) != len(values):
        raise InputError("start_state_values", f"{len(names)} start_state_names but "
                                               f"{len(values)} start_state_values")
    try:
        return StartState.measured(plant, names, values)
    except InputError as exc:
        field_name = "start_state_values" if exc.field.startswith("start_state.") else \
            "start_state_names"
        raise InputError(field_name, exc.message) from None


def _check_whole_move(req: MotionRequest, sc: Scenario, plant: Plant, pvals, source,
                      duration: float):
    """A re-plan from a plan is re-simulated as the whole move (the chain of re-plans it
    ends): that is bounded as one move is (MAX_DURATION, MAX_RATE_TIME)."""
    if source is None:
        return
    if len(source.history) + 2 > MAX_CHAIN:
        raise InputError("from_plan_id", f"plan {clip(req.from_plan_id)} ends a chain of "
                                         f"{len(source.history) + 1} re-planned "
                                         f"trajectories, at most {MAX_CHAIN} in one move: "
                                         f"re-plan from the measured state instead")
    whole = sum(p.until for p in source.history) + float(req.from_time) + duration
    rate = plant.rest_rate(pvals)
    if whole > MAX_DURATION or rate * (whole + sc.residual_window) > MAX_RATE_TIME:
        raise InputError("from_plan_id", f"the whole move (the re-plans of plan "
                                         f"{clip(req.from_plan_id)} back to its first "
                                         f"start) would last {whole:g} s, more than can be "
                                         f"re-simulated (at most {MAX_DURATION:g} s and "
                                         f"{MAX_RATE_TIME:g} / rate): re-plan from the "
                                         f"measured state instead")


def _check_replan(req: MotionRequest, method, ranges):
    """A re-plan is the planner's (with or without shortest): no shaper, no range plan."""
    which = "from_plan_id" if req.from_plan_id else "start_state_names"
    if ranges:
        raise InputError(which, "a range re-plan is not served: the planner node solves "
                                "range plans in a worker process, which does not hold "
                                "the plans it answered; plan it with the CLI (plan --from "
                                "FILE --at T_S --robust-range ...), or leave "
                                "range_parameters empty")
    if method is not None:
        raise InputError("method", "a shaper assumes a start at rest: a re-plan from a "
                                   "moving state is the planner's (leave method empty)")


def _parameters(req: MotionRequest, sc: Scenario, plant: Plant, source=None) -> dict:
    """The scenario's parameter values with the request's named ones; a re-plan from a
    plan (``source``) takes its resolved values and refuses others."""
    names, values = list(req.parameter_names), list(req.parameter_values)
    if len(names) != len(values):
        raise InputError("parameter_values", f"{len(names)} parameter_names but "
                                             f"{len(values)} parameter_values")
    if len(set(names)) != len(names):
        raise InputError("parameter_names", f"repeated names in {names}")
    params = dict(sc.parameters if source is None else source.resolved.parameters)
    known = plant.parameter_names
    for n, v in zip(names, values):
        if n not in known:
            raise InputError("parameter_names", f"unknown parameter {n!r} of {plant.name}; "
                                                f"known: {', '.join(known)}")
        v = _finite(f"parameter_values[{n}]", v)
        if source is not None and v != params[n]:
            raise InputError("parameter_values", f"{n} = {v:g}, but the running plan "
                                                 f"{clip(req.from_plan_id)} was planned "
                                                 f"with {n} = {params[n]:g}: a re-plan "
                                                 f"continues its model (the sensitivities "
                                                 f"it carries are of its values)")
        params[n] = v
    return params


def _uncertain(req: MotionRequest, plant: Plant) -> tuple:
    """The uncertain parameters, each a parameter of the plant, none twice."""
    known = plant.parameter_names
    robust = tuple(req.uncertain_parameters)
    for n in robust:
        if n not in known:
            raise InputError("uncertain_parameters", f"unknown parameter {n!r} of "
                                                     f"{plant.name}; known: {', '.join(known)}")
    if len(set(robust)) != len(robust):
        raise InputError("uncertain_parameters", f"repeated names in {list(robust)}")
    return robust


def _move(req: MotionRequest, sc: Scenario, start_state: StartState | None = None):
    """(start, goal): the request's, or the scenario's when both are 0; a re-plan's from
    its start state, to the goal as given."""
    start = _finite("start_position", req.start_position)
    goal = _finite("goal_position", req.goal_position)
    if start_state is not None:
        if start != 0.0:
            raise InputError("start_position", f"a re-plan starts where its start state "
                                               f"is ({start_state.position:.6g}): leave "
                                               f"start_position 0")
        return start_state.position, goal
    if start == 0.0 and goal == 0.0:
        start, goal = sc.start, sc.goal
    if start == goal:
        raise InputError("goal_position", f"equals start_position ({start}): nothing to move")
    return start, goal


def _duration(req: MotionRequest, sc: Scenario, plant: Plant, pvals, uncertain,
              shortest) -> float:
    """The move's duration (the scenario's for ``uncertain`` when 0), at most
    MAX_DURATION and short enough to re-simulate with the residual window (rate x span at
    most MAX_RATE_TIME); 0 asked with ``shortest``."""
    duration = (_finite("duration", req.duration, nonnegative=True)
                or sc.duration_for(uncertain))
    if duration > MAX_DURATION:
        raise InputError("duration", f"must be <= {MAX_DURATION:g} s, got {duration:g}")
    rate, span = plant.rest_rate(pvals), duration + sc.residual_window
    if rate * span > MAX_RATE_TIME:
        raise InputError("duration", f"{span:g} s (with the residual window) of a model whose "
                                     f"fastest mode or lag is {rate:.3g} rad/s: more than "
                                     f"{MAX_RATE_TIME:g} / rate s to re-simulate")
    if shortest and req.duration:
        raise InputError("duration", "must be 0 with shortest: the duration is searched")
    return duration


def _method_and_speed(req: MotionRequest, plant: Plant, pvals, shortest, distance, u_max):
    """(method, speed_max): the shaper asked (None: the planner; acceleration-driven
    plants, not with ``shortest``) and the speed bound (None: none; the planner's), with
    the shortest search's rigid move at most MAX_DURATION."""
    method = parse_method(req.method)
    if method is not None and not acceleration_driven(plant):
        raise InputError("method", f"{plant.name} is torque-driven: the shapers shape an "
                                   f"acceleration profile; use the planner ('')")
    if shortest and method is not None:
        raise InputError("method", "shortest is the planner's: leave method empty")
    speed_max = _finite("max_speed", req.max_speed, nonnegative=True) or None
    least = plant.min_duration(distance, speed_max or math.inf, u_max,
                               pvals) if shortest else 0.0
    if least > MAX_DURATION:  # the shortest search would start beyond the longest move
        raise InputError("max_speed" if speed_max else "max_input",
                         f"the rigid move takes {least:.4g} s, more than {MAX_DURATION:g} s")
    if speed_max is not None and method is not None:
        raise InputError("max_speed", "the speed bound is the planner's: leave method empty")
    return method, speed_max


def _check_range_request(req: MotionRequest, method, shortest, speed_max, beta):
    """A range plan takes no shaper, smoothing or beta (a shortest search and a speed
    bound it does take: ``verified.range_shortest``)."""
    for name, given in (("method", method is not None),
                        ("smooth", bool(req.smooth)), ("beta", beta > 0)):
        if given:
            raise InputError(name, "does not apply to a range plan (range_parameters: "
                                   "the least effort with the residual bounded)")


def _ranges(req: MotionRequest, plant: Plant, robust: tuple):
    """({name: half-width}, tolerance) of a range plan, ({}, 0.0) for another plan;
    InputError naming the field."""
    names, widths = list(req.range_parameters), list(req.range_half_widths)
    tol = _finite("residual_tolerance", req.residual_tolerance, nonnegative=True)
    if not names:
        if widths:
            raise InputError("range_half_widths", f"{len(widths)} half-widths but no "
                                                  f"range_parameters")
        if tol:
            raise InputError("residual_tolerance", "applies to a range plan: give "
                                                   "range_parameters and range_half_widths")
        return {}, 0.0
    if len(names) != len(widths):
        raise InputError("range_half_widths", f"{len(names)} range_parameters but "
                                              f"{len(widths)} range_half_widths")
    if len(set(names)) != len(names):
        raise InputError("range_parameters", f"repeated names in {names}")
    for n in names:
        if n not in plant.parameter_names:
            raise InputError("range_parameters", f"unknown parameter {n!r} of "
                                                 f"{plant.name}; known: "
                                                 f"{', '.join(plant.parameter_names)}")
    if not acceleration_driven(plant):
        raise InputError("range_parameters", f"range plans are for the acceleration-"
                                             f"driven plants (crane, beam), not the "
                                             f"{plant.name}")
    out = {}
    for n, w in zip(names, widths):
        w = _finite(f"range_half_widths[{n}]", w, positive=True)
        if w >= 1:
            raise InputError("range_half_widths", f"{n}: the relative half-width must be "
                                                  f"< 1, got {w:g}")
        out[n] = w
    if tol <= 0:
        raise InputError("residual_tolerance", "a range plan needs a tolerance > 0 (in "
                                               "the sway's unit)")
    if robust:
        raise InputError("uncertain_parameters", "leave empty with range_parameters (the "
                                                 "predictions perturb the range's)")
    return out, tol
