"""The shortest move through the service body (ROS-free: plan_motion) and the request
conversions of its field."""
import numpy as np
import pytest

from robust_traj.models.scenarios import load_scenario
from robust_traj.planning.shortest_move import PEAK_TOLERANCE
from robust_traj.service.motion import plan_motion
from robust_traj.service.request import MotionRequest
from robust_traj.simulation.simulate import simulate_compiled
from robust_traj.trajectory.rebuild import SampledReference

SCENARIOS = {n: load_scenario(n) for n in ("crane", "joint")}


def test_shortest_request_plans_the_shortest_move(planner):
    out = plan_motion(planner, MotionRequest("joint", max_input=3.0, shortest=True),
                      SCENARIOS)
    assert out.success, out.message
    T = out.plan.duration
    assert out.resolved.duration == T and out.resolved.shortest
    assert abs(T * 1000 - round(T * 1000)) < 1e-6
    assert out.samples.t[-1] == pytest.approx(T)
    assert planner._peak(out.plan) <= 3.0 * (1 + PEAK_TOLERANCE)
    assert "shortest" in out.message and f"in {T:g} s" in out.message
    assert out.resolved.as_request().shortest
    # 1 % shorter the same request with a fixed duration is refused
    short = plan_motion(planner, MotionRequest("joint", max_input=3.0, duration=0.99 * T),
                        SCENARIOS)
    assert not short.success


@pytest.mark.parametrize("fields, named", [
    (dict(shortest=True), "max_input"),
    (dict(shortest=True, max_input=0.5, duration=3.0), "duration"),
    (dict(shortest=True, max_input=0.5, method="zvd"), "method"),
])
def test_shortest_request_needs_a_bound(planner, fields, named):
    out = plan_motion(planner, MotionRequest("crane", **fields), SCENARIOS)
    assert not out.success and out.samples is None
    assert out.message.startswith(f"bad request: {named}"), out.message


def test_speed_bound_request_keeps_the_speed_within_it(planner):
    """``max_speed`` through the service body: the robust crane under 0.15 m/s in its
    3 s (the plan without the bound peaks at 0.189), the peak speed named in the
    message; a bound the rigid move cannot meet and a shaper with a speed bound are bad
    requests.  The cart's speed is measured on re-simulations, not taken from the
    planner: the plan's reference and the returned points (rebuilt as the plant node
    executes them, ``SampledReference``) through the model (compiled DOP853 steps,
    output every 0.25 ms).  Measured: 2.4e-6 below the bound, and 1.1e-5 above it for
    the 10 ms points' rebuild."""
    out = plan_motion(planner, MotionRequest("crane", uncertain_parameters=["L1"],
                                             max_speed=0.15), SCENARIOS)
    assert out.success, out.message
    assert out.plan.diagnostics.speed_bound_active is True
    plant, plan, samples = out.resolved.plant, out.plan, out.samples
    pvals = plant.parameter_vector(plan.parameters)
    x0 = plant.rest_state(out.resolved.start, pvals)
    runs = {"plan": simulate_compiled(plant, pvals, plan.v_poly, plan.duration, x0=x0,
                                      dt=2.5e-4, breakpoints=plan.v_poly.x),
            "points": simulate_compiled(plant, pvals, SampledReference(samples, False),
                                        samples.t[-1], x0=x0, dt=2.5e-4,
                                        breakpoints=samples.t)}
    speed = {k: float(np.max(np.abs(r.x[:, plant.velocity_index]))) for k, r in runs.items()}
    assert speed["plan"] <= 0.15 * (1 + 1e-5), speed
    assert speed["points"] <= 0.15 * (1 + 1e-4), speed
    assert speed["plan"] >= 0.15 * (1 - 1e-3), speed  # the bound is reached: it binds
    assert "|x'| <= 0.15 m/s" in out.message
    # the trajectory's velocities are the reference's integral, x' + tau a (the cart's
    # speed leads by the lag): within the bound but for tau max |a|
    tau = out.plan.parameters["tau"]
    lead = tau * max(abs(a) for a in out.samples.accelerations)
    assert max(abs(v) for v in out.samples.velocities) <= 0.15 + lead
    assert out.resolved.as_request().max_speed == 0.15
    for fields, named in ((dict(max_speed=0.09), "max_speed"),
                          (dict(max_speed=0.2, method="zvd"), "max_speed"),
                          (dict(max_speed=-1.0), "max_speed")):
        bad = plan_motion(planner, MotionRequest("crane", **fields), SCENARIOS)
        assert not bad.success and bad.samples is None
        assert bad.message.startswith(f"bad request: {named}"), bad.message


