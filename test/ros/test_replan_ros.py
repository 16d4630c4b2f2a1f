"""Re-plans through a real planner_node: from a plan it answered, by its id (the new
trajectory starts where the first one's reference is at the switch), from a measured
state, and an unknown id refused."""
from __future__ import annotations

import math

import pytest

from ros_support import call, spin_until

from robust_traj.ros.convert import samples_from_msg
from robust_traj.trajectory.rebuild import SampledReference

pytestmark = pytest.mark.ros
T_S = 1.2


def ask(system, **fields):
    return call(system.node, system.client, system.request(**fields))


@pytest.fixture(scope="module")
def first(ros_system):
    res = ask(ros_system, plant="crane", uncertain_parameters=["L1"], goal_position=0.3,
              duration=3.0)
    assert res.success, res.message
    assert math.isnan(res.switch_time) and list(res.start_state_names) == []
    return res


def test_replan_from_an_answered_plan(ros_system, first):
    """PlanMotion with from_plan_id of an answered plan: success; its first point is the
    first trajectory's reference at from_time (position and velocity within 1e-6); the
    response and the Plan message's resolved request carry the re-plan."""
    res = ask(ros_system, plant="crane", uncertain_parameters=["L1"], goal_position=0.5,
              duration=2.5, from_plan_id=first.plan_id, from_time=T_S)
    assert res.success, res.message
    p, w, _ = SampledReference(samples_from_msg(first.trajectory), False).state(T_S)
    point = res.trajectory.points[0]
    assert point.positions[0] == pytest.approx(p, abs=1e-6)
    assert point.velocities[0] == pytest.approx(w, abs=1e-6)
    assert res.switch_time == pytest.approx(T_S)
    assert len(res.start_state_names) == len(res.start_state_values) > 0
    assert res.predicted_residual_sway < 1e-5
    plan = spin_until(ros_system.node, lambda: next(
        (m for m in ros_system.plans if m.plan_id == res.plan_id), None), 10.0)
    assert plan is not None
    assert plan.resolved.from_plan_id == first.plan_id
    assert plan.resolved.from_time == pytest.approx(T_S)
    assert plan.request.from_plan_id == first.plan_id
    assert list(plan.resolved.start_state_names) == list(res.start_state_names)


def test_replan_from_an_unknown_id_is_refused(ros_system):
    from robust_traj_interfaces.srv import PlanMotion
    res = ask(ros_system, plant="crane", goal_position=0.5, from_plan_id="no-such-plan",
              from_time=1.0)
    assert not res.success and res.error_code == PlanMotion.Response.INVALID_REQUEST
    assert "from_plan_id" in res.message and "unknown plan_id" in res.message
    assert len(res.trajectory.points) == 0


def test_replan_from_a_measured_state(ros_system, first):
    """A measured moving state (the re-plan's start above, by name): success, starting
    there; no switch time."""
    replan = ask(ros_system, plant="crane", uncertain_parameters=["L1"], goal_position=0.5,
                 duration=2.5, from_plan_id=first.plan_id, from_time=T_S)
    assert replan.success, replan.message
    res = ask(ros_system, plant="crane", uncertain_parameters=["L1"], goal_position=0.5,
              duration=2.5, start_state_names=list(replan.start_state_names),
              start_state_values=list(replan.start_state_values))
    assert res.success, res.message
    assert math.isnan(res.switch_time)
    assert list(res.start_state_values) == pytest.approx(list(replan.start_state_values))
    assert res.trajectory.points[0].positions[0] == pytest.approx(
        replan.trajectory.points[0].positions[0], abs=1e-9)


def test_execute_plan_sends_a_replan_of_the_running_plan(ros_system, first):
    """``execute_plan ID --replan 0.5 --at 1.2 --tf 2.5`` asks the planner for the re-plan
    of plan ID and sends its trajectory: frame_id the new plan id, stamp zero (the plant
    splices it by the Plan's resolved from_plan_id), the first point at the running
    reference at 1.2 s."""
    import subprocess
    import sys
    from pathlib import Path

    from trajectory_msgs.msg import JointTrajectory

    from ros_support import ros_env
    got = []
    # a topic of the test's own: execute_plan sends once this subscription has matched
    # (the plant's splice of such a trajectory is test_plant_replace's)
    sub = ros_system.node.create_subscription(JointTrajectory, "replan_sent", got.append, 10)
    try:
        proc = subprocess.Popen([str(Path(sys.executable).parent / "execute_plan"),
                                 first.plan_id, "--replan", "0.5", "--at", str(T_S), "--tf",
                                 "2.5", "--timeout", "30", "--ros-args", "-r",
                                 "trajectory:=replan_sent"], env=ros_env(ros_system.domain_id),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        sent = spin_until(ros_system.node, lambda: next(
            (m for m in got if m.header.frame_id != first.plan_id), None), 60.0)
        out, err = proc.communicate(timeout=60)
    finally:
        ros_system.node.destroy_subscription(sub)
    assert sent is not None, (out, err)
    assert f"re-planned {first.plan_id} at 1.2 s: plan {sent.header.frame_id}" in out, out
    assert (sent.header.stamp.sec, sent.header.stamp.nanosec) == (0, 0)
    p, w, _ = SampledReference(samples_from_msg(first.trajectory), False).state(T_S)
    assert sent.points[0].positions[0] == pytest.approx(p, abs=1e-6)
    assert sent.points[0].velocities[0] == pytest.approx(w, abs=1e-6)
