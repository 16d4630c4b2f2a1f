"""Typed node parameters with descriptors, as ``ros2 param`` users expect them.

Each node lists its parameters as ``Param`` entries: name, default, description, unit,
range and whether it may change while the node runs (``live``).  ``declare_all``:

- declares each with a ``ParameterDescriptor`` (description with the unit, the range for
  ``ros2 param describe``, ``read_only`` unless live), so ``ros2 param set`` on a
  parameter that cannot take effect is refused with rclpy's reason instead of being
  "set" and ignored;
- accepts whole numbers for floating-point parameters (``ros2 launch ... x:=0`` and
  ``-p x:=60`` pass integers): an integer override is declared as its float, and an
  integer ``ros2 param set`` is converted before rclpy's type check;
- checks every value against its range and returns them all, or raises ``InputError``
  naming the parameter (the node then logs ``cannot start: ...`` and exits 2);
- for live parameters, checks a new value the same way (a refusal carries the reason)
  and then calls the node's ``on_change(name, value)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import InvalidParameterException
from rclpy.parameter import Parameter

from ..errors import InputError


@dataclass(frozen=True)
class Param:
    """One parameter.  ``low``/``high`` bound numbers (inclusive; ``low_open``: the value
    must exceed ``low``); ``nan_ok`` lets NaN through (a "use the default" sentinel);
    ``choices`` lists the allowed strings."""

    name: str
    default: object
    description: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    live: bool = False
    nan_ok: bool = False
    choices: tuple = ()

    @property
    def is_float(self) -> bool:
        return isinstance(self.default, float)

    @property
    def is_float_list(self) -> bool:
        return isinstance(self.default, list) and bool(self.default) and \
            isinstance(self.default[0], float)

    def descriptor(self) -> ParameterDescriptor:
        text = self.description + (f" [{self.unit}]" if self.unit else "")
        if not self.live:
            text += " (read-only: set it at start-up)"
        d = ParameterDescriptor(description=text, read_only=not self.live)
        constraints = []
        if self.low is not None or self.high is not None:
            lo = -math.inf if self.low is None else self.low
            hi = math.inf if self.high is None else self.high
            if self.is_float:
                # rclpy's range is inclusive and finite: the strict bound is ours
                d.floating_point_range = [FloatingPointRange(
                    from_value=float(max(lo, -1e308)), to_value=float(min(hi, 1e308)))]
            elif isinstance(self.default, int) and not isinstance(self.default, bool):
                d.integer_range = [IntegerRange(from_value=int(max(lo, -2**63)),
                                                to_value=int(min(hi, 2**63 - 1)), step=1)]
            if self.low_open:
                constraints.append(f"> {self.low:g}")
        if self.nan_ok:
            constraints.append("NaN: the default described")
        if self.choices:
            constraints.append("one of " + ", ".join(self.choices))
        d.additional_constraints = "; ".join(constraints)
        return d

    def check(self, value):
        """``value`` converted to the parameter's type, or InputError saying why not."""
        if self.is_float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputError(self.name, f"must be a number, got {value!r}")
            value = float(value)
            if math.isnan(value) and self.nan_ok:
                return value
            if not math.isfinite(value):
                raise InputError(self.name, f"must be finite, got {value}")
        elif self.is_float_list:
            value = [float(v) for v in value]
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            unit = f" {self.unit}" if self.unit else ""
            if self.low is not None and (value <= self.low if self.low_open
                                         else value < self.low):
                raise InputError(self.name, f"must be {'>' if self.low_open else '>='} "
                                            f"{self.low:g}{unit}, got {value:g}")
            if self.high is not None and value > self.high:
                raise InputError(self.name, f"must be <= {self.high:g}{unit}, got {value:g}")
        if self.choices and value not in self.choices:
            raise InputError(self.name, f"must be one of {', '.join(self.choices)}, "
                                        f"got {value!r}")
        return value


def _as_declared(spec: Param, p: Parameter) -> Parameter:
    """An integer (or integer array) given for a float parameter, as the float."""
    if spec.is_float and p.type_ == Parameter.Type.INTEGER:
        return Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
    if spec.is_float_list and p.type_ == Parameter.Type.INTEGER_ARRAY:
        return Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in p.value])
    return p


def declare_all(node, specs, on_change=None) -> dict:
    """Declare ``specs`` on ``node``; returns {name: checked value}.  ``on_change(name,
    value)`` is called after a live parameter was set to a checked new value."""
    by_name = {s.name: s for s in specs}
    overrides = getattr(node, "_parameter_overrides", {})
    values = {}
    for spec in specs:
        default, ignore = spec.default, False
        given = overrides.get(spec.name)
        if given is not None:
            converted = _as_declared(spec, given)
            if converted is not given:
                default, ignore = converted.value, True
            if converted.type_ in (Parameter.Type.INTEGER, Parameter.Type.DOUBLE):
                spec.check(converted.value)  # our message before rclpy's range check
        try:
            p = node.declare_parameter(spec.name, default, spec.descriptor(),
                                       ignore_override=ignore)
        except InvalidParameterException as exc:  # wrong type, out of rclpy's range
            raise InputError(spec.name, str(exc)) from None
        values[spec.name] = spec.check(p.value)

    def pre_set(params):
        return [_as_declared(by_name[p.name], p) if p.name in by_name else p
                for p in params]

    def on_set(params):
        for p in params:
            spec = by_name.get(p.name)
            if spec is None or not spec.live:
                continue  # rclpy refuses read-only ones itself
            try:
                spec.check(p.value)
            except InputError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def post_set(params):
        for p in params:
            spec = by_name.get(p.name)
            if spec is not None and spec.live and on_change is not None:
                on_change(p.name, spec.check(p.value))

    node.add_pre_set_parameters_callback(pre_set)
    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(post_set)
    return values
