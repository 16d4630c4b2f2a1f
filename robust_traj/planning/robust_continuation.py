"""Continuation in the robust end conditions: a set of uncertain parameters whose plan the
solver does not reach from the rigid guess is reached from the plan robust to all but
the last of them (the hoist robust to L2 and dL: five times the effort of the plan robust
to L2, far from the guess).

With y = [X; lambda] of the full set's problem and its right boundary rows
``A y(tf) = b`` (rest at the goal, ``K S(tf) = 0``, ``W lambda_S(tf) = 0``):

1. **The smaller plan.** The plan robust to the planned set but its last parameter
   (``Planner._solve_once``, itself continued the same way when it fails).
2. **Its last block passive.** In the full structure, the smaller plan's solution
   mapped into y (the last parameter's sensitivities and costates zero) is the guess of
   the problem whose rows are the smaller problem's, and ``lambda_last(tf) = 0``: the
   last block's sensitivities follow the plan without acting on it, a linear equation
   Newton meets at once.  Its solution y0 is the smaller plan, with S_last carried.
3. **The homotopy.** ``A y(tf) = b + (1 - lam) (A y0(tf) - b)``: at lam = 0 y0 solves it,
   at lam = 1 it is the full problem.  lam goes from 0 to 1, each solve warm from the
   last one solved, the step doubling after a success and halving after a failure, down
   to ``MIN_STEP``.
"""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

MIN_STEP = 1 / 64  # the smallest step of lam before the continuation gives up
FIRST_STEP = 0.25


def _column_map(n_sub: int, n_full: int) -> np.ndarray:
    """Full y columns of the smaller problem's y = [X_sub; lambda_sub]: X_sub's entries
    keep their places (the last block of S is appended after them), lambda_sub's follow
    lambda's start."""
    return np.r_[np.arange(n_sub), n_full + np.arange(n_sub)]


def from_fewer(planner, job, prob, P, bc, kw, u_max, speed_max, steps):
    """The solution of ``prob`` (the full set's problem, runtime parameters ``P``, right
    rows ``bc``) by the continuation of the module docstring, or None when it does not
    apply (fewer than two planned parameters, a smooth plan, a re-plan) or the smaller
    plan failed.  ``steps`` records every solve."""
    ends, plant = job.ends, job.plant
    if len(ends.planned) < 2 or job.smooth or job.start_state is not None:
        return None
    fewer = planner.end_conditions(plant, ends.planned[:-1], job.pvals, job.start,
                                   job.goal, None, job.tf)
    if fewer.planned != ends.planned[:-1]:
        return None
    sub = planner._solve_once(replace(job, ends=fewer), u_max, speed_max)
    steps.append((f"robust to {', '.join(fewer.planned)} first", sub.success, sub.message))
    if not sub.success or sub.solution is None:
        return None
    ocp = prob.ocp
    sub_prob = planner.problem(plant, fewer.planned, u_max is not None, False,
                               job.cost_form, job.sway, speed_max is not None)
    rows = fewer.linear.end_rows() if plant.position_dependent else None
    (_, _), (A_sub, b_sub) = sub_prob.ocp.boundary_conditions(job.start, job.goal,
                                                              job.pvals, None, rows)
    n_sub, n_full, m = sub_prob.ocp.nX, ocp.nX, ocp.m
    cols = _column_map(n_sub, n_full)
    s, Y_sub = sub.solution
    Y = np.zeros((len(s), m))
    Y[:, cols] = Y_sub
    free = np.zeros((n_full - n_sub, m))
    free[np.arange(n_full - n_sub), n_full + np.arange(n_sub, n_full)] = 1.0
    A0 = np.zeros((len(A_sub), m))
    A0[:, cols] = A_sub
    left, (A, b) = bc
    passive = (left, (np.vstack([A0, free]), np.r_[b_sub, np.zeros(len(free))]))
    sol = prob.solver.solve(s, Y, P, passive, **kw)
    steps.append(("the last block passive", sol.success, sol.message))
    if not sol.success:
        return sol
    gap = A @ sol.Y[-1] - b
    lam, done, step, last = FIRST_STEP, 0.0, FIRST_STEP, sol
    while True:
        sol = prob.solver.solve(last.s, last.Y, P, (left, (A, b + (1 - lam) * gap)), **kw)
        steps.append((f"end conditions lam={lam:.4g}", sol.success, sol.message))
        if sol.success:
            last, done = sol, lam
            if lam >= 1.0:
                return sol
            step = min(1.0, 2 * step)
            lam = min(1.0, done + step)
        else:
            step = (lam - done) / 2
            if step < MIN_STEP or time.perf_counter() > kw["deadline"]:
                return sol
            lam = done + step
