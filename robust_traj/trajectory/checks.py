"""What a drive checks before it runs trajectory points: the move ends at rest, the points
agree with each other, and neither the points nor the reference rebuilt between them
leave the machine's limits.  Each check raises ``refusals.Refusal`` (an ``InputError``)
naming the first offending point (its index, from 0) and the reason, with its code:
``INVALID`` (too many points), ``NOT_AT_REST``, ``INCONSISTENT``, ``LIMIT``.

Consistency (``consistency``): per interval ``[t_k, t_k+1]`` of length h,

    e_w = w_k+1 - w_k - h (a_k + a_k+1) / 2                        (trapezoid rule)
    e_p = p_k+1 - p_k - h (w_k + w_k+1) / 2 - h^2 (a_k - a_k+1) / 12  (corrected trapezoid)

are what the velocity and position change differ from the integrals of the acceleration
and velocity points.  Any motion whose acceleration stays within the points' largest
|a| (A) between the points has |e_w| <= 2 h A and |e_p| <= 7/6 h^2 A.  The planner's
trajectories (crane, beam, joint; robust, nominal, bounded, smooth, ZVD-shaped; 1 ms,
10 ms, 0.1 s points; the shortest crane) measured at most |e_w| = 1.04 h A and |e_p| =
0.157 h^2 A (both for the bounded crane at 0.1 s; at 10 ms 0.72 and 0.044):
``VELOCITY_CONSISTENCY`` = 4 and ``POSITION_CONSISTENCY`` = 2 are twice those bounds and
3.9 and 12.7 times the measured worst.  A floor of 1e-9 (times the trajectory's scale) absorbs the
nanosecond rounding of time_from_start.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .refusals import INCONSISTENT, INVALID, LIMIT, NOT_AT_REST, Refusal
from .sampling import TrajectorySamples

VELOCITY_CONSISTENCY = 4.0  # |e_w| <= this * h * A (module docstring)
POSITION_CONSISTENCY = 2.0  # |e_p| <= this * h^2 * A
ROUNDING = 1e-9  # relative floor of both (time_from_start is rounded to 1 ns)
MAX_POINTS = 20000  # the plant's default limit on a trajectory's points
_GRID = 9  # evaluations per interval of the rebuilt position and velocity


@dataclass(frozen=True)
class Limits:
    """A machine's limits (inf: none).  ``acceleration_max`` bounds the actuated
    coordinate's acceleration (for a torque-driven plant the points' accelerations, the
    motor side's); ``effort_max`` the torque of a torque-driven plant.
    ``end_acceleration`` bounds |a| of the last point (NaN: ``acceleration_max``).
    ``joints``: the limits of a plant's further joints (the hoist's cable), by name."""

    position_min: float = -math.inf
    position_max: float = math.inf
    velocity_max: float = math.inf
    acceleration_max: float = math.inf
    effort_max: float = math.inf
    end_acceleration: float = math.nan
    max_points: int = MAX_POINTS
    joints: tuple = ()  # ((joint name, Limits), ...) of the joints after the first

    def __post_init__(self):
        if not self.position_min < self.position_max:
            raise InputError("position_min", f"must be below position_max "
                                             f"({self.position_min:g} >= "
                                             f"{self.position_max:g})")
        for name in ("velocity_max", "acceleration_max", "effort_max"):
            if not getattr(self, name) > 0:
                raise InputError(name, f"must be positive, got {getattr(self, name)}")
        if self.end_acceleration < 0:
            raise InputError("end_acceleration_tolerance",
                             f"must be >= 0 (NaN: acceleration_max), got "
                             f"{self.end_acceleration}")
        if self.max_points < 2:
            raise InputError("max_points", f"must be at least 2, got {self.max_points}")

    def describe(self, plant, use_effort: bool) -> str:
        """The limits in a line, in ``plant``'s units."""
        u = plant.position_unit
        text = (f"travel [{self.position_min:g}, {self.position_max:g}] {u}, |velocity| "
                f"{self.velocity_max:g} {u}/s, |acceleration| {self.acceleration_max:g} "
                f"{u}/s^2")
        if use_effort:
            text += f", |effort| {self.effort_max:g} {plant.input_unit}"
        return text + (f", last point's |acceleration| {self.end_tolerance:g} {u}/s^2, "
                       f"{self.max_points} points")

    @property
    def end_tolerance(self) -> float:
        e = self.end_acceleration
        return self.acceleration_max if e != e else e


def scenario_limits(scenario, **overrides) -> Limits:
    """The scenario's ``limits`` section (unlimited where it has none), with
    ``overrides`` (NaN values ignored: "the scenario's")."""
    values = dict(getattr(scenario, "limits", None) or {})
    values.update({k: v for k, v in overrides.items() if v == v})
    joints = tuple((name, Limits(**section)) for name, section in
                   (getattr(scenario, "joint_limits", None) or {}).items())
    return Limits(**values, joints=joints)


def check_count(n: int, max_points: int):
    """InputError when a trajectory has more than ``max_points`` points."""
    if n > max_points:
        raise Refusal(INVALID, f"has {n} points, more than max_points = {max_points}")


def _at(samples, k: int) -> str:
    return f"point {k} (t = {float(samples.t[k]):.6g} s)"


def check_end_at_rest(samples: TrajectorySamples, velocity_tolerance: float,
                      acceleration_tolerance: float):
    """InputError unless the last point is at rest: |velocity| <= ``velocity_tolerance``
    (after it the reference is zero, so a moving last point would coast for ever) and
    |acceleration| <= ``acceleration_tolerance`` (the step to zero a drive makes)."""
    k = len(samples.t) - 1
    for name, values, tolerance, why in (
            ("velocity", samples.velocities, velocity_tolerance, "; it would run away"),
            ("acceleration", samples.accelerations, acceleration_tolerance, "")):
        if values is not None and abs(float(values[-1])) > tolerance:
            raise Refusal(NOT_AT_REST, f"does not end at rest: {name} "
                                       f"{float(values[-1]):.6g} at the last "
                                       f"{_at(samples, k)} (tolerance {tolerance:g}){why}")


def consistency(samples: TrajectorySamples):
    """(e_w / tol_w, e_p / tol_p) per interval: above 1 the points contradict each other
    (module docstring)."""
    t, p, w, a = (np.asarray(x, float) for x in (samples.t, samples.positions,
                                                 samples.velocities, samples.accelerations))
    h = np.diff(t)
    A = float(np.max(np.abs(a)))
    W = float(np.max(np.abs(w)))
    scale = 1.0 + float(np.max(np.abs(p))) + W + A
    ew = np.diff(w) - h * (a[:-1] + a[1:]) / 2
    ep = np.diff(p) - h * (w[:-1] + w[1:]) / 2 - h**2 * (a[:-1] - a[1:]) / 12
    tol_w = VELOCITY_CONSISTENCY * h * A + ROUNDING * scale
    tol_p = POSITION_CONSISTENCY * h**2 * A + ROUNDING * scale
    return np.abs(ew) / tol_w, np.abs(ep) / tol_p


def check_consistency(samples: TrajectorySamples):
    """InputError at the first interval whose positions, velocities and accelerations
    disagree (``consistency`` above 1), naming the interval's end point."""
    rw, rp = consistency(samples)
    bad = np.flatnonzero((rw > 1.0) | (rp > 1.0))
    if not bad.size:
        return
    k = int(bad[0])
    h = float(samples.t[k + 1] - samples.t[k])
    if rp[k] > 1.0:
        dp = float(samples.positions[k + 1] - samples.positions[k])
        integral = dp - (dp - h * (samples.velocities[k] + samples.velocities[k + 1]) / 2
                         - h**2 * (samples.accelerations[k] - samples.accelerations[k + 1])
                         / 12)
        raise Refusal(INCONSISTENT, f"inconsistent points: the position changes by "
                                       f"{dp:.6g} from point {k} to {_at(samples, k + 1)}, "
                                       f"its velocities and accelerations integrate to "
                                       f"{float(integral):.6g} ({rp[k]:.3g} times the "
                                       f"tolerance)")
    dw = float(samples.velocities[k + 1] - samples.velocities[k])
    integral = h * float(samples.accelerations[k] + samples.accelerations[k + 1]) / 2
    raise Refusal(INCONSISTENT, f"inconsistent points: the velocity changes by "
                                   f"{dw:.6g} from point {k} to {_at(samples, k + 1)}, its "
                                   f"accelerations integrate to {integral:.6g} "
                                   f"({rw[k]:.3g} times the tolerance)")


def cubic_extremes(c: np.ndarray, h: np.ndarray):
    """(min, max) per row of the cubic ``c0 + c1 s + c2 s^2 + c3 s^3`` on [0, h]: the ends
    and the real roots of its derivative inside (closed form)."""
    c0, c1, c2, c3 = c.T
    cand = [np.zeros_like(h), h]
    qa, qb, qc = 3 * c3, 2 * c2, c1  # the derivative qa s^2 + qb s + qc
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.sqrt(qb**2 - 4 * qa * qc)  # NaN: no real root
        quad = qa != 0
        for r in ((-qb + d) / (2 * qa), (-qb - d) / (2 * qa)):
            r = np.where(quad, r, -qc / qb)  # qa = 0: the linear derivative's root
            cand.append(np.where((r > 0) & (r < h), r, np.nan))
    S = np.stack(cand, axis=1)
    V = c0[:, None] + S * (c1[:, None] + S * (c2[:, None] + S * c3[:, None]))
    return np.nanmin(V, axis=1), np.nanmax(V, axis=1)


def _limit(values, low, high, what, unit, samples, between=None):
    """InputError at the first value outside [low, high] (``between``: values per
    interval, reported as "between points k and k+1")."""
    bad = np.flatnonzero((values < low) | (values > high))
    if not bad.size:
        return
    k = int(bad[0])
    v = float(values[k])
    bound = f"{what}_max {high:g}" if v > high else f"{what}_min {low:g}"
    if what in ("velocity", "acceleration", "effort"):
        bound = f"{what}_max {high:g} (|{what}|)"
    where = f"at {_at(samples, k)}" if between is None else \
        f"between point {k} and {k + 1} (rebuilt reference)"
    raise Refusal(LIMIT, f"{what} {v:.6g} {unit} {where} beyond {bound}")


def check_limits(samples: TrajectorySamples, limits: Limits, reference=None, units=("",) * 4):
    """InputError at the first point, or interval of ``reference`` (a SampledReference;
    its acceleration cubic's exact extremes, its quintic position and velocity on a grid
    of 9 points an interval), beyond ``limits``.  ``units``: position, velocity,
    acceleration, effort."""
    lo, hi = limits.position_min, limits.position_max
    up, uv, ua, ue = units
    if samples.positions is not None:
        _limit(np.asarray(samples.positions, float), lo, hi, "position", up, samples)
    if samples.velocities is not None:
        vm = limits.velocity_max
        _limit(np.asarray(samples.velocities, float), -vm, vm, "velocity", uv, samples)
    if samples.accelerations is not None:
        am = limits.acceleration_max
        _limit(np.asarray(samples.accelerations, float), -am, am, "acceleration", ua,
               samples)
    if samples.effort is not None:
        em = limits.effort_max
        _limit(np.asarray(samples.effort, float), -em, em, "effort", ue, samples)
    if reference is None:
        return
    c, h = reference.coefficients, np.diff(reference.t)
    cmin, cmax = cubic_extremes(c, h)
    if reference.use_effort:
        em = limits.effort_max
        _limit(np.where(cmax > -cmin, cmax, cmin), -em, em, "effort", ue, samples, True)
        return
    am = limits.acceleration_max
    _limit(np.where(cmax > -cmin, cmax, cmin), -am, am, "acceleration", ua, samples, True)
    # position and velocity of the quintic: integrals of the acceleration cubic
    s = np.linspace(0.0, 1.0, _GRID)[None, :] * h[:, None]
    p0 = np.asarray(samples.positions, float)[:-1, None]
    w0 = np.asarray(samples.velocities, float)[:-1, None]
    c0, c1, c2, c3 = (c[:, j:j + 1] for j in range(4))
    w = w0 + s * (c0 + s * (c1 / 2 + s * (c2 / 3 + s * c3 / 4)))
    p = p0 + s * (w0 + s * (c0 / 2 + s * (c1 / 6 + s * (c2 / 12 + s * c3 / 20))))
    pe = np.where(p.max(axis=1) > hi, p.max(axis=1), p.min(axis=1))
    _limit(pe, lo, hi, "position", up, samples, True)
    we = np.where(w.max(axis=1) > -w.min(axis=1), w.max(axis=1), w.min(axis=1))
    vm = limits.velocity_max
    _limit(we, -vm, vm, "velocity", uv, samples, True)


def per_joint(name: str, check, *args):
    """``check(*args)`` for one joint of a trajectory of several; its Refusal's message
    then starts with ``joint NAME:``."""
    try:
        return check(*args)
    except Refusal as exc:
        raise Refusal(exc.code, f"joint {name}: {exc.message}") from None


def check_joints(samples: TrajectorySamples, names, velocity_tolerance: float,
                 limits: Limits | None, reference=None, units=("",) * 4,
                 strict: bool = True):
    """The checks of a trajectory of several joints (2-D samples, ``names`` one per
    column; ``reference`` a ``rebuild.JointsReference``): each joint's end at rest and
    agreement (when ``strict``; the last point's |acceleration| within
    ``limits.end_tolerance``), ``limits`` for the first joint (the cart's) and
    ``limits.joints`` for the others (the scenario's ``joint_limits``), each refusal
    naming its joint."""
    end_tolerance = np.inf if limits is None else limits.end_tolerance
    for k, name in enumerate(names):
        joint = samples.joint(k)
        if strict:
            per_joint(name, check_end_at_rest, joint, velocity_tolerance,
                      end_tolerance if k == 0 else np.inf)
            per_joint(name, check_consistency, joint)
    if limits is not None:
        per_joint(names[0], check_limits, samples.joint(0), limits,
                  None if reference is None else reference.joints[0], units)
        further = dict(limits.joints)
        for k, name in enumerate(names[1:], start=1):
            if name in further:
                per_joint(name, check_limits, samples.joint(k), further[name],
                          None if reference is None else reference.joints[k], units)
