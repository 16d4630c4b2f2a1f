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
not apply).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..errors import InputError, check_number as _finite
from ..models.base import Plant
from ..models.scenarios import Scenario
from ..shaping.shaped_plan import method_name, parse_method
from ..trajectory.sampling import acceleration_driven
from .limits import MAX_POINTS, check_points, check_range_validity

MAX_DURATION = 600.0  # s: the longest move (its re-simulations' cost grows with it)
MAX_RATE_TIME = 3e5  # the fastest rate at rest (rad/s) times the simulated time (s)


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


@dataclass
class ResolvedRequest:
    """A request with every default filled in, checked, ready for the planner."""

    scenario: Scenario
    plant: Plant
    parameters: dict
    robust: tuple
    start: float
    goal: float
    duration: float
    beta: float
    gamma: float
    u_max: float | None
    sample_period: float
    smooth: bool
    sway: str
    method: tuple | None = None  # None: the planner; (SHAPER, profile): a shaped baseline
    shortest: bool = False  # search the shortest duration (``duration`` the one found)
    ranges: dict = field(default_factory=dict)  # range plan: {name: relative half-width}
    residual_tolerance: float = 0.0  # of the range plan, in the sway's unit
    speed_max: float | None = None  # bound on the actuated speed (None: none)

    def as_request(self) -> MotionRequest:
        """The resolved values in the request's own form (for the Plan message)."""
        return MotionRequest(
            plant=self.scenario.name, parameter_names=list(self.parameters),
            parameter_values=[float(v) for v in self.parameters.values()],
            uncertain_parameters=list(self.robust), start_position=self.start,
            goal_position=self.goal, duration=self.duration, beta=self.beta,
            gamma=self.gamma, max_input=self.u_max or 0.0, sample_period=self.sample_period,
            smooth=self.smooth, sway_measure=self.sway, method=method_name(self.method),
            shortest=self.shortest, range_parameters=list(self.ranges),
            range_half_widths=[float(v) for v in self.ranges.values()],
            residual_tolerance=self.residual_tolerance, max_speed=self.speed_max or 0.0)


def resolve_request(req: MotionRequest, scenarios: dict,
                    max_points: int = MAX_POINTS) -> ResolvedRequest:
    """Check ``req`` and fill its defaults from ``scenarios[req.plant]``; InputError names
    the offending field.  A plan of more than ``max_points`` trajectory points is refused
    (with ``shortest`` the duration is not known yet: ``service.motion`` checks the one
    found); so is a range plan that ``limits.check_range_validity`` refuses."""
    if req.plant not in scenarios:
        raise InputError("plant", f"unknown plant {req.plant!r}; available: "
                                  f"{', '.join(sorted(scenarios))}")
    sc = scenarios[req.plant]
    plant = sc.plant()
    params = _parameters(req, sc, plant)
    pvals = plant.parameter_vector(params, field="parameter_values[{}]")  # physical ranges
    robust = _uncertain(req, plant)
    start, goal = _move(req, sc)
    ranges, tol = _ranges(req, plant, robust)
    shortest = bool(req.shortest)
    duration = _duration(req, sc, plant, pvals, tuple(ranges) or robust, shortest)
    beta = _finite("beta", req.beta, nonnegative=True)
    gamma = _finite("gamma", req.gamma, nonnegative=True) or sc.gamma
    u_max = _finite("max_input", req.max_input, nonnegative=True) or None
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
    if ranges:
        _check_range_request(req, method, shortest, speed_max, beta)
        check_range_validity(plant, params, ranges, tol, start, goal,
                             plant.sways[sway].unit, duration, u_max)
    return ResolvedRequest(sc, plant, params, robust, start, goal, duration, beta, gamma,
                           u_max, dt, bool(req.smooth), sway, method, shortest, ranges, tol,
                           speed_max)


def _parameters(req: MotionRequest, sc: Scenario, plant: Plant) -> dict:
    """The scenario's parameter values with the request's named ones."""
    names, values = list(req.parameter_names), list(req.parameter_values)
    if len(names) != len(values):
        raise InputError("parameter_values", f"{len(names)} parameter_names but "
                                             f"{len(values)} parameter_values")
    if len(set(names)) != len(names):
        raise InputError("parameter_names", f"repeated names in {names}")
    params = dict(sc.parameters)
    known = plant.parameter_names
    for n, v in zip(names, values):
        if n not in known:
            raise InputError("parameter_names", f"unknown parameter {n!r} of {plant.name}; "
                                                f"known: {', '.join(known)}")
        params[n] = _finite(f"parameter_values[{n}]", v)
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


def _move(req: MotionRequest, sc: Scenario):
    """(start, goal): the request's, or the scenario's when both are 0."""
    start = _finite("start_position", req.start_position)
    goal = _finite("goal_position", req.goal_position)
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
    """A range plan takes no shaper, shortest search, speed bound, smoothing or beta."""
    for name, given in (("method", method is not None), ("shortest", shortest),
                        ("max_speed", speed_max is not None),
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
