"""Scenarios: a plant, its parameters, a move and the planner's defaults, from YAML.

Built-in scenarios live in ``config/scenarios/<name>.yaml``; any file of the same form
can be given by path.  Keys (all checked; unknown keys are errors):

    name, description, model, model_options, parameters,
    move: {start, goal (numbers; for a plant of several inputs, lists of one number per
           actuated coordinate, e.g. the hoist's [cart, cable length]), duration,
           duration_robust (optional), sample_period (optional: the spacing of the points
           the service returns by default, 0.01 s)},
    planner: {robust, beta, gamma, u_max, cost_form, smooth, input_weights (a plant with
              several inputs: the effort weights of the inputs after the first)},
    evaluation: {residual_window, perturbation: {name: factor}, sample_period (the
                 offline evaluation's: shaper impulse times are rounded to it),
                 model_options (optional: the evaluation model's structure, e.g. more
                 beam elements; the planning model's by default)}
"""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ..errors import InputError, check_number
from . import make_plant
from .base import Plant

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "config" / "scenarios"
_KEYS = {"name", "description", "model", "model_options", "parameters", "move", "planner",
         "evaluation", "limits", "joint_limits"}
_MOVE = {"start", "goal", "duration", "duration_robust", "sample_period"}
_PLANNER = {"robust", "beta", "gamma", "u_max", "cost_form", "smooth", "input_weights"}
_EVAL = {"residual_window", "perturbation", "sample_period", "model_options"}
# the machine's limits a plant node checks trajectories against (trajectory.checks.Limits)
_LIMITS = {"position_min", "position_max", "velocity_max", "acceleration_max", "effort_max"}


def scenario_dirs() -> list[Path]:
    """Where built-in scenarios are looked up: the source tree, then the installed share
    of every prefix on AMENT_PREFIX_PATH (a ROS install; what ament_index would find),
    then this Python's prefix (a pip install)."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [SCENARIO_DIR] + [Path(p) / "share" / "robust_traj" / "config" / "scenarios"
                             for p in prefixes + [sys.prefix]]


def builtin_names() -> list[str]:
    names = set()
    for d in scenario_dirs():
        if d.is_dir():
            names |= {p.stem for p in d.glob("*.yaml")}
    return sorted(names)


@dataclass
class Scenario:
    name: str
    description: str
    model: str
    model_options: dict
    parameters: dict
    start: float | tuple  # a tuple of floats, one per input, for a plant of several inputs
    goal: float | tuple
    duration: float
    duration_robust: float | None
    robust: tuple
    beta: float = 0.0
    gamma: float = 500.0
    u_max: float | None = None
    cost_form: str = "squared"
    smooth: bool = False
    residual_window: float = 3.0
    perturbation: dict = field(default_factory=dict)
    sample_period: float = 0.001  # offline evaluation (shaper impulse times)
    trajectory_sample_period: float = 0.01  # the returned trajectory's points
    evaluation_options: dict | None = None
    limits: dict = field(default_factory=dict)  # _LIMITS -> value (none: unlimited)
    # the limits of the joints after the first (a plant of several), by joint name
    joint_limits: dict = field(default_factory=dict)
    input_weights: tuple | None = None  # several inputs: weights of inputs 2.. (None: 1)

    def plant(self) -> Plant:
        return make_plant(self.model, **self.model_options)

    def evaluation_plant(self) -> Plant:
        """The model moves are evaluated on (``evaluation.model_options``; by default the
        planning model)."""
        if self.evaluation_options is None:
            return self.plant()
        return make_plant(self.model, **{**self.model_options, **self.evaluation_options})

    def duration_for(self, robust) -> float:
        """The move time: ``duration_robust`` for a robust plan when the scenario has one."""
        return self.duration_robust if robust and self.duration_robust else self.duration


def _section(data, key, allowed, where):
    sec = data.get(key) or {}
    if not isinstance(sec, dict):
        raise InputError(f"{where}.{key}", "must be a mapping")
    unknown = set(sec) - allowed
    if unknown:
        raise InputError(f"{where}.{key}", f"unknown keys {sorted(unknown)}; "
                                           f"allowed: {sorted(allowed)}")
    return sec


def _number(value, field_name, positive=False, optional=False):
    if value is None and optional:
        return None
    return check_number(field_name, value, positive=positive)


def _position(value, field_name):
    """A move's end: a number, or a list of numbers (a tuple of floats)."""
    if isinstance(value, (list, tuple)):
        return tuple(check_number(f"{field_name}[{i}]", v) for i, v in enumerate(value))
    return check_number(field_name, value)


def _check_positions(sc: Scenario, plant: Plant) -> None:
    """A plant of several inputs takes a list of one number per actuated coordinate for
    ``move.start`` and ``move.goal``, a plant of one a number: else InputError naming the
    field."""
    n = plant.n_inputs
    for key in ("start", "goal"):
        value = getattr(sc, key)
        if n == 1 and isinstance(value, tuple):
            raise InputError(f"move.{key}", f"the {plant.name} model has one actuated "
                                            f"coordinate: a number, got a list {list(value)}")
        if n > 1 and (not isinstance(value, tuple) or len(value) != n):
            raise InputError(f"move.{key}", f"the {plant.name} model has {n} actuated "
                                            f"coordinates: a list of {n} numbers, got {value!r}")


def _joint_limits(value, where) -> dict:
    """``joint_limits``: {joint name: {limit: value}} (the keys of ``limits``)."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise InputError(f"{where}.joint_limits", "must be a mapping of joint names")
    out = {}
    for name, section in value.items():
        sec = _section(value, name, _LIMITS, f"{where}.joint_limits")
        out[str(name)] = {k: _number(v, f"joint_limits.{name}.{k}") for k, v in sec.items()}
    return out


def _weights(value, field_name):
    """``planner.input_weights``: a list of positive numbers, or None."""
    if value is None:
        return None
    if not isinstance(value, (list, tuple)):
        raise InputError(field_name, f"must be a list of numbers, got {value!r}")
    return tuple(_number(w, f"{field_name}[{k}]", positive=True) for k, w in enumerate(value))


def load_scenario(name_or_path: str) -> Scenario:
    """Load a built-in scenario by name, or a scenario file by path."""
    path = Path(name_or_path)
    if not (path.suffix in (".yaml", ".yml") and path.is_file()):
        for d in scenario_dirs():
            if (d / f"{name_or_path}.yaml").is_file():
                path = d / f"{name_or_path}.yaml"
                break
        else:
            raise InputError("scenario", f"unknown scenario {name_or_path!r}; built-in: "
                                         f"{', '.join(builtin_names())}, or a path to a .yaml file")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise InputError("scenario", f"{path} is not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise InputError("scenario", f"{path} must hold a mapping")
    where = path.stem
    unknown = set(data) - _KEYS
    if unknown:
        raise InputError(where, f"unknown keys {sorted(unknown)}; allowed: {sorted(_KEYS)}")
    move = _section(data, "move", _MOVE, where)
    plan = _section(data, "planner", _PLANNER, where)
    ev = _section(data, "evaluation", _EVAL, where)
    limits = _section(data, "limits", _LIMITS, where)
    joint_limits = _joint_limits(data.get("joint_limits"), where)
    options = data.get("model_options") or {}
    params = data.get("parameters") or {}
    if not isinstance(options, dict) or not isinstance(params, dict):
        raise InputError(where, "model_options and parameters must be mappings")
    sc = Scenario(
        name=str(data.get("name", where)), description=str(data.get("description", "")),
        model=str(data.get("model", "")), model_options=dict(options),
        parameters={k: _number(v, f"parameters.{k}") for k, v in params.items()},
        start=_position(move.get("start", 0.0), "move.start"),
        goal=_position(move.get("goal", 0.0), "move.goal"),
        duration=_number(move.get("duration"), "move.duration", positive=True),
        duration_robust=_number(move.get("duration_robust"), "move.duration_robust",
                                positive=True, optional=True),
        trajectory_sample_period=_number(move.get("sample_period", 0.01),
                                         "move.sample_period", positive=True),
        robust=tuple(plan.get("robust") or ()),
        beta=_number(plan.get("beta", 0.0), "planner.beta"),
        gamma=_number(plan.get("gamma", 500.0), "planner.gamma"),
        u_max=_number(plan.get("u_max"), "planner.u_max", positive=True, optional=True),
        cost_form=str(plan.get("cost_form", "squared")),
        smooth=bool(plan.get("smooth", False)),
        residual_window=_number(ev.get("residual_window", 3.0), "evaluation.residual_window",
                                positive=True),
        perturbation={k: _number(v, f"evaluation.perturbation.{k}", positive=True)
                      for k, v in (ev.get("perturbation") or {}).items()},
        sample_period=_number(ev.get("sample_period", 0.001), "evaluation.sample_period",
                              positive=True),
        evaluation_options=ev.get("model_options"),
        limits={k: _number(v, f"limits.{k}") for k, v in limits.items()},
        joint_limits=joint_limits,
        input_weights=_weights(plan.get("input_weights"), "planner.input_weights"),
    )
    if sc.evaluation_options is not None and not isinstance(sc.evaluation_options, dict):
        raise InputError(f"{where}.evaluation.model_options", "must be a mapping")
    plant = sc.plant()  # checks the model name and options
    unknown = set(sc.joint_limits) - set(plant.joint_names[1:])
    if unknown:
        raise InputError(f"{where}.joint_limits", f"unknown joints {sorted(unknown)}: the "
                                                  f"{plant.name}'s joints after the first "
                                                  f"are {list(plant.joint_names[1:])}")
    _check_positions(sc, plant)
    sc.evaluation_plant()
    plant.parameter_vector(sc.parameters, field="parameters.{}")  # names, physical ranges
    for name in list(sc.robust) + list(sc.perturbation):
        plant.parameter(name)
    return sc
