"""The planner on the damped crane (``Crane(damping=True)``): it uses the damping through
the model's expressions, and without the option nothing changes.  Every residual is
re-simulated through the nonlinear model (compiled RK, 0.25 ms), on the damped plant."""
import numpy as np
import pytest

from robust_traj.models import Crane, Joint
from robust_traj.simulation.verify import sway_peaks

CRANE = dict(start=0.0, goal=0.3, duration=3.0)
DAMPED = {"c1": 0.035, "c2": 0.004}  # N m s/rad: zeta 0.0200 and 0.0702
WINDOW = 3.0


def residual(plant, pvals, plan):
    return sway_peaks(plant, pvals, plan, WINDOW, "physical")["residual_peak"]


@pytest.fixture(scope="module")
def damped():
    c = Crane(damping=True)
    return c, c.parameter_vector(DAMPED)


def test_without_damping_the_plan_is_bit_identical(planner):
    """Crane(damping=False) is the undamped crane: the same problem, the same plan (effort
    and v(t) to 0 difference); Crane(damping=True) with c1 = c2 = 0 plans the same move
    to round-off (effort within 1e-9 relative, v within 1e-7 of its peak)."""
    a = planner.plan(Crane(), **CRANE, robust=("L1",))
    b = planner.plan(Crane(damping=False), **CRANE, robust=("L1",))
    assert a.success and b.success
    assert a.effort == b.effort
    assert np.array_equal(a.t, b.t) and np.array_equal(a.v, b.v)
    t = np.linspace(0, 3.0, 3001)
    assert np.array_equal(a.v_poly(t), b.v_poly(t))
    z = planner.plan(Crane(damping=True), **CRANE, robust=("L1",))
    assert z.success
    assert z.effort == pytest.approx(a.effort, rel=1e-9)
    assert np.max(np.abs(z.v_poly(t) - a.v_poly(t))) < 1e-7 * np.max(np.abs(a.v))


@pytest.mark.slow
def test_damped_plan_on_the_damped_plant(planner, damped):
    """On the crane with c1 = 0.035, c2 = 0.004 (2.0 % and 7.0 % damping): the plans made
    on the damped model leave < 1e-5 m of residual sway (measured: nominal and robust to
    L1, 5e-12 and 6e-12 m), the undamped model's plans leave more (measured 1.9 mm and
    0.21 mm: the damping changes the sway during the move); the robust damped plan stays
    robust to L1 + 20 % on the damped plant (measured 1.36 mm against the nominal damped
    plan's 6.13 mm; at most a third)."""
    c, p = damped
    out = {}
    for robust in ((), ("L1",)):
        plan = planner.plan(c, DAMPED, **CRANE, robust=robust)
        undamped = planner.plan(Crane(), **CRANE, robust=robust)
        assert plan.success, plan.message
        r_d, r_u = residual(c, p, plan), residual(c, p, undamped)
        out[robust] = plan
        print(f"robust {robust}: damped plan {r_d:.3g} m, undamped plan {r_u:.3g} m "
              f"on the damped plant")
        assert r_d < 1e-5
        assert r_u > 10 * r_d and r_u > 1e-5
    p20 = c.parameter_vector({**DAMPED, "L1": 0.47 * 1.2})
    r_nom = sway_peaks(c, p20, out[()], WINDOW, "physical")["residual_peak"]
    r_rob = sway_peaks(c, p20, out[("L1",)], WINDOW, "physical")["residual_peak"]
    print(f"L1 + 20 %: nominal {r_nom:.3g} m, robust {r_rob:.3g} m")
    assert r_rob * 3 <= r_nom


@pytest.mark.slow
def test_damped_joint_plan_on_the_damped_joint(planner):
    """The elastic joint (k = 1, J1 = J2 = 1) with c = 0.0283 (zeta 0.02), 0.1 -> 0 rad in
    2 s: the damped model's plan leaves < 1e-8 rad of residual deflection on the damped
    plant (measured 1e-10 rad), the undamped model's more (0.0069 rad)."""
    j = Joint(damping=True)
    p = j.parameter_vector({"c": 0.0283})
    move = dict(start=0.1, goal=0.0, duration=2.0)
    plan = planner.plan(j, {"c": 0.0283}, **move)
    undamped = planner.plan(Joint(), **move)
    assert plan.success and undamped.success
    r_d = sway_peaks(j, p, plan, WINDOW, "deflection")["residual_peak"]
    r_u = sway_peaks(j, p, undamped, WINDOW, "deflection")["residual_peak"]
    print(f"joint: damped plan {r_d:.3g} rad, undamped plan {r_u:.3g} rad")
    assert r_d < 1e-8 and r_u > 100 * r_d
