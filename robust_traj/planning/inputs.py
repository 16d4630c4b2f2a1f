"""Requests of plants with several inputs (``plant.n_inputs`` > 1, the hoist): one start
and goal position per actuated coordinate, one bound per input, one effort weight per
input after the first.  A single-input plant keeps plain numbers everywhere.

The rigid bound of input k is that of its coordinate's bang-bang move, 4 |D_k| / tf^2
(``Plant.min_input_bound``, per coordinate): below it no rest-to-rest move of D_k in tf
exists, whatever the other inputs do.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError, check_number


def count(plant) -> int:
    """The plant's number of inputs (1 unless it says otherwise)."""
    return int(getattr(plant, "n_inputs", 1))


def labels(plant) -> list[str]:
    names = getattr(plant, "input_names", None)
    return list(names) if names else [f"input {k + 1}" for k in range(count(plant))]


def positions(plant, field: str, value):
    """``value`` checked: a finite number for a single-input plant; for several inputs
    one finite number per actuated coordinate, as an array (InputError naming
    ``field`` otherwise)."""
    n = count(plant)
    if n == 1:
        return check_number(field, value)
    values = np.atleast_1d(np.asarray(value, dtype=object)).ravel()
    if values.size != n:
        raise InputError(field, f"the {plant.name} needs {n} values, one per actuated "
                                f"coordinate ({', '.join(_coordinates(plant))}), got "
                                f"{values.size}")
    return np.array([check_number(f"{field}[{k}]", x) for k, x in enumerate(values)])


def _coordinates(plant) -> list[str]:
    return [plant.state_names[pi] for pi, _, _ in plant.actuated]


def bounds(plant, u_max):
    """``u_max`` checked: a positive number, or for several inputs one positive number per
    input (a single number: the same bound for every input), as an array."""
    n = count(plant)
    if n == 1:
        return check_number("u_max", u_max, positive=True)
    values = np.atleast_1d(np.asarray(u_max, dtype=object)).ravel()
    if values.size == 1:
        values = np.repeat(values, n)
    if values.size != n:
        raise InputError("u_max", f"the {plant.name} has {n} inputs "
                                  f"({', '.join(labels(plant))}): give one bound or {n}, "
                                  f"got {values.size}")
    return np.array([check_number(f"u_max[{k}]", x, positive=True)
                     for k, x in enumerate(values)])


def weights(plant, input_weights):
    """The effort weights of inputs 2.. (None for a single-input plant; default 1 each),
    each positive: the cost's 1/2 (v_1^2 + w_2 v_2^2 + ...)."""
    n = count(plant)
    if n == 1:
        if input_weights not in (None, (), []):
            raise InputError("input_weights", f"the {plant.name} has one input: its "
                                              "effort has no weights to set")
        return None
    if input_weights is None:
        return np.ones(n - 1)
    values = np.atleast_1d(np.asarray(input_weights, dtype=object)).ravel()
    if values.size != n - 1:
        raise InputError("input_weights", f"the {plant.name} needs {n - 1} weights (of "
                                          f"{', '.join(labels(plant)[1:])}), got "
                                          f"{values.size}")
    return np.array([check_number(f"input_weights[{k}]", x, positive=True)
                     for k, x in enumerate(values)])


def rigid_bounds(start, goal, tf) -> np.ndarray:
    """4 |D_k| / tf^2 of every actuated coordinate k."""
    return 4.0 * np.abs(np.asarray(goal, float) - np.asarray(start, float)) / tf**2


def peaks(v) -> np.ndarray:
    """max |v_k| of every input over samples ``v`` (T, n_inputs)."""
    return np.max(np.abs(np.asarray(v, float)), axis=0)
