"""``plan(plant, ...)``: a planned, re-simulated and verified move as one ``Plan``.

The keywords are the CLI's options (``robust-traj plan``); the request goes through the
planning service's own path (``service.motion.plan_motion``: the same checks, the same
verification gate and predictions as the ROS service), on one ``Planner`` per process
(its built problem structures reused: repeated calls are warm).  Bad arguments raise
``InputError`` (a ``ValueError``) naming the keyword; a request that cannot be planned
returns a ``Plan`` with ``success`` False, its ``status`` and ``message``, empty samples
and NaN figures.
"""
from __future__ import annotations

import math
import os
import re
import threading
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..errors import InputError, PlanningError, check_number
from ..models.scenarios import builtin_names, load_scenario
from ..planning.planner import Planner
from ..service.gate import Gate
from ..service.limits import MAX_POINTS
from ..service.motion import MotionPlan, plan_motion
from ..service.request import MotionRequest
from ..shaping.shaped_plan import ShapedPlan
from ..status import INVALID_REQUEST, SUCCESS, Status
from ..trajectory.sampling import acceleration_driven, reference_start
from .replan import load_plan  # noqa: F401 (robust_traj.load_plan)

# the service's field names as this module's keywords
_KEYWORD = {"parameter_names": "params", "parameter_values": "params",
            "uncertain_parameters": "robust", "start_position": "start",
            "goal_position": "goal", "duration": "tf", "max_input": "u_max",
            "max_speed": "speed_max", "sway_measure": "sway",
            "range_parameters": "robust_range", "range_half_widths": "robust_range",
            "residual_tolerance": "residual_tol"}
_LOCK = threading.Lock()
_STATE = {}  # pid -> (Planner, {name: Scenario}) of this process


def keyword_of(name: str) -> str:
    """The keyword of ``plan`` that the service's field ``name`` is (``"max_input"`` ->
    ``"u_max"``, ``"parameter_values[L1]"`` -> ``"params[L1]"``)."""
    base, bracket, rest = name.partition("[")
    return _KEYWORD.get(base, base) + bracket + rest


def in_keywords(text: str) -> str:
    """``text`` (a service message) with the service's field names as ``plan``'s
    keywords."""
    text = text.replace("range_parameters and range_half_widths", "robust_range")
    names = "|".join(n for n in _KEYWORD if "_" in n)  # not the word "duration"
    return re.sub(rf"\b({names})\b", lambda m: _KEYWORD[m.group(1)], text)


def shared_planner():
    """(Planner, built-in scenarios) of this process, made on first use (thread-safe;
    a forked child makes its own)."""
    with _LOCK:
        state = _STATE.get(os.getpid())
        if state is None:
            _STATE.clear()
            state = _STATE[os.getpid()] = (
                Planner(), {n: load_scenario(n) for n in builtin_names()})
        return state


@dataclass(frozen=True, eq=False)
class Samples:
    """The sampled reference trajectory (what the ROS service's JointTrajectory carries):
    times ``t`` (s), the actuated coordinate's ``position``, ``velocity`` and
    ``acceleration``, and the ``reference`` input (the acceleration reference of the
    crane and beam, equal to ``acceleration``; the joint's torque).  Empty arrays when
    the plan failed."""

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    reference: np.ndarray

    def __len__(self) -> int:
        return len(self.t)


_EMPTY = Samples(*(np.empty(0) for _ in range(5)))


@dataclass(frozen=True, eq=False)
class Plan:
    """The outcome of ``plan``.  ``status`` is a ``robust_traj.status.Status`` (a str:
    "SUCCESS", "INVALID_REQUEST", "INFEASIBLE", "NOT_CONVERGED", "NOT_VERIFIED",
    "TIME_LIMIT"); ``success`` is ``status == SUCCESS``.  Figures of a failed plan are
    NaN and its ``samples`` empty.

    ``effort`` = int v^2 / 2 dt, ``cost`` the planner's objective, ``duration`` (s; the
    one found for a shortest move); ``peak``, ``rms`` and ``residual`` the sway ``sway``
    (in ``sway_unit``) re-simulated on the planning model, during the move and over the
    ``residual_window`` after it; ``perturbed`` {label: residual} with each uncertain
    parameter at 0.8 and 1.2 times its value (a range plan: at its range's ends);
    ``worst_residual`` the largest of those and ``residual``; ``range_worst_residual``
    a range plan's worst over a fine grid of its range; ``redundant`` the uncertain
    parameters dropped because the others imply their end conditions.  For experts:
    ``motion`` (the service's ``MotionPlan``), ``result`` (the planner's ``PlanResult``
    or a shaper's ``ShapedPlan``) and ``request`` (the ``MotionRequest`` sent)."""

    success: bool
    status: Status
    message: str
    plant: str
    robust: tuple
    duration: float
    effort: float
    cost: float
    solve_time: float
    samples: Samples
    peak: float
    rms: float
    residual: float
    perturbed: dict
    worst_residual: float
    range_worst_residual: float
    sway: str
    sway_unit: str
    residual_window: float
    redundant: tuple
    position_unit: str
    input_unit: str
    request: MotionRequest = field(repr=False)
    motion: MotionPlan = field(repr=False)

    @property
    def result(self):
        """The planner's ``PlanResult`` (or the shaper's ``ShapedPlan``); None if failed."""
        return self.motion.plan if self.success else None

    @cached_property
    def _functions(self):
        """(position, velocity, acceleration, reference) as functions of t."""
        motion, plant = self.motion, self.motion.resolved.plant
        plan, start = motion.plan, motion.resolved.start
        if isinstance(plan, ShapedPlan):
            ref = plan.reference
            return (lambda t: start + ref.position(t), ref.velocity, ref.accel, ref.accel)
        v = plan.v_poly
        if acceleration_driven(plant):  # as trajectory.sampling.sample_plan
            w, p = v.antiderivative(1), v.antiderivative(2)
            p0, w0 = reference_start(plant, plan)  # arrays of one per joint for several
            line = (lambda t: p0 + w0 * t) if np.ndim(p0) == 0 else \
                (lambda t: p0 + w0 * np.asarray(t)[..., None])
            return (lambda t: line(t) + p(t), lambda t: w0 + w(t), v, v)
        pvals, x = plant.parameter_vector(plan.parameters), plan.state_spline
        ip, iv = plant.position_index, plant.velocity_index

        def acc(t):
            xs, us = x(t).reshape(-1, plant.n_states), v(t).reshape(-1)
            out = [plant.rhs_numeric(xi, ui, pvals)[iv] for xi, ui in zip(xs, us)]
            return np.reshape(out, np.shape(t))
        return (lambda t: x(t)[..., ip], lambda t: x(t)[..., iv], acc, v)

    def save(self, path) -> None:
        """Write the plan to ``path`` (a JSON plan file, ``planning.plan_file``): a later
        ``load_plan(path)`` gives it back bit-identical, to re-plan from
        (``plan(..., from_plan=..., at=T_S)``).  InputError for a failed plan or a
        shaped baseline."""
        from ..planning.plan_file import save_plan
        if not self.success:
            raise InputError("plan", f"a failed plan ({self.status}) is not saved")
        save_plan(self.result, path)

    def at_time(self, t):
        """The plan at time(s) ``t`` in [0, duration] (s; a number or an array): a
        ``Samples`` of ``t``, position, velocity, acceleration and reference there (of
        t's shape; numbers for a number), evaluated on the plan itself (the polynomials
        the samples are taken from), not interpolated between samples.  InputError for
        a ``t`` outside [0, duration] (a rest-to-rest plan says nothing beyond its move);
        PlanningError when the plan failed."""
        if not self.success:
            raise PlanningError(f"no plan ({self.status}): {self.message}")
        try:
            tt = np.asarray(t, dtype=float)
        except (TypeError, ValueError):
            raise InputError("t", f"must be a number or an array of numbers, got "
                                  f"{t!r}") from None
        slack = 1e-12 * max(1.0, self.duration)
        if not np.all(np.isfinite(tt)) or np.any(tt < -slack) or \
                np.any(tt > self.duration + slack):
            raise InputError("t", f"must be within [0, {self.duration:g}] s (the plan's "
                                  f"duration), got {t!r}")
        tt = np.clip(tt, 0.0, self.duration)
        joints = self.samples.position.shape[1:]  # () or (k,) for k joints
        values = [np.asarray(f(tt), float).reshape(tt.shape + joints)
                  for f in self._functions]
        if tt.ndim == 0 and not joints:
            return Samples(float(tt), *(float(v) for v in values))
        return Samples(tt if tt.ndim else float(tt), *values)


def _names(keyword: str, value) -> list:
    """A list or tuple of parameter names, checked."""
    if isinstance(value, str) or not isinstance(value, (list, tuple)) or \
            not all(isinstance(n, str) for n in value):
        raise InputError(keyword, f"must be a list of parameter names (e.g. ['L1']), got "
                                  f"{value!r}")
    return list(value)


def _mapping(keyword: str, value) -> dict:
    """{name: number}, checked."""
    if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
        raise InputError(keyword, f"must be a mapping of parameter names to numbers "
                                  f"(e.g. {{'L1': 0.2}}), got {value!r}")
    return {k: check_number(f"{keyword}[{k}]", v) for k, v in value.items()}


def _flag(keyword: str, value) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(keyword, f"must be True or False, got {value!r}")
    return bool(value)


def _positive(keyword: str, value) -> float:
    """0.0 (the scenario's value) for None, else a number > 0."""
    return 0.0 if value is None else check_number(keyword, value, positive=True)


def _text(keyword: str, value) -> str:
    if value is not None and not isinstance(value, str):
        raise InputError(keyword, f"must be a string, got {value!r}")
    return value or ""


def _scenarios(plant, builtin: dict):
    """(scenarios, name) for ``plant``: a built-in name or a scenario YAML path."""
    if not isinstance(plant, (str, os.PathLike)):
        raise InputError("plant", f"must be a scenario name or a YAML path, got {plant!r}")
    if str(plant) in builtin:
        return builtin, str(plant)
    if str(plant).endswith((".yaml", ".yml")) and os.path.isfile(plant):
        sc = load_scenario(str(plant))
        return {**builtin, sc.name: sc}, sc.name
    raise InputError("plant", f"unknown plant {str(plant)!r}; built-in: "
                              f"{', '.join(sorted(builtin))}, or a scenario .yaml path")


def request_of(plant, robust=None, nominal=False, tf=None, start=None, goal=None,
               beta=None, gamma=None, u_max=None, speed_max=None, smooth=False,
               shortest=False, robust_range=None, residual_tol=None, params=None,
               method=None, sway=None, sample_period=None, scenarios=None):
    """(MotionRequest, scenarios) of ``plan``'s arguments, the scenario's defaults filled
    in as the CLI fills them; InputError naming the keyword."""
    scenarios, name = _scenarios(plant, scenarios if scenarios is not None
                                 else shared_planner()[1])
    sc = scenarios[name]
    nominal = _flag("nominal", nominal)
    ranges = {} if robust_range is None else _mapping("robust_range", robust_range)
    if _flag("shortest", shortest) and tf is not None:
        raise InputError("tf", "leave out tf with shortest=True: the duration is searched")
    if robust is not None and nominal:
        raise InputError("nominal", "plans without robustness: leave out robust")
    if robust is None:
        robust = [] if nominal or ranges else list(sc.robust)
    robust = _names("robust", robust)
    several = isinstance(sc.start, tuple)  # several actuated joints (the hoist)
    if not several:
        start = sc.start if start is None else check_number("start", start)
        goal = sc.goal if goal is None else check_number("goal", goal)
        if start == goal:
            raise InputError("goal", f"equals start ({start:g}): nothing to move")
    fields = dict(
        parameter_names=list(params or {}),
        parameter_values=list(_mapping("params", params or {}).values()),
        uncertain_parameters=robust, duration=_positive("tf", tf),
        beta=sc.beta if beta is None else check_number("beta", beta, nonnegative=True),
        gamma=_positive("gamma", gamma),
        sample_period=_positive("sample_period", sample_period),
        smooth=_flag("smooth", smooth) or bool(sc.smooth),
        sway_measure=_text("sway", sway), method=_text("method", method),
        shortest=_flag("shortest", shortest), range_parameters=list(ranges),
        range_half_widths=list(ranges.values()),
        residual_tolerance=_positive("residual_tol", residual_tol),
        max_speed=_positive("speed_max", speed_max))
    if several:  # one value each
        return _request_of_joints(sc, name, scenarios, start, goal, u_max, fields)
    u_max = sc.u_max if u_max is None else u_max
    req = MotionRequest(plant=name, start_position=start, goal_position=goal,
                        max_input=_positive("u_max", u_max), **fields)
    return req, scenarios


def _joint_values(keyword, value, n, positive=False):
    """One number per joint (a list of ``n``), InputError naming ``keyword``."""
    values = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value]
    if len(values) != n:
        raise InputError(keyword, f"takes one value per joint ({n}), got {len(values)}")
    return [check_number(f"{keyword}[{k}]", x, positive=positive)
            for k, x in enumerate(values)]


def _request_of_joints(sc, name, scenarios, start, goal, u_max, fields):
    """``request_of`` for a scenario of several actuated joints: ``start``, ``goal`` and
    ``u_max`` one value per joint (``u_max`` a number: the same for every input)."""
    n = len(sc.start)
    start = list(sc.start) if start is None else _joint_values("start", start, n)
    goal = list(sc.goal) if goal is None else _joint_values("goal", goal, n)
    if start == goal:
        raise InputError("goal", f"equals start ({start}): nothing to move")
    bounds = [] if u_max is None else _joint_values(
        "u_max", u_max if isinstance(u_max, (list, tuple, np.ndarray)) else [u_max] * n, n,
        positive=True)
    req = MotionRequest(plant=name, start_positions=start, goal_positions=goal,
                        max_inputs=bounds, **fields)
    return req, scenarios


def plan(plant, *, robust=None, nominal=False, tf=None, start=None, goal=None, beta=None,
         gamma=None, u_max=None, speed_max=None, smooth=False, shortest=False,
         robust_range=None, residual_tol=None, params=None, method=None, sway=None,
         sample_period=None, tol=1e-6, time_limit=60.0, gate=None, max_points=MAX_POINTS,
         from_plan=None, at=None, start_state=None) -> Plan:
    """A rest-to-rest move of ``plant`` (``"crane"``, ``"beam"``, ``"joint"`` or a
    scenario YAML path) planned, sampled every ``sample_period`` s, re-simulated and
    verified: a ``Plan`` (docs/library.md).  None takes the scenario's value: ``robust``
    (its uncertain parameters; ``[]`` or ``nominal=True`` for none), ``tf`` (s),
    ``start``, ``goal``, ``beta``, ``gamma``, ``u_max`` (bound on |v|), ``sway``.
    ``shortest``: the shortest duration within ``u_max`` (and ``speed_max``);
    ``robust_range={"L1": 0.2}`` with ``residual_tol``: the residual at most the
    tolerance for every L1 in nominal x (1 +- 0.2), at the least effort; ``method``: a
    shaper baseline ("zvd", "ei/poly5", ...); ``params``: {name: value} overrides.
    ``tol`` the collocation tolerance, ``time_limit`` (s) per solve (a shortest search's
    or a range plan's whole), ``gate`` the verification
    ``service.gate.Gate``.  InputError (a ValueError) naming the keyword for a bad
    argument; a move no plan meets is a failed Plan (status INFEASIBLE), not an error.

    Re-planning: ``from_plan`` (a ``Plan`` or ``load_plan``'s result) with ``at`` (s in
    it) starts where that plan is at ``at``, its parameters the defaults;
    ``start_state={name: value}`` (every state of the plant) from a measured state
    (``api.replan``)."""
    planner, builtin = shared_planner()
    if from_plan is not None or start_state is not None or at is not None:
        return _replan(planner, builtin, plant, dict(
            robust=robust, nominal=nominal, tf=tf, start=start, goal=goal, beta=beta,
            gamma=gamma, u_max=u_max, speed_max=speed_max, smooth=smooth,
            shortest=shortest, robust_range=robust_range, residual_tol=residual_tol,
            params=params, method=method, sway=sway, sample_period=sample_period),
            from_plan, at, start_state, tol, time_limit)
    req, scenarios = request_of(plant, robust, nominal, tf, start, goal, beta, gamma, u_max,
                                speed_max, smooth, shortest, robust_range, residual_tol,
                                params, method, sway, sample_period, builtin)
    tol = check_number("tol", tol, positive=True)
    time_limit = check_number("time_limit", time_limit, positive=True)
    if gate is not None and not isinstance(gate, Gate):
        raise InputError("gate", f"must be a robust_traj.service.gate.Gate, got {gate!r}")
    out = plan_motion(planner, req, scenarios, tol=tol, time_limit=time_limit,
                      gate=gate or Gate(), max_points=max_points)
    return plan_of(out, req, scenarios[req.plant])


def _replan(planner, builtin, plant, kw, from_plan, at, start_state, tol, time_limit):
    """``plan``'s re-plan (``api.replan``)."""
    from .replan import refuse_other_kinds, replan_motion, start_of
    refuse_other_kinds(kw)
    if from_plan is None and start_state is None:
        raise InputError("at", "at is the time in from_plan: give from_plan")
    scenarios, name = _scenarios(plant, builtin)
    st, source = start_of(scenarios[name].plant(), from_plan, at, start_state)
    if source is not None:
        kw["params"] = {**source.parameters, **_mapping("params", kw["params"] or {})}
    kw["start"] = st.position
    req, scenarios = request_of(plant, scenarios=builtin, **kw)
    tol = check_number("tol", tol, positive=True)
    time_limit = check_number("time_limit", time_limit, positive=True)
    out = replan_motion(planner, req, scenarios, st, source, tol, time_limit)
    return plan_of(out, req, scenarios[req.plant])


def plan_of(out: MotionPlan, req: MotionRequest, scenario) -> Plan:
    """The ``Plan`` of the service's answer ``out`` to ``req``; InputError, named by
    ``plan``'s keyword, when the request was invalid."""
    status = Status(str(out.status))
    message = out.message
    if out.field:  # "bad request: FIELD: why" (INVALID_REQUEST, INFEASIBLE)
        keyword = keyword_of(out.field)
        why = in_keywords(message.split(f"{out.field}: ", 1)[-1])
        if status == INVALID_REQUEST:
            raise InputError(keyword, why)
        message = f"{keyword}: {why}"
    plant = out.resolved.plant if out.resolved is not None else scenario.plant()
    nan = math.nan
    common = dict(plant=scenario.name, request=req, motion=out,
                  position_unit=plant.position_unit, input_unit=plant.input_unit)
    if not out.success:
        return Plan(False, status, in_keywords(message), robust=tuple(req.uncertain_parameters),
                    duration=nan, effort=nan, cost=nan, solve_time=float(out.solve_time),
                    samples=_EMPTY, peak=nan, rms=nan, residual=nan, perturbed={},
                    worst_residual=nan, range_worst_residual=nan, sway="", sway_unit="",
                    residual_window=nan, redundant=(), **common)
    r, s = out.resolved, out.samples
    reference = s.accelerations if s.effort is None else s.effort
    samples = Samples(*(np.asarray(a, float) for a in (s.t, s.positions, s.velocities,
                                                       s.accelerations, reference)))
    return Plan(True, SUCCESS, message, robust=tuple(r.robust), duration=float(r.duration),
                effort=float(out.plan.effort), cost=float(out.plan.cost),
                solve_time=float(out.solve_time), samples=samples,
                peak=float(out.predicted_peak), rms=float(out.predicted_rms),
                residual=float(out.predicted_residual), perturbed=dict(out.perturbed),
                worst_residual=float(out.predicted_worst_residual),
                range_worst_residual=float(out.range_worst_residual), sway=r.sway,
                sway_unit=r.plant.sways[r.sway].unit,
                residual_window=float(out.residual_window),
                redundant=tuple(out.redundant), **common)
