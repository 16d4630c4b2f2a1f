"""A request for a plant of several inputs (``plant.n_inputs`` > 1, the hoist: cart and
hoist): one start and goal per joint (``start_positions``, ``goal_positions``), one
bound per input (``max_inputs``), and the fields such a plant cannot take yet.

Conventions, as for one input: both lists empty and both scalars 0 take the scenario's
move; a non-zero ``start_position`` or ``goal_position`` is refused (it cannot say which
joint).  ``max_inputs`` empty takes ``max_input`` for every input (0: none); given, one
bound per input, each > 0.  Refused by name: a range plan
(``range_parameters``, ``range_half_widths``, ``residual_tolerance``), a shaper
(``method``), a re-plan (``from_plan_id``, ``from_time``, ``start_state_names``,
``start_state_values``), ``max_speed`` and ``smooth``.  A single-input plant refuses the
lists (its scalar fields say it all).
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError, check_number
from ..models.base import Plant
from ..models.scenarios import Scenario

_LISTS = ("start_positions", "goal_positions", "max_inputs")


def several(plant: Plant) -> bool:
    """True for a plant of several inputs."""
    return int(getattr(plant, "n_inputs", 1)) > 1


def check_single_input(req, plant: Plant):
    """InputError when a single-input plant's request gives the lists of several."""
    for name in _LISTS:
        if list(getattr(req, name)):
            scalar = "max_input" if name == "max_inputs" else name[:-1]
            raise InputError(name, f"the {plant.name} has one input: leave {name} empty "
                                   f"and give {scalar}")


def check_unsupported(req, plant: Plant):
    """InputError naming the first field a plant of several inputs cannot take yet."""
    method = str(req.method).strip().lower()
    for name, given in (
            ("range_parameters", bool(list(req.range_parameters))),
            ("range_half_widths", bool(list(req.range_half_widths))),
            ("residual_tolerance", req.residual_tolerance != 0.0),
            ("method", method not in ("", "tpbvp")),
            ("from_plan_id", bool(str(req.from_plan_id))),
            ("from_time", req.from_time != 0.0),
            ("start_state_names", bool(list(req.start_state_names))),
            ("start_state_values", bool(list(req.start_state_values))),
            ("max_speed", req.max_speed != 0.0),
            ("smooth", bool(req.smooth))):
        if given:
            raise InputError(name, f"the {plant.name} has {plant.n_inputs} inputs: "
                                   f"{name} is served for single-input plants only")


def _joint_values(plant: Plant, name: str, values) -> np.ndarray:
    values = list(values)
    joints = plant.joint_names
    if len(values) != len(joints):
        raise InputError(name, f"the {plant.name} needs {len(joints)} values, one per joint "
                               f"({', '.join(joints)}), got {len(values)}")
    return np.array([check_number(f"{name}[{j}]", v) for j, v in zip(joints, values)])


def move(req, sc: Scenario, plant: Plant) -> tuple:
    """(start, goal) of a plant of several inputs, arrays of one value per joint."""
    for name in ("start_position", "goal_position"):
        if check_number(name, getattr(req, name)) != 0.0:
            raise InputError(name, f"the {plant.name} has {len(plant.joint_names)} joints "
                                   f"({', '.join(plant.joint_names)}): give {name}s, one "
                                   f"value per joint (0 with {name}s empty: the "
                                   f"scenario's move)")
    starts, goals = list(req.start_positions), list(req.goal_positions)
    if not starts and not goals:
        return np.array(sc.start, float), np.array(sc.goal, float)
    if not starts or not goals:
        missing = "start_positions" if not starts else "goal_positions"
        raise InputError(missing, "give both start_positions and goal_positions (both "
                                  "empty: the scenario's move)")
    start = _joint_values(plant, "start_positions", starts)
    goal = _joint_values(plant, "goal_positions", goals)
    if np.array_equal(start, goal):
        raise InputError("goal_positions", f"equals start_positions "
                                           f"({[float(v) for v in start]}): "
                                           f"nothing to move")
    return start, goal


def bounds(req, plant: Plant):
    """The bound per input (an array), or None for none."""
    given = list(req.max_inputs)
    scalar = check_number("max_input", req.max_input, nonnegative=True)
    if not given:
        return None if scalar == 0.0 else np.full(plant.n_inputs, scalar)
    if scalar != 0.0:
        raise InputError("max_input", "give max_input or max_inputs, not both")
    names = plant.joint_names
    if len(given) != plant.n_inputs:
        raise InputError("max_inputs", f"the {plant.name} has {plant.n_inputs} inputs "
                                       f"({', '.join(names)}): give one bound each, got "
                                       f"{len(given)}")
    return np.array([check_number(f"max_inputs[{j}]", v, positive=True)
                     for j, v in zip(names, given)])


def as_lists(plant: Plant, start, goal, u_max) -> dict:
    """The resolved move's fields of a request (for the Plan message): the lists for a
    plant of several inputs (the scalars 0), empty lists for one input."""
    if not several(plant):
        return {name: [] for name in _LISTS}
    return {"start_positions": [float(v) for v in np.atleast_1d(start)],
            "goal_positions": [float(v) for v in np.atleast_1d(goal)],
            "max_inputs": [] if u_max is None else [float(v) for v in np.atleast_1d(u_max)]}
