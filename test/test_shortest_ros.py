"""The shortest move through the real planner node (the session's ros_system)."""
from ros_support import call

from robust_traj.ros.convert import seconds


def test_shortest_through_the_node(ros_system):
    res = call(ros_system.node, ros_system.client,
               ros_system.request(plant="joint", max_input=3.0, shortest=True))
    assert res.success, res.message
    assert "shortest" in res.message
    T = seconds(res.trajectory.points[-1].time_from_start)
    assert abs(T * 1000 - round(T * 1000)) < 1e-6 and f"in {T:g} s" in res.message
    refused = call(ros_system.node, ros_system.client,
                   ros_system.request(plant="joint", shortest=True))
    assert not refused.success and "max_input" in refused.message
