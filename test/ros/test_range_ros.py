"""A range plan through the real planner node, executed by the real plant node (the
session's ros_system: the simulated crane's L1 is 0.47 x 1.2 = 0.564 m)."""
import math

import pytest

from ros_support import call, execute_and_wait, set_params

from robust_traj.service.request import MotionRequest

from robust_traj.ros.convert import samples_from_msg

TOL, REL = 2e-3, 0.1
PLANT_L1 = 0.47 * 1.2  # config/plant.yaml


def test_range_plan_through_the_nodes_meets_the_tolerance_on_the_plant(ros_system):
    """Planned on a model whose L1 is the plant's / 1.1, so the plant sits at the top of
    the range L1 +-10 %: the residual the plant node measures is within the tolerance
    and matches the prediction at that end."""
    planned_L1 = PLANT_L1 / (1 + REL)
    res = call(ros_system.node, ros_system.client, ros_system.request(
        plant="crane", parameter_names=["L1"], parameter_values=[planned_L1],
        range_parameters=["L1"], range_half_widths=[REL], residual_tolerance=TOL))
    assert res.success, res.message
    assert "range (L1 +-10 %)" in res.message
    assert 0.97 * TOL <= res.range_worst_residual_sway <= TOL
    assert list(res.perturbation_labels) == ["L1*0.9", "L1*1.1"]
    assert max(res.perturbed_residual_sway) <= TOL * (1 + 1e-3)
    assert res.predicted_residual_sway <= TOL * (1 + 1e-3)
    s = samples_from_msg(res.trajectory)
    assert s.positions[-1] == pytest.approx(0.3, abs=1e-6) and abs(s.velocities[-1]) < 1e-6

    summary = execute_and_wait(ros_system, res.trajectory, res.plan_id)
    assert summary is not None, ros_system.plant.output()
    assert summary.status == "done", summary.message
    params = dict(zip(summary.parameter_names, summary.parameter_values))
    assert params["L1"] == pytest.approx(PLANT_L1)
    assert summary.residual_peak_sway <= TOL * (1 + 1e-3)
    at_end = res.perturbed_residual_sway[list(res.perturbation_labels).index("L1*1.1")]
    assert summary.residual_peak_sway == pytest.approx(at_end, rel=1e-3)

    bad = call(ros_system.node, ros_system.client, ros_system.request(
        plant="crane", range_parameters=["L1"], range_half_widths=[0.2]))
    assert not bad.success and bad.message.startswith("bad request: residual_tolerance")
    other = call(ros_system.node, ros_system.client,
                 ros_system.request(plant="crane", uncertain_parameters=["L1"]))
    assert other.success and math.isnan(other.range_worst_residual_sway)


def test_a_range_plan_answers_within_the_ordinary_time_limit(ros_system):
    """``ros2 param set /planner time_limit 5`` (a whole number): the range plan of L1
    +-20 % within 1 mm answers within it; at 1 us it stops and says so, with no
    trajectory.  There is no ``range_time_limit`` any more."""
    req = ros_system.request(plant="crane", range_parameters=["L1"],
                             range_half_widths=[0.2], residual_tolerance=1e-3)
    try:
        assert set_params(ros_system, "planner", time_limit=5)[0].successful
        res = call(ros_system.node, ros_system.client, req)
        assert res.success and res.solve_time < 5, (res.solve_time, res.message)
        assert res.range_worst_residual_sway <= 1e-3
        assert set_params(ros_system, "planner", time_limit=1e-6)[0].successful
        out = call(ros_system.node, ros_system.client, req)
    finally:
        assert set_params(ros_system, "planner", time_limit=60.0)[0].successful
    assert out.error_code == out.TIME_LIMIT and "time limit (1e-06 s)" in out.message, \
        out.message
    assert len(out.trajectory.points) == 0
    (gone,) = set_params(ros_system, "planner", range_time_limit=300.0)
    assert not gone.successful


def test_range_fields_round_trip_through_the_messages():
    pytest.importorskip("robust_traj_interfaces")
    from robust_traj_interfaces.msg import MotionRequest as MotionRequestMsg
    from robust_traj_interfaces.srv import PlanMotion
    from robust_traj.ros.convert import fill_request_msg, request_from_msg

    req = MotionRequest("crane", range_parameters=["L1", "L2"],
                        range_half_widths=[0.2, 0.1], residual_tolerance=1e-3)
    for msg in (MotionRequestMsg(), PlanMotion.Request()):
        assert request_from_msg(fill_request_msg(msg, req)) == req
