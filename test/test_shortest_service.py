"""The shortest move through the service body (ROS-free: plan_motion) and the request
conversions of its field."""
import pytest

from robust_traj.models.scenarios import load_scenario
from robust_traj.planning.shortest import PEAK_TOLERANCE
from robust_traj.service.motion import plan_motion
from robust_traj.service.request import MotionRequest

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


def test_shortest_field_round_trips_through_the_messages():
    pytest.importorskip("robust_traj_interfaces")
    from robust_traj_interfaces.msg import MotionRequest as MotionRequestMsg
    from robust_traj_interfaces.srv import PlanMotion
    from robust_traj.ros.convert import fill_request_msg, request_from_msg

    req = MotionRequest("crane", max_input=0.5, shortest=True)
    for msg in (MotionRequestMsg(), PlanMotion.Request()):
        back = request_from_msg(fill_request_msg(msg, req))
        assert back.shortest is True and back == req
