"""``PlanMotion.error_code`` from a real planner_node, one code per test: each request is
one that really ends so (no stand-ins), and every failure answers ``success`` false
with an empty trajectory.  The srv's constants are the statuses of
``robust_traj.status`` by name and value.  BUSY (a full long-solve queue) and
INTERNAL_ERROR (a killed long-solve worker) are tested with the worker, in
test_planner_service.py."""
from __future__ import annotations

import pytest

from ros_support import call, set_params

from robust_traj.status import ERROR_CODES, Status, error_code

pytestmark = pytest.mark.ros


def ask(system, **fields):
    return call(system.node, system.client, system.request(**fields))


def assert_refused(res, name):
    """``res`` answers the code ``name``, success false and no trajectory points."""
    from robust_traj_interfaces.srv import PlanMotion
    assert res.error_code == getattr(PlanMotion.Response, name), (res.error_code,
                                                                  res.message)
    assert not res.success and len(res.trajectory.points) == 0, res.message
    assert res.plan_id == "" and res.message


def test_the_constants_are_the_statuses():
    """Every status has the srv constant of its name with ``ERROR_CODES``' value, and the
    srv has no other constant."""
    from robust_traj_interfaces.srv import PlanMotion
    meta = type(PlanMotion.Response)  # rosidl keeps the constants on the metaclass
    consts = {k: getattr(PlanMotion.Response, k) for k in vars(meta)
              if k.isupper() and not k.startswith("_")}
    assert consts == {s.value: code for s, code in ERROR_CODES.items()}
    assert {s.value for s in Status} == set(consts)
    assert error_code("no such status") == PlanMotion.Response.INTERNAL_ERROR


def test_success(ros_system):
    """An ordinary plan: SUCCESS (0), success true, points."""
    from robust_traj_interfaces.srv import PlanMotion
    res = ask(ros_system, plant="crane", uncertain_parameters=["L1"])
    assert res.error_code == PlanMotion.Response.SUCCESS == 0, res.message
    assert res.success and len(res.trajectory.points) == 301 and res.plan_id


@pytest.mark.parametrize("fields, named", [
    (dict(plant="gantry"), "plant"),
    (dict(plant="crane", duration=-1.0), "duration"),
    (dict(plant="crane", parameter_names=["L9"], parameter_values=[1.0]),
     "parameter_names"),
    (dict(plant="crane", range_parameters=["L1"], range_half_widths=[0.2]),
     "residual_tolerance"),
])
def test_invalid_request(ros_system, fields, named):
    """A wrong field (an unknown plant or parameter, a negative duration, a range plan
    without its tolerance): INVALID_REQUEST, the message naming the field."""
    res = ask(ros_system, **fields)
    assert_refused(res, "INVALID_REQUEST")
    assert res.message.startswith(f"bad request: {named}:"), res.message


@pytest.mark.parametrize("fields, named", [
    (dict(plant="crane", uncertain_parameters=["L1"], duration=3.0, max_input=0.1),
     "max_input"),   # the bound: at least 0.456 m/s^2 is needed
    (dict(plant="crane", duration=3.0, max_speed=0.01), "max_speed"),  # rigid: 30 s
    (dict(plant="joint", uncertain_parameters=["J1"]), "uncertain_parameters"),
])
def test_infeasible(ros_system, fields, named):
    """A bound, a speed bound or a robust set that no plan can meet, proven before
    solving: INFEASIBLE."""
    res = ask(ros_system, **fields)
    assert_refused(res, "INFEASIBLE")
    assert res.message.startswith(f"bad request: {named}:"), res.message


def test_not_converged(ros_system):
    """The crane moved 30 m in 3 s (far beyond its small-angle regime): the TPBVP solve
    stalls within its work limits, NOT_CONVERGED."""
    res = ask(ros_system, plant="crane", goal_position=30.0, duration=3.0)
    assert_refused(res, "NOT_CONVERGED")
    assert res.message.startswith("the TPBVP solve failed"), res.message


def test_not_verified(ros_system):
    """The gate's residual_tolerance set to 1e-9 of the transient peak (an ordinary plan
    leaves about 1e-6): the plan is found, re-simulated and refused, NOT_VERIFIED; with
    the tolerance back the same request succeeds."""
    try:
        assert set_params(ros_system, "planner", residual_tolerance=1e-9)[0].successful
        res = ask(ros_system, plant="crane")
    finally:
        assert set_params(ros_system, "planner", residual_tolerance=0.01)[0].successful
    assert_refused(res, "NOT_VERIFIED")
    assert res.message.startswith("the plan did not verify: re-simulated on its own "
                                  "model, it leaves a residual sway"), res.message
    assert ask(ros_system, plant="crane").error_code == 0


def test_time_limit(ros_system):
    """time_limit set to 1 us: the solve stops at once, TIME_LIMIT (unknown whether a plan
    exists, not a refusal of the move)."""
    try:
        assert set_params(ros_system, "planner", time_limit=1e-6)[0].successful
        res = ask(ros_system, plant="crane", uncertain_parameters=["L1"], beta=20.0)
    finally:
        assert set_params(ros_system, "planner", time_limit=60.0)[0].successful
    assert_refused(res, "TIME_LIMIT")
    assert "unknown whether a plan exists" in res.message, res.message
