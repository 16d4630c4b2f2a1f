"""Cross-check of the indirect (Pontryagin / TPBVP) planner against an independent direct
transcription (Hermite-Simpson collocation + IPOPT, ``robust_traj.planning.direct``):
both must find the same optimal cost to within 0.5 %."""
import numpy as np
import pytest

from robust_traj.models import Beam, Crane, Joint
from robust_traj.planning.direct import solve_direct
from robust_traj.planning.planner import Planner

REL_TOL = 5e-3
N_INTERVALS = 150  # uniform part of the mesh; graded towards both ends by the lag tau

# id: (plant factory, start, goal, duration, robust, u_max)
CASES = {
    "crane-nominal": (Crane, 0.0, 0.3, 3.0, (), None),
    "crane-robust-L1": (Crane, 0.0, 0.3, 3.0, ("L1",), None),
    "beam-nominal": (lambda: Beam(1), 0.0, 0.4, 1.0, (), None),
    "beam-robust-m_p": (lambda: Beam(1), 0.0, 0.4, 1.0, ("m_p",), None),
    "joint-nominal": (Joint, 0.1, 0.0, 2.0, (), None),
    "joint-robust-k": (Joint, 0.1, 0.0, 3.75, ("k",), None),
    "joint-robust-k-bounded": (Joint, 0.1, 0.0, 3.75, ("k",), 2.5),
}


@pytest.fixture(scope="module")
def indirect_planner():
    return Planner()


def _layer(plant, pvals):
    return pvals[plant.parameter_names.index("tau")] if plant.lag else None


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_direct_matches_indirect_cost(indirect_planner, case):
    make, start, goal, duration, robust, u_max = CASES[case]
    plant = make()
    pvals = plant.parameter_vector()
    plan = indirect_planner.plan(plant, None, start=start, goal=goal, duration=duration,
                                 robust=robust, u_max=u_max)
    assert plan.success, plan.message

    ocp = indirect_planner.problem(plant, robust, u_max is not None, False).ocp
    direct = solve_direct(ocp, pvals, start, goal, duration, u_max=u_max,
                          n_intervals=N_INTERVALS, layer=_layer(plant, pvals))
    assert direct.success, direct.message

    rel = abs(direct.cost - plan.cost) / abs(plan.cost)
    assert rel <= REL_TOL, (f"{case}: indirect cost {plan.cost:.8g}, direct {direct.cost:.8g}, "
                            f"relative difference {rel:.2e}")
    # without a sway term the cost is the effort
    assert direct.effort == pytest.approx(direct.cost, rel=1e-12)
    # the direct solution meets its own end conditions and hard bound
    np.testing.assert_allclose(direct.X[0], ocp.boundary_state(start, pvals), atol=1e-8)
    np.testing.assert_allclose(direct.X[-1], ocp.boundary_state(goal, pvals), atol=1e-8)
    assert direct.t[0] == 0.0 and direct.t[-1] == pytest.approx(duration)
    if u_max is not None:
        assert np.max(np.abs(direct.v)) <= u_max * (1 + 1e-8)
