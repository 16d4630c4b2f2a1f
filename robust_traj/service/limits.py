"""What the planning service refuses before solving because it could not be answered in
bounded time or memory, or not verified: too many trajectory points, and range plans
whose tolerance or width the verification or the model cannot stand behind.

- ``MAX_POINTS``: the default limit on a plan's trajectory points (the planner node's
  ``max_points``; the simulated plant has the same): ``duration / sample_period + 1``.
- ``RANGE_TOLERANCE_FLOOR``: a range plan's ``residual_tolerance`` must be at least this
  fraction of the move ``|goal - start|`` (1 um per m of move).  Every plan is verified by
  re-simulation, which agrees with an independent integrator (solve_ivp, rtol 1e-10) to
  1e-6 of the transient peak (docs/method.md, section 9); the
  transient peak is a few % of the move (crane: 23.7 mm for 0.3 m), so a tolerance below
  1e-6 of the move is within the verification's own error: it could be neither met
  reliably nor told apart from round-off (an L1 +-99 % range within 1e-12 m ran 304 s).
  The range plans of docs/cli.md ask 3e-3 (crane, 1 mm of 0.3 m) and 2.5e-3
  to 5e-3 (beam, 1 and 2 mm of 0.4 m) of the move.
- ``MODE_SHIFT_MAX``: every linearised vibration mode's frequency
  (``models.modes.linearised_modes``) at every corner of a range must be within
  ``1 +- MODE_SHIFT_MAX`` of its nominal value.  The range plans of docs/cli.md shift
  them by 6 % (crane L1 +-20 %: 1.060, 0.947 of the first mode) and 7 % (beam
  m_p +-50 %: 1.072 of the second); L1 +-50 % shifts the crane's second mode by 21 %;
  L1 +-99 % by a factor 7.3, where the sampled plants no longer describe one crane (and
  the solve ran for minutes).  Every corner's parameter values must also be in the
  model's own range (``Plant.parameter_vector``: e.g. lengths > 0).
- With ``max_input`` (the hard bound of a range plan's acceleration reference) the move
  must be possible at all: a rest-to-rest move of D in T s needs a peak acceleration of
  at least 4 D / T^2 (bang-bang: ``Plant.min_input_bound``), and the drive's
  first-order lag keeps the cart's acceleration within the reference's bound, so a
  smaller ``max_input`` is refused before the range plan's QP (which could only find
  it infeasible).
"""
from __future__ import annotations

import itertools
import math

from ..errors import InfeasibleError, InputError
from ..models.base import Plant
from ..models.modes import linearised_modes
from ..trajectory.checks import MAX_POINTS  # the plant's default, so its plans execute

__all__ = ["MAX_POINTS", "RANGE_TOLERANCE_FLOOR", "MODE_SHIFT_MAX", "points_of",
           "check_points", "check_range_validity"]
RANGE_TOLERANCE_FLOOR = 1e-6
MODE_SHIFT_MAX = 0.5


def points_of(duration: float, dt: float) -> int:
    """How many points ``trajectory.sampling`` gives for ``duration`` every ``dt``
    (``planning.result.sample_times``), without making them."""
    return max(1, int(round(duration / dt))) + 1


def check_points(duration: float, dt: float, max_points: int, what: str = "") -> None:
    """InputError("sample_period", ...) when ``duration`` every ``dt`` exceeds
    ``max_points`` points."""
    ratio = duration / dt
    if not math.isfinite(ratio) or ratio + 1 > max_points:
        n = points_of(duration, dt) if ratio < 1e15 else f"{ratio:.3g}"
        raise InputError("sample_period", f"{dt:g} s gives {n} points, above max_points "
                                          f"{max_points} ({what or f'{duration:g} s move'};"
                                          f" a longer sample_period gives fewer)")


def check_range_validity(plant: Plant, parameters: dict, ranges: dict, tolerance: float,
                         start: float, goal: float, sway_unit: str = "",
                         duration: float | None = None,
                         u_max: float | None = None) -> None:
    """InputError when a range plan ``ranges`` ({name: relative half-width}) with
    ``tolerance`` cannot be verified or leaves the model's validity, or when the move
    of ``duration`` s cannot be made within ``u_max`` (module docstring)."""
    move = abs(goal - start)
    base = plant.parameter_vector(parameters)
    if u_max is not None and duration:
        need = plant.min_input_bound(goal - start, duration, base)
        if u_max < need:
            raise InfeasibleError(
                "max_input", f"{u_max:g} {plant.input_unit} cannot move "
                             f"{move:g} {plant.position_unit} in {duration:g} "
                             f"s at all: a rest-to-rest move needs at least "
                             f"4 D / T^2 = {need:.4g} {plant.input_unit}")
    floor = RANGE_TOLERANCE_FLOOR * move
    if tolerance < floor:
        raise InputError("residual_tolerance", (
            f"{tolerance:g} {sway_unit} is below {RANGE_TOLERANCE_FLOOR:g} of the "
            f"{move:g} move ({floor:g} {sway_unit}): the re-simulation that verifies a plan "
            f"agrees with an independent integrator to 1e-6 of its transient peak, so "
            f"such a residual could not be verified").replace("  ", " "))
    names = list(ranges)
    nominal = [w for w, _ in linearised_modes(plant, base, start)]
    for signs in itertools.product((-1.0, 1.0), repeat=len(names)):
        values = dict(parameters)
        for n, s in zip(names, signs):
            values[n] = parameters[n] * (1.0 + s * ranges[n])
        corner = ", ".join(f"{n} x {1 + s * ranges[n]:g}" for n, s in zip(names, signs))
        try:
            pv = plant.parameter_vector(values)
        except InputError as exc:
            raise InputError("range_half_widths", f"at {corner} the model is not defined: "
                                                  f"{exc.message}") from None
        modes = [w for w, _ in linearised_modes(plant, pv, start)]
        if len(modes) != len(nominal):
            raise InputError("range_half_widths", f"at {corner} the model has "
                                                  f"{len(modes)} vibration modes, "
                                                  f"{len(nominal)} at nominal")
        for k, (w, w0) in enumerate(zip(modes, nominal)):
            if abs(w / w0 - 1.0) > MODE_SHIFT_MAX:
                raise InputError("range_half_widths", (
                    f"at {corner} mode {k + 1}'s linearised frequency is {w / w0:.3g} "
                    f"times nominal ({w:.4g} against {w0:.4g} rad/s), beyond "
                    f"1 +- {MODE_SHIFT_MAX:g}: the range is too wide for one plan over "
                    f"one model"))
