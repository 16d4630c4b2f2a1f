"""A motion request as the planning service takes it, resolved against a scenario, planned,
sampled and verified: the ROS-free body of the planner node.

Conventions of the service (``PlanMotion.srv``): ``duration``, ``sample_period`` and
``gamma`` equal to 0 take the scenario's values; ``max_input = 0`` is unbounded;
``start_position = goal_position = 0`` takes the scenario's move; ``beta`` is used as given.
Every returned plan is re-simulated through the nonlinear model before it is returned,
as the plant node would execute its sampled trajectory: on the planning model (transient
peak and RMS, residual peak over the scenario's residual window) and with each uncertain
parameter at ``1 - PERTURBATION`` and ``1 + PERTURBATION`` times its value (the worst
residual).

``method``: ``""`` or ``"tpbvp"`` is the planner (robust to ``uncertain_parameters``,
nominal when empty); a shaper, e.g. ``"zvd"`` or ``"nzv/harmonic"``, returns that
input-shaped baseline instead (``baselines.shaped_plan``; acceleration-driven plants),
verified the same way, so both can be executed and compared on the plant;
``uncertain_parameters`` then only choose the perturbed predictions, and beta, gamma and
smooth do not apply.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..baselines.shaped_plan import ShapedPlan, method_name, parse_method, shaped_plan
from ..errors import InputError, check_number as _finite
from ..evaluation.trajectory import TrajectorySamples, acceleration_driven, sample_plan
from ..evaluation.plant_simulator import execute
from ..models.base import Plant
from ..scenarios import Scenario
from .planner import Planner
from .result import PlanResult

PERTURBATION = 0.2  # the +-20 % of predicted_worst_residual_sway
# the planner's argument names as the request calls them
_REQUEST_FIELD = {"u_max": "max_input", "start": "start_position", "goal": "goal_position"}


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

    def as_request(self) -> MotionRequest:
        """The resolved values in the request's own form (for the Plan message)."""
        return MotionRequest(
            plant=self.scenario.name, parameter_names=list(self.parameters),
            parameter_values=[float(v) for v in self.parameters.values()],
            uncertain_parameters=list(self.robust), start_position=self.start,
            goal_position=self.goal, duration=self.duration, beta=self.beta,
            gamma=self.gamma, max_input=self.u_max or 0.0, sample_period=self.sample_period,
            smooth=self.smooth, sway_measure=self.sway, method=method_name(self.method))


@dataclass
class MotionPlan:
    """The answer to a request: the plan, its samples and the re-simulated predictions.
    ``success`` False means no samples and a message that says why."""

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

    @property
    def predicted_worst_residual(self) -> float:
        values = [self.predicted_residual] + list(self.perturbed.values())
        return float(max(values)) if self.success else math.nan


def resolve_request(req: MotionRequest, scenarios: dict) -> ResolvedRequest:
    """Check ``req`` and fill its defaults from ``scenarios[req.plant]``; InputError names
    the offending field."""
    if req.plant not in scenarios:
        raise InputError("plant", f"unknown plant {req.plant!r}; available: "
                                  f"{', '.join(sorted(scenarios))}")
    sc = scenarios[req.plant]
    plant = sc.plant()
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
    plant.parameter_vector(params)  # checks each value's range (e.g. lengths > 0)
    robust = tuple(req.uncertain_parameters)
    for n in robust:
        if n not in known:
            raise InputError("uncertain_parameters", f"unknown parameter {n!r} of "
                                                     f"{plant.name}; known: {', '.join(known)}")
    if len(set(robust)) != len(robust):
        raise InputError("uncertain_parameters", f"repeated names in {list(robust)}")
    start = _finite("start_position", req.start_position)
    goal = _finite("goal_position", req.goal_position)
    if start == 0.0 and goal == 0.0:
        start, goal = sc.start, sc.goal
    if start == goal:
        raise InputError("goal_position", f"equals start_position ({start}): nothing to move")
    duration = _finite("duration", req.duration, nonnegative=True) or sc.duration_for(robust)
    beta = _finite("beta", req.beta, nonnegative=True)
    gamma = _finite("gamma", req.gamma, nonnegative=True) or sc.gamma
    u_max = _finite("max_input", req.max_input, nonnegative=True) or None
    dt = (_finite("sample_period", req.sample_period, nonnegative=True)
          or sc.trajectory_sample_period)
    if dt > duration / 2:
        raise InputError("sample_period", f"{dt} s leaves fewer than 2 intervals in the "
                                          f"{duration} s move")
    if duration / dt > 1e6:
        raise InputError("sample_period", f"{dt} s gives more than 1e6 points")
    sway = req.sway_measure or plant.cost_sway
    if sway not in plant.sways:
        raise InputError("sway_measure", f"unknown sway measure {sway!r} of {plant.name}; "
                                         f"known: {', '.join(plant.sways)}")
    method = parse_method(req.method)
    if method is not None and not acceleration_driven(plant):
        raise InputError("method", f"{plant.name} is torque-driven: the shapers shape an "
                                   f"acceleration profile; use the planner ('')")
    return ResolvedRequest(sc, plant, params, robust, start, goal, duration, beta, gamma,
                           u_max, dt, bool(req.smooth), sway, method)


@dataclass(frozen=True)
class Gate:
    """What a plan must show, re-simulated on its planning model, before it is returned
    (the planner node's parameters of the same names): at the end of the residual window
    the actuated coordinate is at the goal, ``|p - goal| <= goal_tolerance`` (m or rad),
    and at rest, ``|p'| <= rest_tolerance`` (m/s or rad/s); the nominal residual peak is
    at most ``residual_tolerance`` times the transient peak for a plan,
    ``shaped_residual_tolerance`` times for a shaped baseline (an EI shaper leaves 5 % of
    the unshaped residual by design).  Measured on the scenarios' default requests:
    end errors below 1e-9, residual ratios below 2e-6 for plans (1.4e-3 for the crane
    with points every 0.1 s) and up to 0.40 for the shapers (EI)."""

    goal_tolerance: float = 1e-4
    rest_tolerance: float = 1e-4
    residual_tolerance: float = 0.01
    shaped_residual_tolerance: float = 0.5

    def refusal(self, plant: Plant, goal: float, end_state, peak: float,
                residual: float, unit: str, shaped: bool = False) -> str:
        """Why the re-simulated plan fails the gate, or "" when it passes."""
        x = np.asarray(end_state, float)
        p, w = x[plant.position_index], x[plant.velocity_index]
        if not (np.all(np.isfinite(x)) and math.isfinite(peak) and math.isfinite(residual)):
            return "non-finite values in its re-simulation"
        if abs(p - goal) > self.goal_tolerance:
            return (f"re-simulated, it ends at {p:.6g}, {p - goal:+.4g} from the goal "
                    f"{goal:g} (goal_tolerance {self.goal_tolerance:g})")
        if abs(w) > self.rest_tolerance:
            return (f"re-simulated, it ends moving at {w:.4g} per s (rest_tolerance "
                    f"{self.rest_tolerance:g})")
        limit, name = ((self.shaped_residual_tolerance, "shaped_residual_tolerance")
                       if shaped else (self.residual_tolerance, "residual_tolerance"))
        if residual > limit * peak:
            return (f"re-simulated on its own model, it leaves a residual sway of "
                    f"{residual:.4g} {unit}, {residual / peak:.3g} of its transient peak "
                    f"{peak:.4g} {unit} ({name} {limit:g})")
        return ""


def predict(plant: Plant, parameters: dict, start: float, samples: TrajectorySamples,
            sway: str, window: float, perturb=(), perturbation: float = PERTURBATION) -> dict:
    """Figures of executing the sampled plan, re-simulated through the nonlinear model
    with the actuator lag as the plant node does (``plant_simulator.execute``: the quintic
    rebuild of the points, compiled RK4 steps; it agrees with solve_ivp at rtol 1e-10 to
    about 1e-6 of the sway): on the planning model (``parameters``; ``end_state`` at the
    end of the residual window), and with each parameter named in ``perturb`` scaled by
    1 -+ ``perturbation`` (labels like ``"L1*1.2"``)."""
    pvals = plant.parameter_vector(parameters)
    run = execute(plant, pvals, samples, window, start)
    nominal = run.figures[sway]
    perturbed = {}
    for name in perturb:
        for factor in (1.0 - perturbation, 1.0 + perturbation):
            changed = dict(parameters)
            changed[name] *= factor
            figures = execute(plant, plant.parameter_vector(changed), samples, window,
                              start).figures
            perturbed[f"{name}*{factor:g}"] = figures[sway].residual_peak
    return {"peak": nominal.transient_peak, "rms": nominal.transient_rms,
            "residual": nominal.residual_peak, "perturbed": perturbed,
            "end_state": run.end_state}


def plan_motion(planner: Planner, req: MotionRequest, scenarios: dict,
                tol: float = 1e-6, time_limit: float = 60.0, gate: Gate = Gate()) -> MotionPlan:
    """Resolve, plan, sample and verify ``req``.  Bad input, failed solves and plans that
    fail the ``gate`` when re-simulated give ``success=False`` with a message naming the
    problem, never samples.  The perturbed predictions are those of the uncertain
    parameters, or of the scenario's for a nominal plan (what it would leave)."""
    t0 = time.perf_counter()
    try:
        r = resolve_request(req, scenarios)
        if r.method is None:
            plan = planner.plan(r.plant, r.parameters, start=r.start, goal=r.goal,
                                duration=r.duration, robust=r.robust, beta=r.beta,
                                gamma=r.gamma, u_max=r.u_max, smooth=r.smooth,
                                cost_form=r.scenario.cost_form, sway=r.sway, tol=tol,
                                time_limit=time_limit)
        else:
            plan = shaped_plan(r.plant, r.parameters, r.start, r.goal, r.duration, r.method,
                               r.robust, r.scenario.sample_period, r.u_max)
    except InputError as exc:
        name = _REQUEST_FIELD.get(exc.field, exc.field)
        return MotionPlan(False, f"bad request: {name}: {exc.message}",
                          solve_time=time.perf_counter() - t0)
    if not plan.success:
        return MotionPlan(False, plan.message, r, solve_time=time.perf_counter() - t0)
    window = r.scenario.residual_window
    samples = sample_plan(r.plant, plan, r.sample_period) if r.method is None else \
        plan.samples(r.sample_period)
    unit = r.plant.sways[r.sway].unit
    if not np.all(np.isfinite(samples.accelerations)):
        return MotionPlan(False, "the plan did not verify: non-finite accelerations", r,
                          solve_time=time.perf_counter() - t0)
    pred = predict(r.plant, plan.parameters, r.start, samples, r.sway, window,
                   r.robust or r.scenario.robust)
    why = gate.refusal(r.plant, r.goal, pred["end_state"], pred["peak"], pred["residual"],
                       unit, shaped=r.method is not None)
    if why:
        return MotionPlan(False, f"the plan did not verify: {why}", r,
                          solve_time=time.perf_counter() - t0)
    out = MotionPlan(True, "", r, plan, samples, pred["peak"], pred["rms"], pred["residual"],
                     pred["perturbed"], window, time.perf_counter() - t0)
    kind = ('robust to ' + ', '.join(r.robust) if r.robust else 'nominal') \
        if r.method is None else f"{r.method[0]}-shaped {r.method[1]}"
    out.message = (f"{r.scenario.name}: {kind}"
                   f" plan of {r.start:g} -> {r.goal:g} in {r.duration:g} s; predicted "
                   f"{r.sway} sway: peak {pred['peak']:.4g} {unit}, residual "
                   f"{pred['residual']:.3g} {unit}, worst residual at +-20 % "
                   f"{out.predicted_worst_residual:.3g} {unit}")
    return out
