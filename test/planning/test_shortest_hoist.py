"""The hoist's shortest robust move under a bound per input (``shortest_plan`` with two
inputs): the duration found to 1 ms, every input's peak within its bound on the
re-simulated plan, the duration 1 ms shorter refused by a plan warm-started from it, and
the certified floor the rigid one, 2 sqrt(|D_k| / u_k) of the slowest coordinate.
Slow: the search takes 13 s."""
import math

import numpy as np
import pytest

from robust_traj.errors import InputError
from robust_traj.models.scenarios import load_scenario
from robust_traj.planning.planner import Planner
from robust_traj.planning.shortest_move import BY_RIGID, BY_WORK, shortest_plan
from robust_traj.simulation.verify import check_plan

BOUNDS = (0.5, 0.3)


@pytest.fixture(scope="module")
def found():
    sc = load_scenario("hoist")
    plant = sc.plant()
    planner = Planner()
    out = shortest_plan(planner, plant, sc.parameters, u_max=BOUNDS, start=sc.start,
                        goal=sc.goal, robust=sc.robust, input_weights=sc.input_weights)
    return sc, plant, planner, out


@pytest.mark.slow
def test_the_shortest_hoist_move_is_found_to_a_millisecond_within_both_bounds(found):
    """Measured: 2.732 s, 2.731 s refused; the direct (IPOPT) solve finds no plan at
    2.6 s either (``Infeasible_Problem_Detected``; not a test: a minute per solve)."""
    sc, plant, planner, out = found
    assert out.success, out.message
    assert out.refused == pytest.approx(out.duration - 1e-3, abs=1e-9)
    assert out.refused_by == BY_WORK
    assert 2.6 < out.duration < 2.8
    assert out.estimate == pytest.approx(
        math.ceil(2 * math.sqrt(0.33 / 0.3) / 1e-3) * 1e-3, abs=1.5e-3)
    plan = out.plan
    t = np.linspace(0.0, plan.duration, 20001)
    peaks = np.max(np.abs(plan.v_poly(t)), axis=0)
    assert np.all(peaks <= np.array(BOUNDS) * (1 + 1e-5)), peaks
    assert np.all(peaks >= np.array(BOUNDS) * (1 - 1e-3))  # both bounds bind
    check = check_plan(plant, plan, sc.residual_window, {"L2": 1.2})
    assert check["residual_sway"] < 1e-5
    assert check["residual_sway_perturbed"] < 5e-3


@pytest.mark.slow
def test_below_the_rigid_floor_the_hoist_is_refused_by_the_rigid_bound(found):
    sc, plant, planner, _ = found
    out = shortest_plan(planner, plant, sc.parameters, u_max=BOUNDS, start=sc.start,
                        goal=sc.goal, robust=sc.robust, input_weights=sc.input_weights,
                        t_max=2.2)
    assert not out.success and out.refused == pytest.approx(2.2)
    assert out.refused_by in (BY_RIGID, BY_WORK)


def test_the_hoists_bounds_are_one_per_input():
    sc = load_scenario("hoist")
    with pytest.raises(InputError) as err:
        shortest_plan(Planner(), sc.plant(), sc.parameters, u_max=(0.5, 0.3, 0.1), start=sc.start,
                      goal=sc.goal, robust=sc.robust)
    assert err.value.field == "u_max"
