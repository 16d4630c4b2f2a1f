"""Cross-check of the indirect (Pontryagin / TPBVP) planner against an independent direct
transcription (Hermite-Simpson collocation + IPOPT, ``robust_traj.planning.direct``):
both must find the same optimum, the same cost and effort to 1e-4 and the same reference
v(t) in L2, to a tolerance per case set from the measured agreement with a margin.

The direct method's reference converges slowly where it jumps, in the boundary layers
of width tau at both ends (most of the L2 difference sits in the last few intervals
before tf, and it falls as the direct mesh is refined), so the plans whose reference
jumps at the ends are compared to 3e-3..1e-2 and the smooth ones (``smooth=True``:
the reference starts and ends at zero) to 1e-5..2e-4.  Measured (N_INTERVALS = 300, relative;
`.venv/bin/python -m pytest test/test_direct.py -s` prints them):

    case                      cost      v(t) L2
    crane-nominal             2.5e-8    5.4e-4
    crane-robust-L1           7.9e-8    1.05e-3
    crane-robust-L1-beta20    2.0e-9    3.1e-3
    crane-robust-L1-smooth    1.2e-7    1.6e-6
    beam-nominal              1.9e-7    6.8e-4
    beam-robust-m_p           3.8e-6    1.7e-3
    beam-robust-m_p-smooth    2.0e-5    4.4e-5
    joint-nominal             2.9e-10   5.3e-5
    joint-robust-k            1.3e-8    2.2e-4
    joint-robust-k-bounded    9.6e-7    2.7e-4
"""
import numpy as np
import pytest

from robust_traj.models import Beam, Crane, Joint
from robust_traj.planning.direct import solve_direct
from robust_traj.planning.planner import Planner

COST_TOL = 1e-4    # relative, cost and effort (worst measured 2.0e-5, the smooth beam)
N_INTERVALS = 300  # uniform part of the mesh; graded towards both ends by the lag tau

# id: (plant factory, start, goal, duration, robust, u_max, planner options, v L2 tol)
CASES = {
    "crane-nominal": (Crane, 0.0, 0.3, 3.0, (), None, {}, 3e-3),
    "crane-robust-L1": (Crane, 0.0, 0.3, 3.0, ("L1",), None, {}, 5e-3),
    "crane-robust-L1-beta20": (Crane, 0.0, 0.3, 3.0, ("L1",), None, {"beta": 20.0}, 1e-2),
    "crane-robust-L1-smooth": (Crane, 0.0, 0.3, 3.0, ("L1",), None, {"smooth": True}, 1e-5),
    "beam-nominal": (lambda: Beam(1), 0.0, 0.4, 1.0, (), None, {}, 3e-3),
    "beam-robust-m_p": (lambda: Beam(1), 0.0, 0.4, 1.0, ("m_p",), None, {}, 5e-3),
    "beam-robust-m_p-smooth": (lambda: Beam(1), 0.0, 0.4, 1.0, ("m_p",), None,
                               {"smooth": True}, 2e-4),
    "joint-nominal": (Joint, 0.1, 0.0, 2.0, (), None, {}, 3e-4),
    "joint-robust-k": (Joint, 0.1, 0.0, 3.75, ("k",), None, {}, 1e-3),
    "joint-robust-k-bounded": (Joint, 0.1, 0.0, 3.75, ("k",), 2.5, {}, 1e-3),
}


@pytest.fixture(scope="module")
def indirect_planner():
    return Planner()


def _layer(plant, pvals):
    return pvals[plant.parameter_names.index("tau")] if plant.lag else None


def l2_relative(t, v, v_ref):
    """||v - v_ref|| / ||v_ref|| in L2 over the move, by Simpson's rule on the direct
    method's interleaved grid (t_0, t_1/2, t_1, ...)."""
    h = t[2::2] - t[0:-1:2]

    def simpson(y):
        return float(np.sum(h / 6 * (y[0:-1:2] + 4 * y[1::2] + y[2::2])))
    return np.sqrt(simpson((v - v_ref) ** 2) / simpson(v_ref ** 2))


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_direct_matches_indirect(indirect_planner, case):
    make, start, goal, duration, robust, u_max, options, v_tol = CASES[case]
    plant = make()
    pvals = plant.parameter_vector()
    plan = indirect_planner.plan(plant, None, start=start, goal=goal, duration=duration,
                                 robust=robust, u_max=u_max, **options)
    assert plan.success, plan.message

    smooth = options.get("smooth", False)
    beta = options.get("beta", 0.0)
    ocp = indirect_planner.problem(plant, robust, u_max is not None, smooth).ocp
    eps = plan.options["smooth_time"] ** 2 if smooth else 1.0
    direct = solve_direct(ocp, pvals, start, goal, duration, beta=beta, u_max=u_max, eps=eps,
                          n_intervals=N_INTERVALS, layer=_layer(plant, pvals))
    assert direct.success, direct.message

    rel = abs(direct.cost - plan.cost) / abs(plan.cost)
    rel_effort = abs(direct.effort - plan.effort) / abs(plan.effort)
    v_l2 = l2_relative(direct.t, direct.v, plan.reference(direct.t))
    print(f"\n{case}: cost {rel:.2e}, effort {rel_effort:.2e}, v L2 {v_l2:.2e}")
    assert rel <= COST_TOL, (f"{case}: indirect cost {plan.cost:.8g}, direct {direct.cost:.8g}, "
                             f"relative difference {rel:.2e}")
    assert rel_effort <= COST_TOL, (case, plan.effort, direct.effort)
    assert v_l2 <= v_tol, f"{case}: v(t) differs by {v_l2:.2e} in L2 (relative)"
    if beta == 0 and not smooth:  # without a sway or jerk term the cost is the effort
        assert direct.effort == pytest.approx(direct.cost, rel=1e-12)
    else:
        assert direct.cost > direct.effort * (1 + 1e-6)
    # the direct solution meets its own end conditions and hard bound
    np.testing.assert_allclose(direct.X[0], ocp.boundary_state(start, pvals), atol=1e-8)
    np.testing.assert_allclose(direct.X[-1], ocp.boundary_state(goal, pvals), atol=1e-8)
    assert direct.t[0] == 0.0 and direct.t[-1] == pytest.approx(duration)
    if u_max is not None:
        assert np.max(np.abs(direct.v)) <= u_max * (1 + 1e-8)
    if smooth:  # the smooth reference starts and ends at zero in both methods
        assert abs(direct.v[0]) < 1e-8 and abs(direct.v[-1]) < 1e-8
