"""The shortest move through the real planner node (the session's ros_system)."""
import pytest
from ros_support import call

from robust_traj.service.request import MotionRequest

from robust_traj.ros.convert import seconds


def test_shortest_through_the_node(ros_system):
    res = call(ros_system.node, ros_system.client,
               ros_system.request(plant="joint", max_input=3.0, shortest=True))
    assert res.success, res.message
    assert "shortest" in res.message
    T = seconds(res.trajectory.points[-1].time_from_start)
    assert abs(T * 1000 - round(T * 1000)) < 1e-6 and f"in {T:g} s" in res.message
    # how 1 ms shorter was refused (the estimate, for the joint)
    assert f"shortest: {T - 1e-3:g} s refused: " in res.message, res.message
    refused = call(ros_system.node, ros_system.client,
                   ros_system.request(plant="joint", shortest=True))
    assert not refused.success and "max_input" in refused.message


def test_speed_bound_through_the_node(ros_system):
    res = call(ros_system.node, ros_system.client,
               ros_system.request(plant="crane", uncertain_parameters=["L1"],
                                  max_speed=0.15))
    assert res.success, res.message
    assert "|x'| <= 0.15" in res.message
    # the points' velocities lead the cart's speed by the lag (0.002 s) times |a|
    lead = 0.002 * max(abs(p.accelerations[0]) for p in res.trajectory.points)
    assert max(abs(p.velocities[0]) for p in res.trajectory.points) <= 0.15 + lead
    refused = call(ros_system.node, ros_system.client,
                   ros_system.request(plant="crane", max_speed=0.09))
    assert not refused.success and refused.message.startswith("bad request: max_speed")


def test_shortest_field_round_trips_through_the_messages():
    pytest.importorskip("robust_traj_interfaces")
    from robust_traj_interfaces.msg import MotionRequest as MotionRequestMsg
    from robust_traj_interfaces.srv import PlanMotion
    from robust_traj.ros.convert import fill_request_msg, request_from_msg

    req = MotionRequest("crane", max_input=0.5, shortest=True)
    for msg in (MotionRequestMsg(), PlanMotion.Request()):
        back = request_from_msg(fill_request_msg(msg, req))
        assert back.shortest is True and back == req


def test_max_speed_field_round_trips_through_the_messages():
    pytest.importorskip("robust_traj_interfaces")
    from robust_traj_interfaces.msg import MotionRequest as MotionRequestMsg
    from robust_traj_interfaces.srv import PlanMotion
    from robust_traj.ros.convert import fill_request_msg, request_from_msg

    req = MotionRequest("crane", max_input=0.5, shortest=True, max_speed=0.2)
    for msg in (MotionRequestMsg(), PlanMotion.Request()):
        back = request_from_msg(fill_request_msg(msg, req))
        assert back.max_speed == 0.2 and back == req
