"""The planner on the damped beam (Rayleigh c_M, c_K) and the damped hoist (c1, c2): without
the option the plans are those of before (bit-identical), with it and zero damping the
same to round-off, and the damped model's plans leave less residual on the damped plant
than the undamped model's.  Residuals re-simulated through the nonlinear model
(``simulation.verify.sway_peaks``)."""
import numpy as np
import pytest

from robust_traj.models import Beam, Hoist
from robust_traj.models.scenarios import load_scenario
from robust_traj.simulation.verify import sway_peaks

BEAM_MOVE = dict(start=0.0, goal=0.4, duration=1.0)  # the beam scenario's
# zeta 0.020 and 0.050 on the beam's 1.53 and 14.3 Hz (damping_for_ratios)
BEAM_DAMPING = {"c_M": 0.2857, "c_K": 0.001075}
HOIST_DAMPING = {"c1": 0.03, "c2": 0.01}  # zeta 0.018 and 0.11 at 0.47 m


def hoist_move():
    sc = load_scenario("hoist")
    return dict(start=sc.start, goal=sc.goal, duration=sc.duration)


@pytest.mark.parametrize("make,move,robust", [
    (lambda **kw: Beam(**kw), BEAM_MOVE, ("m_p",)),
    (lambda **kw: Hoist(**kw), None, ())], ids=["beam", "hoist"])
def test_without_damping_the_plan_is_bit_identical(planner, make, move, robust):
    """damping=False: the same plan as the model of before (v(t) to 0 difference); damping
    on with zero values: the same move to round-off (effort within 1e-9 relative, v within
    1e-7 of its peak)."""
    move = move or hoist_move()
    a = planner.plan(make(), **move, robust=robust)
    b = planner.plan(make(damping=False), **move, robust=robust)
    z = planner.plan(make(damping=True), **move, robust=robust)
    assert a.success and b.success and z.success
    assert a.effort == b.effort and np.array_equal(a.t, b.t) and np.array_equal(a.v, b.v)
    assert z.effort == pytest.approx(a.effort, rel=1e-9)
    assert np.max(np.abs(np.asarray(z.v) - np.asarray(a.v))) < 1e-7 * np.max(np.abs(a.v))


@pytest.mark.parametrize("robust", [(), ("m_p",)])
def test_damped_beam_plan_on_the_damped_beam(planner, robust):
    """The beam with zeta 2 % and 5 % (c_M = 0.2857 1/s, c_K = 1.075 ms), 0.4 m in 1 s: the
    damped model's plans leave < 1e-8 m of tip residual on the damped plant (measured 2e-12
    and 4e-12 m), the undamped model's more (6.2 mm nominal, 0.48 mm robust to m_p)."""
    b = Beam(damping=True)
    p = b.parameter_vector(BEAM_DAMPING)
    plan = planner.plan(b, BEAM_DAMPING, **BEAM_MOVE, robust=robust)
    undamped = planner.plan(Beam(), **BEAM_MOVE, robust=robust)
    assert plan.success and undamped.success
    r_d = sway_peaks(b, p, plan, 2.0, "tip")["residual_peak"]
    r_u = sway_peaks(b, p, undamped, 2.0, "tip")["residual_peak"]
    print(f"beam {robust}: damped plan {r_d:.3g} m, undamped plan {r_u:.3g} m")
    assert r_d < 1e-8 and r_u > 1e4 * r_d


@pytest.mark.slow
def test_damped_hoist_plan_on_the_damped_hoist(planner):
    """The hoist scenario's move (0.3 m, 0.8 -> 0.47 m of cable in 3 s) on the hoist with
    c1 = 0.03, c2 = 0.01: the damped model's plan leaves < 1e-8 m on the damped plant
    (measured 2e-11 m), the undamped model's 2.2 mm."""
    h = Hoist(damping=True)
    p = h.parameter_vector(HOIST_DAMPING)
    plan = planner.plan(h, HOIST_DAMPING, **hoist_move())
    undamped = planner.plan(Hoist(), **hoist_move())
    assert plan.success and undamped.success
    r_d = sway_peaks(h, p, plan, 3.0, "physical")["residual_peak"]
    r_u = sway_peaks(h, p, undamped, 3.0, "physical")["residual_peak"]
    print(f"hoist: damped plan {r_d:.3g} m, undamped plan {r_u:.3g} m")
    assert r_d < 1e-8 and r_u > 1e4 * r_d
