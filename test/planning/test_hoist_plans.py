"""Plans of the hoist (two inputs: the cart's and the cable's acceleration references)
against computations that share none of the indirect planner's numerics.

* The direct transcription (Hermite-Simpson + IPOPT, ``planning.direct``) at beta = 0
  and beta > 0, unbounded and with a bound per input: the same cost and effort to 1e-4
  and the same references v(t) in L2 (each input's), to tolerances set from the measured
  agreement with a margin.  Measured (N_INTERVALS = 300, relative; ``-s`` prints them):

      case                     cost      effort    v_cart L2   v_hoist L2
      hoist-nominal            1.5e-8    1.5e-8    5.5e-4      6.2e-4
      hoist-robust-L2          9.4e-8    9.4e-8    1.1e-3      4.3e-4
      hoist-robust-L2-beta20   3.0e-9    1.1e-6    3.4e-3      4.7e-4
      hoist-robust-L2-bounded  7.7e-7    7.7e-7    1.0e-3      4.4e-4   (|v| <= 0.5, 0.25)

  IPOPT takes a minute or more per case on the ten-state hoist: the cases are slow.

* S(tf) = 0 by finite differences of the re-simulated plant (``fd_support``: the model's
  own right-hand side at L2 (1 +- 1e-4), no sensitivity equation).
"""
import numpy as np
import pytest

from robust_traj.models.scenarios import load_scenario
from robust_traj.planning.direct import solve_direct
from robust_traj.planning.guesses import lag_layer
from robust_traj.planning.planner import Planner

from fd_support import end_ratios
from test_direct import l2_relative

COST_TOL = 1e-4
N_INTERVALS = 300

# id: (robust, u_max, beta, v L2 tolerance)
CASES = {
    "hoist-nominal": ((), None, 0.0, 5e-3),
    "hoist-robust-L2": (("L2",), None, 0.0, 5e-3),
    "hoist-robust-L2-beta20": (("L2",), None, 20.0, 1e-2),
    "hoist-robust-L2-bounded": (("L2",), (0.5, 0.25), 0.0, 1e-2),
}


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("hoist")


@pytest.fixture(scope="module")
def planner():
    return Planner()


def _plan(planner, sc, robust, u_max, beta):
    plant = sc.plant()
    plan = planner.plan(plant, sc.parameters, start=sc.start, goal=sc.goal,
                        duration=sc.duration, robust=robust, u_max=u_max, beta=beta,
                        input_weights=sc.input_weights)
    assert plan.success, plan.message
    return plant, plan


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_the_direct_solve_finds_the_same_hoist_plan(planner, scenario, case):
    robust, u_max, beta, v_tol = CASES[case]
    plant, plan = _plan(planner, scenario, robust, u_max, beta)
    pvals = plant.parameter_vector(scenario.parameters)
    ocp = planner.problem(plant, plan.diagnostics.robust_planned, u_max is not None).ocp
    direct = solve_direct(ocp, pvals, scenario.start, scenario.goal, scenario.duration,
                          beta=beta, u_max=u_max, n_intervals=N_INTERVALS,
                          layer=lag_layer(plant, pvals),
                          input_weights=scenario.input_weights)
    assert direct.success, direct.message
    assert direct.v.shape == (len(direct.t), 2)
    rel_cost = abs(direct.cost - plan.cost) / plan.cost
    rel_effort = abs(direct.effort - plan.effort) / plan.effort
    ref = plan.reference(direct.t)
    l2 = [l2_relative(direct.t, direct.v[:, k], ref[:, k]) for k in range(2)]
    print(f"\n{case}: cost {rel_cost:.2e}, effort {rel_effort:.2e}, "
          f"v L2 {l2[0]:.2e} {l2[1]:.2e}")
    assert rel_cost <= COST_TOL and rel_effort <= COST_TOL, (plan.cost, direct.cost)
    assert max(l2) <= v_tol, l2
    if beta > 0:
        assert direct.cost > direct.effort * (1 + 1e-6)
    if u_max is not None:
        assert np.all(np.max(np.abs(direct.v), axis=0) <= np.array(u_max) * (1 + 1e-8))
        assert plan.diagnostics.bound_active


def test_the_robust_hoist_plan_ends_with_zero_finite_difference_sensitivity(
        planner, scenario):
    """L2's finite-difference sensitivity at tf, relative to its peak during the move:
    below 1e-6 for the robust plan; the nominal plan of the same move leaves it of order
    one (so the measure is not vacuous)."""
    plant, robust = _plan(planner, scenario, ("L2",), None, 0.0)
    _, nominal = _plan(planner, scenario, (), None, 0.0)
    assert end_ratios(plant, robust, ["L2"])["L2"] < 1e-6
    assert end_ratios(plant, nominal, ["L2"])["L2"] > 0.05


def test_the_hoists_end_conditions_are_decided_along_the_move(planner, scenario):
    """At rest the hoist is a pendulum of constant length, on which the encoder offset dL
    only shifts the frequencies as L2 does; along the move it does not.  Decided along
    the move, dL adds 4 conditions of its own after L2, and m2 none after m1 (the masses
    enter only through m2 / (m1 + m2)).  Both decisions checked by finite differences of
    the re-simulated plant (dL at 0.05 m, so that its relative step is not zero): the
    L2-robust plan leaves dL's sensitivity at tf of the order of its peak, the m1-robust
    plan leaves m2's at zero."""
    params = dict(scenario.parameters, dL=0.05)
    plant = scenario.plant()
    pvals = plant.parameter_vector(params)
    ends = planner.end_conditions(plant, ("L2", "dL"), pvals, scenario.start,
                                  scenario.goal, tf=scenario.duration)
    assert ends.planned == ("L2", "dL") and ends.conditions == {"L2": 4, "dL": 4}
    ends = planner.end_conditions(plant, ("m1", "m2"), pvals, scenario.start,
                                  scenario.goal, tf=scenario.duration)
    assert ends.redundant == ("m2",)
    kw = dict(start=scenario.start, goal=scenario.goal, duration=scenario.duration,
              input_weights=scenario.input_weights)
    by_l2 = planner.plan(plant, params, robust=("L2",), **kw)
    by_m1 = planner.plan(plant, params, robust=("m1",), **kw)
    assert by_l2.success and by_m1.success
    assert end_ratios(plant, by_l2, ["dL"])["dL"] > 0.1
    assert end_ratios(plant, by_m1, ["m2"])["m2"] < 1e-6


def test_a_set_the_solver_misses_from_the_guess_is_reached_from_the_smaller_one(
        planner, scenario):
    """Robust to L2 and dL (eight end conditions, five times the effort of L2's alone):
    Newton fails from the rigid guess and the plan is reached by continuation in the end
    conditions from the plan robust to L2 (``robust_continuation``; 13 steps, effort
    0.558).  Checked without
    the continuation's numerics: dL's finite-difference sensitivity at tf is zero too
    (dL at 0.05 m), and the effort is the direct (IPOPT) solve's, 0.471798 (150
    intervals; the slow cross-check)."""
    params = dict(scenario.parameters, dL=0.05)
    plant = scenario.plant()
    plan = planner.plan(plant, params, robust=("L2", "dL"), start=scenario.start,
                        goal=scenario.goal, duration=scenario.duration,
                        input_weights=scenario.input_weights)
    assert plan.success, plan.message
    assert [s[0] for s in plan.continuation][:3] == ["direct", "robust to L2 first",
                                                      "the last block passive"]
    assert plan.continuation[-1][0] == "end conditions lam=1"
    ratios = end_ratios(plant, plan, ["L2", "dL"])
    assert ratios["L2"] < 1e-6 and ratios["dL"] < 1e-6, ratios
    assert 0.4 < plan.effort < 0.7  # measured 0.558 at dL = 0.05 m


@pytest.mark.slow
def test_the_continued_plan_is_the_direct_solves(planner, scenario):
    """The (L2, dL) plan's effort against IPOPT's on 150 intervals (measured 1e-5
    relative: 0.4717941 against 0.4717984)."""
    plant = scenario.plant()
    pvals = plant.parameter_vector(scenario.parameters)
    plan = planner.plan(plant, scenario.parameters, robust=("L2", "dL"),
                        start=scenario.start, goal=scenario.goal,
                        duration=scenario.duration, input_weights=scenario.input_weights)
    ocp = planner.problem(plant, ("L2", "dL")).ocp
    direct = solve_direct(ocp, pvals, scenario.start, scenario.goal, scenario.duration,
                          n_intervals=150, layer=lag_layer(plant, pvals),
                          input_weights=scenario.input_weights)
    assert plan.success and direct.success
    assert abs(direct.effort - plan.effort) / plan.effort < 1e-4
