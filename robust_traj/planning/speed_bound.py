"""The bound on the actuated speed |x'| <= V of ``Planner.plan(speed_max=V)``.

The running cost gains eps_v B(1 - (x'/V)^2), B the relaxed log barrier of
``pmp.velocity_barrier``, with eps_v = w (4 |D| / tf^2)^2 scaled by the rigid bang-bang
move's input (``Plant.min_input_bound``): w = VELOCITY_BARRIER_WEIGHT unless the caller
gives ``speed_barrier``.  From the default guess (``guesses.cruise`` when the poly5 would
exceed the bound) the plan is solved at w = BARRIER_START and brought down a tenth at a
time (``barrier_path``); the plan fails when its peak |x'| (``peak_speed``) exceeds V by
more than VELOCITY_TOLERANCE relative (or the plan's tolerance, ``within``).
"""
from __future__ import annotations

import time
import types

import numpy as np
from scipy.interpolate import PPoly

from ..errors import InfeasibleError, check_number
from ..status import TIME_LIMIT

# the speed barrier's weight relative to the square of the rigid bang-bang input
# (pmp.velocity_barrier; calibrated in test_speed_bound.py against IPOPT's hard bound)
VELOCITY_BARRIER_WEIGHT = 1e-3
# the speed barrier's path: from the relative weight BARRIER_START down to the plan's, a
# tenth per step (the square root of a failed step's ratio, while above
# BARRIER_MIN_RATIO); from the default guess a weight of 0.1 or less fails where 10 and
# then a tenth at a time reach 1e-3 (bench/README.md)
BARRIER_START = 10.0
BARRIER_MIN_RATIO = 0.7
# peak |x'| allowed above speed_max, relative (``within``: or the mesh's error measure)
VELOCITY_TOLERANCE = 1e-6


def check_request(plant, pvals, start, goal, tf, speed_max, speed_barrier, u_max,
                  start_speed=None):
    """(speed_max, relative barrier weight) of a request, checked: InputError for a bad
    number, or for a duration no rigid move within the bounds reaches
    (``Plant.min_duration``); from a moving start (``start_speed``, the actuated speed
    there) InfeasibleError when that speed is above the bound already."""
    speed_max = check_number("speed_max", speed_max, positive=True)
    weight = VELOCITY_BARRIER_WEIGHT if speed_barrier is None else \
        check_number("speed_barrier", speed_barrier, positive=True)
    bound = None if u_max is None else check_number("u_max", u_max, positive=True)
    if start_speed is not None:
        if abs(start_speed) > speed_max:
            raise InfeasibleError(
                "speed_max", f"the start already violates the speed bound: its speed is "
                f"{start_speed:.6g} {plant.position_unit}/s, above {speed_max:g}; a bound "
                f"of at least {abs(start_speed):.6g} is needed")
        return speed_max, weight
    t_min = plant.min_duration(goal - start, speed_max, bound, pvals)
    if not tf > t_min:
        raise InfeasibleError(
            "speed_max", f"a speed bound of {speed_max:g} "
            f"{plant.position_unit}/s cannot move {abs(goal - start):g} "
            f"{plant.position_unit} in {tf:g} s from rest to rest: the rigid "
            f"move takes more than {t_min:.4g} s")
    return speed_max, weight


def within(result, failed, plant, speed_max, tol) -> bool:
    """With a ``speed_max`` (None: True), record the plan's peak speed in both results'
    diagnostics; False (``failed`` then says why) when it exceeds ``speed_max`` by more than
    VELOCITY_TOLERANCE relative or ``tol (1 + speed_max)``, the mesh's error measure (the
    interpolant between the nodes, where the barrier holds the speed, overshoots by
    about that)."""
    if speed_max is None:
        return True
    peak = peak_speed(result, plant)
    result.record(peak_speed=peak)
    failed.record(peak_speed=peak)
    if peak <= speed_max + max(VELOCITY_TOLERANCE * speed_max, tol * (1 + speed_max)):
        return True
    failed.message = (f"no plan within the speed bound: the solution's peak "
                      f"|{plant.state_names[plant.velocity_index]}| is {peak:.6g} "
                      f"{plant.position_unit}/s, above {speed_max:g} (the move is too "
                      f"short for the bound)")
    return False


def plan_within(solve_once, job, u_max):
    """The plan of ``Planner.plan``'s ``job`` bounded by ``u_max`` (None: unbounded) and
    the job's ``speed_max`` (``solve_once(job, u_max, speed_max)`` solves once): a speed
    bound that the plan without it stays within gives that plan, tried first unless the
    least-energy rigid move's peak speed 1.5 |D| / tf exceeds the bound."""
    speed_max = job.speed_max
    if speed_max is None:
        return solve_once(job, u_max, None)
    plant, tf = job.plant, job.tf
    if job.check_speed and 1.5 * abs(job.goal - job.start) / tf <= speed_max:
        free = solve_once(job, u_max, None)
        if free.status == TIME_LIMIT:  # with more time it might have been the answer
            return free
        if free.success:
            free.record(peak_speed=peak_speed(free, plant))
        if free.success and free.diagnostics.peak_speed <= speed_max:
            note = (f"the speed bound {speed_max:g} {plant.position_unit}/s does not bind "
                    f"(the plan without it peaks at "
                    f"{free.diagnostics.peak_speed:.4g})")
            free.record(speed_bound_active=False, notes=free.diagnostics.notes + (note,))
            free.message += f"; {note}"
            return free
    result = solve_once(job, u_max, speed_max)
    result.record(speed_bound_active=True)
    if not result.success:
        t_min = plant.min_duration(job.goal - job.start, speed_max, u_max, job.pvals)
        result.message += (f" (under the speed bound {speed_max:g} "
                           f"{plant.position_unit}/s the rigid move needs {t_min:.4g} of "
                           f"the {tf:g} s; a robust or vibration-free move needs more, and "
                           f"near the shortest duration the solve fails: allow a larger "
                           f"bound or more time, or search it with shortest)")
    return result


def peak_speed(plan, plant) -> float:
    """max |x'(t)| of the actuated coordinate, on 16 points per mesh interval (of its
    column of the plan's state spline alone)."""
    spline = plan.state_spline
    speed = PPoly(spline.c[:, :, plant.velocity_index], spline.x)
    return float(np.max(np.abs(speed(np.linspace(0.0, plan.duration, 16 * len(plan.t))))))


def solve_bounded(solver, P, weight, warm_start, guess, solve, bc, kw, steps):
    """The speed-bounded solution at the relative barrier weight ``weight`` (P's): from
    a ``warm_start`` plan at that weight directly, at a larger one down along
    ``barrier_path``; from the ``guess`` (s, Y), ``solve(P)`` (with the planner's
    continuation) at BARRIER_START, then down along ``barrier_path``."""
    if warm_start:
        above = (warm_start.options.get("speed_barrier") or weight) / weight
        if above <= 1.0 + 1e-9:
            return solve(P)
        start = types.SimpleNamespace(success=True, s=guess[0], Y=guess[1])
        return barrier_path(solver, P, start, bc, kw, steps, above)
    factor = max(1.0, BARRIER_START / weight)
    return barrier_path(solver, P, solve(with_eps_v(P, factor)), bc, kw, steps, factor)


def with_eps_v(P, factor):
    """P with the speed barrier's weight eps_v (its last entry) times ``factor``."""
    out = P.copy()
    out[-1] *= factor
    return out


def barrier_path(solver, P, sol, bc, kw, steps, factor):
    """From ``sol``, the plan at ``factor`` times the barrier's weight, down to the
    weight of ``P``: a tenth at each step, warm-started; a failed step is retried
    at the square root of its ratio (down to BARRIER_MIN_RATIO)."""
    ratio = 0.1
    while sol.success and factor > 1.0:
        nxt = max(1.0, factor * ratio)
        trial = solver.solve(sol.s, sol.Y, with_eps_v(P, nxt), bc, **kw)
        steps.append((f"eps_v={P[-1] * nxt:.3g}", trial.success, trial.message))
        if trial.success:
            sol, factor, ratio = trial, nxt, 0.1
        elif ratio ** 0.5 > BARRIER_MIN_RATIO or time.perf_counter() > kw["deadline"]:
            return trial
        else:
            ratio = ratio ** 0.5
    return sol
