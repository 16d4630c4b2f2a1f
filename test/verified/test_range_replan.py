"""A range re-plan (``plan_over_range(start_state=)``): every sampled plant starts where
the running plan left it at the switch.  Checked independently of the range planner's
own re-simulation: the spliced move (the running plan's reference up to t_s, then the
range re-plan's) re-simulated by solve_ivp on the numeric right-hand side
(``test/planning/splice_support``) at 9 values across the range stays within the
tolerance (with the grid's 1e-3 relative slack of a continuous maximum between grid
points)."""
import numpy as np
import pytest

from robust_traj.models.scenarios import load_scenario
from robust_traj.planning.planner import Planner
from robust_traj.planning.start_state import StartState
from robust_traj.verified.range_planner import plan_over_range

from splice_support import residual, simulate_spliced

pytestmark = pytest.mark.slow  # 7 s: 41 re-plans' start states and 41 re-simulations


def test_the_crane_range_replan_holds_its_tolerance_over_the_whole_move():
    sc = load_scenario("crane")
    plant = sc.plant()
    planner = Planner()
    first = planner.plan(plant, sc.parameters, start=0.0, goal=0.3, duration=3.0,
                         robust=("L1",))
    st = StartState.from_plan(plant, first, 1.2)
    tol = 1e-3
    out = plan_over_range(plant, sc.parameters, {"L1": 0.2}, tol, start=0.0, goal=0.5,
                          duration=2.5, window=sc.residual_window, start_state=st,
                          time_limit=600)
    assert out.success, out.message
    assert out.plan.start_state is st
    pv = plant.parameter_vector(sc.parameters)
    j = plant.parameter_names.index("L1")
    Ps = []
    for f in np.linspace(0.8, 1.2, 9):
        p = pv.copy()
        p[j] *= f
        Ps.append(p)
    t, X = simulate_spliced(plant, Ps, first, 1.2, out.plan, sc.residual_window, rtol=1e-9)
    res = [residual(plant, t, X[k], p, 3.7) for k, p in enumerate(Ps)]
    assert max(res) <= tol * (1 + 1e-3), res
    end = X[0][np.searchsorted(t, 3.7)]
    assert abs(end[plant.position_index] - 0.5) < 1e-6
