"""An input-shaped move as a plan the service can return: the baseline users compare the
robust planner with, executed and verified the same way.

``method = "<shaper>[/<profile>]"`` (shaper zv, zvd, ei, nzv, ei2, ei3; profile poly5 by
default, or harmonic, bangbang): the profile moving ``goal - start`` in ``duration`` s,
shaped by one such shaper per linearised mode of the plant at the given parameters
(impulse times rounded to the scenario's evaluation sample period,
``profiles.shaped_profile``), compressed so that the shaped move still takes ``duration``.
Sampled (``trajectory.sampling.sample_plan``) exactly:
accelerations the shaped v(t), velocities and positions its integrals (the profile's own
closed forms).  ``effort``
is ``1/2 int v^2 dt = 1/2 tf RMS(v)^2`` and the bound is checked against the peak of v,
both from ``metrics.reference_metrics`` (piecewise quadrature, refined peak); a shaper has
no sway term, so ``cost`` is the effort.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InfeasibleError, InputError
from ..measures.metrics import reference_metrics, speed_peak
from ..models.base import Plant
from ..models.modes import linearised_modes
from .profiles import PROFILES, ShapedProfile, shaped_profile
from .shapers import SHAPERS

DEFAULT_PROFILE = "poly5"


def parse_method(method: str):
    """None for the robust planner (``""`` or ``"tpbvp"``), else (SHAPER, profile);
    InputError naming ``method`` otherwise."""
    text = str(method or "").strip().lower()
    if text in ("", "tpbvp"):
        return None
    shaper, _, profile = text.partition("/")
    profile = profile or DEFAULT_PROFILE
    if shaper.upper() not in SHAPERS or profile not in PROFILES:
        raise InputError("method", f"unknown method {method!r}; use '' or 'tpbvp' (the "
                                   f"planner) or a shaper ({', '.join(s.lower() for s in SHAPERS)})"
                                   f" with an optional profile (/{', /'.join(PROFILES)}), "
                                   f"e.g. 'zvd/poly5'")
    return shaper.upper(), profile


def method_name(parsed) -> str:
    """The canonical method string of ``parse_method``'s result."""
    return "tpbvp" if parsed is None else f"{parsed[0].lower()}/{parsed[1]}"


@dataclass
class ShapedPlan:
    """What the service needs of a plan (the attributes ``PlanResult`` also has)."""

    reference: ShapedProfile
    parameters: dict
    robust: tuple
    start: float
    goal: float
    duration: float
    effort: float
    cost: float
    success: bool = True
    message: str = ""


def shaped_plan(plant: Plant, parameters: dict, start: float, goal: float, duration: float,
                method, robust=(), impulse_period: float = 0.001,
                u_max: float | None = None, speed_max: float | None = None) -> ShapedPlan:
    """The shaped move of ``method`` (``parse_method``'s result); InputError when it
    cannot be built (a duration shorter than the shaper's delay, a bound on |v| or on the
    speed ``speed_max`` it exceeds: the speed of the reference's integral, which bounds
    the lagged plant's, ``metrics.speed_peak``)."""
    shaper, profile = method
    pvals = plant.parameter_vector(parameters)
    modes = linearised_modes(plant, pvals, position=start)
    n = duration / impulse_period
    if abs(n - round(n)) > 1e-6:
        raise InputError("duration", f"{duration:g} s is not a multiple of the shapers' "
                                     f"{impulse_period:g} s impulse grid")
    ref = shaped_profile(profile, shaper, modes, goal - start, duration, impulse_period)
    figures = reference_metrics(ref)
    v_max = figures["v_max"]
    if u_max is not None and v_max > u_max:
        raise InfeasibleError(
            "max_input", f"the {shaper}-shaped {profile} move peaks at "
                         f"{v_max:.4g} {plant.input_unit} > {u_max:g}; a "
                         f"shaper cannot respect a bound, the planner can")
    if speed_max is not None:
        peak = speed_peak(ref)
        if peak > speed_max:
            raise InfeasibleError(
                "max_speed", f"the {shaper}-shaped {profile} move's speed "
                             f"peaks at {peak:.4g} {plant.position_unit}/s > "
                             f"{speed_max:g}")
    effort = 0.5 * duration * figures["v_rms"] ** 2
    if not math.isfinite(effort):
        raise InputError("method", "the shaped profile is not finite")
    return ShapedPlan(ref, dict(parameters), tuple(robust), start, goal, duration, effort,
                      effort)
