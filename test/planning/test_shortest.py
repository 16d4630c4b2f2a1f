"""The shortest move under a bound on |v| (planning/shortest_move.py): feasible at the duration
found, infeasible 1 % shorter; the bound estimate it brackets with is a lower bound."""
import math

import pytest

from robust_traj.errors import InputError
from robust_traj.models import Crane
from robust_traj.planning.shortest_move import PEAK_TOLERANCE, shortest_plan

PARAMS = {"L1": 0.47, "L2": 0.391, "m1": 0.192, "m2": 0.203, "g": 9.81, "tau": 0.002}
U_MAX, GOAL = 0.5, 0.3


def _need(planner, plant, robust, T):
    pvals = plant.parameter_vector(PARAMS)
    ends = planner.end_conditions(plant, robust, pvals, 0.0, GOAL)
    return planner.bound_needed(plant, ends, 0.0, GOAL, T, pvals)


class CountingPlanner:
    """The session's planner, counting the plans it is asked for (every other attribute
    is the planner's own)."""

    def __init__(self, planner):
        self.planner, self.plans = planner, 0

    def plan(self, *args, **kwargs):
        self.plans += 1
        return self.planner.plan(*args, **kwargs)

    def __getattr__(self, name):
        return getattr(self.planner, name)


def _check_shortest(planner, plant, robust):
    counting = CountingPlanner(planner)
    found = shortest_plan(counting, plant, PARAMS, u_max=U_MAX, goal=GOAL, robust=robust)
    assert found.success, found.summary()
    T, plan = found.duration, found.plan
    # on the 1 ms grid, feasible: converged, its own duration, peak within the bound
    assert abs(T * 1000 - round(T * 1000)) < 1e-6
    assert plan.success and plan.duration == pytest.approx(T)
    assert planner._peak(plan) <= U_MAX * (1 + PEAK_TOLERANCE)
    # the estimate is where the bound needed (the linear programme, computed again
    # here) falls to u_max on the 1 ms grid: 1 ms before it the bound needed is above
    assert abs(found.estimate * 1000 - round(found.estimate * 1000)) < 1e-6
    assert _need(planner, plant, robust, found.estimate) <= U_MAX
    assert _need(planner, plant, robust, found.estimate - 1e-3) > U_MAX
    # 1 ms shorter was refused
    assert found.refused == pytest.approx(T - 1e-3)
    # the plans it reports solving are the plans the planner was asked for
    assert found.evaluations == counting.plans > 0
    # the plan returned is one solved at the caller's tolerance (1e-6); every shorter
    # duration tried was refused (the last plan at each: a trial plan that converged
    # there and failed at 1e-6 counts as refused)
    final = [t for t in found.trials if t[0] == T and t[1]]
    assert final and final[-1][5] == 1e-6
    last = {}
    for t in found.trials:
        last[t[0]] = t
    assert not any(t[1] for d, t in last.items() if d < T)
    # 1 ms shorter: refused by the estimate or by a plan that failed there
    assert found.refused < found.estimate or not last[found.refused][1]
    # 1 % shorter is infeasible: the bound needed (a lower bound on the peak of any input
    # meeting the end conditions, linearised model) exceeds u_max, so plan() refuses it;
    # otherwise the planner must fail or exceed the bound there
    T99 = 0.99 * T
    if _need(planner, plant, robust, T99) > U_MAX:
        with pytest.raises(InputError) as exc:
            planner.plan(plant, PARAMS, goal=GOAL, duration=T99, robust=robust,
                         u_max=U_MAX)
        assert exc.value.field == "u_max"
    else:
        short = planner.plan(plant, PARAMS, goal=GOAL, duration=T99, robust=robust,
                             u_max=U_MAX, time_limit=10.0)
        assert not short.success or planner._peak(short) > U_MAX * (1 + PEAK_TOLERANCE)
    return found


def test_shortest_nominal_crane(planner):
    found = _check_shortest(planner, Crane(), ())
    # the rigid bound alone: 2 sqrt(D / u_max) is a hard floor
    assert found.duration >= 2 * math.sqrt(GOAL / U_MAX)


def test_shortest_robust_crane(planner):
    found = _check_shortest(planner, Crane(), ("L1",))
    # the planner reaches the nearly bang-bang plans close to the estimate's floor
    # (2.631 s against 2.630 s when written; the search before H_MIN stopped 1 % above)
    assert found.duration <= found.estimate * 1.002
    nominal = shortest_plan(planner, Crane(), PARAMS, u_max=U_MAX, goal=GOAL)
    # robustness to L1 costs time
    assert found.duration > nominal.duration


def test_t_max_bounds_every_plan_tried(planner):
    """``t_max`` ends the search with no plan, and no plan longer than it is solved: below
    the estimate none at all; just above it (the nominal crane's estimate 1.973 s, its
    shortest plan 1.974 s) only durations up to it, every one refused."""
    plant = Crane()
    est = shortest_plan(planner, plant, PARAMS, u_max=U_MAX, goal=GOAL).estimate
    below = shortest_plan(planner, plant, PARAMS, u_max=U_MAX, goal=GOAL, t_max=0.9 * est)
    assert not below.success and below.evaluations == 0 and below.plan is None
    near = shortest_plan(planner, plant, PARAMS, u_max=U_MAX, goal=GOAL, t_max=est + 4e-4)
    assert not near.success and near.plan is None and near.evaluations >= 1
    assert all(t[0] <= est + 4e-4 and not t[1] for t in near.trials), near.trials


def test_estimate_search_brackets_the_root_on_the_grid():
    """``estimate_bracket``: consecutive grid points around the root of a falling function
    shaped like log(bound needed / u_max), in a handful of evaluations."""
    from robust_traj.planning.shortest_move import estimate_bracket
    for root, k, floor in ((2.6304, 10.0, 1.549), (1.9727, 4.5, 1.549), (0.8, 3.0, 0.1),
                           (7.2345, 12.0, 1.0)):
        calls = []

        def f(T):
            calls.append(T)
            # convex in log T, steeper below the root, as the linear programme's bound
            x = math.log(root / T)
            return k * x + 2.0 * x * abs(x)

        lo, hi = estimate_bracket(f, floor, 1e-3)
        assert hi == pytest.approx(lo + 1e-3) and f(lo) > 0 >= f(hi)
        assert lo < root <= hi + 1e-12
        assert all(abs(T * 1000 - round(T * 1000)) < 1e-6 for T in calls)
        assert len(calls) <= 12, calls


@pytest.mark.parametrize("robust", [(), ("L1",)])
def test_estimate_is_a_lower_bound(planner, robust):
    """LP duality: the dual bound never exceeds the primal optimum, computed here with
    four times the pieces (a finer discretisation only lowers the primal towards the
    continuous optimum, which the dual bound must stay under)."""
    plant = Crane()
    pvals = plant.parameter_vector(PARAMS)
    ends = planner.end_conditions(plant, robust, pvals, 0.0, GOAL)
    for T in (2.0, 2.6, 3.2):
        lower, upper = ends.linear.min_peak(ends.distance_state, T)
        _, fine_upper = ends.linear.min_peak(ends.distance_state, T, pieces=1600)
        assert 0 < lower <= fine_upper * (1 + 1e-9) <= upper * (1 + 1e-6)
    # it falls as the move gets longer (a move can always wait at rest first)
    needs = [_need(planner, plant, robust, T) for T in (1.8, 2.2, 2.6, 3.0)]
    assert all(a > b for a, b in zip(needs, needs[1:]))


def test_a_loose_tolerance_bounds_the_peak_to_it(planner):
    """At tol 1e-2 the quartic reference overshoots the bound between the collocation
    points by more than 1e-6; the search holds the peak to the plan's tolerance instead
    (it used to refuse every duration)."""
    found = shortest_plan(planner, Crane(), PARAMS, u_max=U_MAX, goal=GOAL, tol=1e-2)
    assert found.success and found.plan.max_error <= 1e-2
    assert found.refused == pytest.approx(found.duration - 1e-3)
    assert planner._peak(found.plan) <= U_MAX * (1 + 1e-2)


def test_bad_input(planner):
    plant = Crane()
    with pytest.raises(InputError, match="duration"):
        shortest_plan(planner, plant, PARAMS, u_max=U_MAX, goal=GOAL, duration=2.0)
    with pytest.raises(InputError, match="goal"):
        shortest_plan(planner, plant, PARAMS, u_max=U_MAX, goal=0.0)
    with pytest.raises(InputError, match="u_max"):
        shortest_plan(planner, plant, PARAMS, u_max=-1.0, goal=GOAL)


def _cli(*args):
    import os
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[2]
    return subprocess.run([sys.executable, "-m", "robust_traj.apps.cli", *args],
                          capture_output=True, text=True, timeout=300, cwd=root,
                          env=dict(os.environ, PYTHONPATH=str(root)))


def test_cli_shortest_json():
    import json
    proc = _cli("plan", "crane", "--nominal", "--u-max", "0.5", "--shortest", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    sh = out["shortest"]
    assert out["duration_s"] == sh["duration_s"] and out["success"]
    assert sh["refused_s"] == pytest.approx(sh["duration_s"] - 1e-3)
    assert sh["estimate_s"] <= sh["duration_s"] and sh["evaluations"] >= 2
    assert out["v_max"] <= 0.5 * (1 + PEAK_TOLERANCE)


@pytest.mark.parametrize("args, field", [
    (["--shortest"], "--u-max"),
    (["--shortest", "--u-max", "0.5", "--tf", "3"], "--tf"),
])
def test_cli_shortest_bad_input(args, field):
    proc = _cli("plan", "crane", *args)
    assert proc.returncode == 2 and field in proc.stderr, proc.stderr


def test_shortest_shaped_moves():
    """The shortest shaped poly5 moves: within the bound at the duration found, over it
    (or shorter than the shaper's delay) 1 ms shorter; ZVD waits longer than ZV."""
    from robust_traj.shaping.shaped_plan import shaped_plan
    from robust_traj.studies.shortest_study import SHAPERS, shortest_shaped
    plant = Crane()
    found = {}
    for shaper in SHAPERS:
        T, plan, n = shortest_shaped(plant, PARAMS, 0.0, GOAL, shaper, "poly5", U_MAX)
        assert abs(T * 1000 - round(T * 1000)) < 1e-6 and plan.duration == T and n > 2
        with pytest.raises(InputError):
            shaped_plan(plant, PARAMS, 0.0, GOAL, round(T - 1e-3, 3), (shaper, "poly5"),
                        (), 1e-3, U_MAX)
        found[shaper] = T
    assert found["ZV"] < found["ZVD"]


def test_shortest_comparison_crane(planner):
    from robust_traj.studies.shortest_study import shortest_comparison, shortest_markdown
    result = shortest_comparison("crane", U_MAX, planner)
    robust, *shaped = result["rows"]
    assert [r["method"] for r in shaped] == ["ZV, poly5", "ZVD, poly5", "EI, poly5"]
    for r in shaped:
        assert r["saved_s"] == pytest.approx(r["duration_s"] - robust["duration_s"])
    assert "| ZVD, poly5 |" in shortest_markdown(result)
    # re-simulated: the robust plan ends at rest on its own model; every row has figures
    assert robust["residual"] < 1e-6
    assert all(r["worst_residual_20"] >= r["residual"] >= 0 for r in result["rows"])
